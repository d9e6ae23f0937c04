# SiLVIA transition plan. Check it with: silvia verify THIS_FILE
format: silvia-plan/1
created: '2026-12-15T03:03:39+00:00'
robot:
  source: /work/main/silvia/robots/silvia.yaml
  sha256: c48eb615c1fe09fdca74a284da024a4811e4e58cf676c0edaf75787ea877070b
  description:
    schema: silvia-robot/1
    name: silvia
    mass: 10.0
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
      monitor: {num_retry: 2, loss_window_s: 0.25, pair_disagreement_rad: 0.05, fight_current_a: 1.0,
        temperature_spread_c: 10.0}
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
scenario:
  name: parallel-wall-steps
  source: /work/main/silvia/scenarios/parallel-wall-steps.yaml
  sha256: 7e689bbf2ac3f2cd23239b53103cf9695cb4d95a5ad3c73a808786bb4ed9c10b
  surfaces:
  - name: ground
    origin: [0.0, 0.0, 0.0]
    normal: [0.0, 0.0, 1.0]
    mu: 1.0
  - name: left_wall
    origin: [0.0, 0.615, 0.0]
    normal: [0.0, -1.0, 0.0]
    mu: 1.0
  - name: right_wall
    origin: [0.0, -0.615, 0.0]
    normal: [0.0, 1.0, 0.0]
    mu: 1.0
  - name: brick_front_top
    origin: [0.26, 0.56375, 0.065]
    normal: [0.0, 0.0, 1.0]
    mu: 0.5
    bounds:
    - [0.1525, 0.5125, 0.065]
    - [0.3675, 0.5125, 0.065]
    - [0.3675, 0.615, 0.065]
    - [0.1525, 0.615, 0.065]
  - name: brick_rear_top
    origin: [-0.26, 0.56375, 0.065]
    normal: [0.0, 0.0, 1.0]
    mu: 0.5
    bounds:
    - [-0.3675, 0.5125, 0.065]
    - [-0.1525, 0.5125, 0.065]
    - [-0.1525, 0.615, 0.065]
    - [-0.3675, 0.615, 0.065]
  obstacles:
  - name: brick_front
    vertices:
    - [0.1525, 0.5125, -0.01]
    - [0.1525, 0.5125, 0.065]
    - [0.1525, 0.625, -0.01]
    - [0.1525, 0.625, 0.065]
    - [0.3675, 0.5125, -0.01]
    - [0.3675, 0.5125, 0.065]
    - [0.3675, 0.625, -0.01]
    - [0.3675, 0.625, 0.065]
  - name: brick_rear
    vertices:
    - [-0.3675, 0.5125, -0.01]
    - [-0.3675, 0.5125, 0.065]
    - [-0.3675, 0.625, -0.01]
    - [-0.3675, 0.625, 0.065]
    - [-0.1525, 0.5125, -0.01]
    - [-0.1525, 0.5125, 0.065]
    - [-0.1525, 0.625, -0.01]
    - [-0.1525, 0.625, 0.065]
  goal:
    LF:
      p: [0.22, 0.615, 0.18]
      surface: left_wall
    LM:
      p: [0.0, 0.615, 0.18]
      surface: left_wall
    LR:
      p: [-0.22, 0.615, 0.18]
      surface: left_wall
    RF:
      p: [0.22, -0.615, 0.18]
      surface: right_wall
    RM:
      p: [0.0, -0.615, 0.18]
      surface: right_wall
    RR:
      p: [-0.22, -0.615, 0.18]
      surface: right_wall
  note: file_as_written is the scenario file as written, before command-line overrides; the settings the
    planner used are under parameters
  file_as_written:
    schema: silvia-scenario/1
    name: parallel-wall-steps
    description: Ground to parallel walls, two bricks (mu 0.5) beside the left wall; LF and LR step at
      most 0.2 m
    robot: silvia
    surfaces:
    - name: ground
      origin: [0.0, 0.0, 0.0]
      normal: [0.0, 0.0, 1.0]
      mu: 1.0
    - name: left_wall
      origin: [0.0, 0.615, 0.0]
      normal: [0.0, -1.0, 0.0]
      mu: 1.0
    - name: right_wall
      origin: [0.0, -0.615, 0.0]
      normal: [0.0, 1.0, 0.0]
      mu: 1.0
    - name: brick_front_top
      origin: [0.26, 0.56375, 0.065]
      normal: [0.0, 0.0, 1.0]
      mu: 0.5
      bounds:
      - [0.1525, 0.5125, 0.065]
      - [0.3675, 0.5125, 0.065]
      - [0.3675, 0.615, 0.065]
      - [0.1525, 0.615, 0.065]
    - name: brick_rear_top
      origin: [-0.26, 0.56375, 0.065]
      normal: [0.0, 0.0, 1.0]
      mu: 0.5
      bounds:
      - [-0.3675, 0.5125, 0.065]
      - [-0.1525, 0.5125, 0.065]
      - [-0.1525, 0.615, 0.065]
      - [-0.3675, 0.615, 0.065]
    obstacles:
    - name: brick_front
      box:
        min: [0.1525, 0.5125, -0.01]
        max: [0.3675, 0.625, 0.065]
    - name: brick_rear
      box:
        min: [-0.3675, 0.5125, -0.01]
        max: [-0.1525, 0.625, 0.065]
    initial:
      com: [0.0, 0.0, 0.21]
      rpy: [0.0, 0.0, 0.0]
      feet:
        LF:
          p: [0.3, 0.46, 0.0]
          surface: ground
        LM:
          p: [0.0, 0.49, 0.0]
          surface: ground
        LR:
          p: [-0.3, 0.46, 0.0]
          surface: ground
        RF:
          p: [0.3, -0.46, 0.0]
          surface: ground
        RM:
          p: [0.0, -0.49, 0.0]
          surface: ground
        RR:
          p: [-0.3, -0.46, 0.0]
          surface: ground
    goal:
      feet:
        LF:
          p: [0.22, 0.615, 0.18]
          surface: left_wall
        LM:
          p: [0.0, 0.615, 0.18]
          surface: left_wall
        LR:
          p: [-0.22, 0.615, 0.18]
          surface: left_wall
        RF:
          p: [0.22, -0.615, 0.18]
          surface: right_wall
        RM:
          p: [0.0, -0.615, 0.18]
          surface: right_wall
        RR:
          p: [-0.22, -0.615, 0.18]
          surface: right_wall
    planner:
      rounds: 3
      s_mu: 1.1
      s_tau: 1.8
      switchability: false
      torque_model: full
      reach_model: full
      reach_radius: 0.5
      step_limits:
        body: [0.25, 0.25, 0.25]
        rotation: [0.35, 0.35, 0.35]
        foot: 0.6
        foot_per_leg: {LF: 0.2, LR: 0.2}
      goal_constraint: true
      weights: {terminal: 10000.0, body_step: 1.0, rotation_step: 1.0, foot_step: 1.0, force_l1: 0.1}
      foot_step_cost: norm
      starts: 8
      seed: 0
      complementarity: {method: penalty, start: 1.0, end: 100000.0, factor: 10.0, tolerance: 1.0e-06}
      min_support: {legs: 0, force: 0.05}
      goal_tolerance: 0.005
      force_threshold: 0.001
      move_threshold: 0.005
      land_between_moves: true
