"""A PHD Ultra simulator that speaks the pump's ASCII protocol over TCP.

:class:`SyringePumpModel` is the pump's state machine (Quick Start mode): syringe
diameter and volume, infuse/withdraw rates, target volume, run/stop, the infused and
withdrawn counters and the plunger position, advancing with a clock (real or accelerated,
:mod:`shellgrip.rig.clock`).  It stalls (prompt ``*``) when an optional pressure source
(the digital twin) exceeds ``stall_pressure`` in magnitude - the real pump stalls when its
force limit is reached, which for a gas-filled line means over-pressure - and it stops
at the syringe's ends (limit flag).

:class:`PumpSimulator` serves the model on ``127.0.0.1:PORT`` so the real driver
(:class:`shellgrip.rig.pump.PHDUltra`) connects unchanged through
``socket://127.0.0.1:PORT``.  Commands end at CR (a following LF is ignored), so both line
endings of the driver work.  Replies are ``\\n<value lines>\\r\\n`` then the prompt.  For
fault-injection tests :meth:`PumpSimulator.go_silent` makes it stop answering.

Simplifications (documented, the real pump does more): only Quick Start commands; the
``status`` time field is whole seconds of the current run; no stored methods, no
``poll on`` asynchronous prompts, rates/volumes accepted in any of the pump's units.
"""

from __future__ import annotations

import math
import re
import threading

from shellgrip.rig.clock import WallClock
from shellgrip.rig.pump import VOLUME_UNITS, format_rate, format_volume, parse_rate, parse_volume
from shellgrip.rig.tcpserver import DeviceServer

_ADDR_RE = re.compile(r"^(\d{1,2}):(.*)$")


class SyringePumpModel:
    """State machine of a PHD Ultra in Quick Start mode, SI units.

    Args:
        clock: object with ``now()`` (s).
        address: pump address (0-99).
        diameter: syringe inner diameter (m).
        syringe_volume: nominal syringe volume (m^3).
        plunger_start: gas volume in the syringe at the start (m^3), e.g. 100 mL.
        pressure_source: callable ``() -> p`` (Pa, gauge suction) of the line, or None.
        stall_pressure: |p| (Pa) above which the pump stalls; None for never.
    """

    def __init__(self, clock=None, address: int = 0, diameter: float = 28.6e-3,
                 syringe_volume: float = 150e-6, plunger_start: float = 100e-6,
                 pressure_source=None, stall_pressure: float | None = None):
        self.clock = clock or WallClock()
        self.address = int(address)
        self.diameter = float(diameter)
        self.syringe_volume = float(syringe_volume)
        if not (0 <= plunger_start <= syringe_volume):
            raise ValueError(f"plunger_start {plunger_start!r} m^3 must lie in "
                             f"[0, syringe_volume = {syringe_volume!r}]")
        self.plunger = float(plunger_start)     # gas volume in the syringe (m^3)
        self._plunger0 = self.plunger
        self.pressure_source = pressure_source
        self.stall_pressure = stall_pressure
        self.irate = 1e-6 / 60
        self.wrate = 1e-6 / 60
        self.target: float | None = None
        self.ivolume = 0.0
        self.wvolume = 0.0
        self.state = "idle"
        self.direction = "infuse"
        self.limit = False
        self.run_start = self.clock.now()
        self._t = self.clock.now()
        self._lock = threading.RLock()
        self.log: list[str] = []

    # -- continuous evolution -----------------------------------------------------------
    def advance(self) -> None:
        """Move the plunger to the clock's time; stop at target, syringe end or stall."""
        with self._lock:
            now = self.clock.now()
            dt = now - self._t
            self._t = now
            if self.state not in ("infusing", "withdrawing") or dt <= 0:
                return
            w = self.state == "withdrawing"
            rate = self.wrate if w else self.irate
            dv = rate * dt
            counter = self.wvolume if w else self.ivolume
            stop_state = None
            if self.target is not None and counter + dv >= self.target:
                dv = max(self.target - counter, 0.0)
                stop_state = "target_reached"
            room = (self.syringe_volume - self.plunger) if w else self.plunger
            if dv >= room:
                dv, stop_state, self.limit = max(room, 0.0), "idle", True
            if w:
                self.wvolume += dv
                self.plunger += dv
            else:
                self.ivolume += dv
                self.plunger -= dv
            if stop_state:
                self.state = stop_state
            if self.pressure_source is not None and self.stall_pressure is not None:
                if abs(self.pressure_source()) > self.stall_pressure:
                    self.state = "stalled"

    def net_withdrawn(self) -> float:
        """Volume withdrawn minus volume infused since the start (m^3), at clock time.

        Unlike the pump's counters this is never cleared: it is the plunger travel that
        drives the digital twin.
        """
        with self._lock:
            self.advance()
            return self.plunger - self._plunger0

    # -- protocol -------------------------------------------------------------------------
    def prompt(self) -> str:
        p = {"idle": ":", "infusing": ">", "withdrawing": "<", "stalled": "*",
             "target_reached": "T*"}[self.state]
        return f"{self.address}{p}" if self.address else p

    def handle_line(self, line: str) -> str | None:
        """Reply text (value lines + prompt) to one command line, or None if the line is
        addressed to another pump."""
        line = line.strip()
        m = _ADDR_RE.match(line)
        if m:
            if int(m.group(1)) != self.address:
                return None
            line = m.group(2).strip()
        elif self.address:
            return None  # an addressed pump ignores unaddressed commands
        with self._lock:
            self.advance()
            self.log.append(line)
            try:
                values = self._execute(line)
            except _CommandError as exc:
                values = list(exc.args)
            body = "".join(v + "\r\n" for v in values)
            return "\n" + body + self.prompt()

    def _execute(self, line: str) -> list[str]:
        if not line:
            return []
        cmd, _, arg = line.partition(" ")
        cmd, arg = cmd.lower(), arg.strip()
        if cmd == "diameter":
            if not arg:
                return [f"{self.diameter * 1e3:.4f} mm"]
            d = _float(arg.split()[0])
            if not 0.1 <= d <= 50:
                raise _CommandError("Argument error: " + arg, "   Out of range")
            self.diameter = d * 1e-3
            return []
        if cmd == "svolume":
            if not arg:
                return [format_volume(self.syringe_volume)]
            self.syringe_volume = _volume(arg)
            return []
        if cmd in ("irate", "wrate"):
            if not arg:
                return [format_rate(self.irate if cmd == "irate" else self.wrate)]
            q = _rate(arg)
            if not 0 < q <= 200e-6 / 60 * 10:  # a PHD Ultra peaks near 200 mL/min x 10
                raise _CommandError("Argument error: " + arg, "   Out of range")
            setattr(self, cmd, q)
            return []
        if cmd == "tvolume":
            if not arg:
                return ["Target volume not set"] if self.target is None else [
                    format_volume(self.target)]
            self.target = _volume(arg)
            return []
        if cmd == "ctvolume":
            self.target = None
            if self.state == "target_reached":
                self.state = "idle"
            return []
        if cmd in ("irun", "wrun", "run", "rrun"):
            w = {"irun": False, "wrun": True, "run": self.direction == "withdraw",
                 "rrun": self.direction != "withdraw"}[cmd]
            self.direction = "withdraw" if w else "infuse"
            self.limit = False
            counter = self.wvolume if w else self.ivolume
            if self.target is not None and counter >= self.target:
                self.state = "target_reached"
                return []
            self.state = "withdrawing" if w else "infusing"
            self.run_start = self.clock.now()
            return []
        if cmd == "stop":
            self.state = "idle"
            return []
        if cmd == "ivolume":
            return [format_volume(self.ivolume)]
        if cmd == "wvolume":
            return [format_volume(self.wvolume)]
        if cmd == "civolume":
            self.ivolume = 0.0
            return []
        if cmd == "cwvolume":
            self.wvolume = 0.0
            return []
        if cmd == "cvolume":
            self.ivolume = self.wvolume = 0.0
            return []
        if cmd == "status":
            w = self.direction == "withdraw"
            rate = self.wrate if w else self.irate
            vol = self.wvolume if w else self.ivolume
            running = self.state in ("infusing", "withdrawing")
            t = int(self.clock.now() - self.run_start) if running else 0
            flags = ("w" if w else "i") + ("l" if self.limit else ".") + (
                "S" if self.state == "stalled" else ".") + ".."
            return [f"{round(rate / 1e-18)} {t} {round(vol / 1e-18)} {flags}"]
        if cmd in ("ver", "version"):
            return ["PHD ULTRA 4400 (shellgrip simulator) 1.0.0"]
        if cmd == "address":
            if arg:
                self.address = int(_float(arg))
            return [str(self.address)]
        if cmd == "poll":
            return []
        raise _CommandError("Command error", f"   Unknown command: {cmd}")


