"""Recordings an operator looks at: a plan or a run as a rerun-sdk ``.rrd`` file.

Two writers share one drawing of the robot (:class:`RobotDrawing`: body outline, legs as links
from the joint angles through :mod:`silvia.kinematics`, toes, contact-force arrows coloured by
friction use):

- :func:`record_plan` (``silvia show``): the plan round by round on the ``round`` timeline, with
  the surfaces, the support polygon and the paper's Fig. 4 view (per leg the normal contact force
  and the toe height over the rounds, stance rounds shaded as a band series).
- :class:`RunRecorder` (``silvia run --record``, the daemon): the control loop hands it samples
  through a bounded queue with ``put_nowait`` (a full queue drops the sample and counts it; the
  loop never waits) and a writer thread logs and flushes them, so a crash or SIGKILL leaves a file
  that opens up to the last flush.

Every recording uses an explicit :class:`rerun.RecordingStream` (no global rerun state).
Entity paths are listed in :data:`RUN_ENTITIES` / :data:`PLAN_ENTITIES` for tests and tools.
"""

from __future__ import annotations

import logging
import math
import os
import queue
import threading
import time
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from silvia.errors import SilviaError
from silvia.kinematics import RobotKinematics, rpy_to_matrix
from silvia.plan import Plan, Round
from silvia.robot import Robot
from silvia.scenario import Surface
from silvia.yamlio import cannot_write_into

__all__ = [
    "PLAN_ENTITIES",
    "RUN_ENTITIES",
    "RecorderTap",
    "RecordingError",
    "RobotDrawing",
    "RunEvent",
    "RunRecorder",
    "RunTick",
    "check_recording_path",
    "friction_use",
    "log_plan_to",
    "read_recording",
    "record_plan",
    "recording_rows",
    "support_polygon",
]

logger = logging.getLogger(__name__)

APPLICATION_ID = "silvia"

PLAN_ENTITIES = (
    "world/surfaces/{surface}", "world/robot/body", "world/robot/legs", "world/robot/toes",
    "world/robot/forces", "world/robot/com", "world/support/polygon", "world/support/com_projection",
    "plan/friction_use/{leg}", "plan/support_margin_m", "plan/events",
    "fig4/{leg}/normal_force_N", "fig4/{leg}/toe_height_m", "fig4/{leg}/stance",
)
RUN_ENTITIES = (
    "world/robot/legs", "world/robot/toes", "world/robot/body", "world/robot/forces",
    "world/robot/sim_forces", "run/q_cmd", "run/q_meas", "run/q_expected", "run/vjm_offset",
    "run/torque_Nm", "run/temperature_C",
    "run/tick/period_s", "run/tick/late_s", "run/tick/compute_s", "run/force_N/{leg}/planned",
    "run/force_N/{leg}/simulated", "run/events", "run/recorder/dropped",
)

_LEG_COLOUR = (90, 140, 220)
_JOINT_SERIES = ("q_cmd", "q_meas", "q_expected", "vjm_offset", "torque_Nm", "temperature_C")
_SIM_FORCE_COLOUR = (40, 200, 220)


class RecordingError(SilviaError):
    """A recording could not be created (unwritable path, bad arguments)."""


def check_recording_path(path: str | os.PathLike[str], flag: str = "-o") -> Path:
    """Refuse a recording path that cannot work (wrong suffix, missing folder) before anything runs."""
    out = Path(path)
    if out.suffix != ".rrd":
        raise RecordingError(f"{flag} {out}: a recording file must end in .rrd (rerun opens it with: rerun {out.name})")
    if not out.parent.is_dir():
        raise RecordingError(f"{flag} {out}: folder {out.parent} does not exist; create it or pick another path")
    if (e := cannot_write_into(out.parent)) is not None:
        raise RecordingError(f"{flag} {out}: cannot write into folder {out.parent} ({e.strerror}); pick another path")
    return out


def friction_use(f: np.ndarray, surface: Surface) -> float:
    """|tangential| / (mu · normal) of a contact force ON the toe; inf when not pressing."""
    n = np.asarray(surface.normal, dtype=float)
    fn = float(np.dot(f, n))
    ft = float(np.linalg.norm(np.asarray(f, dtype=float) - fn * n))
    if fn <= 0.0:
        return math.inf if ft > 0.0 or fn < 0.0 else 0.0
    return ft / (surface.mu * fn)


def _friction_colour(use: float) -> tuple[int, int, int]:
    """Green (no tangential load) to red (at the friction cone); magenta beyond it."""
    if not math.isfinite(use) or use > 1.0 + 1e-6:
        return (230, 0, 230)
    u = max(0.0, min(1.0, use))
    return (int(255 * u), int(200 * (1.0 - u)), 40)


