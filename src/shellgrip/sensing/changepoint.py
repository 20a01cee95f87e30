"""Exact penalised optimal partitioning (the problem MATLAB ``ischange`` solves).

VERIFICATION.md #13: ``ischange(x, method, 'Threshold', tau)`` minimises

    sum over segments of cost(segment) + tau * (number of changes)

Costs, from prefix sums (O(1) per segment):

* ``'mean'``: the segment's sum of squared deviations from its mean;
* ``'linear'``: the residual sum of squares of a separate least-squares line y = a + b x
  per segment (discontinuous between segments).

The dynamic program F(t) = min_s F(s) + cost(s, t) + tau is solved exactly, with PELT's
pruning (Killick et al. 2012: a last-change candidate s with F(s) + cost(s, t) > F(t) can
never be optimal again, because these costs satisfy cost(a, b) + cost(b, c) <= cost(a, c)).
It equals ruptures ``Pelt(jump=1, min_size=2)`` with cost ``l2`` ('mean') or
``CostLinear`` ('linear'); tests check that.  Change indices follow MATLAB: a change at
index c means sample c is the first of a new segment.

:class:`OptimalPartition` is fed samples one at a time or in chunks (the offline call just
feeds everything), and also answers the streaming question "which first change is already
certain?": every future optimal partition's last change lies in the pruned candidate set
(plus the newest ``min_size`` samples), and each candidate's own optimal partition is
fixed, so once all candidates share the same first change that change is final
(:meth:`OptimalPartition.certain_first_change`), and while they disagree the final first
change lies within their range (:meth:`OptimalPartition.first_change_bounds`).  The
work per sample is O(number of surviving candidates): O(1) when changes are frequent,
O(n) within one long homogeneous segment.
"""

from __future__ import annotations

import math

import numpy as np

COSTS = ("mean", "linear")


