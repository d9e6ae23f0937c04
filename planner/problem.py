"""Build the transition NLP once; solve it many times with different data.

Decision variables (forces scaled by m·g, everything else SI):

=========  ===================  ===========================================================
name       shape                meaning
=========  ===================  ===========================================================
com        (M, 3)               centre of mass of rounds 1..M, world [m]
rpy        (M, 3)               body roll, pitch, yaw of rounds 1..M [rad]
p          (M, N, 3)            toe positions of rounds 1..M, world [m]
q          (M+1, N, n)          joint angles of rounds 0..M [rad] (exact kinematics only)
F          (M+1, N, S, 3)       contact force of leg i on surface s in the surface's contact
                                frame (t1, t2, n), in units of m·g, rounds 0..M
=========  ===================  ===========================================================

Round 0 is the given initial stance (com, rpy, p are parameters; its forces and joint angles are
planned so that the plan file is statically valid from its first line).

Parameters (change without rebuilding): the relaxation sigma, mu/S_mu per surface, the initial
stance, the goal and the cost weights. Limits that enter only as constraint bounds (torque,
force bound, step sizes, reach radius) are passed as lbg/ubg, also without rebuilding.

Constraints, by family (see :attr:`TransitionProblem.groups`):
equilibrium (forces and moments about the COM), kinematics (p = FK(c, rpy, q)) or reach_sphere,
non_penetration (d >= 0 on unbounded surfaces), complementarity (F_n·d <= sigma),
contact_region (F_n·edge <= 0 on bounded surfaces), friction (|F_t| <= (mu/S_mu) F_n, as an inscribed 8-sided pyramid),
torque (|J(q)^T f| <= tau_max/S_tau) or force_bound (|f|_inf <= tau_max/(S_tau·max||J^T||)),
no_slip (F_n·|dp| <= sigma), step_body, step_rotation, step_foot, switchability
(F_n[j-1]·F_n[j] <= sigma for j >= 2), and optionally support (at least K legs carrying at least
f_min each in every round j >= 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

import planner.bar_toes as bar_toes
import planner.leg_reach as leg_reach
from planner.landing import LandingTerms
from planner.obstacles import ObstacleTerms, pin_still_legs
from planner.pin_steps import keep_pinned_steps
from planner.pinned import pinned_toe_rows
from silvia.kinematics import RobotKinematics, rpy_to_matrix
from silvia.scenario import PlannerSettings, Scenario, Surface

__all__ = ["ConstraintGroup", "NlpOutcome", "ProblemStructure", "TransitionProblem", "build_problem", "contact_table",
           "fits", "same_task"]

# Smoothing constants: large enough to keep the Hessian's curvature moderate (2/eps), see _smooth_norm.
_EPS_ABS = 1e-2  # smoothing of |F_t| in the force cost, units of m·g (about 1 N on SiLVIA)
_EPS_STEP = 1e-3  # smoothing of ||dp|| in the no-slip products, m
_EPS_STEP_COST = 1e-4  # smoothing of ||dp|| in the norm step cost (_smooth_norm), m; docs/planner.md "Step cost"
_EPS_STEP_COARSE = 1e-3  # ... in the first penalty stages from a raw guess (step_cost_eps), m
_FINE_FROM = 1000.0  # x the first penalty: where the fine smoothing starts (the first stage after a presolve)
_CONE_FACETS = 8  # friction pyramid inscribed in the circular cone
_BIG_FORCE = 5.0  # upper bound on any scaled force component (5 m·g)
QUICK_MAX_ITER = 100  # iteration cap of the presolve solver (see TransitionProblem.solver)
DROP_CONSTANT_ROWS = True  # solve_nlp leaves out rows the bounds make constant (False: the old path, for comparison)
PRESOLVED_MAX_ITER = 20  # iteration cap of a penalty stage run from a presolved point (planner.homotopy; was 30)
PRESOLVED_BOUND_PUSH = 1e-4  # IPOPT bound_push and bound_frac of that stage (IPOPT's default, 1e-2, before)
SETTLE_MAX_ITER = 30  # cap of the "settle" stage (M = 3, 4), the value it was measured with
_SOLVER_KINDS: dict[str, dict[str, Any]] = {
    "homotopy": {},
    "presolved": {"ipopt.max_iter": PRESOLVED_MAX_ITER, "ipopt.bound_push": PRESOLVED_BOUND_PUSH,
                  "ipopt.bound_frac": PRESOLVED_BOUND_PUSH},
    "smooth": {"ipopt.mu_oracle": "loqo"},
    "quick": {"ipopt.mu_oracle": "loqo", "ipopt.max_iter": QUICK_MAX_ITER},
    # the post-presolve stage for 3 <= M <= planner.homotopy.SETTLE_MAX_ROUNDS: from the presolved
    # point itself (IPOPT's default pushes every variable 1e-2 off its bounds, which spoils the
    # complementarity of that point; then it never settled within the cap at M >= 4)
    "settle": {"ipopt.max_iter": SETTLE_MAX_ITER, "ipopt.mu_init": 1e-4, "ipopt.bound_push": 1e-6,
               "ipopt.bound_frac": 1e-6},
    # the polish of a settled or presolved point for M >= 3 (complementary, nearly its own polish):
    # from that point too; M = 4: 4 iterations instead of 23 to 40 with "smooth", M = 8: 4 to 30
    # instead of 26 to 132
    "polish_settled": {"ipopt.mu_init": 1e-4, "ipopt.bound_push": 1e-6, "ipopt.bound_frac": 1e-6},
    # the penalty stage of a warm-started start (planner.homotopy.WARM_SETTLE): from the previous
    # solution itself, uncapped; built only when a plan has warm points (planner.homotopy.run_starts)
    "warm_settle": {"ipopt.mu_init": 1e-4, "ipopt.bound_push": 1e-6, "ipopt.bound_frac": 1e-6},
}
SETTLE_ROUNDS = (3, 4)  # M for which the post-presolve stage is "settle" (planner.homotopy.post_presolve_kind)


@dataclass(frozen=True)
class ProblemStructure:
    """What changes the NLP's shape (a new build); everything else is data."""

    rounds: int
    switchability: bool
    torque_model: str
    reach_model: str
    foot_step_cost: str
    min_support: bool = False  # at least K legs carry load in every round (K is data)
    # Scholtes rows F·d <= sigma (complementarity, no slip, switchability) are built only for the
    # Scholtes method; the penalty method has the products in its cost only (the rows, at
    # sigma = 1, were inactive and only made every factorisation larger)
    complementarity_rows: bool = True
    goal_fixed: bool = True  # the last round's toes are the goal (no rows for what that fixes)
    landing: bool = False  # a leg that moves again has stood since its last move (planner.landing)
    reach_legs: tuple[str, ...] = ()  # legs with their own reach sphere (planner.leg_reach; radii are data)

    @property
    def kinematics(self) -> bool:
        """Joint angles are variables: exact reach, or the full torque model (which needs J(q))."""
        return self.reach_model == "full" or self.torque_model == "full"

    @classmethod
    def from_settings(cls, s: PlannerSettings) -> "ProblemStructure":
        return cls(s.rounds, s.switchability, s.torque_model, s.reach_model, s.foot_step_cost,
                   s.min_support_legs > 0, s.complementarity.method == "scholtes", s.goal_constraint,
                   landing=s.land_between_moves, reach_legs=tuple(leg for leg, _ in s.reach_radius_per_leg))


