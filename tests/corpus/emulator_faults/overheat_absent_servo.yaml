# corpus: overheat of a servo not on the bus
# expect-field: overheat[1].id
schema: silvia-emulator-faults/1
seed: 1
drop_replies: {rate: 0.01}
overheat:
- {id: 3, at_s: 1.0}
- {id: 99, at_s: 1.0}
