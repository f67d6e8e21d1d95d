group_name: arm_with_torso
planner_id: ''
num_planning_attempts: 1
allowed_planning_time: 60
start_state:
  joint_state:
    header:
      frame_id: base_link
    name:
    - l_wheel_joint
    - r_wheel_joint
    - torso_lift_joint
    - bellows_joint
    - head_pan_joint
    - head_tilt_joint
    - shoulder_pan_joint
    - shoulder_lift_joint
    - upperarm_roll_joint
    - elbow_flex_joint
    - forearm_roll_joint
    - wrist_flex_joint
    - wrist_roll_joint
    - l_gripper_finger_joint
    - r_gripper_finger_joint
    position:
    - 0.0
    - 0.0
    - 0.1
    - 0.05
    - 0.0
    - 0.0
    - 1.32
    - 1.4
    - -0.2
    - 1.72
    - 0.0
    - 1.66
    - 0.0
    - 0.05
    - 0.05
goal_constraints:
- joint_constraints:
  - joint_name: torso_lift_joint
    position: 0.3342
    tolerance_above: 0.001
    tolerance_below: 0.001
    weight: 1.0
  - joint_name: shoulder_pan_joint
    position: -0.6309
    tolerance_above: 0.001
    tolerance_below: 0.001
    weight: 1.0
  - joint_name: shoulder_lift_joint
    position: 0.9482
    tolerance_above: 0.001
    tolerance_below: 0.001
    weight: 1.0
  - joint_name: upperarm_roll_joint
    position: 2.2555
    tolerance_above: 0.001
    tolerance_below: 0.001
    weight: 1.0
  - joint_name: elbow_flex_joint
    position: 0.9512
    tolerance_above: 0.001
    tolerance_below: 0.001
    weight: 1.0
  - joint_name: forearm_roll_joint
    position: -1.2551
    tolerance_above: 0.001
    tolerance_below: 0.001
    weight: 1.0
  - joint_name: wrist_flex_joint
    position: 0.5256
    tolerance_above: 0.001
    tolerance_below: 0.001
    weight: 1.0
  - joint_name: wrist_roll_joint
    position: 2.2457
    tolerance_above: 0.001
    tolerance_below: 0.001
    weight: 1.0
