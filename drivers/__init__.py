"""Everything that touches the servos: bus interface, Dynamixel backend, paired joints,
the wire-level MX-106 bus emulator and the CAN safety channel."""

import logging

logging.getLogger(__name__).addHandler(logging.NullHandler())
