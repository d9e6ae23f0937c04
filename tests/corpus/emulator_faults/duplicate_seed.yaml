# corpus: seed written twice
# expect-field: seed
schema: silvia-emulator-faults/1
seed: 1
seed: 2
drop_replies: {rate: 0.01}
overheat:
- {id: 3, at_s: 1.0}