parameters:
  s_mu: 1.1
  s_tau: 1.8
  tau_max: 27.0
  switchability: false
  torque_model: full
  reach_model: full
  max_jt_inf: 0.9635
  rounds: 4
  mass: 10.0
  gravity: 9.81
  step_limits:
    body: [0.25, 0.25, 0.25]
    rotation: [0.35, 0.35, 0.35]
    foot: 0.6
    foot_per_leg: {LF: 0.2, LR: 0.2}
  goal_tolerance: 0.005
  force_threshold: 0.001
  move_threshold: 0.005
  min_support: {legs: 0, force: 0.05}
  min_margin: 0.1
  margin_length: 0.2780287754891569
  reach_radius: 0.5
  weights: {terminal: 10000.0, body_step: 1.0, rotation_step: 1.0, foot_step: 1.0, force_l1: 0.1, force_l2: 0.0}
  foot_step_cost: norm
  starts: 8
  seed: 0
  complementarity: {method: penalty, start: 1.0, end: 100000.0, factor: 10.0, tolerance: 1.0e-06}
  goal_constraint: true
  rounds_auto: false
  max_rounds: 6
  land_between_moves: true
sequence: 3-1-2-2
lifted:
- [LF, LR, RM]
- [LM]
- [LF, LR]
- [RF, RR]
solver:
  planner: silvia 0.1.0 (CasADi + IPOPT, penalty complementarity homotopy)
  status: solved
  cost: 2.12111515089038
  cost_terms: {terminal: 0.0, body_step: 0.005737925344814406, rotation_step: 7.773122137355654e-06, foot_step: 1.4378189286713032,
    force_l1: 6.775505237521248, force_l2: 2.3598497393432067}
  start: 5
  starts: 8
  seed: 0
  converged_starts: 7
  iterations: 81
  solve_time_s: 4.9626
  max_friction_use: 1.0
  max_torque_use: 1.0
  tipping_rounds: []
  min_margin: 0.278999
  alternatives:
  - sequence: 2-1-3-2
    lifted:
    - [LF, LR]
    - [LM]
    - [LF, LR, RM]
    - [RF, RR]
    cost: 2.1211541716545073
  - sequence: 2-2-2-2
    lifted:
    - [LF, LR]
    - [LM, RM]
    - [LF, LR]
    - [RF, RR]
    cost: 2.121385165858239
  - sequence: 2-2-3-1
    lifted:
    - [LF, LR]
    - [LM, RF]
    - [LF, LR, RM]
    - [RR]
    cost: 2.14073438871472
  - sequence: 3-2-2-1
    lifted:
    - [LF, LR, RM]
    - [LM, RF]
    - [LF, LR]
    - [RR]
    cost: 2.1424169660156602
  - sequence: 2-3-2-1
    lifted:
    - [LF, LR]
    - [LM, RF, RR]
    - [LF, RM]
    - [LR]
    cost: 2.150736768806561
  - sequence: 2-3-3
    lifted:
    - [LF, LR]
    - [LM, RF, RR]
    - [LF, LR, RM]
    - []
    cost: 2.156725094614504
