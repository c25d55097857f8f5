<?xml version="1.0"?>
<!-- A small robot whose tracks are its flippers, written for flipper_rl's import tests (not taken from any
     robot's files): a massless base_link, a body box, four tracked flippers on it and no main track
     links. Each flipper reaches along its link's +y (pivot pulley r 0.1 m, tip pulley r 0.04 m 0.3 m
     out); its joint turns about the link's x, and its origin's rotation makes joint angle 0 point the
     flipper straight up, -pi/2 lay it flat (front ones forward, rear ones backward) and -pi point it
     down: the joints' -pi..0 is +-90 degrees about flat. Two cameras and an IMU; no seat. -->
<robot name="fixture_flipper_tracks">
  <link name="base_link"/>
  <link name="body">
    <inertial>
      <origin xyz="0 0 0.04"/>
      <mass value="20.0"/>
      <inertia ixx="0.17" ixy="0.0" ixz="0.0" iyy="0.62" iyz="0.0" izz="0.75"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.04"/>
      <geometry><box size="0.6 0.3 0.12"/></geometry>
    </collision>
  </link>
  <joint name="body_joint" type="fixed">
    <parent link="base_link"/>
    <child link="body"/>
  </joint>
  <link name="front_left_flipper">
    <inertial>
      <origin xyz="0 0.12 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.02" ixy="0.0" ixz="0.0" iyy="0.004" iyz="0.0" izz="0.02"/>
    </inertial>
    <collision>
      <origin rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.1" length="0.06"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0.3 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.06"/></geometry>
    </collision>
  </link>
  <joint name="front_left_flipper_joint" type="revolute">
    <parent link="base_link"/>
    <child link="front_left_flipper"/>
    <origin xyz="0.25 0.2 0.0" rpy="1.5707963267948966 0 -1.5707963267948966"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.141592653589793" upper="0" effort="50.0" velocity="2.0"/>
  </joint>
  <link name="front_right_flipper">
    <inertial>
      <origin xyz="0 0.12 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.02" ixy="0.0" ixz="0.0" iyy="0.004" iyz="0.0" izz="0.02"/>
    </inertial>
    <collision>
      <origin rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.1" length="0.06"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0.3 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.06"/></geometry>
    </collision>
  </link>
  <joint name="front_right_flipper_joint" type="revolute">
    <parent link="base_link"/>
    <child link="front_right_flipper"/>
    <origin xyz="0.25 -0.2 0.0" rpy="1.5707963267948966 0 -1.5707963267948966"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.141592653589793" upper="0" effort="50.0" velocity="2.0"/>
  </joint>
  <link name="rear_left_flipper">
    <inertial>
      <origin xyz="0 0.12 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.02" ixy="0.0" ixz="0.0" iyy="0.004" iyz="0.0" izz="0.02"/>
    </inertial>
    <collision>
      <origin rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.1" length="0.06"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0.3 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.06"/></geometry>
    </collision>
  </link>
  <joint name="rear_left_flipper_joint" type="revolute">
    <parent link="base_link"/>
    <child link="rear_left_flipper"/>
    <origin xyz="-0.25 0.2 0.0" rpy="1.5707963267948966 0 1.5707963267948966"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.141592653589793" upper="0" effort="50.0" velocity="2.0"/>
  </joint>
  <link name="rear_right_flipper">
    <inertial>
      <origin xyz="0 0.12 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.02" ixy="0.0" ixz="0.0" iyy="0.004" iyz="0.0" izz="0.02"/>
    </inertial>
    <collision>
      <origin rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.1" length="0.06"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0.3 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.06"/></geometry>
    </collision>
  </link>
  <joint name="rear_right_flipper_joint" type="revolute">
    <parent link="base_link"/>
    <child link="rear_right_flipper"/>
    <origin xyz="-0.25 -0.2 0.0" rpy="1.5707963267948966 0 1.5707963267948966"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.141592653589793" upper="0" effort="50.0" velocity="2.0"/>
  </joint>
  <link name="front_camera_link">
    <inertial><mass value="0.1"/><inertia ixx="0.0001" ixy="0.0" ixz="0.0" iyy="0.0001" iyz="0.0" izz="0.0001"/></inertial>
  </link>
  <joint name="front_camera_link_joint" type="fixed">
    <parent link="base_link"/>
    <child link="front_camera_link"/>
    <origin xyz="0.3 0 0.15" rpy="0 0 0"/>
  </joint>
  <link name="rear_camera_link">
    <inertial><mass value="0.1"/><inertia ixx="0.0001" ixy="0.0" ixz="0.0" iyy="0.0001" iyz="0.0" izz="0.0001"/></inertial>
  </link>
  <joint name="rear_camera_link_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rear_camera_link"/>
    <origin xyz="-0.3 0 0.15" rpy="0 0 3.141592653589793"/>
  </joint>
  <link name="imu_link">
    <inertial><mass value="0.1"/><inertia ixx="0.0001" ixy="0.0" ixz="0.0" iyy="0.0001" iyz="0.0" izz="0.0001"/></inertial>
  </link>
  <joint name="imu_link_joint" type="fixed">
    <parent link="base_link"/>
    <child link="imu_link"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
  </joint>
</robot>
