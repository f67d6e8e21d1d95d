# firewarp dataset `table_pick`: simulated depth cameras: each camera sits at a cam_point (base frame) and looks at a look_object point (object frame).
# Same format and semantics as MotionBenchMaker's configs/scenes/table/sensors_table.yaml (the reference numbers).
camera_config: ../camera.yaml
look_objects:
    - name: "table_top" 
      position: [0, 0.0, 0.0]
    - name: "table_top" 
      position: [0, -0.3, 0.0]
    - name: "table_top" 
      position: [0, 0.3, 0.0]

cam_points:
    - [0.0, 0.0, 0.6]
    - [0.0, 0.0, 0.8]
    - [0.0, 0.0, 1.0]
    - [0.0, 0.0, 1.2]
    - [0.0, 0.0, 1.4]
    - [0.0, 0.0, 1.6]
    - [0.0, 0.0, 1.8]
    - [0.0, 0.0, 2]

resolution: 0.02
