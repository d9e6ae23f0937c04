"""Settings of the calibration routines, from ``silvia/config/calibration.yaml`` (schema
``silvia-calibration-settings/1``); every field is documented in that file."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from silvia.yamlio import Validator, load_yaml_file

__all__ = ["DEFAULT_SETTINGS_PATH", "JacobianSettings", "MonitorLimits", "PairSettings", "Settings",
           "StiffnessSettings", "TorqueConstantSettings", "load_settings"]

DEFAULT_SETTINGS_PATH = Path(__file__).resolve().parents[1] / "silvia" / "config" / "calibration.yaml"
SCHEMA = "silvia-calibration-settings/1"


@dataclass(frozen=True)
class MonitorLimits:
    torque_limit_nm: float
    temperature_limit_c: float


@dataclass(frozen=True)
class StiffnessSettings:
    range_rad: float
    steps_per_side: int
    settle_s: float
    samples: int
    sample_interval_s: float
    min_r2: float
    max_residual_fraction: float
    max_hysteresis_fraction: float
    max_follow_fraction: float
    min_torque_span_nm: float
    preload_n: float
    preload_k_guess_nm_per_rad: float
    preload_mu: float
    assumed_mu: float


@dataclass(frozen=True)
class PairSettings:
    posture_steps_counts: tuple[tuple[int, int], ...]
    settle_s: float
    samples: int
    sample_interval_s: float
    light_load_nm: float
    max_load_change_counts: float
    no_load_current_a: float


@dataclass(frozen=True)
class TorqueConstantSettings:
    loads_nm: tuple[float, ...]
    differential_rad: tuple[float, ...]
    settle_s: float
    samples: int
    sample_interval_s: float
    min_r2: float
    lever_m: float


@dataclass(frozen=True)
class JacobianSettings:
    grid: int


@dataclass(frozen=True)
class Settings:
    max_age_days: float
    monitor: MonitorLimits
    stiffness: StiffnessSettings
    pairs: PairSettings
    torque_constant: TorqueConstantSettings
    jacobian: JacobianSettings
    source: str | None = None


def _count_pairs(v: Validator) -> tuple[tuple[int, int], ...]:
    out = []
    for i in range(len(v.sequence(min_length=1))):
        c = v.child(i)
        c.sequence(length=2)
        pair = []
        for k in range(2):
            x = c.child(k).data
            if isinstance(x, bool) or not isinstance(x, int) or abs(x) > 20:
                raise c.child(k).error(f"expected an integer number of counts within ±20, got {x!r}")
            pair.append(int(x))
        out.append((pair[0], pair[1]))
    return tuple(out)


def load_settings(path: str | os.PathLike[str] = DEFAULT_SETTINGS_PATH) -> Settings:
    """Read and validate the settings file (errors name the file and the field)."""
    src = str(path)
    v = Validator(load_yaml_file(path, expect_schema=SCHEMA), source=src)
    v.reject_unknown(("schema", "max_age_days", "monitor", "stiffness", "pairs", "torque_constant", "jacobian"))
    m = v.child("monitor")
    m.reject_unknown(("torque_limit_nm", "temperature_limit_c"))
    s = v.child("stiffness")
    s.reject_unknown([f for f in StiffnessSettings.__dataclass_fields__])
    p = v.child("pairs")
    p.reject_unknown([f for f in PairSettings.__dataclass_fields__])
    t = v.child("torque_constant")
    t.reject_unknown([f for f in TorqueConstantSettings.__dataclass_fields__])
    j = v.child("jacobian")
    j.reject_unknown(("grid",))
    stiff = StiffnessSettings(
        range_rad=s.number("range_rad", positive=True, maximum=0.2),
        steps_per_side=s.integer("steps_per_side", minimum=2, maximum=50),
        settle_s=s.number("settle_s", positive=True), samples=s.integer("samples", minimum=1),
        sample_interval_s=s.number("sample_interval_s", nonnegative=True),
        min_r2=s.number("min_r2", minimum=0.0, maximum=1.0),
        max_residual_fraction=s.number("max_residual_fraction", positive=True),
        max_hysteresis_fraction=s.number("max_hysteresis_fraction", positive=True),
        max_follow_fraction=s.number("max_follow_fraction", positive=True),
        min_torque_span_nm=s.number("min_torque_span_nm", positive=True),
        preload_n=s.number("preload_n", nonnegative=True, maximum=200.0),
        preload_k_guess_nm_per_rad=s.number("preload_k_guess_nm_per_rad", positive=True),
        preload_mu=s.number("preload_mu", nonnegative=True, maximum=2.0),
        assumed_mu=s.number("assumed_mu", positive=True, maximum=2.0))
    loads = t.vector("loads_nm")
    if sum(1 for x in loads if x != 0) < 1:
        raise t.child("loads_nm").error("needs at least one non-zero load")
    return Settings(
        max_age_days=v.number("max_age_days", positive=True),
        monitor=MonitorLimits(m.number("torque_limit_nm", positive=True),
                              m.number("temperature_limit_c", positive=True, maximum=80.0)),
        stiffness=stiff,
        pairs=PairSettings(
            posture_steps_counts=_count_pairs(p.child("posture_steps_counts")), settle_s=p.number("settle_s", positive=True),
            samples=p.integer("samples", minimum=1), sample_interval_s=p.number("sample_interval_s", nonnegative=True),
            light_load_nm=p.number("light_load_nm", nonnegative=True),
            max_load_change_counts=p.number("max_load_change_counts", positive=True),
            no_load_current_a=p.number("no_load_current_a", positive=True)),
        torque_constant=TorqueConstantSettings(
            loads_nm=loads, differential_rad=t.vector("differential_rad"), settle_s=t.number("settle_s", positive=True),
            samples=t.integer("samples", minimum=1), sample_interval_s=t.number("sample_interval_s", nonnegative=True),
            min_r2=t.number("min_r2", minimum=0.0, maximum=1.0), lever_m=t.number("lever_m", positive=True, maximum=1.0)),
        jacobian=JacobianSettings(j.integer("grid", minimum=3, maximum=401)),
        source=src)
