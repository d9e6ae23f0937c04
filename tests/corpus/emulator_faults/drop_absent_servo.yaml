# corpus: dropping replies of a servo not on the bus
# expect-field: drop_replies.ids[0]
schema: silvia-emulator-faults/1
seed: 1
drop_replies:
  rate: 0.1
  ids: [40]
overheat:
- {id: 3, at_s: 1.0}
