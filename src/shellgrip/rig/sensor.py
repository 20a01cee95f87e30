"""Host side of the pressure sensor: line parser, MPXV5004DP transfer function, reader.

The Arduino UNO runs ``firmware/shellgrip_sensor/shellgrip_sensor.ino`` and streams
``t_us,seq,adc_raw\\n`` lines (RIG.md); a line starting with ``#`` is a header.

Transfer function (NXP MPXV5004DP datasheet, RIG.md): ``Vout = VS (0.2 P[kPa] + 0.2)``,
ratiometric to the supply VS; the UNO's 10-bit ADC gives ``adc = Vout / Vref * 1024``
(truncated).  With sensor and ADC on the same 5 V rail (``supply_V == adc_ref_V``) this is
``P[kPa] = 5 adc / 1024 - 1`` and the supply cancels; one count is ~4.9 Pa.

Sign: the part measures ``P1 - P2`` and is rated for ``P1 >= P2``.  For suction the gripper
goes on P2 with P1 open to the room, so ``P1 - P2 = p_atm - p_cavity`` is the suction
itself, which is shellgrip's convention (P > 0 in deflation).  Put the gripper on P1 (only
for inflation experiments) and the reading is negated: ``gripper_port="P1"``.

Autozero: at atmosphere before every trial (RIG.md: 6.25 % error without it, 1.5-2.5 %
with), the mean reading over a short window becomes the offset subtracted afterwards.

The reader never stops on bad data: malformed lines are counted and skipped, sequence
gaps are counted as dropped samples, ``micros()`` and ``seq`` wrap-arounds are unwrapped.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, replace

import numpy as np

from shellgrip.rig.transport import open_port

_LINE_RE = re.compile(rb"^(\d{1,10}),(\d{1,10}),(\d{1,4})$")
_WRAP = 2**32
ADC_COUNTS = 1024  #: UNO ADC: 10 bits


@dataclass(frozen=True)
class SensorCalibration:
    """How ADC counts become pressure.

    Attributes:
        supply_V: sensor supply VS (V); 5.0 on the UNO rail.
        adc_ref_V: ADC reference (V); 5.0 (AVCC) on the UNO.
        gripper_port: ``"P2"`` (suction, reading as is) or ``"P1"`` (reading negated).
        offset_Pa: autozero offset subtracted from the converted pressure (Pa).
        full_scale_Pa: rated range of the part (3.92 kPa); readings beyond are flagged.
    """

    supply_V: float = 5.0
    adc_ref_V: float = 5.0
    gripper_port: str = "P2"
    offset_Pa: float = 0.0
    full_scale_Pa: float = 3920.0

    def __post_init__(self):
        if not (self.supply_V > 0 and self.adc_ref_V > 0):
            raise ValueError(f"supply_V and adc_ref_V must be > 0 V, got {self.supply_V!r}, "
                             f"{self.adc_ref_V!r}")
        if self.gripper_port not in ("P1", "P2"):
            raise ValueError(f"gripper_port must be 'P1' or 'P2', got {self.gripper_port!r}")

    @property
    def sign(self) -> float:
        return 1.0 if self.gripper_port == "P2" else -1.0

    def to_dict(self) -> dict:
        return {"supply_V": self.supply_V, "adc_ref_V": self.adc_ref_V,
                "gripper_port": self.gripper_port, "offset_Pa": self.offset_Pa,
                "transfer": "Vout = VS (0.2 P[kPa] + 0.2); adc = Vout / Vref * 1024"}


def counts_to_pressure(counts, cal: SensorCalibration = SensorCalibration()):
    """ADC counts (any shape) -> gauge suction (Pa), after sign and autozero offset."""
    v_out = np.asarray(counts, dtype=float) * cal.adc_ref_V / ADC_COUNTS
    dp_kpa = (v_out / cal.supply_V - 0.2) / 0.2
    return cal.sign * dp_kpa * 1e3 - cal.offset_Pa


def pressure_to_counts(p_suction, cal: SensorCalibration = SensorCalibration()):
    """Inverse transfer (for the simulator): suction (Pa) -> ADC counts, truncated like the
    AVR's successive-approximation ADC and clipped to 0..1023."""
    dp_kpa = cal.sign * np.asarray(p_suction, dtype=float) / 1e3
    v_out = cal.supply_V * (0.2 * dp_kpa + 0.2)
    counts = np.floor(v_out / cal.adc_ref_V * ADC_COUNTS)
    return np.clip(counts, 0, ADC_COUNTS - 1).astype(int)


