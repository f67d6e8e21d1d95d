# firewarp dataset `bookshelf_small`: simulated depth cameras: each camera sits at a cam_point (base frame) and looks at a look_object point (object frame).
# Same format and semantics as MotionBenchMaker's configs/scenes/bookshelf/sensors_small.yaml (the reference numbers).
camera_config: ../camera.yaml
look_objects:
    - name: "shelf_bottom" 
      position: [0.0, 0.0, 0.2]
    - name: "side_left" 
      position: [-0.6, 0.0, 0.0]
    - name: "side_right" 
      position: [-0.6, 0.0, 0.0]
cam_points:
    - [0.0, 0.0, 0.6]
    - [0.0, 0.0, 0.7]
    - [0.0, 0.0, 0.8]
    - [0.0, 0.0, 0.9]
    - [0.0, 0.0, 1.0]
    - [0.0, 0.0, 1.1]
    - [0.0, 0.0, 1.2]
    - [0.0, 0.0, 1.3]
    - [0.0, 0.0, 1.4]

resolution: 0.02
