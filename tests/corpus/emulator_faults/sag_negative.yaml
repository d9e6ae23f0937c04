# corpus: negative supply voltage
# expect-field: voltage_sag[0].volts
schema: silvia-emulator-faults/1
seed: 1
drop_replies: {rate: 0.01}
overheat:
- {id: 3, at_s: 1.0}
voltage_sag:
- {volts: -1.0}
