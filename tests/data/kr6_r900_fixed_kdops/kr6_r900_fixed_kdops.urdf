<?xml version="1.0"?>
<!--
  Written by `filament robot envelope` from ../shared/robots/kuka_kr6_r900/urdf/kuka_kr6_r900_extrusion.urdf : every collision mesh's
  convex hull, cut into slabs, each slab enclosed by a K-DOP (meshes/*.stl, the
  planes of fixed directions pushed out to the hull) or a box or cylinder, grown
  by 0.1 mm. Kinematics as in the reference. All lengths in metres, angles in
  radians. Smallest margin of a reference vertex inside it: 0.100 mm.
-->
<robot name="kr6_r900_extrusion">
  <link name="base_link"/>
  <link name="robot_base_link">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/robot_base_link_00.stl"/></geometry></collision>
  </link>
  <link name="robot_link_1">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/robot_link_1_00.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/robot_link_1_01.stl"/></geometry></collision>
  </link>
  <link name="robot_base"/>
  <link name="robot_link_2">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/robot_link_2_00.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/robot_link_2_01.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/robot_link_2_02.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/robot_link_2_03.stl"/></geometry></collision>
  </link>
  <link name="robot_link_3">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/robot_link_3_00.stl"/></geometry></collision>
  </link>
  <link name="robot_link_4">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/robot_link_4_00.stl"/></geometry></collision>
  </link>
  <link name="material_feeder_mount_point"/>
  <link name="robot_link_5">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/robot_link_5_00.stl"/></geometry></collision>
  </link>
  <link name="material_feeder_material_feeder">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/material_feeder_material_feeder_00.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/material_feeder_material_feeder_01.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/material_feeder_material_feeder_02.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/material_feeder_material_feeder_03.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/material_feeder_material_feeder_04.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/material_feeder_material_feeder_05.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/material_feeder_material_feeder_06.stl"/></geometry></collision>
  </link>
  <link name="robot_link_6">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/robot_link_6_00.stl"/></geometry></collision>
  </link>
  <link name="robot_tool0"/>
  <link name="eef_base_link">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_00.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_01.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_02.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_03.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_04.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_05.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_06.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_07.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_08.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_09.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_10.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_11.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_12.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_13.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_14.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_15.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_16.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_17.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_18.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_19.stl"/></geometry></collision>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="meshes/eef_base_link_20.stl"/></geometry></collision>
  </link>
  <link name="eef_tcp_frame"/>
  <joint name="world_to_base" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="robot_base_link"/>
  </joint>
  <joint name="robot_joint_a1" type="revolute">
    <origin xyz="0 0 0.4" rpy="0 0 0"/>
    <parent link="robot_base_link"/>
    <child link="robot_link_1"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.57" upper="1.57" effort="0" velocity="6.28318530718"/>
  </joint>
  <joint name="robot_base_link-base" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="robot_base_link"/>
    <child link="robot_base"/>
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
  <joint name="link_3_to_link_3_mount_point" type="fixed">
    <origin xyz="0.06762 0 0.0925" rpy="0 0 0"/>
    <parent link="robot_link_3"/>
    <child link="material_feeder_mount_point"/>
  </joint>
  <joint name="robot_joint_a5" type="revolute">
    <origin xyz="0.42 0 0" rpy="0 0 0"/>
    <parent link="robot_link_4"/>
    <child link="robot_link_5"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.09439510239" upper="2.09439510239" effort="0" velocity="6.77187749774"/>
  </joint>
  <joint name="mount_point_to_material_feeder" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="material_feeder_mount_point"/>
    <child link="material_feeder_material_feeder"/>
  </joint>
  <joint name="robot_joint_a6" type="revolute">
    <origin xyz="0.08 0 0" rpy="0 0 0"/>
    <parent link="robot_link_5"/>
    <child link="robot_link_6"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="0" velocity="10.7337748998"/>
  </joint>
  <joint name="robot_joint_a6-tool0" type="fixed">
    <origin xyz="0 0 0" rpy="0 1.570796326795 0"/>
    <parent link="robot_link_6"/>
    <child link="robot_tool0"/>
  </joint>
  <joint name="ee_to_robot" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="robot_tool0"/>
    <child link="eef_base_link"/>
  </joint>
  <joint name="eef_base_to_tcp" type="fixed">
    <origin xyz="0.136569 0.008654 0.109056" rpy="0 1.570796326795 0"/>
    <parent link="eef_base_link"/>
    <child link="eef_tcp_frame"/>
  </joint>
</robot>
