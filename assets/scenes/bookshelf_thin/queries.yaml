# firewarp dataset `bookshelf_thin`: start/goal pose queries relative to objects.
# Same format and semantics as MotionBenchMaker's configs/scenes/bookshelf/hard_queries_thin.yaml (the reference numbers).
goal_queries:
  - objects: ["Can1","Can3","Can5","Can7","Can9"]
    tag: "Front"
    offset:
      position: [-0.2, 0.0, 0.05]
      orientation: [0, 0, 0, 1]
      position_tol: [0.01, 0.01, 0.01]
      orientation_tol: [0.01, 0.01, 0.01]
    attached: "False"
