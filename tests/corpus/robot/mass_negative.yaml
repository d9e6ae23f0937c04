# corpus: negative mass
# expect-field: mass
schema: silvia-robot/1
name: silvia
mass: -1.0
com: [0.0, 0.0, 0.0]
gravity: 9.81
leg_names: [LF, LM, LR, RF, RM, RR]
limits: {tau_max: 27.0, max_jt_inf: 0.9635}
toe_contact: {model: point, min_margin: 0.1}
motion: {swing_clearance_m: 0.04, joint_velocity_rad_s: 1.0, joint_acceleration_rad_s2: 4.0, min_leg_singular_value_m: 0.02}
nominal_stance:
  height: 0.21
  toe_in_mount: [0.36, 0.0, -0.21]
legs:
  LF:
    mount:
      xyz: [0.22, 0.17, 0.0]
      rpy: [0.0, 0.0, 1.570796326795]
    joints:
    - name: LF_hip_yaw
      xyz: [0.0, 0.0, 0.0]
      rpy: [0.0, 0.0, 0.0]
      axis: [0, 0, 1]
      limits: [-1.047198, 1.047198]
    - name: LF_hip_pitch
      xyz: [0.05, 0.0, 0.0]
      rpy: [0.0, 0.0, 0.0]
      axis: [0, -1, 0]
      limits: [-1.745329, 1.745329]
    - name: LF_knee
      xyz: [0.22, 0.0, 0.0]
      rpy: [0.0, 0.0, 0.0]
      axis: [0, -1, 0]
      limits: [-2.617994, 0.523599]
    toe: [0.26, 0.0, 0.0]
  LM:
    mount:
      xyz: [0.0, 0.2, 0.0]
      rpy: [0.0, 0.0, 1.570796326795]
    joints:
    - name: LM_hip_yaw
      xyz: [0.0, 0.0, 0.0]
      rpy: [0.0, 0.0, 0.0]
      axis: [0, 0, 1]
      limits: [-1.047198, 1.047198]
    - name: LM_hip_pitch
      xyz: [0.05, 0.0, 0.0]
      rpy: [0.0, 0.0, 0.0]
      axis: [0, -1, 0]
      limits: [-1.745329, 1.745329]
    - name: LM_knee
      xyz: [0.22, 0.0, 0.0]
      rpy: [0.0, 0.0, 0.0]
      axis: [0, -1, 0]
      limits: [-2.617994, 0.523599]
    toe: [0.26, 0.0, 0.0]
  LR:
    mount:
      xyz: [-0.22, 0.17, 0.0]
      rpy: [0.0, 0.0, 1.570796326795]
    joints:
    - name: LR_hip_yaw
      xyz: [0.0, 0.0, 0.0]
      rpy: [0.0, 0.0, 0.0]
      axis: [0, 0, 1]
      limits: [-1.047198, 1.047198]
    - name: LR_hip_pitch
      xyz: [0.05, 0.0, 0.0]
      rpy: [0.0, 0.0, 0.0]
      axis: [0, -1, 0]
      limits: [-1.745329, 1.745329]
    - name: LR_knee
      xyz: [0.22, 0.0, 0.0]
      rpy: [0.0, 0.0, 0.0]
      axis: [0, -1, 0]
      limits: [-2.617994, 0.523599]
    toe: [0.26, 0.0, 0.0]
  RF:
    mount:
      xyz: [0.22, -0.17, 0.0]
      rpy: [0.0, 0.0, -1.570796326795]
    joints:
    - name: RF_hip_yaw
      xyz: [0.0, 0.0, 0.0]
      rpy: [0.0, 0.0, 0.0]
      axis: [0, 0, 1]
      limits: [-1.047198, 1.047198]
    - name: RF_hip_pitch
      xyz: [0.05, 0.0, 0.0]
      rpy: [0.0, 0.0, 0.0]
      axis: [0, -1, 0]
      limits: [-1.745329, 1.745329]
    - name: RF_knee
      xyz: [0.22, 0.0, 0.0]
      rpy: [0.0, 0.0, 0.0]
      axis: [0, -1, 0]
      limits: [-2.617994, 0.523599]
    toe: [0.26, 0.0, 0.0]
  RM:
    mount:
      xyz: [0.0, -0.2, 0.0]
      rpy: [0.0, 0.0, -1.570796326795]
    joints:
    - name: RM_hip_yaw
      xyz: [0.0, 0.0, 0.0]
      rpy: [0.0, 0.0, 0.0]
      axis: [0, 0, 1]
      limits: [-1.047198, 1.047198]
    - name: RM_hip_pitch
      xyz: [0.05, 0.0, 0.0]
      rpy: [0.0, 0.0, 0.0]
      axis: [0, -1, 0]
      limits: [-1.745329, 1.745329]
    - name: RM_knee
      xyz: [0.22, 0.0, 0.0]
      rpy: [0.0, 0.0, 0.0]
      axis: [0, -1, 0]
      limits: [-2.617994, 0.523599]
    toe: [0.26, 0.0, 0.0]
  RR:
    mount:
      xyz: [-0.22, -0.17, 0.0]
      rpy: [0.0, 0.0, -1.570796326795]
    joints:
    - name: RR_hip_yaw
      xyz: [0.0, 0.0, 0.0]
      rpy: [0.0, 0.0, 0.0]
      axis: [0, 0, 1]
      limits: [-1.047198, 1.047198]
    - name: RR_hip_pitch
      xyz: [0.05, 0.0, 0.0]
      rpy: [0.0, 0.0, 0.0]
      axis: [0, -1, 0]
      limits: [-1.745329, 1.745329]
    - name: RR_knee
      xyz: [0.22, 0.0, 0.0]
      rpy: [0.0, 0.0, 0.0]
      axis: [0, -1, 0]
      limits: [-2.617994, 0.523599]
    toe: [0.26, 0.0, 0.0]