@dataclass(frozen=True)
class SensorSample:
    """One parsed sample: device time (s, unwrapped micros), sequence number (unwrapped),
    raw ADC counts, and the host clock time (s) when its line was read."""

    t_device: float
    seq: int
    counts: int
    t_host: float


@dataclass
class StreamStats:
    """Counters of a stream: samples parsed, malformed lines, dropped samples (seq gaps),
    restarts (seq jumped backwards: the board reset), header lines seen."""

    samples: int = 0
    malformed: int = 0
    dropped: int = 0
    restarts: int = 0
    headers: int = 0
    skipped_partial: int = 0

    def to_dict(self) -> dict:
        return dict(self.__dict__)


class LineParser:
    """Split a byte stream into sensor samples; never raises on bad data.

    Args:
        skip_first_line: drop everything up to the first newline (the port may open in
            the middle of a line), unless that first line is a ``#`` header.
        max_line: longer lines are malformed (a stream with no newlines cannot grow the
            buffer without bound).
    """

    def __init__(self, skip_first_line: bool = True, max_line: int = 200):
        self.stats = StreamStats()
        self.headers: list[str] = []
        self._buf = b""
        self._skip = skip_first_line
        self._max_line = max_line
        self._last_seq: int | None = None
        self._seq_base = 0
        self._last_raw_t: int | None = None
        self._t_base = 0

    def feed(self, data: bytes, t_host: float = float("nan")) -> list[SensorSample]:
        """Parse ``data`` (appended to any partial line) into samples."""
        self._buf += data
        out: list[SensorSample] = []
        while True:
            i = self._buf.find(b"\n")
            if i < 0:
                if len(self._buf) > self._max_line:
                    self._buf = b""
                    self.stats.malformed += 1
                break
            raw, self._buf = self._buf[:i], self._buf[i + 1:]
            line = raw.strip(b"\r\x00 ")
            if self._skip:
                self._skip = False
                if not line.startswith(b"#"):
                    self.stats.skipped_partial += 1
                    continue
            s = self._parse(line, t_host)
            if s is not None:
                out.append(s)
        return out

    def _parse(self, line: bytes, t_host: float) -> SensorSample | None:
        if not line:
            return None
        if line.startswith(b"#"):
            self.stats.headers += 1
            self.headers.append(line.decode("ascii", errors="replace"))
            return None
        m = _LINE_RE.match(line)
        if not m:
            self.stats.malformed += 1
            return None
        t_raw, seq_raw, counts = (int(g) for g in m.groups())
        if t_raw >= _WRAP or seq_raw >= _WRAP or counts >= ADC_COUNTS:
            self.stats.malformed += 1
            return None
        seq = self._unwrap_seq(seq_raw)
        if seq is None:
            return None
        if self._last_raw_t is not None and t_raw < self._last_raw_t - _WRAP // 2:
            self._t_base += _WRAP  # micros() wrapped (every ~71.6 min)
        self._last_raw_t = t_raw
        self.stats.samples += 1
        return SensorSample((self._t_base + t_raw) * 1e-6, seq, counts, t_host)

    def _unwrap_seq(self, seq_raw: int) -> int | None:
        seq = self._seq_base + seq_raw
        if self._last_seq is not None:
            gap = (seq - self._last_seq) % _WRAP
            if gap == 0:
                self.stats.malformed += 1  # a repeated line
                return None
            if gap > _WRAP // 2:  # backwards: the board restarted
                self.stats.restarts += 1
                self._seq_base = self._last_seq + 1 - seq_raw
                seq = self._last_seq + 1
                self._last_raw_t = None
            else:
                if seq < self._last_seq:
                    self._seq_base += _WRAP
                    seq += _WRAP
                self.stats.dropped += gap - 1
        self._last_seq = seq
        return seq


