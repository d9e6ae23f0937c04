"""Settings of the body simulation (``silvia-sim/1`` YAML, default ``silvia/config/sim.yaml``)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from silvia.yamlio import Validator, load_yaml_file

__all__ = ["SIM_SCHEMA", "SimSettings", "default_sim_settings_path", "load_sim_settings"]

SIM_SCHEMA = "silvia-sim/1"


@dataclass(frozen=True)
class SimSettings:
    """See silvia/config/sim.yaml for what each number means and why it has its value."""

    force_tolerance_n: float
    moment_tolerance_nm: float
    slip_force_tolerance_n: float
    slip_moment_tolerance_nm: float
    max_iterations: int
    max_step_m: float
    max_step_rad: float
    ik_tolerance_m: float
    stability_every_steps: int
    release_force_n: float
    landing_depth_m: float
    max_slide_per_iteration_m: float
    friction_tolerance: float
    slip_fall_m: float
    reach_error_m: float
    stability_margin: float
    max_tilt_rad: float
    max_step_rotation_rad: float
    max_step_translation_m: float
    gearbox_hold_stiffness_nm_per_rad: float
    bar_end_stiffness_n_per_m: float


def default_sim_settings_path() -> Path:
    return Path(__file__).resolve().parents[1] / "config" / "sim.yaml"


def load_sim_settings(path: str | os.PathLike[str] | None = None) -> SimSettings:
    """Read and validate a ``silvia-sim/1`` file (default: the bundled one); errors name the field."""
    p = Path(path) if path is not None else default_sim_settings_path()
    v = Validator(load_yaml_file(p, expect_schema=SIM_SCHEMA), source=str(p))
    v.reject_unknown(["schema", "equilibrium", "contacts", "fall", "gearbox", "bar_toes"])
    bt = v.child("bar_toes")
    bt.reject_unknown(["end_stiffness_n_per_m"])
    eq, ct, fa, gb = v.child("equilibrium"), v.child("contacts"), v.child("fall"), v.child("gearbox")
    eq.reject_unknown(["force_tolerance_n", "moment_tolerance_nm", "slip_force_tolerance_n",
                       "slip_moment_tolerance_nm", "max_iterations", "max_step_m",
                       "max_step_rad", "ik_tolerance_m", "stability_every_steps"])
    ct.reject_unknown(["release_force_n", "landing_depth_m", "max_slide_per_iteration_m", "friction_tolerance"])
    fa.reject_unknown(["slip_distance_m", "reach_error_m", "stability_margin", "max_tilt_rad",
                       "max_step_rotation_rad", "max_step_translation_m"])
    gb.reject_unknown(["hold_stiffness_nm_per_rad"])
    return SimSettings(
        force_tolerance_n=eq.number("force_tolerance_n", positive=True),
        moment_tolerance_nm=eq.number("moment_tolerance_nm", positive=True),
        slip_force_tolerance_n=eq.number("slip_force_tolerance_n", positive=True),
        slip_moment_tolerance_nm=eq.number("slip_moment_tolerance_nm", positive=True),
        max_iterations=eq.integer("max_iterations", minimum=1),
        max_step_m=eq.number("max_step_m", positive=True),
        max_step_rad=eq.number("max_step_rad", positive=True),
        ik_tolerance_m=eq.number("ik_tolerance_m", positive=True),
        stability_every_steps=eq.integer("stability_every_steps", minimum=1),
        release_force_n=ct.number("release_force_n", nonnegative=True),
        landing_depth_m=ct.number("landing_depth_m", nonnegative=True),
        max_slide_per_iteration_m=ct.number("max_slide_per_iteration_m", positive=True),
        friction_tolerance=ct.number("friction_tolerance", nonnegative=True),
        slip_fall_m=fa.number("slip_distance_m", positive=True),
        reach_error_m=fa.number("reach_error_m", positive=True),
        stability_margin=fa.number("stability_margin", nonnegative=True),
        max_tilt_rad=fa.number("max_tilt_rad", positive=True),
        max_step_rotation_rad=fa.number("max_step_rotation_rad", positive=True),
        max_step_translation_m=fa.number("max_step_translation_m", positive=True),
        gearbox_hold_stiffness_nm_per_rad=gb.number("hold_stiffness_nm_per_rad", positive=True),
        bar_end_stiffness_n_per_m=bt.number("end_stiffness_n_per_m", positive=True),
    )
