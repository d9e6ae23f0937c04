# Out of a tube onto a platform (the paper, Section III-C "Others", Fig. "others" (b)): the robot is
# braced inside a vertical tube, near its top, and climbs out onto the flat platform around the
# rim. Unlike the parallel wall, the surface it steps onto lies around the tube, outside it.
#
# Dimensions (chosen for SiLVIA, silvia/robots/silvia.yaml): the body's hips lie within 0.28 m of
# its centre and a leg reaches 0.53 m from its hip-yaw axis (coxa 0.05, femur 0.22, tibia 0.26 m).
# The tube's inner radius is 0.50 m (a 1.0 m shaft, a large culvert or a manhole chamber): narrow
# enough that, standing over the hole, every toe reaches the platform beyond the rim (toes 0.56 to
# 0.64 m from the axis, 0.36 to 0.38 m out from their hips); wide enough that a braced middle leg
# is not folded to its knee limit: its toe is 0.25 m out from the hip pitch axis, and the executor's
# swing first retracts it 0.04 m along the wall normal (motion.swing_clearance_m). In a 0.84 m tube
# (tried first) that retraction needs the knee beyond its -150° limit and the plan is refused
# before motion.
# Start: the robot has climbed to the top of the tube: hips at the rim's height, toes on the tube
# wall 0.01 m below the rim, each at its hip's x (corner toes at x = +-0.20 m). Starting deeper
# does not work with the executor's swing: it carries a toe in a straight line from 0.04 m inside
# the wall to 0.04 m above its target, which passes under the rim (into the wall) when the toe
# starts more than about 0.015 m below it (the planner has rounds, not swing paths; docs/planner.md).
# Goal: standing on the platform, toes at x = 0, +-0.30 m, 0.56 to 0.58 m to the side, the body
# over the middle of the hole (goal.com).
#
# Surfaces: the tube wall is a ring of 12 flat facets (a regular 12-gon of inner apothem 0.50 m,
# facet k centred at 30°·k from +x, its normal pointing into the tube), each bounded to its own
# rectangle from 0.6 m below the rim up to 5 mm below it (a rounded rim edge: a toe on the
# platform is then outside every facet's polygon); the platform is four rectangles in z = 0 around
# the hole (left, right, front, back, from 0.53 m, the rim's outer edge, to 1.0 m; the corners
# beside the rim between them are left out, so no toe is planned there). Every patch is convex
# (the Surface model's bounds); a toe may load a patch only inside its polygon, and a loaded toe
# may not stand behind a patch's plane. Regenerate with other dimensions:
# `python scripts/tube_surfaces.py --radius R --sides N --rim T --outer A --depth D --chamfer C`.
# Friction: the wall rubber-padded like the parallel walls (mu 1.0); the platform bare concrete
# with the anti-slip toe tape (mu 0.6).
#
# To describe your own site: copy this file, edit the surfaces, stances and settings, and pass the
# path to `silvia plan`. Units: m, rad. World frame: z up, x forward, y left; the tube's axis is z.
schema: silvia-scenario/1
name: tube-to-platform
description: Out of a vertical tube (1.0 m across, 12 wall facets) onto the platform around its rim
robot: silvia                    # a bundled robot name, or a path relative to this file

