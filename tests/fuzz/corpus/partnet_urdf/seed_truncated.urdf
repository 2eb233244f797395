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
  <link name