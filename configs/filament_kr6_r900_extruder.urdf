<?xml version="1.0"?>
<!--
  filament's own description of a KUKA KR6 R900 sixx with a mini hotend extruder.
  Kinematics: the arm's published dimensions (joint a1 limited to ±1.57 rad as
  in the reference planner). Collision: primitive shapes sized to enclose the
  arm's links; the nozzle is two capsules ending at the TCP. Frames and joint
  names match the ROS-Industrial description, so plans are interchangeable.
  All lengths in metres, angles in radians.
-->
<robot name="kr6_r900_extrusion">
  <link name="robot_base_link">
    <collision>
      <origin xyz="-0.0568 0 0.1304" rpy="0 0 0"/>
      <geometry><box size="0.3284 0.2148 0.2608"/></geometry>
    </collision>
  </link>
  <link name="robot_link_1">
    <collision>
      <origin xyz="0.0116 -0.001 -0.0484" rpy="0 0 0"/>
      <geometry><box size="0.2428 0.276 0.2693"/></geometry>
    </collision>
  </link>
  <link name="robot_link_2">
    <!-- upper arm from the a2 hub to the a3 hub, and the two arms of the fork around link 3 -->
    <collision>
      <origin xyz="0.2275 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.089" length="0.455"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.422 0.093 0" rpy="0 0 0"/>
      <geometry><box size="0.244 0.056 0.15"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.422 -0.0975 0" rpy="0 0 0"/>
      <geometry><box size="0.244 0.065 0.15"/></geometry>
    </collision>
  </link>
  <link name="robot_link_3">
    <collision>
      <origin xyz="0.0203 0 0.008" rpy="0 0 0"/>
      <geometry><box size="0.1935 0.135 0.169"/></geometry>
    </collision>
  </link>
  <link name="robot_link_4">
    <!-- forearm with the a5 hub, and the housing on its upper side -->
    <collision>
      <origin xyz="0.2875 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.06" length="0.245"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.185 0 0.009" rpy="0 0 0"/>
      <geometry><box size="0.16 0.12 0.13"/></geometry>
    </collision>
  </link>
  <link name="robot_link_5">
    <collision>
      <origin xyz="0.02 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.0397" length="0.04"/></geometry>
    </collision>
  </link>
  <link name="robot_link_6">
    <collision>
      <origin xyz="-0.00675 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.0135"/></geometry>
    </collision>
  </link>
  <link name="robot_tool0"/>
  <link name="robot_base"/>
  <!-- The extruder, in the flange frame (tool0): mount and body, the tapered
       part, the heater block, and the nozzle as two capsules that follow its
       taper (3 mm radius over the last 8 mm to the tip, 7 mm radius from 5 mm
       behind it): a single fat capsule at the tip cannot reach a ground
       node where several bars already meet (duck.json node 84). -->
  <link name="eef_base_link">
    <collision>
      <origin xyz="-0.06435 0.00635 0.06735" rpy="0 0 0"/>
      <geometry><box size="0.2287 0.0619 0.1337"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.079 0.00635 0.0906" rpy="0 0 0"/>
      <geometry><box size="0.058 0.0619 0.0872"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.114 0.0105 0.1101" rpy="0 0 0"/>
      <geometry><box size="0.020 0.0362 0.0222"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.1311 0.008654 0.109056" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.003" length="0.005"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.1226 0.008654 0.109056" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.007" length="0.004"/></geometry>
    </collision>
  </link>
  <link name="eef_tcp_frame"/>

  <joint name="robot_joint_a1" type="revolute">
    <origin xyz="0 0 0.400" rpy="0 0 0"/>
    <parent link="robot_base_link"/>
    <child link="robot_link_1"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.57" upper="1.57" effort="0" velocity="6.28318530718"/>
  </joint>
  <joint name="robot_joint_a2" type="revolute">
    <origin xyz="0.025 0 0" rpy="0 0 0"/>
    <parent link="robot_link_1"/>
    <child link="robot_link_2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.31612557879" upper="0.785398163397" effort="0" velocity="5.23598775598"/>
  </joint>
  <joint name="robot_joint_a3" type="revolute">
    <origin xyz="0.455 0 0" rpy="0 0 0"/>
    <parent link="robot_link_2"/>
    <child link="robot_link_3"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.09439510239" upper="2.72271363311" effort="0" velocity="6.28318530718"/>
  </joint>
  <joint name="robot_joint_a4" type="revolute">
    <origin xyz="0 0 0.035" rpy="0 0 0"/>
    <parent link="robot_link_3"/>
    <child link="robot_link_4"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-3.22885911619" upper="3.22885911619" effort="0" velocity="6.6497044501"/>
  </joint>
  <joint name="robot_joint_a5" type="revolute">
    <origin xyz="0.420 0 0" rpy="0 0 0"/>
    <parent link="robot_link_4"/>
    <child link="robot_link_5"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.09439510239" upper="2.09439510239" effort="0" velocity="6.77187749774"/>
  </joint>
  <joint name="robot_joint_a6" type="revolute">
    <origin xyz="0.080 0 0" rpy="0 0 0"/>
    <parent link="robot_link_5"/>
    <child link="robot_link_6"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="0" velocity="10.7337748998"/>
  </joint>
  <joint name="robot_joint_a6-tool0" type="fixed">
    <origin xyz="0 0 0" rpy="0 1.57079632679 0"/>
    <parent link="robot_link_6"/>
    <child link="robot_tool0"/>
  </joint>
  <joint name="robot_base_link-base" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="robot_base_link"/>
    <child link="robot_base"/>
  </joint>
  <joint name="ee_to_robot" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="robot_tool0"/>
    <child link="eef_base_link"/>
  </joint>
  <joint name="eef_base_to_tcp" type="fixed">
    <origin xyz="0.136569 0.008654 0.109056" rpy="0.0 1.57079632679 0.0"/>
    <parent link="eef_base_link"/>
    <child link="eef_tcp_frame"/>
  </joint>
</robot>
