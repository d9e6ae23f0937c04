# corpus: a voltage sag on a servo not on the bus
# expect-field: voltage_sag[0].ids[1]
schema: silvia-emulator-faults/1
seed: 1
drop_replies: {rate: 0.01}
overheat:
- {id: 3, at_s: 1.0}
voltage_sag:
- volts: 9.0
  ids: [1, 77]
