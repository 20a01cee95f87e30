"""Regime metrics of a gripper deflation (SPEC section 5).

Pure functions of a simulated (or measured) deflation:

* :func:`resample_uniform` puts a P-V curve on uniform steps of dVbar (default 0.01), the
  sampling M_DC is defined on;
* :func:`drop_metric` is M_DC, the largest relative drop between consecutive readings;
* :func:`ovalisation` is M_CF, the ovalisation of the equator along the deformation's own
  principal axes (from the n = 2 Fourier component of the radial displacement);
* :func:`detect_onset` finds the onset of buckling (pressure drop or slope change) and names
  the method it used;
* :func:`classify` turns (M_DC, M_CF) into the regime: 1 destructive, 2 constructive,
  3 film deformation.

Conventions: dVbar = dV / V0 is negative in deflation (the stroke runs from 0 to -0.84), P > 0
in deflation (suction), pressures in Pa (or any consistent unit: every metric here is a ratio).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

#: SPEC section 5 defaults
DC_THRESHOLD = 0.15
CF_THRESHOLD = 0.10
DV_STEP = 0.01
#: the states of a run M_CF may be read at for the classification: at the end of the
#: stroke, or its largest value along the stroke (M_CF_max); :func:`classifying_cf`
CF_AT = ("end", "max")
#: the reading that classifies unless told otherwise (since session 22; docs/sweep.md)
DEFAULT_CF_AT = "max"


class Regime(enum.IntEnum):
    """The three deflation regimes of SPEC section 5."""

    DESTRUCTIVE = 1
    CONSTRUCTIVE = 2
    FILM = 3

    @property
    def label(self) -> str:
        return REGIME_NAMES[int(self)]


REGIME_NAMES = {1: "destructive", 2: "constructive", 3: "film deformation"}


def _curve_arrays(dVbar, P) -> tuple[np.ndarray, np.ndarray]:
    v = np.asarray(dVbar, dtype=float).ravel()
    p = np.asarray(P, dtype=float).ravel()
    if v.shape != p.shape:
        raise ValueError(f"dVbar and P must have the same length, got {v.size} and {p.size}")
    if v.size < 2:
        raise ValueError(f"a P-V curve needs at least 2 readings, got {v.size}")
    good = np.isfinite(v) & np.isfinite(p)
    if not good.all():
        raise ValueError(
            f"P-V curve has {int((~good).sum())} non-finite readings (first at index "
            f"{int(np.argmin(good))}); drop them before computing metrics"
        )
    return v, p


def advancing_readings(progress) -> np.ndarray:
    """(N,) mask of the readings whose ``progress`` exceeds every earlier reading's.

    The volume-controlled branch of a path that may step back (an arc-length path through
    a snap-back): the first arrival at each stroke, what a syringe-driven experiment sees.
    """
    progress = np.asarray(progress, dtype=float)
    if progress.size == 0:
        return np.zeros(0, dtype=bool)
    running = np.maximum.accumulate(progress)
    keep = np.empty(progress.size, dtype=bool)
    keep[0] = True
    keep[1:] = progress[1:] > running[:-1]
    return keep


def resample_uniform(dVbar, P, step: float = DV_STEP) -> tuple[np.ndarray, np.ndarray]:
    """The P-V curve at uniform volume steps, starting at its first reading.

    Args:
        dVbar: (N,) normalised volume change along the run (either sign; the direction of
            travel is that of the last reading from the first).
        P: (N,) pressures at those readings.
        step: spacing of the output in |dVbar| (> 0).

    Returns:
        (v, p): (M,) arrays, v = dVbar[0] + s * k * step for k = 0.. while within the stroke
        (s = direction of travel), p linearly interpolated.

    A run driven by volume can still step back in volume (an arc-length path through a
    snap-back).  A volume-controlled experiment cannot: it jumps at constant volume to the
    far branch.  So the curve is first reduced to its readings that advance the stroke
    beyond every earlier reading (the first arrival at each volume); the backtracking
    part of the path is dropped, which turns a snap-back into the jump the experiment sees.
    """
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"resampling step must be a finite number > 0 (in dVbar), got {step!r}")
    v, p = _curve_arrays(dVbar, P)
    direction = 1.0 if v[-1] >= v[0] else -1.0
    progress = direction * (v - v[0])
    keep = advancing_readings(progress)
    s_keep, p_keep = progress[keep], p[keep]
    if s_keep[-1] <= 0:
        raise ValueError("the P-V curve does not advance in volume: cannot resample it")
    n = int(math.floor(s_keep[-1] / step + 1e-9))
    s_out = step * np.arange(n + 1)
    return v[0] + direction * s_out, np.interp(s_out, s_keep, p_keep)


def relative_drops(P) -> np.ndarray:
    """(P_k - P_{k+1}) / P_k for consecutive readings, shape (N-1,).

    Readings with P_k <= 0 (the unloaded start of a deflation) have no meaningful relative
    drop and give NaN.
    """
    p = np.asarray(P, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        d = (p[:-1] - p[1:]) / p[:-1]
    d[p[:-1] <= 0] = np.nan
    return d


def drop_metric(dVbar, P, step: float = DV_STEP) -> tuple[float, int | None]:
    """M_DC on the curve resampled at uniform dVbar steps (SPEC section 5).

    M_DC = | max_k (P_k - P_{k+1}) / P_k | over the resampled readings with P_k > 0.  When no
    reading drops (a curve that only rises) there is no drop and M_DC = 0: the literal
    absolute value of a negative maximum would report the smallest *rise* as a drop.

    Returns:
        (M_DC, k): k indexes the resampled curve (the reading before the drop), None if no drop.
    """
    _, p = resample_uniform(dVbar, P, step)
    d = relative_drops(p)
    if not np.isfinite(d).any():
        return 0.0, None
    k = int(np.nanargmax(d))
    if d[k] <= 0:
        return 0.0, None
    return float(abs(d[k])), k


@dataclass(frozen=True)
class Ovalisation:
    """M_CF of an equator and how it was measured.

    Attributes:
        M_CF: | d13_def/d13_ref - d24_def/d24_ref |, dimensionless.
        axis_angle: angle (rad) of the first principal axis (r1 -> r3) in the equator plane,
            measured in the in-plane basis (e1, e2); the axis of largest outward n = 2
            displacement.
        n2_amplitude: amplitude of the n = 2 radial displacement harmonic (m, or the unit of
            the positions).
        ratio_13: |r1 - r3|_def / |r1 - r3|_ref.
        ratio_24: |r2 - r4|_def / |r2 - r4|_ref.
        e1, e2: (3,) orthonormal in-plane basis of the reference equator.
    """

    M_CF: float
    axis_angle: float
    n2_amplitude: float
    ratio_13: float
    ratio_24: float
    e1: tuple[float, float, float]
    e2: tuple[float, float, float]


def _periodic_interpolant(angle: np.ndarray, values: np.ndarray):
    """Periodic cubic spline of values (m, k) over angle (m,) in [0, 2 pi)."""
    from scipy.interpolate import CubicSpline

    order = np.argsort(angle)
    a = angle[order]
    y = values[order]
    if np.any(np.diff(a) <= 1e-12):
        raise ValueError("equator nodes must have distinct angular positions")
    a_ext = np.concatenate([a, [a[0] + 2 * np.pi]])
    y_ext = np.concatenate([y, y[:1]], axis=0)
    return CubicSpline(a_ext, y_ext, axis=0, bc_type="periodic")


def ovalisation(reference, deformed) -> Ovalisation:
    """M_CF of the equator along the principal axes of its n = 2 deformation (SPEC section 5).

    Args:
        reference: (m, 3) equator node positions before deformation (a closed ring of nodes,
            any order, any angular spacing; m >= 8).
        deformed: (m, 3) the same nodes after deformation.

    The equator plane and its centre come from the reference nodes (least-squares plane).
    The radial displacement u_r(phi) of each node (in-plane, along its reference radial
    direction) is projected on cos 2phi and sin 2phi (trapezoidal rule over the sorted
    angles); the phase gives the principal axis phi0 of the ovalisation.  The four points
    r1..r4 at phi0, phi0 + pi/2, phi0 + pi, phi0 + 3pi/2 are then located on the equator
    by periodic cubic-spline interpolation of the node positions in the reference angle,
    so they need not fall on mesh nodes.  Rigid motions of the deformed ring do not change
    the result (distances only).
    """
    X = np.asarray(reference, dtype=float)
    Y = np.asarray(deformed, dtype=float)
    if X.ndim != 2 or X.shape[1] != 3 or X.shape != Y.shape:
        raise ValueError(
            f"reference and deformed equators must both have shape (m, 3), got "
            f"{X.shape} and {Y.shape}"
        )
    if X.shape[0] < 8:
        raise ValueError(f"need at least 8 equator nodes to resolve n = 2, got {X.shape[0]}")
    if not (np.isfinite(X).all() and np.isfinite(Y).all()):
        raise ValueError("equator positions contain non-finite values")
    c = X.mean(axis=0)
    _, _, vt = np.linalg.svd(X - c)
    e1, e2 = vt[0], vt[1]
    rel = X - c
    phi = np.mod(np.arctan2(rel @ e2, rel @ e1), 2 * np.pi)
    er = np.outer(np.cos(phi), e1) + np.outer(np.sin(phi), e2)
    u_r = np.einsum("ij,ij->i", Y - X, er)

    order = np.argsort(phi)
    a = phi[order]
    u = u_r[order]
    a_ext = np.concatenate([a, [a[0] + 2 * np.pi]])
    u_ext = np.concatenate([u, u[:1]])
    a2 = np.trapezoid(u_ext * np.cos(2 * a_ext), a_ext) / np.pi
    b2 = np.trapezoid(u_ext * np.sin(2 * a_ext), a_ext) / np.pi
    phi0 = 0.5 * math.atan2(b2, a2)

    ref_spline = _periodic_interpolant(phi, X)
    def_spline = _periodic_interpolant(phi, Y)
    angles = np.mod(phi0 + np.array([0.0, 0.5, 1.0, 1.5]) * np.pi, 2 * np.pi)
    r_ref = ref_spline(angles)
    r_def = def_spline(angles)
    ratio_13 = np.linalg.norm(r_def[0] - r_def[2]) / np.linalg.norm(r_ref[0] - r_ref[2])
    ratio_24 = np.linalg.norm(r_def[1] - r_def[3]) / np.linalg.norm(r_ref[1] - r_ref[3])
    return Ovalisation(
        M_CF=float(abs(ratio_13 - ratio_24)),
        axis_angle=float(np.mod(phi0, np.pi)),
        n2_amplitude=float(math.hypot(a2, b2)),
        ratio_13=float(ratio_13),
        ratio_24=float(ratio_24),
        e1=tuple(float(x) for x in e1),
        e2=tuple(float(x) for x in e2),
    )


@dataclass(frozen=True)
class Onset:
    """Onset of buckling on a P-V curve.

    Attributes:
        dVbar: volume at the onset (NaN when none was found).
        P: pressure at the onset (same unit as the curve; NaN when none).
        method: ``"pressure_drop"`` (the reading before the largest relative drop of the
            resampled curve), ``"slope_change"`` (breakpoint of the best continuous
            two-segment linear fit, accepted when the slope changes by more than
            ``min_slope_change``), ``"bifurcation"`` (given by a solver) or ``"none"``.
        slope_ratio: slope after / slope before the breakpoint (slope_change only, else NaN).
    """

    dVbar: float
    P: float
    method: str
    slope_ratio: float = math.nan


def hinge_fit(x, y, min_points: int = 3) -> tuple[int, float, float, float]:
    """Best continuous two-segment linear fit y ~ a + b x + c max(x - x_k, 0).

    Every interior reading x_k (at least ``min_points`` readings on each side) is tried as
    the breakpoint; the one with the smallest residual sum of squares wins.

    Returns:
        (k, slope_before, slope_after, rss).
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = x.size
    if n < 2 * min_points + 1:
        raise ValueError(f"a two-segment fit needs at least {2 * min_points + 1} readings, "
                         f"got {n}")
    best = (None, math.nan, math.nan, math.inf)
    for k in range(min_points, n - min_points):
        A = np.column_stack([np.ones(n), x, np.maximum(x - x[k], 0.0)])
        coef, *_ = np.linalg.lstsq(A, y, rcond=None)
        rss = float(np.sum((A @ coef - y) ** 2))
        if rss < best[3]:
            best = (k, float(coef[1]), float(coef[1] + coef[2]), rss)
    return best