@dataclass
class ConstraintGroup:
    """One family of constraints: rows [start, stop) of g, with what each row is about."""

    name: str
    family: str
    start: int
    stop: int
    rows: list[tuple[int, str, str]] = field(default_factory=list)  # (round, leg or "", detail)


def contact_table(scenario: Scenario, settings: PlannerSettings) -> tuple[tuple[tuple[int, ...], ...], ...]:
    """Surfaces each leg may load in each round 0..M, as surface indices: (M+1) x N tuples.

    Round 0: the surface the foot stands on. Round M with the goal imposed: the surfaces the goal
    toe touches. Between them: the surfaces the toe can get to within the foot step limit from its
    initial position (and, with the goal imposed, back to the goal in the rounds left). Any other
    force is zero by construction, so it gets no variable rows (and its variable is fixed at 0).
    """
    M, legs, surfs = settings.rounds, list(scenario.robot.leg_names), list(scenario.surfaces)
    names = [x.name for x in surfs]
    sl = settings.step_limits
    table = []
    for j in range(M + 1):
        row = []
        for leg in legs:
            step = sl.foot_of(leg)
            p0, pg = np.asarray(scenario.initial_feet[leg].p), np.asarray(scenario.goal_feet[leg].p)
            if j == 0:
                row.append((names.index(scenario.initial_feet[leg].surface),))
            elif j == M and settings.goal_constraint:
                row.append(tuple(s for s, x in enumerate(surfs)
                                 if abs(float(x.distance(pg))) <= 1e-9 and x.contains(pg, tol=1e-9)))
            else:
                row.append(tuple(s for s, x in enumerate(surfs)
                                 if _reach_distance(x, p0) <= j * step + 1e-9
                                 and (not settings.goal_constraint or _reach_distance(x, pg) <= (M - j) * step + 1e-9)))
        table.append(tuple(row))
    return tuple(table)


