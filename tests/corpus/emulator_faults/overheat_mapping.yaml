# corpus: overheat as a mapping
# expect-field: overheat
schema: silvia-emulator-faults/1
seed: 1
drop_replies: {rate: 0.01}
overheat: {id: 3}
