# SiLVIA robot description. Every physical number of the robot lives here; no code hides one.
#
# Units: SI (m, kg, N·m, rad). Body frame: x forward, y left, z up, origin at the geometric
# centre of the hip plane. Legs are serial chains in URDF semantics:
#   T = T(mount); for each joint: T = T · T(xyz, rpy) · Rot(axis, q); toe = T · toe
# with T(xyz, rpy) = translation xyz and rotation Rz(yaw)·Ry(pitch)·Rx(roll).
#
# Geometry. The paper gives no link lengths, so this is a chosen, plausible SiLVIA: a
# yaw-pitch-pitch leg with coxa 0.05 m, femur 0.22 m and tibia 0.26 m (reach 0.53 m from the
# hip-yaw axis), corner hips at x = ±0.22 m, y = ±0.17 m and middle hips at y = ±0.20 m. These are
# the numbers of the linear-programming probe in shared/reference/domain-notes.md, so its
# feasibility table can be compared with the planner. Each leg's x axis points away from the body
# (yaw +90° on the left, -90° on the right); positive hip pitch and knee lift the leg.
# scripts/max_jt.py computes max||J^T||_inf of this geometry over the joint limits, for
# comparison with the paper's constant stored below.
schema: silvia-robot/1
name: silvia
mass: 10.0                 # kg, the whole robot (the paper: "around 10 kg")
com: [0.0, 0.0, 0.0]       # centre of mass in the body frame, m
gravity: 9.81              # m/s^2
leg_names: [LF, LM, LR, RF, RM, RR]

limits:
  tau_max: 27.0            # N·m per joint: a pair of MX-106 (the paper's figure)
  max_jt_inf: 0.9635       # m: the paper's max||J^T||_inf, used by the 'bound' torque model

# Toe contact: SiLVIA's toes are rubber-capped points (force, no moment). min_margin is the least
# support margin (docs/planner.md, "Support margin": the largest push, as a fraction of m·g along
# any axis, or twist m·g·L about any axis, L = 0.278 m, the hips' largest distance from the COM)
# that every round of a plan must keep; `silvia plan` refuses plans below it unless asked
# (--min-margin). 0.1 tolerates a push of 10 % of the weight, or a centre of mass 2.8 cm off
# where the model puts it (a moment m·g·0.028 m), on top of S_mu and S_tau.
toe_contact:
  model: point
  min_margin: 0.1

# Motion limits of the executor's trajectories (silvia/execution; docs/execution.md). Chosen, not
# measured: well below the MX-106's no-load speed (45 rpm = 4.7 rad/s at 12 V) so that a paired
# joint under load keeps up with its goal.
motion:
  swing_clearance_m: 0.04          # m: a swing toe lifts this far along its surface normal
  joint_velocity_rad_s: 1.0        # rad/s, every joint, goal and expected posture
  joint_acceleration_rad_s2: 4.0   # rad/s^2, every joint
  min_leg_singular_value_m: 0.02   # m: smallest singular value of a loaded leg's Jacobian; below
                                   # it the leg's Cartesian stiffness (J k^-1 J^T)^-1 is refused

# Nominal stance: toe positions in each leg's mount frame for standing on flat ground at
# body height `height` (m). Used for the sphere reach model's centre and as an IK seed.
nominal_stance:
  height: 0.21
  toe_in_mount: [0.36, 0.0, -0.21]

