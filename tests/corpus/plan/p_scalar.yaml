# corpus: toe position as a number
# expect-field: rounds[1].legs.LF.p
format: silvia-plan/1
created: '2026-12-14T21:01:49+00:00'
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
  name: parallel-wall
  source: /work/wt/lead/silvia/scenarios/parallel-wall.yaml
  sha256: 439d4666104629a25142648d85115dab377ed540b27333d591ceb3685476cf5a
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
    name: parallel-wall
    description: Ground to two parallel walls 1.23 m apart (rubber pads, mu about 1)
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
      rounds: 2
      s_mu: 1.1
      s_tau: 1.8
      switchability: true
      torque_model: full
      reach_model: full
      reach_radius: 0.5
      step_limits:
        body: [0.25, 0.25, 0.25]
        rotation: [0.35, 0.35, 0.35]
        foot: 0.6
      goal_constraint: true
      weights: {terminal: 10000.0, body_step: 1.0, rotation_step: 1.0, foot_step: 1.0, force_l1: 0.1}
      foot_step_cost: norm
      starts: 16
      seed: 0
      complementarity: {method: penalty, start: 1.0, end: 100000.0, factor: 10.0, tolerance: 1.0e-06}
      min_support: {legs: 0, force: 0.05}
      goal_tolerance: 0.005
      force_threshold: 0.001
      move_threshold: 0.005
parameters:
  s_mu: 1.1
  s_tau: 1.8
  tau_max: 27.0
  switchability: true
  torque_model: full
  reach_model: full
  max_jt_inf: 0.9635
  rounds: 2
  mass: 10.0
  gravity: 9.81
  step_limits:
    body: [0.25, 0.25, 0.25]
    rotation: [0.35, 0.35, 0.35]
    foot: 0.6
  goal_tolerance: 0.005
  force_threshold: 0.001
  move_threshold: 0.005
  min_support: {legs: 0, force: 0.05}
  min_margin: 0.1
  margin_length: 0.2780287754891569
  reach_radius: 0.5
  weights: {terminal: 10000.0, body_step: 1.0, rotation_step: 1.0, foot_step: 1.0, force_l1: 0.1}
  foot_step_cost: norm
  starts: 1
  seed: 0
  complementarity: {method: penalty, start: 1.0, end: 100000.0, factor: 10.0, tolerance: 1.0e-06}
  goal_constraint: true
sequence: 3-3
lifted:
- [LF, LR, RM]
- [LM, RF, RR]
solver:
  planner: silvia 0.1.0 (CasADi + IPOPT, penalty complementarity homotopy)
  status: solved
  cost: 1.8422181476118573
  cost_terms: {terminal: 0.0, body_step: 0.0002512911468590755, rotation_step: 1.5546291192456002e-05,
    foot_step: 1.4349013111675055, force_l1: 4.070499990063002}
  start: 1
  starts: 1
  seed: 0
  converged_starts: 1
  iterations: 26
  solve_time_s: 0.0912
  max_friction_use: 1.0
  max_torque_use: 1.0
  tipping_rounds: []
  min_margin: 0.279
  alternatives: []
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
  com: [-0.0, -2.4e-08, 0.221209182]
  rpy: [-0.002788036, -0.0, 0.0]
  margin: 0.55655
  margin_weakest: +My
  legs:
    LF:
      p: 3
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [-0.0, 0.556165615, -1.197935985]
    LM:
      p: [0.0, 0.49, 0.0]
      f: [0.0, -0.0, 47.50105]
      surface: ground
      state: stance
      q: [-0.0, 0.178389615, -1.656336826]
    LR:
      p: [-0.22, 0.615, 0.18]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [-0.0, 0.556165615, -1.197935985]
    RF:
      p: [0.3, -0.46, 0.0]
      f: [-0.0, 0.0, 25.299475]
      surface: ground
      state: stance
      q: [0.269715364, 0.161581389, -1.604717235]
    RM:
      p: [0.0, -0.615, 0.18]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [0.0, 0.655318379, -1.404100384]
    RR:
      p: [-0.3, -0.46, 0.0]
      f: [0.0, 0.0, 25.299475]
      surface: ground
      state: stance
      q: [-0.269715364, 0.161581389, -1.604717235]
- round: 2
  com: [-0.0, -3.3e-08, 0.232418347]
  rpy: [-0.005576072, -0.0, 0.0]
  margin: 0.279
  margin_weakest: -Fz
  legs:
    LF:
      p: [0.22, 0.615, 0.18]
      f: [0.0, -26.977504, 24.524999]
      surface: left_wall
      state: stance
      q: [-0.0, 0.527350099, -1.188771693]
    LM:
      p: [0.0, 0.615, 0.18]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [-0.0, 0.63480021, -1.396565243]
    LR:
      p: [-0.22, 0.615, 0.18]
      f: [0.0, -26.977504, 24.524999]
      surface: left_wall
      state: stance
      q: [-0.0, 0.527350099, -1.188771693]
    RF:
      p: [0.22, -0.615, 0.18]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [0.0, 0.508735801, -1.186347975]
    RM:
      p: [0.0, -0.615, 0.18]
      f: [-0.0, 53.955008, 49.050003]
      surface: right_wall
      state: stance
      q: [0.0, 0.614683726, -1.393970849]
    RR:
      p: [-0.22, -0.615, 0.18]
      f: [0.0, 0.0, 0.0]
      surface: null
      state: swing
      q: [0.0, 0.508735801, -1.186347975]
