"""Driver for the Harvard Apparatus PHD Ultra syringe pump (native ASCII commands).

Protocol (RIG.md; Quick Start mode): one ASCII command per line, a space between the
command and its arguments, terminated by CR LF (or CR alone: ``line_ending``).  A nonzero
pump address prefixes the command as ``12:irate 3.2 ul/min``.  Every command is answered
by optional value lines and then a *prompt* without a line terminator that tells the
state::

    ":"  idle        ">" infusing       "<" withdrawing
    "*"  stalled     "T*" target reached

so a reply is read until its last line is a prompt (an address may precede the prompt,
e.g. ``12>``).  XON/XOFF bytes (0x11/0x13) that some setups interleave are dropped.

Transport and protocol are separate: :class:`PHDUltra` takes any transport of
:mod:`shellgrip.rig.transport` (pyserial port, ``socket://`` URL to the simulator of
:mod:`shellgrip.rig.pump_sim`, or a scripted fake).  Every public method takes and returns
SI units (m, m^3, m^3/s, s); conversion to ml, ul/min... happens only in the bytes.

Errors: a missing or incomplete reply (:class:`PumpTimeout`), a stalled pump
(:class:`PumpStalled`), an error message or unparseable reply
(:class:`PumpProtocolError`).  On any error, and on KeyboardInterrupt, the driver first
tries to send ``stop`` (ignoring the outcome) and then raises, so a failing program never
leaves the pump running.  All errors are OSError subclasses (device I/O).
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass

from shellgrip.rig.transport import open_port

#: prompt -> pump state
PROMPT_STATES = {":": "idle", ">": "infusing", "<": "withdrawing", "*": "stalled",
                 "T*": "target_reached"}
STATES = tuple(PROMPT_STATES.values())

_PROMPT_RE = re.compile(r"^(\d{1,2})?(T\*|:|>|<|\*)$")
_VALUE_RE = re.compile(r"^([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*"
                       r"([A-Za-z]+(?:/[A-Za-z]+)?)$")
_FLOW_CONTROL = bytes([0x11, 0x13])  # XON, XOFF

#: volume units of the pump -> m^3
VOLUME_UNITS = {"ml": 1e-6, "ul": 1e-9, "nl": 1e-12, "pl": 1e-15}
#: time units of rates -> s
TIME_UNITS = {"sec": 1.0, "min": 60.0, "hr": 3600.0}
FEMTO_LITRE = 1e-18  #: m^3
_ERROR_WORDS = ("error", "out of range", "invalid", "unknown", "not allowed", "bad")


class PumpError(OSError):
    """A pump that did not behave: the message says what was sent and what came back."""


class PumpTimeout(PumpError):
    """No complete reply (no prompt) within the timeout."""


class PumpStalled(PumpError):
    """The pump reports a stall (prompt ``*``): the plunger is blocked or over-pressure."""


class PumpProtocolError(PumpError):
    """The pump answered with an error message or with something the driver cannot parse."""


@dataclass(frozen=True)
class Reply:
    """One parsed reply: value ``lines`` (stripped, non-empty), the ``prompt``, the
    ``state`` it means and the ``address`` the pump printed before the prompt (or None)."""

    lines: tuple[str, ...]
    prompt: str
    state: str
    address: int | None


@dataclass(frozen=True)
class PumpStatus:
    """The pump's ``status`` answer, in SI units.

    Attributes:
        state: one of :data:`STATES` (from the prompt).
        rate: current rate (m^3/s), from femtolitres per second.
        time: run time (s); the manual says seconds, one driver divides by 1000, so the
            driver scales it by ``status_time_scale`` (default 1).
        volume: volume moved in the current direction (m^3), from femtolitres.
        direction: ``"infuse"`` or ``"withdraw"`` (flag ``i`` / ``w``).
        stalled: stall flag ``S`` set (or prompt ``*``).
        limit: a limit-switch flag set (flag character other than ``.`` at position 1).
        trigger: trigger flag ``T`` set.
        flags: the raw flags field.
    """

    state: str
    rate: float
    time: float
    volume: float
    direction: str
    stalled: bool
    limit: bool
    trigger: bool
    flags: str

    @property
    def running(self) -> bool:
        return self.state in ("infusing", "withdrawing")

    def to_dict(self) -> dict:
        return {"state": self.state, "rate_m3_s": self.rate,
                "rate_mL_min": self.rate / 1e-6 * 60.0, "time_s": self.time,
                "volume_m3": self.volume, "volume_mL": self.volume / 1e-6,
                "direction": self.direction, "stalled": self.stalled, "limit": self.limit,
                "trigger": self.trigger, "flags": self.flags}


def parse_status(lines: tuple[str, ...], state: str, time_scale: float = 1.0) -> PumpStatus:
    """Parse the value line of ``status``: ``<rate fL/s> <time> <volume fL> <flags>``."""
    if not lines:
        raise PumpProtocolError(f"status reply has no value line (prompt state {state})")
    parts = lines[-1].split()
    if len(parts) < 4:
        raise PumpProtocolError(f"status reply {lines[-1]!r}: expected 'rate time volume "
                                "flags' (three integers and a flags field)")
    try:
        rate_fl, t, vol_fl = (int(p) for p in parts[:3])
    except ValueError:
        raise PumpProtocolError(f"status reply {lines[-1]!r}: rate, time and volume must be "
                                "integers") from None
    flags = parts[3]
    d = flags[:1].lower()
    if d not in ("i", "w"):
        raise PumpProtocolError(f"status flags {flags!r}: the first flag must be the direction "
                                "'i' or 'w'")
    stalled = "S" in flags[1:] or state == "stalled"
    return PumpStatus(state=state, rate=rate_fl * FEMTO_LITRE, time=t * time_scale,
                      volume=vol_fl * FEMTO_LITRE,
                      direction="infuse" if d == "i" else "withdraw", stalled=stalled,
                      limit=len(flags) > 1 and flags[1] not in ".",
                      trigger="T" in flags[1:], flags=flags)


def parse_volume(text: str) -> float:
    """``'12.5 ml'`` -> 1.25e-5 m^3."""
    m = _VALUE_RE.match(text.strip())
    if not m or m.group(2).lower() not in VOLUME_UNITS:
        raise PumpProtocolError(f"cannot read volume {text!r} (expected '<number> ml|ul|nl|pl')")
    return float(m.group(1)) * VOLUME_UNITS[m.group(2).lower()]


def parse_rate(text: str) -> float:
    """``'70 ml/min'`` -> 1.1667e-6 m^3/s."""
    m = _VALUE_RE.match(text.strip())
    if m and "/" in m.group(2):
        v, t = m.group(2).lower().split("/")
        if v in VOLUME_UNITS and t in TIME_UNITS:
            return float(m.group(1)) * VOLUME_UNITS[v] / TIME_UNITS[t]
    raise PumpProtocolError(f"cannot read rate {text!r} (expected '<number> ml/min' etc.)")


def _number(x: float) -> str:
    # at most 5 significant digits, no exponent (the pump's parser expects plain decimals)
    s = f"{x:.5g}"
    if "e" in s:
        s = f"{x:.10f}".rstrip("0").rstrip(".")
    return s


def format_volume(v: float) -> str:
    """m^3 -> ``'25 ml'`` / ``'500 ul'``, choosing the unit so the number is >= 1."""
    if not (math.isfinite(v) and v >= 0):
        raise ValueError(f"volume must be finite and >= 0 m^3, got {v!r}")
    for unit in ("ml", "ul", "nl", "pl"):
        if v >= VOLUME_UNITS[unit] or unit == "pl":
            return f"{_number(v / VOLUME_UNITS[unit])} {unit}"
    raise AssertionError  # pragma: no cover


def format_rate(q: float) -> str:
    """m^3/s -> ``'70 ml/min'``: per minute, unit chosen so the number is >= 1."""
    if not (math.isfinite(q) and q > 0):
        raise ValueError(f"rate must be finite and > 0 m^3/s, got {q!r}")
    per_min = q * 60.0
    for unit in ("ml", "ul", "nl", "pl"):
        if per_min >= VOLUME_UNITS[unit] or unit == "pl":
            return f"{_number(per_min / VOLUME_UNITS[unit])} {unit}/min"
    raise AssertionError  # pragma: no cover


class PHDUltra:
    """A PHD Ultra on a transport.

    Args:
        transport: pyserial-like object (see :mod:`shellgrip.rig.transport`).
        address: pump address 0-99; nonzero prefixes each command ``NN:``.
        line_ending: ``"\\r\\n"`` (default) or ``"\\r"``.
        timeout: seconds to wait for a complete reply (prompt) to one command.
        status_time_scale: factor applied to the time field of ``status`` (s per unit).
        raise_on_stall: raise :class:`PumpStalled` when a reply carries the ``*`` prompt
            (``stop`` and ``status(raise_on_stall=False)`` never raise for it).
    """

    def __init__(self, transport, address: int = 0, line_ending: str = "\r\n",
                 timeout: float = 1.0, status_time_scale: float = 1.0,
                 raise_on_stall: bool = True):
        if not (isinstance(address, int) and 0 <= address <= 99):
            raise ValueError(f"pump address must be an integer 0-99, got {address!r}")
        if line_ending not in ("\r\n", "\r"):
            raise ValueError(f"line_ending must be CR LF or CR, got {line_ending!r}")
        if not (timeout > 0):
            raise ValueError(f"timeout must be > 0 s, got {timeout!r}")
        self.transport = transport
        self.address = address
        self.line_ending = line_ending
        self.timeout = float(timeout)
        self.status_time_scale = float(status_time_scale)
        self.raise_on_stall = raise_on_stall
        self.last_state: str | None = None

    @classmethod
    def open(cls, url: str, baudrate: int = 9600, xonxoff: bool = False, **kw) -> PHDUltra:
        """Open ``url`` (device or pyserial URL) at 8N1 and return the driver."""
        return cls(open_port(url, baudrate=baudrate, timeout=0.02, xonxoff=xonxoff), **kw)

    # -- low level ----------------------------------------------------------------------
    def _read_reply(self, sent: str) -> Reply:
        buf = bytearray()
        deadline = time.monotonic() + self.timeout
        while True:
            # read what is buffered (at least one byte): a large fixed-size read would wait
            # for the transport's full timeout on every reply
            n = getattr(self.transport, "in_waiting", 0) or 0
            chunk = self.transport.read(n if n > 1 else 1)
            if chunk:
                buf.extend(b for b in chunk if b not in _FLOW_CONTROL)
                text = buf.decode("ascii", errors="replace")
                tail = text.replace("\r", "\n").rsplit("\n", 1)[-1].strip()
                m = _PROMPT_RE.match(tail)
                if m:
                    break
            if time.monotonic() > deadline:
                raise PumpTimeout(f"no prompt from the pump within {self.timeout:g} s after "
                                  f"{sent!r} (got {bytes(buf)!r}); check cable, baud rate, "
                                  "address and that the pump is in Quick Start mode")
        lines = [ln.strip() for ln in text.replace("\r", "\n").split("\n")]
        lines = tuple(ln for ln in lines[:-1] if ln)
        addr = int(m.group(1)) if m.group(1) else None
        if addr is not None and self.address and addr != self.address:
            raise PumpProtocolError(f"reply to {sent!r} came from pump address {addr}, "
                                    f"expected {self.address}")
        prompt = m.group(2)
        return Reply(lines, prompt, PROMPT_STATES[prompt], addr)

    def command(self, cmd: str, *args: str, allow_stall: bool | None = None) -> Reply:
        """Send ``cmd args...`` and return the parsed reply.

        On timeout, a protocol error, a stall (unless allowed) or KeyboardInterrupt the
        driver sends ``stop`` (best effort) before raising.
        """
        line = " ".join((cmd,) + tuple(str(a) for a in args))
        prefix = f"{self.address}:" if self.address else ""
        wire = (prefix + line + self.line_ending).encode("ascii")
        allow = (not self.raise_on_stall) if allow_stall is None else allow_stall
        try:
            self.transport.reset_input_buffer()
            self.transport.write(wire)
            reply = self._read_reply(line)
            self.last_state = reply.state
            bad = [ln for ln in reply.lines if any(w in ln.lower() for w in _ERROR_WORDS)]
            if bad:
                raise PumpProtocolError(f"pump rejected {line!r}: {' / '.join(reply.lines)}")
            if reply.state == "stalled" and not allow:
                raise PumpStalled(f"pump stalled (prompt '*') after {line!r}: the plunger is "
                                  "blocked or the pressure is too high; clear the blockage "
                                  "and restart")
            return reply
        except (PumpError, KeyboardInterrupt):
            if cmd != "stop":
                self.safe_stop()
            raise
        except OSError as exc:  # the transport itself failed (cable pulled, socket closed)
            if cmd != "stop":
                self.safe_stop()
            raise PumpError(f"transport failed while sending {line!r}: {exc}") from exc

    def safe_stop(self) -> bool:
        """Try to send ``stop``; never raises. Returns True if the pump acknowledged."""
        try:
            self.command("stop", allow_stall=True)
            return True
        except BaseException:  # best effort on the way out of an error
            return False

    def _value(self, reply: Reply, what: str) -> str:
        if not reply.lines:
            raise PumpProtocolError(f"{what}: the pump answered with a prompt only")
        return reply.lines[-1]

    # -- settings -----------------------------------------------------------------------
    def set_diameter(self, diameter: float) -> None:
        """Syringe inner diameter (m); sent in mm."""
        if not (math.isfinite(diameter) and 0.1e-3 <= diameter <= 50e-3):
            raise ValueError(f"syringe diameter must be 0.1-50 mm, got {diameter * 1e3!r} mm")
        self.command("diameter", _number(diameter * 1e3))

    def diameter(self) -> float:
        """Syringe inner diameter (m)."""
        text = self._value(self.command("diameter"), "diameter")
        try:
            return float(text.split()[0]) * 1e-3
        except (ValueError, IndexError):
            raise PumpProtocolError(f"cannot read diameter {text!r}") from None

    def set_syringe_volume(self, volume: float) -> None:
        """Syringe nominal volume (m^3)."""
        self.command("svolume", format_volume(volume))

    def set_infuse_rate(self, rate: float) -> None:
        """Infusion rate (m^3/s)."""
        self.command("irate", format_rate(rate))

    def set_withdraw_rate(self, rate: float) -> None:
        """Withdrawal rate (m^3/s)."""
        self.command("wrate", format_rate(rate))

    def infuse_rate(self) -> float:
        """Infusion rate (m^3/s)."""
        return parse_rate(self._value(self.command("irate"), "irate"))

    def withdraw_rate(self) -> float:
        """Withdrawal rate (m^3/s)."""
        return parse_rate(self._value(self.command("wrate"), "wrate"))

    def set_target_volume(self, volume: float) -> None:
        """Target volume (m^3): the run stops (prompt ``T*``) when it has been moved."""
        if not volume > 0:
            raise ValueError(f"target volume must be > 0 m^3, got {volume!r}")
        self.command("tvolume", format_volume(volume))

    def clear_target_volume(self) -> None:
        self.command("ctvolume")

    # -- running ------------------------------------------------------------------------
    def infuse(self) -> Reply:
        """Start infusing (``irun``)."""
        return self.command("irun")

    def withdraw(self) -> Reply:
        """Start withdrawing (``wrun``)."""
        return self.command("wrun")

    def stop(self) -> Reply:
        """Stop (``stop``); never raises for a stall prompt."""
        return self.command("stop", allow_stall=True)

    # -- counters and state -------------------------------------------------------------
    def infused_volume(self) -> float:
        """Volume infused since the last clear (m^3)."""
        return parse_volume(self._value(self.command("ivolume"), "ivolume"))

    def withdrawn_volume(self) -> float:
        """Volume withdrawn since the last clear (m^3)."""
        return parse_volume(self._value(self.command("wvolume"), "wvolume"))

    def clear_volumes(self) -> None:
        """Clear the infused and withdrawn counters."""
        self.command("civolume")
        self.command("cwvolume")

    def status(self, raise_on_stall: bool | None = None) -> PumpStatus:
        """Machine-readable state, rate and volume of the current direction."""
        allow = None if raise_on_stall is None else (not raise_on_stall)
        reply = self.command("status", allow_stall=allow)
        return parse_status(reply.lines, reply.state, self.status_time_scale)

    def state(self) -> str:
        """The pump state (one of :data:`STATES`), from the prompt of ``status``."""
        return self.status(raise_on_stall=False).state

    def version(self) -> str:
        reply = self.command("ver")
        return " ".join(reply.lines)

    def wait_until_stopped(self, timeout: float, poll_s: float = 0.1,
                           sleep=time.sleep) -> PumpStatus:
        """Poll ``status`` until the pump no longer runs (idle or target reached).

        Raises :class:`PumpTimeout` (after sending ``stop``) if it still runs after
        ``timeout`` seconds, :class:`PumpStalled` on a stall.
        """
        deadline = time.monotonic() + timeout
        while True:
            st = self.status()
            if not st.running:
                return st
            if time.monotonic() > deadline:
                self.safe_stop()
                raise PumpTimeout(f"pump still {st.state} after {timeout:g} s; stopped it")
            sleep(poll_s)

    # -- context manager: always stop on the way out of an error --------------------------
    def close(self) -> None:
        self.transport.close()

    def __enter__(self) -> PHDUltra:
        return self

    def __exit__(self, exc_type, *rest) -> None:
        try:
            if exc_type is not None:
                self.safe_stop()
        finally:
            self.close()
