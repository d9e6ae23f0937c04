# corpus: a stuck sensor at 1e9 °C
# expect-field: stick_temperature[0].celsius
schema: silvia-emulator-faults/1
seed: 1
drop_replies: {rate: 0.01}
overheat:
- {id: 3, at_s: 1.0}
stick_temperature:
- {id: 3, celsius: 1000000000.0}
