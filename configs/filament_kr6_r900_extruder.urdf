<?xml version="1.0"?>
<!--
  filament's own description of a KUKA KR6 R900 sixx with the mini hotend
  extruder and the material feeder on link 3.

  Kinematics: the arm's published dimensions (joint a1 limited to ±1.57 rad
  as in the reference planner); frames, link and joint names as in the
  ROS-Industrial description, so plans are interchangeable.

  Collision: a conservative envelope of the reference collision model
  (../shared/robots/kuka_kr6_r900, STL meshes, which are not part of this
  project). Written by

      filament robot envelope ../shared/robots/kuka_kr6_r900/urdf/kuka_kr6_r900_extrusion.urdf (margin 0.1 mm)

  Each mesh's convex hull (the shape the collision model gives a mesh) is
  cut into slabs along one link axis; every slab of the hull is enclosed by
  the smallest of a box and a cylinder about a link axis, grown by 0.1 mm.
  Along the nozzle the cuts are every 0.5 mm over the last 6 mm behind the
  TCP, every 1 mm to 20 mm, 2.5 mm to 40 mm and 5 mm to 100 mm, so the
  envelope follows the hotend's taper where it comes close to the bars.
  Every reference vertex lies at least 0.1 mm inside these bodies
  (`filament robot encloses`, and tests/robot_envelope.rs whenever
  ../shared is present). Nothing is exempt from the enclosure.

  All lengths in metres, angles in radians.
