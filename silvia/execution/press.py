"""The press: a toe that comes down onto its surface takes a small normal load, as a commanded force.

A toe the place phase (or an idle toe's touch, :mod:`.idle`) puts on its target surface arrives
with zero force, as the plan has it. Exactly on the surface, one count of goal rounding (1.5 mrad)
can leave it 0.46 mm short (a toe 0.3 m out), and the next load's VJM offsets, mostly along a wall
for a wall toe, then steer it along the wall without ever touching it (the bar-toe 4-2's wall toes
slid down the walls). So the toe is pressed on with ``place_force_n`` (executor.yaml
``swing.place_force_n``) before anything else loads it.

The robot is statically indeterminate: the press's reaction goes to the toes that carry the body.
Commanded as a position (the toe 0.5 mm into its surface, before), it went wherever the joint
stiffness sent it: on the steps 3-1-2-2 LM rose from 0.91 to 1.00 of mu after round 3 placed LF
and LR. Commanded as a force, the press is a force distribution (:func:`.distribution.press_forces`):
the pressed toes at ``place_force_n``, every other loaded toe inside mu/S_mu, every joint within
tau_max/S_tau, the least change from the forces carried before; the VJM offsets of the ``press``
phase (``touch press`` after a touch) are computed for it. The round then ends in that state, and
the next transfer starts from it. When no such distribution exists the plan is refused before
motion (:class:`.gate.PlanRejected`, naming the round, the toes and the limit that binds).
"""
from __future__ import annotations

import numpy as np

from silvia.kinematics import RobotKinematics
from silvia.plan import Plan, Round
from silvia.scenario import Surface

from .checks import surface_at
from .distribution import NoDistribution, Pose, press_forces
from .gate import PlanRejected
from .idle import carried, hovering_legs
from .path import TrajectoryOptions

__all__ = ["contact_of", "placed_and_pressed", "press_after"]


def contact_of(plan: Plan, r: Round, leg: str, tol: float) -> Surface | None:
    """The surface ``leg``'s toe is on in round ``r`` (its stance surface, or the one its point is on)."""
    lr = r.legs[leg]
    if lr.state == "stance" and lr.surface:
        return plan.surface(lr.surface)
    return surface_at(plan, lr.p, tol)


def placed_and_pressed(plan: Plan, j: int, opt: TrajectoryOptions) -> tuple[str, ...]:
    """The toes round j's place puts on a surface that its ``press`` phase loads: carried in round j
    onto a surface, and not idle in round j+1 (an idle toe leaves its surface unloaded, :mod:`.idle`)."""
    if opt.place_force_n <= 0.0 or not 1 <= j < len(plan.rounds):
        return ()
    nxt = hovering_legs(plan, j + 1, opt)
    tol = opt.contact_tol_m
    return tuple(leg for leg in plan.robot.leg_names if carried(plan, j, leg, tol) and leg not in nxt
                 and surface_at(plan, plan.rounds[j].legs[leg].p, tol) is not None)


def press_after(plan: Plan, r: Round, opt: TrajectoryOptions, reference: np.ndarray, torques: np.ndarray,
                pressed: tuple[str, ...], where: str, kin: RobotKinematics | None = None) -> np.ndarray:
    """Forces (L, 3) at round ``r``'s pose once ``pressed`` press on with ``opt.place_force_n``; the
    other toes loaded in ``reference`` take the reaction (:func:`.distribution.press_forces`, with J at
    the plan's joint angles of ``r``). Raises :class:`.gate.PlanRejected` when no distribution fits."""
    legs = plan.robot.leg_names
    tol = opt.contact_tol_m
    contacts = {}
    for i, leg in enumerate(legs):
        if leg in pressed or np.any(reference[i]):
            srf = contact_of(plan, r, leg, tol)
            if srf is not None:
                contacts[leg] = srf
    pose = Pose(r.com, r.rpy, {leg: r.legs[leg].p for leg in legs}, {leg: r.legs[leg].q for leg in legs})
    try:
        return press_forces(plan, kin or RobotKinematics(plan.robot), pose, contacts, reference, torques, pressed,
                            opt.place_force_n, torque_tol_nm=opt.torque_tol_nm, friction_tol_n=opt.friction_tol_n)
    except NoDistribution as e:
        on = ", ".join(f"{leg} on {contacts[leg].name}" for leg in pressed)
        raise PlanRejected([
            f"{where}: pressing {on} with {opt.place_force_n:g} N (executor.yaml swing.place_force_n) leaves no force "
            f"distribution within the plan's limits (mu/S_mu, tau_max/S_tau) on {' '.join(contacts)}: {e.why}; lower "
            "swing.place_force_n to what fits (0: the toes touch with zero force and can stop short of their surface), "
            "or plan again (silvia plan) with another sequence, one with friction and torque to spare in this round"],
            source=plan.source) from e

