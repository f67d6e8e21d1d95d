# firewarp dataset `bookshelf_tall`: simulated depth cameras: each camera sits at a cam_point (base frame) and looks at a look_object point (object frame).
# Same format and semantics as MotionBenchMaker's configs/scenes/bookshelf/sensors_tall.yaml (the reference numbers).
camera_config: ../camera.yaml
look_objects:
    - name: "shelf_bottom" 
      position: [0.0, -0.25, 0.2]
    - name: "shelf_middle_bottom" 
      position: [0.0, -0.25, 0.2]
    - name: "shelf_middle_top" 
      position: [0.0, -0.25, 0.2]
    - name: "shelf_bottom" 
      position: [0.0, 0.25, 0.2]
    - name: "shelf_middle_bottom" 
      position: [0.0, 0.25, 0.2]
    - name: "shelf_middle_top" 
      position: [0.0, 0.25, 0.2]


cam_points:
    - [0.0, 0.0, 0.2]
    - [0.0, 0.0, 0.4]
    - [0.0, 0.0, 0.6]
    - [0.0, 0.0, 0.8]
    - [0.0, 0.0, 1.0]
    - [0.0, 0.0, 1.2]
    - [0.0, 0.0, 1.4]

resolution: 0.02