def support_polygon(points_xy: np.ndarray) -> np.ndarray:
    """Convex hull (counter-clockwise) of horizontal points (k, 2); fewer than 3 are returned as is."""
    pts = np.unique(np.round(np.asarray(points_xy, dtype=float), 12), axis=0)
    if len(pts) < 3:
        return pts
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]

    def cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    lower: list[np.ndarray] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[np.ndarray] = []
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def _polygon_margin(hull: np.ndarray, p: np.ndarray) -> float:
    """Signed distance of p to the hull's boundary, positive inside (nan for < 3 vertices)."""
    if len(hull) < 3:
        return math.nan
    d = math.inf
    for a, b in zip(hull, np.roll(hull, -1, axis=0)):
        e = b - a
        normal_in = np.array([-e[1], e[0]]) / np.linalg.norm(e)  # left of a CCW edge = inside
        d = min(d, float(np.dot(p - a, normal_in)))
    return d


class RobotDrawing:
    """Logs the robot at one posture: body outline, legs as link chains, toes, force arrows."""

    def __init__(self, robot: Robot, joint_names: Sequence[str] | None = None):
        self.robot = robot
        self.kin = RobotKinematics(robot)
        self.joint_names = tuple(joint_names or [j.name for leg in robot.legs for j in leg.joints])
        self._slices: dict[str, slice] = {}
        k = 0
        for leg in robot.legs:
            self._slices[leg.name] = slice(k, k + len(leg.joints))
            k += len(leg.joints)
        if k != len(self.joint_names):
            raise RecordingError(f"{len(self.joint_names)} joint names for a robot with {k} joints")
        mounts = np.array([leg.mount_xyz for leg in robot.legs], dtype=float)
        centre = mounts[:, :2].mean(axis=0)
        order = np.argsort(np.arctan2(mounts[:, 1] - centre[1], mounts[:, 0] - centre[0]))
        self._outline_body = np.vstack([mounts[order], mounts[order][:1]])
        # arrow scale: the robot's weight drawn as long as its nominal standing height
        self.force_scale = robot.nominal_height / robot.weight

    def body_origin(self, com: np.ndarray, rpy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rot = np.asarray(rpy_to_matrix(np.asarray(rpy, dtype=float)))
        return np.asarray(com, dtype=float) - rot @ np.asarray(self.robot.com, dtype=float), rot

    def leg_points_world(self, com: np.ndarray, rpy: np.ndarray, q: np.ndarray) -> dict[str, np.ndarray]:
        """Chain points (mount, joints, toe) of every leg in the world frame, from all joint angles."""
        origin, rot = self.body_origin(com, rpy)
        q = np.asarray(q, dtype=float)
        return {leg: self.kin[leg].chain_points(q[sl]) @ rot.T + origin for leg, sl in self._slices.items()}

    def log_posture(self, rec: rr.RecordingStream, com: np.ndarray, rpy: np.ndarray, q: np.ndarray,
                    prefix: str = "world/robot") -> dict[str, np.ndarray]:
        """Log body, legs, toes and CoM; returns the world toe positions per leg."""
        origin, rot = self.body_origin(com, rpy)
        chains = self.leg_points_world(com, rpy, q)
        rec.log(f"{prefix}/body", rr.LineStrips3D([self._outline_body @ rot.T + origin], colors=[(200, 200, 200)],
                                                  radii=0.006))
        rec.log(f"{prefix}/legs", rr.LineStrips3D(list(chains.values()), colors=[_LEG_COLOUR], radii=0.008,
                                                  labels=list(chains)))
        toes = np.array([c[-1] for c in chains.values()])
        rec.log(f"{prefix}/toes", rr.Points3D(toes, radii=0.015, labels=list(chains)))
        rec.log(f"{prefix}/com", rr.Points3D([np.asarray(com, dtype=float)], radii=0.02, colors=[(255, 200, 0)]))
        return {leg: c[-1] for leg, c in chains.items()}

    def log_forces(self, rec: rr.RecordingStream, entity: str, origins: Sequence[np.ndarray],
                   forces: Sequence[np.ndarray], colours: Sequence[tuple[int, int, int]] | tuple[int, int, int],
                   labels: Sequence[str] | None = None) -> None:
        if not forces:
            rec.log(entity, rr.Clear(recursive=False))
            return
        cols = [colours] * len(forces) if isinstance(colours, tuple) else list(colours)
        rec.log(entity, rr.Arrows3D(origins=np.asarray(origins), vectors=np.asarray(forces) * self.force_scale,
                                    colors=cols, radii=0.006, labels=labels))


# -- plans ----------------------------------------------------------------------------------------

def _surface_mesh(s: Surface, centre: np.ndarray, half: float) -> tuple[np.ndarray, np.ndarray]:
    """A drawable patch of a surface: its bounds, or a square of ``half`` around ``centre``."""
    if s.bounds is not None:
        v = np.asarray(s.bounds, dtype=float)
        tris = np.array([[0, i, i + 1] for i in range(1, len(v) - 1)])
        return v, tris
    t1, t2 = s.tangents
    n = np.asarray(s.normal, dtype=float)
    c = centre - np.dot(centre - np.asarray(s.origin), n) * n  # centre projected onto the plane
    v = np.array([c + half * (a * t1 + b * t2) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
    return v, np.array([[0, 1, 2], [0, 2, 3]])


def _plan_blueprint(leg_names: Sequence[str]) -> rrb.Blueprint:
    fig4 = [rrb.TimeSeriesView(origin=f"fig4/{leg}", name=f"{leg}: normal force [N], toe height [m]")
            for leg in leg_names]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(rrb.Spatial3DView(origin="world", name="plan"),
                         rrb.TextLogView(origin="plan/events", name="rounds")),
            rrb.Vertical(rrb.Grid(*fig4, name="Fig. 4"),
                         rrb.TimeSeriesView(origin="plan", contents=["plan/friction_use/**", "plan/support_margin_m"],
                                            name="friction use, support margin")),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def _log_plan(plan: Plan, rec: rr.RecordingStream) -> None:
    robot = plan.robot
    draw = RobotDrawing(robot)
    surfaces = {s.name: s for s in plan.surfaces}
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    toes_all = np.array([lr.p for r in plan.rounds for lr in r.legs.values()])
    centre = toes_all.mean(axis=0)
    half = 0.5 * float(np.ptp(toes_all, axis=0).max()) + robot.nominal_height
    palette = [(120, 110, 100), (150, 160, 190), (150, 190, 160), (190, 160, 150)]
    for i, s in enumerate(plan.surfaces):
        v, tris = _surface_mesh(s, centre, half)
        colour = (*palette[i % len(palette)], 110)
        rec.log(f"world/surfaces/{s.name}", rr.Mesh3D(vertex_positions=v, triangle_indices=tris,
                                                      vertex_colors=[colour] * len(v)), static=True)
    max_fn = max([1e-9] + [float(np.dot(lr.f, surfaces[lr.surface].normal))
                           for r in plan.rounds for lr in r.legs.values() if lr.surface])
    for leg in robot.leg_names:
        rec.log(f"fig4/{leg}/normal_force_N", rr.SeriesLines(names=f"{leg} normal force [N]", colors=[(220, 60, 60)]),
                static=True)
        rec.log(f"fig4/{leg}/toe_height_m", rr.SeriesLines(names=f"{leg} toe height [m]", colors=[(60, 120, 220)]),
                static=True)
        rec.log(f"fig4/{leg}/stance", rr.SeriesLines(names="stance (shaded)", colors=[(120, 200, 120, 70)],
                                                     widths=[14.0]), static=True)
        rec.log(f"plan/friction_use/{leg}", rr.SeriesLines(names=f"{leg} friction use"), static=True)
    rec.log("plan/support_margin_m", rr.SeriesLines(names="CoM margin in the horizontal support polygon [m]"),
            static=True)
    for r in plan.rounds:
        _log_round(rec, draw, plan, r, surfaces, max_fn)


def _log_round(rec: rr.RecordingStream, draw: RobotDrawing, plan: Plan, r: Round, surfaces: Mapping[str, Surface],
               max_fn: float) -> None:
    rec.set_time("round", sequence=r.index)
    q = np.concatenate([r.legs[leg].q for leg in plan.robot.leg_names])
    draw.log_posture(rec, r.com, r.rpy, q)
    origins, forces, colours, labels = [], [], [], []
    stance_xy = []
    for leg, lr in r.legs.items():
        stance = lr.state == "stance" and lr.surface is not None
        fn = float(np.dot(lr.f, surfaces[lr.surface].normal)) if lr.surface else 0.0
        rec.log(f"fig4/{leg}/normal_force_N", rr.Scalars(fn))
        rec.log(f"fig4/{leg}/toe_height_m", rr.Scalars(float(lr.p[2])))
        rec.log(f"fig4/{leg}/stance", rr.Scalars(max_fn if stance else 0.0))
        if stance:
            use = friction_use(lr.f, surfaces[lr.surface])
            rec.log(f"plan/friction_use/{leg}", rr.Scalars(use if math.isfinite(use) else 10.0))
            origins.append(lr.p)
            forces.append(lr.f)
            colours.append(_friction_colour(use))
            labels.append(f"{leg} {np.linalg.norm(lr.f):.1f} N, friction use {use:.2f}")
            stance_xy.append(lr.p[:2])
    draw.log_forces(rec, "world/robot/forces", origins, forces, colours, labels)
    hull = support_polygon(np.array(stance_xy)) if stance_xy else np.zeros((0, 2))
    ground_z = min((lr.p[2] for lr in r.legs.values() if lr.state == "stance"), default=0.0)
    if len(hull) >= 2:
        ring = np.vstack([hull, hull[:1]])
        rec.log("world/support/polygon", rr.LineStrips3D([np.column_stack([ring, np.full(len(ring), ground_z)])],
                                                         colors=[(255, 160, 0)], radii=0.004))
    else:
        rec.log("world/support/polygon", rr.Clear(recursive=False))
    margin = _polygon_margin(hull, r.com[:2])
    rec.log("world/support/com_projection", rr.Points3D([[r.com[0], r.com[1], ground_z]], radii=0.012,
                                                        colors=[(255, 160, 0)]))
    if math.isfinite(margin):
        rec.log("plan/support_margin_m", rr.Scalars(margin))
    moving = [leg for leg, lr in r.legs.items() if lr.state == "swing"]
    text = (f"round {r.index}: " + ("initial stance" if r.index == 0 else f"swing {' '.join(moving) or '-'}")
            + f"; CoM {np.round(r.com, 3).tolist()} m; horizontal support margin "
            + (f"{margin * 1000:.0f} mm" if math.isfinite(margin) else "n/a (fewer than 3 stance toes)"))
    rec.log("plan/events", rr.TextLog(text, level="INFO"))


def _open_stream(path: Path, recording_id: str | None) -> rr.RecordingStream:
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id or str(uuid.uuid4()))
    rec.set_sinks(rr.FileSink(str(path)))
    return rec


def record_plan(plan: Plan, path: str | os.PathLike[str], *, recording_id: str | None = None) -> Path:
    """Write the plan as a ``.rrd`` file, atomically (temporary file, then rename)."""
    out = check_recording_path(path)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    rec = _open_stream(tmp, recording_id)
    try:
        rec.send_blueprint(_plan_blueprint(plan.robot.leg_names))
        _log_plan(plan, rec)
        rec.flush()
    finally:
        rec.disconnect()
    os.replace(tmp, out)
    return out


def log_plan_to(plan: Plan, rec: rr.RecordingStream) -> None:
    """Log a plan into an existing stream (``silvia show --spawn`` sends it to a viewer)."""
    rec.send_blueprint(_plan_blueprint(plan.robot.leg_names))
    _log_plan(plan, rec)


# -- runs -----------------------------------------------------------------------------------------

@dataclass
class RunTick:
    """One control-loop tick as the loop saw it (SI units; arrays in joint order).

    ``t`` [s] is the loop's clock since the run began (simulated time in lockstep). Body pose
    (``com``, ``rpy``) places the commanded posture in the world; without it the robot is drawn
    at the plan round's pose given at :meth:`RunRecorder.begin_round`.
    """

    t: float
    tick: int
    goal_rad: np.ndarray
    expected_rad: np.ndarray | None = None
    measured_rad: np.ndarray | None = None
    torque_nm: np.ndarray | None = None
    temperature_c: np.ndarray | None = None
    vjm_offset_rad: np.ndarray | None = None
    period_s: float | None = None
    late_s: float | None = None
    compute_s: float | None = None
    com: np.ndarray | None = None
    rpy: np.ndarray | None = None
    planned_forces: Mapping[str, np.ndarray] | None = None
    simulated_forces: Mapping[str, np.ndarray] | None = None
    phase: str | None = None


@dataclass
class RunEvent:
    """A monitor warning, an abort, a round start/end: shown as a text log entry."""

    t: float
    kind: str
    text: str
    level: str = "INFO"  # rerun TextLog level: TRACE DEBUG INFO WARN ERROR CRITICAL


@dataclass
class _Round:
    index: int
    com: np.ndarray
    rpy: np.ndarray


@dataclass
class _Stats:
    queued: int = 0
    dropped: int = 0
    written: int = 0
    flushes: int = 0
    errors: list[str] = field(default_factory=list)


class RunRecorder:
    """Records a run without ever blocking the control loop.

    ``tick``/``event``/``begin_round`` are called from the loop: each builds nothing heavier than
    the sample object and does ``queue.put_nowait``; a full queue drops the sample (counted in
    ``dropped`` and logged as ``run/recorder/dropped``). The writer thread does every rerun call
    and flushes every ``flush_interval_s``, so after a crash the file holds everything up to the
    last flush. The 3D posture is drawn at most every ``posture_interval_s`` of loop time (the
    time series get every tick).
    """

    def __init__(self, path: str | os.PathLike[str], robot: Robot, *, joint_names: Sequence[str] | None = None,
                 plan: Plan | None = None, queue_size: int = 4096, flush_interval_s: float = 0.5,
                 posture_interval_s: float = 0.05, recording_id: str | None = None, batch_ticks: int = 50):
        self.path = check_recording_path(path, "recording")
        self.robot = robot
        self.draw = RobotDrawing(robot, joint_names)
        self.joint_names = self.draw.joint_names
        self.plan = plan
        self.flush_interval_s = flush_interval_s
        self.posture_interval_s = posture_interval_s
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=queue_size)
        self._stats = _Stats()
        self._rec = _open_stream(self.path, recording_id)
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._round: _Round | None = None
        self._last_posture_t = -math.inf
        self._batch: list[RunTick] = []
        self.batch_ticks = batch_ticks
        self._last_dropped_logged = 0

    # -- loop side (never blocks) ---------------------------------------------------------------
    def _put(self, item: Any) -> bool:
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            self._stats.dropped += 1
            return False
        self._stats.queued += 1
        return True

    def tick(self, sample: RunTick) -> bool:
        """Queue one tick; False when the queue was full and the sample was dropped."""
        return self._put(sample)

    def event(self, event: RunEvent) -> bool:
        return self._put(event)

    def begin_round(self, index: int, com: Sequence[float], rpy: Sequence[float]) -> bool:
        """The pose the robot is drawn at until ticks carry their own (the plan round's pose)."""
        return self._put(_Round(index, np.asarray(com, dtype=float), np.asarray(rpy, dtype=float)))

    @property
    def dropped(self) -> int:
        return self._stats.dropped

    @property
    def written(self) -> int:
        return self._stats.written

    # -- lifecycle ------------------------------------------------------------------------------
    def start(self) -> "RunRecorder":
        self._write_static()
        self._rec.flush()
        self._thread = threading.Thread(target=self._run, name="silvia-recorder", daemon=True)
        self._thread.start()
        return self

    def close(self, timeout_s: float = 10.0) -> None:
        """Write what is queued, flush and finish the file."""
        if self._thread is not None:
            self._stop.set()
            self._thread.join(timeout_s)
            if self._thread.is_alive():
                logger.warning("recorder thread did not finish within %.1f s; the file ends at the last flush",
                               timeout_s)
            self._thread = None
        else:
            self._drain()
            self._write_batch()
        self._rec.flush()
        self._rec.disconnect()

    def __enter__(self) -> "RunRecorder":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # -- writer side ----------------------------------------------------------------------------
    def _write_static(self) -> None:
        rec = self._rec
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        if self.plan is not None:
            toes = np.array([lr.p for r in self.plan.rounds for lr in r.legs.values()])
            half = 0.5 * float(np.ptp(toes, axis=0).max()) + self.robot.nominal_height
            for s in self.plan.surfaces:
                v, tris = _surface_mesh(s, toes.mean(axis=0), half)
                rec.log(f"world/surfaces/{s.name}", rr.Mesh3D(vertex_positions=v, triangle_indices=tris,
                                                              vertex_colors=[(150, 150, 160, 90)] * len(v)),
                        static=True)
        # one entity per quantity, one series per joint (18 values per log call: cheap per tick)
        for series in _JOINT_SERIES:
            rec.log(f"run/{series}", rr.SeriesLines(names=list(self.joint_names)), static=True)
        legs = self.robot.leg_names
        views = [
            rrb.Spatial3DView(origin="world", name="commanded posture"),
            rrb.Grid(*[rrb.TimeSeriesView(origin=f"run/{s}", name=s) for s in
                       ("q_cmd", "q_meas", "torque_Nm", "temperature_C", "vjm_offset")],
                     rrb.TimeSeriesView(origin="run/tick", name="tick timing [s]")),
            rrb.Vertical(rrb.Grid(*[rrb.TimeSeriesView(origin=f"run/force_N/{leg}", name=f"{leg} force [N]")
                                    for leg in legs]),
                         rrb.TextLogView(origin="run/events", name="events")),
        ]
        rec.send_blueprint(rrb.Blueprint(rrb.Horizontal(*views), collapse_panels=True))

    def _run(self) -> None:
        next_flush = time.monotonic() + self.flush_interval_s
        while True:
            stopping = self._stop.is_set()
            try:
                item = self._queue.get(timeout=min(0.05, self.flush_interval_s))
            except queue.Empty:
                item = None
            if item is not None:
                self._write_safely(item)
                # write a burst before looking at the clock again
                for _ in range(256):
                    try:
                        self._write_safely(self._queue.get_nowait())
                    except queue.Empty:
                        break
            now = time.monotonic()
            if now >= next_flush:
                self._write_batch()
                self._log_dropped()
                self._rec.flush()
                self._stats.flushes += 1
                next_flush = now + self.flush_interval_s
            if stopping and self._queue.empty():
                self._write_batch()
                self._log_dropped()
                return

    def _write_batch(self) -> None:
        """The buffered ticks' time series with ``send_columns``: ~20x cheaper than a log per value,
        so the writer holds the interpreter (and the loop waits for it) far less."""
        batch, self._batch = self._batch, []
        if not batch:
            return
        rec = self._rec

        def send(entity: str, rows: list[tuple[RunTick, Any]], width: int | None) -> None:
            if not rows:
                return
            idx = [rr.TimeColumn("tick", sequence=[r.tick for r, _ in rows]),
                   rr.TimeColumn("run_time", duration=[r.t for r, _ in rows])]
            values = np.asarray([v for _, v in rows], dtype=float)
            col = rr.Scalars.columns(scalars=values.ravel())
            if width is not None:
                col = col.partition([width] * len(rows))
            rec.send_columns(entity, indexes=idx, columns=col)

        for series, attr in (("q_cmd", "goal_rad"), ("q_meas", "measured_rad"), ("q_expected", "expected_rad"),
                             ("vjm_offset", "vjm_offset_rad"), ("torque_Nm", "torque_nm"),
                             ("temperature_C", "temperature_c")):
            rows = [(b, np.asarray(getattr(b, attr), dtype=float)) for b in batch if getattr(b, attr) is not None]
            send(f"run/{series}", rows, len(self.joint_names))
        for name in ("period_s", "late_s", "compute_s"):
            send(f"run/tick/{name}", [(b, getattr(b, name)) for b in batch if getattr(b, name) is not None], None)
        for kind, attr in (("planned", "planned_forces"), ("simulated", "simulated_forces")):
            legs = sorted({leg for b in batch for leg in (getattr(b, attr) or {})})
            for leg in legs:
                rows = [(b, np.asarray(getattr(b, attr)[leg], dtype=float)) for b in batch
                        if getattr(b, attr) and leg in getattr(b, attr)]
                send(f"run/force_N/{leg}/{kind}", rows, 3)

    def _drain(self) -> None:
        while True:
            try:
                self._write_safely(self._queue.get_nowait())
            except queue.Empty:
                return

    def _write_safely(self, item: Any) -> None:
        try:
            self._write(item)
            self._stats.written += 1
        except Exception as e:  # a bad sample must not kill the recording (or the loop)
            if len(self._stats.errors) < 10:
                logger.warning("recorder: could not write %s: %s", type(item).__name__, e)
                self._stats.errors.append(f"{type(item).__name__}: {e}")

    def _log_dropped(self) -> None:
        if self._stats.dropped != self._last_dropped_logged:
            self._last_dropped_logged = self._stats.dropped
            self._rec.log("run/recorder/dropped", rr.Scalars(float(self._stats.dropped)))

    def _write(self, item: Any) -> None:
        rec = self._rec
        if isinstance(item, _Round):
            self._round = item
            self._last_posture_t = -math.inf
            return
        if isinstance(item, RunEvent):
            rec.set_time("run_time", duration=item.t)
            rec.log("run/events", rr.TextLog(f"[{item.kind}] {item.text}", level=item.level))
            return
        s: RunTick = item
        self._batch.append(s)  # the time series go out in columns (one call per entity per batch)
        if len(self._batch) >= self.batch_ticks:
            self._write_batch()
        if s.t - self._last_posture_t >= self.posture_interval_s:
            self._last_posture_t = s.t
            rec.set_time("run_time", duration=s.t)
            rec.set_time("tick", sequence=s.tick)
            com = s.com if s.com is not None else (self._round.com if self._round else np.zeros(3))
            rpy = s.rpy if s.rpy is not None else (self._round.rpy if self._round else np.zeros(3))
            toes = self.draw.log_posture(rec, com, rpy, s.goal_rad)
            if s.planned_forces:
                legs = [leg for leg, f in s.planned_forces.items() if np.linalg.norm(f) > 0]
                self.draw.log_forces(rec, "world/robot/forces", [toes[leg] for leg in legs],
                                     [np.asarray(s.planned_forces[leg]) for leg in legs], (230, 120, 40),
                                     [f"{leg} planned" for leg in legs])
            if s.simulated_forces:
                legs = [leg for leg, f in s.simulated_forces.items() if np.linalg.norm(f) > 0]
                self.draw.log_forces(rec, "world/robot/sim_forces", [toes[leg] for leg in legs],
                                     [np.asarray(s.simulated_forces[leg]) for leg in legs], _SIM_FORCE_COLOUR,
                                     [f"{leg} simulated" for leg in legs])


# -- taps: feed a RunRecorder from an unmodified executor --------------------------------------------

class _TrajectoryTap:
    """Wraps a round trajectory: every ``sample`` is remembered for the tick being recorded."""

    def __init__(self, inner: Any, tap: "RecorderTap"):
        self._inner = inner
        self._tap = tap

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)

    def sample(self, t: float) -> Any:
        s = self._inner.sample(t)
        self._tap._sample = s
        return s

    def reverse(self, until_t: float) -> "_TrajectoryTap":
        return _TrajectoryTap(self._inner.reverse(until_t), self._tap)


