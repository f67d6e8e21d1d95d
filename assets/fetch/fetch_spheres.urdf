<?xml version='1.0' encoding='utf-8'?>
<robot name="fetch">
  <!-- Fetch kinematics and collision spheres: Fetch Robotics' fetch_description (BSD-3-Clause), spherized and redistributed by KavrakiLab (robowflex_resources, vamp; MIT). Written by firewarp's scripts/import_fetch.py: sphere collision geometry and joints only. -->
  <link name="base_link">
    <collision>
      <origin xyz="-0.12 0 0.182" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.24" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.225 0 0.31" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.066" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.08 -0.06 0.16" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.22" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.215 -0.07 0.31" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.066" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.185 -0.135 0.31" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.066" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.13 -0.185 0.31" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.066" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.065 -0.2 0.31" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.066" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.01 -0.2 0.31" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.066" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.08 0.06 0.16" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.22" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.215 0.07 0.31" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.066" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.185 0.135 0.31" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.066" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.13 0.185 0.31" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.066" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.065 0.2 0.31" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.066" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.01 0.2 0.31" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.066" />
      </geometry>
    </collision>
  </link>
  <link name="torso_lift_link">
    <collision>
      <origin xyz="-0.1 -0.05 0.15" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.15" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.1 0.05 0.15" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.15" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.1 0.05 0.3" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.15" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.1 0.05 0.45" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.15" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.1 -0.05 0.45" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.15" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.1 -0.05 0.3" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.15" />
      </geometry>
    </collision>
  </link>
  <link name="torso_lift_link_collision_2">
    <collision>
      <origin xyz="0.1 0 0.24" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.07" />
      </geometry>
    </collision>
  </link>
  <link name="head_pan_link">
    <collision>
      <origin xyz="0 0 0.06" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.15" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.145 0 0.058" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.05" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.145 -0.0425 0.058" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.05" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.145 0.0425 0.058" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.05" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.145 0.085 0.058" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.05" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.145 -0.085 0.058" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.05" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.0625 -0.115 0.03" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.088 -0.115 0.03" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.1135 -0.115 0.03" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.139 -0.115 0.03" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.0625 -0.115 0.085" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.088 -0.115 0.085" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.1135 -0.115 0.085" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.139 -0.115 0.085" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.16 -0.115 0.075" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.168 -0.115 0.0575" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.16 -0.115 0.04" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.0625 0.115 0.03" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.088 0.115 0.03" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.1135 0.115 0.03" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.139 0.115 0.03" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.0625 0.115 0.085" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.088 0.115 0.085" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.1135 0.115 0.085" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.139 0.115 0.085" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.16 0.115 0.075" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.168 0.115 0.0575" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.16 0.115 0.04" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
  </link>
  <link name="head_tilt_link" />
  <link name="shoulder_pan_link">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.055" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.025 -0.015 0.035" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.055" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.05 -0.03 0.06" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.055" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.12 -0.03 0.06" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.055" />
      </geometry>
    </collision>
  </link>
  <link name="shoulder_lift_link">
    <collision>
      <origin xyz="0.025 0.04 0.025" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.04" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.025 0.04 -0.025" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.04" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.025 0.04 -0.025" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.04" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.025 0.04 0.025" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.04" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.08 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.055" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.11 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.055" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.14 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.055" />
      </geometry>
    </collision>
  </link>
  <link name="upperarm_roll_link">
    <collision>
      <origin xyz="-0.02 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.055" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.03 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.055" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.08 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.055" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.11 -0.045 0.02" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.11 -0.045 -0.02" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.155 -0.045 0.02" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.155 -0.045 -0.02" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.13 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.055" />
      </geometry>
    </collision>
  </link>
  <link name="elbow_flex_link">
    <collision>
      <origin xyz="0.02 0.045 0.02" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.02 0.045 -0.02" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.02 0.045 0.02" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.02 0.045 -0.02" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.08 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.055" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.14 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.055" />
      </geometry>
    </collision>
  </link>
  <link name="forearm_roll_link">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.055" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.05 -0.06 0.02" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.05 -0.06 -0.02" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.1 -0.06 0.02" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.1 -0.06 -0.02" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.15 -0.06 0.02" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.15 -0.06 -0.02" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
  </link>
  <link name="wrist_flex_link">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.055" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.06 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.055" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.02 0.045 0.02" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.02 0.045 -0.02" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.02 0.045 0.02" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.02 0.045 -0.02" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.03" />
      </geometry>
    </collision>
  </link>
  <link name="wrist_roll_link">
    <collision>
      <origin xyz="-0.03 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.055" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.055" />
      </geometry>
    </collision>
  </link>
  <link name="gripper_link">
    <collision>
      <origin xyz="-0.07 0.02 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.05" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.07 -0.02 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.05" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.1 0.02 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.05" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.1 -0.02 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.05" />
      </geometry>
    </collision>
  </link>
  <link name="r_gripper_finger_link">
    <collision>
      <origin xyz="0.017 -0.0085 -0.005" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.012" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.017 -0.0085 0.005" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.012" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.0085 -0.005" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.012" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.0085 0.005" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.012" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.017 -0.0085 -0.005" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.012" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.017 -0.0085 0.005" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.012" />
      </geometry>
    </collision>
  </link>
  <link name="l_gripper_finger_link">
    <collision>
      <origin xyz="0.017 0.0085 -0.005" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.012" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.017 0.0085 0.005" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.012" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0.0085 -0.005" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.012" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="0 0.0085 0.005" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.012" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.017 0.0085 -0.005" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.012" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.017 0.0085 0.005" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.012" />
      </geometry>
    </collision>
  </link>
  <link name="bellows_link" />
  <link name="torso_fixed_link">
    <collision>
      <origin xyz="-0.1 -0.07 0.35" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.12" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.1 0.07 0.35" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.12" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.1 -0.07 0.2" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.12" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.1 0.07 0.2" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.12" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.1 0.07 0.07" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.12" />
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.1 -0.07 0.07" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.12" />
      </geometry>
    </collision>
  </link>
  <joint name="torso_lift_joint" type="prismatic">
    <origin xyz="-0.086875 0 0.37743" rpy="0 0 0" />
    <parent link="base_link" />
    <child link="torso_lift_link" />
    <axis xyz="0 0 1" />
    <limit lower="0" upper="0.38615" effort="450" velocity="0.1" />
  </joint>
  <joint name="torso_lift_collision_2_joint" type="fixed">
    <parent link="torso_lift_link" />
    <child link="torso_lift_link_collision_2" />
  </joint>
  <joint name="head_pan_joint" type="fixed">
    <origin xyz="0.053125 0 0.603001418" rpy="0 0 0" />
    <parent link="torso_lift_link" />
    <child link="head_pan_link" />
    <axis xyz="0 0 1" />
  </joint>
  <joint name="head_tilt_joint" type="fixed">
    <origin xyz="0.14253 0 0.057999" rpy="0 0 0" />
    <parent link="head_pan_link" />
    <child link="head_tilt_link" />
    <axis xyz="0 1 0" />
  </joint>
  <joint name="shoulder_pan_joint" type="revolute">
    <origin xyz="0.119525 0 0.34858" rpy="0 0 0" />
    <parent link="torso_lift_link" />
    <child link="shoulder_pan_link" />
    <axis xyz="0 0 1" />
    <limit lower="-1.6056" upper="1.6056" effort="33.82" velocity="1.256" />
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <origin xyz="0.117 0 0.06" rpy="0 0 0" />
    <parent link="shoulder_pan_link" />
    <child link="shoulder_lift_link" />
    <axis xyz="0 1 0" />
    <limit lower="-1.221" upper="1.518" effort="131.76" velocity="1.454" />
  </joint>
  <joint name="upperarm_roll_joint" type="revolute">
    <origin xyz="0.219 0 0" rpy="0 0 0" />
    <parent link="shoulder_lift_link" />
    <child link="upperarm_roll_link" />
    <axis xyz="1 0 0" />
    <limit lower="-3.14159" upper="3.14159" effort="76.94" velocity="1.571" />
  </joint>
  <joint name="elbow_flex_joint" type="revolute">
    <origin xyz="0.133 0 0" rpy="0 0 0" />
    <parent link="upperarm_roll_link" />
    <child link="elbow_flex_link" />
    <axis xyz="0 1 0" />
    <limit lower="-2.251" upper="2.251" effort="66.18" velocity="1.521" />
  </joint>
  <joint name="forearm_roll_joint" type="revolute">
    <origin xyz="0.197 0 0" rpy="0 0 0" />
    <parent link="elbow_flex_link" />
    <child link="forearm_roll_link" />
    <axis xyz="1 0 0" />
    <limit lower="-3.14159" upper="3.14159" effort="29.35" velocity="1.571" />
  </joint>
  <joint name="wrist_flex_joint" type="revolute">
    <origin xyz="0.1245 0 0" rpy="0 0 0" />
    <parent link="forearm_roll_link" />
    <child link="wrist_flex_link" />
    <axis xyz="0 1 0" />
    <limit lower="-2.16" upper="2.16" effort="25.7" velocity="2.268" />
  </joint>
  <joint name="wrist_roll_joint" type="revolute">
    <origin xyz="0.1385 0 0" rpy="0 0 0" />
    <parent link="wrist_flex_link" />
    <child link="wrist_roll_link" />
    <axis xyz="1 0 0" />
    <limit lower="-3.14159" upper="3.14159" effort="7.36" velocity="2.268" />
  </joint>
  <joint name="gripper_axis" type="fixed">
    <origin xyz="0.16645 0 0" rpy="0 0 0" />
    <parent link="wrist_roll_link" />
    <child link="gripper_link" />
    <axis xyz="0 1 0" />
  </joint>
  <joint name="r_gripper_finger_joint" type="fixed">
    <origin xyz="0 0.065425 0" rpy="0 0 0" />
    <parent link="gripper_link" />
    <child link="r_gripper_finger_link" />
    <axis xyz="0 1 0" />
  </joint>
  <joint name="l_gripper_finger_joint" type="fixed">
    <origin xyz="0 -0.065425 0" rpy="0 0 0" />
    <parent link="gripper_link" />
    <child link="l_gripper_finger_link" />
    <axis xyz="0 -1 0" />
  </joint>
  <joint name="bellows_joint" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0" />
    <parent link="torso_lift_link" />
    <child link="bellows_link" />
    <axis xyz="0 0 -1" />
  </joint>
  <joint name="torso_fixed_joint" type="fixed">
    <origin xyz="-0.086875 0 0.377425" rpy="-6.12303177e-17 0 0" />
    <parent link="base_link" />
    <child link="torso_fixed_link" />
    <axis xyz="0 1 0" />
  </joint>
</robot>