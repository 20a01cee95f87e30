"""Clocks shared by the rig drivers, simulators, digital twin and trial runner.

Every time in a trial comes from one clock so samples, pump polls, arm moves and camera
frames line up.  :class:`WallClock` is real time; :class:`SimClock` runs ``speedup`` times
faster than real time, for rehearsing a trial (and testing it) in a fraction of its
duration: the simulators advance their state with the same ``SimClock``, so a 48 s trial
at speedup 8 takes 6 s of wall time while every device sees 48 s pass.
:class:`ManualClock` moves only when told, for deterministic tests.
"""

from __future__ import annotations

import time


class WallClock:
    """Seconds since the clock was made (``time.monotonic``); ``sleep`` is real."""

    speedup = 1.0

    def __init__(self):
        self._t0 = time.monotonic()

    def now(self) -> float:
        """Seconds since the clock started (s)."""
        return time.monotonic() - self._t0

    def sleep(self, dt: float) -> None:
        if dt > 0:
            time.sleep(dt)


class SimClock:
    """Time that runs ``speedup`` times faster than the wall clock (s)."""

    def __init__(self, speedup: float = 1.0):
        if not (speedup > 0):
            raise ValueError(f"speedup must be > 0, got {speedup!r}")
        self.speedup = float(speedup)
        self._t0 = time.monotonic()

    def now(self) -> float:
        """Simulated seconds since the clock started (s)."""
        return (time.monotonic() - self._t0) * self.speedup

    def sleep(self, dt: float) -> None:
        """Sleep ``dt`` simulated seconds."""
        if dt > 0:
            time.sleep(dt / self.speedup)


class ManualClock:
    """Time that moves only when told (s): ``t`` is set directly, and ``sleep`` advances
    it.  For deterministic tests of code that reads a clock: a host stall is one long
    step of ``t``."""

    speedup = 1.0

    def __init__(self, t: float = 0.0):
        self.t = float(t)

    def now(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        if dt > 0:
            self.t += dt