class OptimalPartition:
    """Incremental exact solver of the penalised partitioning problem.

    Parameters
    ----------
    penalty : float >= 0, tau, in the cost's units (squared units of y).
    cost : 'mean' or 'linear'.
    min_size : int >= 2, the shortest allowed segment (samples).

    Feed data with :meth:`extend` (y, and x for 'linear'; x is the regressor).
    """

    def __init__(self, penalty: float, cost: str = "linear", min_size: int = 2):
        penalty = float(penalty)
        if not (np.isfinite(penalty) and penalty >= 0):
            raise ValueError(f"penalty must be a finite number >= 0, got {penalty!r}")
        if cost not in COSTS:
            raise ValueError(f"cost must be one of {COSTS}, got {cost!r}")
        if isinstance(min_size, bool) or int(min_size) != min_size or min_size < 2:
            raise ValueError(f"min_size must be an integer >= 2, got {min_size!r}")
        self.penalty = penalty
        self.cost = cost
        self.min_size = int(min_size)
        self.n = 0
        cap = 1024
        # prefix sums, index t holds the sum over samples [0, t)
        self._S = np.zeros((5, cap + 1))  # rows: x, y, xx, xy, yy
        self._F = np.full(cap + 1, np.inf)
        self._F[0] = 0.0
        self._last = np.zeros(cap + 1, dtype=np.int64)  # optimal last change before t
        self._first = np.zeros(cap + 1, dtype=np.int64)  # first change of that partition
        self._cand = np.zeros(1, dtype=np.int64)  # admissible last-change candidates
        self._cS = np.zeros((5, 1))  # their prefix sums, kept contiguous for speed
        self._cF = np.zeros(1)  # and their F
        self._shift: tuple[float, float] | None = None

    # -- data ---------------------------------------------------------------------------
    def _grow(self, need: int) -> None:
        cap = self._F.size - 1
        if need <= cap:
            return
        new = max(need, 2 * cap)
        S = np.zeros((5, new + 1))
        S[:, : cap + 1] = self._S
        F = np.full(new + 1, np.inf)
        F[: cap + 1] = self._F
        last = np.zeros(new + 1, dtype=np.int64)
        last[: cap + 1] = self._last
        first = np.zeros(new + 1, dtype=np.int64)
        first[: cap + 1] = self._first
        self._S, self._F, self._last, self._first = S, F, last, first

    def extend(self, y, x=None) -> None:
        """Append samples y (m,) (and regressor x (m,) for 'linear'), then run the DP."""
        y = np.atleast_1d(np.asarray(y, dtype=float))
        if x is None:
            if self.cost == "linear":
                raise ValueError("the 'linear' cost needs the regressor x")
            x = np.zeros_like(y)
        x = np.atleast_1d(np.asarray(x, dtype=float))
        if y.ndim != 1 or x.shape != y.shape:
            raise ValueError(f"y and x must be 1-D of equal length, got {y.shape}, {x.shape}")
        if not (np.all(np.isfinite(y)) and np.all(np.isfinite(x))):
            raise ValueError("change-point data must be finite (got NaN or inf)")
        m = y.size
        if m == 0:
            return
        if self._shift is None:
            # shifting by the first sample keeps the prefix sums small
            self._shift = (float(x[0]), float(y[0]))
        xs = x - self._shift[0]
        ys = y - self._shift[1]
        n0 = self.n
        self._grow(n0 + m)
        S = self._S
        vals = (xs, ys, xs * xs, xs * ys, ys * ys)
        for r in range(5):
            # sequential accumulation continued from the previous total: chunking-invariant
            seg = np.concatenate(([S[r, n0]], vals[r]))
            S[r, n0: n0 + m + 1] = np.cumsum(seg)
        for t in range(n0 + 1, n0 + m + 1):
            self._step(t)
        self.n = n0 + m

    def push(self, y: float, x: float = 0.0) -> None:
        """Append one sample (floats; x is the regressor, ignored by 'mean').  Same result
        as :meth:`extend` with one-element arrays, faster."""
        if not (math.isfinite(y) and math.isfinite(x)):
            raise ValueError("change-point data must be finite (got NaN or inf)")
        if self._shift is None:
            self._shift = (float(x), float(y))
        if self.cost == "mean":
            x = self._shift[0]
        xs = x - self._shift[0]
        ys = y - self._shift[1]
        n = self.n
        self._grow(n + 1)
        col = self._S[:, n]
        self._S[:, n + 1] = (col[0] + xs, col[1] + ys, col[2] + xs * xs, col[3] + xs * ys,
                             col[4] + ys * ys)
        self.n = n + 1
        self._step(n + 1)

    def segment_cost(self, s, t: int) -> np.ndarray:
        """Cost of segments [s, t) for an array of starts s (samples already fed)."""
        s = np.asarray(s, dtype=np.int64)
        return self._cost_from(self._S[:, s], t - s.astype(float), self._S[:, t])

    def _cost_from(self, Ss: np.ndarray, k: np.ndarray, St: np.ndarray) -> np.ndarray:
        # Ss: (5, m) prefix sums at the segment starts, k: (m,) lengths, St: (5,) at the end
        Sy = St[1] - Ss[1]
        vy = (St[4] - Ss[4]) - Sy * Sy / k
        if self.cost == "mean":
            return np.maximum(vy, 0.0, out=vy)
        Sx = St[0] - Ss[0]
        Sxx = St[2] - Ss[2]
        vx = Sxx - Sx * Sx / k
        cxy = (St[3] - Ss[3]) - Sx * Sy / k
        # a segment whose x spread is lost in rounding has no slope: its cost is vy
        np.maximum(vx, 1e-12 * Sxx + np.finfo(float).tiny, out=vx)
        rss = vy - cxy * cxy / vx
        return np.maximum(rss, 0.0, out=rss)

    def _step(self, t: int) -> None:
        ms = self.min_size
        new = t - ms
        if new >= ms:  # F(new) is finite only if [0, new) can hold a segment
            self._cand = np.append(self._cand, new)
            self._cS = np.concatenate((self._cS, self._S[:, new: new + 1]), axis=1)
            self._cF = np.append(self._cF, self._F[new])
        elif t < ms:
            return
        cand = self._cand
        base = self._cost_from(self._cS, t - cand.astype(float), self._S[:, t])
        base += self._cF
        j = int(np.argmin(base))
        Ft = float(base[j]) + self.penalty
        s = int(cand[j])
        self._F[t] = Ft
        self._last[t] = s
        self._first[t] = t if s == 0 else self._first[s]  # t: "no change yet"
        keep = base <= Ft
        if not keep.all():
            self._cand = cand[keep]
            self._cS = self._cS[:, keep]
            self._cF = self._cF[keep]

    # -- answers ------------------------------------------------------------------------
    def changes(self) -> list[int]:
        """Change indices (first sample of each new segment) of the optimal partition of all
        samples fed so far, increasing."""
        out = []
        t = self.n
        if t < self.min_size:
            return out
        while True:
            s = int(self._last[t])
            if s == 0:
                break
            out.append(s)
            t = s
        return out[::-1]

    def total_cost(self) -> float:
        """Minimal penalised cost F(n) (penalty counted once per segment)."""
        return float(self._F[self.n])

    def partition_cost(self, changes) -> float:
        """Penalised cost of a given partition of the samples fed so far (for tests)."""
        edges = [0, *[int(c) for c in changes], self.n]
        tot = 0.0
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            tot += float(self.segment_cost(np.array([a]), b)[0]) + self.penalty
        return tot

    def first_change_bounds(self) -> tuple[int, int] | None:
        """Range (lo, hi) in which the first change of every future optimal partition lies,
        or None while "no change at all before the newest samples" is still possible.

        Every future optimal partition passes through a surviving candidate or one of the
        newest min_size samples, whose own optimal partitions are already fixed; so its
        first change is one of theirs.  A point whose partition has no change yet counts
        as its own first change.
        """
        n = self.n
        if n < self.min_size:
            return None
        cand = self._cand
        if cand.size and cand[0] == 0:
            return None
        recent = np.arange(max(n - self.min_size + 1, self.min_size), n + 1)
        firsts = self._first[np.concatenate((cand, recent))]
        return int(firsts.min()), int(firsts.max())

    def certain_first_change(self) -> int | None:
        """The first change of every future optimal partition, if already decided."""
        b = self.first_change_bounds()
        if b is None or b[0] != b[1] or b[0] >= self.n - self.min_size + 1:
            return None
        return b[0]


def optimal_partition(y, penalty: float, cost: str = "linear", x=None,
                      min_size: int = 2) -> list[int]:
    """Change indices of the exact penalised optimal partition of y (see module doc).

    y: (n,); x: (n,) regressor for 'linear' (default: sample index).  penalty in squared
    units of y.  Returns increasing indices c (sample c starts a new segment).
    """
    y = np.asarray(y, dtype=float)
    if cost == "linear" and x is None:
        x = np.arange(y.size, dtype=float)
    op = OptimalPartition(penalty, cost, min_size)
    op.extend(y, x)
    return op.changes()
