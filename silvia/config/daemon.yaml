# Daemon settings (silvia daemon; silvia/daemon/). Every field is required.
# Units: Hz, s, rad.
schema: silvia-daemon/1

hold:
  rate_hz: 50                       # between rounds: re-send the held goals this often (one sync write)
  status_every: 5                   # read telemetry every N hold ticks (for status / watch)
  gil_switch_interval_s: 0.0005     # s: sys.setswitchinterval; the loop waits at most about this long
                                    # for the interpreter lock held by another thread of the daemon
                                    # (Python's default 5 ms; docs: README "The daemon", measured)
  gc_freeze: true                   # gc.freeze() after start-up (the collector skips start-up objects)

start:
  posture_tolerance_rad: 0.05       # start refuses when a joint is farther than this from the plan's round 0

planning:
  timeout_s: 600                    # a solve in the worker process is killed after this long
  niceness: 10                      # the worker runs at lower CPU priority than the control loop
  workers: 1                        # planner processes (silvia plan --workers): leave the other cores to the loop
  scheduler: batch                  # the worker's Linux scheduling policy: other | batch (CPU-bound: it
                                    # never preempts the loop on a wake-up) | idle (runs only on an
                                    # otherwise idle CPU: best for the loop, but a busy host starves it)
  own_session: true                 # the worker in a session of its own (setsid). With Linux's scheduler
                                    # autogroups (on by default) every session shares CPU as ONE group:
                                    # a worker in the daemon's session spends the daemon's share, and
                                    # niceness inside the group cannot prevent that; in its own session
                                    # its CPU is charged to its own group (the daemon stops it on exit)

socket:
  name: silvia/daemon.sock          # default path under $XDG_RUNTIME_DIR (--socket overrides it)
  max_clients: 16
  subscriber_queue: 256             # events buffered per subscriber; a slow client loses the oldest
  accept_timeout_s: 30              # how long a start/next/retry/retreat reply waits for the loop's checks