class _JointBusTap:
    """Wraps a JointBus: ``command`` and ``read_telemetry`` are remembered, everything else passes."""

    def __init__(self, inner: Any, tap: "RecorderTap"):
        self._inner = inner
        self._tap = tap

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)

    def command(self, positions_rad: Mapping[str, float]) -> None:
        self._inner.command(positions_rad)
        self._tap._goal = positions_rad

    def read_telemetry(self) -> Any:
        frame = self._inner.read_telemetry()
        self._tap._frame = frame
        return frame


class _EventLogTap:
    """Wraps the executor's EventLog: every event is written as before, and the ones an operator
    looks for (phases, warnings, aborts, holds, choices, round ends) also go to the recording."""

    _LEVEL = {"warning": "WARN", "abort": "ERROR", "hold": "WARN"}
    _SKIP = {"telemetry"}

    def __init__(self, inner: Any, tap: "RecorderTap"):
        self._inner = inner
        self._tap = tap

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)

    def write(self, event: str, t: float | None = None, **fields: Any) -> Any:
        out = self._inner.write(event, t, **fields)
        if event not in self._SKIP:
            try:
                self._tap.event(t, event, _event_text(event, fields), self._LEVEL.get(event, "INFO"))
            except Exception as e:  # the recording must never break the log or the loop
                logger.debug("recording event %s: %s", event, e)
        return out


