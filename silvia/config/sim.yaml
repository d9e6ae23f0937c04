# Settings of the quasi-static robot body behind the emulator (silvia/sim, docs/sim.md).
# Units: SI (m, N, N·m, rad). Each number says what it is and why it has this value.
schema: silvia-sim/1

equilibrium:
  force_tolerance_n: 1.0e-4        # N: net force left on the body at a solved equilibrium
  moment_tolerance_nm: 1.0e-5      # N·m: net moment about the COM left at a solved equilibrium
  slip_force_tolerance_n: 0.5      # N: while toes slide, Newton may stall near the equilibrium
  slip_moment_tolerance_nm: 0.1    # N·m: (the cone is not smooth); this close is accepted, and
                                   # the next step refines it (0.5 % of the weight)
  max_iterations: 60               # Newton iterations per physics step before "no equilibrium"
  max_step_m: 0.01                 # m: largest body translation per Newton iteration (damping)
  max_step_rad: 0.05               # rad: largest body rotation per Newton iteration
  ik_tolerance_m: 1.0e-11          # m: a stance toe is on its contact point within this. It sets a
                                   # floor under the net force Newton can reach: ~ this x the body's
                                   # stiffness, which a nearly stretched stance leg makes large (k/sigma^2:
                                   # 1.1e5 N/m at sigma_min 25 mm, 2e5 at the gate's 20 mm). At 1e-9 that
                                   # floor (1e-4 N) sat at force_tolerance_n and the solver stalled at
                                   # 7e-5 N / 1.1e-5 N·m: a false "no equilibrium" fall (ground-walk-tripod
                                   # 1-1-2-2, round 4). 1e-11 keeps it 50x below; Newton converges
                                   # quadratically, so it costs about one more IK iteration
  stability_every_steps: 10        # the body's stiffness is recomputed from scratch at least this
                                   # often (and whenever the contacts change); in between, the
                                   # solver's own Jacobian of the step stands in for it

contacts:
  release_force_n: 1.0             # N: a stance toe pulled off its surface harder than this lets go
                                   # (above the ~0.5 N that one count of goal rounding makes, so a
                                   # goal = present position does not lift toes). Below it a
                                   # toe's contact is "touching": a slide made pressed on by
                                   # less than this is not counted in slip_distance_m (the toe
                                   # moves with its leg as a lifted toe would: docs/sim.md)
  landing_depth_m: 1.0e-6          # m: a swing toe this far into a surface has landed on it (a toe
                                   # that just let go sits exactly on it and must not re-land)
  max_slide_per_iteration_m: 0.005 # m: how far a slipping toe moves per Newton iteration (damping)
  friction_tolerance: 1.0e-6       # relative: |f_t| up to mu·f_n·(1 + this) still sticks

fall:
  slip_distance_m: 0.02            # m: a toe that slides further than this since it landed, while
                                   # pressed on by at least release_force_n: fall
  reach_error_m: 1.0e-4            # m: a stance toe the leg cannot reach by more than this: fall
  stability_margin: 1.0e-3         # N/m: the body's smallest stiffness (rotations per body length)
                                   # must stay above this, else it tips (two supports, a line)
  max_tilt_rad: 0.6                # rad: the body turned further than this from level: fall
  max_step_rotation_rad: 0.1       # rad: a body turning more than this in ONE physics step (20 ms)
  max_step_translation_m: 0.05     # m:   or moving more than this lost its support and went over,
                                   # even if a lifted toe catches it (not checked on the step the
                                   # robot is first let go onto its legs)

gearbox:                           # a joint whose servos all have torque off holds by friction
  hold_stiffness_nm_per_rad: 200.0 # N·m/rad: stiffness of the held gear train below its friction

bar_toes:                          # a bar toe (robot description toe_contact: {model: bar}; its length,
                                   # axis and legs come from there): a rigid bar whose two ends touch
  end_stiffness_n_per_m: 1.0e+5    # N/m: stiffness of each end contact, along the normal and across the
                                   # bar (a padded end: 1 mm under 100 N). Two ends at ±L/2 resist the
                                   # bar tipping across itself and turning about the normal with
                                   # k·L²/2 (0.5 N·m/mrad for L = 0.1 m), each up to what the ends can
                                   # give ((L/2)·f_n and (L/2)·(mu·f_n - |f_t|)); rolling about its own
                                   # axis is free. Stiff against the joints (82 N·m/rad): the bar holds
                                   # the tip, the servos' springs set the load
