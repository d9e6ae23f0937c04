"""Calibration routines: joint virtual-spring stiffness, servo pair offsets, robot constants.

Nothing is implemented here yet (a later issue). The emulator already carries the hidden true
parameters these routines will have to recover (drivers/emulator/params.py).
"""