def _event_text(event: str, fields: Mapping[str, Any]) -> str:
    parts = [str(fields[k]) for k in ("label", "phase", "choice") if fields.get(k) is not None]
    for k in ("reason", "message"):
        if fields.get(k):
            parts.append(str(fields[k]))
    f = fields.get("fault")
    if f is not None and not fields.get("reason"):
        parts.append(str(getattr(f, "message", f)))
    if event == "round_end":
        parts.append("completed" if fields.get("completed") else "NOT completed")
    return ": ".join(parts) if parts else event


class RecorderTap:
    """Feeds a :class:`RunRecorder` from the executor's own calls, without changing the executor.

    ``bus(joint_bus)`` and ``trajectory(traj)`` wrap what the executor is given; ``on_tick(k, t)``
    is the executor's tick hook. A tick's record (goal sent, expected posture and forces from the
    trajectory sample, the telemetry read) is queued when the next tick starts or at
    :meth:`flush`. Everything here runs in the loop's thread and costs a few attribute copies
    plus one ``put_nowait``; the drawing happens in the recorder's thread.
    ``body_state()`` (optional) returns the simulated body of an emulated robot (``.forces``
    {leg: (3,)} ON the toes, ``.com``, ``.rpy``); it is called at most every ``forces_every``
    ticks and its pose places the drawing. Without it the commanded posture is drawn at the plan
    round's pose (``plan``; ``wrap_executor`` picks the round from the motion's label).
    """

    def __init__(self, recorder: RunRecorder, rate_hz: float, *, body_state: Any = None, forces_every: int = 5,
                 plan: Plan | None = None):
        self.recorder = recorder
        self.period_s = 1.0 / rate_hz
        self.body_state = body_state
        self.plan = plan if plan is not None else recorder.plan
        self.forces_every = max(1, forces_every)
        self.names = recorder.joint_names
        self._sample: Any = None
        self._goal: Mapping[str, float] | None = None
        self._frame: Any = None
        self._k: int | None = None
        self._t: float = 0.0
        self._t0: float | None = None
        self._prev_t: float | None = None
        self._tick = 0  # a global tick counter across rounds (the recording's ``tick`` timeline)
        self._run_t0: float | None = None

    def bus(self, joint_bus: Any) -> Any:
        return _JointBusTap(joint_bus, self)

    def log(self, event_log: Any) -> Any:
        return _EventLogTap(event_log, self)

    def wrap_executor(self, executor: Any) -> Any:
        """Record every trajectory this executor runs (its ``run_round`` wraps the trajectory; retry
        and retreat reuse the wrapped one) and every event of its log; returns the executor."""
        inner = executor.run_round

        def run_round(trajectory: Any, label: str) -> Any:
            self._begin_from_label(label)
            out = inner(trajectory if isinstance(trajectory, _TrajectoryTap) else self.trajectory(trajectory), label)
            self.flush()
            return out

        executor.run_round = run_round
        if not isinstance(executor.log, _EventLogTap):
            executor.log = self.log(executor.log)
        return executor

    def trajectory(self, traj: Any) -> Any:
        return _TrajectoryTap(traj, self)

    def _begin_from_label(self, label: str) -> None:
        """'settle' -> round 0, 'round 2 retry' -> round 2: the pose the posture is drawn at."""
        if self.plan is None:
            return
        words = label.split()
        j = int(words[1]) if len(words) > 1 and words[0] == "round" and words[1].isdigit() else 0
        if 0 <= j < len(self.plan.rounds):
            r = self.plan.rounds[j]
            self.recorder.begin_round(j, r.com, r.rpy)

    def on_tick(self, k: int, t: float) -> None:
        self.flush()
        if k == 0:  # a new motion: its own deadlines, no period across the gap before it
            self._t0, self._prev_t = t, None
        if self._run_t0 is None:
            self._run_t0 = t
        self._k, self._t = k, t
        self._sample = self._goal = self._frame = None

    def event(self, t: float | None, kind: str, text: str, level: str = "INFO") -> None:
        base = self._run_t0 if self._run_t0 is not None else 0.0
        self.recorder.event(RunEvent((t if t is not None else self._t) - base, kind, text, level))

    def flush(self) -> None:
        """Queue the pending tick (called at the next tick, and by the owner after a motion)."""
        if self._k is None or self._goal is None:
            return
        names = self.names
        goal = np.array([self._goal.get(n, math.nan) for n in names])
        s, frame = self._sample, self._frame
        expected = np.asarray(s.expected_rad, dtype=float) if s is not None else None
        measured = torque = temp = None
        if frame is not None:
            js = frame.joints
            measured = np.array([js[n].position_rad for n in names])
            torque = np.array([js[n].torque_nm for n in names])
            temp = np.array([js[n].temperature_c for n in names])
        planned = None
        if s is not None and getattr(s, "expected_forces", None) is not None:
            planned = {leg: np.asarray(f, dtype=float) for leg, f in s.expected_forces.items()}
        simulated = com = rpy = None
        if self.body_state is not None and self._tick % self.forces_every == 0:
            try:
                st = self.body_state()
                simulated = {leg: np.asarray(f, dtype=float) for leg, f in st.forces.items()}
                com, rpy = np.asarray(st.com, dtype=float), np.asarray(st.rpy, dtype=float)
            except Exception as e:  # the recording must never stop the loop
                logger.debug("body state: %s", e)
        period = None if self._prev_t is None else self._t - self._prev_t
        late = None if self._t0 is None else self._t - (self._t0 + self._k * self.period_s)
        self._prev_t = self._t
        self.recorder.tick(RunTick(
            t=self._t - (self._run_t0 or 0.0), tick=self._tick, goal_rad=goal, expected_rad=expected,
            measured_rad=measured, torque_nm=torque, temperature_c=temp,
            vjm_offset_rad=None if expected is None else goal - expected, period_s=period, late_s=late,
            planned_forces=planned, simulated_forces=simulated, phase=getattr(s, "phase", None), com=com, rpy=rpy))
        self._tick += 1
        self._k = None


