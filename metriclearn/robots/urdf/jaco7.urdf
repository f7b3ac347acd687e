<robot name="jaco7">
  <link name="base_link" />
  <link name="joint_1_link" />
  <joint name="joint_1" type="continuous">
    <parent link="base_link" />
    <child link="joint_1_link" />
    <origin xyz="0.0 0.0 0.15675" rpy="0.0 3.141592653589793 0.0" />
    <axis xyz="0 0 1" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="30" velocity="1" />
  </joint>
  <link name="joint_2_link" />
  <joint name="joint_2" type="revolute">
    <parent link="joint_1_link" />
    <child link="joint_2_link" />
    <origin xyz="0.0 0.0016 -0.11875" rpy="-1.5707963267948966 0.0 3.141592653589793" />
    <axis xyz="0 0 1" />
    <limit lower="0.820305" upper="5.46288" effort="30" velocity="1" />
  </joint>
  <link name="joint_3_link" />
  <joint name="joint_3" type="continuous">
    <parent link="joint_2_link" />
    <child link="joint_3_link" />
    <origin xyz="0.0 -0.205 0.0" rpy="-1.5707963267948966 0.0 0.0" />
    <axis xyz="0 0 1" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="30" velocity="1" />
  </joint>
  <link name="joint_4_link" />
  <joint name="joint_4" type="revolute">
    <parent link="joint_3_link" />
    <child link="joint_4_link" />
    <origin xyz="0.0 0.0 -0.205" rpy="1.5707963267948966 0.0 3.141592653589793" />
    <axis xyz="0 0 1" />
    <limit lower="0.523599" upper="5.75959" effort="30" velocity="1" />
  </joint>
  <link name="joint_5_link" />
  <joint name="joint_5" type="continuous">
    <parent link="joint_4_link" />
    <child link="joint_5_link" />
    <origin xyz="0.0 0.2073 -0.0114" rpy="-1.5707963267948966 0.0 3.141592653589793" />
    <axis xyz="0 0 1" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="30" velocity="1" />
  </joint>
  <link name="joint_6_link" />
  <joint name="joint_6" type="revolute">
    <parent link="joint_5_link" />
    <child link="joint_6_link" />
    <origin xyz="0.0 0.0 -0.10375" rpy="1.5707963267948966 0.0 3.141592653589793" />
    <axis xyz="0 0 1" />
    <limit lower="1.13446" upper="5.14872" effort="30" velocity="1" />
  </joint>
  <link name="joint_7_link" />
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
</robot>
