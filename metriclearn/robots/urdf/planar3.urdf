<robot name="planar3">
  <link name="base_link" />
  <link name="shoulder_link" />
  <joint name="shoulder" type="continuous">
    <parent link="base_link" />
    <child link="shoulder_link" />
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
    <axis xyz="0 0 1" />
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="30" velocity="1" />
  </joint>
  <link name="elbow_link" />
  <joint name="elbow" type="revolute">
    <parent link="shoulder_link" />
    <child link="elbow_link" />
    <origin xyz="1.0 0.0 0.0" rpy="0.0 0.0 -3.141592653589793" />
    <axis xyz="0 0 1" />
    <limit lower="0.17453292519943295" upper="6.1086523819801535" effort="30" velocity="1" />
  </joint>
  <link name="wrist_link" />
  <joint name="wrist" type="revolute">
    <parent link="elbow_link" />
    <child link="wrist_link" />
    <origin xyz="0.9 0.0 0.0" rpy="0.0 0.0 -3.141592653589793" />
    <axis xyz="0 0 1" />
    <limit lower="1.0471975511965976" upper="5.235987755982989" effort="30" velocity="1" />
  </joint>
  <link name="end_effector" />
  <joint name="end_effector_joint" type="fixed">
    <parent link="wrist_link" />
    <child link="end_effector" />
    <origin xyz="0.5 0.0 0.0" rpy="0.0 0.0 0.0" />
  </joint>
</robot>
