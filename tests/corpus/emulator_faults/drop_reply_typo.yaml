# corpus: misspelt drop_replies
# expect-field: drop_reply
schema: silvia-emulator-faults/1
seed: 1
overheat:
- {id: 3, at_s: 1.0}
drop_reply: {rate: 0.01}
