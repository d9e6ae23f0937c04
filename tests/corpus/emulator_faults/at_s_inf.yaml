# corpus: overheat at infinite time
# expect-field: overheat[0].at_s
schema: silvia-emulator-faults/1
seed: 1
drop_replies: {rate: 0.01}
overheat:
- {id: 3, at_s: .inf}
