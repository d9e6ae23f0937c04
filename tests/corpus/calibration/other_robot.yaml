# corpus: a calibration of another robot
# expect-field: robot.name
schema: silvia-calibration/1
robot: {name: silvia-2, sha256: 66877a9fbfbdacf4bc0fee5ed9775070ed10bce28648c146835d58a45d94997b}
date: '2026-12-14T20:00:00Z'
operator_note: ''
routines: [stiffness]
based_on: null
joints:
  LF_hip_yaw:
    servos: [1, 2]
    zero_offsets_rad: [0.0, 0.0]
    homing_offsets_counts: [0, 0]
    torque_constants_nm_per_a: [1.615, 1.615]
  LF_hip_pitch:
    servos: [3, 4]
    zero_offsets_rad: [0.0, 0.0]
    homing_offsets_counts: [0, 0]
    torque_constants_nm_per_a: [1.615, 1.615]
  LF_knee:
    servos: [5, 6]
    zero_offsets_rad: [0.0, 0.0]
    homing_offsets_counts: [0, 0]
    torque_constants_nm_per_a: [1.615, 1.615]
    stiffness: {k_nm_per_rad: 80.0, r2: 0.9995, residual_nm: 0.01, hysteresis_nm: 0.02, points: 17, range_rad: 0.03}
  LM_hip_yaw:
    servos: [7, 8]
    zero_offsets_rad: [0.0, 0.0]
    homing_offsets_counts: [0, 0]
    torque_constants_nm_per_a: [1.615, 1.615]
  LM_hip_pitch:
    servos: [9, 10]
    zero_offsets_rad: [0.0, 0.0]
    homing_offsets_counts: [0, 0]
    torque_constants_nm_per_a: [1.615, 1.615]
  LM_knee:
    servos: [11, 12]
    zero_offsets_rad: [0.0, 0.0]
    homing_offsets_counts: [0, 0]
    torque_constants_nm_per_a: [1.615, 1.615]
  LR_hip_yaw:
    servos: [13, 14]
    zero_offsets_rad: [0.0, 0.0]
    homing_offsets_counts: [0, 0]
    torque_constants_nm_per_a: [1.615, 1.615]
  LR_hip_pitch:
    servos: [15, 16]
    zero_offsets_rad: [0.0, 0.0]
    homing_offsets_counts: [0, 0]
    torque_constants_nm_per_a: [1.615, 1.615]
  LR_knee:
    servos: [17, 18]
    zero_offsets_rad: [0.0, 0.0]
    homing_offsets_counts: [0, 0]
    torque_constants_nm_per_a: [1.615, 1.615]
  RF_hip_yaw:
    servos: [19, 20]
    zero_offsets_rad: [0.0, 0.0]
    homing_offsets_counts: [0, 0]
    torque_constants_nm_per_a: [1.615, 1.615]
  RF_hip_pitch:
    servos: [21, 22]
    zero_offsets_rad: [0.0, 0.0]
    homing_offsets_counts: [0, 0]
    torque_constants_nm_per_a: [1.615, 1.615]
  RF_knee:
    servos: [23, 24]
    zero_offsets_rad: [0.0, 0.0]
    homing_offsets_counts: [0, 0]
    torque_constants_nm_per_a: [1.615, 1.615]
  RM_hip_yaw:
    servos: [25, 26]
    zero_offsets_rad: [0.0, 0.0]
    homing_offsets_counts: [0, 0]
    torque_constants_nm_per_a: [1.615, 1.615]
  RM_hip_pitch:
    servos: [27, 28]
    zero_offsets_rad: [0.0, 0.0]
    homing_offsets_counts: [0, 0]
    torque_constants_nm_per_a: [1.615, 1.615]
  RM_knee:
    servos: [29, 30]
    zero_offsets_rad: [0.0, 0.0]
    homing_offsets_counts: [0, 0]
    torque_constants_nm_per_a: [1.615, 1.615]
  RR_hip_yaw:
    servos: [31, 32]
    zero_offsets_rad: [0.0, 0.0]
    homing_offsets_counts: [0, 0]
    torque_constants_nm_per_a: [1.615, 1.615]
  RR_hip_pitch:
    servos: [33, 34]
    zero_offsets_rad: [0.0, 0.0]
    homing_offsets_counts: [0, 0]
    torque_constants_nm_per_a: [1.615, 1.615]
  RR_knee:
    servos: [35, 36]
    zero_offsets_rad: [0.0, 0.0]
    homing_offsets_counts: [0, 0]
    torque_constants_nm_per_a: [1.615, 1.615]
