# Walking on the ground (the paper, Section III-D, Fig. "walking"): the planner is not told a gait.
# The robot stands on flat ground in the nominal stance (parallel-wall's start, no walls) and its
# goal is the same stance 0.15 m further forward: one gait cycle in two rounds, every leg stepping
# once. The goal is the start shifted, so the plan repeats from where it ends (walking = the same
# plan again, translated). With switchability (a leg loaded in
# one round carries no load in the next) the supporting sets of consecutive rounds are disjoint:
# the planner chooses which, and by the support margin only the alternating tripods (repeated 3-3,
# the tripod gait) keep three supports in every round. The 2-4 gait (repeated 2-4: the middles,
# then the corners) is the paper's other local minimum; it stands on two legs every other round
# (margin 0); with bar toes on LM and RM it is safe, see ground-walk-bar-toes.yaml. Two cycles
# (M = 4, each leg stepping twice): ground-walk-tripod.yaml.
#
# To describe your own site: copy this file, edit the surfaces, stances and settings, and pass the
# path to `silvia plan`. Units: m, rad. World frame: z up, x forward, y left.
schema: silvia-scenario/1
name: ground-walk
description: One gait cycle on flat ground, 0.15 m forward, from the nominal stance (mu about 1)
robot: silvia                    # a bundled robot name, or a path relative to this file

surfaces:                        # normal points out of the material, into free space
  - {name: ground, origin: [0.0, 0.0, 0.0], normal: [0.0, 0.0, 1.0], mu: 1.0}

initial:                         # the nominal stance
  com: [0.0, 0.0, 0.21]          # centre of mass, world
  rpy: [0.0, 0.0, 0.0]
  feet:
    LF: {p: [0.30, 0.46, 0.0],  surface: ground}
    LM: {p: [0.0, 0.49, 0.0],   surface: ground}
    LR: {p: [-0.30, 0.46, 0.0], surface: ground}
    RF: {p: [0.30, -0.46, 0.0], surface: ground}
    RM: {p: [0.0, -0.49, 0.0],  surface: ground}
    RR: {p: [-0.30, -0.46, 0.0], surface: ground}

goal:                            # the same stance, 0.15 m forward
  com: [0.15, 0.0, 0.21]         # optional: the last round's centre of mass (the body comes along;
                                 # without it the cost leaves the body behind, on the edge of the
                                 # last support)
  feet:
    LF: {p: [0.45, 0.46, 0.0],  surface: ground}
    LM: {p: [0.15, 0.49, 0.0],  surface: ground}
    LR: {p: [-0.15, 0.46, 0.0], surface: ground}
    RF: {p: [0.45, -0.46, 0.0], surface: ground}
    RM: {p: [0.15, -0.49, 0.0], surface: ground}
    RR: {p: [-0.15, -0.46, 0.0], surface: ground}

planner:
  rounds: 2                      # M, rounds after the initial stance: one gait cycle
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
  starts: 8                      # initial guesses (stratified over sequence types), run in parallel processes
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
