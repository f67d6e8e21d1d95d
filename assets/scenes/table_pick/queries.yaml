# firewarp dataset `table_pick`: start/goal pose queries relative to objects.
# Same format and semantics as MotionBenchMaker's configs/scenes/table/queries_pick_table.yaml (the reference numbers).
goal_queries:
  - objects: ["Can1"]
    tag: "Front"
    offset:
      position: [-0.2, 0.0, 0.025]
      orientation: [0, 0, 0, 1]
      position_tol: [0.0001, 0.0001, 0.0001]
      orientation_tol: [0.003, 0.003, 0.003]
    attached: "False"
