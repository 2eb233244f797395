<?xml version="1.0"?>
<robot name="fuzz_object">
  <link name="base"/>
  <link name="link_0">
    <visual name="door"><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/door.obj"/></geometry></visual>
    <visual name="handle"><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/handle.obj"/></geometry></visual>
    <collision><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/door.obj"/></geometry></collision>
  </link>
  <link name="link_1">
    <visual name="drawer"><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/drawer.obj"/></geometry></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.6 0.1 0.02"/></geometry></collision>
  </link>
  <link name="link_2">
    <visual name="frame"><origin xyz="0 0 0"/><geometry><mesh filename="textured_objs/body.obj"/></geometry></visual>
  </link>
  <joint name="joint_0" type="revolute">
    <origin xyz="0.45 0 -0.01"/>
    <axis xyz="0 1 0"/>
    <child link="link_0"/>
    <parent link="link_2"/>
    <limit lower="-1.57" upper="0"/>
  </joint>
  <joint name="joint_1" type="prismatic">
    <origin xyz="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <child link="link_1"/>
    <parent link="link_2"/>
    <limit lower="0" upper="0.4"/>
  </joint>
  <joint name="joint_2" type="fixed">
    <origin rpy="1.570796326794897 0 -1.570796326794897" xyz="0 0 0"/>
    <child link="link_2"/>
    <parent link="base"/>
  </joint>
</robot>

%%semantics
link_0 hinge rotation_door
link_2 static frame
%%object_json
{"scale": 1.0, "subcategory": "one_door_left"}
