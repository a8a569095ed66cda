<?xml version="1.0"?>
<!-- Unitree H1, written by robots/generate.py from robots/h1/README.md figures -->
<robot name="h1">
  <link name="pelvis">
    <inertial>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <mass value="5.983"/>
      <inertia ixx="0.0236827083333333" ixy="0" ixz="0" iyy="0.00747875" iyz="0" izz="0.0236827083333333"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.05" rpy="-1.5707963267949 0 0"/>
      <geometry><capsule radius="0.05" length="0.2"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.05" rpy="-1.5707963267949 0 0"/>
      <geometry><capsule radius="0.05" length="0.2"/></geometry>
    </collision>
  </link>
  <link name="torso_link">
    <inertial>
      <origin xyz="0.00493648504890687 0 0.320925860158426" rpy="0 0 0"/>
      <mass value="17.789"/>
      <inertia ixx="0.729065134232466" ixy="0" ixz="-0.0315321431800805" iyy="0.707501483241846" iyz="0" izz="0.0829065459131405"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><box size="0.14 0.2 0.44"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><box size="0.14 0.2 0.44"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.05 0 0.64" rpy="0 0 0"/>
      <geometry><capsule radius="0.06" length="0.0800000000000001"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.05 0 0.64" rpy="0 0 0"/>
      <geometry><capsule radius="0.06" length="0.0800000000000001"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.045 0 0.68" rpy="0 0 0"/>
      <geometry><sphere radius="0.073"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.045 0 0.68" rpy="0 0 0"/>
      <geometry><sphere radius="0.073"/></geometry>
    </collision>
  </link>
  <link name="head_link">
  </link>
  <link name="imu_link">
  </link>
  <link name="left_hip_yaw_link">
    <inertial>
      <origin xyz="-0.067 0 0" rpy="0 0 0"/>
      <mass value="2.965"/>
      <inertia ixx="0.00387920833333333" ixy="0" ixz="0" iyy="0.00387920833333333" iyz="0" izz="0.005337"/>
    </inertial>
    <visual>
      <origin xyz="-0.067 0 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder radius="0.06" length="0.07"/></geometry>
    </visual>
    <collision>
      <origin xyz="-0.067 0 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder radius="0.06" length="0.07"/></geometry>
    </collision>
  </link>
  <link name="left_hip_roll_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.715"/>
      <inertia ixx="0.00339375" ixy="0" ixz="0" iyy="0.002511375" iyz="0" izz="0.002511375"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.02 0" rpy="1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.05" length="0.06"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 -0.02 0" rpy="1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.05" length="0.06"/></geometry>
    </collision>
  </link>
  <link name="left_hip_pitch_link">
    <inertial>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <mass value="4.953"/>
      <inertia ixx="0.05599985625" ixy="0" ixz="0" iyy="0.05599985625" iyz="0" izz="0.0050149125"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.19" rpy="0 -0.0949517063427563 0"/>
      <geometry><capsule radius="0.03" length="0.42190046219458"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.19" rpy="0 -0.0949517063427563 0"/>
      <geometry><capsule radius="0.03" length="0.42190046219458"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.02 0 -0.19" rpy="0 0 0"/>
      <geometry><capsule radius="0.03" length="0.42"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.02 0 -0.19" rpy="0 0 0"/>
      <geometry><capsule radius="0.03" length="0.42"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 -0.07 0" rpy="1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.05" length="0.04"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 -0.07 0" rpy="1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.05" length="0.04"/></geometry>
    </collision>
  </link>
  <link name="left_knee_link">
    <inertial>
      <origin xyz="0.0129478138222849 0 -0.170028208744711" rpy="0 0 0"/>
      <mass value="2.824"/>
      <inertia ixx="0.0236766885850072" ixy="0" ixz="0.00109590734481709" iyy="0.0239345491367289" iyz="0" izz="0.00207633333028302"/>
    </inertial>
    <visual>
      <origin xyz="0.02 0 -0.2" rpy="0 0 0"/>
      <geometry><capsule radius="0.025" length="0.4"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.02 0 -0.2" rpy="0 0 0"/>
      <geometry><capsule radius="0.025" length="0.4"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 -0.115" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.115" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <link name="left_ankle_link">
    <inertial>
      <origin xyz="0.0525 0 -0.056" rpy="0 0 0"/>
      <mass value="0.725"/>
      <inertia ixx="0.000343408333333333" ixy="0" ixz="0" iyy="0.00253707708333333" iyz="0" izz="0.00278575208333333"/>
    </inertial>
    <visual>
      <origin xyz="-0.0075 0 -0.0505" rpy="0 1.37340076694502 0"/>
      <geometry><capsule radius="0.014" length="0.0560892146495206"/></geometry>
    </visual>
    <collision>
      <origin xyz="-0.0075 0 -0.0505" rpy="0 1.37340076694502 0"/>
      <geometry><capsule radius="0.014" length="0.0560892146495206"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.0675 0 -0.0505" rpy="0 -1.45552020082394 0"/>
      <geometry><capsule radius="0.014" length="0.0956347217280419"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.0675 0 -0.0505" rpy="0 -1.45552020082394 0"/>
      <geometry><capsule radius="0.014" length="0.0956347217280419"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.14 0 -0.056" rpy="-1.5707963267949 0 0"/>
      <geometry><capsule radius="0.014" length="0.06"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.14 0 -0.056" rpy="-1.5707963267949 0 0"/>
      <geometry><capsule radius="0.014" length="0.06"/></geometry>
    </collision>
  </link>
  <link name="left_shoulder_pitch_link">
    <inertial>
      <origin xyz="0 0.05 0" rpy="0 0 0"/>
      <mass value="1.142"/>
      <inertia ixx="0.00073088" ixy="0" ixz="0" iyy="0.00073088" iyz="0" izz="0.00073088"/>
    </inertial>
  </link>
  <link name="left_shoulder_roll_link">
    <inertial>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <mass value="0.852"/>
      <inertia ixx="0.00054528" ixy="0" ixz="0" iyy="0.00054528" iyz="0" izz="0.00054528"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.03 -0.006" rpy="-1.23412150740817 0 0"/>
      <geometry><capsule radius="0.04" length="0.0847584804016684"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 -0.03 -0.006" rpy="-1.23412150740817 0 0"/>
      <geometry><capsule radius="0.04" length="0.0847584804016684"/></geometry>
    </collision>
  </link>
  <link name="left_shoulder_yaw_link">
    <inertial>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <mass value="0.862"/>
      <inertia ixx="0.00899353333333333" ixy="0" ixz="0" iyy="0.00899353333333333" iyz="0" izz="0.0003879"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><capsule radius="0.03" length="0.35"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><capsule radius="0.03" length="0.35"/></geometry>
    </collision>
  </link>
  <link name="left_elbow_link">
    <inertial>
      <origin xyz="0.17009312925048 0 -0.00911213192413286" rpy="0 0 0"/>
      <mass value="0.745"/>
      <inertia ixx="0.000259597096660025" ixy="0" ixz="0.000132002359387549" iyy="0.00645335205919174" iyz="0" izz="0.00644628050422455"/>
    </inertial>
    <visual>
      <origin xyz="0.14 0 -0.0075" rpy="0 -1.51727605833558 0"/>
      <geometry><capsule radius="0.025" length="0.280401497856199"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.14 0 -0.0075" rpy="0 -1.51727605833558 0"/>
      <geometry><capsule radius="0.025" length="0.280401497856199"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.28 0 -0.015" rpy="0 0 0"/>
      <geometry><sphere radius="0.033"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.28 0 -0.015" rpy="0 0 0"/>
      <geometry><sphere radius="0.033"/></geometry>
    </collision>
  </link>
  <link name="left_sole_link">
  </link>
  <link name="left_hand_link">
  </link>
  <link name="right_hip_yaw_link">
    <inertial>
      <origin xyz="-0.067 0 0" rpy="0 0 0"/>
      <mass value="2.965"/>
      <inertia ixx="0.00387920833333333" ixy="0" ixz="0" iyy="0.00387920833333333" iyz="0" izz="0.005337"/>
    </inertial>
    <visual>
      <origin xyz="-0.067 0 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder radius="0.06" length="0.07"/></geometry>
    </visual>
    <collision>
      <origin xyz="-0.067 0 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder radius="0.06" length="0.07"/></geometry>
    </collision>
  </link>
  <link name="right_hip_roll_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.715"/>
      <inertia ixx="0.00339375" ixy="0" ixz="0" iyy="0.002511375" iyz="0" izz="0.002511375"/>
    </inertial>
    <visual>
      <origin xyz="0 0.02 0" rpy="-1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.05" length="0.06"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0.02 0" rpy="-1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.05" length="0.06"/></geometry>
    </collision>
  </link>
  <link name="right_hip_pitch_link">
    <inertial>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <mass value="4.953"/>
      <inertia ixx="0.05599985625" ixy="0" ixz="0" iyy="0.05599985625" iyz="0" izz="0.0050149125"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.19" rpy="0 -0.0949517063427563 0"/>
      <geometry><capsule radius="0.03" length="0.42190046219458"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.19" rpy="0 -0.0949517063427563 0"/>
      <geometry><capsule radius="0.03" length="0.42190046219458"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.02 0 -0.19" rpy="0 0 0"/>
      <geometry><capsule radius="0.03" length="0.42"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.02 0 -0.19" rpy="0 0 0"/>
      <geometry><capsule radius="0.03" length="0.42"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0.07 0" rpy="-1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.05" length="0.04"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0.07 0" rpy="-1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.05" length="0.04"/></geometry>
    </collision>
  </link>
  <link name="right_knee_link">
    <inertial>
      <origin xyz="0.0129478138222849 0 -0.170028208744711" rpy="0 0 0"/>
      <mass value="2.824"/>
      <inertia ixx="0.0236766885850072" ixy="0" ixz="0.00109590734481709" iyy="0.0239345491367289" iyz="0" izz="0.00207633333028302"/>
    </inertial>
    <visual>
      <origin xyz="0.02 0 -0.2" rpy="0 0 0"/>
      <geometry><capsule radius="0.025" length="0.4"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.02 0 -0.2" rpy="0 0 0"/>
      <geometry><capsule radius="0.025" length="0.4"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 -0.115" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.115" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <link name="right_ankle_link">
    <inertial>
      <origin xyz="0.0525 0 -0.056" rpy="0 0 0"/>
      <mass value="0.725"/>
      <inertia ixx="0.000343408333333333" ixy="0" ixz="0" iyy="0.00253707708333333" iyz="0" izz="0.00278575208333333"/>
    </inertial>
    <visual>
      <origin xyz="-0.0075 0 -0.0505" rpy="0 1.37340076694502 0"/>
      <geometry><capsule radius="0.014" length="0.0560892146495206"/></geometry>
    </visual>
    <collision>
      <origin xyz="-0.0075 0 -0.0505" rpy="0 1.37340076694502 0"/>
      <geometry><capsule radius="0.014" length="0.0560892146495206"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.0675 0 -0.0505" rpy="0 -1.45552020082394 0"/>
      <geometry><capsule radius="0.014" length="0.0956347217280419"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.0675 0 -0.0505" rpy="0 -1.45552020082394 0"/>
      <geometry><capsule radius="0.014" length="0.0956347217280419"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.14 0 -0.056" rpy="1.5707963267949 0 0"/>
      <geometry><capsule radius="0.014" length="0.06"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.14 0 -0.056" rpy="1.5707963267949 0 0"/>
      <geometry><capsule radius="0.014" length="0.06"/></geometry>
    </collision>
  </link>
  <link name="right_shoulder_pitch_link">
    <inertial>
      <origin xyz="0 -0.05 0" rpy="0 0 0"/>
      <mass value="1.142"/>
      <inertia ixx="0.00073088" ixy="0" ixz="0" iyy="0.00073088" iyz="0" izz="0.00073088"/>
    </inertial>
  </link>
  <link name="right_shoulder_roll_link">
    <inertial>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <mass value="0.852"/>
      <inertia ixx="0.00054528" ixy="0" ixz="0" iyy="0.00054528" iyz="0" izz="0.00054528"/>
    </inertial>
    <visual>
      <origin xyz="0 0.03 -0.006" rpy="1.23412150740817 0 0"/>
      <geometry><capsule radius="0.04" length="0.0847584804016684"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0.03 -0.006" rpy="1.23412150740817 0 0"/>
      <geometry><capsule radius="0.04" length="0.0847584804016684"/></geometry>
    </collision>
  </link>
  <link name="right_shoulder_yaw_link">
    <inertial>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <mass value="0.862"/>
      <inertia ixx="0.00899353333333333" ixy="0" ixz="0" iyy="0.00899353333333333" iyz="0" izz="0.0003879"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><capsule radius="0.03" length="0.35"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><capsule radius="0.03" length="0.35"/></geometry>
    </collision>
  </link>
  <link name="right_elbow_link">
    <inertial>
      <origin xyz="0.17009312925048 0 -0.00911213192413286" rpy="0 0 0"/>
      <mass value="0.745"/>
      <inertia ixx="0.000259597096660025" ixy="0" ixz="0.000132002359387549" iyy="0.00645335205919174" iyz="0" izz="0.00644628050422455"/>
    </inertial>
    <visual>
      <origin xyz="0.14 0 -0.0075" rpy="0 -1.51727605833558 0"/>
      <geometry><capsule radius="0.025" length="0.280401497856199"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.14 0 -0.0075" rpy="0 -1.51727605833558 0"/>
      <geometry><capsule radius="0.025" length="0.280401497856199"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.28 0 -0.015" rpy="0 0 0"/>
      <geometry><sphere radius="0.033"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.28 0 -0.015" rpy="0 0 0"/>
      <geometry><sphere radius="0.033"/></geometry>
    </collision>
  </link>
  <link name="right_sole_link">
  </link>
  <link name="right_hand_link">
  </link>
  <joint name="torso_joint" type="revolute">
    <parent link="pelvis"/>
    <child link="torso_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.35" upper="2.35" effort="200" velocity="23"/>
  </joint>
  <joint name="head_joint" type="fixed">
    <parent link="torso_link"/>
    <child link="head_link"/>
    <origin xyz="0.045 0 0.68" rpy="0 0 0"/>
  </joint>
  <joint name="imu_joint" type="fixed">
    <parent link="torso_link"/>
    <child link="imu_link"/>
    <origin xyz="-0.04452 -0.01891 0.27756" rpy="0 0 0"/>
  </joint>
  <joint name="left_hip_yaw_joint" type="revolute">
    <parent link="pelvis"/>
    <child link="left_hip_yaw_link"/>
    <origin xyz="0 0.0875 -0.1742" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.43" upper="0.43" effort="200" velocity="23"/>
  </joint>
  <joint name="left_hip_roll_joint" type="revolute">
    <parent link="left_hip_yaw_link"/>
    <child link="left_hip_roll_link"/>
    <origin xyz="0.039468 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.43" upper="0.43" effort="200" velocity="23"/>
  </joint>
  <joint name="left_hip_pitch_joint" type="revolute">
    <parent link="left_hip_roll_link"/>
    <child link="left_hip_pitch_link"/>
    <origin xyz="0 0.11536 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="2.53" effort="200" velocity="23"/>
  </joint>
  <joint name="left_knee_joint" type="revolute">
    <parent link="left_hip_pitch_link"/>
    <child link="left_knee_link"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.26" upper="2.05" effort="300" velocity="14"/>
  </joint>
  <joint name="left_ankle_joint" type="revolute">
    <parent link="left_knee_link"/>
    <child link="left_ankle_link"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.87" upper="0.52" effort="40" velocity="9"/>
  </joint>
  <joint name="left_sole_joint" type="fixed">
    <parent link="left_ankle_link"/>
    <child link="left_sole_link"/>
    <origin xyz="0 0 -0.07" rpy="0 0 0"/>
  </joint>
  <joint name="left_shoulder_pitch_joint" type="revolute">
    <parent link="torso_link"/>
    <child link="left_shoulder_pitch_link"/>
    <origin xyz="0.0055 0.15535 0.42999" rpy="0.43633 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.87" upper="2.87" effort="40" velocity="9"/>
  </joint>
  <joint name="left_shoulder_roll_joint" type="revolute">
    <parent link="left_shoulder_pitch_link"/>
    <child link="left_shoulder_roll_link"/>
    <origin xyz="-0.0055 0.0565 -0.0165" rpy="-0.43633 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.34" upper="3.11" effort="40" velocity="9"/>
  </joint>
  <joint name="left_shoulder_yaw_joint" type="revolute">
    <parent link="left_shoulder_roll_link"/>
    <child link="left_shoulder_yaw_link"/>
    <origin xyz="0 0 -0.1343" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.3" upper="4.45" effort="18" velocity="20"/>
  </joint>
  <joint name="left_elbow_joint" type="revolute">
    <parent link="left_shoulder_yaw_link"/>
    <child link="left_elbow_link"/>
    <origin xyz="0.0185 0 -0.198" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.25" upper="2.61" effort="18" velocity="20"/>
  </joint>
  <joint name="left_hand_joint" type="fixed">
    <parent link="left_elbow_link"/>
    <child link="left_hand_link"/>
    <origin xyz="0.28 0 -0.015" rpy="0 0 0"/>
  </joint>
  <joint name="right_hip_yaw_joint" type="revolute">
    <parent link="pelvis"/>
    <child link="right_hip_yaw_link"/>
    <origin xyz="0 -0.0875 -0.1742" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.43" upper="0.43" effort="200" velocity="23"/>
  </joint>
  <joint name="right_hip_roll_joint" type="revolute">
    <parent link="right_hip_yaw_link"/>
    <child link="right_hip_roll_link"/>
    <origin xyz="0.039468 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.43" upper="0.43" effort="200" velocity="23"/>
  </joint>
  <joint name="right_hip_pitch_joint" type="revolute">
    <parent link="right_hip_roll_link"/>
    <child link="right_hip_pitch_link"/>
    <origin xyz="0 -0.11536 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="2.53" effort="200" velocity="23"/>
  </joint>
  <joint name="right_knee_joint" type="revolute">
    <parent link="right_hip_pitch_link"/>
    <child link="right_knee_link"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.26" upper="2.05" effort="300" velocity="14"/>
  </joint>
  <joint name="right_ankle_joint" type="revolute">
    <parent link="right_knee_link"/>
    <child link="right_ankle_link"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.87" upper="0.52" effort="40" velocity="9"/>
  </joint>
  <joint name="right_sole_joint" type="fixed">
    <parent link="right_ankle_link"/>
    <child link="right_sole_link"/>
    <origin xyz="0 0 -0.07" rpy="0 0 0"/>
  </joint>
  <joint name="right_shoulder_pitch_joint" type="revolute">
    <parent link="torso_link"/>
    <child link="right_shoulder_pitch_link"/>
    <origin xyz="0.0055 -0.15535 0.42999" rpy="-0.43633 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.87" upper="2.87" effort="40" velocity="9"/>
  </joint>
  <joint name="right_shoulder_roll_joint" type="revolute">
    <parent link="right_shoulder_pitch_link"/>
    <child link="right_shoulder_roll_link"/>
    <origin xyz="-0.0055 -0.0565 -0.0165" rpy="0.43633 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.11" upper="0.34" effort="40" velocity="9"/>
  </joint>
  <joint name="right_shoulder_yaw_joint" type="revolute">
    <parent link="right_shoulder_roll_link"/>
    <child link="right_shoulder_yaw_link"/>
    <origin xyz="0 0 -0.1343" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.45" upper="1.3" effort="18" velocity="20"/>
  </joint>
  <joint name="right_elbow_joint" type="revolute">
    <parent link="right_shoulder_yaw_link"/>
    <child link="right_elbow_link"/>
    <origin xyz="0.0185 0 -0.198" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.25" upper="2.61" effort="18" velocity="20"/>
  </joint>
  <joint name="right_hand_joint" type="fixed">
    <parent link="right_elbow_link"/>
    <child link="right_hand_link"/>
    <origin xyz="0.28 0 -0.015" rpy="0 0 0"/>
  </joint>
</robot>
