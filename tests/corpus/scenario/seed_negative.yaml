# corpus: negative seed
# expect-field: planner.seed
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
  seed: -1
  complementarity: {method: penalty, start: 1.0, end: 100000.0, factor: 10.0, tolerance: 1.0e-06}
  min_support: {legs: 0, force: 0.05}
  goal_tolerance: 0.005
  force_threshold: 0.001
  move_threshold: 0.005
