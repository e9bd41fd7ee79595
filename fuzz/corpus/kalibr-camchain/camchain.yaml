cam0:
  camera_model: ds
  distortion_model: none
  distortion_coeffs: []
  intrinsics: [-0.2, 0.59, 220.0, 220.0, 399.5, 383.5]
  resolution: [800, 768]
cam1:
  T_cn_cnm1:
  - [0.0, 0.0, -1.0, 0.0]
  - [0.0, 1.0, 0.0, 0.0]
  - [1.0, 0.0, 0.0, -0.3]
  - [0.0, 0.0, 0.0, 1.0]
  camera_model: eucm
  distortion_model: none
  intrinsics: [0.62, 1.05, 215.0, 214.0, 399.0, 383.0]
  resolution: [800, 768]
cam2:
  T_cn_cnm1:
  - [0.0, 0.0, -1.0, 0.0]
  - [0.0, 1.0, 0.0, 0.0]
  - [1.0, 0.0, 0.0, -0.3]
  - [0.0, 0.0, 0.0, 1.0]
  camera_model: pinhole
  distortion_model: equidistant
  distortion_coeffs: [0.01, -0.002, 0.0005, -0.0001]
  intrinsics: [190.0, 189.0, 400.2, 383.7]
  resolution: [800, 768]
cam3:
  T_cn_cnm1:
  - [0.0, 0.0, -1.0, 0.0]
  - [0.0, 1.0, 0.0, 0.0]
  - [1.0, 0.0, 0.0, -0.3]
  - [0.0, 0.0, 0.0, 1.0]
  camera_model: omni
  distortion_model: radtan
  distortion_coeffs: [0.0, 0.0, 0.0, 0.0]
  intrinsics: [1.2, 400.0, 400.0, 399.5, 383.5]
  resolution: [800, 768]
  max_fov: 200.0
