# SiLVIA transition plan. Check it with: silvia verify THIS_FILE
format: silvia-plan/1
created: '2026-12-15T02:05:49+00:00'
robot:
  source: /work/wt/lead/silvia/robots/silvia.yaml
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
  name: parallel-wall-incline
  source: /work/wt/lead/silvia/scenarios/parallel-wall-incline.yaml
  sha256: 0da0f4730ccb2fcd0e2f538e412f4caa9a1cc1bc4aad530608de024267e77faa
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
  - name: incline
    origin: [0.0, 0.5, 0.0]
    normal: [0.0, -0.519946947, 0.854198556]
    mu: 1.0
    bounds:
    - [-0.4, 0.5, 0.0]
    - [0.4, 0.5, 0.0]
    - [0.4, 0.615, 0.07]
    - [-0.4, 0.615, 0.07]
  obstacles:
  - name: wedge
    vertices:
    - [-0.4, 0.483571, -0.01]
    - [0.4, 0.483571, -0.01]
    - [-0.4, 0.625, -0.01]
    - [0.4, 0.625, -0.01]
    - [-0.4, 0.625, 0.076087]
    - [0.4, 0.625, 0.076087]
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
    name: parallel-wall-incline
    description: Ground to parallel walls, an incline along the left wall; L2 force cost, low rotation
      weight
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
    - name: incline
      origin: [0.0, 0.5, 0.0]
      normal: [0.0, -0.519946947, 0.854198556]
      mu: 1.0
      bounds:
      - [-0.4, 0.5, 0.0]
      - [0.4, 0.5, 0.0]
      - [0.4, 0.615, 0.07]
      - [-0.4, 0.615, 0.07]
    obstacles:
    - name: wedge
      vertices:
      - [-0.4, 0.483571, -0.01]
      - [0.4, 0.483571, -0.01]
      - [-0.4, 0.625, -0.01]
      - [0.4, 0.625, -0.01]
      - [-0.4, 0.625, 0.076087]
      - [0.4, 0.625, 0.076087]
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
      weights: {terminal: 10000.0, body_step: 1.0, rotation_step: 0.1, foot_step: 1.0, force_l1: 0.1,
        force_l2: 1.0}
      foot_step_cost: norm
      starts: 16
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
  rounds: 3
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
  weights: {terminal: 10000.0, body_step: 1.0, rotation_step: 0.1, foot_step: 1.0, force_l1: 0.1, force_l2: 1.0}
  foot_step_cost: norm
  starts: 16
  seed: 0
  complementarity: {method: penalty, start: 1.0, end: 100000.0, factor: 10.0, tolerance: 1.0e-06}
  goal_constraint: true
  rounds_auto: false
  max_rounds: 6
  land_between_moves: true
sequence: 2-3-3
lifted:
- [LF, LR]
- [LM, RF, RR]
- [LF, LR, RM]
solver:
  planner: silvia 0.1.0 (CasADi + IPOPT, penalty complementarity homotopy)
  status: solved
  cost: 3.67726563881787
  cost_terms: {terminal: 0.0, body_step: 0.028500091068607885, rotation_step: 0.0004341820149628201, foot_step: 1.479539051979009,
    force_l1: 5.244467922034358, force_l2: 1.6447362853653213}
  start: 1
  starts: 16
  seed: 0
  converged_starts: 8
  iterations: 56
  solve_time_s: 61.5459
  max_friction_use: 1.0
  max_torque_use: 1.0
  tipping_rounds: []
  min_margin: 0.279872
  alternatives:
  - sequence: 3-2-3
    lifted:
    - [LF, LR, RR]
    - [LM, RF]
    - [LF, LR, RM]
    cost: 3.6903154650557
  - sequence: 3-3-2
    lifted:
    - [LF, LR, RM]
    - [LM, RF, RR]
    - [LF, LR]
    cost: 3.886841689613939
  - sequence: 3-3-2
    lifted:
    - [LF, LR, RF]
    - [LM, RM, RR]
    - [LF, LR]
    cost: 3.9828526992878053