def detect_onset(
    dVbar,
    P,
    step: float = DV_STEP,
    dc_threshold: float = DC_THRESHOLD,
    min_slope_change: float = 0.3,
) -> Onset:
    """Onset of buckling: at the pressure drop if M_DC > dc_threshold, else at a slope change.

    Both tests run on the curve resampled at uniform steps (:func:`resample_uniform`), with
    the stroke |dVbar| as the abscissa so that slopes are positive on a stiffening curve.
    The slope change is the breakpoint of :func:`hinge_fit`; it counts as an onset only if
    |slope_after / slope_before - 1| > min_slope_change, otherwise the method is "none".
    """
    v, p = resample_uniform(dVbar, P, step)
    m_dc, k = drop_metric(dVbar, P, step)
    if k is not None and m_dc > dc_threshold:
        return Onset(float(v[k]), float(p[k]), "pressure_drop")
    if v.size < 7:
        return Onset(math.nan, math.nan, "none")
    stroke = np.abs(v - v[0])
    kb, s1, s2, _ = hinge_fit(stroke, p)
    ratio = s2 / s1 if s1 != 0 else math.inf
    if abs(ratio - 1.0) > min_slope_change:
        return Onset(float(v[kb]), float(p[kb]), "slope_change", float(ratio))
    return Onset(math.nan, math.nan, "none", float(ratio))


