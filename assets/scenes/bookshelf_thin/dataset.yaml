# firewarp dataset definition `bookshelf_thin` (MotionBenchMaker configs/problems/bookshelf_thin_fetch.yaml).
name: bookshelf_thin
fire_name: Thin-Shelf
mbm_problem_config: problems/bookshelf_thin_fetch.yaml
robot: ../fetch_robot.yaml
planning_group: arm_with_torso
# IK tip of arm_with_torso (the solver tip frame: the group's last link, wrist_roll_link;
# gripper_link is 0.16645 m further along x). MBM's query offsets are for this frame.
tip_link: wrist_roll_link
scene: scene.yaml
variation: variation.yaml
queries: queries.yaml
sensors: sensors.yaml
# tuck: start at the robot's default (tuck) state; queries: start from an IK pose of start_queries
start: tuck
samples: 100
base_offset:
    position    : [0, 0, 0]
    orientation : [0, 0, 0, 1]
ee_offset:
    position    : [0, 0, 0]
    orientation : [0, 0, 0, 1]
# MBM keeps a problem only when its planner solves it (60 s, 2 attempts); firewarp's generator
# likewise keeps only problems uniform RRT-Connect solves (--check-solvable SECONDS, 0 = off).