# -- reading back -------------------------------------------------------------------------------------

def read_recording(path: str | os.PathLike[str]) -> dict[str, list[dict[str, list[Any]]]]:
    """A recording read back with rerun's own loader: entity path (no leading '/') -> its
    non-static chunks as {column: values} (timelines and ``Archetype:component`` columns).

    Works on a file whose writer was killed (no footer: rerun warns and scans the whole file).
    """
    import warnings

    import pyarrow as pa  # installed with rerun-sdk

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chunks = rr.chunk.RrdReader(str(path)).stream().to_chunks()
    out: dict[str, list[dict[str, list[Any]]]] = {}
    for c in chunks:
        key = c.entity_path.lstrip("/")
        out.setdefault(key, [])
        if c.is_static:
            continue
        rb = c.to_record_batch()
        cols = {}
        for n in rb.schema.names:
            if n == "log_time":
                continue
            col = rb.column(n)
            if pa.types.is_duration(col.type) or pa.types.is_timestamp(col.type):
                col = col.cast(pa.int64())  # nanoseconds (datetime objects cannot hold them)
            cols[n] = col.to_pylist()
        out[key].append(cols)
    return out


def recording_rows(rec: Mapping[str, list[dict[str, list[Any]]]], entity: str, timeline: str,
                   component: str) -> list[tuple[Any, Any]]:
    """(time point, value) pairs of one component of an entity, sorted by time."""
    out: list[tuple[Any, Any]] = []
    for chunk in rec.get(entity, []):
        if timeline in chunk and component in chunk:
            out.extend(zip(chunk[timeline], chunk[component]))
    return sorted(out, key=lambda x: x[0])
