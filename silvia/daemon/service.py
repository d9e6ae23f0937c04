"""``silvia daemon``: wire the bus, the executor, the planner worker and the socket together.

Start-up order (nothing touches the bus before the socket path is known to be free, so a second
daemon cannot disturb a running one):

1. settings, robot and servo map; the socket path (refuse a live daemon on it);
2. open the bus and ADOPT the robot: ``JointBus.bring_up`` keeps the goal of every servo that is
   already holding torque and sets goal := present position on servos without torque; then
   ``enable_torque`` switches on the rest without a jump. A robot held by a killed daemon keeps
   its posture;
3. listen on the socket (0600), then run the control loop in THIS thread until shutdown.

SIGTERM / SIGINT: abort a running round (it ends holding), then leave. Nothing disables torque.
"""

from __future__ import annotations

import gc
import logging
import signal
import sys
import threading
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any, Callable

from silvia.daemon.checks import PlanChecker
from silvia.daemon.config import load_daemon_settings
from silvia.daemon.control import Controller, RoundSession
from silvia.daemon.planning import WorkerPlanner
from silvia.daemon.server import DaemonServer, default_socket_path, prepare_socket_path

__all__ = ["DaemonOptions", "run_daemon"]

logger = logging.getLogger(__name__)


@dataclass
class DaemonOptions:
    port: str | None
    emulate: bool
    socket: Path | None
    plans: Path | None
    robot: str = "silvia"
    config: Path | None = None
    record_dir: Path | None = None
    executor_config: Path | None = None
    emulate_plan: Path | None = None  # emulated robot placed in this plan's initial stance
    lockstep: bool = False  # emulation in simulated time (tests: independent of the host's load)


@dataclass
class _Bus:
    joints: Any
    bus: Any
    describe: str
    extra: Any = None  # the emulated robot, when emulating
    clock: Any = None  # the executor's loop clock (RealtimeClock, or LockstepClock on the emulator)

    def close(self) -> None:
        # closing the port never turns torque off (drivers' rule); an in-process emulator stops with us
        try:
            self.bus.close()
        finally:
            if self.extra is not None and hasattr(self.extra, "stop"):
                self.extra.stop()


def _open_bus(opts: DaemonOptions, robot: Any, servo_map: Any, plan: Any = None) -> _Bus:
    from drivers.joints import JointBus
    from silvia.execution.clock import LockstepClock, RealtimeClock

    extra = None
    clock: Any = RealtimeClock()
    if opts.emulate:
        extra = _emulated_robot(plan, robot, realtime=not opts.lockstep)
        if opts.lockstep:
            clock = LockstepClock(extra.advance)  # EmulatedRobot / BusEmulator: servos (and body)
        from drivers.dynamixel.sdk_bus import DynamixelSdkBus

        bus = DynamixelSdkBus(extra.port, servo_map.bus.baud_rate, num_retry=servo_map.monitor.num_retry).open()
        describe = (f"emulated robot with body on {extra.port}" if hasattr(extra, "body")
                    else f"emulated servos (no body) on {extra.port}")
    else:
        from drivers.dynamixel.sdk_bus import DynamixelSdkBus

        bus = DynamixelSdkBus(str(opts.port), servo_map.bus.baud_rate, num_retry=servo_map.monitor.num_retry).open()
        describe = f"{opts.port} at {servo_map.bus.baud_rate} bit/s"
    try:
        joints = JointBus(bus, servo_map, clock=clock.now)
        report = joints.bring_up()
        joints.enable_torque()
        held = sum(1 for s in report.servos if s.torque_was_on)
        logger.warning("adopted the robot: %d of %d servos were already holding (their goals kept), the rest "
                       "had goal := present position; torque now on everywhere", held, len(report.servos))
    except BaseException:
        bus.close()
        if extra is not None and hasattr(extra, "stop"):
            extra.stop()
        raise
    return _Bus(joints, bus, describe + (" (lockstep: simulated time)" if opts.lockstep else ""), extra, clock)


def _emulated_robot(plan: Any, robot: Any, realtime: bool = True) -> Any:
    """The emulated servos with the simulated robot body (silvia.sim) standing in the plan's
    initial stance, realtime; without a plan, the servos alone (nothing to stand on)."""
    if plan is not None:
        from silvia.sim import emulated_robot_for_plan

        er = emulated_robot_for_plan(plan, realtime=realtime)
    else:
        from drivers.emulator import emulator_for_robot

        er = emulator_for_robot(robot.source, realtime=realtime)
    er.start()
    return er