surfaces:                        # normal points out of the material, into free space
  - {name: wall_00, origin: [0.500000, 0.000000, 0.0000], normal: [-1.000000, 0.000000, 0.0], mu: 1.0,
     bounds: [[0.500000, -0.133975, -0.6000], [0.500000, 0.133975, -0.6000], [0.500000, 0.133975, -0.0050], [0.500000, -0.133975, -0.0050]]}
  - {name: wall_01, origin: [0.433013, 0.250000, 0.0000], normal: [-0.866025, -0.500000, 0.0], mu: 1.0,
     bounds: [[0.500000, 0.133975, -0.6000], [0.366025, 0.366025, -0.6000], [0.366025, 0.366025, -0.0050], [0.500000, 0.133975, -0.0050]]}
  - {name: wall_02, origin: [0.250000, 0.433013, 0.0000], normal: [-0.500000, -0.866025, 0.0], mu: 1.0,
     bounds: [[0.366025, 0.366025, -0.6000], [0.133975, 0.500000, -0.6000], [0.133975, 0.500000, -0.0050], [0.366025, 0.366025, -0.0050]]}
  - {name: wall_03, origin: [0.000000, 0.500000, 0.0000], normal: [0.000000, -1.000000, 0.0], mu: 1.0,
     bounds: [[0.133975, 0.500000, -0.6000], [-0.133975, 0.500000, -0.6000], [-0.133975, 0.500000, -0.0050], [0.133975, 0.500000, -0.0050]]}
  - {name: wall_04, origin: [-0.250000, 0.433013, 0.0000], normal: [0.500000, -0.866025, 0.0], mu: 1.0,
     bounds: [[-0.133975, 0.500000, -0.6000], [-0.366025, 0.366025, -0.6000], [-0.366025, 0.366025, -0.0050], [-0.133975, 0.500000, -0.0050]]}
  - {name: wall_05, origin: [-0.433013, 0.250000, 0.0000], normal: [0.866025, -0.500000, 0.0], mu: 1.0,
     bounds: [[-0.366025, 0.366025, -0.6000], [-0.500000, 0.133975, -0.6000], [-0.500000, 0.133975, -0.0050], [-0.366025, 0.366025, -0.0050]]}
  - {name: wall_06, origin: [-0.500000, 0.000000, 0.0000], normal: [1.000000, 0.000000, 0.0], mu: 1.0,
     bounds: [[-0.500000, 0.133975, -0.6000], [-0.500000, -0.133975, -0.6000], [-0.500000, -0.133975, -0.0050], [-0.500000, 0.133975, -0.0050]]}
  - {name: wall_07, origin: [-0.433013, -0.250000, 0.0000], normal: [0.866025, 0.500000, 0.0], mu: 1.0,
     bounds: [[-0.500000, -0.133975, -0.6000], [-0.366025, -0.366025, -0.6000], [-0.366025, -0.366025, -0.0050], [-0.500000, -0.133975, -0.0050]]}
  - {name: wall_08, origin: [-0.250000, -0.433013, 0.0000], normal: [0.500000, 0.866025, 0.0], mu: 1.0,
     bounds: [[-0.366025, -0.366025, -0.6000], [-0.133975, -0.500000, -0.6000], [-0.133975, -0.500000, -0.0050], [-0.366025, -0.366025, -0.0050]]}
  - {name: wall_09, origin: [-0.000000, -0.500000, 0.0000], normal: [0.000000, 1.000000, 0.0], mu: 1.0,
     bounds: [[-0.133975, -0.500000, -0.6000], [0.133975, -0.500000, -0.6000], [0.133975, -0.500000, -0.0050], [-0.133975, -0.500000, -0.0050]]}
  - {name: wall_10, origin: [0.250000, -0.433013, 0.0000], normal: [-0.500000, 0.866025, 0.0], mu: 1.0,
     bounds: [[0.133975, -0.500000, -0.6000], [0.366025, -0.366025, -0.6000], [0.366025, -0.366025, -0.0050], [0.133975, -0.500000, -0.0050]]}
  - {name: wall_11, origin: [0.433013, -0.250000, 0.0000], normal: [-0.866025, 0.500000, 0.0], mu: 1.0,
     bounds: [[0.366025, -0.366025, -0.6000], [0.500000, -0.133975, -0.6000], [0.500000, -0.133975, -0.0050], [0.366025, -0.366025, -0.0050]]}
  - {name: platform_left, origin: [0.0, 0.0, 0.0], normal: [0.0, 0.0, 1.0], mu: 0.6,
     bounds: [[-1.000000, 0.530000, 0.0000], [1.000000, 0.530000, 0.0000], [1.000000, 1.000000, 0.0000], [-1.000000, 1.000000, 0.0000]]}
  - {name: platform_right, origin: [0.0, 0.0, 0.0], normal: [0.0, 0.0, 1.0], mu: 0.6,
     bounds: [[-1.000000, -1.000000, 0.0000], [1.000000, -1.000000, 0.0000], [1.000000, -0.530000, 0.0000], [-1.000000, -0.530000, 0.0000]]}
  - {name: platform_front, origin: [0.0, 0.0, 0.0], normal: [0.0, 0.0, 1.0], mu: 0.6,
     bounds: [[0.530000, -0.530000, 0.0000], [1.000000, -0.530000, 0.0000], [1.000000, 0.530000, 0.0000], [0.530000, 0.530000, 0.0000]]}
  - {name: platform_back, origin: [0.0, 0.0, 0.0], normal: [0.0, 0.0, 1.0], mu: 0.6,
     bounds: [[-1.000000, -0.530000, 0.0000], [-0.530000, -0.530000, 0.0000], [-0.530000, 0.530000, 0.0000], [-1.000000, 0.530000, 0.0000]]}

initial:                         # braced at the top of the tube
  com: [0.0, 0.0, 0.0]           # centre of mass, world: the hips at the rim's height
  rpy: [0.0, 0.0, 0.0]
  feet:
    LF: {p: [0.20, 0.461880, -0.01],  surface: wall_02}
    LM: {p: [0.0, 0.50, -0.01],     surface: wall_03}
    LR: {p: [-0.20, 0.461880, -0.01], surface: wall_04}
    RF: {p: [0.20, -0.461880, -0.01], surface: wall_10}
    RM: {p: [0.0, -0.50, -0.01],    surface: wall_09}
    RR: {p: [-0.20, -0.461880, -0.01], surface: wall_08}

goal:                            # standing on the platform around the rim, the body over the hole
  com: [0.0, 0.0, 0.15]          # the last round's centre of mass: over the middle of the hole (the
                                 # cost alone leaves the body at the edge of the last support)
  feet:
    LF: {p: [0.30, 0.56, 0.0],  surface: platform_left}
    LM: {p: [0.0, 0.58, 0.0],   surface: platform_left}
    LR: {p: [-0.30, 0.56, 0.0], surface: platform_left}
    RF: {p: [0.30, -0.56, 0.0], surface: platform_right}
    RM: {p: [0.0, -0.58, 0.0],  surface: platform_right}
    RR: {p: [-0.30, -0.56, 0.0], surface: platform_right}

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
    foot: 0.25                   # m per round (toe travel): a wall toe reaches the platform in one
                                 # step (0.10 to 0.16 m); smaller keeps the contact table short (only
                                 # the facets within this of a toe get force variables)
  goal_constraint: true          # true: the last round's toes are exactly the goal; false: the
                                 # paper's terminal cost (weights.terminal) pulls them there
  weights:
    terminal: 10000.0            # per m^2 of final toe error (only with goal_constraint: false)
    body_step: 1.0               # per m^2
    rotation_step: 1.0           # per rad^2
    foot_step: 1.0               # per m of toe travel (norm cost: no split moves)
    force_l1: 0.1                # per unit of |f| / (m g), summed over legs and rounds
  foot_step_cost: norm           # norm | squared
  starts: 8                      # initial guesses (stratified over sequence types), run in parallel processes;
                                 # 8 (not 16): this problem has 4x the contacts of parallel-wall per round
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
