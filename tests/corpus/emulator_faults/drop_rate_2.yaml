# corpus: a drop rate above 1
# expect-field: drop_replies.rate
schema: silvia-emulator-faults/1
seed: 1
drop_replies: {rate: 2.0}
overheat:
- {id: 3, at_s: 1.0}
