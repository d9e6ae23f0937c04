# corpus: servo id 300
# expect-field: silence[0]
schema: silvia-emulator-faults/1
seed: 1
drop_replies: {rate: 0.01}
overheat:
- {id: 3, at_s: 1.0}
silence: [300]