legs:
  LF:
    mount: {xyz: [0.22, 0.17, 0.0], rpy: [0.0, 0.0, 1.570796326795]}
    joints:
      - {name: LF_hip_yaw,   xyz: [0.0, 0.0, 0.0],  rpy: [0.0, 0.0, 0.0], axis: [0, 0, 1],  limits: [-1.047198, 1.047198]}
      - {name: LF_hip_pitch, xyz: [0.05, 0.0, 0.0], rpy: [0.0, 0.0, 0.0], axis: [0, -1, 0], limits: [-1.745329, 1.745329]}
      - {name: LF_knee,      xyz: [0.22, 0.0, 0.0], rpy: [0.0, 0.0, 0.0], axis: [0, -1, 0], limits: [-2.617994, 0.523599]}
    toe: [0.26, 0.0, 0.0]
  LM:
    mount: {xyz: [0.0, 0.2, 0.0], rpy: [0.0, 0.0, 1.570796326795]}
    joints:
      - {name: LM_hip_yaw,   xyz: [0.0, 0.0, 0.0],  rpy: [0.0, 0.0, 0.0], axis: [0, 0, 1],  limits: [-1.047198, 1.047198]}
      - {name: LM_hip_pitch, xyz: [0.05, 0.0, 0.0], rpy: [0.0, 0.0, 0.0], axis: [0, -1, 0], limits: [-1.745329, 1.745329]}
      - {name: LM_knee,      xyz: [0.22, 0.0, 0.0], rpy: [0.0, 0.0, 0.0], axis: [0, -1, 0], limits: [-2.617994, 0.523599]}
    toe: [0.26, 0.0, 0.0]
  LR:
    mount: {xyz: [-0.22, 0.17, 0.0], rpy: [0.0, 0.0, 1.570796326795]}
    joints:
      - {name: LR_hip_yaw,   xyz: [0.0, 0.0, 0.0],  rpy: [0.0, 0.0, 0.0], axis: [0, 0, 1],  limits: [-1.047198, 1.047198]}
      - {name: LR_hip_pitch, xyz: [0.05, 0.0, 0.0], rpy: [0.0, 0.0, 0.0], axis: [0, -1, 0], limits: [-1.745329, 1.745329]}
      - {name: LR_knee,      xyz: [0.22, 0.0, 0.0], rpy: [0.0, 0.0, 0.0], axis: [0, -1, 0], limits: [-2.617994, 0.523599]}
    toe: [0.26, 0.0, 0.0]
  RF:
    mount: {xyz: [0.22, -0.17, 0.0], rpy: [0.0, 0.0, -1.570796326795]}
    joints:
      - {name: RF_hip_yaw,   xyz: [0.0, 0.0, 0.0],  rpy: [0.0, 0.0, 0.0], axis: [0, 0, 1],  limits: [-1.047198, 1.047198]}
      - {name: RF_hip_pitch, xyz: [0.05, 0.0, 0.0], rpy: [0.0, 0.0, 0.0], axis: [0, -1, 0], limits: [-1.745329, 1.745329]}
      - {name: RF_knee,      xyz: [0.22, 0.0, 0.0], rpy: [0.0, 0.0, 0.0], axis: [0, -1, 0], limits: [-2.617994, 0.523599]}
    toe: [0.26, 0.0, 0.0]
  RM:
    mount: {xyz: [0.0, -0.2, 0.0], rpy: [0.0, 0.0, -1.570796326795]}
    joints:
      - {name: RM_hip_yaw,   xyz: [0.0, 0.0, 0.0],  rpy: [0.0, 0.0, 0.0], axis: [0, 0, 1],  limits: [-1.047198, 1.047198]}
      - {name: RM_hip_pitch, xyz: [0.05, 0.0, 0.0], rpy: [0.0, 0.0, 0.0], axis: [0, -1, 0], limits: [-1.745329, 1.745329]}
      - {name: RM_knee,      xyz: [0.22, 0.0, 0.0], rpy: [0.0, 0.0, 0.0], axis: [0, -1, 0], limits: [-2.617994, 0.523599]}
    toe: [0.26, 0.0, 0.0]
  RR:
    mount: {xyz: [-0.22, -0.17, 0.0], rpy: [0.0, 0.0, -1.570796326795]}
    joints:
      - {name: RR_hip_yaw,   xyz: [0.0, 0.0, 0.0],  rpy: [0.0, 0.0, 0.0], axis: [0, 0, 1],  limits: [-1.047198, 1.047198]}
      - {name: RR_hip_pitch, xyz: [0.05, 0.0, 0.0], rpy: [0.0, 0.0, 0.0], axis: [0, -1, 0], limits: [-1.745329, 1.745329]}
      - {name: RR_knee,      xyz: [0.22, 0.0, 0.0], rpy: [0.0, 0.0, 0.0], axis: [0, -1, 0], limits: [-2.617994, 0.523599]}
    toe: [0.26, 0.0, 0.0]

