"""Turn a solved candidate into a self-contained :class:`silvia.plan.Plan`."""

from __future__ import annotations

import dataclasses
import datetime as _dt

import numpy as np

from planner.results import Candidate, PlanResult
from silvia import __version__
from silvia.kinematics import RobotKinematics
from silvia.margin import MarginResult, characteristic_length, round_margin
from silvia.plan import LegRound, Plan, PlanParameters, Round
from silvia.scenario import Scenario

__all__ = ["plan_from_candidate"]


_RECORDED_ELSEWHERE = {
    "s_mu", "s_tau", "switchability", "torque_model", "reach_model", "max_jt_inf", "rounds", "step_limits",
    "goal_tolerance", "force_threshold", "move_threshold", "min_support_legs", "min_support_force", "min_margin",
}


def _other_settings(s: object) -> dict:  # type: ignore[type-arg]
    """Every planner setting not already a named plan parameter, as plain YAML data."""
    out = {}
    for f in dataclasses.fields(s):  # type: ignore[arg-type]
        if f.name in _RECORDED_ELSEWHERE:
            continue
        v = getattr(s, f.name)
        if dataclasses.is_dataclass(v):
            v = {k: (list(x) if isinstance(x, tuple) else x) for k, x in dataclasses.asdict(v).items()}
        out[f.name] = list(v) if isinstance(v, tuple) else v
    radii = out.pop("reach_radius_per_leg", ())
    if radii:  # a mapping in the file, as in the scenario (silvia verify reads it); absent when none
        out["reach_radius_per_leg"] = {leg: float(r) for leg, r in radii}
    return out


def plan_from_candidate(scenario: Scenario, result: PlanResult, cand: Candidate,
                        kin: RobotKinematics | None = None, margins_out: list[MarginResult] | None = None) -> Plan:
    """The plan of one candidate, with every round's support margin (silvia.margin).

    ``margins_out``, when given, receives each round's :class:`MarginResult` (for the verifier)."""
    s = result.settings
    robot = scenario.robot
    kin = kin if kin is not None else RobotKinematics(robot)
    length = characteristic_length([leg.mount_xyz for leg in robot.legs], robot.com)
    legs = list(robot.leg_names)
    rounds = []
    for j in range(cand.p.shape[0]):
        lr = {}
        for i, leg in enumerate(legs):
            surf = cand.sequence.surfaces[j][i]
            nq = len(robot.leg(leg).joints)
            lr[leg] = LegRound(cand.p[j, i].copy(), cand.f[j, i].copy(), surf, "stance" if surf else "swing",
                               cand.q[j, i, :nq].copy(), np.zeros(3) if cand.tau_c is None else cand.tau_c[j, i].copy())
        rnd = Round(j, cand.com[j].copy(), cand.rpy[j].copy(), lr)
        m = round_margin(robot, scenario.surfaces, rnd, s.s_mu, s.s_tau, kin, length)
        if margins_out is not None:
            margins_out.append(m)
        rounds.append(dataclasses.replace(rnd, margin=m.margin, margin_weakest=m.weakest))
    params = PlanParameters(
        s_mu=s.s_mu, s_tau=s.s_tau, tau_max=robot.tau_max, switchability=s.switchability,
        torque_model=s.torque_model, reach_model=s.reach_model,
        max_jt_inf=s.max_jt_inf if s.max_jt_inf is not None else robot.max_jt_inf, rounds=s.rounds,
        step_limits={"body": list(s.step_limits.body), "rotation": list(s.step_limits.rotation),
                     "foot": s.step_limits.foot,
                     **({"foot_per_leg": dict(s.step_limits.foot_per_leg)} if s.step_limits.foot_per_leg else {})},
        goal_tolerance=s.goal_tolerance, force_threshold=s.force_threshold, move_threshold=s.move_threshold,
        min_support_legs=s.min_support_legs, min_support_force=s.min_support_force,
        min_margin=s.margin_limit(robot), margin_length=length, settings=_other_settings(s),
    )
    solver = {
        "planner": f"silvia {__version__} (CasADi + IPOPT, {s.complementarity.method} complementarity homotopy)",
        "status": result.status,
        "cost": float(cand.cost),
        "cost_terms": {k: float(v) for k, v in cand.cost_terms.items()},
        "start": cand.start,
        "starts": s.starts,
        "seed": s.seed,
        "converged_starts": int(sum(r.success for r in result.starts)),
        "iterations": int(cand.iterations),
        "solve_time_s": round(float(result.solve_time_s), 4),
        "max_friction_use": round(cand.max_friction_use, 6),
        "max_torque_use": round(cand.max_torque_use, 6),
        "tipping_rounds": cand.sequence.tipping_rounds(),
        "min_margin": round(min(float(r.margin) for r in rounds), 6),  # type: ignore[arg-type]
        "alternatives": [
            {"sequence": c.sequence.name, "lifted": [list(x) for x in c.sequence.lifted], "cost": float(c.cost)}
            for c in result.candidates if c is not cand
        ],
    }
    sc_src = {"name": scenario.name, "source": scenario.source, "sha256": scenario.sha256}
    rb_src = {"source": robot.source, "sha256": robot.sha256}
    return Plan(
        robot=robot, surfaces=scenario.surfaces,
        goal={leg: np.array(scenario.goal_feet[leg].p) for leg in legs},
        goal_surfaces={leg: scenario.goal_feet[leg].surface for leg in legs},
        parameters=params, sequence=cand.sequence.name, lifted=[list(x) for x in cand.sequence.lifted],
        rounds=rounds, solver=solver, scenario_data=scenario.data, scenario_source=sc_src, robot_source=rb_src,
        created=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"), obstacles=scenario.obstacles,
    )
