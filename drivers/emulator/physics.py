"""Quasi-static shaft dynamics: one shaft, driven by one servo or by the two servos of a joint.

Each servo i with torque on acts on the shaft angle ``phi`` through its position loop, a spring

    tau_i = sat(k_i * (goal_i - theta_i)),  theta_i = s_i * phi + e_i,  |tau_i| <= tau_max_i

(s_i its mounting sign, e_i its hidden zero-offset error, k_i proportional to the P gain) and a
damping ``b_i = k_i * T_i`` that makes the loop settle with time constant T_i. The shaft moves as

    B * dphi/dt = sum_i s_i * tau_i(phi) + tau_ext,    |dphi/dt| <= v_max

integrated implicitly (linearised about phi with the unsaturated stiffnesses), so any step size is
stable and the rest state is exactly the equilibrium sum_i s_i tau_i + tau_ext = 0. With every
servo's torque off, the gearbox holds up to the sum of their back-drive frictions and beyond that
is back-driven against a viscous resistance.

A shaft can be *clamped* (:meth:`Shaft.clamp`) by whatever holds the other end of the joint (the
robot-body simulation, :mod:`silvia.sim`): it then sits at the given angle, its velocity is the
change over the step, and its servos compute torque, current, heat and their protections at that
angle, exactly as at any other angle; ``external_torque_nm`` records the load that holds it there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from drivers.emulator.servo import EmulatedServo

__all__ = ["Shaft", "servo_torque"]


def servo_torque(servos: list[EmulatedServo], controls: list, phi: float) -> tuple[float, float]:
    """(torque [N·m] the servos with torque on put on a shaft at angle ``phi`` [rad, joint frame],
    their linear stiffness [N·m/rad]: the sum of the unsaturated k_i).

    The one spring law of a paired joint, Σ_i s_i·sat(k_i (goal_i − (s_i·phi + e_i))): the shaft
    dynamics below and the robot body behind the emulator (silvia.sim) both use it.
    """
    torque, stiffness = 0.0, 0.0
    for s, c in zip(servos, controls):
        if not c.active:
            continue
        p = s.params
        tau, saturated = s.spring_torque(c, p.direction * phi + p.zero_offset_error_rad)
        torque += p.direction * tau
        if not saturated:
            stiffness += c.k
    return torque, stiffness


@dataclass
class Shaft:
    """A physical output shaft [rad, joint frame] and the servos that drive it."""

    name: str
    servos: list[EmulatedServo]
    angle_rad: float = 0.0
    velocity_rad_s: float = 0.0
    external_torque_nm: float = 0.0
    tripped: list[tuple[int, int]] = field(default_factory=list)
    #: Angle imposed from outside [rad] (None: the shaft moves by its own dynamics).
    clamp_rad: float | None = None

    def clamp(self, angle_rad: float, external_torque_nm: float) -> None:
        """Hold the shaft at ``angle_rad`` from the next step on, under the load that keeps it
        there (for a static load: minus the servos' torque at that angle). Call with the bus lock
        held (from a step hook)."""
        self.clamp_rad = float(angle_rad)
        self.external_torque_nm = float(external_torque_nm)

    def release(self) -> None:
        """Let the shaft move by its own dynamics again, unloaded."""
        self.clamp_rad = None
        self.external_torque_nm = 0.0

    def encoder_angle(self, servo: EmulatedServo, phi: float | None = None) -> float:
        p = servo.params
        return p.direction * (self.angle_rad if phi is None else phi) + p.zero_offset_error_rad

    def step(self, dt: float, sim_time_s: float) -> None:
        """Advance by ``dt`` seconds; trips (servo id, bits) are appended to :attr:`tripped`."""
        if dt <= 0:
            return
        phi = self.angle_rad
        controls = [s.control() for s in self.servos]
        if self.clamp_rad is not None:
            dphi = self.clamp_rad - phi
            self.angle_rad = phi = self.clamp_rad
            self.velocity_rad_s = dphi / dt
            self._after(controls, phi, dt, sim_time_s)
            return
        if any(c.active for c in controls):
            spring, k_lin = servo_torque(self.servos, controls, phi)
            force = self.external_torque_nm + spring
            on = [c for c in controls if c.active]
            damping = max(sum(c.damping for c in on), 1e-9)
            v_max = min(c.speed_limit for c in on)
            dphi = dt * force / (damping + dt * k_lin)
        else:
            friction = sum(s.params.backdrive_friction_nm for s in self.servos)
            damping = sum(s.params.backdrive_damping_nm_s_per_rad for s in self.servos)
            v_max = max(s.params.no_load_speed_rad_s for s in self.servos)
            excess = abs(self.external_torque_nm) - friction
            dphi = 0.0 if excess <= 0 else math.copysign(dt * excess / damping, self.external_torque_nm)
        limit = v_max * dt
        dphi = max(-limit, min(limit, dphi))
        self.angle_rad = phi = phi + dphi
        self.velocity_rad_s = dphi / dt
        self._after(controls, phi, dt, sim_time_s)

    def _after(self, controls: list, phi: float, dt: float, sim_time_s: float) -> None:
        for s, c in zip(self.servos, controls):
            d = s.params.direction
            bits = s.after_step(c, d * phi + s.params.zero_offset_error_rad, d * self.velocity_rad_s,
                                dt, sim_time_s)
            if bits:
                self.tripped.append((s.params.id, bits))

    def refresh(self, sim_time_s: float) -> None:
        """Re-publish the present values without moving (after a write or a fault)."""
        for s in self.servos:
            s.encoder_rad = self.encoder_angle(s)
            s.refresh_present(sim_time_s)
