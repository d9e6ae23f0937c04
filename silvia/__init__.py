"""SiLVIA transition stack: robot model, plans, verification and the command line.

The planner lives in :mod:`planner`, servo drivers and the bus emulator in :mod:`drivers`,
calibration routines in :mod:`calibration`.
"""

import logging

__all__ = ["__version__"]
__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())
