# firewarp dataset `table_under_pick`: start/goal pose queries relative to objects.
# Same format and semantics as MotionBenchMaker's configs/scenes/table/queries_under_pick_table.yaml (the reference numbers).
start_queries:
  - objects: ["table_top"]
    tag: "Under"
    offset:
      position: [-0.5, 0.0, -0.3]
      orientation: [0, 0, 0, 1]
      position_tol: [0.0001, 0.0001, 0.0001]
      orientation_tol: [0.003, 0.003, 0.003]
    attached: "False"

goal_queries:
  - objects: ["Can1"]
    tag: "Front"
    offset:
      position: [-0.2, 0.0, 0.025]
      orientation: [0, 0, 0, 1]
      position_tol: [0.0001, 0.0001, 0.0001]
      orientation_tol: [0.003, 0.003, 0.003]
    attached: "False"
