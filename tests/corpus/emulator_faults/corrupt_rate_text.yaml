# corpus: corrupt rate as text
# expect-field: corrupt_crc.rate
schema: silvia-emulator-faults/1
seed: 1
drop_replies: {rate: 0.01}
overheat:
- {id: 3, at_s: 1.0}
corrupt_crc: {rate: x}
