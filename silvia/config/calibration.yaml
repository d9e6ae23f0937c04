# Settings of the calibration routines (`silvia calibrate ...`, docs/calibration.md).
# Units: SI (rad, N·m, A, s, °C). Loaded by calibration/settings.py; unknown keys are refused.
schema: silvia-calibration-settings/1

max_age_days: 90                 # a calibration older than this loads with a warning

monitor:                         # every routine aborts (hold, then back to the start posture) past these
  torque_limit_nm: 12.0          # |joint torque| of any joint of the leg being measured (a pair stalls at ~16.8)
  temperature_limit_c: 65.0      # hottest servo of those joints (the firmware shuts down at 75)

stiffness:                       # toe blocked against a fixed surface, one joint at a time
  range_rad: 0.05                # at most: the commanded position is swept through ±range around the hold position
                                 # (less for a joint whose sweep would load the toe beyond the cone below)
  steps_per_side: 4              # steps from 0 to +range (and to −range): 4 x 4 + 1 = 17 points
  settle_s: 0.3                  # wait after each step before sampling
  samples: 5                     # telemetry frames averaged per point
  sample_interval_s: 0.02
  min_r2: 0.995                  # refuse a fit whose R² is lower
  max_residual_fraction: 0.03    # refuse when the RMS residual exceeds this fraction of the torque span
  max_hysteresis_fraction: 0.06  # refuse when the two sweep directions differ by more than this fraction of the span
  max_follow_fraction: 0.2       # refuse when the joint itself moved more than this fraction of the commanded range
                                 # (the toe is not blocked: it slipped or lifted)
  min_torque_span_nm: 0.5        # refuse when the sweep changed the torque by less (toe not touching)
  preload_n: 30.0                # the routine first presses the toe down onto its block with about this force,
                                 # so that neither sweep direction lifts it (more than the sweep's force change)
  preload_k_guess_nm_per_rad: 80.0   # k used only to turn that force into goal offsets (the result does not use it)
  preload_mu: 0.5                # the preload may lean this far from the block's normal (tangential/normal) ...
  assumed_mu: 0.7                # ... and each sweep keeps the toe force inside this friction cone: the block must
                                 # be at least this rough (rubber toe on a rough block), else the toe slips (refused)

pairs:                           # servo pair zero offsets, leg free (no contact)
  posture_steps_counts: [[0, 0], [1, 0], [0, 1], [2, 0], [0, 2], [-1, 0], [0, -1], [3, 0], [0, -3]]
                                 # goal moves [servo 0, servo 1] in encoder counts around the hold position:
                                 # the shaft comes to rest at fractions of a count, so rounding averages out
  settle_s: 0.3
  samples: 8
  sample_interval_s: 0.02
  light_load_nm: 1.0             # the light load applied for the second measurement
  max_load_change_counts: 1.0    # the disagreement under load must match the one at rest within this
  no_load_current_a: 0.25        # --write: each servo's |current| must be below this (joint carries no load)

torque_constant:                 # known loads on a free joint, per servo
  loads_nm: [-3.0, -1.5, 1.5, 3.0]
  differential_rad: [-0.03, 0.0, 0.03]   # servo 0 vs servo 1 goal difference, to tell the two servos apart
  settle_s: 0.4
  samples: 8
  sample_interval_s: 0.02
  min_r2: 0.99
  lever_m: 0.20                  # hardware: the operator hangs the known mass this far from the joint axis

jacobian:
  grid: 41                       # grid points per joint before the local refinement
