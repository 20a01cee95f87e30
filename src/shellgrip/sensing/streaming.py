"""Online (streaming) detection: the same answers as the offline detectors, sample by sample.

Use it live, one sample (or a chunk of samples) at a time::

    from shellgrip.sensing import StreamingDetector
    det = StreamingDetector(reference)               # a ReferenceCurve or a reference Trial
    for t_s, dV_m3, p_Pa, phase in samples:          # SI units; phase 'deflate'|'idle'|'inflate'
        for ev in det.update(t_s, dV_m3, p_Pa, phase):
            print(ev.type, ev.index, ev.t_s)         # an Event, as soon as it is certain
    det.finish()                                     # end of trial: flushes the last segment
    det.events                                       # every event so far

``update`` also takes equal-length arrays (a chunk).  Keyword settings are the fields of
:class:`~shellgrip.sensing.detectors.DetectorSettings` (SPEC section 8 defaults).  Each
event's ``decided_index`` is the sample at which it was emitted.

Decision latency (samples after the key point, ``decided_index - index``):

* contact, release: ``window - 1 - window // 2`` = 14 for the 30-point centred windows
  (the window's forward half), or at the end of the phase if it comes first;
  O(1) work per sample (prefix sums; contact stops working once found);
* passages: ``baseline_window - 1 - baseline_window // 2`` (250 = 0.5 s at 500 Hz, the
  moving median's forward half) plus ``min_gap`` after the spike ends when
  ``insertion_depth_Pa`` is set; with the relative kind rule, at the end of the idle phase
  (the first sample of the next phase, or ``finish()``);
  O(log w) per sample;
* buckling: when the change point is certain to ``certainty_tolerance`` samples
  (:class:`~shellgrip.sensing.detectors.BucklingDetector`), measured in
  ``benchmarks/bench_sensing.py`` (median ~55 samples at 500 Hz); O(number of change
  candidates) per sample until decided, nothing after.

Exactness: every quantity is accumulated in the same order with the same floating-point
operations as the offline code (prefix sums are sequential in both), so the events equal
the offline ones exactly, for any chunking (tested).
"""

from __future__ import annotations

import bisect
import math
from collections import deque

import numpy as np

from shellgrip.sensing.detectors import (
    DetectorSettings,
    Event,
    _as_reference,
    classify_passages,
)
from shellgrip.sensing.trial import ML, PHASES

_TINY = float(np.finfo(float).tiny)


class _CentredWindow:
    """Centred moving mean (and optionally least-squares slope) of a growing signal.

    push(y[, x]) returns the (j, mean, slope) of each sample j whose window just became
    complete; finish() returns the rest with shrinking windows.  Matches
    signal.movmean / signal.window_slope bit for bit (same prefix sums).
    """

    __slots__ = ("k", "back", "fwd", "slope", "n", "S", "SX", "SY", "SXX", "SXY", "x0",
                 "y0", "use_x")

    def __init__(self, k: int, slope: bool, use_x: bool = False):
        self.k, self.back, self.fwd = k, k // 2, k - 1 - k // 2
        self.slope, self.use_x = slope, use_x
        self.n = 0
        self.S = [0.0]
        self.SX, self.SY, self.SXX, self.SXY = [0.0], [0.0], [0.0], [0.0]
        self.x0 = self.y0 = 0.0

    def push(self, y: float, x: float = 0.0):
        n = self.n
        S = self.S
        S.append(S[-1] + y)
        if self.slope:
            if n == 0:
                self.x0, self.y0 = (x if self.use_x else 0.0), y
            xs = (x - self.x0) if self.use_x else float(n)
            ys = y - self.y0
            self.SX.append(self.SX[-1] + xs)
            self.SY.append(self.SY[-1] + ys)
            self.SXX.append(self.SXX[-1] + xs * xs)
            self.SXY.append(self.SXY[-1] + xs * ys)
        self.n = n + 1
        j = n - self.fwd
        if j < 0:
            return None
        return self._value(j, n + 1)

    def _value(self, j: int, n: int):
        a = j - self.back
        if a < 0:
            a = 0
        b = j + self.fwd + 1
        if b > n:
            b = n
        S = self.S
        mean = (S[b] - S[a]) / (b - a)
        if not self.slope:
            return j, mean, math.nan
        m = float(b - a)
        Sx, Sy = self.SX[b] - self.SX[a], self.SY[b] - self.SY[a]
        Sxx, Sxy = self.SXX[b] - self.SXX[a], self.SXY[b] - self.SXY[a]
        den = Sxx - Sx * Sx / m
        num = Sxy - Sx * Sy / m
        if m < 2 or den <= 1e-12 * max(Sxx, _TINY):
            return j, mean, math.nan
        return j, mean, num / den

    def finish(self):
        n = self.n
        return [self._value(j, n) for j in range(max(n - self.fwd, 0), n)]


