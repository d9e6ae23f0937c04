# corpus: no temperature section
# expect-field: temperature
schema: silvia-executor/1
loop: {rate_hz: 100, telemetry_every: 1, wire_budget_fraction: 0.8, log_telemetry_every: 10}
torque: {warn_fraction: 0.9, abort_margin: 1.02, abort_samples: 3}
tracking: {warn_rad: 0.05, abort_rad: 0.15, abort_samples: 3}
pair: {abort_samples: 5}
communication: {stale_warn_frames: 3}
can: {heartbeat_timeout_s: 0.25, abort_on_heartbeat_loss: true}
