# corpus: a file cut short in the middle of a joint (a copy or an editor can do that)
# expect-field: joints.LF_knee.zero_offsets_rad
schema: silvia-calibration/1
robot: {name: silvia, sha256: 66877a9fbfbdacf4bc0fee5ed9775070ed10bce28648c146835d58a45d94997b}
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