class _Ring:
    """The last ``size`` samples (t, dV, p) with their global indices."""

    def __init__(self, size: int):
        self.buf: deque = deque(maxlen=size)
        self.last = -1

    def append(self, t, dV, p):
        self.buf.append((t, dV, p))
        self.last += 1

    def get(self, i: int):
        return self.buf[i - (self.last - len(self.buf) + 1)]


def _event(ring: _Ring, type_: str, i: int, decided: int, **kw) -> Event:
    t, dV, p = ring.get(i)
    return Event(type_, i, t, dV, p, decided_index=decided, **kw)


class _ContactStream:
    def __init__(self, det, ring):
        self.det, self.ring = det, ring
        self.interp = det.reference_.interpolator("deflate").scalar
        self.mref = det.reference_.mean("deflate")
        self.thr = det.threshold
        self.win = None

    def start(self, i0):
        self.i0, self.done = i0, False
        self.win = _CentredWindow(self.det.window, slope=False)

    def push(self, i, dV, p):
        if self.done:
            return None
        r = self.win.push((self.interp(dV) - p) / self.mref)
        if r is not None and r[1] > self.thr:
            self.done = True
            return _event(self.ring, "contact", self.i0 + r[0], i)
        return None

    def end(self, i):
        if self.done or self.win is None:
            return []
        for j, m, _ in self.win.finish():
            if m > self.thr:
                self.done = True
                return [_event(self.ring, "contact", self.i0 + j, i)]
        return []


class _ReleaseStream:
    def __init__(self, det, ring):
        self.det, self.ring = det, ring
        self.interp = det.reference_.interpolator("inflate").scalar
        self.mref = det.reference_.mean("inflate")
        self.thr = det.threshold
        self.arm = det.threshold + det.arm_margin
        self.need_arm = det.require_above_first
        self.win = None

    def start(self, i0):
        self.i0, self.done, self.armed = i0, False, False
        self.win = _CentredWindow(self.det.window, slope=True)

    def _check(self, r, i):
        j, m, s = r
        if m < self.thr and s < 0 and (self.armed or not self.need_arm):
            self.done = True
            return _event(self.ring, "release", self.i0 + j, i)
        if m >= self.arm:
            self.armed = True
        return None

    def push(self, i, dV, p):
        if self.done:
            return None
        r = self.win.push((p - self.interp(dV)) / self.mref)
        return None if r is None else self._check(r, i)

    def end(self, i):
        if self.done or self.win is None:
            return []
        for r in self.win.finish():
            ev = self._check(r, i)
            if ev is not None:
                return [ev]
        return []


class _BucklingStream:
    def __init__(self, det):
        self.det = det
        self.mask = det.mask_volume_
        self.op = None

    def start(self, i0):
        self.done, self.r, self.op = False, None, None
        self.samples: list = []
        self.slope_win = None
        self.pending_nan = 0

    def _feed(self, y, x, i):
        op = self.op
        op.push(y, x)
        c = self.det.decided(op)
        if c is not None:
            self.done = True
            t, dV, p = self.samples[c]
            return Event("buckling", self.r + c, t, dV, p, decided_index=i)
        return None

    def _feed_slope(self, value, i):
        # the offline signal carries the last defined slope over undefined ones (and the
        # first defined one back over leading undefined ones)
        if math.isnan(value):
            if self.op.n == 0:
                self.pending_nan += 1
                return None
            value = self.last_slope
        self.last_slope = value
        for _ in range(self.pending_nan):
            ev = self._feed(value, 0.0, i)
            if ev is not None:
                self.pending_nan = 0
                return ev
        self.pending_nan = 0
        return self._feed(value, 0.0, i)

    def push(self, i, t, dV, p):
        if self.done:
            return None
        if self.r is None:
            if dV < self.mask:
                return None
            self.r = i
            self.op = self.det.new_partition()
            if self.det.cost == "mean":
                self.slope_win = _CentredWindow(self.det.window, slope=True, use_x=True)
        self.samples.append((t, dV, p))
        if self.slope_win is None:
            return self._feed(p, dV / ML, i)
        r = self.slope_win.push(p, dV / ML)
        return None if r is None else self._feed_slope(r[2], i)

    def end(self, i):
        if self.done or self.op is None:
            return []
        if self.slope_win is not None:
            for r in self.slope_win.finish():
                ev = self._feed_slope(r[2], i)
                if ev is not None:
                    return [ev]
            if self.pending_nan and self.op.n == 0:
                for _ in range(self.pending_nan):
                    ev = self._feed(0.0, 0.0, i)  # offline: an all-undefined slope is 0
                    if ev is not None:
                        return [ev]
        self.done = True
        ch = self.op.changes()
        if not ch:
            return []
        t, dV, p = self.samples[ch[0]]
        return [Event("buckling", self.r + ch[0], t, dV, p, decided_index=i)]