-->
<robot name="kr6_r900_extrusion">
  <link name="base_link"/>
  <link name="robot_base_link">
    <collision><origin xyz="-0.0568196 -0.0000029 0.1140984" rpy="0 0 0"/><geometry><box size="0.328555 0.2149393 0.2283972"/></geometry></collision>
    <collision><origin xyz="-0.045904 -0.0000022 0.2312532" rpy="0 0 0"/><geometry><box size="0.2245256 0.1641139 0.0063124"/></geometry></collision>
    <collision><origin xyz="-0.0609217 -0.0000018 0.2373656" rpy="0 0 0"/><geometry><box size="0.1854598 0.1363753 0.0063124"/></geometry></collision>
    <collision><origin xyz="-0.0759394 -0.0000014 0.2429687" rpy="0 0 0"/><geometry><box size="0.1463941 0.1086368 0.0052937"/></geometry></collision>
    <collision><origin xyz="-0.0884541 -0.000001 0.2480624" rpy="0 0 0"/><geometry><box size="0.1138393 0.0855213 0.0052937"/></geometry></collision>
    <collision><origin xyz="-0.1009689 -0.0000007 0.2531561" rpy="0 0 0"/><geometry><box size="0.0812845 0.0624059 0.0052937"/></geometry></collision>
    <collision><origin xyz="-0.1134836 -0.0000003 0.2582498" rpy="0 0 0"/><geometry><cylinder radius="0.0245489" length="0.0052937"/></geometry></collision>
  </link>
  <link name="robot_link_1">
    <collision><origin xyz="0.0115895 -0.0000191 -0.1514416" rpy="0 0 0"/><geometry><cylinder radius="0.1244476" length="0.0633224"/></geometry></collision>
    <collision><origin xyz="0.0093958 -0.0003497 -0.1009437" rpy="0 0 0"/><geometry><cylinder radius="0.1362518" length="0.0380734"/></geometry></collision>
    <collision><origin xyz="0.0108458 -0.0006941 -0.0622812" rpy="0 0 0"/><geometry><box size="0.2235048 0.2682468 0.0396515"/></geometry></collision>
    <collision><origin xyz="0.0145407 -0.0010027 -0.0096793" rpy="0 0 0"/><geometry><box size="0.2060285 0.2761652 0.0659525"/></geometry></collision>
    <collision><origin xyz="0.0212959 -0.0010091 0.0429227" rpy="0 0 0"/><geometry><box size="0.1738823 0.2740045 0.0396515"/></geometry></collision>
    <collision><origin xyz="0.0170055 -0.0008163 0.0700456" rpy="0 0 0"/><geometry><box size="0.1349286 0.2605786 0.0149943"/></geometry></collision>
    <collision><origin xyz="0.016892 -0.0000129 0.0796619" rpy="0 0 0"/><geometry><box size="0.0926593 0.2226732 0.0046383"/></geometry></collision>
    <collision><origin xyz="0.0230219 0.0000395 0.0841002" rpy="0 0 0"/><geometry><box size="0.0587616 0.1794945 0.0046383"/></geometry></collision>
  </link>
  <link name="robot_base"/>
  <link name="robot_link_2">
    <collision><origin xyz="-0.0850447 -0.004466 -0.0004176" rpy="0 0 0"/><geometry><box size="0.0076161 0.1314903 0.0711872"/></geometry></collision>
    <collision><origin xyz="-0.0776286 -0.0044624 0.0001323" rpy="0 0 0"/><geometry><box size="0.0076161 0.1332205 0.0980327"/></geometry></collision>
    <collision><origin xyz="-0.0677405 -0.0044564 -0.0000623" rpy="0 0 0"/><geometry><box size="0.0125601 0.1361043 0.1295633"/></geometry></collision>
    <collision><origin xyz="-0.0553804 -0.0044505 0.0003859" rpy="0 0 0"/><geometry><box size="0.0125601 0.138988 0.1489049"/></geometry></collision>
    <collision><origin xyz="0.0101282 -0.004393 0.000081" rpy="0 0 0"/><geometry><box size="0.1188571 0.1666718 0.1785455"/></geometry></collision>
    <collision><origin xyz="0.1090091 -0.0043548 -0.0000329" rpy="0 0 0"/><geometry><box size="0.0793047 0.1851277 0.1741224"/></geometry></collision>
    <collision><origin xyz="0.1881138 -0.0043165 0.0000193" rpy="0 0 0"/><geometry><box size="0.0793047 0.2035836 0.1689821"/></geometry></collision>
    <collision><origin xyz="0.2869947 -0.0042755 0.0000716" rpy="0 0 0"/><geometry><box size="0.1188571 0.2312345 0.1638418"/></geometry></collision>
    <collision><origin xyz="0.432844 -0.0049525 0.00015" rpy="0 0 0"/><geometry><box size="0.1732416 0.250445 0.1561314"/></geometry></collision>
    <collision><origin xyz="0.5224548 -0.0020737 -0.0001145" rpy="0 0 0"/><geometry><box size="0.0063801 0.2240288 0.077487"/></geometry></collision>
    <collision><origin xyz="0.5286349 0.0072391 -0.0002691" rpy="0 0 0"/><geometry><box size="0.0063801 0.1881096 0.0615355"/></geometry></collision>
    <collision><origin xyz="0.537905 0.0248114 -0.0004642" rpy="0 0 0"/><geometry><box size="0.0125601 0.1356713 0.045503"/></geometry></collision>
  </link>
  <link name="robot_link_3">
    <collision><origin xyz="-0.0742294 -0.0000084 0.0000225" rpy="0 0 0"/><geometry><box size="0.004735 0.1165235 0.0520172"/></geometry></collision>
    <collision><origin xyz="-0.0696944 -0.0000071 0.0000609" rpy="0 0 0"/><geometry><box size="0.004735 0.1215145 0.0725584"/></geometry></collision>
    <collision><origin xyz="-0.0651593 -0.0000058 0.0002469" rpy="0 0 0"/><geometry><box size="0.004735 0.1265055 0.0877594"/></geometry></collision>
    <collision><origin xyz="-0.0606243 -0.0000045 0.0005532" rpy="0 0 0"/><geometry><box size="0.004735 0.1314965 0.100197"/></geometry></collision>
    <collision><origin xyz="0.0051338 0 0.0079908" rpy="0 0 0"/><geometry><box size="0.1271811 0.1351982 0.169194"/></geometry></collision>
    <collision><origin xyz="0.0761828 0.0000134 0.0236109" rpy="0 0 0"/><geometry><box size="0.0153168 0.1277743 0.1379539"/></geometry></collision>
    <collision><origin xyz="0.0912996 0.0000302 0.0284949" rpy="0 0 0"/><geometry><box size="0.0153168 0.1195415 0.1264617"/></geometry></collision>
    <collision><origin xyz="0.103393 0.000047 0.0327616" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.0599208" length="0.0092701"/></geometry></collision>
    <collision><origin xyz="0.1101956 0.0000509 0.0350527" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.0535788" length="0.004735"/></geometry></collision>
    <collision><origin xyz="0.1147306 0.0000254 0.0350206" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.0493362" length="0.004735"/></geometry></collision>
  </link>
  <link name="robot_link_4">
    <collision><origin xyz="0.285801 -0.000594 0.00109" rpy="0 0 0"/><geometry><box size="0.36161 0.1192651 0.1138517"/></geometry></collision>
    <collision><origin xyz="0.2333189 -0.004784 0.0599453" rpy="0 0 0"/><geometry><box size="0.213394 0.0846592 0.004259"/></geometry></collision>
    <collision><origin xyz="0.2324734 -0.0062428 0.0640043" rpy="0 0 0"/><geometry><box size="0.1698391 0.0781914 0.004259"/></geometry></collision>
    <collision><origin xyz="0.2316278 -0.0059992 0.0680633" rpy="0 0 0"/><geometry><box size="0.1262842 0.0683187 0.004259"/></geometry></collision>
    <collision><origin xyz="0.2338809 -0.0002103 0.0721223" rpy="0 0 0"/><geometry><box size="0.0765321 0.0473556 0.004259"/></geometry></collision>
  </link>
  <link name="material_feeder_mount_point"/>
  <link name="robot_link_5">
    <collision><origin xyz="0.0197928 -0.0002502 -0.0000115" rpy="0 0 0"/><geometry><box size="0.1192009 0.078699 0.0796039"/></geometry></collision>
  </link>
  <link name="material_feeder_material_feeder">
    <collision><origin xyz="-0.0053153 0.001 0.0029766" rpy="0 0 0"/><geometry><box size="0.0743306 0.0569531 0.0061531"/></geometry></collision>
    <collision><origin xyz="-0.0106306 0.001 0.0089297" rpy="0 0 0"/><geometry><box size="0.0849612 0.0629062 0.0061531"/></geometry></collision>
    <collision><origin xyz="-0.0159459 0.001 0.0148828" rpy="0 0 0"/><geometry><box size="0.0955917 0.0688594 0.0061531"/></geometry></collision>
    <collision><origin xyz="-0.0212612 0.001 0.0208359" rpy="0 0 0"/><geometry><box size="0.1062223 0.0748125 0.0061531"/></geometry></collision>
    <collision><origin xyz="-0.0265765 0.001 0.0267891" rpy="0 0 0"/><geometry><box size="0.1168529 0.0807656 0.0061531"/></geometry></collision>
    <collision><origin xyz="-0.0318917 0.001 0.0327422" rpy="0 0 0"/><geometry><box size="0.1274835 0.0867188 0.0061531"/></geometry></collision>
    <collision><origin xyz="-0.0425223 0.001 0.0416719" rpy="0 0 0"/><geometry><box size="0.1487446 0.098625 0.0121063"/></geometry></collision>
    <collision><origin xyz="-0.0531529 0.001 0.0535781" rpy="0 0 0"/><geometry><box size="0.1700058 0.1105313 0.0121063"/></geometry></collision>
    <collision><origin xyz="-0.0637835 0.001 0.0654844" rpy="0 0 0"/><geometry><box size="0.191267 0.1224375 0.0121063"/></geometry></collision>
    <collision><origin xyz="-0.0744141 0.001 0.0773906" rpy="0 0 0"/><geometry><box size="0.2125281 0.1343438 0.0121062"/></geometry></collision>
    <collision><origin xyz="-0.0850446 0.001 0.0892969" rpy="0 0 0"/><geometry><box size="0.2337893 0.14625 0.0121063"/></geometry></collision>
    <collision><origin xyz="-0.15875 0.001 0.238125" rpy="0 0 0"/><geometry><box size="0.3812 0.2288 0.28595"/></geometry></collision>
  </link>
  <link name="robot_link_6">
    <collision><origin xyz="-0.0067566 0 -0.0000114" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.0200997" length="0.0136998"/></geometry></collision>
  </link>
  <link name="robot_tool0"/>
  <link name="eef_base_link">
    <collision><origin xyz="-0.0710862 0.006384 0.0673286" rpy="0 0 0"/><geometry><box size="0.2155104 0.0620544 0.1338709"/></geometry></collision>
    <collision><origin xyz="0.039069 0.006384 0.0718129" rpy="0 0 0"/><geometry><box size="0.0052 0.0620544 0.1249023"/></geometry></collision>
    <collision><origin xyz="0.044069 0.006384 0.0742738" rpy="0 0 0"/><geometry><box size="0.0052 0.0620544 0.1199805"/></geometry></collision>
    <collision><origin xyz="0.049069 0.006384 0.0767347" rpy="0 0 0"/><geometry><box size="0.0052 0.0620544 0.1150586"/></geometry></collision>
    <collision><origin xyz="0.054069 0.006384 0.0791957" rpy="0 0 0"/><geometry><box size="0.0052 0.0620544 0.1101368"/></geometry></collision>
    <collision><origin xyz="0.059069 0.006384 0.0816566" rpy="0 0 0"/><geometry><box size="0.0052 0.0620544 0.1052149"/></geometry></collision>
    <collision><origin xyz="0.064069 0.006384 0.0841175" rpy="0 0 0"/><geometry><box size="0.0052 0.0620544 0.1002931"/></geometry></collision>
    <collision><origin xyz="0.069069 0.006384 0.0865784" rpy="0 0 0"/><geometry><box size="0.0052 0.0620544 0.0953712"/></geometry></collision>
    <collision><origin xyz="0.074069 0.006384 0.0890394" rpy="0 0 0"/><geometry><box size="0.0052 0.0620544 0.0904494"/></geometry></collision>
    <collision><origin xyz="0.079069 0.006384 0.0915003" rpy="0 0 0"/><geometry><box size="0.0052 0.0620544 0.0855275"/></geometry></collision>
    <collision><origin xyz="0.084069 0.0065436 0.0939612" rpy="0 0 0"/><geometry><box size="0.0052 0.0601937 0.0806056"/></geometry></collision>
    <collision><origin xyz="0.089069 0.0067894 0.0964222" rpy="0 0 0"/><geometry><box size="0.0052 0.0573267 0.0756838"/></geometry></collision>
    <collision><origin xyz="0.094069 0.0070352 0.0988831" rpy="0 0 0"/><geometry><box size="0.0052 0.0544598 0.0707619"/></geometry></collision>
    <collision><origin xyz="0.097819 0.0072811 0.101344" rpy="0 0 0"/><geometry><box size="0.0027 0.0515928 0.0658401"/></geometry></collision>
    <collision><origin xyz="0.100319 0.007404 0.1025745" rpy="0 0 0"/><geometry><box size="0.0027 0.0501593 0.0633791"/></geometry></collision>
    <collision><origin xyz="0.102819 0.0075269 0.1038049" rpy="0 0 0"/><geometry><box size="0.0027 0.0487258 0.0609182"/></geometry></collision>
    <collision><origin xyz="0.105319 0.0076498 0.1050354" rpy="0 0 0"/><geometry><box size="0.0027 0.0472923 0.0584573"/></geometry></collision>
    <collision><origin xyz="0.107819 0.0077727 0.1062659" rpy="0 0 0"/><geometry><box size="0.0027 0.0458588 0.0559964"/></geometry></collision>
    <collision><origin xyz="0.110319 0.0078956 0.1074963" rpy="0 0 0"/><geometry><box size="0.0027 0.0444254 0.0535354"/></geometry></collision>
    <collision><origin xyz="0.112819 0.0080186 0.1087268" rpy="0 0 0"/><geometry><box size="0.0027 0.0429919 0.0510745"/></geometry></collision>
    <collision><origin xyz="0.115319 0.0081415 0.1099573" rpy="0 0 0"/><geometry><box size="0.0027 0.0415584 0.0486136"/></geometry></collision>
    <collision><origin xyz="0.117069 0.0081434 0.1103008" rpy="0 0 0"/><geometry><box size="0.0012 0.039367 0.0443788"/></geometry></collision>
    <collision><origin xyz="0.118069 0.008117 0.1102388" rpy="0 0 0"/><geometry><box size="0.0012 0.0383201 0.0422861"/></geometry></collision>
    <collision><origin xyz="0.119069 0.0080905 0.1101768" rpy="0 0 0"/><geometry><box size="0.0012 0.0372732 0.0401934"/></geometry></collision>
    <collision><origin xyz="0.120069 0.0080641 0.1101149" rpy="0 0 0"/><geometry><box size="0.0012 0.0362263 0.0381007"/></geometry></collision>
    <collision><origin xyz="0.121069 0.0080377 0.1100529" rpy="0 0 0"/><geometry><box size="0.0012 0.0351793 0.036008"/></geometry></collision>
    <collision><origin xyz="0.122069 0.0080112 0.1099909" rpy="0 0 0"/><geometry><box size="0.0012 0.0341324 0.0339153"/></geometry></collision>
    <collision><origin xyz="0.123069 0.0079848 0.1099289" rpy="0 0 0"/><geometry><box size="0.0012 0.0330855 0.0318226"/></geometry></collision>
    <collision><origin xyz="0.124069 0.0079584 0.109867" rpy="0 0 0"/><geometry><box size="0.0012 0.0320386 0.0297299"/></geometry></collision>
    <collision><origin xyz="0.125069 0.007932 0.109805" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.0163305" length="0.0012"/></geometry></collision>
    <collision><origin xyz="0.126069 0.0079055 0.109743" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.0151287" length="0.0012"/></geometry></collision>
    <collision><origin xyz="0.127069 0.0078791 0.109681" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.0144603" length="0.0012"/></geometry></collision>
    <collision><origin xyz="0.128069 0.0079162 0.109619" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.013439" length="0.0012"/></geometry></collision>
    <collision><origin xyz="0.129069 0.0079974 0.1095571" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.0120908" length="0.0012"/></geometry></collision>
    <collision><origin xyz="0.130069 0.0080786 0.1094951" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.0107426" length="0.0012"/></geometry></collision>
    <collision><origin xyz="0.130819 0.0081599 0.1094331" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.0093944" length="0.0007"/></geometry></collision>
    <collision><origin xyz="0.131319 0.0082005 0.1094021" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.0087203" length="0.0007"/></geometry></collision>
    <collision><origin xyz="0.131819 0.0082411 0.1093711" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.0080462" length="0.0007"/></geometry></collision>
    <collision><origin xyz="0.132319 0.0082817 0.1093401" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.0073721" length="0.0007"/></geometry></collision>
    <collision><origin xyz="0.132819 0.0083223 0.1093091" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.006698" length="0.0007"/></geometry></collision>
    <collision><origin xyz="0.133319 0.0083629 0.1092782" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.006024" length="0.0007"/></geometry></collision>
    <collision><origin xyz="0.133819 0.0084035 0.1092472" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.0053499" length="0.0007"/></geometry></collision>
    <collision><origin xyz="0.134319 0.0084441 0.1092162" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.0046758" length="0.0007"/></geometry></collision>
    <collision><origin xyz="0.134819 0.0084847 0.1091852" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.0040017" length="0.0007"/></geometry></collision>
    <collision><origin xyz="0.135319 0.0085253 0.1091542" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.0033276" length="0.0007"/></geometry></collision>
    <collision><origin xyz="0.135819 0.008566 0.1091232" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.0026535" length="0.0007"/></geometry></collision>
    <collision><origin xyz="0.1363612 0.0086066 0.1090922" rpy="0 1.570796326795 0"/><geometry><cylinder radius="0.0019794" length="0.0007845"/></geometry></collision>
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
