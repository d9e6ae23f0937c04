"""``silvia run``: execute a plan (or a scenario, planned first) on the emulated robot or on hardware.

Order, on purpose: everything that can be wrong with the input is checked before any bus is
opened (plan file, ``silvia verify``, the execution gate with the robot in use and its servo map,
the trajectories, the stream rate against the wire limit). A validation error exits 2 with
nothing sent to a servo. Then: bring-up, torque on (holding the present posture), a settle move
to round 1's first goal, and each round after the operator's go (``--yes`` skips the questions).

Real hardware moves only with ``--port`` and a typed confirmation (or ``--yes``). ``--emulate``
runs the emulator with the robot body (silvia.sim) in-process, starting in the plan's initial
stance; ``--lockstep`` runs it in simulated time (deterministic, as fast as the host computes).

Exit codes (silvia.exit_codes): 0 the transition completed, 1 the operator declined, 2 bad
input, 3 a round was aborted (the posture is held, torque on), 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, TextIO

import numpy as np

from silvia.commands.args import check_output_file, count, positive_float
from silvia.commands.run_robot import robot_for_scenario
from silvia.errors import ConfigError
from silvia.exit_codes import EXIT_ABORTED, EXIT_BAD_INPUT, EXIT_NEGATIVE, EXIT_OK

__all__ = [
    "RoundReport",
    "ScriptedOperator",
    "Session",
    "TerminalOperator",
    "TransitionResult",
    "add_command",
    "execute_transition",
    "open_emulated_session",
    "prepare",
    "run",
]

logger = logging.getLogger(__name__)

CONFIRM_WORD = "move"
ABORT_CHOICES = ("retry", "retreat", "stay")


# -- arguments ------------------------------------------------------------------------------------
def add_command(sub: Any) -> None:
    p = sub.add_parser(
        "run", help="execute a plan on the emulated robot or on hardware",
        description="Execute a transition plan (a silvia-plan/1 file, or a scenario that is planned first) with "
                    "monitored streaming. Exit 0 completed, 1 declined, 2 bad input (nothing sent to a servo), "
                    "3 a round aborted (posture held, torque on).")
    p.add_argument("target", help="a plan file (silvia-plan/1 YAML) or a scenario (bundled name or YAML path)")
    p.add_argument("--rounds", type=_rounds_arg,
                   help="with a scenario target: plan it with this many rounds M (1 to 20) or 'auto', as silvia plan "
                        "--rounds (default: the scenario file's planner.rounds); refused with a plan file")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--port", help="the U2D2's serial port: REAL HARDWARE (asks for a typed confirmation)")
    where.add_argument("--emulate", action="store_true",
                       help="the emulated servos with the simulated robot body, in-process, from the plan's initial stance")
    p.add_argument("--lockstep", action="store_true",
                   help="with --emulate: simulated time, one emulator step per tick (deterministic, not realtime)")
    p.add_argument("--faults", type=Path, help="with --emulate: an emulator faults file (silvia-emulator-faults/1)")
    p.add_argument("--wire-baud", type=int, help="with --emulate: emulate the wire timing at this baud rate")
    p.add_argument("--payload-kg", type=float, default=0.0,
                   help="with --emulate: the simulated body carries this unplanned extra mass [kg]")
    p.add_argument("--yes", action="store_true", help="do not ask: confirm hardware motion and every round")
    p.add_argument("--on-abort", choices=("ask",) + ABORT_CHOICES, default="ask",
                   help="what to do after an abort (default: ask; with --yes: stay holding)")
    p.add_argument("--rate", type=positive_float("--rate"), help="stream rate [Hz] (default: executor config, 100)")
    p.add_argument("--telemetry-every", type=count("--telemetry-every"), help="one telemetry read every N ticks")
    p.add_argument("--log", type=Path, help="JSONL event log (default: none)")
    p.add_argument("--summary-json", type=Path, help="also write the run summary as JSON here")
    p.add_argument("--calibration", type=Path,
                   help="a silvia-calibration/1 file or calibration folder (its in_use.yaml); default: nominal "
                        "stiffness, zero offsets")
    p.add_argument("--no-vjm", action="store_true",
                   help="send the planned joint angles without the VJM offsets (to see what they are for)")
    p.add_argument("--config", type=Path, help="executor settings (silvia-executor/1; default: bundled)")
    p.add_argument("--robot", default=None,
                   help="the robot in use (bundled name or YAML path; default: a scenario's own robot, for a plan "
                        "file silvia); a plan must have been made for exactly this description, and a scenario "
                        "for another robot is refused")
    p.add_argument("--can", metavar="CHANNEL", help="CAN safety channel (e-stop, heartbeat), e.g. can0")
    p.add_argument("--can-interface", default="socketcan", help="python-can interface of --can (default socketcan)")
    p.add_argument("--record", type=Path, metavar="FILE.rrd",
                   help="write a rerun recording of the run (open it with: rerun FILE.rrd); never slows the loop")
    p.set_defaults(func=run)


# -- preparing: everything checked before a bus is opened -----------------------------------------
@dataclass
class Prepared:
    plan: Any
    robot: Any
    servo_map: Any
    config: Any
    trajectories: list[Any]
    stiffness: Any
    calibration: dict[str, Any]
    vjm: Any
    rate_hz: float
    telemetry_every: int
    spread: Any = None               # after the last round: the load onto every contacting leg


def _read_target(target: str, rounds: int | str | None = None) -> tuple[str, Any]:
    """``("plan", Plan)`` for a plan file, ``("scenario", Scenario)`` for a scenario (file or bundled name).

    Cheap: nothing is planned yet, so the robot a scenario names can be checked first. ``rounds``
    (--rounds) is refused with a plan file, whose rounds are fixed.
    """
    from silvia.plan import load_plan
    from silvia.scenario import load_scenario
    from silvia.yamlio import load_yaml_file

    p = Path(target)
    if p.is_file():
        data = load_yaml_file(p)
        if "format" in data and str(data.get("format", "")).startswith("silvia-plan/"):
            if rounds is not None:
                raise ConfigError(f"--rounds {rounds} applies to a scenario target, but this is a plan file (its "
                                  f"rounds are fixed); drop --rounds, or give the scenario and --rounds",
                                  source=str(p))
            return "plan", load_plan(p)
        if str(data.get("schema", "")).startswith("silvia-scenario/"):
            return "scenario", load_scenario(target)
        raise ConfigError("neither a plan (format: silvia-plan/1) nor a scenario (schema: silvia-scenario/1)",
                          source=str(p), field="format")
    return "scenario", load_scenario(target)


def _rounds_arg(text: str) -> int | str:
    """--rounds: a whole number of rounds 1..20, or 'auto' (as silvia plan)."""
    return "auto" if text.strip().lower() == "auto" else count("--rounds", 1, 20)(text)


def _plan_scenario(scenario: Any, target: str, rounds: int | str | None = None) -> Any:
    from planner.export import plan_from_candidate
    from planner.solve import plan_transition

    if rounds == "auto":          # as silvia plan --rounds auto: up to the scenario's max_rounds
        scenario = scenario.with_settings(rounds_auto=True, rounds=scenario.planner.max_rounds)
    elif rounds is not None:
        scenario = scenario.with_settings(rounds=int(rounds), rounds_auto=False)
    if scenario.planner.rounds_auto:
        return _plan_rounds_auto(scenario, target)
    from planner.select import select_candidates

    print(f"planning {scenario.name} ...", flush=True)
    result = plan_transition(scenario)
    if result.status != "solved" or result.best is None:
        why = result.diagnosis.message if result.diagnosis else "no start converged"
        raise ConfigError(f"the planner found no transition: {why}", source=target)
    sel = select_candidates(scenario, result)   # what silvia plan recommends, not merely the cheapest
    if sel.best is None:
        raise ConfigError(f"the planner found no safe, verified transition (selection: {sel.status}); silvia plan "
                          f"{target} lists what it found", source=target)
    return plan_from_candidate(scenario, result, sel.best.candidate)


def prepare(target: str | Any, *, robot: str | None = None, config_path: Path | None = None,
            calibration_path: Path | None = None, rate_hz: float | None = None,
            telemetry_every: int | None = None, vjm: bool = True, rounds: int | str | None = None) -> Prepared:
    """Load and check everything; raises ConfigError (exit 2) before any bus exists. ``rounds``:
    ``silvia run --rounds`` (a scenario target only).

    ``robot``: the robot in use. None: a scenario's own robot (``robot:``), for a plan ``silvia``.
    A scenario for another robot than ``robot`` is refused before it is planned
    (:func:`silvia.commands.run_robot.robot_for_scenario`).
    """
    from drivers.joints import TELEMETRY_LENGTH
    from drivers.servo_map import load_servo_map
    from silvia.execution.config import load_executor_config
    from silvia.execution.gate import check_plan_for_execution
    from silvia.execution.wire import check_rate, wire_budget
    from silvia.robot import load_robot
    from silvia.yamlio import file_sha256

    config = load_executor_config(config_path)
    target_kind, loaded = _read_target(str(target), rounds) if isinstance(target, (str, Path)) else ("plan", target)
    if target_kind == "scenario":
        robot_in_use = robot_for_scenario(loaded, robot)
    else:
        robot_in_use = load_robot(robot if robot is not None else "silvia")
    servo_map = load_servo_map(robot_in_use.source)
    rate = float(rate_hz if rate_hz is not None else config.loop.rate_hz)
    every = int(telemetry_every if telemetry_every is not None else config.loop.telemetry_every)
    check_rate(rate, wire_budget(len(servo_map.servo_ids), servo_map.bus.baud_rate, servo_map.bus.return_delay_time_us,
                                 telemetry_bytes=TELEMETRY_LENGTH, budget_fraction=config.loop.wire_budget_fraction))
    plan = _plan_scenario(loaded, str(target), rounds) if target_kind == "scenario" else loaded
    check_plan_for_execution(plan, robot_in_use, servo_map,   # silvia verify's checks included
                             contact_torque_tol_nm=config.contact_torque.tolerance_nm,
                             obstacle_clearance_m=config.swing.obstacle_clearance_m,
                             idle_standoff_m=config.swing.idle_standoff_m,
                             place_force_n=config.swing.place_force_n)
    calibration: dict[str, Any] = {"source": None, "sha256": None, "kind": "nominal"}
    cal = None
    if calibration_path is not None:
        # a file or a calibration store folder (its in_use.yaml); refused for another robot or description
        from silvia.calibration_data import load_calibration

        cal = load_calibration(calibration_path, robot=robot_in_use)
        for w in cal.warnings:
            logger.warning("%s", w)
        servo_map = servo_map.with_calibration(cal)          # the pairs' zero offsets and per-servo K_t
        calibration = {"source": cal.source, "sha256": file_sha256(cal.source), "kind": "calibrated",
                       "warnings": list(cal.warnings)}
    trajectories, stiffness, vjm_report, spread = _build_trajectories(plan, robot_in_use, servo_map, cal, vjm,
                                                                      config)
    calibration["stiffness"] = getattr(stiffness, "source", None)
    return Prepared(plan=plan, robot=robot_in_use, servo_map=servo_map, config=config, trajectories=trajectories,
                    stiffness=stiffness, calibration=calibration, vjm=vjm_report, rate_hz=rate, telemetry_every=every,
                    spread=spread)


def _build_trajectories(plan: Any, robot: Any, servo_map: Any, calibration: Any,
                        vjm: bool, config: Any) -> tuple[list[Any], Any, Any, Any]:
    from silvia.execution.path import TrajectoryOptions
    from silvia.execution.stiffness import stiffness_from_calibration
    from silvia.execution.trajectory import build_round_trajectories, spread_trajectory
    from silvia.execution.vjm import vjm_report

    stiffness = stiffness_from_calibration(servo_map, calibration)
    options = TrajectoryOptions(obstacle_clearance_m=config.swing.obstacle_clearance_m,
                                idle_standoff_m=config.swing.idle_standoff_m,
                                place_force_n=config.swing.place_force_n,
                                contact_torque_tol_nm=config.contact_torque.tolerance_nm)
    trajectories: list[Any] = list(build_round_trajectories(plan, stiffness, robot, servo_map, options))
    end = trajectories[-1].sample(trajectories[-1].duration_s).expected_rad if trajectories else None
    spread: Any = spread_trajectory(plan, stiffness, robot, servo_map, options, start_rad=end)
    if not vjm:
        trajectories = [WithoutOffsets(t) for t in trajectories]
        spread = WithoutOffsets(spread)
    return trajectories, stiffness, vjm_report(plan, stiffness) if vjm else None, spread


def _plan_rounds_auto(scenario: Any, target: str) -> Any:
    """A scenario with ``rounds: auto``: the smallest M with a safe, verified plan (planner.rounds,
    as ``silvia plan``), not a plan at the limit ``max_rounds``."""
    from planner.rounds import search_rounds

    print(f"planning {scenario.name} (rounds: auto, M up to {scenario.planner.max_rounds}) ...", flush=True)
    search = search_rounds(scenario)
    if search.chosen is None:
        tried = "; ".join(f"M = {t.rounds}: {t.outcome}" for t in search.tried)
        raise ConfigError(f"the planner found no safe transition with M from {search.first} to {search.limit} rounds "
                          f"({tried}); silvia plan {target} --rounds auto says why", source=target)
    print(f"rounds auto: M = {search.chosen}", flush=True)
    return search.plan()


class WithoutOffsets:
    """A round trajectory with its VJM offsets removed: the goal is the planned posture itself.

    For the comparison the issue asks for (what the offsets are for): the compliant robot then
    sags under its load and the wall legs press with almost no normal force.
    """

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.duration_s = inner.duration_s
        self.phases = inner.phases

    def sample(self, t: float) -> Any:
        from dataclasses import replace

        s = self.inner.sample(t)
        return replace(s, goal_rad=s.expected_rad.copy())

    def reverse(self, until_t: float) -> "WithoutOffsets":
        return WithoutOffsets(self.inner.reverse(until_t))

    def resume(self, from_t: float) -> "WithoutOffsets":
        return WithoutOffsets(self.inner.resume(from_t))


# -- sessions: the bus, the clock, and (emulated) the robot body ---------------------------------
@dataclass
class Session:
    joint_bus: Any
    clock: Any
    bus: Any
    emulated: Any = None           # silvia.sim emulated robot (has .emulator, .body), or None
    closers: list[Callable[[], None]] = field(default_factory=list)

    def body_state(self) -> Any:
        return self.emulated.body.state() if self.emulated is not None else None

    def close(self) -> None:
        """Close the port (torque stays as it is: nothing here turns it off)."""
        for c in reversed(self.closers):
            try:
                c()
            except Exception as e:    # closing must not hide the run's result
                logger.warning("closing: %s", e)
        self.closers.clear()


def open_emulated_session(plan: Any, servo_map: Any, *, lockstep: bool, faults: Any = None,
                          wire_baud: int | None = None, payload_kg: float = 0.0,
                          emulator_kwargs: dict[str, Any] | None = None) -> Session:
    """Emulator + robot body in the plan's initial stance, SDK bus on its pty, joints brought up, torque on.

    ``payload_kg``: the simulated body carries this much more than the robot description says
    (an unplanned load: what the torque monitor is for).
    """
    from drivers.dynamixel.sdk_bus import DynamixelSdkBus
    from drivers.joints import JointBus
    from silvia.execution.clock import LockstepClock, RealtimeClock
    from dataclasses import replace

    from silvia.sim import emulated_robot

    kw = dict(emulator_kwargs or {})
    body_robot = replace(plan.robot, mass=plan.robot.mass + payload_kg) if payload_kg else plan.robot
    er = emulated_robot(body_robot, plan.surfaces, plan.rounds[0], realtime=not lockstep, faults=faults, baud=wire_baud,
                        **kw)
    if braced_start(plan):
        er.body.hold_until_released()   # released by execute_transition once the settle has set the squeeze
    closers: list[Callable[[], None]] = []
    port = er.start()
    closers.append(er.stop)
    clock = LockstepClock(er.emulator.advance) if lockstep else RealtimeClock()
    try:
        bus = DynamixelSdkBus(port, wire_baud or servo_map.bus.baud_rate, num_retry=servo_map.monitor.num_retry)
        bus.open()
        closers.append(bus.close)
        jb = JointBus(bus, servo_map, clock=clock.now)
        jb.bring_up()
        jb.enable_torque()
    except BaseException:
        for c in reversed(closers):
            c()
        raise
    return Session(joint_bus=jb, clock=clock, bus=bus, emulated=er, closers=closers)


def braced_start(plan: Any) -> bool:
    """Round 0 loads a toe on a surface steeper than 45°: the robot stands by its squeeze.

    Such a start is held (by the operator, emulated: the body stays supported) until the settle
    move has brought the goals to the round-0 VJM goals; released at torque-on with no squeeze the
    braced body sags and its wall toes slide (docs/sim.md, "Held until torque is on").
    """
    surf = {s.name: s for s in plan.surfaces}
    return any(lr.surface is not None and float(np.linalg.norm(lr.f)) > 0.0 and abs(surf[lr.surface].normal[2]) < 0.7071
               for lr in plan.rounds[0].legs.values())


def open_hardware_session(port: str, servo_map: Any) -> Session:
    from drivers.dynamixel.sdk_bus import DynamixelSdkBus
    from drivers.joints import JointBus
    from silvia.execution.clock import RealtimeClock

    clock = RealtimeClock()
    bus = DynamixelSdkBus(port, servo_map.bus.baud_rate, num_retry=servo_map.monitor.num_retry)
    bus.open()
    try:
        jb = JointBus(bus, servo_map, clock=clock.now)
        jb.bring_up()
        jb.enable_torque()
    except BaseException:
        bus.close()
        raise
    return Session(joint_bus=jb, clock=clock, bus=bus, closers=[bus.close])


# -- the operator -----------------------------------------------------------------------------------
class Operator(Protocol):
    def confirm_round(self, label: str, description: str) -> bool: ...

    def after_abort(self, outcome: Any) -> str: ...

    def after_retreat(self, label: str) -> str: ...


@dataclass
class ScriptedOperator:
    """Answers from a script (``--yes`` and tests): go for every round; after an abort the next choice."""

    abort_choices: list[str] = field(default_factory=list)
    default_choice: str = "stay"
    after_retreat_choice: str = "stop"
    decline: tuple[str, ...] = ()        # motions to refuse ("round 2"): the run ends there, holding

    def confirm_round(self, label: str, description: str) -> bool:
        return label not in self.decline

    def after_abort(self, outcome: Any) -> str:
        return self.abort_choices.pop(0) if self.abort_choices else self.default_choice

    def after_retreat(self, label: str) -> str:
        return self.after_retreat_choice


class TerminalOperator:
    """Asks on the terminal (stdin)."""

    def __init__(self, out: TextIO = sys.stdout, inp: TextIO = sys.stdin, *, on_abort: str = "ask") -> None:
        self.out, self.inp, self.on_abort = out, inp, on_abort

    def _ask(self, question: str) -> str:
        self.out.write(question)
        self.out.flush()
        line = self.inp.readline()
        if not line:
            return ""
        return line.strip().lower()

    def confirm_round(self, label: str, description: str) -> bool:
        self.out.write(description + "\n")
        return self._ask(f"run {label}? [y/N] ") in ("y", "yes")

    def after_abort(self, outcome: Any) -> str:
        if self.on_abort != "ask":
            return self.on_abort
        while True:
            a = self._ask("the posture is held (torque on). [r]etry: go on from here, re[t]reat to where the round "
                          "started, or [s]tay holding and exit? ")
            choice = {"r": "retry", "retry": "retry", "t": "retreat", "retreat": "retreat", "s": "stay",
                      "stay": "stay", "": "stay"}.get(a)
            if choice:
                return choice

    def after_retreat(self, label: str) -> str:
        a = self._ask(f"back at the start of {label}. [r]etry it, or [s]top here (holding)? ")
        return "retry" if a in ("r", "retry") else "stop"


# -- the transition -------------------------------------------------------------------------------
@dataclass
class RoundReport:
    index: int
    completed: bool
    aborts: list[dict[str, Any]]
    planned_forces: dict[str, list[float]]
    reached_forces: dict[str, list[float]] | None
    planned_toes: dict[str, list[float]]
    reached_toes: dict[str, list[float]] | None
    delta_wall_mm: dict[str, float]
    peaks: dict[str, Any]
    stats: dict[str, Any]
    fall: str | None = None
    #: what the round trajectory ends in: the plan's forces, and where its place put toes down the press
    #: distribution (silvia.execution.press: the pressed toes' executor.yaml swing.place_force_n, the others'
    #: share of its reaction); the reached forces are compared with these
    commanded_forces: dict[str, list[float]] | None = None

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class TransitionResult:
    completed: bool
    declined: bool
    rounds: list[RoundReport]
    final_fault: Any = None

    @property
    def exit_code(self) -> int:
        if self.completed:
            return int(EXIT_OK)
        return int(EXIT_NEGATIVE if self.declined else EXIT_ABORTED)

    def as_dict(self) -> dict[str, Any]:
        return {"completed": self.completed, "declined": self.declined, "exit_code": self.exit_code,
                "final_fault": self.final_fault.as_dict() if self.final_fault is not None else None,
                "rounds": [r.as_dict() for r in self.rounds]}


def _describe_round(plan: Any, j: int) -> str:
    r, prev = plan.rounds[j], plan.rounds[j - 1]
    moving = [leg for leg in plan.robot.leg_names
              if float(np.linalg.norm(r.legs[leg].p - prev.legs[leg].p)) > 1e-6]
    loaded = [leg for leg in plan.robot.leg_names if r.legs[leg].state == "stance" and float(np.linalg.norm(r.legs[leg].f)) > 1e-6]
    lines = [f"round {j} of {len(plan.rounds) - 1}: move {' '.join(moving) or '-'}; loaded at the end: "
             f"{' '.join(loaded)}; body to com {np.round(r.com, 3).tolist()} m"]
    for leg in moving:
        to = r.legs[leg].surface or (plan.rounds[j + 1].legs[leg].surface if j + 1 < len(plan.rounds)
                                     else plan.goal_surfaces.get(leg)) or _surface_name_at(plan, r.legs[leg].p)
        lines.append(f"  {leg}: {np.round(prev.legs[leg].p, 3).tolist()} ({prev.legs[leg].surface}) -> "
                     f"{np.round(r.legs[leg].p, 3).tolist()} ({to})")
    return "\n".join(lines)


def _surface_name_at(plan: Any, p: Any) -> str:
    """The surface a toe point lies on ('-': none), for a leg landing unloaded and staying so a round."""
    from silvia.execution.checks import surface_at
    from silvia.execution.path import TrajectoryOptions

    srf = surface_at(plan, np.asarray(p, dtype=float), TrajectoryOptions().contact_tol_m)
    return srf.name if srf is not None else "-"


def _delta_wall(vjm: Any, j: int) -> dict[str, float]:
    if vjm is None:
        return {}
    try:
        rows = vjm.delta_wall_mm()
        row = rows[j] if j < len(rows) else {}
        return {k: float(v) for k, v in row.items()}
    except Exception as e:           # the summary must not kill a run
        logger.debug("no delta_wall for round %d: %s", j, e)
        return {}


def execute_transition(prep: Prepared, session: Session, executor: Any, operator: Any, *,
                       out: TextIO | None = None) -> TransitionResult:
    """Settle (round 0: from the adopted posture to the initial stance's VJM goals), then every round
    after the operator's go; after an abort, the operator's choice."""
    from silvia.execution.trajectory import settle_trajectory

    out = out if out is not None else sys.stdout
    plan, names = prep.plan, executor.joint_names
    reports: list[RoundReport] = []
    log = executor.log
    goals_now = session.joint_bus.goals_rad()
    settle: Any = settle_trajectory(np.array([goals_now[n] for n in names]), plan, prep.stiffness, prep.robot,
                                    prep.servo_map)
    if isinstance(prep.trajectories[0], WithoutOffsets):
        settle = WithoutOffsets(settle)
    motions: list[tuple[int, str, Any]] = [(0, "settle", settle)]
    motions += [(j, f"round {j}", t) for j, t in enumerate(prep.trajectories, start=1)]
    if prep.spread is not None:
        motions.append((len(prep.trajectories) + 1, "spread", prep.spread))
    final_fault = None
    for j, label, traj in motions:
        if j > 0 and not operator.confirm_round(label, _describe_round(plan, j) if label != "spread" else
                                                 "spread: body and toes stay; the load moves onto every contacting leg "
                                                 "(the legs placed last carry only their press, executor.yaml swing.place_force_n)"):
            log.write("operator_choice", executor.clock.now(), choice="decline", label=label)
            log.sync()
            return TransitionResult(False, True, reports)
        aborts: list[dict[str, Any]] = []
        outcome = executor.run_round(traj, label)
        done = outcome.completed
        while not done:
            aborts.append(outcome.fault.as_dict())
            out.write(f"\n{label} ABORTED at t = {outcome.stopped_at_s:.2f} s of {outcome.duration_s:.2f} s: "
                      f"{outcome.fault.message}\n")
            final_fault = outcome.fault
            choice = operator.after_abort(outcome)
            if choice == "retry":
                outcome = executor.retry()
                done = outcome.completed
            elif choice == "retreat":
                back = executor.retreat()
                if not back.completed:
                    outcome = back
                    continue
                if operator.after_retreat(label) == "retry":
                    log.write("operator_choice", executor.clock.now(), choice="retry_after_retreat", label=label)
                    outcome = executor.run_round(traj, f"{label} retry")
                    done = outcome.completed
                else:
                    log.write("operator_choice", executor.clock.now(), choice="stop", label=label)
                    log.sync()
                    if 0 < j < len(plan.rounds):
                        reports.append(_report(prep, session, j, False, aborts, outcome))
                    return TransitionResult(False, False, reports, final_fault)
            else:
                executor.stay()
                if 0 < j < len(plan.rounds):
                    reports.append(_report(prep, session, j, False, aborts, outcome))
                return TransitionResult(False, False, reports, final_fault)
        if j == 0 and session.emulated is not None and session.emulated.body.operator_holds:
            session.emulated.body.hold_until_released(False)
            log.write("support_released", executor.clock.now(), label=label,
                      why="braced start: the emulated operator lets go once the settle has set the squeeze")
        if 0 < j < len(plan.rounds):
            rep = _report(prep, session, j, True, aborts, outcome)
            reports.append(rep)
            log.write("round_summary", executor.clock.now(), **rep.as_dict())
            log.sync()
    return TransitionResult(True, False, reports, None)


def _report(prep: Prepared, session: Session, j: int, completed: bool, aborts: list[dict[str, Any]],
            outcome: Any) -> RoundReport:
    plan = prep.plan
    r = plan.rounds[j]
    legs = plan.robot.leg_names
    st = session.body_state()
    traj = prep.trajectories[j - 1]
    end = traj.sample(traj.duration_s).expected_forces
    return RoundReport(
        index=j, completed=completed, aborts=aborts,
        planned_forces={leg: r.legs[leg].f.tolist() for leg in legs},
        reached_forces={leg: np.asarray(st.forces[leg]).tolist() for leg in legs} if st is not None else None,
        planned_toes={leg: r.legs[leg].p.tolist() for leg in legs},
        reached_toes={leg: np.asarray(st.toes[leg]).tolist() for leg in legs} if st is not None else None,
        delta_wall_mm=_delta_wall(prep.vjm, j), peaks=outcome.peaks.as_dict(), stats=outcome.stats.as_dict(),
        fall=str(st.fall) if st is not None and st.fall is not None else None,
        commanded_forces={leg: np.asarray(end[leg], dtype=float).tolist() for leg in legs})


def format_summary(result: TransitionResult, legs: Sequence[str]) -> str:
    lines = ["", "summary:"]
    for rep in result.rounds:
        state = "completed" if rep.completed else "ABORTED"
        lines.append(f"round {rep.index}: {state}" + (f" after {len(rep.aborts)} abort(s)" if rep.aborts and rep.completed else ""))
        lines.append(f"  {'leg':<4} {'planned f [N]':>22} {'reached f [N]':>22} {'|df|/|f|':>9} {'toe error [mm]':>15} "
                     f"{'d_wall [mm]':>11}")
        if rep.commanded_forces and any(np.linalg.norm(np.asarray(rep.commanded_forces[leg]) - rep.planned_forces[leg])
                                        > 1e-6 for leg in legs):
            lines.append("  (df: reached - commanded; commanded = planned, with the press of the toes just put down: "
                         "executor.yaml swing.place_force_n)")
        for leg in legs:
            fp = np.asarray(rep.planned_forces[leg])
            fc = np.asarray(rep.commanded_forces[leg]) if rep.commanded_forces else fp    # plan + press
            fr = np.asarray(rep.reached_forces[leg]) if rep.reached_forces else None
            tp = np.asarray(rep.planned_toes[leg])
            tr = np.asarray(rep.reached_toes[leg]) if rep.reached_toes else None
            rel = (f"{np.linalg.norm(fr - fc) / np.linalg.norm(fc) * 100:8.1f}%" if fr is not None and np.linalg.norm(fc) > 1e-6
                   else "        -")
            toe = f"{np.linalg.norm(tr - tp) * 1e3:15.1f}" if tr is not None else "    (no sensor)"
            dw = rep.delta_wall_mm.get(leg)
            lines.append(f"  {leg:<4} {_vec(fp):>22} {_vec(fr) if fr is not None else '(no sensor)':>22} {rel} {toe} "
                         f"{'' if dw is None else format(dw, '11.2f')}")
        pk, stt = rep.peaks, rep.stats
        hot = f"{pk['hottest_c']:.0f} °C ({pk['hottest_joint']})" if pk.get("hottest_c") is not None else "-"
        lines.append(f"  peaks: hottest {hot}, torque use {pk['torque_use']:.2f} ({pk['torque_joint']}), "
                     f"tracking {pk['tracking_rad']:.3f} rad ({pk['tracking_joint']})")
        if stt.get("ticks"):
            lines.append(f"  loop: {stt['ticks']} ticks at {stt['rate_hz']:.1f} Hz, jitter p99 "
                         f"{stt['jitter_s']['p99'] * 1e3:.2f} ms, compute p99 {stt['compute_s']['p99'] * 1e3:.2f} ms, "
                         f"{stt['overruns']} overruns")
        if rep.fall:
            lines.append(f"  THE ROBOT FELL: {rep.fall}")
    lines.append("transition completed" if result.completed else
                 ("declined by the operator" if result.declined else
                  f"transition NOT completed: {result.final_fault.message if result.final_fault else 'stopped'}"))
    return "\n".join(lines)


def _vec(f: Any) -> str:
    return "[" + ", ".join(f"{x:6.1f}" for x in np.asarray(f)) + "]"


class _LiveLine:
    """The progress line: phase, percent, hottest joint, torque use, tracking error, tick rate."""

    def __init__(self, out: TextIO, clock_realtime: bool) -> None:
        import time

        self.out = out
        self.tty = bool(getattr(out, "isatty", lambda: False)())
        self._time = time.monotonic
        self._last = -math.inf
        self._every = 0.1 if self.tty else 2.0
        self._phase = None

    def __call__(self, p: Any) -> None:
        now = self._time()
        if now - self._last < self._every and p.phase == self._phase:
            return
        self._last, self._phase = now, p.phase
        pk = p.peaks
        hot = f"{pk.hottest_c:.0f}°C {pk.hottest_joint}" if math.isfinite(pk.hottest_c) else "-"
        text = (f"{p.label:<9} {p.phase:<22} {p.progress * 100:5.1f}%  hottest {hot}  torque {pk.torque_use * 100:4.0f}% "
                f"{pk.torque_joint or ''}  tracking {pk.tracking_rad * 1e3:5.1f} mrad {pk.tracking_joint or ''}  "
                + (f"{p.rate_hz:6.1f} Hz" if math.isfinite(p.rate_hz) else "     - Hz"))
        self.out.write(("\r" + text + "\033[K") if self.tty else text + "\n")
        self.out.flush()


# -- the command ----------------------------------------------------------------------------------
def _check_flags(args: argparse.Namespace) -> None:
    if not args.emulate:
        for flag, val in (("--lockstep", args.lockstep), ("--faults", args.faults), ("--wire-baud", args.wire_baud),
                          ("--payload-kg", args.payload_kg)):
            if val:
                raise ConfigError(f"{flag} works only with --emulate (it changes the emulator, not the hardware)")
    if args.faults is not None and not args.faults.is_file():
        raise ConfigError(f"faults file {args.faults} not found", field="--faults")
    for flag, path in (("--log", args.log), ("--summary-json", args.summary_json)):
        if path is not None:
            check_output_file(path, flag)


def _recorder_tap(path: Path | None, prep: Prepared, session: Session) -> Any:
    """``--record``: a RunRecorder fed through a RecorderTap (silvia/recording.py, daemon helper)."""
    if path is None:
        return None
    from silvia.recording import RecorderTap, RunRecorder

    recorder = RunRecorder(path, prep.robot, joint_names=prep.servo_map.joint_names, plan=prep.plan).start()
    body = session.emulated.body if session.emulated is not None else None
    return RecorderTap(recorder, prep.rate_hz, body_state=body.state if body is not None else None)


def run(args: argparse.Namespace) -> int:
    from drivers.emulator import load_fault_plan
    from silvia.execution.eventlog import EventLog
    from silvia.execution.executor import Executor
    from silvia.yamlio import file_sha256

    _check_flags(args)
    if args.record is not None:
        from silvia.recording import check_recording_path

        check_recording_path(args.record, "--record")
    faults = load_fault_plan(args.faults) if args.faults is not None else None
    prep = prepare(args.target, robot=args.robot, config_path=args.config, calibration_path=args.calibration,
                   rate_hz=args.rate, telemetry_every=args.telemetry_every, vjm=not args.no_vjm,
                   rounds=args.rounds)
    plan = prep.plan
    out = sys.stdout
    out.write(f"plan: {plan.source or args.target}: sequence {plan.sequence}, {len(plan.rounds) - 1} rounds; "
              f"robot {prep.robot.name}; stiffness {prep.calibration['kind']}; VJM {'off' if args.no_vjm else 'on'}; "
              f"{prep.rate_hz:g} Hz, telemetry every {prep.telemetry_every} tick(s)\n")
    for j in range(1, len(plan.rounds)):
        out.write(_describe_round(plan, j) + "\n")
    if args.port and not args.yes:
        out.write(f"REAL HARDWARE on {args.port}: the robot will move. Type '{CONFIRM_WORD}' to continue: ")
        out.flush()
        if sys.stdin.readline().strip().lower() != CONFIRM_WORD:
            out.write("not confirmed; nothing was sent\n")
            return int(EXIT_NEGATIVE)
    log = EventLog(args.log)
    safety = None
    session = None
    try:
        plan_sha = file_sha256(plan.source) if plan.source and Path(plan.source).is_file() else None
        log.write("run_start", None, mode="emulate" + (" lockstep" if args.lockstep else "") if args.emulate else "hardware",
                  port=args.port, plan={"source": plan.source, "sha256": plan_sha, "sequence": plan.sequence,
                                        "rounds": len(plan.rounds) - 1},
                  robot={"name": prep.robot.name, "source": prep.robot.source, "sha256": prep.robot.sha256},
                  calibration=prep.calibration, config={"source": prep.config.source,
                                                        "sha256": file_sha256(prep.config.source)},
                  rate_hz=prep.rate_hz, telemetry_every=prep.telemetry_every, vjm=not args.no_vjm,
                  faults=str(args.faults) if args.faults else None)
        log.sync()
        if args.emulate:
            session = open_emulated_session(plan, prep.servo_map, lockstep=args.lockstep, faults=faults,
                                            wire_baud=args.wire_baud, payload_kg=args.payload_kg)
        else:
            session = open_hardware_session(args.port, prep.servo_map)
        if args.can:
            import can

            from drivers.can_safety import SafetyMonitor

            can_bus = can.Bus(channel=args.can, interface=args.can_interface)
            session.closers.append(can_bus.shutdown)
            safety = SafetyMonitor(can_bus, heartbeat_timeout_s=prep.config.can.heartbeat_timeout_s).start()
            session.closers.append(safety.stop)
        tap = _recorder_tap(args.record, prep, session)  # --record: taps the bus, trajectories and log
        if tap is not None:
            session.closers.append(tap.recorder.close)
        executor = Executor(tap.bus(session.joint_bus) if tap else session.joint_bus, prep.config, session.clock,
                            torque_limit_nm=plan.parameters.tau_max / plan.parameters.s_tau, log=log, safety=safety,
                            rate_hz=prep.rate_hz, telemetry_every=prep.telemetry_every,
                            on_progress=_LiveLine(out, session.clock.realtime), on_tick=tap.on_tick if tap else None)
        if tap is not None:
            tap.wrap_executor(executor)
        operator: Any
        if args.yes:
            operator = ScriptedOperator(default_choice="stay" if args.on_abort == "ask" else args.on_abort)
        else:
            operator = TerminalOperator(out, sys.stdin, on_abort=args.on_abort)
        result = execute_transition(prep, session, executor, operator, out=out)
        out.write(format_summary(result, plan.robot.leg_names) + "\n")
        log.write("run_end", session.clock.now(), completed=result.completed, exit_code=result.exit_code,
                  rounds=len(result.rounds))
        if args.summary_json is not None:
            from silvia.yamlio import atomic_write_text

            atomic_write_text(args.summary_json, json.dumps(result.as_dict(), indent=1, default=float))
        return result.exit_code
    finally:
        log.close()
        if session is not None:
            session.close()


def main(argv: Sequence[str] | None = None) -> int:     # python -m silvia.commands.run_cmd
    from silvia.cli import main as cli_main

    return cli_main(["run", *(argv if argv is not None else sys.argv[1:])])


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