rounds:
- round: 0
  com: [0.0, 0.0, 0.21]
  rpy: [0.0, 0.0, 0.0]
  margin: 0.909091
  margin_weakest: -Fx
  legs:
    LF:
      p: [0.3, 0.46, 0.0]
      f: [-0.0, -0.0, 16.340373]
      surface: ground
      state: stance
      q: [-0.269167493, 0.217589659, -1.649401882]
    LM:
      p: [0.0, 0.49, 0.0]
      f: [0.0, -0.0, 16.369253]
      surface: ground
      state: stance
      q: [-0.0, 0.223443471, -1.696124158]
    LR:
      p: [-0.3, 0.46, 0.0]
      f: [0.0, -0.0, 16.340373]
      surface: ground
      state: stance
      q: [0.269167493, 0.217589659, -1.649401882]
    RF:
      p: [0.3, -0.46, 0.0]
      f: [-0.0, 0.0, 16.340373]
      surface: ground
      state: stance
      q: [0.269167493, 0.217589659, -1.649401882]
    RM:
      p: [0.0, -0.49, 0.0]
      f: [-0.0, 0.0, 16.369253]
      surface: ground
      state: stance
      q: [0.0, 0.223443471, -1.696124158]
    RR:
      p: [-0.3, -0.46, 0.0]
      f: [0.0, 0.0, 16.340373]
      surface: ground
      state: stance
      q: [-0.269167493, 0.217589659, -1.649401882]
- round: 1
  com: [-0.0, -0.021626144, 0.215604564]
  rpy: [-0.001394016, -0.0, 0.0]
  margin: 0.581113
  margin_weakest: -My
  legs:
    LF:
      p: [0.26, 0.5375, 0.065]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [-0.102379933, 0.338528074, -1.368446232]
    LM:
      p: [0.0, 0.49, 0.0]
      f: [-0.0, -0.0, 45.267869]
      surface: ground
      state: stance
      q: [-0.0, 0.187668386, -1.581429941]
    LR:
      p: [-0.26, 0.5375, 0.065]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [0.102379933, 0.338528074, -1.368446232]
    RF:
      p: [0.3, -0.46, 0.0]
      f: [-0.0, 0.0, 26.416066]
      surface: ground
      state: stance
      q: [0.290012422, 0.198589392, -1.715208135]
    RM:
      p: [0.0, -0.615, 0.18]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [0.0, 0.746556716, -1.542834683]
    RR:
      p: [-0.3, -0.46, 0.0]
      f: [0.0, 0.0, 26.416066]
      surface: ground
      state: stance
      q: [-0.290012422, 0.198589392, -1.715208135]
