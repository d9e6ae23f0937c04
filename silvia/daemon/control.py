"""The daemon's controller: the state machine, and the one thread that owns the bus.

Client threads call :meth:`Controller.handle` (never the bus). Commands that move the robot go
through a queue to :meth:`Controller.run_control_loop`, which runs in the bus-owner thread for
the daemon's whole life: between commands it runs the hold loop (fixed rate, absolute
deadlines): re-send the held goals (``JointBus.hold()`` when the driver has it, else the same
goals through ``command``), read telemetry for ``status``, and count tick timing. ``abort`` is the
one call that crosses threads: it calls the session's ``abort``, which only sets a flag that the
executor's loop reads at its next tick.

Nothing here turns torque off: shutdown, SIGTERM and every error path end holding.
"""

from __future__ import annotations

import logging
import os
import queue
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from silvia.daemon.protocol import Request, event_message

if TYPE_CHECKING:
    from silvia.daemon.planning import PlanResult

__all__ = ["Controller", "DaemonSettings", "RoundOutcome", "RoundSession", "Refused", "TickTiming"]

logger = logging.getLogger(__name__)


class Refused(Exception):
    """A request that is valid but not now (wrong state); ``code`` is stable for clients."""

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code = code
        self.message = message


@dataclass(frozen=True)
class RoundOutcome:
    """How a round (or a retreat) ended: ``completed`` or ``aborted`` (then holding)."""

    round: int
    status: str  # "completed" | "aborted" | "retreated"
    reason: str | None = None
    summary: dict[str, Any] = field(default_factory=dict)


class RoundSession(Protocol):
    """What the daemon needs from the executor for one loaded plan.

    Called from the bus-owner thread, except :meth:`abort` (any thread; sets a flag only).
    """

    def run_round(self, index: int) -> RoundOutcome: ...

    def retry(self) -> RoundOutcome: ...

    def retreat(self) -> RoundOutcome: ...

    def abort(self, reason: str) -> None: ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class DaemonSettings:
    """From ``silvia/config/daemon.yaml`` (``silvia-daemon/1``)."""

    hold_rate_hz: float
    status_every: int  # read telemetry every N hold ticks
    start_posture_tolerance_rad: float
    plan_timeout_s: float
    plan_niceness: int
    plan_workers: int
    max_clients: int
    subscriber_queue: int
    socket_name: str
    accept_timeout_s: float
    gil_switch_interval_s: float = 0.005  # sys.setswitchinterval of the daemon (Python's default 5 ms)
    gc_freeze: bool = False  # gc.freeze() after start-up: the collector no longer rescans start-up objects
    plan_scheduler: str = "other"  # the worker's Linux scheduling policy: other | batch | idle
    plan_own_session: bool = False  # the worker in a session (so a scheduler autogroup) of its own


class TickTiming:
    """Lateness of each hold tick against its absolute deadline [s] (ring buffer)."""

    def __init__(self, size: int = 4096):
        self._late = np.zeros(size)
        self._n = 0
        self._lock = threading.Lock()

    def add(self, late_s: float) -> None:
        with self._lock:
            self._late[self._n % len(self._late)] = late_s
            self._n += 1

    def reset(self) -> None:
        with self._lock:
            self._n = 0

    def summary(self, recent: int = 250) -> dict[str, Any]:
        """Lateness percentiles over the buffer, and over the last ``recent`` ticks (``recent_*``)."""
        with self._lock:
            m = min(self._n, len(self._late))
            idx = (np.arange(self._n - m, self._n) % len(self._late)) if m else np.zeros(0, dtype=int)
            x = self._late[idx].copy()  # in time order
            n = self._n
        if not len(x):
            return {"ticks": n}
        r = x[-recent:]
        return {"ticks": n, "late_p50_ms": float(np.percentile(x, 50) * 1e3),
                "late_p99_ms": float(np.percentile(x, 99) * 1e3), "late_max_ms": float(x.max() * 1e3),
                "recent_ticks": int(len(r)), "recent_p50_ms": float(np.percentile(r, 50) * 1e3),
                "recent_p99_ms": float(np.percentile(r, 99) * 1e3), "recent_max_ms": float(r.max() * 1e3)}

    def samples(self) -> np.ndarray:
        with self._lock:
            return self._late[: min(self._n, len(self._late))].copy()


