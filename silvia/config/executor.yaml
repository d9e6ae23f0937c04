# Executor settings: the streaming loop and the safety monitors (silvia/execution/).
# Every field is required: a safety threshold never falls back to a default hidden in code.
# Units: Hz, s, rad, °C, N·m (as fractions of the plan's limit where said).
schema: silvia-executor/1

loop:
  rate_hz: 100                   # goal stream rate (one sync write of all 36 servos per tick)
  telemetry_every: 1             # one telemetry sync read every N ticks (1: every tick)
  wire_budget_fraction: 0.8      # a tick's bytes on the wire must fit in this fraction of the period
  log_telemetry_every: 10        # write every Nth telemetry frame to the JSONL event log

temperature:                     # relative to the servo map's temperature_limit_c (firmware shutdown)
  warn_below_limit_c: 20         # warn at limit - 20 (55 °C with the 75 °C limit)
  abort_below_limit_c: 10        # abort at limit - 10 (65 °C): well before the firmware cuts torque

torque:                          # per joint (both servos), from current: |tau| vs tau_max / S_tau
  warn_fraction: 0.9             # warn above 0.9 x tau_max/S_tau
  abort_margin: 1.05             # abort above 1.05 x tau_max/S_tau. Plans use the limit fully (max torque
                                 # use 1.00), a swing toe letting go overshoots the loaded legs by ~3 % for
                                 # a few ticks, and an MX-106 pair stalls at 16.8 N·m = 1.12 x (27/1.8):
                                 # the margin sits between (quantisation: 5.4 mN·m per current count)
  abort_samples: 3               # consecutive fresh samples above the limit before aborting

tracking:                        # |measured - expected| per joint (expected: the compliant posture)
  warn_rad: 0.05
  abort_rad: 0.15
  abort_samples: 3

pair:
  abort_samples: 5               # consecutive frames with the pair fighting or disagreeing

communication:
  stale_warn_frames: 3           # consecutive frames a servo misses before a warning
                                 # (lost: silent for longer than the servo map's loss_window_s -> abort)

can:                             # CAN safety channel (optional: --can CHANNEL)
  heartbeat_timeout_s: 0.25      # no fresh operator heartbeat for this long -> abort
  abort_on_heartbeat_loss: true

contact_torque:                  # the plan's contact torques tau_c (N·m, per toe; docs/planner.md "Bar toes")
  tolerance_nm: 0.05             # A bar toe gives its torque passively (the executor commands joint angles;
                                 # the VJM offsets carry J_w^T tau_c): the gate refuses a tau_c beyond what
                                 # the bar can give, (L/2)·f_n across it and friction about the normal, by
                                 # more than this, and any larger torque a toe cannot give at all: about a
                                 # bar's own axis (it rolls) or on a point toe. Below it a torque is solver
                                 # noise (plans carry 1e-6 N·m), dropped by the trajectories.
swing:                           # swing toes between rounds (the planner plans rounds, not swing paths)
  idle_standoff_m: 0.01          # m: a toe the plan leaves unloaded at its surface through a round (landed
                                 # with zero force, still unloaded at the round's end, not carried) waits
                                 # this far off the surface (silvia.execution.idle, docs/execution.md "Idle
                                 # toes"). Left touching it, the body's pose error loads it (steps 3-1-2-2,
                                 # round 2: 0.5 N nominal, up to 3.6 N with +-1 deg joint zero offsets);
                                 # 10 mm is several times such errors at the toe and a quarter of the
                                 # swing clearance (0.04 m). 0: idle toes stay on their surfaces
  obstacle_clearance_m: 0.02     # m: a carry passes at least this far from every obstacle volume of the
                                 # plan; the lift (motion.swing_clearance_m, 0.04) is raised until it does
                                 # (chosen: the toe is modelled as a point, and the executed spline may
                                 # leave the straight line by up to 5 mm; 2 cm covers that with room for
                                 # the toe's real size and a brick placed a little off its nominal place)
  place_force_n: 3.0             # N: a toe put down on its surface (place; an idle toe's touch) then presses on
                                 # with this normal force before anything else loads it, commanded through the
                                 # VJM offsets as a force distribution: the other toes take the reaction inside
                                 # mu/S_mu and tau_max/S_tau, or the gate refuses the plan (silvia.execution.press,
                                 # docs/execution.md "The press"). Placed with zero force, half a count of goal
                                 # rounding on each joint can leave a toe short of its surface: up to 0.85 N of its
                                 # normal load on the bundled plans (0.10 to 0.36 mm at 0.6 to 8.2 N/mm along the
                                 # normal); 3 N keeps at least 2 N on it, 3 % of the weight. 0: no press
