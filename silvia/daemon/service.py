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

import logging
import signal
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


@dataclass
class _Bus:
    joints: Any
    bus: Any
    describe: str
    extra: Any = None  # the emulated robot, when emulating

    def close(self) -> None:
        # closing the port never turns torque off (drivers' rule); an in-process emulator stops with us
        try:
            self.bus.close()
        finally:
            if self.extra is not None and hasattr(self.extra, "stop"):
                self.extra.stop()


def _open_bus(opts: DaemonOptions, robot: Any, servo_map: Any) -> _Bus:
    from drivers.joints import JointBus

    extra = None
    if opts.emulate:
        extra = _emulated_robot(opts, robot)
        from drivers.dynamixel.sdk_bus import EmulatedDynamixelBus

        emulator = getattr(extra, "emulator", extra)
        bus = EmulatedDynamixelBus(robot.source, emulator=emulator).open()
        describe = f"emulated robot ({bus.describe_port()})"
    else:
        from drivers.dynamixel.sdk_bus import DynamixelSdkBus

        bus = DynamixelSdkBus(str(opts.port), servo_map.bus.baud_rate).open()
        describe = f"{opts.port} at {servo_map.bus.baud_rate} bit/s"
    try:
        joints = JointBus(bus, servo_map)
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
    return _Bus(joints, bus, describe, extra)


def _emulated_robot(opts: DaemonOptions, robot: Any) -> Any:
    """The sim helper's emulator + robot body when available, else the servo-only emulator."""
    try:
        from silvia.sim import emulated_robot  # the body behind the emulator (sim helper)
    except ImportError:
        emulated_robot = None
    if emulated_robot is not None and opts.emulate_plan is not None:
        from silvia.plan import load_plan

        er = emulated_robot(load_plan(opts.emulate_plan))
        if hasattr(er, "start"):
            er.start()
        return er
    from drivers.emulator import emulator_for_robot

    emu = emulator_for_robot(robot.source)
    emu.start()
    return emu


def _session_factory(opts: DaemonOptions, bus: _Bus, controller_ref: list[Controller]) -> Callable[[Any, Any], RoundSession] | None:
    try:
        from silvia.daemon.executor_session import make_session_factory
    except ImportError as e:
        logger.warning("no executor available (%s): start/next/retry/retreat will be refused", e)
        return None
    return make_session_factory(opts, bus, controller_ref)


def run_daemon(opts: DaemonOptions) -> int:
    from drivers.servo_map import load_servo_map
    from silvia.robot import load_robot

    settings = load_daemon_settings(opts.config)
    robot = load_robot(opts.robot)
    servo_map = load_servo_map(robot.source)
    sock_path = opts.socket or default_socket_path(settings.socket_name)
    prepare_socket_path(sock_path)
    if opts.plans is not None and not opts.plans.is_dir():
        from silvia.errors import ConfigError

        raise ConfigError(f"plans folder {opts.plans} does not exist; create it or pick another", field="--plans")
    bus = _open_bus(opts, robot, servo_map)
    controller_ref: list[Controller] = []
    server: DaemonServer | None = None
    try:
        plans_out = opts.plans or sock_path.parent
        controller = Controller(
            bus.joints, settings, check_plan=PlanChecker(robot, servo_map),
            session_factory=_session_factory(opts, bus, controller_ref),
            planner=WorkerPlanner(plans_out, timeout_s=settings.plan_timeout_s, niceness=settings.plan_niceness),
            plans_dir=opts.plans, describe_bus=bus.describe)
        controller_ref.append(controller)
        server = DaemonServer(sock_path, controller.handle, max_clients=settings.max_clients,
                              subscriber_queue=settings.subscriber_queue)
        controller._publish = server.broadcast
        server.start()

        def on_signal(signum: int, frame: FrameType | None) -> None:
            controller.request_shutdown(signal.Signals(signum).name)

        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, on_signal)
            signal.signal(signal.SIGINT, on_signal)
        print(f"socket: {sock_path}", flush=True)
        print(f"bus: {bus.describe}; holding {len(servo_map.joints)} joints (torque on)", flush=True)
        controller.run_control_loop()
    finally:
        if server is not None:
            server.stop()
        bus.close()
    print("stopped; the servos hold their last goals (torque on)", flush=True)
    return 0
