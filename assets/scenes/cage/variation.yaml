# firewarp dataset `cage`: scene variation (uniform perturbations; "World" moves every object globally, named objects move in their own frame).
# Same format and semantics as MotionBenchMaker's configs/scenes/cage/variation_cage.yaml (the reference numbers).
- names: ["World"]
  position: [0.1 , 0.1, 0.1]
  orientation: [0, 0, 0.5]
  type: "uniform"