servos:
  model_number: 321
  min_firmware: 39
  baud_rate: 3000000
  return_delay_time_us: 0
  status_return_level: 2
  operating_mode: 3
  drive_mode: 0
  temperature_limit_c: 75
  torque_constant_nm_per_a: 1.615
  stall_torque_nm: 8.4
  position_gains: {p: 850, i: 0, d: 0}
  monitor: {num_retry: 2, loss_window_s: 0.25, pair_disagreement_rad: 0.05, fight_current_a: 1.0, temperature_spread_c: 10.0}
  joints:
    LF_hip_yaw:
      servos: [1, 2]
      direction: [1, -1]
    LF_hip_pitch:
      servos: [3, 4]
      direction: [1, -1]
    LF_knee:
      servos: [5, 6]
      direction: [1, -1]
    LM_hip_yaw:
      servos: [7, 8]
      direction: [1, -1]
    LM_hip_pitch:
      servos: [9, 10]
      direction: [1, -1]
    LM_knee:
      servos: [11, 12]
      direction: [1, -1]
    LR_hip_yaw:
      servos: [13, 14]
      direction: [1, -1]
    LR_hip_pitch:
      servos: [15, 16]
      direction: [1, -1]
    LR_knee:
      servos: [17, 18]
      direction: [1, -1]
    RF_hip_yaw:
      servos: [19, 20]
      direction: [1, -1]
    RF_hip_pitch:
      servos: [21, 22]
      direction: [1, -1]
    RF_knee:
      servos: [23, 24]
      direction: [1, -1]
    RM_hip_yaw:
      servos: [25, 26]
      direction: [1, -1]
    RM_hip_pitch:
      servos: [27, 28]
      direction: [1, -1]
    RM_knee:
      servos: [29, 30]
      direction: [1, -1]
    RR_hip_yaw:
      servos: [31, 32]
      direction: [1, -1]
    RR_hip_pitch:
      servos: [33, 34]
      direction: [1, -1]
    RR_knee:
      servos: [35, 36]
      direction: [1, -1]