- round: 2
  com: [-0.0, -0.043252287, 0.221209128]
  rpy: [-0.002788032, -0.0, 0.0]
  margin: 0.622527
  margin_weakest: +Fx
  legs:
    LF:
      p: [0.26, 0.5375, 0.065]
      f: [-0.0, -0.0, 20.492707]
      surface: brick_front_top
      state: stance
      q: [-0.096974551, 0.263367074, -1.215848241]
    LM:
      p: [0.0, 0.615, 0.18]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [-0.0, 0.502626254, -1.095870669]
    LR:
      p: [-0.26, 0.5375, 0.065]
      f: [0.0, -0.0, 20.492707]
      surface: brick_rear_top
      state: stance
      q: [0.096974551, 0.263367074, -1.215848241]
    RF:
      p: [0.3, -0.46, 0.0]
      f: [-0.0, -0.0, 28.557292]
      surface: ground
      state: stance
      q: [0.314261147, 0.171325522, -1.772799096]
    RM:
      p: [0.0, -0.615, 0.18]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [0.0, 0.791315427, -1.664654875]
    RR:
      p: [-0.3, -0.46, 0.0]
      f: [0.0, -0.0, 28.557292]
      surface: ground
      state: stance
      q: [-0.314261147, 0.171325522, -1.772799096]
- round: 3
  com: [-0.0, -0.06487843, 0.226813691]
  rpy: [-0.004182048, -0.0, 0.0]
  margin: 1.178305
  margin_weakest: +Fx
  legs:
    LF:
      p: [0.22, 0.615, 0.18]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [-0.0, 0.202610204, -0.548872431]
    LM:
      p: [0.0, 0.615, 0.18]
      f: [0.0, -33.554709, 30.504281]
      surface: left_wall
      state: stance
      q: [-0.0, 0.389700181, -0.902453845]
    LR:
      p: [-0.22, 0.615, 0.18]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [-0.0, 0.202610204, -0.548872431]
    RF:
      p: [0.3, -0.46, 0.0]
      f: [-0.0, 16.667473, 33.697967]
      surface: ground
      state: stance
      q: [0.342784323, 0.135893044, -1.822157185]
    RM:
      p: [0.0, -0.615, 0.18]
      f: [-0.0, 0.219763, 0.199785]
      surface: right_wall
      state: stance
      q: [0.0, 0.829540673, -1.778896714]
    RR:
      p: [-0.3, -0.46, 0.0]
      f: [0.0, 16.667473, 33.697967]
      surface: ground
      state: stance
      q: [-0.342784323, 0.135893044, -1.822157185]
- round: 4
  com: [-0.0, -1.0e-09, 0.232418254]
  rpy: [-0.005576064, -0.0, 0.0]
  margin: 0.278999
  margin_weakest: -Fz
  legs:
    LF:
      p: [0.22, 0.615, 0.18]
      f: [0.0, -0.848891, 0.771719]
      surface: left_wall
      state: stance
      q: [-0.0, 0.527350491, -1.188772021]
    LM:
      p: [0.0, 0.615, 0.18]
      f: [0.0, -52.257219, 47.506562]
      surface: left_wall
      state: stance
      q: [-0.0, 0.6348006, -1.396565534]
    LR:
      p: [-0.22, 0.615, 0.18]
      f: [0.0, -0.848891, 0.771719]
      surface: left_wall
      state: stance
      q: [-0.0, 0.527350491, -1.188772021]
    RF:
      p: [0.22, -0.615, 0.18]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [0.0, 0.508735976, -1.186347832]
    RM:
      p: [0.0, -0.615, 0.18]
      f: [-0.0, 53.955, 49.05]
      surface: right_wall
      state: stance
      q: [0.0, 0.614683935, -1.393970732]
    RR:
      p: [-0.22, -0.615, 0.18]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [0.0, 0.508735976, -1.186347832]
