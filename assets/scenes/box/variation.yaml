# firewarp dataset `box`: scene variation (uniform perturbations; "World" moves every object globally, named objects move in their own frame).
# Same format and semantics as MotionBenchMaker's configs/scenes/box/variation_box.yaml (the reference numbers).
- names: ["World"]
  position: [0.1 , 0.1, 0.1]
  orientation: [0, 0, 1.57]
  type: "uniform"
- names: ["Can1"]
  position: [0 , 0.2, 0]
  orientation: [0 , 0, 0]
  type: "uniform"
