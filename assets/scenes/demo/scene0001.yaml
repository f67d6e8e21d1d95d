name: demo_shelf
robot_model_name: fetch
world:
  collision_objects:
  - header:
      frame_id: base_link
    id: shelf_bottom
    primitives:
    - type: box
      dimensions:
      - 0.4
      - 0.9
      - 0.02
    primitive_poses:
    - position:
      - 0.95
      - 0.0
      - 0.55
      orientation:
      - 0.0
      - 0.0
      - 0.0
      - 1.0
  - header:
      frame_id: base_link
    id: shelf_middle
    primitives:
    - type: box
      dimensions:
      - 0.4
      - 0.9
      - 0.02
    primitive_poses:
    - position:
      - 0.95
      - 0.0
      - 0.85
      orientation:
      - 0.0
      - 0.0
      - 0.0
      - 1.0
  - header:
      frame_id: base_link
    id: shelf_top
    primitives:
    - type: box
      dimensions:
      - 0.4
      - 0.9
      - 0.02
    primitive_poses:
    - position:
      - 0.95
      - 0.0
      - 1.15
      orientation:
      - 0.0
      - 0.0
      - 0.0
      - 1.0
  - header:
      frame_id: base_link
    id: shelf_left
    primitives:
    - type: box
      dimensions:
      - 0.4
      - 0.02
      - 0.62
    primitive_poses:
    - position:
      - 0.95
      - 0.45
      - 0.85
      orientation:
      - 0.0
      - 0.0
      - 0.0
      - 1.0
  - header:
      frame_id: base_link
    id: shelf_right
    primitives:
    - type: box
      dimensions:
      - 0.4
      - 0.02
      - 0.62
    primitive_poses:
    - position:
      - 0.95
      - -0.45
      - 0.85
      orientation:
      - 0.0
      - 0.0
      - 0.0
      - 1.0
  - header:
      frame_id: base_link
    id: shelf_back
    primitives:
    - type: box
      dimensions:
      - 0.02
      - 0.9
      - 0.62
    primitive_poses:
    - position:
      - 1.15
      - 0.0
      - 0.85
      orientation:
      - 0.0
      - 0.0
      - 0.0
      - 1.0
  - header:
      frame_id: base_link
    id: can
    primitives:
    - type: cylinder
      dimensions:
      - 0.12
      - 0.03
    primitive_poses:
    - position:
      - 0.98
      - 0.15
      - 0.62
      orientation:
      - 0.0
      - 0.0
      - 0.0
      - 1.0