class PressureSensor:
    """The streaming sensor on a serial port (or ``socket://`` simulator).

    Args:
        transport: pyserial-like object (see :mod:`shellgrip.rig.transport`).
        calibration: :class:`SensorCalibration` (autozero updates its offset).
        reset_wait_s: seconds to wait after opening: the UNO resets when DTR toggles and
            boots in ~2 s (0 for a simulator or a board with the reset disabled).
        clock: ``now()`` source for the host timestamps (s).
        rate_hz: if given (100-500 in steps of 100), sent as the firmware's rate command.
    """

    START, STOP, HEADER = b"s", b"x", b"h"

    def __init__(self, transport, calibration: SensorCalibration = SensorCalibration(),
                 reset_wait_s: float = 2.0, clock=None, rate_hz: int | None = None):
        self.transport = transport
        self.calibration = calibration
        self.reset_wait_s = float(reset_wait_s)
        self.clock = clock
        self.parser = LineParser(skip_first_line=True)
        self.rate_hz = rate_hz
        if rate_hz is not None and rate_hz not in (100, 200, 300, 400, 500):
            raise ValueError(f"rate_hz must be 100, 200, 300, 400 or 500, got {rate_hz!r}")
        self.started = False

    @classmethod
    def open(cls, url: str, baudrate: int = 115200, **kw) -> PressureSensor:
        return cls(open_port(url, baudrate=baudrate, timeout=0.01), **kw)

    def _now(self) -> float:
        return self.clock.now() if self.clock is not None else time.monotonic()

    @property
    def stats(self) -> StreamStats:
        return self.parser.stats

    def start(self) -> None:
        """Wait for the board's reset, drop stale bytes, ask for the header and stream."""
        if self.reset_wait_s > 0:
            time.sleep(self.reset_wait_s)
        self.transport.reset_input_buffer()
        cmd = self.HEADER
        if self.rate_hz is not None:
            cmd += str(self.rate_hz // 100).encode()
        self.transport.write(cmd + self.START)
        self.started = True

    def read(self, max_bytes: int = 65536) -> list[SensorSample]:
        """Samples that have arrived since the last call (may be empty; never blocks
        longer than the transport's read timeout)."""
        # wait (up to the transport's timeout) for the first byte and stamp the arrival
        # then; then take whatever else is buffered without waiting (timeout 0), since a
        # fixed-size read would wait for the full timeout and bias every timestamp late
        first = self.transport.read(1)
        if not first:
            return []
        t_arrival = self._now()
        old = self.transport.timeout
        try:
            self.transport.timeout = 0
            rest = self.transport.read(max_bytes)
        finally:
            self.transport.timeout = old
        return self.parser.feed(first + rest, t_arrival)

    def pressure(self, samples) -> np.ndarray:
        """Suction (Pa) of a list of samples under the current calibration."""
        return counts_to_pressure([s.counts for s in samples], self.calibration)

    def autozero(self, seconds: float = 1.0, min_samples: int = 20,
                 timeout_s: float | None = None) -> float:
        """Average the reading at atmosphere for ``seconds`` of clock time; set the offset.

        Returns the offset (Pa).  Raises OSError if fewer than ``min_samples`` arrive.
        """
        base = replace(self.calibration, offset_Pa=0.0)
        counts: list[int] = []
        t_end = self._now() + seconds
        wall_end = time.monotonic() + (timeout_s if timeout_s is not None else seconds + 5.0)
        while self._now() < t_end and time.monotonic() < wall_end:
            counts.extend(s.counts for s in self.read())
        if len(counts) < min_samples:
            raise OSError(f"autozero got {len(counts)} samples in {seconds:g} s (need "
                          f"{min_samples}); is the sensor streaming? stats: "
                          f"{self.stats.to_dict()}")
        offset = float(np.mean(counts_to_pressure(counts, base)))
        self.calibration = replace(self.calibration, offset_Pa=offset)
        return offset

    def stop(self) -> None:
        """Ask the board to stop streaming (best effort)."""
        try:
            self.transport.write(self.STOP)
        except OSError:
            pass
        self.started = False

    def close(self) -> None:
        self.stop()
        self.transport.close()

    def __enter__(self) -> PressureSensor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