rounds:
- round: 0
  com: [0.0, 0.0, 0.21]
  rpy: [0.0, 0.0, 0.0]
  margin: 0.909091
  margin_weakest: -Fx
  legs:
    LF:
      p: [0.3, 0.46, 0.0]
      f: [-0.0, -0.0, 16.35]
      surface: ground
      state: stance
      q: [-0.269167493, 0.217589659, -1.649401882]
    LM:
      p: [0.0, 0.49, 0.0]
      f: [-0.0, -0.0, 16.35]
      surface: ground
      state: stance
      q: [-0.0, 0.223443471, -1.696124158]
    LR:
      p: [-0.3, 0.46, 0.0]
      f: [0.0, -0.0, 16.35]
      surface: ground
      state: stance
      q: [0.269167493, 0.217589659, -1.649401882]
    RF:
      p: [0.3, -0.46, 0.0]
      f: [-0.0, 0.0, 16.35]
      surface: ground
      state: stance
      q: [0.269167493, 0.217589659, -1.649401882]
    RM:
      p: [0.0, -0.49, 0.0]
      f: [0.0, 0.0, 16.35]
      surface: ground
      state: stance
      q: [0.0, 0.223443471, -1.696124158]
    RR:
      p: [-0.3, -0.46, 0.0]
      f: [0.0, 0.0, 16.35]
      surface: ground
      state: stance
      q: [-0.269167493, 0.217589659, -1.649401882]
- round: 1
  com: [-0.0, -0.079916544, 0.214978663]
  rpy: [0.012030267, 0.0, 0.0]
  margin: 0.64732
  margin_weakest: -My
  legs:
    LF:
      p: [0.26, 0.567334483, 0.040986207]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [-0.083992765, -0.119615278, -0.521549545]
    LM:
      p: [0.0, 0.49, 0.0]
      f: [-0.0, -0.0, 39.848352]
      surface: ground
      state: stance
      q: [-0.0, 0.086291353, -1.270168362]
    LR:
      p: [-0.26, 0.567334483, 0.040986207]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [0.083992765, -0.119615278, -0.521549545]
    RF:
      p: [0.3, -0.46, 0.0]
      f: [-0.0, 0.0, 19.63004]
      surface: ground
      state: stance
      q: [0.359838899, 0.214610507, -1.931153148]
    RM:
      p: [0.0, -0.49, 0.0]
      f: [0.0, 0.0, 18.991567]
      surface: ground
      state: stance
      q: [0.0, 0.203920184, -1.979222419]
    RR:
      p: [-0.3, -0.46, 0.0]
      f: [0.0, 0.0, 19.63004]
      surface: ground
      state: stance
      q: [-0.359838899, 0.214610507, -1.931153148]
- round: 2
  com: [0.0, 0.057113219, 0.219957326]
  rpy: [0.024060535, 0.0, 0.0]
  margin: 0.483892
  margin_weakest: +My
  legs:
    LF:
      p: [0.26, 0.567334483, 0.040986207]
      f: [-0.0, -0.065621, 25.37817]
      surface: incline
      state: stance
      q: [-0.118571114, 0.264497045, -1.539487707]
    LM:
      p: [0.0, 0.615, 0.18]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [-0.0, 0.795059982, -1.738076738]
    LR:
      p: [-0.26, 0.567334483, 0.040986207]
      f: [0.0, -0.065621, 25.37817]
      surface: incline
      state: stance
      q: [0.118571114, 0.264497045, -1.539487707]
    RF:
      p: [0.22, -0.615, 0.18]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [0.0, 0.311578626, -0.670051021]
    RM:
      p: [0.0, -0.49, 0.0]
      f: [-0.0, 0.131242, 47.343661]
      surface: ground
      state: stance
      q: [0.0, 0.177032726, -1.411993537]
    RR:
      p: [-0.22, -0.615, 0.18]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [0.0, 0.311578626, -0.670051021]
- round: 3
  com: [0.0, 0.0, 0.224935989]
  rpy: [0.036090803, 0.0, 0.0]
  margin: 0.279872
  margin_weakest: -Fz
  legs:
    LF:
      p: [0.22, 0.615, 0.18]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [-0.0, 0.480034075, -1.186080018]
    LM:
      p: [0.0, 0.615, 0.18]
      f: [0.0, -53.955, 49.05]
      surface: left_wall
      state: stance
      q: [-0.0, 0.583178049, -1.392802004]
    LR:
      p: [-0.22, 0.615, 0.18]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [-0.0, 0.480034075, -1.186080018]
    RF:
      p: [0.22, -0.615, 0.18]
      f: [-0.0, 26.9775, 24.525]
      surface: right_wall
      state: stance
      q: [0.0, 0.59940108, -1.199500024]
    RM:
      p: [0.0, -0.615, 0.18]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [0.0, 0.712230933, -1.4071847]
    RR:
      p: [-0.22, -0.615, 0.18]
      f: [-0.0, 26.9775, 24.525]
      surface: right_wall
      state: stance
      q: [0.0, 0.59940108, -1.199500024]
