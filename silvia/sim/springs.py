"""Each joint's true spring, read from the emulated servos that drive it (one model, not a copy).

Per physics step, :class:`JointSprings` takes one :meth:`EmulatedServo.control` snapshot of every
servo (goal, P gain, torque limit, torque on/off) and then evaluates, at any joint angle ``q``,
the torque the servos put on the joint, Σ_i s_i · τ_i(s_i·q + e_i), with τ_i from the emulator's
own :meth:`EmulatedServo.spring_torque` (hidden stiffness, zero-offset error e_i, mounting sign
s_i, saturation, integrator state), and its stiffness (the sum of the unsaturated k_i).

A joint whose servos all have torque off is held by its gear train up to the summed back-drive
friction of its servos (the emulator's own number), as a stiff spring around a hold angle that
follows the joint while torque is on and slips when the friction is exceeded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drivers.emulator import BusEmulator
from drivers.emulator.physics import servo_torque

__all__ = ["JointSprings"]


@dataclass
class _Joint:
    name: str
    servos: list          # EmulatedServo
    friction_nm: float
    hold_rad: float       # gearbox hold angle (used while every servo's torque is off)


class JointSprings:
    """The springs of the joints ``joint_names`` (shafts of the same names on ``emulator``)."""

    def __init__(self, emulator: BusEmulator, joint_names: list[str], hold_stiffness_nm_per_rad: float):
        self.names = list(joint_names)
        self.hold_k = hold_stiffness_nm_per_rad
        self._joints = []
        for name in self.names:
            shaft = emulator.shaft(name)
            self._joints.append(_Joint(name, list(shaft.servos),
                                       sum(s.params.backdrive_friction_nm for s in shaft.servos),
                                       shaft.angle_rad))
        self._controls: list[list] = [[] for _ in self._joints]
        self.active = np.zeros(len(self._joints), dtype=bool)

    def snapshot(self) -> None:
        """Read every servo's position loop as configured now (call once per physics step)."""
        for k, j in enumerate(self._joints):
            cs = [s.control() for s in j.servos]
            self._controls[k] = cs
            self.active[k] = any(c.active for c in cs)

    def torque(self, idx: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(torque on the joint [N·m, + towards +q], stiffness [N·m/rad]) for joints ``idx`` at
        angles ``q`` (same shape; any leading batch shape)."""
        q = np.asarray(q, dtype=float)
        idx = np.broadcast_to(np.asarray(idx), q.shape)
        tau = np.zeros(q.shape)
        kk = np.zeros(q.shape)
        for pos in np.ndindex(q.shape):
            k = int(idx[pos])
            qq = float(q[pos])
            j = self._joints[k]
            t = 0.0
            stiff = 0.0
            if self.active[k]:
                t, stiff = servo_torque(j.servos, self._controls[k], qq)
            else:
                raw = self.hold_k * (j.hold_rad - qq)
                if abs(raw) >= j.friction_nm:
                    t = float(np.copysign(j.friction_nm, raw))
                else:
                    t, stiff = raw, self.hold_k
            tau[pos] = t
            kk[pos] = stiff
        return tau, kk

    def settle(self, idx: np.ndarray, q: np.ndarray) -> None:
        """After an equilibrium: a held gear train that slipped follows; one under torque tracks q."""
        for k, qq in zip(np.asarray(idx).ravel(), np.asarray(q, dtype=float).ravel()):
            j = self._joints[k]
            if self.active[k]:
                j.hold_rad = float(qq)
            else:
                lim = j.friction_nm / self.hold_k
                j.hold_rad = float(min(max(j.hold_rad, qq - lim), qq + lim))

    def track(self, k: int, q: float) -> None:
        """A joint moving freely (swing leg): its gear train holds wherever it is."""
        self._joints[k].hold_rad = float(q)
