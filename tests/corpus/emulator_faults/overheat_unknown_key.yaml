# corpus: misspelt overheat key
# expect-field: overheat[0]
schema: silvia-emulator-faults/1
seed: 1
drop_replies: {rate: 0.01}
overheat:
- {id: 3, when: 1.0}
