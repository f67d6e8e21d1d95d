# firewarp dataset `cage`: start/goal pose queries relative to objects.
# Same format and semantics as MotionBenchMaker's configs/scenes/cage/queries_cage.yaml (the reference numbers).
goal_queries:
  - objects: ["Cube1"]
    tag: "Front"
    offset:
      position: [0, 0.0, 0.21]
      orientation: [0, 0.707, 0, 0.707]
      position_tol: [0.05, 0.05, 0.01]
      orientation_tol: [0.01, 0.01, 0.01]
    attached: "False"