def classify(
    M_DC: float,
    M_CF: float,
    dc_threshold: float = DC_THRESHOLD,
    cf_threshold: float = CF_THRESHOLD,
) -> Regime:
    """The regime of SPEC section 5 from the two metrics.

    M_DC > dc_threshold -> 1 destructive; otherwise M_CF > cf_threshold -> 2 constructive;
    otherwise 3 film deformation.
    """
    for name, val in (("M_DC", M_DC), ("M_CF", M_CF)):
        if not (isinstance(val, (int, float, np.floating)) and math.isfinite(val) and val >= 0):
            raise ValueError(f"{name} must be a finite number >= 0, got {val!r}")
    if M_DC > dc_threshold:
        return Regime.DESTRUCTIVE
    if M_CF > cf_threshold:
        return Regime.CONSTRUCTIVE
    return Regime.FILM


def classifying_cf(M_CF: float, M_CF_max: float, cf_at: str = "end") -> float:
    """The ovalisation :func:`classify` is given: ``M_CF`` (the end of the stroke) for
    ``cf_at="end"``, ``M_CF_max`` (the largest along it) for ``"max"`` (SPEC section 5
    does not name the state; docs/sweep.md, "Which ovalisation classifies")."""
    if cf_at not in CF_AT:
        raise ValueError(f"cf_at must be one of {CF_AT}, got {cf_at!r}")
    return M_CF_max if cf_at == "max" else M_CF


def classification_margin(
    M_DC: float,
    M_CF: float,
    dc_threshold: float = DC_THRESHOLD,
    cf_threshold: float = CF_THRESHOLD,
) -> float:
    """Relative distance of (M_DC, M_CF) to the nearest class boundary (>= 0).

    Destructive: (M_DC - t_DC)/t_DC.  Otherwise the smaller of (t_DC - M_DC)/t_DC and
    |M_CF - t_CF|/t_CF.  Zero on a boundary; a design with a small margin is uncertain.
    """
    if M_DC > dc_threshold:
        return (M_DC - dc_threshold) / dc_threshold
    return min((dc_threshold - M_DC) / dc_threshold, abs(M_CF - cf_threshold) / cf_threshold)
