"""``silvia ctl``: the operator's client of ``silvia daemon``.

Exit codes: 0 the daemon did it; 1 the daemon refused (wrong state: the reply says why);
2 bad input or no daemon on the socket; 3 a round ended aborted (``--wait`` / ``watch``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from silvia.exit_codes import EXIT_ABORTED, EXIT_BAD_INPUT, EXIT_NEGATIVE, EXIT_OK

__all__ = ["add_command", "run"]

_BAD_INPUT_CODES = {"too_large", "bad_encoding", "empty", "bad_json", "not_an_object", "bad_id", "no_version",
                    "bad_version", "no_command", "bad_command", "unknown_command", "unknown_argument",
                    "missing_argument", "bad_argument", "bad_plan", "rejected"}
_MOTION = ("start", "next", "retry", "retreat")


def add_command(sub: Any) -> None:
    p = sub.add_parser("ctl", help="talk to a running silvia daemon",
                       description="Send one request to silvia daemon over its Unix socket and print the answer.")
    p.add_argument("action", choices=["load", "plan", "start", "next", "abort", "retry", "retreat", "status", "watch",
                                      "shutdown"])
    p.add_argument("target", nargs="?", help="load: PLAN.yaml (a path, or a name in the daemon's --plans folder); "
                   "plan: SCENARIO")
    p.add_argument("--socket", type=Path, default=None, help="daemon socket (default: $XDG_RUNTIME_DIR/silvia/daemon.sock)")
    p.add_argument("--json", action="store_true", help="print the daemon's JSON reply (watch: one event per line)")
    p.add_argument("--wait", action="store_true", help="start/next/retry/retreat: wait for the round to end")
    p.add_argument("--reason", default=None, help="abort: the reason to log")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="plan: a planner setting (s_mu, s_tau, rounds, sequence, starts, seed, ...); repeatable")
    p.add_argument("--timeout", type=float, default=None, help="watch/--wait: give up after this many seconds")
    p.set_defaults(func=run)


def _settings(pairs: list[str]) -> dict[str, Any]:
    from silvia.errors import ConfigError

    out: dict[str, Any] = {}
    for pair in pairs:
        if "=" not in pair:
            raise ConfigError(f"--set {pair!r}: expected KEY=VALUE", field="--set")
        k, v = pair.split("=", 1)
        try:
            out[k] = json.loads(v)
        except ValueError:
            out[k] = v
    return out


def _print_status(st: dict[str, Any]) -> None:
    line = f"state: {st.get('state')}"
    plan = st.get("plan")
    if plan:
        line += f"; plan {plan['path']} ({plan['sequence']}, {plan['rounds']} rounds), next round {plan['next_round']}"
        if plan.get("held_round"):
            line += f", round {plan['held_round']} aborted and holding"
        if plan.get("last"):
            last = plan["last"]
            line += f"; last: round {last['round']} {last['status']}" + (f" ({last['reason']})" if last["reason"] else "")
    print(line)
    if st.get("running"):
        pr = st.get("progress", {})
        print(f"running: {st['running']}" + "".join(f"; {k} {v}" for k, v in pr.items() if k != "round"))
    tel = st.get("telemetry") or {}
    if tel.get("hottest"):
        print(f"hottest: {tel['hottest']['joint']} {tel['hottest']['temperature_c']:.1f} °C; highest torque: "
              f"{tel['highest_torque']['joint']} {tel['highest_torque']['torque_nm']:+.2f} N·m"
              + (f"; problems: {'; '.join(tel['problems'])}" if tel.get("problems") else ""))
    hl = st.get("hold_loop") or {}
    if "late_p99_ms" in hl:
        print(f"hold loop: {hl['ticks']} ticks, late p50 {hl['late_p50_ms']:.2f} ms, p99 {hl['late_p99_ms']:.2f} ms")
    if st.get("planning"):
        print(f"planning: {st['planning']['scenario']}")
    if st.get("last_plan_result"):
        print(f"last plan: {st['last_plan_result']}")
    print(f"bus: {st.get('bus')}")


def _print_event(ev: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(ev), flush=True)
        return
    kind = ev.get("event")
    rest = {k: v for k, v in ev.items() if k not in ("v", "event")}
    if kind == "status":
        _print_status(rest)
    elif kind == "progress":  # the live line of silvia run
        hot = rest.get("peak_hottest_c")
        print(f"{rest.get('label', ''):<9} {rest.get('phase', ''):<10} {100 * (rest.get('progress') or 0):5.1f}%  "
              f"hottest {'-' if hot is None else f'{hot:.0f}°C'} {rest.get('peak_hottest_joint') or ''}  "
              f"torque {100 * (rest.get('peak_torque_use') or 0):4.0f}% {rest.get('peak_torque_joint') or ''}  "
              f"tracking {1e3 * (rest.get('peak_tracking_rad') or 0):5.1f} mrad  {rest.get('rate_hz') or 0:6.1f} Hz",
              flush=True)
    elif kind == "round_end":
        print(f"round_end: {rest.get('command')} round {rest.get('round')}: {rest.get('status')}"
              + (f" ({rest['reason']})" if rest.get("reason") else ""), flush=True)
    else:
        print(f"{kind}: " + ", ".join(f"{k} {v}" for k, v in rest.items()), flush=True)


def _wait_round_end(client: Any, as_json: bool, timeout: float | None) -> int:
    for ev in client.events(timeout):
        _print_event(ev, as_json)
        if ev.get("event") == "round_end":
            return int(EXIT_OK if ev.get("status") in ("completed", "retreated") else EXIT_ABORTED)
    return int(EXIT_OK)


def run(args: argparse.Namespace) -> int:
    from silvia.daemon.client import DaemonClient, DaemonUnreachable
    from silvia.daemon.config import load_daemon_settings
    from silvia.daemon.server import default_socket_path
    from silvia.errors import ConfigError

    sock = args.socket or default_socket_path(load_daemon_settings().socket_name)
    req: dict[str, Any] = {}
    if args.action in ("load", "plan"):
        if not args.target:
            raise ConfigError(f"ctl {args.action} needs a {'PLAN file' if args.action == 'load' else 'SCENARIO'}",
                              field="target")
        if args.action == "load":
            local = Path(args.target)
            req["plan"] = str(local.resolve()) if local.exists() else args.target
        else:
            local = Path(args.target)
            req["scenario"] = str(local.resolve()) if local.exists() else args.target
            if args.set:
                req["settings"] = _settings(args.set)
    elif args.target:
        raise ConfigError(f"ctl {args.action} takes no argument (got {args.target!r})", field="target")
    if args.action == "abort" and args.reason:
        req["reason"] = args.reason
    try:
        client = DaemonClient(sock)
    except DaemonUnreachable as e:
        print(f"silvia ctl: error: {e}", file=sys.stderr)
        return int(EXIT_BAD_INPUT)
    with client:
        if args.action == "watch":
            reply = client.request("subscribe")
            if not reply.get("ok"):
                print(f"silvia ctl: {reply['error']['message']}", file=sys.stderr)
                return int(EXIT_BAD_INPUT)
            _print_event({"event": "status", **reply["result"]["status"]}, args.json)
            try:
                for ev in client.events(args.timeout):
                    _print_event(ev, args.json)
                    if ev.get("event") == "stopped":
                        return int(EXIT_OK)
            except TimeoutError:
                return int(EXIT_OK)
            except (KeyboardInterrupt, DaemonUnreachable):
                return int(EXIT_OK)
            return int(EXIT_OK)
        if args.wait and args.action in _MOTION:
            sub = client.request("subscribe")
            if not sub.get("ok"):
                return int(EXIT_BAD_INPUT)
        reply = client.request(args.action, **req)
        if args.json:
            print(json.dumps(reply))
        if not reply.get("ok"):
            err = reply["error"]
            if not args.json:
                print(f"silvia ctl {args.action}: {err['code']}: {err['message']}", file=sys.stderr)
            return int(EXIT_BAD_INPUT if err["code"] in _BAD_INPUT_CODES else EXIT_NEGATIVE)
        if not args.json:
            res = reply["result"]
            if args.action == "status":
                _print_status(res)
            else:
                print(f"{args.action}: " + ", ".join(f"{k} {v}" for k, v in res.items()))
        if args.wait and args.action in _MOTION:
            try:
                return _wait_round_end(client, args.json, args.timeout)
            except TimeoutError:
                print("silvia ctl: timed out waiting for the round to end (it goes on)", file=sys.stderr)
                return int(EXIT_NEGATIVE)
        return int(EXIT_OK)
