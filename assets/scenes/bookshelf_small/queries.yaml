# firewarp dataset `bookshelf_small`: start/goal pose queries relative to objects.
# Same format and semantics as MotionBenchMaker's configs/scenes/bookshelf/hard_queries_small.yaml (the reference numbers).
goal_queries:
  - objects: ["Can1"]
    tag: "Front"
    offset:
      position: [-0.2, 0.0, 0.05]
      orientation: [0, 0, 0, 1]
      position_tol: [0.01, 0.01, 0.01]
      orientation_tol: [0.01, 0.01, 0.01]
    attached: "False"
