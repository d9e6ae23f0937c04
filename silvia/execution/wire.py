"""The bus's wire limit: how fast the goals can be streamed for a servo count and a baud rate.

Protocol 2.0 packet sizes (e-Manual, "Protocol 2.0"; bytes, before byte stuffing):

* instruction packet: header FF FF FD 00 (4) + ID (1) + LENGTH (2) + INSTRUCTION (1) + params + CRC (2)
* SYNC WRITE params: start address (2) + data length (2) + per servo (ID (1) + data)
  -> ``14 + n (1 + data)``; 36 servos of Goal Position (4 bytes): 194 bytes
* SYNC READ params: start address (2) + data length (2) + one ID per servo -> ``14 + n``
* each servo's status packet: header (4) + ID (1) + LENGTH (2) + 0x55 (1) + ERROR (1) + data + CRC (2)
  -> ``11 + data``, sent after the servo's Return Delay Time

At 10 bits per byte (8N1) a tick that streams the goals and reads the telemetry block holds the
wire for ``(sync_write + sync_read request + n status packets) * 10 / baud + n * RDT``. That tick
must fit in ``wire_budget_fraction`` of the period (the rest is the host's share: USB latency,
Python); the limit does not average over ticks without telemetry, because a telemetry tick that
does not fit overruns its deadline every time.
"""

from __future__ import annotations

from dataclasses import dataclass

from silvia.errors import ConfigError

__all__ = ["WireBudget", "check_rate", "wire_budget"]

_HEADER_ID_LEN_INST_CRC = 10
_SYNC_PARAMS = 4                        # start address + data length
_STATUS_OVERHEAD = 11
BITS_PER_BYTE = 10


@dataclass(frozen=True)
class WireBudget:
    """Wire time of one streaming tick, and the highest rate it allows."""

    servos: int
    baud: int
    return_delay_time_us: float
    goal_bytes: int
    telemetry_bytes: int
    sync_write_bytes: int
    sync_read_bytes: int          # request + every status packet
    write_s: float                # wire time of the sync write alone
    telemetry_tick_s: float       # sync write + sync read (+ Return Delay Times)
    budget_fraction: float

    @property
    def max_rate_hz(self) -> float:
        """Highest rate at which a telemetry tick fits in budget_fraction of the period."""
        return self.budget_fraction / self.telemetry_tick_s


def wire_budget(servos: int, baud: int, return_delay_time_us: float, *, goal_bytes: int = 4,
                telemetry_bytes: int, budget_fraction: float) -> WireBudget:
    """Bytes and wire time of a tick streaming ``servos`` goals and reading their telemetry."""
    if servos < 1 or baud <= 0:
        raise ValueError(f"need servos >= 1 and baud > 0, got {servos} servos at {baud} bit/s")
    sw = _HEADER_ID_LEN_INST_CRC + _SYNC_PARAMS + servos * (1 + goal_bytes)
    sr = _HEADER_ID_LEN_INST_CRC + _SYNC_PARAMS + servos + servos * (_STATUS_OVERHEAD + telemetry_bytes)
    byte_s = BITS_PER_BYTE / baud
    write_s = sw * byte_s
    tick = (sw + sr) * byte_s + servos * return_delay_time_us * 1e-6
    return WireBudget(servos=servos, baud=baud, return_delay_time_us=return_delay_time_us, goal_bytes=goal_bytes,
                      telemetry_bytes=telemetry_bytes, sync_write_bytes=sw, sync_read_bytes=sr, write_s=write_s,
                      telemetry_tick_s=tick, budget_fraction=budget_fraction)


def check_rate(rate_hz: float, budget: WireBudget, *, what: str = "--rate") -> None:
    """Refuse a rate the wire cannot carry, saying the limit and how to raise it."""
    if rate_hz <= budget.max_rate_hz:
        return
    b = budget
    raise ConfigError(
        f"{rate_hz:g} Hz is above the bus's wire limit of {b.max_rate_hz:.1f} Hz for {b.servos} servos at "
        f"{b.baud} bit/s: a tick sends a {b.sync_write_bytes}-byte sync write and a {b.sync_read_bytes}-byte "
        f"telemetry sync read ({b.telemetry_tick_s * 1e3:.2f} ms on the wire with Return Delay Time "
        f"{b.return_delay_time_us:g} us), which must fit in {b.budget_fraction:g} of the period. Lower {what} to "
        f"{b.max_rate_hz:.0f} Hz or less, or raise servos.baud_rate in the robot description (e.g. 3000000) "
        "and set the servos to it, or lower servos.return_delay_time_us", field=what)