def _session_factory(opts: DaemonOptions, get_bus: Callable[[], Any],
                     controller_ref: list[Controller]) -> Callable[[Any, Any], RoundSession] | None:
    try:
        from silvia.daemon.executor_session import make_session_factory

        return make_session_factory(opts, get_bus, controller_ref)
    except ImportError as e:
        logger.warning("no executor available (%s): start/next/retry/retreat will be refused", e)
        return None


def _body_status(handle: _Bus | None) -> dict[str, Any]:
    """With the emulated robot: the simulated body's state (contact forces, fall) for status."""
    body = getattr(getattr(handle, "extra", None), "body", None) if handle is not None else None
    if body is None:
        return {}
    st = body.state()
    return {"emulated_body": {"fall": str(body.fall) if body.fall is not None else None,
                              "com": st.com.tolist(), "rpy": st.rpy.tolist(),
                              "forces": {leg: f.tolist() for leg, f in st.forces.items()},
                              "toes": {leg: t.tolist() for leg, t in st.toes.items()}, "modes": dict(st.modes)}}


def run_daemon(opts: DaemonOptions) -> int:
    from drivers.servo_map import load_servo_map
    from silvia.robot import load_robot

    settings = load_daemon_settings(opts.config)
    # the bus-owner thread gets the interpreter back this soon from any other thread of ours
    # (the in-process emulator's body, the socket threads); Python's default is 5 ms
    sys.setswitchinterval(settings.gil_switch_interval_s)
    robot = load_robot(opts.robot)
    servo_map = load_servo_map(robot.source)
    sock_path = opts.socket or default_socket_path(settings.socket_name)
    prepare_socket_path(sock_path)
    if opts.plans is not None and not opts.plans.is_dir():
        from silvia.errors import ConfigError

        raise ConfigError(f"plans folder {opts.plans} does not exist; create it or pick another", field="--plans")
    placer = None
    if opts.emulate and opts.emulate_plan is None:
        bus = None  # placed at the first load, in that plan's initial stance

        def placer(plan: Any) -> _Bus:
            return _open_bus(opts, robot, servo_map, plan)
    else:
        first = None
        if opts.emulate_plan is not None:
            from silvia.plan import load_plan

            first = load_plan(opts.emulate_plan)
        bus = _open_bus(opts, robot, servo_map, first)
    controller_ref: list[Controller] = []
    server: DaemonServer | None = None
    try:
        plans_out = opts.plans or sock_path.parent
        controller = Controller(
            bus.joints if bus else None, settings,
            check_plan=PlanChecker(robot, servo_map, opts.robot, opts.executor_config),
            session_factory=_session_factory(opts, lambda: controller_ref[0].bus_handle, controller_ref),
            planner=WorkerPlanner(plans_out, timeout_s=settings.plan_timeout_s, niceness=settings.plan_niceness,
                                  workers=settings.plan_workers, robot=opts.robot,
                                  executor_config=opts.executor_config, scheduler=settings.plan_scheduler,
                                  own_session=settings.plan_own_session),
            plans_dir=opts.plans, describe_bus=bus.describe if bus else "emulated robot not placed yet (load a plan)",
            placer=placer, status_extra=lambda: _body_status(controller_ref[0].bus_handle if controller_ref else None))
        controller.bus_handle = bus
        if bus is not None and opts.lockstep:
            controller.advance = bus.clock.wait_until
        controller_ref.append(controller)
        server = DaemonServer(sock_path, controller.handle, max_clients=settings.max_clients,
                              subscriber_queue=settings.subscriber_queue)
        controller._publish = server.broadcast

        def on_signal(signum: int, frame: FrameType | None) -> None:
            controller.request_shutdown(signal.Signals(signum).name)

        # before the socket exists: a client that sees the socket may send SIGTERM at once (the
        # default action would kill the daemon without its abort-and-hold)
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, on_signal)
            signal.signal(signal.SIGINT, on_signal)
        server.start()
        print(f"socket: {sock_path}", flush=True)
        print(f"bus: {controller.describe_bus}" + (f"; holding {len(servo_map.joints)} joints (torque on)" if bus else ""),
              flush=True)
        if settings.gc_freeze:
            # everything made at start-up (modules, robot, bus, emulator) is long-lived: keep the
            # collector from rescanning it (fewer, shorter pauses of the loop's thread)
            gc.collect()
            gc.freeze()
        controller.run_control_loop()
    finally:
        if server is not None:
            server.stop()
        handle = controller_ref[0].bus_handle if controller_ref else bus
        if handle is not None:
            handle.close()
    print("stopped; the servos hold their last goals (torque on)", flush=True)
    return 0
