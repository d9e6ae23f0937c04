"""Calibration routines (``silvia calibrate ...``, docs/calibration.md).

* :mod:`calibration.pairs`: zero offsets of the two servos of each joint (and their Homing Offset);
* :mod:`calibration.torque_constant`: each servo's torque constant from known loads;
* :mod:`calibration.stiffness`: each joint's virtual-spring stiffness k (the k of VJM), toe blocked;
* :mod:`calibration.jacobian`: the offline constant max‖Jᵀ‖∞ over the joint limits.

The routines run on real servos and on the emulator through the same code: what differs is the
:class:`~calibration.rig.Rig` (operator and real time, or the emulator's lockstep time and loads).
They import the core and the drivers, never the simulated robot body (which sits behind the
emulator, where a real robot would be). Results are ``silvia-calibration/1`` files
(:mod:`silvia.calibration_data`).
"""
