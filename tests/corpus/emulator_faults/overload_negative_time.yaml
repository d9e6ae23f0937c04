# corpus: overload before time 0
# expect-field: overload[0].at_s
schema: silvia-emulator-faults/1
seed: 1
drop_replies: {rate: 0.01}
overheat:
- {id: 3, at_s: 1.0}
overload:
- {id: 3, at_s: -1.0}
