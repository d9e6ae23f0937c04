"""Turn a solved candidate into a self-contained :class:`silvia.plan.Plan`."""

from __future__ import annotations

import datetime as _dt

import numpy as np

from planner.results import Candidate, PlanResult
from silvia import __version__
from silvia.plan import LegRound, Plan, PlanParameters, Round
from silvia.scenario import Scenario

__all__ = ["plan_from_candidate"]


def plan_from_candidate(scenario: Scenario, result: PlanResult, cand: Candidate) -> Plan:
    s = result.settings
    robot = scenario.robot
    legs = list(robot.leg_names)
    rounds = []
    for j in range(cand.p.shape[0]):
        lr = {}
        for i, leg in enumerate(legs):
            surf = cand.sequence.surfaces[j][i]
            nq = len(robot.leg(leg).joints)
            lr[leg] = LegRound(cand.p[j, i].copy(), cand.f[j, i].copy(), surf, "stance" if surf else "swing",
                               cand.q[j, i, :nq].copy())
        rounds.append(Round(j, cand.com[j].copy(), cand.rpy[j].copy(), lr))
    params = PlanParameters(
        s_mu=s.s_mu, s_tau=s.s_tau, tau_max=robot.tau_max, switchability=s.switchability,
        torque_model=s.torque_model, reach_model=s.reach_model,
        max_jt_inf=s.max_jt_inf if s.max_jt_inf is not None else robot.max_jt_inf, rounds=s.rounds,
        step_limits={"body": list(s.step_limits.body), "rotation": list(s.step_limits.rotation),
                     "foot": s.step_limits.foot},
        goal_tolerance=s.goal_tolerance, force_threshold=s.force_threshold, move_threshold=s.move_threshold,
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
        created=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    )
