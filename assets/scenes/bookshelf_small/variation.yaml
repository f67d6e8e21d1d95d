# firewarp dataset `bookshelf_small`: scene variation (uniform perturbations; "World" moves every object globally, named objects move in their own frame).
# Same format and semantics as MotionBenchMaker's configs/scenes/bookshelf/variation_small.yaml (the reference numbers).
- names: ["World"]
  position: [0.1 , 0.1, 0.4]
  orientation: [0, 0, 1.57]
  type: "uniform"
- names: ["Can1", "Can2", "Can3"]
  position: [0 , 0.45, 0]
  orientation: [0 , 0, 0]
  type: "uniform"