def _reach_distance(surface: Surface, p: np.ndarray) -> float:
    """Distance [m] from p to the part of ``surface`` a toe may load: its plane, or, when it has
    ``bounds``, its polygon (a tube's facet across the tube is out of reach, though its plane is not)."""
    d = float(surface.distance(p))
    hp = surface.edge_halfplanes()
    if hp is None:
        return abs(d)
    foot = np.asarray(p, dtype=float) - d * np.asarray(surface.normal)
    if bool(np.all(hp[0] @ foot <= hp[1])):
        return abs(d)
    v = np.asarray(surface.bounds, dtype=float)
    edge = min(_segment_distance(foot, a, b) for a, b in zip(v, np.roll(v, -1, axis=0)))
    return float(np.hypot(d, edge))


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = float(np.clip((p - a) @ ab / max(float(ab @ ab), 1e-18), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


@dataclass
class NlpOutcome:
    """One IPOPT call: the point reached, its iterations and status, and the multipliers."""

    x: np.ndarray
    iterations: int
    status: str
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None

    @property
    def ok(self) -> bool:
        return self.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")


class _Alloc:
    def __init__(self) -> None:
        self.n = 0
        self.index: dict[str, np.ndarray] = {}

    def add(self, name: str, shape: tuple[int, ...]) -> np.ndarray:
        size = int(np.prod(shape))
        idx = np.arange(self.n, self.n + size).reshape(shape)
        self.n += size
        self.index[name] = idx
        return idx


class TransitionProblem:
    """The NLP for one scenario's robot, surfaces and structure; solvable with new data."""

    def __init__(self, scenario: Scenario, structure: ProblemStructure,
                 contacts: tuple[tuple[tuple[int, ...], ...], ...] | None = None):
        self.scenario = scenario
        self.structure = structure
        self.contacts = contacts if contacts is not None else contact_table(
            scenario, replace(scenario.planner, rounds=structure.rounds, goal_constraint=structure.goal_fixed))
        cand = self.contacts
        robot = scenario.robot
        self.robot = robot
        self.kin = RobotKinematics(robot)
        self.legs = list(robot.leg_names)
        self.surfaces = list(scenario.surfaces)
        M, N, S = structure.rounds, len(self.legs), len(self.surfaces)
        self.M, self.N, self.S = M, N, S
        self.nq = [len(robot.leg(n).joints) for n in self.legs]
        nq = max(self.nq)

        var = _Alloc()
        self.var = var
        var.add("com", (M, 3))
        var.add("rpy", (M, 3))
        var.add("p", (M, N, 3))
        if structure.kinematics:
            var.add("q", (M + 1, N, nq))
        var.add("F", (M + 1, N, S, 3))
        if structure.min_support:
            var.add("support", (M, N))  # b in [0, 1]: how much leg i counts as support in round j
        bar_toes.allocate(self, var)  # bar toes: their end-force difference D (planner/bar_toes.py)
        self.obstacle_terms = ObstacleTerms(scenario, M, self.legs, structure.kinematics, goal_fixed=structure.goal_fixed).allocate(var)
        self.landing_terms = LandingTerms(structure, self.legs, max(scenario.planner.step_limits.foot_of(leg) for leg in self.legs)).allocate(var)
        x = ca.SX.sym("x", var.n)
        self.x = x

        par = _Alloc()
        self.par = par
        par.add("sigma", (1,))
        par.add("mu_eff", (S,))
        par.add("com0", (3,))
        par.add("rpy0", (3,))
        par.add("p0", (N, 3))
        par.add("goal", (N, 3))
        par.add("w", (6,))
        par.add("rho", (1,))
        par.add("support_force", (1,))
        par.add("eps_step", (1,))  # the step cost's smoothing (step_cost_eps: coarser in the first penalty stages)
        P = ca.SX.sym("P", par.n)
        self.P = P

        def X(name: str, *ix: int) -> Any:
            idx = var.index[name][ix]
            return x[idx.ravel().tolist()] if idx.ndim else x[int(idx)]

        def Par(name: str, *ix: int) -> Any:
            idx = par.index[name][ix] if ix else par.index[name]
            return P[idx.ravel().tolist()] if np.ndim(idx) else P[int(idx)]

        sigma = Par("sigma", 0)
        com = [Par("com0")] + [X("com", j) for j in range(M)]
        rpy = [Par("rpy0")] + [X("rpy", j) for j in range(M)]
        p = [[Par("p0", i) for i in range(N)]] + [[X("p", j, i) for i in range(N)] for j in range(M)]
        rot = [rpy_to_matrix(r) for r in rpy]
        surf_R = [ca.DM(s.rotation) for s in self.surfaces]
        normals = [ca.DM(s.normal) for s in self.surfaces]
        origins = [ca.DM(s.origin) for s in self.surfaces]
        com_b = ca.DM(robot.com)

        F = [[[X("F", j, i, s) for s in range(S)] for i in range(N)] for j in range(M + 1)]
        Fn = [[[F[j][i][s][2] for s in range(S)] for i in range(N)] for j in range(M + 1)]
        Fn_tot = [[ca.sum1(ca.vertcat(*Fn[j][i])) for i in range(N)] for j in range(M + 1)]
        f_world = [[sum((ca.mtimes(surf_R[s], F[j][i][s]) for s in range(S)), ca.DM.zeros(3)) for i in range(N)]
                   for j in range(M + 1)]
        q = ([[X("q", j, i)[: self.nq[i]] for i in range(N)] for j in range(M + 1)] if structure.kinematics else None)

        g: list[Any] = []
        penalty: list[Any] = []  # complementarity products (all >= 0 when feasible), for the penalty
        self.groups: list[ConstraintGroup] = []
        self._bound_kind: list[str] = []  # per row: which numeric bound applies (see bounds())

        def add(name: str, family: str, exprs: list[tuple[Any, int, str, str, str]]) -> None:
            grp = ConstraintGroup(name, family, len(self._bound_kind), 0)
            for expr, j, leg, detail, kind in exprs:
                g.append(expr)
                grp.rows.append((j, leg, detail))
                self._bound_kind.append(kind)
            grp.stop = len(self._bound_kind)
            if grp.rows:
                self.groups.append(grp)

        tau_c = bar_toes.contact_torques(self, X, Par, F, Fn, q, rot, add)  # bar toes' contact torque (else 0)

        # static equilibrium, rounds 0..M (forces in m·g, moments in m·g·m)
        eq_f, eq_m = [], []
        for j in range(M + 1):
            ftot = sum((f_world[j][i] for i in range(N)), ca.DM.zeros(3)) + ca.DM([0.0, 0.0, -1.0])
            mtot = sum((ca.cross(p[j][i] - com[j], f_world[j][i]) + tau_c[j][i] for i in range(N)), ca.DM.zeros(3))
            for k in range(3):
                eq_f.append((ftot[k], j, "", "xyz"[k], "zero"))
                eq_m.append((mtot[k], j, "", "xyz"[k], "zero"))
        add("equilibrium_force", "equilibrium", eq_f)
        add("equilibrium_moment", "equilibrium", eq_m)

        # reachability
        if structure.kinematics:
            rows = []
            for j in range(M + 1):
                for i, leg in enumerate(self.legs):
                    toe_b = self.kin[leg].fk(q[j][i])  # type: ignore[index]
                    err = p[j][i] - (com[j] + ca.mtimes(rot[j], toe_b - com_b))
                    rows += [(err[k], j, leg, "xyz"[k], "zero") for k in range(3)]
            add("kinematics", "reach", rows)
        if structure.reach_model == "sphere":
            add("reach_sphere", "reach", leg_reach.sphere_rows(self, p, com, rot, com_b, self.legs, "|toe - hip|^2", "reach_sq"))
        add(leg_reach.GROUP, "reach", leg_reach.rows(self, p, com, rot, com_b))  # a leg's own sphere

        # contact: non-penetration, complementarity, bounded regions
        dist = [[[ca.dot(normals[s], p[j][i] - origins[s]) for s in range(S)] for i in range(N)] for j in range(M + 1)]
        nonpen, comp, region = [], [], []
        goal_fixed = structure.goal_fixed
        for j in range(1, M + 1):
            for i, leg in enumerate(self.legs):
                for s, surf in enumerate(self.surfaces):
                    if s not in cand[j][i] or (j == M and goal_fixed):
                        # out of the toe's reach in this round (it cannot enter that half-space
                        # either), or the imposed goal: the distance is known, no row needed
                        continue
                    # unbounded surfaces are half-spaces no toe may enter
                    if surf.bounds is None:
                        nonpen.append((dist[j][i][s], j, leg, surf.name, "nonneg"))
                    else:  # a bounded patch's plane may be crossed, but not by a loaded toe: F_n·d >= 0
                        region.append((-Fn[j][i][s] * dist[j][i][s], j, leg, f"{surf.name} side", "nonpos"))
                    if structure.complementarity_rows:
                        comp.append((Fn[j][i][s] * dist[j][i][s] - sigma, j, leg, surf.name, "nonpos"))
                    penalty.append(Fn[j][i][s] * dist[j][i][s])
                    hp = surf.edge_halfplanes()
                    if hp is not None:
                        A, b = hp
                        for k in range(A.shape[0]):
                            edge = ca.dot(ca.DM(A[k]), p[j][i]) - float(b[k])
                            # no load outside the polygon (not a complementarity: F_n·edge <= 0)
                            region.append((Fn[j][i][s] * edge, j, leg, f"{surf.name} edge {k}", "nonpos"))
        add("non_penetration", "contact", nonpen)
        add("complementarity", "contact", comp)
        add("contact_region", "contact", region)

        # friction cones, rounds 0..M
        rows = []
        for j in range(M + 1):
            for i, leg in enumerate(self.legs):
                for s, surf in enumerate(self.surfaces):
                    if s not in cand[j][i]:
                        continue  # fixed to zero by its bounds
                    Fc = F[j][i][s]
                    mu = Par("mu_eff", s)
                    # Inscribed 8-sided pyramid: u_k·F_t <= mu cos(pi/8) F_n, vertices on the
                    # tangent axes. Linear, so unloaded feet (F = 0) do not make the multipliers
                    # blow up as the quadratic cone |F_t|^2 <= mu^2 F_n^2 does (its gradient
                    # vanishes there). Conservative by at most 7.6 % between the axes.
                    for k in range(_CONE_FACETS):
                        th = (k + 0.5) * 2 * np.pi / _CONE_FACETS
                        expr = np.cos(th) * Fc[0] + np.sin(th) * Fc[1] - mu * np.cos(np.pi / _CONE_FACETS) * Fc[2]
                        rows.append((expr, j, leg, f"{surf.name} facet {k}", "nonpos"))
        add("friction", "friction", rows)

        # motor torque, rounds 0..M, in N·m (bound model: world force components in N)
        mg = robot.weight
        rows = []
        for j in range(M + 1):
            for i, leg in enumerate(self.legs):
                if structure.torque_model == "full":
                    jac = self.kin[leg].jacobian(q[j][i])  # type: ignore[index]
                    tau = (ca.mtimes(jac.T, ca.mtimes(rot[j].T, f_world[j][i]))
                           + bar_toes.joint_torque(self, q[j][i], rot[j], tau_c[j][i], i)) * mg
                    names = robot.leg(leg).joint_names
                    rows += [(tau[k], j, leg, names[k], "torque") for k in range(self.nq[i])]
                else:
                    rows += [(f_world[j][i][k] * mg, j, leg, "f" + "xyz"[k], "force_bound") for k in range(3)]
        add("torque" if structure.torque_model == "full" else "force_bound", "torque", rows)

        # no slip: a loaded foot stays where it was in the previous round
        rows = []
        for j in range(1, M + 1):
            for i, leg in enumerate(self.legs):
                dp = p[j][i] - p[j - 1][i]
                penalty.append(Fn_tot[j][i] * (ca.sqrt(ca.sumsqr(dp) + _EPS_STEP ** 2) - _EPS_STEP))
                if not structure.complementarity_rows:
                    continue
                for k in range(3):
                    rows.append((Fn_tot[j][i] * dp[k] - sigma, j, leg, "+d" + "xyz"[k], "nonpos"))
                    rows.append((-Fn_tot[j][i] * dp[k] - sigma, j, leg, "-d" + "xyz"[k], "nonpos"))
        add("no_slip", "no_slip", rows)
        add("landing", "landing", self.landing_terms.rows(x, p, Fn_tot, Par("support_force", 0), sigma, penalty, structure.complementarity_rows))

        # step limits
        body, rotn, foot = [], [], []
        for j in range(1, M + 1):
            dc = com[j] - com[j - 1]
            dr = rpy[j] - rpy[j - 1]
            body += [(dc[k], j, "", "xyz"[k], f"step_body{k}") for k in range(3)]
            rotn += [(dr[k], j, "", "rpy"[k], f"step_rot{k}") for k in range(3)]
            foot += [(ca.sumsqr(p[j][i] - p[j - 1][i]), j, leg, "|dp|^2", "step_foot") for i, leg in enumerate(self.legs)]
        add("step_body", "step", body)
        add("step_rotation", "step", rotn)
        add("step_foot", "step", foot)

        if structure.switchability:
            rows = []
            for j in range(2, M + 1):
                for i, leg in enumerate(self.legs):
                    if structure.complementarity_rows:
                        rows.append((Fn_tot[j - 1][i] * Fn_tot[j][i] - sigma, j, leg, "F_n[j-1]·F_n[j]", "nonpos"))
                    penalty.append(Fn_tot[j - 1][i] * Fn_tot[j][i])
            add("switchability", "switchability", rows)

        if structure.min_support:
            # sum_i b_ji >= K with F_n,ji >= f_min·b_ji: a leg counts fully once it carries f_min
            # (of m g). Linear, so no new complementarity; it excludes two-support rounds.
            rows, count = [], []
            for j in range(1, M + 1):
                b = [X("support", j - 1, i) for i in range(N)]
                for i, leg in enumerate(self.legs):
                    rows.append((Fn_tot[j][i] - Par("support_force", 0) * b[i], j, leg, "F_n - f_min·b", "nonneg"))
                count.append((sum(b), j, "", "sum of support", "min_support"))
            add("support_force", "support", rows)
            add("support_count", "support", count)

        add("obstacle", "obstacle", self.obstacle_terms.rows(x, self.legs, p, q, com, rot, self.kin, com_b))
        self.g = ca.vertcat(*g)

        # cost
        w = [Par("w", k) for k in range(6)]
        goal = [Par("goal", i) for i in range(N)]
        terminal = sum(ca.sumsqr(p[M][i] - goal[i]) for i in range(N))
        body_cost = sum(ca.sumsqr(com[j] - com[j - 1]) for j in range(1, M + 1))
        rot_cost = sum(ca.sumsqr(rpy[j] - rpy[j - 1]) for j in range(1, M + 1))
        if structure.foot_step_cost == "norm":
            foot_cost = sum(_smooth_norm(ca.sumsqr(p[j][i] - p[j - 1][i]), Par("eps_step", 0))
                            for j in range(1, M + 1) for i in range(N))
        else:
            foot_cost = sum(ca.sumsqr(p[j][i] - p[j - 1][i]) for j in range(1, M + 1) for i in range(N))
        force_cost = sum(F[j][i][s][2] + _smooth_norm(F[j][i][s][0] ** 2 + F[j][i][s][1] ** 2, _EPS_ABS)
                         for j in range(M + 1) for i in range(N) for s in range(S))
        force_sq = sum(ca.sumsqr(F[j][i][s]) for j in range(M + 1) for i in range(N) for s in range(S))
        self.cost_terms = dict(terminal=terminal, body_step=body_cost, rotation_step=rot_cost,
                               foot_step=foot_cost, force_l1=force_cost, force_l2=force_sq)
        self.report_terms = _exact_terms(self.cost_terms, p, F, structure.foot_step_cost, M, N, S)
        self.complementarity_products = ca.vertcat(*penalty)
        self.complementarity_residual = sum(penalty)
        self.f = (w[0] * terminal + w[1] * body_cost + w[2] * rot_cost + w[3] * foot_cost + w[4] * force_cost
                  + w[5] * force_sq + Par("rho", 0) * self.complementarity_residual)
        self._solvers: dict[str, Any] = {}
        self._row_cols: tuple[np.ndarray, np.ndarray] | None = None  # Jacobian structure (solve_nlp)
        self.memo: dict[Any, Any] = {}  # derived data of this problem (e.g. the starts' ranked guesses)
        self._eval: Any = None

    # -- data -------------------------------------------------------------------------------------
    def parameters(self, settings: PlannerSettings, sigma: float, rho: float = 0.0) -> np.ndarray:
        sc = self.scenario
        P = np.zeros(self.par.n)
        ix = self.par.index
        P[ix["sigma"]] = sigma
        P[ix["mu_eff"]] = [s.mu / settings.s_mu for s in self.surfaces]
        P[ix["com0"]] = sc.initial_com
        P[ix["rpy0"]] = sc.initial_rpy
        P[ix["p0"]] = [sc.initial_feet[leg].p for leg in self.legs]
        P[ix["goal"]] = [sc.goal_feet[leg].p for leg in self.legs]
        w = settings.weights
        P[ix["w"]] = [w.terminal, w.body_step, w.rotation_step, w.foot_step, w.force_l1, w.force_l2]
        P[ix["rho"]] = rho
        P[ix["support_force"]] = settings.min_support_force
        P[ix["eps_step"]] = step_cost_eps(settings, rho)
        return P

    def max_jt(self, settings: PlannerSettings) -> float:
        return settings.max_jt_inf if settings.max_jt_inf is not None else self.robot.max_jt_inf

    def bounds(self, settings: PlannerSettings, *, relax: frozenset[str] = frozenset()) -> tuple[np.ndarray, ...]:
        """(lbx, ubx, lbg, ubg) for these settings. ``relax`` names families to loosen (diagnosis)."""
        ix = self.var.index
        lbx = np.full(self.var.n, -np.inf)
        ubx = np.full(self.var.n, np.inf)
        lbx[ix["com"]] = -5.0
        ubx[ix["com"]] = 5.0
        lbx[ix["rpy"]] = -np.pi / 2
        ubx[ix["rpy"]] = np.pi / 2
        lbx[ix["p"]] = -5.0
        ubx[ix["p"]] = 5.0
        if "q" in ix:
            for i, leg in enumerate(self.legs):
                lo, hi = self.robot.leg(leg).lower, self.robot.leg(leg).upper
                if "reach" in relax:
                    lo, hi = lo - np.pi, hi + np.pi
                n = self.nq[i]
                lbx[ix["q"][:, i, :n]] = lo
                ubx[ix["q"][:, i, :n]] = hi
                lbx[ix["q"][:, i, n:]] = 0.0
                ubx[ix["q"][:, i, n:]] = 0.0
        if settings.goal_constraint:  # the last round's toes are the goal (the paper's terminal cost, exact)
            goal = np.array([self.scenario.goal_feet[leg].p for leg in self.legs])
            lbx[ix["p"][-1]] = goal
            ubx[ix["p"][-1]] = goal
        _pin_goal_com(lbx, ubx, ix, self.scenario)
        Fi = ix["F"]
        lbx[Fi] = -_BIG_FORCE
        ubx[Fi] = _BIG_FORCE
        lbx[Fi[..., 2]] = 0.0
        if "support" in ix:
            lbx[ix["support"]] = 0.0
            ubx[ix["support"]] = 1.0
        self.obstacle_terms.bounds(lbx, ubx)
        self.landing_terms.bounds(lbx, ubx)
        # forces only where a foot can touch (round 0: the surface it stands on); IPOPT removes
        # the variables fixed here from the problem
        for j, row in enumerate(self.contacts):
            for i, allowed in enumerate(row):
                for s in range(self.S):
                    if s not in allowed:
                        lbx[Fi[j, i, s]] = 0.0
                        ubx[Fi[j, i, s]] = 0.0
        big = 1e6
        tau_lim = self.robot.tau_max / settings.s_tau * (big if "torque" in relax else 1.0)
        f_lim = self.robot.tau_max / (settings.s_tau * self.max_jt(settings)) * (big if "torque" in relax else 1.0)
        reach_sq = (settings.reach_radius * (10.0 if "reach" in relax else 1.0)) ** 2
        sl = settings.step_limits
        lo_of = {"free": -np.inf, "min_support": float(settings.min_support_legs), "zero": 0.0, "nonpos": -np.inf, "nonneg": 0.0, "torque": -tau_lim, "force_bound": -f_lim,
                 "reach_sq": -np.inf, "step_foot": -np.inf}
        hi_of = {"free": np.inf, "min_support": np.inf, "zero": 0.0, "nonpos": 0.0, "nonneg": np.inf, "torque": tau_lim, "force_bound": f_lim,
                 "reach_sq": reach_sq, "step_foot": sl.foot ** 2}
        for k in range(3):
            lo_of[f"step_body{k}"], hi_of[f"step_body{k}"] = -sl.body[k], sl.body[k]
            lo_of[f"step_rot{k}"], hi_of[f"step_rot{k}"] = -sl.rotation[k], sl.rotation[k]
        lbg = np.array([lo_of[k] for k in self._bound_kind])
        ubg = np.array([hi_of[k] for k in self._bound_kind])
        if sl.foot_per_leg:  # a leg's own foot step limit
            grp = self.group("step_foot")
            ubg[grp.start:grp.stop] = [sl.foot_of(leg) ** 2 for _, leg, _ in grp.rows]
        if "friction" in relax:
            grp = self.group("friction")
            ubg[grp.start:grp.stop] = np.inf
        bar_toes.bounds(self, lbx, ubx, ubg, relax)
        leg_reach.bounds(self, settings, ubg, relax)
        return lbx, ubx, lbg, ubg

    def polish_bounds(self, settings: PlannerSettings, loaded: np.ndarray, x: np.ndarray, *,
                      relax: frozenset[str] = frozenset()) -> tuple[np.ndarray, ...]:
        """Bounds that fix the contact mode ``loaded`` (M+1, N, S) bool found at the point ``x``: no
        force where it is False; where True the toe is pinned on that surface, at the position it
        had in the round before (a loaded foot does not move), projected onto the surface. With the
        mode fixed every complementarity product is zero by construction, and only bounds change."""
        lbx, ubx, lbg, ubg = self.bounds(settings, relax=relax)
        F, pix = self.var.index["F"], self.var.index["p"]
        lbx[F[~loaded]] = 0.0
        ubx[F[~loaded]] = 0.0
        p = np.asarray(x)[pix]  # (M, N, 3), rounds 1..M
        p0 = np.array([self.scenario.initial_feet[leg].p for leg in self.legs])
        fixed = lbx[pix] == ubx[pix]  # the imposed goal
        for i in range(self.N):
            pin: dict[int, np.ndarray] = {0: p0[i]}
            for j in range(1, self.M + 1):
                if fixed[j - 1, i].all():
                    pin[j] = lbx[pix[j - 1, i]]
            for j in range(1, self.M + 1):
                on = np.nonzero(loaded[j, i])[0]
                if on.size == 0:
                    continue
                val = pin.get(j - 1, pin.get(j))
                if val is None:
                    surf = self.surfaces[int(on[0])]
                    val = p[j - 2, i] - float(surf.distance(p[j - 2, i])) * np.asarray(surf.normal)
                pin[j - 1] = pin[j] = np.asarray(val, dtype=float)
            for j, val in pin.items():
                if j >= 1:
                    lbx[pix[j - 1, i]] = val
                    ubx[pix[j - 1, i]] = val
        if self.structure.landing:
            pin_still_legs(self, settings, x, lbx, ubx)
            self.landing_terms.polish(self, settings, x, lbx, ubx)
        keep_pinned_steps(self, settings, loaded, lbx, ubx)  # a slip undone must not lengthen a step past its limit
        return lbx, ubx, lbg, ubg

    def group(self, name: str) -> ConstraintGroup:
        for grp in self.groups:
            if grp.name == name:
                return grp
        raise KeyError(name)

    # -- solver -------------------------------------------------------------------------------------
    def solver(self, ipopt_options: dict[str, Any] | None = None, *, kind: str = "homotopy") -> Any:
        """An IPOPT solver of this NLP, built once per problem and kind (forked children inherit it).

        ``homotopy``: the complementarity stages (IPOPT's default adaptive barrier oracle).
        ``smooth``: solves with the contact mode fixed (fixed sequences, the polish), with the
        LOQO barrier oracle, which took 19 to 26 iterations there against 21 to 36 (it took more
        on the penalty stages, so those keep the default). ``quick``: ``smooth`` with an iteration
        cap of ``QUICK_MAX_ITER``, for the presolve of a start's guessed sequence (a feasible one
        converges in 20 to 60 iterations; an infeasible one may run to the 500-iteration cap).
        ``presolved``: ``homotopy`` with an iteration cap of ``PRESOLVED_MAX_ITER``, for the penalty
        stage that starts from a presolved point (one that stays near its mode settles in 14 to 32
        iterations at M = 2; one that wanders took 50 to 500, and then the start keeps the
        presolved mode, :mod:`planner.homotopy`). Its initial point is pushed only
        ``PRESOLVED_BOUND_PUSH`` off the bounds: the presolved point sits on the zero bound of
        every unloaded force, and IPOPT's default push (0.01 m·g on each) cost a penalty of about
        70 against a cost of 1.9 at rho = 1000 before the first iteration, which the stage then
        spent its iterations undoing (settling in 10 to 16 iterations instead of 14 to 19 at M = 2,
        docs/planner.md)."""
        if kind not in self._solvers:
            extra = dict(_SOLVER_KINDS[kind])
            extra.update(ipopt_options or {})
            self._solvers[kind] = self._build_solver(extra)
        return self._solvers[kind]

    def prepare(self) -> None:
        """Build every solver a multi-start plan uses (before forking the start processes)."""
        for kind in _SOLVER_KINDS:
            if kind == "settle" and not SETTLE_ROUNDS[0] <= self.M <= SETTLE_ROUNDS[1]:
                continue
            if kind == "warm_settle":
                continue  # only with warm points: built on demand (planner.homotopy.run_starts)
            if kind == "presolved" and self.M >= SETTLE_ROUNDS[0]:
                continue  # replaced by "settle" or no stage (built on demand by the old path)
            if kind != "polish_settled" or self.M >= SETTLE_ROUNDS[0]:
                self.solver(kind=kind)
        self._row_structure()

    def _build_solver(self, extra: dict[str, Any]) -> Any:
        opts = {
            "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.max_iter": 500, "ipopt.tol": 1e-8, "ipopt.constr_viol_tol": 1e-8,
            "ipopt.bound_relax_factor": 0.0, "ipopt.mu_strategy": "adaptive",
            "ipopt.linear_solver": "mumps", "expand": True,
        }
        opts.update(extra)
        nlp = {"x": self.x, "p": self.P, "f": self.f, "g": self.g}
        return ca.nlpsol("transition", "ipopt", nlp, opts)

    def solve_nlp(self, x0: np.ndarray, P: np.ndarray, bounds: tuple[np.ndarray, ...], *,
                  kind: str = "homotopy") -> NlpOutcome:
        """One IPOPT solve from ``x0`` (clipped into the bounds) with parameters ``P``."""
        lbx, ubx, lbg, ubg = bounds
        solver = self.solver(kind=kind)
        x0 = np.clip(x0, lbx, ubx)
        if DROP_CONSTANT_ROWS:
            lbg, ubg = self._without_constant_rows(x0, P, bounds)
        lbg, ubg = pinned_toe_rows(self, lbx, ubx, lbg, ubg)  # toes pinned on a slope (planner.pinned)
        sol = solver(x0=x0, p=P, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        stats = solver.stats()
        return NlpOutcome(np.asarray(sol["x"]).ravel(), int(stats.get("iter_count", 0)),
                          str(stats.get("return_status", "unknown")),
                          np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel())

    def _without_constant_rows(self, x0: np.ndarray, P: np.ndarray,
                               bounds: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
        """lbg, ubg with the rows that these bounds make constant unbounded (IPOPT then leaves them
        out of every factorisation): a row none of whose variables is free (its Jacobian's
        structure has no free column) has one value whatever the solver does. Such a row is
        dropped only if that value is within its bounds; a violated one stays, so that IPOPT still
        reports the problem infeasible. With a sequence's contacts imposed this drops the friction
        rows of unloaded feet and the non-penetration and step rows of pinned toes (120 of 354
        rows at M = 2): the same minima in 16 to 21 iterations instead of 19 to 26."""
        lbx, ubx, lbg, ubg = bounds
        rows, cols = self._row_structure()
        live = np.zeros(len(lbg), dtype=bool)
        live[rows[lbx[cols] < ubx[cols]]] = True
        dead = ~live & (np.isfinite(lbg) | np.isfinite(ubg))
        if not dead.any():
            return lbg, ubg
        val = np.asarray(self._g_fun(x0, P)).ravel()
        ok = dead & (val >= lbg - 1e-9) & (val <= ubg + 1e-9)
        lbg, ubg = lbg.copy(), ubg.copy()
        lbg[ok], ubg[ok] = -np.inf, np.inf
        return lbg, ubg

    def _row_structure(self) -> tuple[np.ndarray, np.ndarray]:
        """(row, column) of every structural nonzero of dg/dx, computed once."""
        if self._row_cols is None:
            rows, cols = ca.jacobian_sparsity(self.g, self.x).get_triplet()
            self._row_cols = (np.asarray(rows, dtype=int), np.asarray(cols, dtype=int))
            self._g_fun = ca.Function("g", [self.x, self.P], [self.g])
        return self._row_cols

    def evaluate(self, x: np.ndarray, P: np.ndarray) -> dict[str, Any]:
        """Cost terms and constraint values at a point (for reports). ``cost`` and the terms use the
        exact norms (``report_terms``), what a plan reports and sequences are ranked by;
        ``objective`` is what IPOPT minimised (the smoothed norms)."""
        if self._eval is None:
            terms = list(self.report_terms.values())
            smooth = {k: v for k, v in self.cost_terms.items() if v is not self.report_terms[k]}
            w = [self.P[int(self.par.index["w"][k])] for k in range(6)]
            exact = self.f + sum(w[_TERM_WEIGHT[k]] * (self.report_terms[k] - v) for k, v in smooth.items())
            self._eval = ca.Function("eval", [self.x, self.P], [self.g, exact, self.f] + terms)
        out = self._eval(x, P)
        res = {"g": np.asarray(out[0]).ravel(), "cost": float(out[1]), "objective": float(out[2])}
        for name, val in zip(self.report_terms, out[3:]):
            res[name] = float(val)
        return res

    def max_complementarity(self, x: np.ndarray, P: np.ndarray) -> float:
        """Largest complementarity product (F/(m g) times distance or travel in m) at x."""
        if getattr(self, "_comp_fun", None) is None:
            self._comp_fun = ca.Function("comp", [self.x, self.P], [self.complementarity_products])
        return float(np.max(np.abs(np.asarray(self._comp_fun(x, P)))))

    def goal_error(self, x: np.ndarray) -> float:
        """Largest distance of a final toe from its goal [m]."""
        p_final = np.asarray(x)[self.var.index["p"][-1]]
        goal = np.array([self.scenario.goal_feet[leg].p for leg in self.legs])
        return float(np.max(np.linalg.norm(p_final - goal, axis=1)))

    def unpack(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Variables by name, in their documented shapes."""
        return {name: np.asarray(x)[idx] for name, idx in self.var.index.items()}


def step_cost_eps(settings: PlannerSettings, rho: float) -> float:
    """The norm step cost's smoothing at penalty ``rho``: ``_EPS_STEP_COARSE`` in the penalty stages
    below ``_FINE_FROM`` x the first penalty (those a raw guess runs first, far from complementary),
    ``_EPS_STEP_COST`` from there on and in every smooth solve (rho = 0: presolves, the polish)."""
    c = settings.complementarity
    if c.method == "penalty" and 0.0 < rho < _FINE_FROM * c.start:
        return _EPS_STEP_COARSE
    return _EPS_STEP_COST


_TERM_WEIGHT = {"terminal": 0, "body_step": 1, "rotation_step": 2, "foot_step": 3, "force_l1": 4, "force_l2": 5}


def _exact_terms(terms: dict[str, Any], p: Any, F: Any, foot_form: str, M: int, N: int,
                 S: int) -> dict[str, Any]:
    """The cost terms with the exact norms (foot step ||dp||, friction ||F_t||) in place of the
    smoothed ones: what a plan's cost is reported as (``TransitionProblem.evaluate``)."""
    out = dict(terms)
    if foot_form == "norm":
        out["foot_step"] = sum(ca.norm_2(p[j][i] - p[j - 1][i]) for j in range(1, M + 1) for i in range(N))
    out["force_l1"] = sum(F[j][i][s][2] + ca.sqrt(F[j][i][s][0] ** 2 + F[j][i][s][1] ** 2)
                          for j in range(M + 1) for i in range(N) for s in range(S))
    return out


def _smooth_norm(sq: Any, eps: float) -> Any:
    """A smooth ||v|| from sq = ||v||^2: s - eps^2/s with s = sqrt(sq + eps^2); 0 at v = 0 and
    ||v|| - O(eps^2/||v||) away from it.

    Why not the usual s - eps: that one is ||v|| - eps for every ||v|| >> eps, so each loaded toe
    carrying friction made the force cost eps cheaper (a 4-2 with four wall toes beat a 2-4 with two
    by 2 w_f eps although their L1 costs are equal). That offset (1e-3 of the cost) was as large as
    every real difference between the parallel wall's sequences (docs/planner.md, "Phase
    structure"). This form keeps the same curvature scale at 0 (2/eps) and removes the offset.
    The step cost uses it too (eps 0.1 mm): a move split in two pieces a + b = L then costs
    eps^2/2·(1/a + 1/b - 1/L) less than the straight one, at most 1.5e-6 for pieces longer than a
    5 mm ``move_threshold``, and at most 0.30 eps = 3e-5 for a piece shorter than eps (not a move).
    Plans report the exact norms (TransitionProblem.evaluate)."""
    s = ca.sqrt(sq + eps ** 2)
    return s - eps ** 2 / s


def build_problem(scenario: Scenario, structure: ProblemStructure | None = None) -> TransitionProblem:
    """Build (but do not solve) the NLP; inspect ``.groups``, ``.var.index`` and ``.bounds()``."""
    structure = structure or ProblemStructure.from_settings(scenario.planner)
    return TransitionProblem(scenario, structure)


def same_task(a: Scenario, b: Scenario) -> bool:
    """Same robot, surfaces and stances (planner settings aside): a built problem serves both."""
    if a is b:
        return True
    try:
        return bool(replace(a, planner=b.planner) == b)
    except (TypeError, ValueError):  # fields that do not compare (arrays): be safe and rebuild
        return False


def fits(problem: TransitionProblem, scenario: Scenario) -> bool:
    """Can ``problem`` solve ``scenario`` with its settings, without a rebuild?"""
    s = scenario.planner
    return (problem.structure == ProblemStructure.from_settings(s) and same_task(problem.scenario, scenario)
            and problem.contacts == contact_table(scenario, s))


def _pin_goal_com(lbx: np.ndarray, ubx: np.ndarray, ix: dict, scenario: Scenario) -> None:
    """The last round's COM is the scenario's ``goal.com`` when it gives one.

    Why: only the goal toes are imposed otherwise, and the cost (body steps) then leaves the body
    where it started. Walking needs the body to come along: a stance shifted forward with the body
    left behind puts the COM on the edge of the last support (margin about 0).
    """
    if getattr(scenario, "goal_com", None) is not None:
        lbx[ix["com"][-1]] = scenario.goal_com
        ubx[ix["com"][-1]] = scenario.goal_com
