"""The emulated bus with the robot body behind it, started in a given stance.

    with emulated_robot_for_plan(plan, realtime=False) as er:   # round 0 of the plan
        port = er.port                    # JointBus(DynamixelSdkBus(port, ...), servo_map)
        er.advance(0.5)                   # lockstep: servos AND body
        er.body.state().forces["LF"]; er.body.assert_standing()
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from drivers.emulator import BusEmulator, FaultPlan, ServoParams, emulator_for_robot
from drivers.servo_map import parse_servo_map, robot_joint_names
from silvia.plan import Plan, Round
from silvia.robot import Robot
from silvia.scenario import Scenario, Surface
from silvia.sim.body import RobotBody
from silvia.sim.config import SimSettings
from silvia.sim.legs import LegChains

__all__ = ["EmulatedRobot", "Stance", "emulated_robot", "emulated_robot_for_plan", "emulated_robot_for_scenario"]


@dataclass(frozen=True)
class Stance:
    """Where the robot starts: body pose, each toe (world) and its surface (None: in the air),
    and joint angles per leg (IK seeds for stance legs, the angles of swing legs)."""

    com: tuple[float, float, float]
    rpy: tuple[float, float, float]
    feet: Mapping[str, tuple[tuple[float, float, float], str | None]]
    q: Mapping[str, tuple[float, ...]] | None = None

    @classmethod
    def from_round(cls, rnd: Round) -> "Stance":
        """A plan round: stance legs on their surfaces, swing legs in the air at their q."""
        return cls(tuple(rnd.com), tuple(rnd.rpy),
                   {leg: (tuple(lr.p), lr.surface if lr.state == "stance" else None) for leg, lr in rnd.legs.items()},
                   {leg: tuple(lr.q) for leg, lr in rnd.legs.items()})

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> "Stance":
        """The scenario's initial stance (every toe on a surface; q found by IK)."""
        return cls(scenario.initial_com, scenario.initial_rpy,
                   {leg: (fs.p, fs.surface) for leg, fs in scenario.initial_feet.items()})


class EmulatedRobot:
    """The emulator and the body attached to it. ``start()`` opens the pty (``.port``)."""

    def __init__(self, emulator: BusEmulator, body: RobotBody):
        self.emulator = emulator
        self.body = body

    @property
    def port(self) -> str | None:
        return self.emulator.port

    def start(self) -> str:
        return self.emulator.start()

    def stop(self) -> None:
        self.emulator.stop()

    def advance(self, dt_s: float) -> None:
        """Lockstep: step the servos and the body by ``dt_s`` simulated seconds."""
        self.emulator.advance(dt_s)

    def __enter__(self) -> "EmulatedRobot":
        if not self.emulator.running:
            self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _stance_angles(robot: Robot, stance: Stance) -> dict[str, np.ndarray]:
    """Joint angles per leg: IK for stance legs (seeded by the stance's q), the given q for swing legs."""
    chains = LegChains(robot)
    from silvia.sim.body import _rot_of
    rot = _rot_of(stance.rpy)
    com = np.asarray(stance.com, dtype=float)
    out: dict[str, np.ndarray] = {}
    for li, leg in enumerate(robot.leg_names):
        if leg not in stance.feet:
            raise ValueError(f"stance has no entry for leg {leg}")
        p, surface = stance.feet[leg]
        seed = np.asarray(stance.q[leg], dtype=float) if stance.q and leg in stance.q else None
        if surface is None:
            if seed is None:
                raise ValueError(f"swing leg {leg} needs its joint angles in the stance")
            out[leg] = seed
            continue
        target = rot.T @ (np.asarray(p, dtype=float) - com) + chains.com_b
        seeds = [seed] if seed is not None else []
        mid = 0.5 * (robot.leg(leg).lower + robot.leg(leg).upper)
        seeds += [np.zeros(chains.n), mid, np.array([0.0, 0.5, -1.5])[:chains.n]]
        best = None
        for s0 in seeds:
            q, _, _, err = chains.ik(target[None], np.asarray(s0, dtype=float)[None], np.array([li]))
            if err[0] < 1e-9 and robot.leg(leg).lower.__le__(q[0] + 1e-9).all() and (q[0] <= robot.leg(leg).upper + 1e-9).all():
                best = q[0]
                break
        if best is None:
            raise ValueError(f"leg {leg}: toe {list(p)} is out of reach from the stance's body pose")
        out[leg] = best
    return out


def emulated_robot(robot: Robot, surfaces: Sequence[Surface], stance: Stance | Round, *,
                   baud: int | None = None, faults: FaultPlan | str | os.PathLike[str] | None = None,
                   overrides: Mapping[int, Mapping[str, Any]] | None = None,
                   defaults: ServoParams | None = None, realtime: bool = True, body_fixed: bool = False,
                   settings: SimSettings | None = None, **emulator_kwargs: Any) -> EmulatedRobot:
    """The robot's emulated bus (every servo of its servo map) with its body standing in ``stance``.

    The shafts start at the stance's joint angles (servos at factory defaults, torque off, goal =
    present); the body is held there until torque is on at every stance joint, then it stands on
    its springs. ``overrides``/``defaults``/``faults``/``baud``: as :func:`emulator_for_robot`
    (e.g. ``overrides={5: {"stiffness_nm_per_rad": 33.0}}`` for a servo 20 % soft).
    ``body_fixed``: the body stays clamped (calibration stand). Not started: call ``start()`` or
    use it as a context manager.
    """
    if isinstance(stance, Round):
        stance = Stance.from_round(stance)
    angles = _stance_angles(robot, stance)
    smap = parse_servo_map(robot.data["servos"], source=robot.source,
                           expected_joints=robot_joint_names(robot.data, source=robot.source))
    start: dict[int, dict[str, Any]] = {}
    for leg in robot.legs:
        for k, joint in enumerate(leg.joints):
            for sid in smap.joint(joint.name).servo_ids:
                start[sid] = {"initial_shaft_angle_rad": float(angles[leg.name][k])}
    for sid, changes in (overrides or {}).items():
        if sid not in start:
            raise ValueError(f"overrides name servo id {sid}, which is not in the servo map")
        start[sid] = {**start[sid], **changes}
    emu = emulator_for_robot(robot.data, baud=baud, faults=faults, overrides=start, defaults=defaults,
                             realtime=realtime, **emulator_kwargs)
    contacts = {leg: (p, s) for leg, (p, s) in stance.feet.items() if s is not None}
    body = RobotBody(emu, robot, surfaces, com=stance.com, rpy=stance.rpy, contacts=contacts, q0=angles,
                     body_fixed=body_fixed, settings=settings)
    return EmulatedRobot(emu, body)


def emulated_robot_for_plan(plan: Plan, round_index: int = 0, **kw: Any) -> EmulatedRobot:
    """:func:`emulated_robot` in one round of a plan (default round 0, the initial stance)."""
    return emulated_robot(plan.robot, plan.surfaces, plan.rounds[round_index], **kw)


def emulated_robot_for_scenario(scenario: Scenario, **kw: Any) -> EmulatedRobot:
    """:func:`emulated_robot` in the scenario's initial stance."""
    return emulated_robot(scenario.robot, scenario.surfaces, Stance.from_scenario(scenario), **kw)
