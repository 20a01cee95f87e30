"""Deflation of the closed gripper in 3D (SPEC sections 4 and 5): the ``solver="shell"`` path.

The cavity volume is prescribed exactly, V(u) = V_target(t), with the pressure as the
constraint's Lagrange multiplier, and the gripper is followed through its instabilities by

* ``method="dynamic"``: HHT-alpha implicit dynamics (:mod:`shellgrip.solvers.dynamics`)
  over the 20 s period, lumped mass from the rubbers' density, stiffness-proportional
  Rayleigh damping beta = 0.01 s, steps adapted within [1e-4, 0.05] s (SPEC: up to
  0.2 s); the kinetic and strain energies are logged at every increment so that
  quasi-static conditions can be checked (kinetic / strain << 1);
* ``method="static"``: arc-length continuation of the static equilibrium in the
  (displacement, prescribed volume) space (:func:`static_path`), which also traces the
  unstable branches of a snap (the metrics then see the curve a volume-controlled
  experiment sees, see :func:`shellgrip.analysis.regimes.resample_uniform`).

The constraint is normalised, g = (V(u) - V_target) / V0, so the multiplier is lam = p V0
with p the gauge pressure on the shell (outward positive); the reported pressure follows
SPEC: P = -p > 0 in deflation (suction).  dVbar = (V - V0) / V0 with V0 the volume of the
(imperfect) discrete mesh.

Outputs, written as the run goes (``out`` folder): ``curve.csv`` (increment, time_s, dVbar,
P_Pa, P_norm = P / (E hbar^3), kinetic_J, strain_J, iterations, dt_s), ``equator.npz``
(reference and per-increment equator node positions, m), ``snapshots.pvd`` + ``vtu/*.vtu``
(a ParaView time series of the deformed mesh), and at the end ``pv_curve.png`` (with the
onset marked) and ``summary.json``.  A run that cannot converge stops with the reason in
the summary and keeps what it has written.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from shellgrip.analysis import regimes
from shellgrip.shell.contact import film_shell_gap
from shellgrip.shell.gripper import GripperMesh, GripperModel, gripper_model
from shellgrip.solvers.dynamics import REJECTION_FIELDS, DynamicsOptions

METHODS = ("dynamic", "static", "arclength")  # "arclength" is a name for "static"
#: the states M_CF may be read at for the classification (:attr:`Deflate3DOptions.cf_at`)
CF_AT = regimes.CF_AT
CSV_FIELDS = ("increment", "time_s", "dVbar", "P_Pa", "P_norm", "kinetic_J", "strain_J",
              "iterations", "dt_s", "contact_gap_m", "contact_force_N", "film_on_shell")

#: a film vertex lies on the shell when its gap is below this fraction of the mid-surface
#: distance (h + t) / 2 of two faces in contact (penalty contact overlaps them slightly)
ON_SHELL_GAP = 0.1
#: a run that stopped with at least this fraction of its film vertices on the shell has
#: closed its cavity: the film lies on the whole shell and the stroke cannot go on (thick
#: designs reach it before dVbar = -0.84; see :func:`final_metrics`)
CLOSED_FRACTION = 0.95


#: summary fields counting the dynamic steps whose Newton iteration failed (each retried
#: with a smaller dt), with the Newton iterations and Newton matrices they cost: the
#: integrator's own counters
REJECTION_KEYS = REJECTION_FIELDS


def cavity_closed(stopped: str | None, on_shell) -> bool:
    """A run that stopped (``stopped``: its stop message) with :data:`CLOSED_FRACTION` of
    its film vertices on the shell at the last reading (``on_shell``: (K,) per reading)."""
    return bool(stopped is not None and on_shell is not None and len(on_shell)
                and on_shell[-1] >= CLOSED_FRACTION)


@dataclass(frozen=True)
class Deflate3DOptions:
    """Options of :func:`deflate3d` (SI; defaults from SPEC sections 4 and 5).

    Attributes:
        to: stroke |dVbar| at the end (0.84).
        method: ``"dynamic"`` or ``"static"`` (arc-length).
        mesh: :class:`~shellgrip.shell.gripper.GripperMesh` resolution.
        imperfection: amplitude of each dome mode as a fraction of h (0.01); 0 = none.
        imperfection_file: optional .npz replacing the dome modes
            (:func:`shellgrip.shell.imperfections.file_imperfection`).
        period: duration of the volume ramp (s) (dynamic).
        dt_initial, dt_min, dt_max: time steps (s) (dynamic).  dt_max = 0.05 s (since
            session 8; SPEC's range is 1e-4 to 0.2 s): on a snapping thin design the snap
            volume and M_DC converge in the time step only from 0.05 s down (onset -0.45
            at 0.2 and 0.1 s, -0.28 at 0.05 and 0.025 s, where the static path has its
            volume limit point at -0.266; docs/deflation.md).
        alpha: HHT alpha, default -1/3 (the most dissipative): the volume ramp starts
            with a velocity jump that the exact constraint imposes at once, and with
            alpha = -0.05 the resulting step-to-step ringing of the pressure decays only by
            0.9 per step (measured on the coarse default design), at -1/3 by 0.5.
        rayleigh_beta: stiffness-proportional damping (s).
        damping_tangent: ``"step_start"`` (default): the damping matrix beta K_t is frozen
            at the start of each step, so the Newton matrix is exact; with ``"current"``
            (K_t at the iterate, its u-derivative left out) Newton converged only linearly
            (0.4-0.8 per iteration) in every snap of the design table and failed at dt_min.
        damping_stiffness: ``"psd"`` (default): the Rayleigh damping is beta K_d, K_d the
            tangent assembled from the positive semi-definite part of every element and
            contact-pair Hessian (``GripperModel.internal(damping=True)``), so it always
            dissipates; ``"tangent"``: beta K_t (sessions 1-4).  After buckling K_t is
            indefinite and beta K_t did negative work: measured on (hbar 0.0367, tbar
            0.055) at dVbar -0.80, the "damping" fed 0.19 J into one step (kinetic energy
            0.02 -> 0.20 J) while the energy check, which counted that work as
            dissipation, saw the balance hold; the run then failed at dt_min.
        max_iterations: Newton iterations per increment.
        ds_initial, ds_max, ds_min: arc-length steps in |dVbar| units (static).
        dv_step: resampling step of M_DC (dVbar); dc_threshold, cf_threshold: SPEC 0.15, 0.10.
        cf_at: which equator ovalisation decides constructive against film deformation:
            ``"max"`` (default since session 22; M_CF_max, the largest over the stroke)
            or ``"end"`` (M_CF at the end of the stroke, or where a run with its cavity
            closed stopped; the default until session 22).  SPEC section 5 does not say
            at which state M_CF is read.  On thick shells the two differ: the shell
            ovalises mid-stroke and the film, once it lies on the shell, presses it
            round again, and that late contact stage is what the mesh changes -- M_CF at
            the end 0.276 / 0.044 / 0.022 at N = 16 / 32 / 48 for (0.0747, 0.04),
            M_CF_max 0.78 / 0.69 / 0.68; over ten designs run on 32 and 48 nodes
            M_CF_max moved 1-9 % where large, the end value fell 30-80 % (docs/sweep.md,
            session 21).  A classification on a quantity the mesh has not settled is no
            classification, so "max" decides by default.  Both values are reported
            whichever decides.
        snapshot_dv: |dVbar| between VTU snapshots.
        rtol: Newton tolerance on the residual relative to the force scale E hbar^3 R^2.
        turn_back: the static path stops when it recedes by this much in |dVbar| from its
            farthest point (a volume limit point); max_increments: static path length cap.
        contact: frictionless penalty contact film-shell and shell-shell
            (:class:`shellgrip.shell.contact.PenaltyContact`); False lets the surfaces pass
            through each other (the earlier behaviour, for comparison).
        contact_stiffness: penalty stiffness (Pa/m); None: the softer material's E over
            the smaller thickness.
        energy_tol: dynamic: reject (and retry with a smaller dt) a step whose kinetic +
            strain + contact energy grows by more than this fraction beyond the work of
            the cavity pressure (:class:`~shellgrip.solvers.dynamics.DynamicsOptions`);
            with penalty contact HHT can otherwise gain energy from nothing (measured:
            pressure swings of +-30 kPa and a false "snap" on the (0.04, 0.06) design).
            The reference energy has a floor of E hbar^3 V0 / 100 (the start from rest).
            None: no check.
        energy_excess: dynamic: a step that still gains energy at dt_min -- "project":
            accept it with the velocities scaled down so that the step's energy
            balance holds (the excess taken out of the kinetic energy; a numerical device
            for this quasi-static run, not physics; the energy removed is reported as
            ``energy_removed_J`` and as a fraction of the largest strain energy); "stop":
            stop the run there (regime undetermined; default).
        newton: dynamic: "modified" (the default since session 12: the factorised tangent
            is kept while each correction cuts the residual by 4x;
            ``shellgrip.solvers.dynamics.DynamicsOptions.newton``; the same class as full
            Newton on the 10 designs compared in docs/deflation.md, 1.1-1.6x faster) or
            "full" Newton (the tangent at every iterate that takes a correction; the
            converging iterate is evaluated without it).
        stall_check: dynamic: from this Newton iteration on, a step whose residual has not
            halved over the last 3 iterations is given up and retried with a smaller dt
            (0: off, the default; ``DynamicsOptions.stall_check``: faster where many
            steps stall, but it moved the snap of a destructive design).
        stop_when_decided: end the run as soon as its class can no longer change: when
            the curve so far, resampled at ``dv_step``, already drops by more than
            ``dc_threshold`` between two readings (:func:`decided_drop`).  M_DC only grows
            as the stroke goes on and a design with M_DC above the threshold is
            destructive whatever M_CF does (SPEC section 5), so the class is the one the
            whole stroke would give; M_DC, M_CF, M_CF_max and the onset are those of the
            stroke up to there (the summary's ``decided`` says where; ``completed`` is
            false).  Off by default (SPEC's runs go to the end of the stroke); for
            sweeps, which need the class (``shellgrip sweep run --stop-when-decided``).
            Constructive and film-deformation classes are never decided early: a later
            snap or a later ovalisation can still change them.
    """

    to: float = 0.84
    method: str = "dynamic"
    mesh: GripperMesh = field(default_factory=GripperMesh)
    imperfection: float = 0.01
    imperfection_file: str | None = None
    period: float = 20.0
    dt_initial: float = 0.02
    dt_min: float = 1e-4
    dt_max: float = 0.05
    alpha: float = -1.0 / 3.0
    rayleigh_beta: float = 0.01
    max_iterations: int = 15
    damping_tangent: str = "step_start"
    damping_stiffness: str = "psd"
    ds_initial: float = 0.01
    ds_max: float = 0.02
    ds_min: float = 1e-5
    dv_step: float = regimes.DV_STEP
    dc_threshold: float = regimes.DC_THRESHOLD
    cf_threshold: float = regimes.CF_THRESHOLD
    # not in the repr: the checkpoint's tag hashes repr(options), and the classification
    # does not change the path (a run resumes whatever cf_at, and checkpoints written
    # before the option existed stay valid)
    cf_at: str = field(default=regimes.DEFAULT_CF_AT, repr=False)
    snapshot_dv: float = 0.04
    rtol: float = 1e-6
    turn_back: float = 0.05
    max_increments: int = 2000
    contact: bool = True
    contact_stiffness: float | None = None
    energy_tol: float | None = 0.02
    energy_excess: str = "stop"
    newton: str = "modified"
    stall_check: int = 0
    # not in the repr (the checkpoint's tag): the path up to the stop is the same either way
    stop_when_decided: bool = field(default=False, repr=False)

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.method == "arclength":
            object.__setattr__(self, "method", "static")
        if not (math.isfinite(self.to) and 0 < self.to < 1):
            raise ValueError(f"stroke 'to' must be a |dVbar| in (0, 1), got {self.to!r}")
        if not (math.isfinite(self.imperfection) and self.imperfection >= 0):
            raise ValueError(f"imperfection must be a fraction of h >= 0, got "
                             f"{self.imperfection!r}")
        if not (self.period > 0):
            raise ValueError(f"period must be > 0 s, got {self.period!r}")
        DynamicsOptions(stall_check=self.stall_check)  # the integrator's own check of it
        if self.damping_stiffness not in ("psd", "tangent"):
            raise ValueError(f"damping_stiffness must be 'psd' or 'tangent', got "
                             f"{self.damping_stiffness!r}")
        if self.energy_excess not in ("stop", "project"):
            raise ValueError(f"energy_excess must be 'stop' or 'project', got "
                             f"{self.energy_excess!r}")
        if self.newton not in ("full", "modified"):
            raise ValueError(f"newton must be 'full' or 'modified', got {self.newton!r}")
        if self.cf_at not in CF_AT:
            raise ValueError(f"cf_at must be one of {CF_AT}, got {self.cf_at!r}")
        if not isinstance(self.stop_when_decided, bool):
            raise ValueError(f"stop_when_decided must be True or False, got "
                             f"{self.stop_when_decided!r}")


@dataclass(frozen=True)
class Deflation3D:
    """Result of :func:`deflate3d` (arrays per accepted increment, SI).

    Attributes:
        time: (K,) s; dVbar: (K,); P: (K,) suction (Pa); kinetic, strain: (K,) J;
        iterations: (K,) Newton iterations; volume_error: (K,) |V - V_target| / V0.
        equator: (K, m, 3) equator node positions (m); equator_reference: (m, 3) perfect.
        regime, regime_name, M_DC, M_CF (at the end), M_CF_max (over the run; which of
        the two classifies is ``options.cf_at``), onset
        (:class:`~shellgrip.analysis.regimes.Onset`), onset_nonaxisym_dVbar (first
        increment with M_CF > 0.01: the 3D departure from axisymmetry).
        stopped: None if the stroke was completed, else the reason.
        decided: None, or where a run with ``options.stop_when_decided`` ended because its
            class could no longer change (the stroke is then not completed, nor stopped).
    """

    design: object
    options: Deflate3DOptions
    time: np.ndarray
    dVbar: np.ndarray
    P: np.ndarray
    kinetic: np.ndarray
    strain: np.ndarray
    iterations: np.ndarray
    volume_error: np.ndarray
    equator: np.ndarray
    equator_reference: np.ndarray
    regime: int
    regime_name: str
    M_DC: float
    M_CF: float
    M_CF_max: float
    onset: regimes.Onset
    onset_nonaxisym_dVbar: float
    mesh: dict
    imperfection: dict
    timings: dict
    elapsed_s: float
    files: dict
    stopped: str | None = None
    V0: float = math.nan
    final_u: np.ndarray | None = None
    model: object = None
    stability_lost_dVbar: float = math.nan
    contact_gap: np.ndarray | None = None
    film_on_shell: np.ndarray | None = None
    energy_removed: float = 0.0
    energy_projections: int = 0
    rejections: dict = field(default_factory=dict)
    decided: str | None = None

    def _first_contact(self) -> int | None:
        """Index of the first increment where the film touches the shell (gap <= 0: the
        penalty contact lets the faces overlap by p_c / k), None if never."""
        if self.contact_gap is None:
            return None
        hit = np.flatnonzero(self.contact_gap <= 0)
        return int(hit[0]) if hit.size else None

    @property
    def contact_dVbar(self) -> float:
        """First dVbar where the film touches the shell, NaN if never."""
        k = self._first_contact()
        return math.nan if k is None else float(self.dVbar[k])

    @property
    def M_CF_contact(self) -> float:
        """M_CF at the first increment where the film touches the shell (NaN if it never
        does).  On thick designs that first touch is the joint corner closing onto the
        first ring of film nodes, at an angle the ring spacing sets, so this moves with the
        mesh (0.80 / 0.67 / 0.37 at N = 16 / 32 / 48 for (0.0747, 0.04); docs/sweep.md,
        session 21).  Reported beside M_CF and M_CF_max; never used to classify."""
        k = self._first_contact()
        if k is None or k >= len(self.equator):
            return math.nan
        return float(regimes.ovalisation(self.equator_reference, self.equator[k]).M_CF)

    @property
    def M_CF_classifying(self) -> float:
        """The ovalisation the regime was read from: M_CF, or M_CF_max with
        ``options.cf_at == "max"``."""
        return regimes.classifying_cf(self.M_CF, self.M_CF_max, self.options.cf_at)

    @property
    def cavity_closed(self) -> bool:
        """The run stopped with its film on the shell (:data:`CLOSED_FRACTION` of the film
        vertices within :data:`ON_SHELL_GAP` of contact): the cavity has closed."""
        return cavity_closed(self.stopped, self.film_on_shell)

    def final_points(self) -> np.ndarray:
        """(n, 3) deformed vertex positions at the last increment (m)."""
        return self.model.points(self.final_u)

    @property
    def increments(self) -> int:
        return int(len(self.time) - 1)

    def summary(self) -> dict:
        """The JSON summary (field names of issue 5)."""
        d = self.design
        return {
            "solver": "shell", "method": self.options.method,
            "hbar": d.hbar, "tbar": d.tbar, "R_m": d.R, "h_m": d.h, "t_m": d.t,
            "regime": self.regime, "regime_name": self.regime_name,
            "M_DC": self.M_DC, "M_CF": self.M_CF, "M_CF_max": self.M_CF_max,
            "onset_dVbar": self.onset.dVbar, "onset_P_Pa": self.onset.P,
            "onset_method": self.onset.method,
            "onset_nonaxisym_dVbar": self.onset_nonaxisym_dVbar,
            "stability_lost_dVbar": self.stability_lost_dVbar,
            "contact_dVbar": self.contact_dVbar, "M_CF_contact": self.M_CF_contact,
            "film_on_shell_end": (float(self.film_on_shell[-1]) if self.film_on_shell is not
                                  None and self.film_on_shell.size else math.nan),
            "cavity_closed": self.cavity_closed,
            "P_max_Pa": float(np.max(self.P)) if self.P.size else math.nan,
            "dVbar_end": float(self.dVbar[-1]) if self.dVbar.size else math.nan,
            "completed": self.stopped is None and self.decided is None,
            "stopped": self.stopped, "decided": self.decided,
            "increments": self.increments, "elapsed_s": self.elapsed_s,
            "timings_s": self.timings,
            "kinetic_to_strain_max": _ke_ratio(self.kinetic, self.strain),
            "energy_removed_J": self.energy_removed,
            "energy_projections": self.energy_projections,
            **{k: self.rejections.get(k, 0) for k in REJECTION_KEYS},
            "energy_removed_ratio": (self.energy_removed / float(np.max(self.strain))
                                     if self.strain.size and np.max(self.strain) > 0
                                     else math.nan),
            "volume_error_max": float(np.max(self.volume_error)) if self.volume_error.size
            else math.nan,
            "V0_m3": self.V0, "mesh": self.mesh, "imperfection": self.imperfection,
            "thresholds": {"dc": self.options.dc_threshold, "cf": self.options.cf_threshold,
                           "dv_step": self.options.dv_step, "cf_at": self.options.cf_at},
            "curve_csv": self.files.get("curve_csv"), "files": self.files,
        }


def _ke_ratio(kin, strain) -> float:
    s = np.asarray(strain)
    k = np.asarray(kin)
    ok = s > 1e-3 * (s.max() if s.size else 0.0)
    return float(np.max(k[ok] / s[ok])) if ok.any() else math.nan


class _Checkpoint:
    """``checkpoint.npz`` of a run: the path's state (the dynamic integrator's, or the
    arc-length continuation's), the curve so far and the snapshot list, tagged with a
    hash of the design and options (a checkpoint of another run, or of the other method,
    is never resumed).  Written to a temporary file and renamed, so a kill at any moment
    leaves the previous checkpoint intact."""

    def __init__(self, out: Path, design, options):
        self.path = Path(out) / "checkpoint.npz"
        spec = json.dumps({"design": design.to_dict(), "options": repr(options),
                           # 2: readings carry the film-on-shell fraction; 3: the
                           # state carries the contact's committed sides
                           "format": 3},
                          sort_keys=True, default=str)
        self.tag = hashlib.sha256(spec.encode()).hexdigest()
        self.last = -math.inf
        self.pending = None

    def maybe_save(self, state, rec, rows, writer, every: float) -> None:
        """Remember the state after an increment (its rows are the first len(rows)), write
        it when ``every`` seconds have passed since the last write."""
        now = time.perf_counter()
        self.pending = ({k: np.array(v, copy=True) for k, v in state.items()}, rec, rows,
                        len(rows), list(writer.snapshots), writer.next_snapshot)
        if now - self.last >= every:
            self.save()

    def save(self) -> None:
        if self.pending is None:
            return
        state, rec, rows, n, snaps, next_snapshot = self.pending
        arrays = {f"state_{k}": np.asarray(v) for k, v in state.items()}
        arrays.update({f"rec_{k}": np.asarray(v[:n]) for k, v in rec.items()})
        arrays["rows"] = np.asarray(rows[:n], dtype=float)
        arrays["snap_t"] = np.asarray([t for t, _ in snaps], dtype=float)
        arrays["snap_f"] = np.asarray([f for _, f in snaps], dtype=str)
        arrays["next_snapshot"] = np.asarray(next_snapshot)
        arrays["tag"] = np.asarray(self.tag)
        tmp = self.path.with_suffix(".tmp.npz")
        np.savez(tmp, **arrays)
        tmp.replace(self.path)
        self.last = time.perf_counter()
        self.pending = None

    def load(self) -> dict | None:
        if not self.path.exists():
            return None
        try:
            z = np.load(self.path, allow_pickle=False)
            if str(z["tag"]) != self.tag:
                return None
            state = {k[6:]: z[k] for k in z.files if k.startswith("state_")}
            # scalars were saved from Python floats and ints: give them back as such
            state = {k: v.item() if v.ndim == 0 else v for k, v in state.items()}
            rec = {k[4:]: list(z[k]) for k in z.files if k.startswith("rec_")}
            rows = [[int(r[0]), *map(float, r[1:7]), int(r[7]), *map(float, r[8:])]
                    for r in z["rows"]]
            snaps = list(zip(map(float, z["snap_t"]), map(str, z["snap_f"]), strict=True))
            return {"restart": state, "rec": rec, "rows": rows, "snapshots": snaps,
                    "next_snapshot": float(z["next_snapshot"])}
        except (OSError, KeyError, ValueError) as exc:
            raise ValueError(f"cannot resume from {self.path}: unreadable checkpoint "
                             f"({exc}); remove it to start again") from None


class _Writer:
    """Writes a run's files as it goes (CSV flushed per increment, VTU at intervals)."""

    def __init__(self, out: Path | None, model: GripperModel, snapshot_dv: float):
        self.out = out
        self.model = model
        self.snapshot_dv = snapshot_dv
        self.next_snapshot = 0.0
        self.snapshots: list[tuple[float, str]] = []
        self.files: dict = {}
        if out is None:
            return
        out.mkdir(parents=True, exist_ok=True)
        (out / "vtu").mkdir(exist_ok=True)
        self.csv_path = out / "curve.csv"
        self._fh = open(self.csv_path, "w", newline="")
        self._csv = csv.writer(self._fh)
        self._csv.writerow(CSV_FIELDS)
        self._fh.flush()
        self.files = {"curve_csv": str(self.csv_path), "equator_npz": str(out / "equator.npz"),
                      "pvd": str(out / "snapshots.pvd")}

    def row(self, values) -> None:
        if self.out is None:
            return
        self._csv.writerow([f"{v:.10g}" if isinstance(v, float) else v for v in values])
        self._fh.flush()

    def maybe_snapshot(self, k: int, t: float, dv: float, u_free, P: float, force=False):
        if self.out is None or (abs(dv) + 1e-12 < self.next_snapshot and not force):
            return
        from shellgrip.mesh.io import write_mesh

        self.next_snapshot = abs(dv) + self.snapshot_dv
        m = self.model
        disp = m.points(u_free) - m.mesh.points
        name = f"vtu/step_{k:05d}.vtu"
        write_mesh(self.out / name, m.mesh, point_data={}, displacement=disp,
                   cell_data={"part": m.part.astype(float)})
        self.snapshots.append((t, name))
        items = "\n".join(f'    <DataSet timestep="{tt:.6g}" part="0" file="{f}"/>'
                          for tt, f in self.snapshots)
        (self.out / "snapshots.pvd").write_text(
            '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
            f"  <Collection>\n{items}\n  </Collection>\n</VTKFile>\n")

    def equator(self, ref, eq_list, dv_list):
        if self.out is None:
            return
        # write then rename, so a reader never sees a half-written archive
        tmp = self.out / "equator.tmp.npz"
        np.savez(tmp, reference=ref, positions=np.array(eq_list), dVbar=np.array(dv_list))
        tmp.replace(self.out / "equator.npz")

    def close(self):
        if self.out is not None:
            self._fh.close()


def build_model(design, options: Deflate3DOptions):
    """(GripperModel, Imperfection) for a design: imperfections computed on the perfect
    mesh, then the imperfect (stress-free) model."""
    from shellgrip.shell import imperfections as imp

    kw = {"contact": options.contact, "contact_stiffness": options.contact_stiffness}
    perfect = gripper_model(design, options.mesh, **kw)
    if options.imperfection_file:
        seed = imp.file_imperfection(options.imperfection_file, perfect.mesh, design.h,
                                     options.imperfection or 0.01)
    elif options.imperfection > 0:
        seed = imp.dome_mode_imperfection(design, perfect.mesh, perfect.part,
                                          options.imperfection, options.imperfection)
    else:
        return perfect, imp.no_imperfection(perfect.mesh)
    return gripper_model(design, options.mesh, imperfection=seed.offsets, **kw), seed


class _Timer:
    def __init__(self):
        self.t = {"assembly_s": 0.0, "force_s": 0.0, "volume_s": 0.0, "energy_s": 0.0,
                  "output_s": 0.0}

    def wrap(self, key, func):
        def f(*a):
            t0 = time.perf_counter()
            try:
                return func(*a)
            finally:
                self.t[key] += time.perf_counter() - t0
        return f


def deflate3d(design, options: Deflate3DOptions = Deflate3DOptions(), out=None,
              progress=None, resume: bool = False, checkpoint_every: float = 30.0
              ) -> Deflation3D:
    """Deflate ``design`` (a GripperDesign) to dVbar = -options.to in 3D.

    Args:
        out: output folder (None: nothing written).
        progress: callable(str) for one line per increment; None prints to stderr when it
            is a TTY, False silences it.
        resume: continue the run checkpointed in ``out`` (``checkpoint.npz``, same design
            and options, either method) instead of starting again; with no usable
            checkpoint the run starts from the beginning (and says so through
            ``progress``).
        checkpoint_every: runs with ``out`` write ``checkpoint.npz`` (the path's state:
            the integrator's or the arc-length continuation's; the curve so far, the
            snapshot list) at most this often (s of wall time) and at the end; an
            interrupted run loses at most that much work.
    """
    from shellgrip.jaxconfig import ensure_x64

    ensure_x64()
    t_start = time.perf_counter()
    if progress is None:
        progress = (lambda s: print(s, file=sys.stderr, flush=True)) if sys.stderr.isatty() \
            else False
    out = Path(out) if out is not None else None
    t0 = time.perf_counter()
    model, seed = build_model(design, options)
    t_setup = time.perf_counter() - t0
    timer = _Timer()
    writer = _Writer(out, model, options.snapshot_dv)
    eq_ref = model.perfect_points[model.equator]
    rec = {"t": [], "dv": [], "P": [], "ke": [], "se": [], "it": [], "verr": [], "eq": [],
           "gap": [], "on_shell": []}
    E = design.shell.E
    p_scale = E * design.hbar ** 3
    rows: list = []  # the CSV rows, kept for the checkpoint
    if resume and out is None:
        raise ValueError("resume needs the output folder (out) of the interrupted run")
    ckpt = _Checkpoint(out, design, options) if out is not None else None
    restart = None
    if resume:
        saved = ckpt.load()
        if saved is None:
            if progress:
                progress(f"[deflate3d] no checkpoint for this design and options in {out}: "
                         "starting from the beginning")
        else:
            restart = saved["restart"]
            for key in rec:
                rec[key] = list(saved["rec"][key])
            for r in saved["rows"]:
                rows.append(r)
                writer.row(r)
            writer.snapshots = list(saved["snapshots"])
            writer.next_snapshot = saved["next_snapshot"]
            if progress:
                where = (f"t = {restart['t']:.4g} s" if options.method == "dynamic"
                         else f"dVbar = {restart['tau']:+.4f}")
                progress(f"[deflate3d] resuming at increment {restart['step']}, {where}")

    def log_state(k, t, u, lam, kin, it, dt, target):
        t1 = time.perf_counter()
        V = model.volume(u)
        dv = (V - model.V0) / model.V0
        P = -lam / model.V0
        se = model.strain_energy(u)
        rec["t"].append(t)
        rec["dv"].append(dv)
        rec["P"].append(P)
        rec["ke"].append(kin)
        rec["se"].append(se)
        rec["it"].append(it)
        rec["verr"].append(abs(V - target) / model.V0)
        x = model.points(u)
        rec["eq"].append(x[model.equator])
        g = film_shell_gap(x, model.mesh.triangles, model.part, design.h, design.t)
        rec["gap"].append(float(g.min()))
        rec["on_shell"].append(float(np.mean(g <= ON_SHELL_GAP * 0.5 * (design.h + design.t))))
        row = [k, float(t), float(dv), float(P), float(P / p_scale), float(kin),
               float(se), it, float(dt), rec["gap"][-1],
               float(model.contact_state(u)["force_N"]), rec["on_shell"][-1]]
        rows.append(row)
        writer.row(row)
        writer.maybe_snapshot(k, t, dv, u, P)
        if k % 10 == 0:
            writer.equator(eq_ref, rec["eq"], rec["dv"])
        timer.t["output_s"] += time.perf_counter() - t1
        if progress:
            progress(f"[deflate3d] inc {k:4d}  t = {t:7.3f} s  dVbar = {dv:+.4f}  "
                     f"P = {P:9.2f} Pa  Newton {it}")
        if options.stop_when_decided:
            why = decided_drop(rec["dv"], rec["P"], options)
            if why is not None:
                raise _ClassDecided(why, u)

    stopped = decided = None
    diagnostics: dict = {}
    t_path = time.perf_counter()
    u_end = None

    def save(state):
        ckpt.maybe_save(state, rec, rows, writer, checkpoint_every)

    try:
        if options.method == "dynamic":
            u_end = _run_dynamic(model, options, timer, log_state, restart=restart,
                                 checkpoint=save if ckpt is not None else None,
                                 diagnostics=diagnostics)
        else:
            u_end = static_path(model, options, timer, log_state, diagnostics,
                                restart=restart, checkpoint=save if ckpt is not None else None)
    except _PathStopped as exc:
        stopped = str(exc)
        u_end = exc.u
        if progress:
            progress(f"[deflate3d] stopped: {stopped}")
    except _ClassDecided as exc:
        decided = str(exc)
        u_end = exc.u
        if progress:
            progress(f"[deflate3d] class decided: {decided}")
    finally:  # also on Ctrl-C: the state of the last finished increment
        if ckpt is not None:
            ckpt.save()
    t_path = time.perf_counter() - t_path
    writer.equator(eq_ref, rec["eq"], rec["dv"])
    timings = dict(timer.t)
    timings["imperfection_setup_s"] = seed.setup_s
    timings["model_setup_s"] = t_setup - seed.setup_s
    timings["path_s"] = t_path
    timings["linear_solve_and_other_s"] = t_path - sum(timer.t.values())
    arr = {k: np.array(v) for k, v in rec.items()}
    metrics = final_metrics(arr["dv"], arr["P"], arr["eq"], eq_ref, options, stopped,
                            gap=arr["gap"], on_shell=arr["on_shell"])
    if decided is not None:
        if metrics["regime"] != int(regimes.Regime.DESTRUCTIVE):  # the same curve's M_DC
            raise AssertionError(f"a run decided as destructive classified as "
                                 f"{metrics['regime_name']!r}")
        metrics["regime_name"] += f" (class decided: {decided})"
    elapsed = time.perf_counter() - t_start
    files = dict(writer.files)
    res = Deflation3D(
        design=design, options=options, time=arr["t"], dVbar=arr["dv"], P=arr["P"],
        kinetic=arr["ke"], strain=arr["se"], iterations=arr["it"], volume_error=arr["verr"],
        equator=arr["eq"], equator_reference=eq_ref, mesh={
            **options.mesh.to_dict(), "n_points": model.mesh.n_points,
            "n_triangles": model.mesh.n_triangles, "n_free_dofs": model.n_free},
        imperfection=seed.to_dict(), timings=timings, elapsed_s=elapsed, files=files,
        stopped=stopped, V0=model.V0, final_u=u_end, model=model,
        stability_lost_dVbar=diagnostics.get("stability_lost_dVbar", math.nan),
        contact_gap=arr["gap"], film_on_shell=arr["on_shell"],
        energy_removed=float(diagnostics.get("energy_removed_J", 0.0)),
        energy_projections=int(diagnostics.get("energy_projections", 0)),
        rejections={k: int(diagnostics.get(k, 0)) for k in REJECTION_KEYS},
        decided=decided, **metrics)
    if out is not None:
        if u_end is not None and rec["t"]:
            writer.maybe_snapshot(len(rec["t"]) - 1, rec["t"][-1], rec["dv"][-1], u_end, 0.0,
                                  force=True)
        writer.close()
        png = out / "pv_curve.png"
        try:
            plot_pv(res, png)
            files["pv_png"] = str(png)
        except ValueError:  # too short a curve to plot metrics on
            pass
        files["summary_json"] = str(out / "summary.json")
        res = replace(res, files=files)
        (out / "summary.json").write_text(json.dumps(_clean(res.summary()), indent=2))
    return res


def _clean(o):
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, np.generic):
        return _clean(o.item())
    return o


def unresolved_snap_drop(P) -> float:
    """Relative pressure drop (P_max - P_min after it) / P_max over the readings after the
    largest pressure (0 when P never exceeds 0)."""
    p = np.asarray(P, float)
    if p.size < 2 or p.max() <= 0:
        return 0.0
    k = int(np.argmax(p))
    return float((p[k] - p[k:].min()) / p[k])


def final_metrics(dv, P, eq, eq_ref, options, stopped: str | None, gap=None,
                  on_shell=None) -> dict:
    """Regime metrics of a finished or stopped run (``stopped``: the stop message or None;
    a run that stopped within one ``dv_step`` of the end of its stroke counts as finished;
    ``gap``: (K,) smallest film-shell gap per reading, m, or None; ``on_shell``: (K,)
    fraction of the film vertices on the shell per reading, or None).

    A run that stopped with its cavity closed (the last reading has
    :data:`CLOSED_FRACTION` of the film on the shell) has reached the end of its stroke:
    the film lies on the whole shell and no volume is left to withdraw (thick designs get
    there before dVbar = -0.84: about 1 - 1.5 (hbar + tbar), a thin-layer estimate; the
    session-7 run of (0.1, 0.025) stopped at -0.815 with every film vertex within 5 % of
    contact, (0.094, 0.03) at -0.818 with 100 % within 10 %).  It is classified on the
    stroke up to there (M_DC, M_CF at the stop), unless its largest drop came in contact
    (the readings chatter there) and would make it destructive -- also where the energy
    check stopped it (session 7: (0.075, 0.09) closed at -0.815 with M_CF 0.99, then a step
    gained energy): its readings are accepted steps; the rejected one is not among them.

    A run stopped by the integrator's energy check (:data:`ENERGY_STOP`) stopped in a
    numerical instability -- energy from nothing, not a snap, which only releases strain
    energy -- so its last readings are not physics and no snap is read from them: the
    regime is 0 (undetermined).  Nor is a snap read from a stopped run whose pressure
    maximum came with the film against the shell (gap <= 0): there the penalty contact
    chatters (session 4: P swinging by a factor 2 between increments on the default
    design; two thick-shell designs, (0.094, 0.03) and (0.1, 0.025), were called "snap"
    from their last readings at dVbar -0.83, at the geometric end of the stroke)."""
    if (stopped is not None and len(dv) >= 2
            and abs(float(dv[-1])) >= options.to - options.dv_step):
        # within one resampling step of the end: the stroke is done as far as M_DC (read
        # on that step) and M_CF can tell; classified as a completed run (session 21:
        # (0.0303, 0.025) on N = 32 stopped at -0.8393 of -0.84 on the energy check)
        m = _metrics(dv, P, eq, eq_ref, options)
        if m["regime"]:
            m["regime_name"] = (f"{m['regime_name']} (run stopped at dVbar "
                                f"{float(dv[-1]):.4f}, within one dv_step of the end of "
                                f"the stroke: classified on its stroke)")
        return m
    energy_stop = stopped is not None and ENERGY_STOP in stopped
    in_contact = False
    if stopped is not None and gap is not None and len(P):
        g = np.asarray(gap, float)
        in_contact = bool(g.size == len(P) and g[int(np.argmax(P))] <= 0)
    m = _metrics(dv, P, eq, eq_ref, options, stopped is not None,
                 snap_check=options.method == "dynamic" and not energy_stop
                 and not in_contact)
    if in_contact and not energy_stop and m["regime"] == 0:
        reached = float(dv[-1]) if len(dv) else math.nan
        m["regime_name"] = (f"undetermined (run stopped at dVbar {reached:.3f} in contact, "
                            f"where the readings chatter; up to there M_DC {m['M_DC']:.3g}, "
                            f"M_CF {m['M_CF']:.3g})")
    if energy_stop:
        reached = float(dv[-1]) if len(dv) else math.nan
        m["regime_name"] = (f"undetermined (run stopped at dVbar {reached:.3f}: the integrator "
                            f"gained energy; up to there M_DC {m['M_DC']:.3g}, M_CF "
                            f"{m['M_CF']:.3g})")
    # the readings are accepted steps (a step that gains energy is not one), so a run that
    # stopped either way with its cavity closed is read on them
    if (m["regime"] == 0 and cavity_closed(stopped, on_shell) and len(on_shell) == len(P)
            and math.isfinite(m["M_DC"]) and math.isfinite(m["M_CF"])):
        reg = regimes.classify(m["M_DC"],
                               regimes.classifying_cf(m["M_CF"], m["M_CF_max"], options.cf_at),
                               options.dc_threshold, options.cf_threshold)
        drop_in_contact = False
        if reg is regimes.Regime.DESTRUCTIVE and gap is not None and len(gap) == len(P):
            k = int(np.argmin(np.abs(np.asarray(dv) - m["onset"].dVbar)))
            drop_in_contact = bool(np.asarray(gap)[k] <= 0)
        if not drop_in_contact:
            m["regime"] = int(reg)
            m["regime_name"] = (f"{reg.label} (cavity closed at dVbar {float(dv[-1]):.3f}: "
                                f"{100 * on_shell[-1]:.0f} % of the film on the shell; "
                                f"classified on the stroke up to there"
                                + ("; the last step gained energy" if energy_stop else "")
                                + ")")
    return m


def _metrics(dv, P, eq, eq_ref, options, stopped: bool = False, snap_check: bool = True
             ) -> dict:
    """Regime metrics of a run.  A dynamic run that stopped is classified only if it
    stopped in a snap: a drop of P by more than the M_DC threshold after its maximum (at an
    almost constant volume, so between two readings of the uniformly resampled curve had
    the run continued) makes it destructive with onset method ``"snap_unresolved"``;
    otherwise (and for any stopped static run, ``snap_check=False``, whose readings after
    a volume limit point recede in volume) the regime is 0 (undetermined)."""
    nan = math.nan
    none = regimes.Onset(nan, nan, "none")
    if dv.size < 2 or abs(dv[-1]) < 2 * options.dv_step:
        return {"regime": 0, "regime_name": "undetermined (curve too short)", "M_DC": nan,
                "M_CF": nan, "M_CF_max": nan, "onset": none, "onset_nonaxisym_dVbar": nan}
    m_dc, _ = regimes.drop_metric(dv, P, options.dv_step)
    cf = np.array([regimes.ovalisation(eq_ref, e).M_CF for e in eq])
    m_cf, cf_max = float(cf[-1]), float(cf.max())
    hit = np.flatnonzero(cf > 0.01)
    nonaxi = float(dv[hit[0]]) if hit.size else nan
    if stopped:
        drop = unresolved_snap_drop(P) if snap_check else 0.0
        if drop > options.dc_threshold:
            k = int(np.argmax(P))
            return {"regime": 1, "regime_name": "destructive (snap; the run stopped in it)",
                    "M_DC": max(float(m_dc), drop), "M_CF": m_cf, "M_CF_max": cf_max,
                    "onset": regimes.Onset(float(dv[k]), float(P[k]), "snap_unresolved"),
                    "onset_nonaxisym_dVbar": nonaxi}
        return {"regime": 0, "regime_name": "undetermined (run stopped)", "M_DC": float(m_dc),
                "M_CF": m_cf, "M_CF_max": cf_max,
                "onset": regimes.detect_onset(dv, P, options.dv_step, options.dc_threshold),
                "onset_nonaxisym_dVbar": nonaxi}
    reg = regimes.classify(m_dc, regimes.classifying_cf(m_cf, cf_max, options.cf_at),
                           options.dc_threshold, options.cf_threshold)
    onset = regimes.detect_onset(dv, P, options.dv_step, options.dc_threshold)
    return {"regime": int(reg), "regime_name": reg.label, "M_DC": float(m_dc), "M_CF": m_cf,
            "M_CF_max": cf_max, "onset": onset, "onset_nonaxisym_dVbar": nonaxi}


#: the words of :func:`shellgrip.solvers.dynamics.integrate`'s energy-check stop
ENERGY_STOP = "energy grows by"


class _PathEnded(Exception):
    """The path ended before the end of the stroke, at the free DOFs ``u``."""

    def __init__(self, message, u):
        super().__init__(message)
        self.u = u


class _PathStopped(_PathEnded, RuntimeError):
    """The path could not go on (the message says why)."""


class _ClassDecided(_PathEnded):
    """Raised by a run with ``stop_when_decided`` once its class cannot change."""


def decided_drop(dv, P, options) -> str | None:
    """Why the class of a run whose readings so far are ``dv``, ``P`` can no longer
    change, or None: the curve resampled at ``options.dv_step``
    (:func:`shellgrip.analysis.regimes.resample_uniform`) already drops by more than
    ``options.dc_threshold`` between two readings, and the last resampled step drops by
    less (the snap is over, so its largest drop -- M_DC and the onset of the whole stroke
    unless a later snap drops further -- is among the readings).  Every resampled reading
    lies at or before the last reading, and the readings that advance the stroke further
    only add resampled readings beyond it, so that drop stays in the whole curve and M_DC
    of the whole stroke is at least this large: destructive (SPEC section 5)."""
    if len(dv) < 2 or abs(float(dv[-1]) - float(dv[0])) < 2 * options.dv_step:
        return None  # as short as a curve :func:`final_metrics` leaves undetermined
    v, p = np.asarray(dv, float), np.asarray(P, float)
    m_dc, k = regimes.drop_metric(v, p, options.dv_step)
    if k is None or m_dc <= options.dc_threshold:
        return None
    last = regimes.relative_drops(regimes.resample_uniform(v, p, options.dv_step)[1])[-1]
    if not (last <= options.dc_threshold):  # still in the snap (NaN: P <= 0 there)
        return None
    v0 = float(dv[0])
    return (f"M_DC {m_dc:.3g} > {options.dc_threshold:g} on the stroke up to dVbar "
            f"{float(dv[-1]):.4f} (the drop after dVbar "
            f"{v0 - k * options.dv_step if dv[-1] < v0 else v0 + k * options.dv_step:.2f}); "
            "the rest of the stroke can only raise M_DC, so the run ended there "
            "(stop_when_decided)")


def _run_dynamic(model: GripperModel, o: Deflate3DOptions, timer: _Timer, log_state,
                 restart: dict | None = None, checkpoint=None, diagnostics: dict | None = None):
    """The dynamic path; ``restart``: an integrator state to continue from (resume);
    ``checkpoint(state)``: called with the integrator state after every increment;
    ``diagnostics``: receives energy_removed_J and energy_projections (velocity
    projections of the energy check) and :data:`REJECTION_KEYS` (the steps whose Newton
    iteration failed and what they cost)."""
    from shellgrip.solvers.dynamics import DynamicsError, DynamicsSystem, integrate

    V0 = model.V0
    rate = -o.to * V0 / o.period

    def target(t):
        return V0 + rate * min(t, o.period)

    def constraint(u, t):
        V, dV, H = model.volume_derivatives(u)
        return (V - target(t)) / V0, dV / V0, H / V0

    def internal_psd(u):
        # K_d assembled only when the integrator asks for it (once per accepted step)
        f, K, damping_stiffness = model.internal(u, damping="deferred")
        return f, K, timer.wrap("assembly_s", damping_stiffness)

    system = DynamicsSystem(mass=model.free_mass(),
                            internal=timer.wrap("assembly_s", (
                                internal_psd if o.damping_stiffness == "psd"
                                else model.internal)),
                            force=timer.wrap("force_s", model.internal_force),
                            energy=timer.wrap("energy_s", model.potential_energy)
                            if o.energy_tol is not None else None,
                            constraint=timer.wrap("volume_s", constraint))
    d = model.design
    f_scale = d.shell.E * d.hbar ** 3 * d.R ** 2
    dopt = DynamicsOptions(t_end=o.period, dt_initial=o.dt_initial, dt_min=o.dt_min,
                           dt_max=o.dt_max, alpha=o.alpha, rayleigh_beta=o.rayleigh_beta,
                           rtol=o.rtol, atol=o.rtol * f_scale, max_iterations=o.max_iterations,
                           damping_tangent=o.damping_tangent, energy_tol=o.energy_tol,
                           # the work of the pressure scale over 1 % of the stroke: the
                           # floor of the reference energy near the start
                           energy_scale=d.shell.E * d.hbar ** 3 * V0 * 0.01,
                           energy_excess=o.energy_excess, newton=o.newton,
                           stall_check=o.stall_check)
    u0 = np.zeros(model.n_free)
    if restart is None:
        model.commit(u0)
        log_state(0, 0.0, u0, 0.0, 0.0, 0, 0.0, V0)
    else:
        restart = dict(restart)
        sides = restart.pop("contact_sides", None)
        if model.contact is not None:
            if sides is None:
                raise ValueError("the checkpoint has no contact sides")
            model.contact.restore_sides(sides)
    last = {"u": u0 if restart is None else np.asarray(restart["u"])}

    def on_step(info):
        last["u"] = info["u"]
        model.commit(info["u"])
        if diagnostics is not None:
            diagnostics["energy_removed_J"] = info["restart"]["energy_removed"]
            diagnostics["energy_projections"] = info["restart"]["energy_projections"]
            diagnostics.update({k: info["restart"][k] for k in REJECTION_KEYS})
        log_state(info["step"], info["t"], info["u"], info["lam"], info["kinetic"],
                  info["iterations"], info["dt"], target(info["t"]))
        if checkpoint is not None:
            sides = {} if model.contact is None else {"contact_sides": model.contact.sides}
            checkpoint({**info["restart"], **sides})

    try:
        integrate(system, u0, dopt, on_step=on_step, keep_every=10**9, restart=restart)
    except DynamicsError as exc:
        if diagnostics is not None:
            diagnostics["energy_removed_J"] = exc.result.energy_removed
            diagnostics["energy_projections"] = exc.result.energy_projections
            diagnostics.update({k: getattr(exc.result, k) for k in REJECTION_KEYS})
        raise _PathStopped(str(exc), last["u"]) from None
    return last["u"]


def _bordered_lu(Kt, dg):
    """Factorisation of [[Kt, -dg], [dg^T, 0]] (the volume-bordered tangent; nonsingular
    at the pressure limit points that volume control passes), with ``solve(b)``.

    :func:`shellgrip.solvers.linear.factorize`: symmetric ordering and diagonal pivots,
    checked by each solve's residual, threshold pivoting where that fails.  The minimum
    degree ordering puts the dense border last, where its pivot (the Schur complement
    dg^T Kt^-1 dg) is nonzero.  SuperLU's default partial pivoting, used before session
    8, filled the bordered N = 32 tangent several times more (docs/deflation.md)."""
    import scipy.sparse as sp

    from shellgrip.solvers.linear import factorize

    col = sp.csc_matrix(-dg.reshape(-1, 1))
    row = sp.csr_matrix(dg.reshape(1, -1))
    return factorize(sp.bmat([[Kt, col], [row, None]], format="csc"))


def _perm_parity(p: np.ndarray) -> int:
    seen = np.zeros(p.size, bool)
    parity = 1
    for i in range(p.size):
        if not seen[i]:
            j, length = i, 0
            while not seen[j]:
                seen[j] = True
                j = p[j]
                length += 1
            if length % 2 == 0:
                parity = -parity
    return parity


def _det_sign(lu) -> int:
    """Sign of the determinant of a SuperLU-factorised matrix (L has a unit diagonal);
    ``lu`` is a SuperLU object or a checked factorisation holding one as ``lu.lu``."""
    lu = getattr(lu, "lu", lu)
    d = lu.U.diagonal()
    s = -1 if np.count_nonzero(d < 0) % 2 else 1
    return s * _perm_parity(lu.perm_r) * _perm_parity(lu.perm_c)


def static_path(model: GripperModel, o: Deflate3DOptions, timer: _Timer | None = None,
                log_state=None, diagnostics: dict | None = None, restart: dict | None = None,
                checkpoint=None):
    """Arc-length continuation of the static equilibrium under prescribed volume.

    Unknowns (u, lam, tau): f_int(u) - lam dg(u) = 0, g(u) = (V(u) - V0) / V0 = tau, and the
    arc-length condition |du|^2 / L^2 + dtau^2 = ds^2 per step (L = |du/dtau| of the
    first tangent, so both terms weigh alike).  Each Newton correction solves the
    volume-bordered tangent twice (block elimination of the arc-length row); the
    predictor follows the tangent with the orientation of the previous step, so the path
    turns around volume limit points (snap-back) instead of jumping.  The last step lands
    on tau = -o.to by plain volume control.  Returns the final free DOF vector.

    Stability along the path: the sign of det of the volume-bordered tangent is positive
    while the tangent is positive definite on the constant-volume subspace; its first
    change (an eigenvalue through zero: a bifurcation or a limit point) is stored as
    ``diagnostics["stability_lost_dVbar"]``.  The path does not switch branches there: a
    seeded imperfection decides whether it leaves the fundamental branch.

    ``checkpoint(state)`` is called after every accepted step with the continuation's
    state (the point, the step length and orientation, the stability record, the
    contact's committed sides); ``restart``, such a state, continues from it.
    """
    timer = timer or _Timer()
    V0 = model.V0
    n = model.n_free
    d = model.design
    f_scale = d.shell.E * d.hbar ** 3 * d.R ** 2
    internal = timer.wrap("assembly_s", model.internal)
    volume = timer.wrap("volume_s", model.volume_derivatives)

    def state(u, lam, tau):
        f, K = internal(u)
        V, dV, H = volume(u)
        g, dg, Hg = (V - V0) / V0, dV / V0, H / V0
        r = f - lam * dg
        return r, g - tau, (K - lam * Hg).tocsc(), dg

    def tangent(u, lam, tau):
        _, _, Kt, dg = state(u, lam, tau)
        lu = _bordered_lu(Kt, dg)
        e = np.zeros(n + 1)
        e[-1] = 1.0
        z = lu.solve(e)
        sign = _det_sign(lu)
        if diagnostics is not None:
            diagnostics.setdefault("det_sign0", sign)
            if sign != diagnostics["det_sign0"] and "stability_lost_dVbar" not in diagnostics:
                diagnostics["stability_lost_dVbar"] = float(tau)
        return z[:n], z[n]

    if restart is None:
        u = np.zeros(n)
        lam = 0.0
        tau = 0.0
        model.commit(u)
        if log_state:
            log_state(0, 0.0, u, lam, 0.0, 0, 0.0, V0)
        tu, tl = tangent(u, lam, tau)
        L = max(np.linalg.norm(tu), 1e-300)
        ds = o.ds_initial * math.sqrt(2.0)
        prev = (np.zeros(n), -1.0)  # orientation: deflate first
        s_total = 0.0
        k = 0
        tau_min = 0.0
    else:
        r = restart
        u, lam, tau = np.asarray(r["u"], float), r["lam"], r["tau"]
        if u.shape != (n,):
            raise ValueError(f"the checkpoint's state has {u.shape} DOFs, the model {n}")
        if model.contact is not None:
            if "contact_sides" not in r:
                raise ValueError("the checkpoint has no contact sides")
            model.contact.restore_sides(r["contact_sides"])
        if diagnostics is not None:
            diagnostics["det_sign0"] = r["det_sign0"]
            if math.isfinite(r["stability_lost_dVbar"]):
                diagnostics["stability_lost_dVbar"] = r["stability_lost_dVbar"]
        L, ds, s_total, k, tau_min = r["L"], r["ds"], r["s_total"], r["step"], r["tau_min"]
        prev = (np.asarray(r["prev_u"], float), r["prev_tau"])
        tu, tl = tangent(u, lam, tau)
    final = False
    while True:
        norm_t = math.sqrt(1.0 + (np.linalg.norm(tu) / L) ** 2)
        sign = 1.0 if (prev[0] @ tu) / L**2 + prev[1] >= 0 else -1.0
        dtau = sign * ds / norm_t
        final = tau + dtau <= -o.to
        if final:  # land on the end of the stroke by volume control
            dtau = -o.to - tau
        u1 = u + dtau * tu
        l1 = lam + dtau * tl
        t1 = tau + dtau
        du_step, dtau_step = u1 - u, dtau
        ok = False
        history = []
        for it in range(1, o.max_iterations + 1):
            r, c1, Kt, dg = state(u1, l1, t1)
            rn = float(np.linalg.norm(r))
            history.append(rn)
            c2 = (du_step @ du_step) / L**2 + dtau_step**2 - ds**2
            if rn <= o.rtol * f_scale and abs(c1) <= 1e-12 and (final or abs(c2) <= 1e-8 * ds**2):
                ok = it > 1 or rn == 0.0
                if ok:
                    break
            lu = _bordered_lu(Kt, dg)
            rhs = -np.concatenate([r, [c1]])
            z1 = lu.solve(rhs)
            if final:
                dt_corr = 0.0
            else:
                e = np.zeros(n + 1)
                e[-1] = 1.0
                z2 = lu.solve(e)
                a_u = 2.0 * du_step / L**2
                den = a_u @ z2[:n] + 2.0 * dtau_step
                if den == 0 or not math.isfinite(den):
                    break
                dt_corr = (-c2 - a_u @ z1[:n]) / den
                z1 = z1 + dt_corr * z2
            if not np.all(np.isfinite(z1)):
                break
            u1 = u1 + z1[:n]
            l1 = l1 + z1[n]
            t1 = t1 + dt_corr
            du_step, dtau_step = u1 - u, t1 - tau
        # a corrector may land on the arc-length sphere's other crossing, behind the last
        # point (near a sharp fold): that would retrace the path, so it is a failure
        if ok and not final and k > 0 and ((u1 - u) @ prev[0]) / L**2 + (t1 - tau) * prev[1] <= 0:
            ok = False
            history.append(math.nan)
        if not ok:
            if ds <= o.ds_min * (1 + 1e-9):
                raise _PathStopped(
                    f"arc-length step did not converge at dVbar = {tau:.5f} with ds = "
                    f"ds_min = {ds:.2e}; residual history {[f'{h:.2e}' for h in history]}; "
                    "try a smaller ds_min or the dynamic method", u)
            ds = max(o.ds_min, 0.5 * ds)
            continue
        k += 1
        s_total += ds
        prev = (u1 - u, t1 - tau)
        u, lam, tau = u1, l1, t1
        model.commit(u)
        tau_min = min(tau_min, tau)
        if log_state:
            log_state(k, s_total, u, lam, 0.0, it, ds, V0 * (1.0 + tau))
        if final:
            return u
        if tau > tau_min + o.turn_back:
            # past a volume limit point the path recedes; a volume-controlled deflation
            # jumps there instead, which a static path cannot follow
            raise _PathStopped(
                f"the static path turned back at a volume limit point, dVbar = {tau_min:.4f} "
                f"(now {tau:.4f}): a volume-controlled deflation jumps there; use "
                "method='dynamic'", u)
        if k >= o.max_increments:
            raise _PathStopped(f"max_increments = {o.max_increments} reached at dVbar = "
                               f"{tau:.4f}", u)
        tu, tl = tangent(u, lam, tau)
        if it <= 4:
            ds = min(o.ds_max * math.sqrt(2.0), 1.5 * ds)
        if checkpoint is not None:
            dg = diagnostics or {}
            point = {"u": u, "lam": float(lam), "tau": float(tau), "step": k,
                     "s_total": float(s_total), "ds": float(ds), "L": float(L),
                     "prev_u": prev[0], "prev_tau": float(prev[1]),
                     "tau_min": float(tau_min), "det_sign0": int(dg.get("det_sign0", 0)),
                     "stability_lost_dVbar": float(dg.get("stability_lost_dVbar", math.nan))}
            if model.contact is not None:
                point["contact_sides"] = model.contact.sides
            checkpoint(point)


def plot_pv(res: Deflation3D, path) -> None:
    """P-V curve (P vs -dVbar) with the onset marked, and the equator ovalisation."""
    from shellgrip.plots import new_figure, save

    fig, (a1, a2) = new_figure(1, 2, figsize=(11, 4.2))
    a1.plot(-res.dVbar, res.P, "-", lw=1.2, label=f"3D shell ({res.options.method})")
    if res.dVbar.size > 2 and abs(res.dVbar[-1]) > 2 * res.options.dv_step:
        v, p = regimes.resample_uniform(res.dVbar, res.P, res.options.dv_step)
        a1.plot(-v, p, ".", ms=3, color="0.5", label=f"resampled ({res.options.dv_step})")
    if math.isfinite(res.onset.dVbar):
        a1.plot([-res.onset.dVbar], [res.onset.P], "o", color="C3", ms=8,
                label=f"onset ({res.onset.method}) dVbar = {res.onset.dVbar:.3f}")
    a1.set_xlabel("-dV / V0")
    a1.set_ylabel("suction P (Pa)")
    a1.set_title(f"hbar = {res.design.hbar:.3g}, tbar = {res.design.tbar:.3g}: "
                 f"regime {res.regime} ({res.regime_name})", fontsize=9)
    a1.legend(fontsize=8)
    if res.equator.size:
        cf = [regimes.ovalisation(res.equator_reference, e).M_CF for e in res.equator]
        a2.plot(-res.dVbar, cf)
        a2.axhline(res.options.cf_threshold, color="k", ls=":", label="M_CF threshold")
        a2.set_xlabel("-dV / V0")
        a2.set_ylabel("equator ovalisation M_CF")
        a2.legend(fontsize=8)
    save(fig, path)


def plot_shape(res: Deflation3D, path, title: str | None = None) -> None:
    """The deformed gripper at the last increment (shell grey, film blue), two views."""
    from shellgrip.plots import new_figure, save

    fig, _ = new_figure(1, 2, figsize=(10, 4.6))
    for ax in fig.axes:
        ax.remove()
    x = res.final_points() * 1e3
    tri = res.model.mesh.triangles
    colours = np.where(res.model.part == 0, "0.7", "tab:blue")
    for i, (elev, azim) in enumerate(((25, -60), (90, -90))):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        poly = Poly3DCollection(x[tri], facecolors=colours, edgecolors="k", linewidths=0.15)
        ax.add_collection3d(poly)
        lim = res.design.R * 1e3
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_zlim(-lim, lim)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        if elev == 90:
            # seen from above the z axis collapses onto one corner: drop its ticks
            ax.set_zticks([])
            ax.set_title("from above", fontsize=9)
        else:
            ax.set_zlabel("z (mm)")
    fig.suptitle(title or f"deformed at dVbar = {res.dVbar[-1]:.3f}: regime {res.regime} "
                 f"({res.regime_name}), M_CF = {res.M_CF:.3f}", fontsize=10)
    save(fig, path)


#: the demo's mesh: coarse (stated in its output), chosen to fit the demo's time budget
DEMO_MESH = GripperMesh.from_level(16)


def demo_step(out: Path) -> dict:
    """Default design deflated to dVbar = -0.84 in 3D on a coarse mesh (DEMO_MESH):
    P-V curve and deformed shape.  Coarse: the onset and M_CF are not mesh-converged
    (docs/deflation.md gives the converged values)."""
    folder = Path(out) / "deflate3d"
    from shellgrip.design import GripperDesign

    # SPEC section 4's implicit dynamics over the whole stroke (about 400 increments with
    # dt_max 0.05 s, 1-2 minutes on 2 cores)
    opt = Deflate3DOptions(mesh=DEMO_MESH)
    res = deflate3d(GripperDesign(), opt, out=folder, progress=False)
    png = folder / "deformed_shape.png"
    plot_shape(res, png)
    s = res.summary()
    return {"mesh": s["mesh"], "method": s["method"],
            "mesh_note": "coarse demo mesh (16 equator nodes), not converged",
            "contact_dVbar": s["contact_dVbar"],
            "contact_note": "frictionless penalty contact (film-shell, shell-shell)",
            "regime": s["regime"], "regime_name": s["regime_name"], "M_DC": s["M_DC"],
            "M_CF": s["M_CF"], "onset_dVbar": s["onset_dVbar"], "onset_P_Pa": s["onset_P_Pa"],
            "increments": s["increments"], "completed": s["completed"],
            "files": [s["files"].get("pv_png"), str(png), s["files"].get("pvd"),
                      s["curve_csv"]]}


def _mesh_option(mesh) -> GripperMesh:
    if mesh is None:
        return GripperMesh()
    if isinstance(mesh, GripperMesh):
        return mesh
    if isinstance(mesh, (tuple, list)):
        if len(mesh) != 3:
            raise ValueError(f"a 3D gripper mesh is N (equator nodes) or (n_circ, n_merid, "
                             f"n_film), got {mesh!r}")
        return GripperMesh(*(int(v) for v in mesh))
    return GripperMesh.from_level(int(mesh))


def deflate_shell(design, *, to: float = 0.84, out=None, mesh=None, log=None,
                  method: str = "dynamic", imperfection: float = 0.01, **options):
    """The ``solver="shell"`` branch of :func:`shellgrip.analysis.deflate.deflate`.

    Runs :func:`deflate3d` and returns a
    :class:`~shellgrip.analysis.deflate.DeflationResult`: ``equator_dr_m`` is the mean
    radial displacement of the equator nodes, ``first_bifurcation`` the first increment
    with M_CF > 0.01 (the 3D departure from axisymmetry; ``n`` = 2 by construction of
    the metric), ``first_limit_point`` the first local maximum of P, ``contact_start``
    the first film-shell contact (penalty contact enforced).  ``mesh`` is the
    equator node count N (:meth:`GripperMesh.from_level`), a (n_circ, n_merid, n_film)
    triple or a GripperMesh.  For the full 3D result (regime metrics, equator history)
    call :func:`deflate3d` directly.
    """
    from shellgrip.analysis.deflate import DeflationResult

    opt = Deflate3DOptions(to=to, method=method, mesh=_mesh_option(mesh),
                           imperfection=imperfection, **options)
    res = deflate3d(design, opt, out=out, progress=log if log is not None else False)
    E = design.shell.E
    ps = E * design.hbar ** 3
    ref = res.equator_reference
    c = ref.mean(axis=0)
    er = (ref - c)[:, :2] / np.linalg.norm((ref - c)[:, :2], axis=1, keepdims=True)
    dr = np.array([np.mean(np.einsum("ij,ij->i", (e - ref)[:, :2], er)) for e in res.equator])
    bif = None
    if math.isfinite(res.onset_nonaxisym_dVbar):
        k = int(np.argmin(np.abs(res.dVbar - res.onset_nonaxisym_dVbar)))
        bif = {"dVbar": float(res.dVbar[k]), "P_Pa": float(res.P[k]),
               "P_norm": float(res.P[k] / ps), "n": 2}
    lp = None
    peaks = np.flatnonzero((res.P[1:-1] > res.P[:-2]) & (res.P[1:-1] >= res.P[2:])) + 1
    if peaks.size:
        k = int(peaks[0])
        lp = {"dVbar": float(res.dVbar[k]), "P_Pa": float(res.P[k]), "P_norm": float(res.P[k] / ps)}
    contact = None
    if math.isfinite(res.contact_dVbar):
        k = int(np.flatnonzero(res.contact_gap <= 0)[0])
        contact = {"dVbar": float(res.dVbar[k]), "P_Pa": float(res.P[k])}
    return DeflationResult(
        solver="shell", hbar=design.hbar, tbar=design.tbar, E_Pa=E, V0_m3=res.V0,
        dVbar=res.dVbar, P_Pa=res.P, P_norm=res.P / ps, equator_dr_m=dr,
        first_bifurcation=bif, first_limit_point=lp, contact_start=contact,
        completed=res.stopped is None,
        message=res.stopped or "reached the end of the stroke", mesh=res.mesh,
        csv_path=res.files.get("curve_csv"), timings_s={**res.timings, "total": res.elapsed_s})


def run_cli(design, *, to: float, method: str, imperfection: str, mesh, out, log,
            resume: bool = False, energy_excess: str | None = None,
            newton: str | None = None, cf_at: str | None = None,
            stop_when_decided: bool = False) -> dict:
    """What ``shellgrip deflate --solver shell`` runs: :func:`deflate3d`, its summary dict
    (the JSON fields of issue 5).

    ``imperfection``: a fraction of h for each dome mode ("0.01"), "none", or the path of a
    mode file (.npz, :func:`shellgrip.shell.imperfections.file_imperfection`, scaled to
    0.01 h when it holds a ``mode``).  ``mesh``: the equator node count N or None.
    ``energy_excess``: "stop" or "project", ``newton``: "full" or "modified" (None: the
    options' defaults); ``cf_at``: "end" or "max" (:attr:`Deflate3DOptions.cf_at`; None:
    its default); ``stop_when_decided``: :attr:`Deflate3DOptions.stop_when_decided`."""
    text = str(imperfection).strip()
    amp, path = 0.01, None
    if text.lower() == "none":
        amp = 0.0
    else:
        try:
            amp = float(text)
        except ValueError:
            if not Path(text).is_file():
                raise ValueError(f"--imperfection must be a fraction of h (e.g. 0.01), 'none' "
                                 f"or an existing .npz mode file, got {text!r}") from None
            path = text
    if mesh is not None:
        try:
            mesh = int(mesh)
        except ValueError:
            raise ValueError(f"--mesh for the shell solver is the number of equator nodes "
                             f"(a multiple of 4, e.g. 32), got {mesh!r}") from None
    if energy_excess is not None and energy_excess not in ("stop", "project"):
        raise ValueError(f"--energy-excess must be stop or project, got {energy_excess!r}")
    if newton is not None and newton not in ("full", "modified"):
        raise ValueError(f"--newton must be full or modified, got {newton!r}")
    if cf_at is not None and cf_at not in CF_AT:
        raise ValueError(f"--cf-at must be end or max, got {cf_at!r}")
    extra = {} if energy_excess is None else {"energy_excess": energy_excess}
    if newton is not None:
        extra["newton"] = newton
    opt = Deflate3DOptions(to=to, method=method, mesh=_mesh_option(mesh),
                           imperfection=amp, imperfection_file=path,
                           cf_at=cf_at or regimes.DEFAULT_CF_AT,
                           stop_when_decided=bool(stop_when_decided), **extra)
    res = deflate3d(design, opt, out=out, progress=log if log is not None else False,
                    resume=resume)
    return res.summary()


def report_cli(summary: dict, echo) -> None:
    """Human-readable lines of a 3D deflation summary."""
    echo(f"3D deflation ({summary['method']}): hbar = {summary['hbar']:.4g}, "
         f"tbar = {summary['tbar']:.4g}, mesh {summary['mesh']}, "
         f"{summary['increments']} increments in {summary['elapsed_s']:.1f} s")
    if summary.get("decided"):
        echo(f"ENDED at dVbar = {summary['dVbar_end']:.4f}, the class decided: "
             f"{summary['decided']}")
    elif not summary["completed"]:
        echo(f"STOPPED at dVbar = {summary['dVbar_end']:.4f}: {summary['stopped']} "
             "(results so far are kept)")
    at = summary.get("thresholds", {}).get("cf_at", "end")
    echo(f"regime {summary['regime']} ({summary['regime_name']}): M_DC = {summary['M_DC']:.4g}, "
         f"M_CF = {summary['M_CF']:.4g} at the end, M_CF_max = {summary['M_CF_max']:.4g} "
         f"(classified on {'M_CF_max' if at == 'max' else 'M_CF at the end'})")
    echo(f"onset ({summary['onset_method']}): dVbar = {summary['onset_dVbar']}, "
         f"P = {summary['onset_P_Pa']} Pa")
    if summary.get("curve_csv"):
        echo(f"curve: {summary['curve_csv']}")
