"""A simulator of the Arduino pressure-sensor stream, served over TCP.

It behaves like ``firmware/shellgrip_sensor/shellgrip_sensor.ino`` on an UNO: at connection
(the UNO's reset) it waits ``boot_s`` and prints the ``#`` header, then obeys the single-
character commands (``s`` start, ``x`` stop, ``h`` header, ``1``-``5`` rate) and streams
``t_us,seq,adc_raw\\n`` lines.  Each sample is the pressure source's suction at the
sample time plus a sensor offset (what autozero removes) and Gaussian noise, converted by
the MPXV5004DP transfer function and truncated to 10-bit counts.  Faults for tests:
``garbage_prob`` replaces a sample by a malformed line (its ``seq`` is then missing, like a
corrupted line on a real cable), ``drop_prob`` loses a sample silently, and
:meth:`SensorSimulator.emit_garbage` injects a burst of garbage bytes.

Timing: samples are produced in batches on the simulator's clock (which may run faster
than real time).  A plain ``pressure_source`` is evaluated once per batch and linearly
interpolated in between (batches are ~3 ms of wall time, so this matters only for
features shorter than that -- or when the host stalls the thread: then a jump in the
pressure is spread back over the whole gap).  A ``pressure_along`` source (the digital
twin's :meth:`~shellgrip.rig.twin.DigitalTwin.update_along`) is evaluated at least every
``max_step_s`` of clock time across the batch, so a jump stays within that of its time
whatever the host does.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from shellgrip.rig.clock import WallClock
from shellgrip.rig.sensor import SensorCalibration, pressure_to_counts
from shellgrip.rig.tcpserver import DeviceServer

_WRAP = 2**32


class SensorSimulator(DeviceServer):
    """Serve a simulated sensor stream on ``127.0.0.1:port``.

    Args:
        pressure_source: callable ``() -> p`` suction (Pa) now, or None for 0 (atmosphere).
        clock: shared clock (``now()``, s).
        rate_hz: initial sample rate (Hz), changed by the ``1``-``5`` commands.
        noise_Pa: standard deviation of the Gaussian noise (Pa).
        offset_Pa: sensor zero offset (Pa), removed on the host by autozero.
        calibration: transfer function (supply, reference, port) used to make the counts.
        garbage_prob, drop_prob: per-sample fault probabilities.
        boot_s: seconds (of wall time) between connection and the header, like a reset.
        micros_start: the value of ``micros()`` at the clock's zero (to test wrap-around).
        seed: random seed.
        pressure_along: callable ``(times) -> p`` (ascending times up to now, s) advancing
            the pressure source through those times, or None (``pressure_source`` once
            per batch).
        max_step_s: the longest clock interval between two ``pressure_along`` times (s).
    """

    def __init__(self, pressure_source=None, clock=None, rate_hz: float = 200.0,
                 noise_Pa: float = 2.0, offset_Pa: float = 15.0,
                 calibration: SensorCalibration = SensorCalibration(),
                 garbage_prob: float = 0.0, drop_prob: float = 0.0, boot_s: float = 0.0,
                 micros_start: int = 0, seed: int = 0, port: int = 0, host: str = "127.0.0.1",
                 pressure_along=None, max_step_s: float = 0.05):
        super().__init__(port, host)
        if not max_step_s > 0:
            raise ValueError(f"max_step_s must be > 0 s, got {max_step_s!r}")
        self.pressure_source = pressure_source or (lambda: 0.0)
        self.pressure_along = pressure_along
        self.max_step_s = float(max_step_s)
        self.clock = clock or WallClock()
        self.rate_hz = float(rate_hz)
        self.noise_Pa = float(noise_Pa)
        self.offset_Pa = float(offset_Pa)
        self.calibration = calibration
        self.garbage_prob = float(garbage_prob)
        self.drop_prob = float(drop_prob)
        self.boot_s = float(boot_s)
        self.micros_start = int(micros_start)
        self.rng = np.random.default_rng(seed)
        self.seq = 0
        self.n_garbage = 0
        self.n_dropped = 0
        self._burst = threading.Event()
        self.emitted: list[tuple[float, float]] = []  # (t, true suction) of each batch end

    def emit_garbage(self) -> None:
        """Fault injection: send a burst of binary garbage with the next batch."""
        self._burst.set()

    def header(self) -> bytes:
        return (f"# shellgrip_sensor v1 format=t_us,seq,adc_raw rate_hz={self.rate_hz:g} "
                "adc_bits=10 vref=5.0 sensor=MPXV5004DP (simulator)\n").encode()

    def serve_client(self, conn) -> None:
        if self.boot_s > 0:
            time.sleep(self.boot_s)
        conn.settimeout(0.003)  # short: the batch period (wall time) follows it
        conn.sendall(self.header())
        streaming = False
        t_next = self.clock.now()
        t_prev, p_prev = t_next, self._pressures(np.array([t_next]))[0]
        while not self.stopping.is_set():
            try:
                cmds = conn.recv(64)
                if not cmds:
                    return
            except TimeoutError:
                cmds = b""
            for c in cmds.decode("ascii", errors="ignore"):
                if c == "s":
                    streaming = True
                    t_next = self.clock.now()
                elif c == "x":
                    streaming = False
                elif c == "h":
                    conn.sendall(self.header())
                elif c in "12345":
                    self.rate_hz = 100.0 * int(c)
                    conn.sendall(self.header())
            now = self.clock.now()
            tk = self.evaluation_times(t_prev, now)
            pk = self._pressures(tk)
            if streaming:
                conn.sendall(self._batch(t_next, now, np.r_[t_prev, tk], np.r_[p_prev, pk]))
                period = 1.0 / self.rate_hz
                n = int(np.floor((now - t_next) / period)) + 1 if now >= t_next else 0
                t_next += n * period
            if tk.size:
                t_prev, p_prev = float(tk[-1]), float(pk[-1])
                self.emitted.append((t_prev, p_prev))
            if len(self.emitted) > 100000:
                del self.emitted[:50000]

    def evaluation_times(self, t_prev: float, now: float) -> np.ndarray:
        """Clock times after ``t_prev`` up to ``now`` where the pressure is evaluated:
        just ``now`` for a plain ``pressure_source``; with ``pressure_along`` equal steps of
        at most ``max_step_s`` ending at ``now``."""
        if now <= t_prev:
            return np.zeros(0)
        if self.pressure_along is None:
            return np.array([now])
        n = max(1, int(np.ceil((now - t_prev) / self.max_step_s - 1e-9)))
        return t_prev + (now - t_prev) * np.arange(1, n + 1) / n

    def _pressures(self, times: np.ndarray) -> np.ndarray:
        if self.pressure_along is not None:
            return np.asarray(self.pressure_along(times), dtype=float)
        return np.full(times.shape, float(self.pressure_source()))

    def _batch(self, t_next, now, t_known, p_known) -> bytes:
        """The samples due from ``t_next`` up to ``now``, their pressures interpolated
        linearly between the evaluated (``t_known``, ``p_known``), ascending."""
        period = 1.0 / self.rate_hz
        if now < t_next:
            return b""
        ts = t_next + period * np.arange(int(np.floor((now - t_next) / period)) + 1)
        p = np.interp(ts, t_known, p_known)
        p = p + self.offset_Pa + self.noise_Pa * self.rng.standard_normal(ts.shape)
        counts = pressure_to_counts(p, self.calibration)
        out = []
        if self._burst.is_set():
            self._burst.clear()
            out.append(bytes(self.rng.integers(0, 256, 40, dtype=np.uint8)) + b"\n")
            self.n_garbage += 1
        for t, c in zip(ts, counts, strict=True):
            seq = self.seq
            self.seq += 1
            r = self.rng.random()
            if r < self.drop_prob:
                self.n_dropped += 1
                continue
            t_us = (self.micros_start + int(t * 1e6)) % _WRAP
            if r < self.drop_prob + self.garbage_prob:
                self.n_garbage += 1
                out.append(self._garbage_line(t_us, seq, c))
                continue
            out.append(f"{t_us},{seq % _WRAP},{c}\n".encode())
        return b"".join(out)

    def _garbage_line(self, t_us: int, seq: int, c: int) -> bytes:
        kind = self.rng.integers(0, 4)
        if kind == 0:
            return f"{t_us},{seq}\n".encode()            # truncated
        if kind == 1:
            return f"{t_us},{seq},{c}x7\n".encode()      # corrupted digits
        if kind == 2:
            return f"{t_us}{seq}{c},,\n".encode()         # lost separators
        return bytes(self.rng.integers(128, 256, 12, dtype=np.uint8)) + b"\n"  # noise bytes