class _PassageStream:
    def __init__(self, det, ring):
        self.det, self.ring = det, ring
        self.k = det.baseline_window
        self.back, self.fwd = self.k // 2, self.k - 1 - self.k // 2
        self.thr = det.threshold_
        self.gap = det.min_gap
        self.absolute = det.insertion_depth_Pa

    def start(self, i0):
        self.i0 = i0
        self.vals: deque = deque()
        self.sorted: list = []
        self.n = 0
        self.cur = None  # [stop_local, sign, peak_local, peak_abs, peak_e, peak_sample]
        self.closed: list = []

    def _close(self, i):
        c = self.cur
        self.cur = None
        if self.absolute is not None:
            kind = classify_passages([c[4]], self.absolute, self.det.insertion_ratio)[0]
            t, dV, p = c[5]
            return Event("passage", self.i0 + c[2], t, dV, p, amplitude_Pa=c[4], kind=kind,
                         decided_index=i)
        self.closed.append(c)
        return None

    def push(self, i, p):
        k = self.k
        self.vals.append(p)
        bisect.insort(self.sorted, p)
        if len(self.vals) > k:
            old = self.vals.popleft()
            del self.sorted[bisect.bisect_left(self.sorted, old)]
        self.n += 1
        if len(self.vals) < k:
            return None
        s = self.sorted
        med = s[k // 2] if k % 2 else (s[k // 2 - 1] + s[k // 2]) / 2
        j = self.n - 1 - self.fwd  # local index whose full window is complete
        e = self.vals[self.back] - med
        thr = self.thr
        sg = 1 if e > thr else (-1 if e < -thr else 0)
        cur = self.cur
        out = None
        if sg:
            if cur is not None and cur[1] == sg and j - cur[0] < self.gap:
                cur[0] = j + 1
                if abs(e) > cur[3]:
                    cur[2], cur[3], cur[4] = j, abs(e), e
                    cur[5] = self.ring.get(self.i0 + j)
                return None
            if cur is not None:
                out = self._close(i)
            self.cur = [j + 1, sg, j, abs(e), e, self.ring.get(self.i0 + j)]
            return out
        if cur is not None and j + 1 - cur[0] >= self.gap:
            return self._close(i)
        return None

    def end(self, i):
        out = []
        if self.cur is not None:
            ev = self._close(i)
            if ev is not None:
                out.append(ev)
        if self.closed:
            kinds = classify_passages([c[4] for c in self.closed], self.absolute,
                                      self.det.insertion_ratio)
            for c, kind in zip(self.closed, kinds, strict=True):
                t, dV, p = c[5]
                out.append(Event("passage", self.i0 + c[2], t, dV, p, amplitude_Pa=c[4],
                                 kind=kind, decided_index=i))
            self.closed = []
        return out


class StreamingDetector:
    """All four detectors online (module docstring).  Same settings and answers as
    :func:`~shellgrip.sensing.detectors.detect`.

    reference: ReferenceCurve or reference Trial; settings: DetectorSettings or keyword
    fields.  ``only``: a subset of ('contact', 'buckling', 'release', 'passage') to run.
    """

    KINDS = ("contact", "buckling", "release", "passage")

    def __init__(self, reference, settings: DetectorSettings | None = None,
                 only=None, **kw):
        if settings is None:
            settings = DetectorSettings.from_kwargs(**kw)
        elif kw:
            raise ValueError("give settings or keyword settings, not both")
        only = tuple(self.KINDS if only is None else only)
        bad = set(only) - set(self.KINDS)
        if bad:
            raise ValueError(f"unknown detector(s) {sorted(bad)}; choose from {self.KINDS}")
        ref = _as_reference(reference)
        self.reference = ref
        self.settings = settings
        contact, buckling, release, passage = settings.build()
        self.ring = _Ring(max(settings.window, settings.baseline_window) + 2)
        self._c = _ContactStream(contact.fit(ref), self.ring) if "contact" in only else None
        self._b = _BucklingStream(buckling.fit(ref)) if "buckling" in only else None
        self._r = None
        if "release" in only and ref.has("inflate"):
            self._r = _ReleaseStream(release.fit(ref), self.ring)
        self._p = _PassageStream(passage.fit(ref), self.ring) if "passage" in only else None
        self.buckling_penalty = float(buckling.penalty_) if self._b else None
        self.passage_threshold_Pa = float(passage.threshold_) if self._p else None
        self.events: list[Event] = []
        self.n = 0
        self._phase = None
        self._last_t = -math.inf
        self._finished = False

    # -- feeding ------------------------------------------------------------------------
    def update(self, t_s, dV_m3, p_Pa, phase) -> list[Event]:
        """Feed one sample (floats and a phase string) or a chunk (equal-length arrays);
        returns the events that became certain, in order.  SI units."""
        if isinstance(t_s, float | int | np.number) or np.ndim(t_s) == 0:
            return self._one(t_s, dV_m3, p_Pa, phase)
        t = np.asarray(t_s, dtype=float).tolist()
        dv = np.asarray(dV_m3, dtype=float).tolist()
        p = np.asarray(p_Pa, dtype=float).tolist()
        ph = [phase] * len(t) if isinstance(phase, str) else [str(x) for x in phase]
        if not (len(t) == len(dv) == len(p) == len(ph)):
            raise ValueError(f"update(): chunk arrays differ in length "
                             f"({len(t)}, {len(dv)}, {len(p)}, {len(ph)})")
        out: list[Event] = []
        for a, b, c, d in zip(t, dv, p, ph, strict=True):
            out.extend(self._one(a, b, c, d))
        return out

    def _one(self, t, dV, p, phase) -> list[Event]:
        if self._finished:
            raise ValueError("StreamingDetector.update() after finish(); make a new one")
        t, dV, p = float(t), float(dV), float(p)
        if not (math.isfinite(t) and math.isfinite(dV) and math.isfinite(p)):
            raise ValueError(f"sample {self.n}: non-finite value (t_s={t!r}, dV_m3={dV!r}, "
                             f"p_Pa={p!r}); drop or repair the sample before feeding it")
        if phase not in PHASES:
            raise ValueError(f"sample {self.n}: phase {phase!r} is not one of {PHASES}")
        if t <= self._last_t:
            raise ValueError(f"sample {self.n}: t_s = {t!r} does not increase (previous "
                             f"{self._last_t!r})")
        self._last_t = t
        out: list[Event] = []
        i = self.n
        if phase != self._phase:
            # the phase is known to have ended only now, with the first sample after it
            out.extend(self._end_segment(i))
            self._start_segment(phase, i)
        self.ring.append(t, dV, p)
        self.n = i + 1
        ev = None
        if phase == "deflate":
            if self._c is not None:
                ev = self._c.push(i, dV, p)
                if ev is not None:
                    out.append(ev)
            if self._b is not None:
                ev = self._b.push(i, t, dV, p)
                if ev is not None:
                    out.append(ev)
        elif phase == "inflate":
            if self._r is not None:
                ev = self._r.push(i, dV, p)
        elif self._p is not None:
            ev = self._p.push(i, p)
        if ev is not None and phase != "deflate":
            out.append(ev)
        self.events.extend(out)
        return out

    def _start_segment(self, phase, i):
        self._phase = phase
        subs = {"deflate": (self._c, self._b), "inflate": (self._r,), "idle": (self._p,)}
        for s in subs[phase]:
            if s is not None:
                s.start(i)

    def _end_segment(self, i) -> list[Event]:
        if self._phase is None:
            return []
        subs = {"deflate": (self._c, self._b), "inflate": (self._r,), "idle": (self._p,)}
        out = []
        for s in subs[self._phase]:
            if s is not None:
                out.extend(s.end(i))
        return out

    def finish(self) -> list[Event]:
        """End of the trial: decide what the open phase still holds; returns new events."""
        if self._finished:
            return []
        out = self._end_segment(self.n - 1)
        self._finished = True
        self._phase = None
        self.events.extend(out)
        return out

    # -- answers ------------------------------------------------------------------------
    def _first(self, type_):
        for e in self.events:
            if e.type == type_:
                return e
        return None

    @property
    def contact(self) -> Event | None:
        return self._first("contact")

    @property
    def buckling(self) -> Event | None:
        return self._first("buckling")

    @property
    def release(self) -> Event | None:
        return self._first("release")

    @property
    def passages(self) -> tuple[Event, ...]:
        return tuple(e for e in self.events if e.type == "passage")

    def to_dict(self) -> dict:
        """The same JSON object as the offline ``Detection.to_dict`` (first of each)."""
        def f(e):
            return None if e is None else e.to_dict()

        return {"contact": f(self.contact), "buckling": f(self.buckling),
                "release": f(self.release), "passages": [e.to_dict() for e in self.passages]}
