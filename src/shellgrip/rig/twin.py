"""Digital twin of the rig: syringe + tubes + gripper cavity + an object, in air.

Model (assumptions, also in docs/rig.md):

1. **Gas**: the air in syringe + tubes + cavity is one isothermal ideal gas at uniform
   pressure (Boyle's law, SPEC section 7): ``p_atm V0_sys = P_abs (V0_sys + s - dV_cav)``
   with ``s`` the plunger's net withdrawn volume and ``dV_cav`` the cavity's volume loss.
   No flow resistance in the tubes (at 70 mL/min through a few mm of bore the pressure
   drop is a few Pa), no leaks, no temperature change.
2. **Cavity**: quasi-static; its suction follows the gripper's P-V relation ``P = f(x)``
   (:class:`CavityPV`, from a solver curve or a stored 3D curve) where ``x`` is the volume
   loss due to the pressure alone (the *elastic* part).  Between curve points ``f`` is
   linear; beyond its ends it is extended with the end slopes (flagged by
   :attr:`DigitalTwin.extrapolated`).  Inertia and viscoelasticity are neglected (the pump
   takes ~20 s per stroke; the shell's dynamics are ~10 ms).
3. **Object** (:class:`GraspObject`): a sphere of radius ``r`` resting on the table with
   its top at ``top_z``.  While the table holds it against the film (the film is lowered
   below ``top_z`` by ``delta``), it pushes the film in by the volume of the spherical cap,
   ``V_press = pi delta^2 (3r - delta) / 3`` (the film is assumed to wrap the cap); then
   ``dV_cav = x + V_press``: the gas is compressed and the suction drops below the
   object-free reference at the same cavity volume (SPEC section 8, contact).  Lifting the
   gripper takes the table away, so ``V_press`` follows the geometry at all times.  When
   the shell buckles (``x`` passes the first local maximum of ``f``, the limit point)
   while in contact, the object is *grasped*: the lobes close on it at ``x_touch = x_b +
   touch_gap`` and, beyond, deforming them further takes extra suction, a penalty contact
   stiffness ``P = f(x) + k_hold (x - x_touch)`` for ``x > x_touch``.  At the same cavity
   volume the suction is then above the reference (SPEC section 8, release metric while
   held).  On inflation, when ``x`` falls back below ``x_touch`` the lobes leave the
   object: it is released and the curve is the reference again.  These object rules are
   a phenomenological approximation chosen to reproduce the signatures of SPEC section 8,
   not a contact-mechanics computation.

The equilibrium ``g(x) = p_atm V0_sys - (p_atm - P(x)) (V0_sys + s - x - V_press) = 0``
is solved on a fine grid of ``x``; the root nearest the previous state is taken, so
a fold of the gas-loaded system (possible for soft cavities and large gas volumes) jumps
to the other branch as a real snap-through would.

Ground truth (:attr:`DigitalTwin.events`): contact, buckling, release with time, cavity
volume change and pressure, as the detectors of :mod:`shellgrip.sensing` should find them.
"""

from __future__ import annotations

import csv
import math
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from shellgrip.analysis.regimes import advancing_readings
from shellgrip.rig.compressibility import P_ATM


