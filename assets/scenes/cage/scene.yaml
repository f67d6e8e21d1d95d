# firewarp dataset `cage`: nominal scene (MoveIt collision objects, base_link frame).
# Same format and semantics as MotionBenchMaker's configs/scenes/cage/scene_cage.yaml (the reference numbers).
world:
  collision_objects:
    - header:
        frame_id: base_link
      id: Cube1 
      primitives:
        - type: box
          dimensions: [0.07, 0.07, 0.07]
      primitive_poses:
        - position: [0.8, 0, 0.52]
          orientation: [0, 0, 0, 1]
    - header:
        frame_id: base_link
      id: base 
      primitives:
        - type: box
          dimensions: [0.7, 0.7, 0.04]
      primitive_poses:
        - position: [0.8, 0, 0.44]
          orientation: [0, 0, 0, 1]
    - header:
        frame_id: base_link
      id: side_left
      primitives:
        - type: box
          dimensions: [0.7, 0.04, 0.7]
      primitive_poses:
        - position: [0.8, -0.35, 0.8]
          orientation: [0, 0, 0, 1]
    - header:
        frame_id: base_link
      id: side_right
      primitives:
        - type: box
          dimensions: [0.7, 0.04, 0.7]
      primitive_poses:
        - position: [0.8, 0.35, 0.8]
          orientation: [0, 0, 0, 1]
    - header:
        frame_id: base_link
      id: side_frontB
      primitives:
        - type: box
          dimensions: [0.04, 0.7, 0.04]
      primitive_poses:
        - position: [0.45, 0, 0.9]
          orientation: [0, 0, 0, 1]
    - header:
        frame_id: base_link
      id: side_frontA
      primitives:
        - type: box
          dimensions: [0.04, 0.7, 0.04]
      primitive_poses:
        - position: [0.45, 0, 0.6]
          orientation: [0, 0, 0, 1]
    - header:
        frame_id: base_link
      id: side_cap
      primitives:
        - type: box
          dimensions: [0.65, 0.65, 0.04]
      primitive_poses:
        - position: [0.85, 0, 1.15]
          orientation: [0, 0, 0, 1]
    - header:
        frame_id: base_link
      id: side_back
      primitives:
        - type: box
          dimensions: [0.04, 0.7, 0.7]
      primitive_poses:
        - position: [1.15, 0, 0.8]
          orientation: [0, 0, 0, 1]
