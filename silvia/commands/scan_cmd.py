"""``silvia scan``: list every servo that answers on a Protocol 2.0 bus (real adapter or emulator).

Finding the servos: by default ONE broadcast ping, which every servo answers in ID order. The
dynamixel-sdk always waits its whole reply window for it (14·252 bytes of wire time + 3 ms·252 +
16 ms, about 0.8 s at 1 Mbps, 1.4 s at 57 600 bps), whatever answers. Pinging ids one by one
instead costs one SDK timeout (about 34 ms) per ABSENT id, so all of 0..252 would take ~9 s;
``--ids 1-36`` pings just those (fast when they are all there). For every servo found, one READ
of Present Input Voltage + Present Temperature and one of Hardware Error Status / Torque Enable
give the rest of the row.

Exit codes: 0 servos found, 1 none answered, 2 bad input (port cannot open, bad baud or ids).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass

from drivers.bus import PingResult, ServoBus
from drivers.dynamixel.sdk_bus import DynamixelSdkBus
from drivers.dynamixel.tables import MX106_MODEL_NUMBER, VOLTAGE_UNIT_V, Reg
from drivers.errors import CommError
from drivers.joints import hardware_error_text
from silvia.errors import ConfigError
from silvia.exit_codes import EXIT_NEGATIVE, EXIT_OK

__all__ = ["ScanRow", "add_command", "parse_ids", "run", "scan_bus"]

MODEL_NAMES = {MX106_MODEL_NUMBER: "MX-106(2.0)", 320: "MX-106 (Protocol 1.0 firmware)"}


@dataclass(frozen=True)
class ScanRow:
    id: int
    model: int
    model_name: str
    firmware: int | None
    temperature_c: float | None
    voltage_v: float | None
    hardware_error: int | None
    hardware_error_names: str | None
    torque_enabled: bool | None
    note: str = ""


def parse_ids(text: str) -> list[int]:
    """``"1-36"``, ``"1,3,5-8"`` -> sorted unique ids in 0..252 (ConfigError naming --ids otherwise)."""
    ids: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        try:
            if "-" in part:
                lo_s, hi_s = part.split("-", 1)
                lo, hi = int(lo_s), int(hi_s)
            else:
                lo = hi = int(part)
        except ValueError:
            raise ConfigError(f"expected ids like 1-36 or 1,3,5-8, got {text!r}", field="--ids") from None
        if not 0 <= lo <= hi <= 252:
            raise ConfigError(f"ids must be ranges within 0..252, got {part!r}", field="--ids")
        ids.update(range(lo, hi + 1))
    return sorted(ids)


def _row(bus: ServoBus, p: PingResult) -> ScanRow:
    name = MODEL_NAMES.get(p.model_number, "unknown model")
    try:
        vt = bus.read_raw(p.servo_id, Reg.PRESENT_INPUT_VOLTAGE.address, 3, num_retry=1)
        hw = bus.read(p.servo_id, Reg.HARDWARE_ERROR_STATUS, num_retry=1)
        torque = bus.read(p.servo_id, Reg.TORQUE_ENABLE, num_retry=1)
        fw = p.firmware_version if p.firmware_version is not None else bus.read(p.servo_id, Reg.FIRMWARE_VERSION)
    except CommError as e:
        return ScanRow(p.servo_id, p.model_number, name, p.firmware_version, None, None, None, None, None,
                       note=f"answers ping but not reads: {e}")
    return ScanRow(id=p.servo_id, model=p.model_number, model_name=name, firmware=fw,
                   temperature_c=float(vt[2]), voltage_v=round(int.from_bytes(vt[:2], "little") * VOLTAGE_UNIT_V, 1),
                   hardware_error=hw, hardware_error_names=hardware_error_text(hw), torque_enabled=bool(torque))


def scan_bus(bus: ServoBus, ids: list[int] | None = None) -> list[ScanRow]:
    """Rows for every servo found (broadcast ping when ``ids`` is None)."""
    return [_row(bus, p) for p in bus.scan(ids)]


def _print_table(rows: list[ScanRow], port: str, baud: int, method: str) -> None:
    print(f"{len(rows)} servo(s) on {port} at {baud} bps ({method}):")
    if not rows:
        return
    print(f"{'ID':>3}  {'model':<16} {'fw':>3}  {'temp':>6}  {'volt':>6}  {'torque':>6}  hardware error")
    for r in rows:
        if r.note:
            print(f"{r.id:>3}  {r.model_name:<16} {r.firmware or '?':>3}  {r.note}")
            continue
        err = "none" if not r.hardware_error else f"0x{r.hardware_error:02x} {r.hardware_error_names}"
        print(f"{r.id:>3}  {r.model_name:<16} {r.firmware:>3}  {r.temperature_c:>4.0f}°C  {r.voltage_v:>5.1f}V  "
              f"{'on' if r.torque_enabled else 'off':>6}  {err}")


def run(args: argparse.Namespace) -> int:
    ids = parse_ids(args.ids) if args.ids else None
    method = "broadcast ping" if ids is None else f"ping of {len(ids)} id(s)"
    with DynamixelSdkBus(args.port, args.baud, num_retry=0) as bus:
        rows = scan_bus(bus, ids)
    if args.json:
        json.dump({"port": args.port, "baud": args.baud, "method": method, "servos": [asdict(r) for r in rows]},
                  sys.stdout, indent=2)
        print()
    else:
        _print_table(rows, args.port, args.baud, method)
    if not rows:
        print(f"no servo answered on {args.port} at {args.baud} bps: check power, the cable and the baud rate "
              "(a factory-new MX-106 is at 57600 bps)", file=sys.stderr)
        return EXIT_NEGATIVE
    return EXIT_OK


def add_command(sub: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    p = sub.add_parser("scan", help="list every servo on a Dynamixel Protocol 2.0 bus",
                       description="List every servo that answers (ID, model, firmware, temperature, voltage, "
                                   "hardware error bits), on real hardware or on `silvia emulator`. Uses one "
                                   "broadcast ping (~0.8 s at 1 Mbps) unless --ids is given.")
    p.add_argument("--port", required=True, help="serial port, e.g. /dev/ttyUSB0 or the pty `silvia emulator` prints")
    p.add_argument("--baud", type=int, default=1_000_000, help="bus baud rate in bps (default 1000000)")
    p.add_argument("--ids", help="ping only these ids, e.g. 1-36 or 1,3,5-8 (34 ms per absent id)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=run)
