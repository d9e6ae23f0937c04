# Parallel walls with steps (the paper, Section III-B): two bricks on the ground beside the left
# wall, under LF and LR, whose tops the robot may step on. The bricks' toe friction is lower than
# the walls' (mu 0.5 against 1.0: chosen before any solve, the paper says only "much smaller"; a
# rubber toe on dry concrete is 0.6 to 0.85 in the usual tables). The paper lowers the left legs'
# reach sphere (Delta_FK) until they cannot reach the wall in one step: reach_radius_per_leg below
# (0.445 / 0.415 / 0.445 m, measured). In this geometry that sphere alone does not stop a one-step
# move (the body moves closer between rounds: M = 2 gives the 3-3 tripod at every admissible
# radius), so LF and LR also step at most 0.2 m per round towards wall goals 0.25 m away.
# Otherwise the parallel wall (parallel-wall.yaml). The paper: with the walls' friction on the
# bricks, 3-3-3; with the real one, 3 rounds are infeasible and 4 rounds give 3-1-2-2. Measured
# here (docs/planner.md, "The left legs' reach sphere"): the paper's 3-3-3 is safe only above a
# brick mu of about 0.86 and has no solution at 0.5; but M = 3 finds 2-3-3 (RM moves last: the
# bricks carry only vertical loads), safe down to a brick mu of about 0.11, so `--rounds auto`
# returns 3. `silvia plan parallel-wall-steps --rounds 4` recommends 3-2-3 (LF, LR step onto the
# wall low, 0.116 m, and climb; the bricks unused), with the paper's 3-1-2-2 safe and 1.2 % dearer.
#
# Units: m, rad. World frame: z up, x forward, y left.
schema: silvia-scenario/1
name: parallel-wall-steps
description: Ground to parallel walls, two bricks (mu 0.5) beside the left wall; LF and LR step at most 0.2 m, the left legs reach less (the paper's Delta_FK)
robot: silvia                    # a bundled robot name, or a path relative to this file

surfaces:                        # normal points out of the material, into free space
  - {name: ground,     origin: [0.0, 0.0, 0.0],    normal: [0.0, 0.0, 1.0],  mu: 1.0}
  - {name: left_wall,  origin: [0.0, 0.615, 0.0],  normal: [0.0, -1.0, 0.0], mu: 1.0}
  - {name: right_wall, origin: [0.0, -0.615, 0.0], normal: [0.0, 1.0, 0.0],  mu: 1.0}
  # optional per surface: bounds: [[x, y, z], ...]  convex polygon (world vertices, in order)
  # The bricks' tops: a toe may load them only inside these polygons. BRICK FRICTION: edit both
  # mu values here (the paper: bare brick against anti-slip tape, "much smaller" than the walls';
  # parallel-wall-steps-equal-friction.yaml is this file with the walls' mu 1.0).
  - name: brick_front_top
    origin: [0.26, 0.56375, 0.065]
    normal: [0.0, 0.0, 1.0]
    mu: 0.5
    bounds: [[0.1525, 0.5125, 0.065], [0.3675, 0.5125, 0.065], [0.3675, 0.615, 0.065], [0.1525, 0.615, 0.065]]
  - name: brick_rear_top
    origin: [-0.26, 0.56375, 0.065]
    normal: [0.0, 0.0, 1.0]
    mu: 0.5
    bounds: [[-0.3675, 0.5125, 0.065], [-0.1525, 0.5125, 0.065], [-0.1525, 0.615, 0.065], [-0.3675, 0.615, 0.065]]

# Obstacle volumes: convex solids no toe and no leg link (femur, tibia) may enter; touching their
# boundary is allowed (a toe standing on a brick's top). Each is one of
#   box: {min: [x, y, z], max: [x, y, z]}          axis-aligned box
#   prism: {base: [[x, y, z], ...], height: h}      convex horizontal polygon extruded up by h
#   vertices: [[x, y, z], ...]                     convex hull of the points
# The bricks (215 x 102.5 x 65 mm, laid flat against the left wall) extend 1 cm into the ground and
# the wall so that the ground and wall under and behind them count as inside: a toe cannot stand
# "on the ground" under a brick.
obstacles:
  - name: brick_front
    box: {min: [0.1525, 0.5125, -0.01], max: [0.3675, 0.625, 0.065]}
  - name: brick_rear
    box: {min: [-0.3675, 0.5125, -0.01], max: [-0.1525, 0.625, 0.065]}

initial:
  com: [0.0, 0.0, 0.21]          # centre of mass, world
  rpy: [0.0, 0.0, 0.0]
  feet:
    LF: {p: [0.30, 0.46, 0.0],  surface: ground}
    LM: {p: [0.0, 0.49, 0.0],   surface: ground}
    LR: {p: [-0.30, 0.46, 0.0], surface: ground}
    RF: {p: [0.30, -0.46, 0.0], surface: ground}
    RM: {p: [0.0, -0.49, 0.0],  surface: ground}
    RR: {p: [-0.30, -0.46, 0.0], surface: ground}

goal:                            # the climbing start posture
  feet:
    LF: {p: [0.22, 0.615, 0.18],  surface: left_wall}
    LM: {p: [0.0, 0.615, 0.18],   surface: left_wall}
    LR: {p: [-0.22, 0.615, 0.18], surface: left_wall}
    RF: {p: [0.22, -0.615, 0.18], surface: right_wall}
    RM: {p: [0.0, -0.615, 0.18],  surface: right_wall}
    RR: {p: [-0.22, -0.615, 0.18], surface: right_wall}

planner:
  rounds: 3                      # M, rounds after the initial stance (the paper: 3, then 4)
  s_mu: 1.1                      # friction safety factor: cone ||f_t|| <= (mu / s_mu) f_n
  s_tau: 1.8                     # torque safety factor: |tau| <= tau_max / s_tau
  switchability: false           # off: the paper's 3-1-2-2 keeps LF and LR loaded on the bricks in
                                 # rounds 2 and 3, which switchability forbids
  torque_model: full             # full: |J(q)^T f| <= tau_max/s_tau; bound: ||f||_inf <= tau_max/(s_tau max||J^T||_inf)
  reach_model: full              # full: toe = FK(q) within joint limits; sphere: ||toe - hip|| <= reach_radius
  reach_radius: 0.50             # m, sphere model only: toe within this of the hip (the paper's Delta_FK)
  # max_jt_inf: 0.9635           # m, overrides the robot's constant in the bound model
  step_limits:
    body: [0.25, 0.25, 0.25]     # m per round, per axis
    rotation: [0.35, 0.35, 0.35] # rad per round, per axis
    foot: 0.6                    # m per round (toe travel)
    foot_per_leg: {LF: 0.2, LR: 0.2}  # m: the legs beside the bricks step at most 0.2 m: their
                                 # wall goals are 0.25 m away, so they cannot reach the wall in one
                                 # step. LM keeps 0.6: it has no brick, and in the paper it moves once.
                                 # Kept beside the reach radius below because that radius alone does
                                 # not stop a one-step move here (measured, docs/planner.md "The left
                                 # legs' reach sphere"): without this limit M = 2 gives the 3-3 tripod.
  reach_radius_per_leg: {LF: 0.445, LM: 0.415, LR: 0.445}  # m: the paper's lowered Delta_FK of the
                                 # left legs, a sphere about each hip (its mount) at every round's body
                                 # pose, on top of the full kinematics. Each leg's value: the largest
                                 # whole mm at least 1 mm below the distance of its wall goal from its
                                 # hip in the body pose of the ground stance (round 0): LF, LR 0.4460 m,
                                 # LM 0.4161 m; so from that pose no left leg reaches its goal (the
                                 # initial toes: 0.3669 / 0.3581 m). scripts/steps_reach_radius.py.
  goal_constraint: true          # true: the last round's toes are exactly the goal; false: the
                                 # paper's terminal cost (weights.terminal) pulls them there
  weights:
    terminal: 10000.0            # per m^2 of final toe error (only with goal_constraint: false)
    body_step: 1.0               # per m^2
    rotation_step: 1.0           # per rad^2
    foot_step: 1.0               # per m of toe travel (norm cost: no split moves)
    force_l1: 0.1                # per unit of |f| / (m g), summed over legs and rounds
  foot_step_cost: norm           # norm | squared
  starts: 8                      # initial guesses, run in parallel processes: here each takes a stepping-stone
                                 # sequence (planner/stepping_starts.py; 6 exist at M = 3, 294 at M = 4)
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
  land_between_moves: true       # every move ends on a surface: a leg that moves again has stood (carried
                                 # at least min_support.force) since its last move; in the NLP and in verify
                                 # (else LF and LR cross to the wall through the air in two 0.2 m
                                 # pieces instead of stepping on the bricks)
