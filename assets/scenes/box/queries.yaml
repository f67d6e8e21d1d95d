# firewarp dataset `box`: start/goal pose queries relative to objects.
# Same format and semantics as MotionBenchMaker's configs/scenes/box/hard_queries_box.yaml (the reference numbers).
goal_queries:
  - objects: ["Can1"]
    tag: "FrontHard"
    offset:
      position: [0, 0.0, 0.25]
      orientation: [0, 0.707, 0, 0.707]
      position_tol: [0.01, 0.01, 0.01]
      orientation_tol: [0.01, 0.01, 0.01]
    attached: "False"
