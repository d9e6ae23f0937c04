# Wall to ground: the reverse of parallel-wall (the paper, Section III-C "Others": "reversing the order
# of our previous contact sequence would work since the robot is under the static equilibrium for
# every round"). The robot starts braced between two walls 1.23 m apart, every toe on a wall at its
# hip's x, 0.18 m above the ground (parallel-wall's goal, the climbing gait's start posture), body at
# 0.23 m (where the parallel-wall tripod plan ends), and ends standing on the ground in
# parallel-wall's initial stance. The planner is free to choose the sequence; safe by the support
# margin it is a tripod 3-3, parallel-wall's recommended plan played backwards.
#
# To describe your own site: copy this file, edit the surfaces, stances and settings, and pass the
# path to `silvia plan`. Units: m, rad. World frame: z up, x forward, y left.
schema: silvia-scenario/1
name: wall-to-ground
description: Braced between two parallel walls 1.23 m apart down to the ground (rubber pads, mu about 1)
robot: silvia                    # a bundled robot name, or a path relative to this file

surfaces:                        # normal points out of the material, into free space
  - {name: ground,     origin: [0.0, 0.0, 0.0],    normal: [0.0, 0.0, 1.0],  mu: 1.0}
  - {name: left_wall,  origin: [0.0, 0.615, 0.0],  normal: [0.0, -1.0, 0.0], mu: 1.0}
  - {name: right_wall, origin: [0.0, -0.615, 0.0], normal: [0.0, 1.0, 0.0],  mu: 1.0}

initial:                         # braced: parallel-wall's goal
  com: [0.0, 0.0, 0.23]          # centre of mass, world (parallel-wall's tripod plan ends at 0.232)
  rpy: [0.0, 0.0, 0.0]
  feet:
    LF: {p: [0.22, 0.615, 0.18],  surface: left_wall}
    LM: {p: [0.0, 0.615, 0.18],   surface: left_wall}
    LR: {p: [-0.22, 0.615, 0.18], surface: left_wall}
    RF: {p: [0.22, -0.615, 0.18], surface: right_wall}
    RM: {p: [0.0, -0.615, 0.18],  surface: right_wall}
    RR: {p: [-0.22, -0.615, 0.18], surface: right_wall}

goal:                            # standing on the ground: parallel-wall's initial stance
  feet:
    LF: {p: [0.30, 0.46, 0.0],  surface: ground}
    LM: {p: [0.0, 0.49, 0.0],   surface: ground}
    LR: {p: [-0.30, 0.46, 0.0], surface: ground}
    RF: {p: [0.30, -0.46, 0.0], surface: ground}
    RM: {p: [0.0, -0.49, 0.0],  surface: ground}
    RR: {p: [-0.30, -0.46, 0.0], surface: ground}

planner:
  rounds: 2                      # M, rounds after the initial stance
  s_mu: 1.1                      # friction safety factor: cone ||f_t|| <= (mu / s_mu) f_n
  s_tau: 1.8                     # torque safety factor: |tau| <= tau_max / s_tau
  switchability: true            # a leg loaded in round j-1 carries no load in round j (j >= 2)
  torque_model: full             # full: |J(q)^T f| <= tau_max/s_tau; bound: ||f||_inf <= tau_max/(s_tau max||J^T||_inf)
  reach_model: full              # full: toe = FK(q) within joint limits; sphere: ||toe - hip|| <= reach_radius
  reach_radius: 0.50             # m, sphere model only: toe within this of the hip (the paper's Delta_FK)
  # max_jt_inf: 0.9635           # m, overrides the robot's constant in the bound model
  step_limits:
    body: [0.25, 0.25, 0.25]     # m per round, per axis
    rotation: [0.35, 0.35, 0.35] # rad per round, per axis
    foot: 0.6                    # m per round (toe travel)
  goal_constraint: true          # true: the last round's toes are exactly the goal; false: the
                                 # paper's terminal cost (weights.terminal) pulls them there
  weights:
    terminal: 10000.0            # per m^2 of final toe error (only with goal_constraint: false)
    body_step: 1.0               # per m^2
    rotation_step: 1.0           # per rad^2
    foot_step: 1.0               # per m of toe travel (norm cost: no split moves)
    force_l1: 0.1                # per unit of |f| / (m g), summed over legs and rounds
  foot_step_cost: norm           # norm | squared
  starts: 16                     # initial guesses (stratified over sequence types), run in parallel processes
  seed: 0
  complementarity:               # how F·d = 0 (and no-slip, switchability) is reached
    method: penalty              # penalty: rho·sum(F·d) in the cost | scholtes: F·d <= sigma
    start: 1.0                   # rho (penalty) or sigma (scholtes) of the first stage
    end: 100000.0                # ... of the last stage (scholtes: e.g. 1.0e-8); penalty stages
                                 # stop early once every product is below the tolerance
    factor: 10.0                 # per stage (scholtes: e.g. 0.1)
    tolerance: 1.0e-6            # largest product F/(m g)·d [m] before the polish fixes the mode
  min_support:                   # optional guard against two-support rounds (off in the paper)
    legs: 0                      # K: every round keeps at least K loaded legs (0 = off)
    force: 0.05                  # of m g: the least load that counts a leg as support
  goal_tolerance: 0.005          # m: the final toe must be this close to the goal
  force_threshold: 0.001         # of m g: a foot carrying less than this is unloaded
  move_threshold: 0.005          # m: a foot moving more than this in a round was lifted
