"""What the planner returns: per-start results, candidates in physical units, plan results.

The bottom of the planner's solve modules (problem <- results <- fixed <- homotopy <- diagnose <-
solve): it imports only the problem and the sequence reader.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import planner.bar_toes as bar_toes
from planner.problem import ProblemStructure, TransitionProblem
from planner.sequence import ContactSequence, contact_sequence
from silvia.bartoe import angular_jacobian_world
from silvia.errors import KinematicsError
from silvia.scenario import PlannerSettings

__all__ = ["Candidate", "Diagnosis", "FAMILIES", "PlanResult", "StartResult", "to_candidate"]

FAMILIES = ("torque", "friction", "reach")


@dataclass
class Diagnosis:
    blocking: list[str]  # families whose relaxation alone yields a plan
    needs: dict[str, float] = field(default_factory=dict)  # family -> use of its real limit in the relaxed plan
    combined: bool = False  # only relaxing all of them together helps
    message: str = ""



@dataclass
class StartResult:
    start: int
    success: bool
    status: str  # IPOPT return status of the last stage run
    iterations: int  # summed over the homotopy stages
    time_s: float
    x: np.ndarray | None = None
    failed_stage: tuple[float, float] | None = None  # (sigma, rho) of the stage that failed
    candidate: "Candidate | None" = None  # its reduction, when run_starts(candidates=True) made it


@dataclass
class Candidate:
    """A converged start, reduced to physical quantities (SI) and its contact sequence."""

    start: int
    sequence: ContactSequence
    cost: float
    cost_terms: dict[str, float]
    iterations: int
    com: np.ndarray  # (M+1, 3) m
    rpy: np.ndarray  # (M+1, 3) rad
    p: np.ndarray  # (M+1, N, 3) m
    f: np.ndarray  # (M+1, N, 3) N, world frame
    f_contact: np.ndarray  # (M+1, N, S, 3) N, per surface, contact frame (t1, t2, n)
    q: np.ndarray  # (M+1, N, n) rad
    max_friction_use: float  # max |f_t| / ((mu/S_mu) f_n) over loaded feet
    max_torque_use: float  # max |tau| / (tau_max/S_tau), exact Jacobian
    max_force_bound_use: float  # max |f|_inf / (tau_max/(S_tau max||J^T||))
    tau_c: np.ndarray | None = None  # (M+1, N, 3) N·m, world: contact torques (bar toes; None: point toes)


@dataclass
class PlanResult:
    status: str  # "solved" | "infeasible"
    candidates: list[Candidate]  # distinct sequences, best first
    starts: list[StartResult]
    settings: PlannerSettings
    structure: ProblemStructure
    solve_time_s: float
    build_time_s: float
    diagnosis: Diagnosis | None = None  # why, when infeasible

    @property
    def best(self) -> Candidate | None:
        return self.candidates[0] if self.candidates else None


def to_candidate(problem: TransitionProblem, settings: PlannerSettings, res: StartResult) -> Candidate:
    """Physical quantities of a converged start; unloaded feet get exactly zero force."""
    if res.x is None:
        raise ValueError(f"start {res.start} did not converge ({res.status}); it has no solution to export")
    sc, robot = problem.scenario, problem.robot
    v = problem.unpack(res.x)
    M, N = problem.M, problem.N
    mg = robot.weight
    com = np.vstack([np.array(sc.initial_com)[None], v["com"]])
    rpy = np.vstack([np.array(sc.initial_rpy)[None], v["rpy"]])
    p = np.concatenate([np.array([sc.initial_feet[leg].p for leg in problem.legs])[None], v["p"]], axis=0)
    Fc = v["F"].copy()  # (M+1, N, S, 3), units of m·g
    names = [s.name for s in problem.surfaces]
    seq = contact_sequence(problem.legs, names, p, Fc[..., 2], force_threshold=settings.force_threshold,
                           move_threshold=settings.move_threshold)
    rot = np.stack([s.rotation for s in problem.surfaces])  # (S, 3, 3) contact -> world
    for j in range(M + 1):
        for i in range(N):
            keep = seq.surfaces[j][i]
            # a toe in a corner (on the ground and at a wall's foot) may load both surfaces; a plan
            # names one surface per toe, so its whole force is expressed in the frame of the surface
            # carrying the most (silvia.verify then checks that surface's cone with all of it)
            total = np.einsum("sab,sb->a", rot, Fc[j, i]) if keep is not None else None
            Fc[j, i] = 0.0
            if total is not None:
                k = names.index(keep)
                Fc[j, i, k] = rot[k].T @ total
    Fc *= mg
    f = np.einsum("sab,jisb->jia", np.stack([s.rotation for s in problem.surfaces]), Fc)
    if "q" in v:
        q = v["q"].copy()
    else:
        q = np.zeros((M + 1, N, max(problem.nq)))
        for j in range(M + 1):
            for i, leg in enumerate(problem.legs):
                try:
                    q[j, i, : problem.nq[i]] = problem.kin.ik_world(leg, com[j], rpy[j], p[j, i])
                except KinematicsError:
                    q[j, i] = np.nan  # unreachable: the sphere model allowed it; verify will say so
    tau_c = bar_toes.candidate_torques(problem, res.x, q, rpy, seq.surfaces)
    fric, torque, fbound = 0.0, 0.0, 0.0
    tau_lim = robot.tau_max / settings.s_tau
    f_lim = robot.tau_max / (settings.s_tau * problem.max_jt(settings))
    for j in range(M + 1):
        for i, leg in enumerate(problem.legs):
            s_name = seq.surfaces[j][i]
            if s_name is None:
                continue
            s = names.index(s_name)
            fn = Fc[j, i, s, 2]
            mu_eff = problem.surfaces[s].mu / settings.s_mu
            fric = max(fric, float(np.hypot(Fc[j, i, s, 0], Fc[j, i, s, 1]) / (mu_eff * fn)))
            fbound = max(fbound, float(np.max(np.abs(f[j, i])) / f_lim))
            if np.all(np.isfinite(q[j, i])):
                jac = problem.kin.jacobian_world(leg, rpy[j], q[j, i, : problem.nq[i]])
                jt = jac.T @ f[j, i] + angular_jacobian_world(problem.kin, leg, rpy[j], q[j, i, : problem.nq[i]]).T @ tau_c[j, i]
                torque = max(torque, float(np.max(np.abs(jt)) / tau_lim))
    ev = problem.evaluate(res.x, problem.parameters(settings, 1.0, 0.0))
    terms = {k: ev[k] for k in problem.cost_terms}
    return Candidate(res.start, seq, ev["cost"], terms, res.iterations, com, rpy, p, f, Fc, q, fric, torque, fbound,
                     tau_c if "D" in problem.var.index else None)
