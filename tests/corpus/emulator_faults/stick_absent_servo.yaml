# corpus: a stuck sensor on a servo not on the bus
# expect-field: stick_temperature[0].id
schema: silvia-emulator-faults/1
seed: 1
drop_replies: {rate: 0.01}
overheat:
- {id: 3, at_s: 1.0}
stick_temperature:
- {id: 77, celsius: 40}
