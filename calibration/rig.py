"""What a routine needs from the world around the robot: time, the operator, known loads, output.

The routines are the same code on hardware and on the emulator; only the rig differs:

* :class:`OperatorRig` (hardware): waits in real time, tells the operator what to do and waits for
  Enter (typing ``q`` aborts), and asks the operator to apply a known load;
* :class:`EmulatorRig`: steps the emulator's simulated time (lockstep), applies loads with
  ``set_external_torque`` and answers its own confirmations (logged).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

from calibration.errors import CalibrationAborted

__all__ = ["EmulatorRig", "OperatorRig", "Rig"]

logger = logging.getLogger(__name__)


class Rig:
    """Base: progress goes to ``out`` (print by default). Subclasses implement the three hooks."""

    def __init__(self, out: Callable[[str], None] = print):
        self.out = out

    def report(self, text: str) -> None:
        """One progress line: what is measured, which joint, how far along."""
        self.out(text)

    def wait(self, seconds: float) -> None:
        raise NotImplementedError

    def confirm(self, instruction: str) -> None:
        """Tell the operator what to set up and wait until it is done."""
        raise NotImplementedError

    def apply_load(self, joint: str, torque_nm: float, lever_hint: str = "") -> None:
        """Apply a known external torque [N·m, joint frame, towards +q] to a joint (0: remove it)."""
        raise NotImplementedError


class OperatorRig(Rig):
    """Real hardware: real time, and a person who confirms each set-up step."""

    def __init__(self, gravity: float, lever_m: float, out: Callable[[str], None] = print,
                 ask: Callable[[str], str] = input, sleep: Callable[[float], None] = time.sleep):
        super().__init__(out)
        self.ask = ask
        self.sleep = sleep
        self.gravity = gravity          # m/s² (the robot description's)
        self.lever_m = lever_m          # m: where the operator hangs the known mass (settings file)

    def wait(self, seconds: float) -> None:
        self.sleep(seconds)

    def confirm(self, instruction: str) -> None:
        answer = self.ask(f"{instruction}\n  press Enter when done (q + Enter aborts): ")
        if answer.strip().lower() in ("q", "quit", "abort"):
            raise CalibrationAborted("aborted by the operator; the robot holds its posture")

    def apply_load(self, joint: str, torque_nm: float, lever_hint: str = "") -> None:
        if torque_nm == 0:
            self.confirm(f"{joint}: remove the load (nothing may touch the leg)")
            return
        r = self.lever_m
        mass = abs(torque_nm) / (self.gravity * r)
        way = "+q (the joint's positive direction)" if torque_nm > 0 else "-q"
        self.confirm(f"{joint}: apply {torque_nm:+.2f} N·m: with the link after {joint} horizontal, hang "
                     f"{mass:.3f} kg at {r:.2f} m from the joint axis so that it pulls towards {way}"
                     + (f" ({lever_hint})" if lever_hint else ""))


class EmulatorRig(Rig):
    """The emulator in lockstep: ``wait`` advances simulated time (servos and, if attached, the body)."""

    def __init__(self, emulator: Any, out: Callable[[str], None] = print):
        super().__init__(out)
        self.emulator = emulator

    def wait(self, seconds: float) -> None:
        if getattr(self.emulator, "realtime", False):
            time.sleep(seconds)
        else:
            self.emulator.advance(seconds)

    def confirm(self, instruction: str) -> None:
        logger.info("(emulator, no operator) %s", instruction)

    def apply_load(self, joint: str, torque_nm: float, lever_hint: str = "") -> None:
        self.emulator.set_external_torque(joint, torque_nm)