# Servo map: what the driver layer needs (parsed by drivers/servo_map.py; docs/drivers.md).
# Each joint is driven by two MX-106(2.0) servos on one Protocol 2.0 bus. Joint angle from a
# servo's raw position (pulses, 4096/rev):
#   q = direction · (raw - 2048) · 2π/4096 - zero_offset
# direction -1 marks the mirrored servo of the pair; velocity and current are multiplied by it
# too, so the joint torque is torque_constant · (d0·I0 + d1·I1), positive towards +q.
# zero_offset (per servo) and the calibrated torque constants are NOT here: they live in the
# calibration file in use (silvia-calibration/1, docs/calibration.md), so calibrating never changes
# this file's sha256. The driver refuses to enable torque on a pair whose two servos disagree by
# more than monitor.pair_disagreement_rad.
servos:
  model_number: 321                # MX-106(2.0)
  min_firmware: 39                 # Protocol 2.0 on MX needs firmware 39 or later
  baud_rate: 3000000               # bps: 100 Hz goals + telemetry of 36 servos need > 1.43 Mbps
                                   # (silvia/execution/wire.py); the Python SDK opens at most 4 Mbps
  return_delay_time_us: 0          # the default 500 µs costs 18 ms per 36-servo sync read
  status_return_level: 2           # 2: every instruction answered (write acknowledgements)
  operating_mode: 3                # 3: position control
  drive_mode: 0                    # direction is handled in software (see `direction`)
  temperature_limit_c: 75          # firmware shutdown threshold, °C
  torque_constant_nm_per_a: 1.615  # per servo, N·m/A (e-Manual, 12 V); calibration refines it
  stall_torque_nm: 8.4             # per servo, N·m at 12 V, 5.2 A (e-Manual MX-106 spec; 8.0 at 11.1 V,
                                   # 10.0 at 14.8 V): the nominal VJM stiffness is derived from it
  position_gains: {p: 850, i: 0, d: 0}   # control-table units (K = P/128 ...)
  monitor:                         # how the joint layer judges the bus and the pairs
    num_retry: 2                   # extra tries per transaction (each silent try costs ~34 ms)
    loss_window_s: 0.25            # s without a good reply before a joint is reported lost
    pair_disagreement_rad: 0.05    # |q0 - q1| above this: zero offsets wrong (torque refused)
    fight_current_a: 1.0           # both currents above this with opposite sign: fighting
    temperature_spread_c: 10.0     # pair temperatures further apart: a suspect (stuck) sensor
    quiet_guard_slack_s: 0.002     # s: after a failed transaction the driver waits for the line to be
                                   # quiet for USB latency timer + Return Delay Time + the longest reply's
                                   # wire time + this (firmware turnaround and the reader's scheduling)
                                   # before it sends again, and discards what arrived (docs/drivers.md)
  joints:
    LF_hip_yaw: {servos: [1, 2], direction: [1, -1]}
    LF_hip_pitch: {servos: [3, 4], direction: [1, -1]}
    LF_knee: {servos: [5, 6], direction: [1, -1]}
    LM_hip_yaw: {servos: [7, 8], direction: [1, -1]}
    LM_hip_pitch: {servos: [9, 10], direction: [1, -1]}
    LM_knee: {servos: [11, 12], direction: [1, -1]}
    LR_hip_yaw: {servos: [13, 14], direction: [1, -1]}
    LR_hip_pitch: {servos: [15, 16], direction: [1, -1]}
    LR_knee: {servos: [17, 18], direction: [1, -1]}
    RF_hip_yaw: {servos: [19, 20], direction: [1, -1]}
    RF_hip_pitch: {servos: [21, 22], direction: [1, -1]}
    RF_knee: {servos: [23, 24], direction: [1, -1]}
    RM_hip_yaw: {servos: [25, 26], direction: [1, -1]}
    RM_hip_pitch: {servos: [27, 28], direction: [1, -1]}
    RM_knee: {servos: [29, 30], direction: [1, -1]}
    RR_hip_yaw: {servos: [31, 32], direction: [1, -1]}
    RR_hip_pitch: {servos: [33, 34], direction: [1, -1]}
    RR_knee: {servos: [35, 36], direction: [1, -1]}
