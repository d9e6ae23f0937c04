"""Every physical number of the emulated MX-106(2.0), in one place, with its source.

Sources: [E-MX] the ROBOTIS e-Manual MX-106(2.0) page (https://emanual.robotis.com/docs/en/dxl/mx/mx-106-2/),
as summarised in shared/reference/mx106-protocol2-reference.md section 1. Numbers marked
"assumed" are not published; they are plausible values chosen so that the emulator behaves like a
servo (they are the *hidden truth* a calibration procedure is expected to recover, so every one of
them is a per-servo field).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ServoParams", "RPM_TO_RAD_S", "p_gain_stiffness"]

RPM_TO_RAD_S = 2.0 * math.pi / 60.0
#: Position units per radian (4096 pulses per turn) and the PWM scale (885 = 100 %) [E-MX].
_PULSES_PER_RAD = 4096 / (2.0 * math.pi)
_PWM_FULL = 885.0


def p_gain_stiffness(stall_torque_nm: float, p_gain: float) -> float:
    """Position-loop stiffness [N·m/rad] implied by the P gain: the firmware's PWM output is
    (P/128)·error[pulses] in units of 1/885 of full PWM, and full PWM gives the stall torque, so
    k = stall · (P/128)/885 · 4096/(2π)."""
    return stall_torque_nm * (p_gain / 128.0) / _PWM_FULL * _PULSES_PER_RAD


@dataclass(frozen=True)
class ServoParams:
    """Hidden true parameters of one emulated servo (SI units).

    Geometry: the servo drives a shaft at angle ``phi`` [rad]. Its encoder angle, measured from the
    centre count 2048, is ``direction * phi + zero_offset_error_rad``. Two servos with the same
    ``shaft`` key drive one shaft (a paired joint).
    """

    id: int
    #: Mounting sign of the servo on its shaft: +1, or -1 for the mirrored servo of a pair.
    direction: int = 1
    #: Key of the shaft this servo drives; servos sharing a key are coupled. None: its own shaft.
    shaft: str | None = None
    #: Encoder reading error at true shaft zero [rad] (assembly error calibration must find).
    zero_offset_error_rad: float = 0.0
    #: Start angle of the servo's shaft [rad] (ignored for all but the first servo of a shaft).
    initial_shaft_angle_rad: float = 0.0

    # -- actuator -------------------------------------------------------------------------------
    #: Position-loop stiffness [N·m/rad] at ``reference_p_gain``; it scales linearly with the
    #: Position P Gain(84) actually written. None (the default): derived like the executor's
    #: nominal stiffness, :func:`p_gain_stiffness` (8.4 N·m stall: 41.1 N·m/rad at P = 850). A
    #: number is hidden truth that may differ from that nominal (calibration must find it).
    stiffness_nm_per_rad: float | None = None
    #: Position P Gain at which ``stiffness_nm_per_rad`` holds (the factory value, [E-MX]).
    reference_p_gain: int = 850
    #: Settling time constant of the closed position loop [s] (assumed).
    response_time_s: float = 0.03
    #: Output torque per ampere [N·m/A] (1.615 at 12 V [E-MX] live page).
    torque_constant_nm_per_a: float = 1.615
    #: Stall torque at ``nominal_voltage_v`` [N·m] (8.4 N·m at 12 V, 5.2 A [E-MX]); scales with voltage.
    stall_torque_nm: float = 8.4
    #: No-load speed at ``nominal_voltage_v`` [rad/s] (45 rpm at 12 V [E-MX]); scales with voltage.
    no_load_speed_rad_s: float = 45.0 * RPM_TO_RAD_S
    nominal_voltage_v: float = 12.0
    #: With torque off, the geared shaft holds up to this torque before it is back-driven [N·m] (assumed).
    backdrive_friction_nm: float = 1.5
    #: Viscous resistance of a back-driven shaft [N·m·s/rad] (assumed).
    backdrive_damping_nm_s_per_rad: float = 2.0

    # -- thermal (first order: C dT/dt = P - (T - ambient)/R_th) ------------------------------
    #: Motor winding resistance [ohm] (assumed; copper loss P = I² R).
    winding_resistance_ohm: float = 2.0
    #: Standby current [A] (100 mA [E-MX]); adds V·I_standby of heat.
    standby_current_a: float = 0.1
    #: Case-to-ambient thermal resistance [°C/W] (assumed: 2 A continuous -> about +45 °C).
    thermal_resistance_c_per_w: float = 5.5
    #: Thermal time constant R_th·C [s] (assumed: stall current trips 75 °C in about a minute).
    thermal_time_constant_s: float = 300.0
    ambient_c: float = 25.0
    #: Start temperature [°C]; None: ambient.
    initial_temperature_c: float | None = None

    # -- supply and firmware ------------------------------------------------------------------
    supply_voltage_v: float = 12.0
    #: Overload trips after the current stays above this fraction of stall current ... (assumed)
    overload_current_fraction: float = 0.9
    #: ... for this long [s] (assumed; the e-Manual gives no number).
    overload_time_s: float = 2.0
    #: Period of the firmware's position loop [s] (assumed 1 ms). The I and D gains are read per
    #: period: K_I = I/65536 per period, K_D = D/16 periods, each relative to K_P = P/128.
    control_period_s: float = 0.001
    model_number: int = 321
    firmware_version: int = 45

    # -- measurement noise (off by default) ----------------------------------------------------
    #: Gaussian noise on Present Position [counts, standard deviation], drawn at every physics step.
    position_noise_counts: float = 0.0
    #: Gaussian noise on Present Current, relative to the true current (0.02 = 2 %).
    current_noise_fraction: float = 0.0
    #: Seed of this servo's noise generator (with its id), so noisy runs are repeatable.
    noise_seed: int = 0

    def __post_init__(self) -> None:
        if not 0 <= self.id <= 252:
            raise ValueError(f"servo id must be 0..252, got {self.id}")
        if self.direction not in (1, -1):
            raise ValueError(f"servo {self.id}: direction must be +1 or -1, got {self.direction}")
        if self.stiffness_nm_per_rad is not None and not self.stiffness_nm_per_rad > 0:
            raise ValueError(f"servo {self.id}: stiffness_nm_per_rad must be > 0 (or None: derived "
                             f"from the P gain), got {self.stiffness_nm_per_rad}")
        for name in ("response_time_s", "torque_constant_nm_per_a",
                     "stall_torque_nm", "no_load_speed_rad_s", "nominal_voltage_v",
                     "winding_resistance_ohm", "thermal_resistance_c_per_w",
                     "thermal_time_constant_s", "overload_time_s", "control_period_s",
                     "backdrive_damping_nm_s_per_rad"):
            if not getattr(self, name) > 0:
                raise ValueError(f"servo {self.id}: {name} must be > 0, got {getattr(self, name)}")
        if self.position_noise_counts < 0 or self.current_noise_fraction < 0:
            raise ValueError(f"servo {self.id}: noise levels must be >= 0")
        if self.reference_p_gain <= 0:
            raise ValueError(f"servo {self.id}: reference_p_gain must be > 0")

    @property
    def reference_stiffness_nm_per_rad(self) -> float:
        """The true position-loop stiffness at ``reference_p_gain`` [N·m/rad]."""
        if self.stiffness_nm_per_rad is not None:
            return self.stiffness_nm_per_rad
        return p_gain_stiffness(self.stall_torque_nm, self.reference_p_gain)

    @property
    def stall_current_a(self) -> float:
        return self.stall_torque_nm / self.torque_constant_nm_per_a
