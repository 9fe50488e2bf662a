# Mount of the dissertation's device (ch. 6.5): PMD pico flex + BNO055 on the shank shell.
# Kalibr camchain-imucam.yaml. T_cam_imu maps IMU-frame points into the camera frame (ROS
# optical C); its rotation is the dissertation's q_CS = [-0.0123, 0.9997, 0.0213, 0.0016]
# (x, y, z, w, from its camera axes x up / y right / z forward), i.e.
# R_C_S = R_C_THESISCAM * R(q_CS)^T (vdga/conventions.py). timeshift_cam_imu = 34.9 ms
# (t_imu = t_cam + timeshift). The lever arm did not converge in the dissertation: it is
# left at zero here (unidentified). The intrinsics are nominal pico-flex-like values (the
# simulator's); a recording's own /cam_info takes precedence.
cam0:
  camera_model: pinhole
  intrinsics: [205.0, 205.0, 112.3, 85.1]
  distortion_model: radtan
  distortion_coeffs: [-0.12, 0.03, 0.0005, -0.0004]
  resolution: [224, 171]
  T_cam_imu:
  - [-0.024660591839684123, 0.9987900492319242, 0.04254753536230518, 0.0]
  - [0.9996923023477329, 0.02452427287979779, 0.003722991593574143, 0.0]
  - [0.002675039589447939, 0.04262625476167617, -0.9990875069623216, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
  timeshift_cam_imu: 0.0349
  rostopic: /depth
