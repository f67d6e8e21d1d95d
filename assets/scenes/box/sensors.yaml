# firewarp dataset `box`: simulated depth cameras: each camera sits at a cam_point (base frame) and looks at a look_object point (object frame).
# Same format and semantics as MotionBenchMaker's configs/scenes/box/sensors_box.yaml (the reference numbers).
camera_config: ../camera.yaml
look_objects:
    - name: "side_left" 
      position: [0, 0.0, 0.0]
    - name: "side_right" 
      position: [0, 0.0, 0.0]
    - name: "base" 
      position: [-0.1, 0.0, 0.0]

cam_points:
    - [0.0, 0.0, 0.6]
    - [0.0, 0.0, 0.8]
    - [0.0, 0.0, 1.0]
    - [0.0, 0.0, 1.2]
    - [0.0, 0.0, 1.4]
    - [0.0, 0.0, 1.6]
    - [0.0, 0.0, 1.8]
    - [0.0, 0.0, 2]

resolution: 0.025