@dataclass
class _Loaded:
    plan: Any  # silvia.plan.Plan
    path: str
    next_round: int = 1  # the round ``start``/``next`` runs
    started: bool = False
    held_round: int | None = None  # aborted round, robot holding mid-round
    last: RoundOutcome | None = None


class Controller:
    """State machine + bus-owner loop. ``joints`` is a brought-up, torque-on JointBus.

    ``session_factory(plan, joints) -> RoundSession`` builds the executor for a loaded plan.
    ``check_plan(path) -> Plan`` loads a plan with every check (raises SilviaError with reasons).
    ``planner(scenario, settings, out_dir) -> Path`` solves in a worker process.
    """

    def __init__(self, joints: Any, settings: DaemonSettings, *,
                 check_plan: Callable[[str], Any],
                 session_factory: Callable[[Any, Any], RoundSession] | None,
                 planner: Callable[[str, dict[str, Any]], "PlanResult"] | None = None,
                 plans_dir: Path | None = None, publish: Callable[[dict[str, Any]], None] | None = None,
                 describe_bus: str = "", clock: Callable[[], float] = time.monotonic,
                 placer: Callable[[Any], Any] | None = None,
                 status_extra: Callable[[], dict[str, Any]] | None = None):
        self.joints = joints
        self._status_extra = status_extra
        self.bus_handle: Any = None
        # lockstep emulation: ``advance(t)`` moves simulated time to t (each hold tick one period)
        self.advance: Callable[[float], None] | None = None
        self._placer = placer
        self.settings = settings
        self._check_plan = check_plan
        self._session_factory = session_factory
        self._planner = planner
        self.plans_dir = plans_dir
        self._publish = publish or (lambda e: None)
        self.describe_bus = describe_bus
        self._clock = clock
        self._lock = threading.RLock()
        self._work: queue.Queue[tuple[str, Any]] = queue.Queue()
        self._loaded: _Loaded | None = None
        self._session: RoundSession | None = None
        self._running: str | None = None  # "round 2", "retry of round 2", "retreat of round 2"
        self._abort_pending: str | None = None  # an abort that came before the session existed
        self._progress: dict[str, Any] = {}
        self._planning: dict[str, Any] | None = None
        self._last_plan_result: dict[str, Any] | None = None
        self._telemetry: dict[str, Any] = {}
        self._stop = threading.Event()
        self._owner: int | None = None
        self.timing = TickTiming()
        self.timing_planning = TickTiming()  # the hold ticks while the last plan request was being worked on
        self.started_at = time.time()

    # -- events ---------------------------------------------------------------------------------
    def publish(self, kind: str, **fields: Any) -> None:
        try:
            self._publish(event_message(kind, **fields))
        except Exception:  # a subscriber problem never reaches the loop
            logger.exception("publishing %s failed", kind)

    def on_executor_event(self, event: dict[str, Any]) -> None:
        """Feed from the executor's event stream (called in the owner thread, must be cheap)."""
        kind = str(event.get("event", "executor"))
        with self._lock:
            if kind in ("phase", "progress", "tick"):
                self._progress.update({k: v for k, v in event.items() if k != "event"})
        if kind != "tick":
            self.publish(kind, **{k: v for k, v in event.items() if k != "event"})

    # -- status ---------------------------------------------------------------------------------
    def state_name(self) -> str:
        with self._lock:
            if self._running:
                return "running"
            if self._loaded is None:
                return "no_plan"
            if self._loaded.held_round is not None:
                return "holding_aborted"
            if self._loaded.next_round > len(self._loaded.plan.rounds) - 1:
                return "done"
            return "ready"

    def status(self) -> dict[str, Any]:
        with self._lock:
            ld = self._loaded
            out: dict[str, Any] = {
                "state": self.state_name(), "pid": os.getpid(), "bus": self.describe_bus,
                "uptime_s": time.time() - self.started_at, "running": self._running,
                "hold_loop": self.timing.summary(), "hold_loop_planning": self.timing_planning.summary(),
                "telemetry": dict(self._telemetry),
                "planning": dict(self._planning) if self._planning else None,
                "last_plan_result": self._last_plan_result,
            }
            if ld is not None:
                out["plan"] = {"path": ld.path, "sequence": ld.plan.sequence, "rounds": len(ld.plan.rounds) - 1,
                               "next_round": ld.next_round, "started": ld.started, "held_round": ld.held_round,
                               "last": None if ld.last is None else {
                                   "round": ld.last.round, "status": ld.last.status, "reason": ld.last.reason}}
            if self._running:
                out["progress"] = dict(self._progress)
        if self._status_extra is not None:
            try:
                out.update(self._status_extra())
            except Exception as e:
                out["status_extra_error"] = str(e)
        return out

    # -- requests (client threads) --------------------------------------------------------------
    def handle(self, req: Request) -> dict[str, Any]:
        """Act on a parsed request; return the result or raise :class:`Refused`."""
        cmd = req.cmd
        if cmd == "status":
            return self.status()
        if cmd == "abort":
            return self._abort(req.args.get("reason") or "operator abort through the daemon")
        if cmd == "shutdown":
            self.request_shutdown("shutdown request")
            return {"shutting_down": True}
        if cmd == "load":
            return self._load(req.args["plan"])
        if cmd == "plan":
            return self._plan(req.args["scenario"], req.args.get("settings", {}))
        if cmd in ("start", "next", "retry", "retreat"):
            return self._motion(cmd)
        raise Refused("unsupported", f"{cmd} is not handled here")

    def _resolve(self, name: str) -> Path:
        p = Path(name)
        if not p.is_absolute():
            if self.plans_dir is None:
                raise Refused("bad_plan", f"plan {name!r} is a relative path and the daemon has no --plans folder; "
                                          "give an absolute path (silvia ctl does this for local files)")
            p = self.plans_dir / p
        return p

    def _load(self, name: str) -> dict[str, Any]:
        path = self._resolve(name)
        with self._lock:
            self._refuse_if_busy("load")
        plan = self._check_plan(str(path))  # raises with every reason; changes nothing
        if self.joints is None and self._placer is not None:
            self._place(plan)
        with self._lock:
            self._refuse_if_busy("load")
            old_session = self._session
            self._loaded = _Loaded(plan, str(path))
            self._session = None
        if old_session is not None:
            self._work.put(("close_session", old_session))
        self.publish("loaded", plan=str(path), sequence=plan.sequence, rounds=len(plan.rounds) - 1)
        return {"plan": str(path), "sequence": plan.sequence, "rounds": len(plan.rounds) - 1}

    def _place(self, plan: Any) -> None:
        """Emulation without a robot yet: put the emulated robot down in this plan's initial stance
        (in the owner thread, which then owns its bus)."""
        fut: Future[None] = Future()
        self._work.put(("place", (plan, fut)))
        try:
            fut.result(timeout=max(self.settings.accept_timeout_s, 60.0))
        except Exception as e:
            raise Refused("failed", f"could not place the emulated robot in the plan's initial stance: {e}") from None

    def _refuse_if_busy(self, what: str) -> None:
        if self._running:
            raise Refused("busy", f"cannot {what} while {self._running} is executing; abort it first")
        if self._loaded is not None and self._loaded.held_round is not None:
            raise Refused("holding", f"cannot {what}: round {self._loaded.held_round} was aborted and the robot is "
                                     "holding mid-round; retry or retreat it first")

    def _plan(self, scenario: str, settings: dict[str, Any]) -> dict[str, Any]:
        if self._planner is None:
            raise Refused("unavailable", "this daemon was started without a planner")
        with self._lock:
            if self._planning is not None:
                raise Refused("busy", f"already planning {self._planning['scenario']}; wait for it (ctl status)")
            self._planning = {"scenario": scenario, "settings": settings, "since": time.time()}
            self.timing_planning.reset()
        threading.Thread(target=self._plan_job, args=(scenario, settings), name="silvia-plan-wait",
                         daemon=True).start()
        self.publish("planning", scenario=scenario, settings=settings)
        return {"planning": scenario, "settings": settings}

    def _plan_job(self, scenario: str, settings: dict[str, Any]) -> None:
        """Waits for the worker process. The solve AND every check run there; this thread only
        unpickles the checked plan (about 1 ms), and only when it can be loaded now."""
        result: dict[str, Any]
        try:
            assert self._planner is not None
            res = self._planner(scenario, settings)
            report = {k: v for k, v in res.report.items() if k in ("solve_s", "checks")}
            if not res.ok:
                result = {"ok": False, "reason": res.report.get("reason") or "the worker gave no reason", **report}
                if res.path is not None:
                    result["plan"] = str(res.path)
            else:
                plan = prep = None
                if self._can_load_planned():  # else: written to the plans folder for a later load
                    plan, prep = res.load()
                with self._lock:
                    can_load = plan is not None and self._can_load_planned()
                    if can_load:
                        adopt = getattr(self._check_plan, "adopt", None)
                        if adopt is not None:
                            adopt(plan, prep)
                        old = self._session
                        self._loaded, self._session = _Loaded(plan, str(res.path)), None
                        if old is not None:
                            self._work.put(("close_session", old))
                result = {"ok": True, "plan": str(res.path), "sequence": res.report.get("sequence"),
                          "loaded": can_load, **report}
        except Exception as e:
            result = {"ok": False, "reason": str(e)}
        with self._lock:
            self._planning = None
            self._last_plan_result = {"scenario": scenario, **result}
        self.publish("planned", scenario=scenario, **result)

    def _can_load_planned(self) -> bool:
        """A fresh plan replaces the loaded one only when nothing of it has moved (or it is done)."""
        with self._lock:
            return not self._running and (self._loaded is None or not self._loaded.started
                                          or self.state_name() == "done")

    def _motion(self, cmd: str) -> dict[str, Any]:
        with self._lock:
            ld = self._loaded
            if ld is None:
                raise Refused("no_plan", f"cannot {cmd}: no plan loaded (ctl load PLAN or ctl plan SCENARIO)")
            if self._running:
                raise Refused("busy", f"cannot {cmd}: {self._running} is executing (one at a time)")
            if self._session_factory is None:
                raise Refused("unavailable", "this daemon has no executor")
            if self.joints is None:
                raise Refused("no_robot", "no robot on the bus yet (emulation: load a plan to place it)")
            last = len(ld.plan.rounds) - 1
            if cmd == "start":
                if ld.started:
                    raise Refused("already_started", f"the plan was already started (next round {ld.next_round}); "
                                                     "use next, or load a plan again to start over")
                if ld.held_round is not None:
                    raise Refused("holding", f"round {ld.held_round} is aborted and holding; retry or retreat")
                index = 1
            elif cmd == "next":
                if not ld.started:
                    raise Refused("not_started", "the plan is not started; use start for round 1")
                if ld.held_round is not None:
                    raise Refused("holding", f"round {ld.held_round} is aborted and holding; retry or retreat first")
                if ld.next_round > last:
                    raise Refused("done", f"all {last} rounds are done: the transition is complete")
                index = ld.next_round
            else:
                if ld.held_round is None:
                    raise Refused("nothing_to_" + cmd, f"{cmd} needs an aborted round; none is held")
                index = ld.held_round
            label = {"start": f"round {index}", "next": f"round {index}", "retry": f"retry of round {index}",
                     "retreat": f"retreat of round {index}"}[cmd]
            self._running = label
            self._progress = {"round": index}
            if cmd == "start":
                ld.started = True
        fut: Future[None] = Future()
        self._work.put(("motion", (cmd, index, fut)))
        try:
            fut.result(timeout=self.settings.accept_timeout_s)
        except Refused:
            raise
        except FutureTimeout:
            return {"accepted": cmd, "round": index, "running": label,
                    "note": "the control loop has not confirmed yet; see status"}
        except Exception as e:
            raise Refused("failed", f"{cmd} failed before anything moved: {e}") from None
        self.publish("accepted", command=cmd, round=index)
        return {"accepted": cmd, "round": index, "running": label}

    def _abort(self, reason: str) -> dict[str, Any]:
        with self._lock:
            session, running = self._session, self._running
        if running is None:
            return {"aborted": False, "state": self.state_name(), "note": "nothing was moving; the robot holds"}
        with self._lock:
            if self._session is None:  # accepted, executor still being built: it will not start
                self._abort_pending = reason
                return {"aborted": True, "running": running, "reason": reason, "note": "before it started"}
            session = self._session
        session.abort(reason)
        return {"aborted": True, "running": running, "reason": reason}

    def request_shutdown(self, why: str) -> None:
        """Abort a running round (it ends holding), then stop the loop; torque stays on."""
        logger.warning("shutdown: %s", why)
        with self._lock:
            session, running = self._session, self._running
            if running and session is None:
                self._abort_pending = f"daemon {why}"
        if running and session is not None:
            session.abort(f"daemon {why}")
        stop_planner = getattr(self._planner, "stop", None)
        if stop_planner is not None:
            stop_planner()
        self._stop.set()
        self._work.put(("wake", None))

    # -- the bus-owner loop ---------------------------------------------------------------------
    def run_control_loop(self) -> None:
        """Run until shutdown, in the thread that owns the bus (it must be the thread that built it)."""
        self._owner = threading.get_ident()
        period = 1.0 / self.settings.hold_rate_hz
        next_t = self._clock()
        k = 0
        self.publish("ready", **self.status())
        while not self._stop.is_set():
            try:
                what, arg = self._work.get(timeout=max(0.0, next_t - self._clock()))
            except queue.Empty:
                now = self._clock()
                late = max(0.0, now - next_t)
                self.timing.add(late)
                if self._planning is not None:
                    self.timing_planning.add(late)
                self._hold_tick(k)
                k += 1
                next_t += period
                if next_t < self._clock():  # a long stall (a round ran): resynchronise, do not burst
                    next_t = self._clock() + period
                continue
            if what == "motion":
                self._run_motion(*arg)
                next_t = self._clock() + period
                self.timing.reset()
            elif what == "close_session":
                self._close(arg)
            elif what == "place":
                plan, fut = arg
                try:
                    if self.joints is None:
                        assert self._placer is not None
                        handle = self._placer(plan)
                        self.bus_handle, self.joints = handle, handle.joints
                        self.describe_bus = handle.describe
                        if getattr(handle.clock, "realtime", True) is False:
                            self.advance = handle.clock.wait_until
                    fut.set_result(None)
                except Exception as e:
                    logger.exception("placing the emulated robot")
                    fut.set_exception(e)
        # leaving: one last hold so the servos keep the final goals; torque is never touched
        self._hold_tick(0, telemetry=False)
        with self._lock:
            session, self._session = self._session, None
        if session is not None:
            self._close(session)
        self.publish("stopped", note="servos left holding their goals (torque on)")

    def _hold_tick(self, k: int, telemetry: bool | None = None) -> None:
        if self.joints is None:
            return
        try:
            if self.advance is not None:  # lockstep: the emulated robot lives one hold period on
                clock = self.bus_handle.clock
                clock.wait_until(clock.now() + 1.0 / self.settings.hold_rate_hz)
            hold = getattr(self.joints, "hold", None)
            if hold is not None:
                hold()
            else:
                goals = self.joints.goals_rad()
                if goals:
                    self.joints.command(goals)
            if telemetry or (telemetry is None and k % self.settings.status_every == 0):
                self._read_status_telemetry()
        except Exception as e:  # keep holding; report it
            with self._lock:
                self._telemetry["error"] = str(e)
            logger.warning("hold tick: %s", e)

    def _read_status_telemetry(self) -> None:
        frame = self.joints.read_telemetry()
        js = list(frame.joints.values())
        hottest = max(js, key=lambda j: j.temperature_c)
        torque = max(js, key=lambda j: abs(j.torque_nm))
        with self._lock:
            self._telemetry = {
                "positions_rad": {j.name: j.position_rad for j in js},
                "hottest": {"joint": hottest.name, "temperature_c": hottest.temperature_c},
                "highest_torque": {"joint": torque.name, "torque_nm": torque.torque_nm},
                "problems": frame.problems(), "stamp_s": frame.stamp_s,
            }

    def _run_motion(self, cmd: str, index: int, fut: "Future[None]") -> None:
        with self._lock:
            ld = self._loaded
        assert ld is not None
        try:  # checks before anything moves: a failure here is the client's error reply
            if cmd == "start":
                self._check_start_posture(ld.plan)
            if self._session is None:
                assert self._session_factory is not None
                session = self._session_factory(ld.plan, self.joints)
                with self._lock:
                    self._session = session
        except Exception as e:
            with self._lock:
                self._running = None
                self._progress = {}
                if cmd == "start":
                    ld.started = False
            fut.set_exception(e)
            return
        with self._lock:
            pending, self._abort_pending = self._abort_pending, None
            if pending is None:  # from here on an abort reaches this motion (never an older one's)
                clear = getattr(self._session, "clear_abort", None)
                if clear is not None:
                    clear()
        if pending is not None:  # aborted while the executor was being built: nothing moves
            with self._lock:
                self._running = None
                self._progress = {}
                if cmd == "start":
                    ld.started = False
            fut.set_exception(Refused("aborted", f"{cmd} aborted before anything moved: {pending}"))
            return
        fut.set_result(None)
        session = self._session
        assert session is not None
        try:
            if cmd in ("start", "next"):
                result = session.run_round(index)
            elif cmd == "retry":
                result = session.retry()
            else:
                result = session.retreat()
        except Exception as e:  # the executor holds on its own errors; say what happened
            logger.exception("%s of round %d failed", cmd, index)
            result = RoundOutcome(index, "aborted", f"{type(e).__name__}: {e}")
        with self._lock:
            ld.last = result
            if result.status == "completed":
                ld.held_round = None
                ld.next_round = index + 1
            elif result.status == "retreated":
                ld.held_round = None
                ld.next_round = index
            else:
                ld.held_round = index
            self._running = None
            self._progress = {}
        self._read_status_telemetry_safely()
        self.publish("round_end", command=cmd, round=result.round, status=result.status, reason=result.reason,
                     summary=result.summary)

    def _read_status_telemetry_safely(self) -> None:
        try:
            self._read_status_telemetry()
        except Exception as e:
            logger.warning("telemetry after motion: %s", e)

    def _check_start_posture(self, plan: Any) -> None:
        """Round 1 starts from round 0's stance: the measured joints must be there."""
        frame = self.joints.read_telemetry()
        r0 = plan.rounds[0]
        q0 = {j.name: float(q) for leg in plan.robot.legs for j, q in zip(leg.joints, r0.legs[leg.name].q)}
        tol = self.settings.start_posture_tolerance_rad
        off = {n: frame.joints[n].position_rad - q for n, q in q0.items() if n in frame.joints
               and abs(frame.joints[n].position_rad - q) > tol}
        if off:
            worst = max(off, key=lambda n: abs(off[n]))
            raise Refused("not_at_start", f"the robot is not at the plan's initial stance: {len(off)} joints off by "
                                          f"more than {tol} rad (worst {worst}: {off[worst]:+.3f} rad)")

    def _close(self, session: RoundSession) -> None:
        try:
            session.close()
        except Exception:
            logger.exception("closing the executor session")
