"""Signal helpers faithful to the original MATLAB processing (VERIFICATION.md #12-14).

* :func:`window_bounds` — MATLAB's centred window: for a window of ``k`` samples, sample
  ``i`` uses ``[i - k//2, i + k - 1 - k//2]`` (even ``k``: the current and previous
  elements are the centre, so k = 30 is 15 back and 14 forward), cut at the ends of the
  signal ("shrink" end treatment).
* :func:`movmean` — MATLAB ``movmean(x, k)``.
* :func:`window_slope` — least-squares slope (``polyfit(x, y, 1)[0]``) over the same
  centred, shrinking windows.
* :func:`movmedian` — MATLAB ``movmedian(x, k)`` (shrinking ends).
* :class:`LinearInterpolator` — piecewise-linear interpolation on a strictly increasing
  axis with constant extrapolation (like ``numpy.interp``), with a scalar path that gives
  bit-identical results to the vectorised one (the streaming detectors rely on it).

Window sums use prefix sums (``numpy.cumsum``, a strictly sequential accumulation), so a
streaming implementation that accumulates the same floats in the same order reproduces
the offline values exactly, not just to rounding.
"""

from __future__ import annotations

import bisect

import numpy as np


def window_bounds(n: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Start (inclusive) and stop (exclusive) of each sample's centred window, (n,) ints."""
    k = _check_window(k)
    i = np.arange(n)
    back = k // 2
    fwd = k - 1 - back
    return np.maximum(i - back, 0), np.minimum(i + fwd + 1, n)


def _check_window(k) -> int:
    if isinstance(k, bool) or int(k) != k or k < 1:
        raise ValueError(f"window length must be a positive integer, got {k!r}")
    return int(k)


def _as_signal(x, name: str = "x") -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        i = int(np.argmax(~np.isfinite(x)))
        raise ValueError(f"{name} has a non-finite value {x[i]!r} at sample {i}; the signal "
                         "helpers need finite data")
    return x


def prefix_sum(x: np.ndarray) -> np.ndarray:
    """``[0, x0, x0 + x1, ...]`` (n + 1,), accumulated sequentially."""
    out = np.empty(x.size + 1)
    out[0] = 0.0
    np.cumsum(x, out=out[1:])
    return out


def movmean(x, k: int) -> np.ndarray:
    """MATLAB ``movmean(x, k)``: centred moving mean, shrinking windows at the ends.

    x: (n,) array; returns (n,) floats.  VERIFICATION.md #12:
    ``movmean([4 8 6 -1 -2 -3 -1 3 4 5], 4) = [6 6 4.25 2.75 0 -1.75 -0.75 0.75 2.75 4]``.
    """
    x = _as_signal(x)
    a, b = window_bounds(x.size, k)
    s = prefix_sum(x)
    return (s[b] - s[a]) / (b - a)


def window_slope(y, k: int, x=None) -> np.ndarray:
    """Least-squares slope of y against x over each centred window of k samples.

    y: (n,); x: (n,) or None for the sample index.  Equals ``np.polyfit(x[w], y[w], 1)[0]``
    per window ``w`` (VERIFICATION.md #14: polyfit returns [slope, intercept]); windows of
    one sample, or with all x equal, give NaN.  Computed from prefix sums of the data
    shifted by their first values, so it is O(n).
    """
    y = _as_signal(y, "y")
    n = y.size
    xv = np.arange(n, dtype=float) if x is None else _as_signal(x, "x")
    if xv.size != n:
        raise ValueError(f"x has {xv.size} samples, y has {n}")
    a, b = window_bounds(n, k)
    if n == 0:
        return np.empty(0)
    # shifting by the first sample keeps the prefix sums small (less cancellation)
    xs, ys = xv - xv[0], y - y[0]
    sx, sy = prefix_sum(xs), prefix_sum(ys)
    sxx, sxy = prefix_sum(xs * xs), prefix_sum(xs * ys)
    m = (b - a).astype(float)
    Sx, Sy = sx[b] - sx[a], sy[b] - sy[a]
    Sxx, Sxy = sxx[b] - sxx[a], sxy[b] - sxy[a]
    den = Sxx - Sx * Sx / m
    num = Sxy - Sx * Sy / m
    with np.errstate(divide="ignore", invalid="ignore"):
        out = num / den
    # a window whose x spread is lost in rounding has no defined slope
    tiny = den <= 1e-12 * np.maximum(Sxx, np.finfo(float).tiny)
    out[tiny | (m < 2)] = np.nan
    return out


def movmedian(x, k: int) -> np.ndarray:
    """MATLAB ``movmedian(x, k)``: centred moving median, shrinking windows at the ends.

    x: (n,); returns (n,).  Even-sized (end) windows give the mean of the two middle values.
    """
    x = _as_signal(x)
    n = x.size
    a, b = window_bounds(n, k)
    out = np.empty(n)
    full = (b - a) == k
    if full.any() and n >= k:
        from numpy.lib.stride_tricks import sliding_window_view

        win = sliding_window_view(x, k)  # row r covers [r, r + k)
        out[full] = np.median(win[a[full]], axis=1)
    for i in np.flatnonzero(~full):
        out[i] = np.median(x[a[i]:b[i]])
    return out


class LinearInterpolator:
    """Piecewise-linear y(x) on a strictly increasing axis, constant outside it.

    xp, fp: (m,) arrays, m >= 1.  ``__call__`` takes an array; :meth:`scalar` takes one
    float and returns exactly the same value as the array path would (same operations in
    the same order), so offline and streaming detectors agree bit for bit.
    """

    def __init__(self, xp, fp):
        xp = np.asarray(xp, dtype=float)
        fp = np.asarray(fp, dtype=float)
        if xp.ndim != 1 or xp.shape != fp.shape or xp.size < 1:
            raise ValueError(f"interpolation axis and values must be 1-D of equal non-zero "
                             f"length, got {xp.shape} and {fp.shape}")
        if not (np.all(np.isfinite(xp)) and np.all(np.isfinite(fp))):
            raise ValueError("interpolation table has non-finite entries")
        if xp.size > 1 and np.any(np.diff(xp) <= 0):
            raise ValueError("interpolation axis must be strictly increasing")
        self.xp, self.fp = xp, fp
        if xp.size > 1:
            with np.errstate(over="ignore"):
                self._slope = np.diff(fp) / np.diff(xp)
            if not np.all(np.isfinite(self._slope)):
                raise ValueError("interpolation table too steep: an axis step too small for "
                                 "its change in value gives an infinite slope")
        else:
            self._slope = np.zeros(1)
            self.xp = np.array([xp[0], xp[0]])
            self.fp = np.array([fp[0], fp[0]])
        self._xp_list = self.xp.tolist()
        self._fp_list = self.fp.tolist()
        self._slope_list = self._slope.tolist()
        self._last = len(self._xp_list) - 2

    def __call__(self, x) -> np.ndarray:
        x = np.clip(np.asarray(x, dtype=float), self.xp[0], self.xp[-1])
        j = np.clip(np.searchsorted(self.xp, x, side="right") - 1, 0, self._last)
        return self.fp[j] + self._slope[j] * (x - self.xp[j])

    def scalar(self, x: float) -> float:
        xp = self._xp_list
        x = min(max(x, xp[0]), xp[-1])
        j = min(max(bisect.bisect_right(xp, x) - 1, 0), self._last)
        return self._fp_list[j] + self._slope_list[j] * (x - xp[j])
