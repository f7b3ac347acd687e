<robot name="jaco7">
  <link name="base_link">
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/base.stl" />
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/base.stl" />
      </geometry>
    </collision>
  </link>
  <link name="joint_1_link">
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/shoulder.stl" />
      </geometry>
    </visual>
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/ring_big.stl" />
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/shoulder.stl" />
      </geometry>
    </collision>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/ring_big.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_1" type="continuous">
    <parent link="base_link" />
    <child link="joint_1_link" />
    <origin xyz="0.0 0.0 0.15675" rpy="0.0 3.141592653589793 0.0" />
    <axis xyz="0 0 1" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="30" velocity="1" />
  </joint>
  <link name="joint_2_link">
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/arm_half_1.stl" />
      </geometry>
    </visual>
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/ring_big.stl" />
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/arm_half_1.stl" />
      </geometry>
    </collision>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/ring_big.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_2" type="revolute">
    <parent link="joint_1_link" />
    <child link="joint_2_link" />
    <origin xyz="0.0 0.0016 -0.11875" rpy="-1.5707963267948966 0.0 3.141592653589793" />
    <axis xyz="0 0 1" />
    <limit lower="0.820305" upper="5.46288" effort="30" velocity="1" />
  </joint>
  <link name="joint_3_link">
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/arm_half_2.stl" />
      </geometry>
    </visual>
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/ring_big.stl" />
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/arm_half_2.stl" />
      </geometry>
    </collision>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/ring_big.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_3" type="continuous">
    <parent link="joint_2_link" />
    <child link="joint_3_link" />
    <origin xyz="0.0 -0.205 0.0" rpy="-1.5707963267948966 0.0 0.0" />
    <axis xyz="0 0 1" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="30" velocity="1" />
  </joint>
  <link name="joint_4_link">
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/forearm.stl" />
      </geometry>
    </visual>
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/ring_big.stl" />
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/forearm.stl" />
      </geometry>
    </collision>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/ring_big.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_4" type="revolute">
    <parent link="joint_3_link" />
    <child link="joint_4_link" />
    <origin xyz="0.0 0.0 -0.205" rpy="1.5707963267948966 0.0 3.141592653589793" />
    <axis xyz="0 0 1" />
    <limit lower="0.523599" upper="5.75959" effort="30" velocity="1" />
  </joint>
  <link name="joint_5_link">
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/wrist_spherical_1.stl" />
      </geometry>
    </visual>
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/ring_small.stl" />
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/wrist_spherical_1.stl" />
      </geometry>
    </collision>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/ring_small.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_5" type="continuous">
    <parent link="joint_4_link" />
    <child link="joint_5_link" />
    <origin xyz="0.0 0.2073 -0.0114" rpy="-1.5707963267948966 0.0 3.141592653589793" />
    <axis xyz="0 0 1" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="30" velocity="1" />
  </joint>
  <link name="joint_6_link">
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/wrist_spherical_2.stl" />
      </geometry>
    </visual>
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/ring_small.stl" />
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/wrist_spherical_2.stl" />
      </geometry>
    </collision>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/ring_small.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_6" type="revolute">
    <parent link="joint_5_link" />
    <child link="joint_6_link" />
    <origin xyz="0.0 0.0 -0.10375" rpy="1.5707963267948966 0.0 3.141592653589793" />
    <axis xyz="0 0 1" />
    <limit lower="1.13446" upper="5.14872" effort="30" velocity="1" />
  </joint>
  <link name="joint_7_link">
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/hand_3finger.stl" />
      </geometry>
    </visual>
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/ring_small.stl" />
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/hand_3finger.stl" />
      </geometry>
    </collision>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/ring_small.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_7" type="continuous">
    <parent link="joint_6_link" />
    <child link="joint_7_link" />
    <origin xyz="0.0 0.10375 0.0" rpy="-1.5707963267948966 0.0 3.141592653589793" />
    <axis xyz="0 0 1" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="30" velocity="1" />
  </joint>
  <link name="end_effector" />
  <joint name="end_effector_joint" type="fixed">
    <parent link="joint_7_link" />
    <child link="end_effector" />
    <origin xyz="0.0 0.0 -0.16" rpy="3.141592653589793 0.0 1.5707963267948966" />
  </joint>
  <link name="finger_1_link">
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/finger_proximal.stl" />
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/finger_proximal.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_finger_1" type="fixed">
    <parent link="joint_7_link" />
    <child link="finger_1_link" />
    <origin xyz="0.00279 0.03126 -0.11467" rpy="1.7998997120190765 1.082489737681758 -1.1841709567617427" />
  </joint>
  <link name="finger_tip_1_link">
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/finger_distal.stl" />
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/finger_distal.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_finger_tip_1" type="fixed">
    <parent link="finger_1_link" />
    <child link="finger_tip_1_link" />
    <origin xyz="0.044 -0.003 0.0" rpy="0.0 -0.0 0.0" />
  </joint>
  <link name="finger_2_link">
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/finger_proximal.stl" />
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/finger_proximal.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_finger_2" type="fixed">
    <parent link="joint_7_link" />
    <child link="finger_2_link" />
    <origin xyz="0.02226 -0.02707 -0.11482" rpy="1.5707963271523058 1.0960667703307476 1.755452162147554" />
  </joint>
  <link name="finger_tip_2_link">
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/finger_distal.stl" />
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/finger_distal.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_finger_tip_2" type="fixed">
    <parent link="finger_2_link" />
    <child link="finger_tip_2_link" />
    <origin xyz="0.044 -0.003 0.0" rpy="0.0 -0.0 0.0" />
  </joint>
  <link name="finger_3_link">
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/finger_proximal.stl" />
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/finger_proximal.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_finger_3" type="fixed">
    <parent link="joint_7_link" />
    <child link="finger_3_link" />
    <origin xyz="-0.02226 -0.02707 -0.11482" rpy="1.5707963271523058 1.0960667703307476 1.386140491915814" />
  </joint>
  <link name="finger_tip_3_link">
    <visual>
      <geometry>
        <mesh filename="../meshes/jaco7/finger_distal.stl" />
      </geometry>
    </visual>
    <collision>
      <geometry>
        <mesh filename="../meshes/jaco7/finger_distal.stl" />
      </geometry>
    </collision>
  </link>
  <joint name="joint_finger_tip_3" type="fixed">
    <parent link="finger_3_link" />
    <child link="finger_tip_3_link" />
    <origin xyz="0.044 -0.003 0.0" rpy="0.0 -0.0 0.0" />
  </joint>
</robot>
