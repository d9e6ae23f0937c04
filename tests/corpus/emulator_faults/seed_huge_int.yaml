# corpus: seed of 10**40
# expect-field: seed
schema: silvia-emulator-faults/1
seed: 10000000000000000000000000000000000000000
drop_replies: {rate: 0.01}
overheat:
- {id: 3, at_s: 1.0}
