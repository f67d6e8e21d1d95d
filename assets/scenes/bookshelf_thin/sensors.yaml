# firewarp dataset `bookshelf_thin`: simulated depth cameras: each camera sits at a cam_point (base frame) and looks at a look_object point (object frame).
# Same format and semantics as MotionBenchMaker's configs/scenes/bookshelf/sensors_thin.yaml (the reference numbers).
camera_config: ../camera.yaml
look_objects:
    - name: "shelf_bottom" 
      position: [0.0, 0.0, 0.2]
    - name: "shelf_middle_bottom" 
      position: [0.0, 0.0, 0.2]
    - name: "shelf_middle" 
      position: [0.0, 0.0, 0.2]
    - name: "shelf_middle_top" 
      position: [0.0, 0.0, 0.2]
    - name: "shelf_top" 
      position: [0.0, 0.0, 0.2]
cam_points:
    - [0.0, 0.0, 0.5]
    - [0.0, 0.0, 0.7]
    - [0.0, 0.0, 0.9]
    - [0.0, 0.0, 1.1]
    - [0.0, 0.0, 1.3]
    - [0.0, 0.0, 1.5]

resolution: 0.02