class _CommandError(Exception):
    pass


def _float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise _CommandError("Argument error: " + text) from None
    if not math.isfinite(x):
        raise _CommandError("Argument error: " + text)
    return x


def _volume(arg: str) -> float:
    parts = arg.split()
    if len(parts) == 1:
        parts.append("ml")
    if parts[1].lower() not in VOLUME_UNITS:
        raise _CommandError("Argument error: " + arg)
    try:
        return parse_volume(" ".join(parts))
    except OSError:
        raise _CommandError("Argument error: " + arg) from None


def _rate(arg: str) -> float:
    try:
        return parse_rate(arg)
    except OSError:
        raise _CommandError("Argument error: " + arg) from None


class PumpSimulator(DeviceServer):
    """Serve a :class:`SyringePumpModel` on ``127.0.0.1:port`` (0: ephemeral).

    ``PumpSimulator(model=..., port=0).start()``; connect with
    ``PHDUltra.open(sim.url)``; ``stop()`` in teardown.
    """

    def __init__(self, model: SyringePumpModel | None = None, port: int = 0,
                 host: str = "127.0.0.1"):
        super().__init__(port, host)
        self.model = model or SyringePumpModel()
        self.silent = threading.Event()

    def go_silent(self) -> None:
        """Fault injection: from now on read commands but never answer (a hung pump)."""
        self.silent.set()

    def serve_client(self, conn) -> None:
        buf = b""
        while not self.stopping.is_set():
            try:
                data = conn.recv(1024)
            except TimeoutError:
                self.model.advance()
                continue
            if not data:
                return
            buf += data
            while b"\r" in buf:
                raw, buf = buf.split(b"\r", 1)
                if buf.startswith(b"\n"):
                    buf = buf[1:]
                line = raw.decode("ascii", errors="replace").lstrip("\n")
                reply = self.model.handle_line(line)
                if reply is not None and not self.silent.is_set():
                    conn.sendall(reply.encode("ascii"))