@dataclass(frozen=True)
class CavityPV:
    """The cavity's quasi-static suction-volume relation.

    Attributes:
        dV: (n,) volume loss of the cavity (m^3), strictly increasing.
        P: (n,) gauge suction (Pa) at each dV.
        V0: undeformed cavity volume (m^3), for dVbar = dV / V0.
        source: where the curve came from (file, solver, fixture).
    """

    dV: np.ndarray
    P: np.ndarray
    V0: float
    source: str = ""

    def __post_init__(self):
        dV = np.asarray(self.dV, dtype=float)
        P = np.asarray(self.P, dtype=float)
        if dV.ndim != 1 or dV.shape != P.shape or dV.size < 2:
            raise ValueError(f"CavityPV needs two 1-D arrays of equal length >= 2, got shapes "
                             f"{dV.shape} and {P.shape}")
        if not (np.all(np.isfinite(dV)) and np.all(np.isfinite(P))):
            raise ValueError("CavityPV: dV and P must be finite")
        if np.any(np.diff(dV) <= 0):
            i = int(np.argmax(np.diff(dV) <= 0)) + 1
            raise ValueError(f"CavityPV: dV must increase strictly (point {i}: {dV[i]!r} m^3 "
                             f"after {dV[i - 1]!r}); a curve that folds back in volume needs "
                             "its volume-controlled branch")
        if not (self.V0 > 0):
            raise ValueError(f"CavityPV: V0 must be > 0 m^3, got {self.V0!r}")
        dV.setflags(write=False)
        P.setflags(write=False)
        object.__setattr__(self, "dV", dV)
        object.__setattr__(self, "P", P)

    @classmethod
    def from_arrays(cls, dV, P, V0: float, normalized: bool = False,
                    source: str = "arrays") -> CavityPV:
        """From arrays; ``normalized=True`` means ``dV`` is dVbar = dV / V0.

        Either sign convention is accepted: the solvers write dVbar = (V - V0) / V0 < 0 in
        deflation, the trial files dV > 0; a curve whose volumes run negative is flipped.
        A path that steps back in volume (an arc-length path through a snap-back) is
        reduced to its volume-controlled branch: the readings that advance the stroke
        beyond every earlier one (what a syringe-driven experiment follows).
        """
        dV = np.asarray(dV, dtype=float) * (V0 if normalized else 1.0)
        P = np.asarray(P, dtype=float)
        if dV.size and np.nanmean(dV) < 0:
            dV = -dV
        keep = advancing_readings(dV)
        return cls(dV[keep], P[keep], V0, source)

    @classmethod
    def from_csv(cls, path, V0: float) -> CavityPV:
        """Read a curve CSV with columns ``dVbar,P_Pa`` (``shellgrip deflate --out``) or
        ``dV_mL,P_Pa``; lines starting with ``#`` are comments."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise OSError(f"cannot read the P-V curve {path}: {exc.strerror}") from None
        rows = [r for r in csv.reader(ln for ln in text.splitlines()
                                      if ln.strip() and not ln.lstrip().startswith("#"))]
        if not rows:
            raise ValueError(f"{path}: empty P-V curve file")
        header = [c.strip() for c in rows[0]]
        if "P_Pa" not in header or not ({"dVbar", "dV_mL"} & set(header)):
            raise ValueError(f"{path}:1: a P-V curve needs columns dVbar,P_Pa (or dV_mL,P_Pa), "
                             f"got {header}")
        jp = header.index("P_Pa")
        norm = "dVbar" in header
        jv = header.index("dVbar" if norm else "dV_mL")
        dv, p = [], []
        for k, r in enumerate(rows[1:], start=2):
            try:
                dv.append(float(r[jv]))
                p.append(float(r[jp]))
            except (ValueError, IndexError):
                raise ValueError(f"{path}:{k}: cannot read row {r}") from None
        dv_a = np.asarray(dv)
        return cls.from_arrays(dv_a if norm else dv_a * 1e-6, np.asarray(p), V0,
                               normalized=norm, source=str(path))

    @classmethod
    def from_design(cls, design, **solver_options) -> CavityPV:
        """Compute the curve with the deflation solver (when installed).

        Calls ``shellgrip.analysis.deflate.deflate(design, **solver_options)`` (default
        the axisymmetric solver, stroke 0.84, no bifurcation checks: the twin needs the
        axisymmetric P-V path) and reads ``dVbar`` and ``P_Pa`` from its result.
        """
        try:
            from shellgrip.analysis import deflate as deflate_mod
        except ImportError:
            raise ValueError("the deflation solver (shellgrip.analysis.deflate) is not "
                             "available in this installation; pass a P-V curve file instead "
                             "(CSV with columns dVbar,P_Pa, e.g. from 'shellgrip deflate "
                             "--out DIR')") from None
        from shellgrip.jaxconfig import ensure_x64

        ensure_x64()
        solver_options.setdefault("check_bifurcation", False)
        res = deflate_mod.deflate(design, **solver_options)
        V0 = design.cavity_volume

        def get(*names):
            for n in names:
                v = res.get(n) if isinstance(res, dict) else getattr(res, n, None)
                if v is not None:
                    return np.asarray(v, dtype=float)
            raise ValueError(f"deflate() result has none of {names}")

        return cls.from_arrays(get("dVbar"), get("P_Pa", "P", "pressure"), V0,
                               normalized=True, source="shellgrip.analysis.deflate")

    def to_csv(self, path) -> Path:
        path = Path(path)
        lines = ["dVbar,P_Pa"] + [f"{float(v) / self.V0!r},{float(p)!r}" for v, p in
                                  zip(self.dV, self.P, strict=True)]
        path.write_text("\n".join(lines) + "\n")
        return path

    def pressure(self, dV):
        """Suction (Pa) at elastic volume loss ``dV`` (m^3, any shape); linear in between,
        end slopes beyond the ends."""
        x = np.asarray(dV, dtype=float)
        p = np.interp(x, self.dV, self.P)
        lo = (self.P[1] - self.P[0]) / (self.dV[1] - self.dV[0])
        hi = (self.P[-1] - self.P[-2]) / (self.dV[-1] - self.dV[-2])
        p = np.where(x < self.dV[0], self.P[0] + lo * (x - self.dV[0]), p)
        return np.where(x > self.dV[-1], self.P[-1] + hi * (x - self.dV[-1]), p)

    @property
    def limit_point(self) -> tuple[float, float] | None:
        """(dV, P) of the first local maximum of P (the buckling limit point), or None if
        P never decreases."""
        d = np.diff(self.P)
        idx = np.flatnonzero((d[:-1] > 0) & (d[1:] <= 0))
        if idx.size == 0:
            return None
        i = int(idx[0]) + 1
        return float(self.dV[i]), float(self.P[i])


def illustrative_buckling_curve(V0: float, p_buckle: float = 200.0, xb: float = 0.3,
                                drop_width: float = 0.02, drop_ratio: float = 0.75,
                                x_end: float = 1.0, prebuckling_curvature: float = 0.0,
                                n: int = 500) -> CavityPV:
    """An ILLUSTRATIVE P-V curve with a buckling snap (not a solver result), in dVbar:

    * pre-buckling, ``P = p_b (x / xb) (1 + c (1 - x / xb))`` for ``x <= xb`` with
      ``c = prebuckling_curvature`` (0: linear), still rising at the limit point, as a
      shell does before it snaps;
    * the snap under volume control, a linear drop to ``drop_ratio p_b`` over
      ``drop_width``;
    * post-buckling, ``P = drop_ratio p_b + 2 p_b (x - x_d)^2`` (plateau, then the lobes
      stiffen), ``x_d = xb + drop_width``.

    Used by tests as a documented closed-form fixture and by the demo when no solver
    curve is available; its ``source`` says ``"illustrative curve (not a solver result)"``.
    """
    if not (0 < xb < xb + drop_width < x_end):
        raise ValueError("need 0 < xb < xb + drop_width < x_end")
    xd = xb + drop_width
    x = np.unique(np.concatenate([np.linspace(0.0, xb, n // 3), np.linspace(xb, xd, 8),
                                  np.linspace(xd, x_end, n - n // 3)]))
    pre = p_buckle * (x / xb) * (1.0 + prebuckling_curvature * (1.0 - x / xb))
    drop = p_buckle * (1.0 - (1.0 - drop_ratio) * (x - xb) / drop_width)
    post = drop_ratio * p_buckle + 2.0 * p_buckle * (x - xd) ** 2
    P = np.where(x <= xb, pre, np.where(x <= xd, drop, post))
    return CavityPV(x * V0, P, V0, "illustrative curve (not a solver result)")


@dataclass(frozen=True)
class GraspObject:
    """A sphere on the table under the gripper.

    Attributes:
        radius: sphere radius (m).
        top_z: height of its top (m) in the frame of the arm's TCP z after subtracting
            ``DigitalTwin.film_offset`` (i.e. the film touches the object when
            ``z_tcp - film_offset == top_z``).
        hold_stiffness: k_hold (Pa/m^3), extra suction per volume of lobe deformation
            beyond the touch point while grasped; 1e7 Pa/m^3 = 10 Pa/mL.
        touch_gap: x_touch - x_b (m^3), the further volume loss between the buckling
            point and the lobes touching the object (2 mL: after the snap).
    """

    radius: float = 0.015
    top_z: float = 0.0
    hold_stiffness: float = 1e7
    touch_gap: float = 2e-6

    def __post_init__(self):
        if not (self.radius > 0):
            raise ValueError(f"object radius must be > 0 m, got {self.radius!r}")
        if not (self.hold_stiffness >= 0 and self.touch_gap >= 0):
            raise ValueError("hold_stiffness and touch_gap must be >= 0")

    def cap_volume(self, delta: float) -> float:
        """Volume (m^3) of the spherical cap of height ``delta`` (clipped to [0, 2r])."""
        d = min(max(delta, 0.0), 2 * self.radius)
        return math.pi * d * d * (3 * self.radius - d) / 3.0


@dataclass
class TwinEvent:
    """A ground-truth key point: kind, time (s), cavity volume change (m^3), suction (Pa)."""

    kind: str
    t: float
    dV: float
    p: float
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"kind": self.kind, "t_s": self.t, "dV_m3": self.dV, "dV_mL": self.dV * 1e6,
                "p_Pa": self.p, **self.extra}


class DigitalTwin:
    """The coupled syringe-gas-cavity-object system (see the module docstring).

    Args:
        pv: the cavity's :class:`CavityPV`.
        V_syringe0: gas volume in the syringe at the start (m^3), e.g. 50, 100, 150 mL.
        V_tubes: gas volume of the tubes and fittings (m^3).
        obj: :class:`GraspObject`, or None for a reference run (no object).
        plunger: callable ``() -> s`` net withdrawn volume (m^3) now (the pump simulator's
            :meth:`~shellgrip.rig.pump_sim.SyringePumpModel.net_withdrawn`), or None.
        arm_z: callable ``() -> z`` TCP height (m) now, or None (the film stays at
            ``film_z0``).
        film_offset: TCP height minus film height (m).
        clock: the shared clock.
        p_atm: atmospheric pressure (Pa).
    """

    def __init__(self, pv: CavityPV, V_syringe0: float = 100e-6, V_tubes: float = 5e-6,
                 obj: GraspObject | None = None, plunger=None, arm_z=None,
                 film_offset: float = 0.0, clock=None, p_atm: float = P_ATM,
                 grid_points: int = 6000):
        if not (V_syringe0 >= 0 and V_tubes >= 0):
            raise ValueError("V_syringe0 and V_tubes must be >= 0 m^3")
        self.pv = pv
        self.V_syringe0 = float(V_syringe0)
        self.V_tubes = float(V_tubes)
        self.V0_sys = self.V_syringe0 + self.V_tubes + pv.V0
        self.obj = obj
        self.plunger = plunger
        self.arm_z = arm_z
        self.film_offset = float(film_offset)
        self.clock = clock
        self.p_atm = float(p_atm)
        lp = pv.limit_point
        self.x_buckle = lp[0] if lp is not None else math.inf
        span = pv.dV[-1] - pv.dV[0]
        self._grid = np.linspace(pv.dV[0] - 0.3 * span, pv.dV[-1] + 0.3 * span, grid_points)
        self._fgrid = pv.pressure(self._grid)
        self._lock = threading.RLock()
        # state
        self.x = 0.0
        self.p = float(pv.pressure(0.0))
        self.dV_cav = 0.0
        self.s = 0.0
        self.V_press = 0.0
        self.x_touch = math.inf
        self.in_contact = False
        self.grasped = False
        self.released = False
        self.buckled = False
        self.extrapolated = False
        self.events: list[TwinEvent] = []
        self._inputs: tuple | None = None  # (t, s, z) of the last update_along
        self.history: list[tuple[float, float, float, float, float]] = []  # t,s,dVc,p,x
        self.last_p = self.p
        self._s_peak = 0.0  # the largest stroke so far: below it the syringe is inflating
        self._prev = None   # (t, x, dV_cav, delta) of the previous update

    # -- equilibrium ----------------------------------------------------------------------
    def _holding(self) -> bool:
        return self.grasped and not self.released and self.obj is not None

    def total_pressure(self, x):
        """Suction (Pa) at elastic volume loss x (m^3): the cavity curve plus the hold
        stiffness while an object is grasped."""
        p = self.pv.pressure(x)
        if self._holding():
            p = p + self.obj.hold_stiffness * np.maximum(np.asarray(x) - self.x_touch, 0.0)
        return p

    def equilibrium(self, s: float, V_press: float, x_prev: float | None = None) -> float:
        """Elastic volume loss x (m^3) that balances the gas for plunger stroke ``s`` and
        object volume ``V_press``; the root nearest ``x_prev`` (default: current x)."""
        g = self._grid
        f = self._fgrid
        if self._holding():
            f = f + self.obj.hold_stiffness * np.maximum(g - self.x_touch, 0.0)
        r = self.p_atm * self.V0_sys - (self.p_atm - f) * (self.V0_sys + s - g - V_press)
        sc = np.flatnonzero(np.sign(r[:-1]) * np.sign(r[1:]) <= 0)
        if sc.size == 0:
            raise ValueError(f"digital twin: no equilibrium for a stroke of {s * 1e6:.3g} mL "
                             "within the P-V curve's range (extend the curve)")
        x0, x1, r0, r1 = g[sc], g[sc + 1], r[sc], r[sc + 1]
        with np.errstate(invalid="ignore", divide="ignore"):
            roots = np.where(r1 != r0, x0 - r0 * (x1 - x0) / (r1 - r0), x0)
        ref = self.x if x_prev is None else x_prev
        j = int(np.argmin(np.abs(roots - ref)))
        if r0[j] == 0.0:
            return float(x0[j])
        if r1[j] == 0.0:
            return float(x1[j])

        def resid(x):  # the exact residual, to polish the grid root
            return float(self.p_atm * self.V0_sys - (self.p_atm - self.total_pressure(x))
                         * (self.V0_sys + s - x - V_press))

        return float(brentq(resid, float(x0[j]), float(x1[j]), xtol=1e-16, rtol=1e-13))

    def update(self, t: float, s: float, z_tcp: float | None = None) -> float:
        """Advance the state to time ``t`` (s) with plunger stroke ``s`` (m^3) and TCP height
        ``z_tcp`` (m); returns the suction (Pa).  Calls must come in time order.

        Event times are interpolated linearly between this call and the previous one (the
        simulators call at irregular intervals), at the crossing of the event's threshold.
        """
        with self._lock:
            self.s = float(s)
            prev = self._prev
            delta = None
            if self.obj is not None and z_tcp is not None:
                delta = self.obj.top_z - (z_tcp - self.film_offset)
                self.V_press = self.obj.cap_volume(delta)
                if delta > 0 and not self.in_contact and not self.grasped:
                    self.in_contact = True
                    x = self.equilibrium(self.s, self.V_press)
                    f = 1.0
                    if prev is not None and prev[3] is not None and prev[3] < 0 < delta:
                        f = -prev[3] / (delta - prev[3])
                    self._record("contact", prev, t, x, f)
                elif delta <= 0:
                    self.in_contact = False
            x = self.equilibrium(self.s, self.V_press)
            if not self.buckled and x >= self.x_buckle:
                self.buckled = True
                if self.in_contact and self.obj is not None:
                    self.grasped = True
                    self.x_touch = self.x_buckle + self.obj.touch_gap
                    x = self.equilibrium(self.s, self.V_press, x)
                f = 1.0
                if prev is not None and prev[1] < self.x_buckle <= x:
                    f = (self.x_buckle - prev[1]) / (x - prev[1])
                self._record("buckling", prev, t, x, f, grasped=self.grasped)
            if self._holding() and x < self.x_touch and self.s < self._s_peak:
                self.released = True
                f = 1.0
                if prev is not None and prev[1] >= self.x_touch > x:
                    f = (prev[1] - self.x_touch) / (prev[1] - x)
                self._record("release", prev, t, x, f)
            self._s_peak = max(self._s_peak, self.s)
            self._set_state(x)
            self._prev = (t, x, self.dV_cav, delta)
            self.history.append((t, self.s, self.dV_cav, self.p, self.x))
            if len(self.history) > 200000:
                del self.history[:100000]
            return self.p

    def _set_state(self, x: float) -> None:
        self.x = x
        self.dV_cav = x + self.V_press
        self.p = float(self.total_pressure(x))
        self.extrapolated = bool(x < self.pv.dV[0] or x > self.pv.dV[-1])
        self.last_p = self.p

    def _record(self, kind: str, prev, t: float, x: float, frac: float, **extra) -> None:
        """An event between the previous call ``prev`` = (t, x, dV_cav, delta) and now, at
        the fraction ``frac`` of the interval where its threshold was crossed."""
        self._set_state(x)
        t_ev, dv_ev, x_ev = t, self.dV_cav, x
        if prev is not None and 0.0 <= frac < 1.0:
            t_ev = prev[0] + frac * (t - prev[0])
            dv_ev = prev[2] + frac * (self.dV_cav - prev[2])
            x_ev = prev[1] + frac * (x - prev[1])
        self.events.append(TwinEvent(kind, t_ev, dv_ev, float(self.total_pressure(x_ev)),
                                     extra))

    def _inputs_now(self, t_default: float) -> tuple:
        """(t, s, z) now: the clock's time (``t_default`` without a clock), the plunger
        stroke (0 without a plunger) and the TCP height (None without an arm)."""
        t = self.clock.now() if self.clock is not None else t_default
        s = self.plunger() if self.plunger is not None else 0.0
        z = self.arm_z() if self.arm_z is not None else None
        return t, s, z

    def update_along(self, times) -> np.ndarray:
        """Advance through ``times`` (s, ascending, after the previous call's last time and
        at most the clock's time), with the plunger stroke and the TCP height taken now
        and interpolated linearly in time from the previous call's; returns the suction
        (Pa) at each time.  The sensor simulator's pressure source.

        Interpolating the inputs (continuous in time) and evaluating the twin at each time
        keeps a snap -- a jump of the pressure -- at its time, where one evaluation per
        call with the pressure interpolated in between spreads it back over the whole
        interval: after a host stall of 0.8 s of wall time (4.8 s of trial time at
        speedup 6) the simulated sensor's buckling drop would start 4.8 s early -- the
        mechanism that fits a trial test that once found the buckling 4.8 s before the
        ground truth on a loaded machine."""
        times = np.asarray(times, dtype=float)
        out = np.empty(times.shape)
        # one caller at a time, in time order (a second sensor client -- a reconnect while
        # the old connection's thread still runs -- is clipped to the last time)
        with self._lock:
            t1, s1, z1 = self._inputs_now(float(times[-1]) if times.size else 0.0)
            t0, s0, z0 = self._inputs if self._inputs is not None else (t1, s1, z1)
            for k, t in enumerate(times):
                t = max(float(t), t0)
                f = 1.0 if t1 <= t0 else min((t - t0) / (t1 - t0), 1.0)
                s = s0 + f * (s1 - s0)
                z = None if z1 is None else (z1 if z0 is None else z0 + f * (z1 - z0))
                out[k] = self.update(t, s, z)
                self._inputs = (t, s, z)
        return out

    def absolute_pressure(self) -> float:
        return self.p_atm - self.p

    def ground_truth(self) -> dict:
        """Key points and model parameters, JSON-able."""
        with self._lock:
            return {"events": [e.to_dict() for e in self.events],
                    "V0_system_m3": self.V0_sys, "V_syringe0_m3": self.V_syringe0,
                    "V_tubes_m3": self.V_tubes, "V_cavity_m3": self.pv.V0,
                    "pv_source": self.pv.source, "x_buckle_m3": self.x_buckle,
                    "object": None if self.obj is None else {
                        "radius_m": self.obj.radius, "top_z_m": self.obj.top_z,
                        "hold_stiffness_Pa_per_mL": self.obj.hold_stiffness * 1e-6,
                        "touch_gap_mL": self.obj.touch_gap * 1e6},
                    "grasped": self.grasped, "released": self.released}
