<?xml version="1.0"?>
<!-- A small tracked robot written for flipper_rl's import tests (not taken from any robot's files):
     a chassis box, two track links (a belt mesh each, a drive sprocket under the left one), four
     flipper joints on the track axles, two cameras, an IMU and a seat. The base_link origin is
     0.02 m behind the midpoint of the axles and 0.1 m below them, so that the import has to move
     every pose into the description's frame. fixture_tracker.urdf is this file expanded by xacro. -->
<robot name="fixture_tracker" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="flipper_effort" default="60.0"/>
  <xacro:property name="effort" value="$(arg flipper_effort)"/>
  <xacro:property name="half_pi" value="1.5707963267948966"/>

  <xacro:macro name="inertial" params="mass ixx iyy izz *origin">
    <inertial>
      <xacro:insert_block name="origin"/>
      <mass value="${mass}"/>
      <inertia ixx="${ixx}" ixy="0.0" ixz="0.0" iyy="${iyy}" iyz="0.0" izz="${izz}"/>
    </inertial>
  </xacro:macro>

  <link name="base_link">
    <xacro:inertial mass="30.0" ixx="0.373" iyy="1.274" izz="1.549"><origin xyz="0.02 0 0.17"/></xacro:inertial>
    <collision>
      <origin xyz="0.02 0 0.18"/>
      <geometry><box size="0.7 0.36 0.14"/></geometry>
    </collision>
  </link>

  <xacro:macro name="track" params="side y">
    <link name="${side}_track">
      <xacro:inertial mass="3.5" ixx="0.0146" iyy="0.1983" izz="0.1896"><origin xyz="0 0 0"/></xacro:inertial>
      <collision>
        <geometry><mesh filename="package://fixture_tracker/meshes/track.obj"/></geometry>
      </collision>
    </link>
    <joint name="${side}_track_joint" type="fixed">
      <parent link="base_link"/>
      <child link="${side}_track"/>
      <origin xyz="0.02 ${y} 0.1"/>
    </joint>
  </xacro:macro>
  <xacro:track side="left" y="0.25"/>
  <xacro:track side="right" y="-0.25"/>

  <link name="left_sprocket">
    <xacro:inertial mass="0.5" ixx="0.00125" iyy="0.0025" izz="0.00125"><origin xyz="0 0 0"/></xacro:inertial>
    <visual>
      <origin rpy="${half_pi} 0 0"/>
      <geometry><cylinder radius="0.1" length="0.1"/></geometry>
    </visual>
  </link>
  <joint name="left_sprocket_joint" type="continuous">
    <parent link="left_track"/>
    <child link="left_sprocket"/>
    <origin xyz="-0.3 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <!-- A flipper: pivot pulley r 0.09 m, tip pulley r 0.05 m 0.3 m out (x sign: +1 front, -1 rear).
       Its axis makes a positive angle raise the tip, as flipper_rl's flipper angles do. -->
  <xacro:macro name="flipper" params="end side sx y">
    <link name="${end}_${side}_flipper">
      <xacro:inertial mass="1.2" ixx="0.0031" iyy="0.0152" izz="0.0128"><origin xyz="${sx * 0.12} 0 0"/></xacro:inertial>
      <collision>
        <origin rpy="${half_pi} 0 0"/>
        <geometry><cylinder radius="0.09" length="0.05"/></geometry>
      </collision>
      <collision>
        <origin xyz="${sx * 0.3} 0 0" rpy="${half_pi} 0 0"/>
        <geometry><cylinder radius="0.05" length="0.05"/></geometry>
      </collision>
    </link>
    <joint name="${end}_${side}_flipper_joint" type="revolute">
      <parent link="base_link"/>
      <child link="${end}_${side}_flipper"/>
      <origin xyz="${0.02 + sx * 0.3} ${y} 0.1"/>
      <axis xyz="0 ${-sx} 0"/>
      <limit lower="-1.2" upper="1.2" effort="${effort}" velocity="1.5"/>
    </joint>
  </xacro:macro>
  <xacro:flipper end="front" side="left" sx="1" y="0.335"/>
  <xacro:flipper end="front" side="right" sx="1" y="-0.335"/>
  <xacro:flipper end="rear" side="left" sx="-1" y="0.335"/>
  <xacro:flipper end="rear" side="right" sx="-1" y="-0.335"/>

  <xacro:macro name="mounted" params="name mass xyz rpy">
    <link name="${name}">
      <xacro:inertial mass="${mass}" ixx="0.0001" iyy="0.0001" izz="0.0001"><origin xyz="0 0 0"/></xacro:inertial>
    </link>
    <joint name="${name}_joint" type="fixed">
      <parent link="base_link"/>
      <child link="${name}"/>
      <origin xyz="${xyz}" rpy="${rpy}"/>
    </joint>
  </xacro:macro>
  <!-- Cameras 20 degrees down (pitch 0.3490658503988659 rad); the rear one turned round. -->
  <xacro:mounted name="front_camera_link" mass="0.2" xyz="0.42 0 0.55" rpy="0 0.3490658503988659 0"/>
  <xacro:mounted name="rear_camera_link" mass="0.2" xyz="-0.38 0 0.55" rpy="0 0.3490658503988659 3.141592653589793"/>
  <xacro:mounted name="imu_link" mass="0.05" xyz="0.02 0 0.2" rpy="0 0 0"/>
  <xacro:mounted name="seat_link" mass="8.0" xyz="0.0 0 0.55" rpy="0 0 0"/>
</robot>
