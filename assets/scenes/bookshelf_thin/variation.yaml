# firewarp dataset `bookshelf_thin`: scene variation (uniform perturbations; "World" moves every object globally, named objects move in their own frame).
# Same format and semantics as MotionBenchMaker's configs/scenes/bookshelf/variation_thin.yaml (the reference numbers).
- names: ["World"]
  position: [0.1 , 0.1, 0]
  orientation: [0, 0, 1.57]
  type: "uniform"
- names: ["Can1", "Can2", "Can3","Can4","Can5","Can6","Can7","Can8","Can9","Can10"]
  position: [0 , 0.2, 0]
  orientation: [0 , 0, 0]
  type: "uniform"
