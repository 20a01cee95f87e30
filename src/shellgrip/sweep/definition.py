"""What a sweep computes: the designs, the run settings, and each case's stable key.

A case is one design (given by its raw numbers, so that an invalid design fails as a case,
not the whole sweep) plus the settings it runs with.  Its key is the sha256 of the canonical
JSON of both, so the same case always has the same key: rerunning a sweep, or resuming one,
only computes the keys the store does not have yet.

Grids: ``hbar`` x ``tbar`` with linear or logarithmic spacing, endpoints included, values
rounded to 12 significant digits so that keys do not depend on the last bit of a linspace.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: solvers a case can name; any "package.module:function" is accepted as well (custom case
#: functions, see :mod:`shellgrip.sweep.cases`)
SOLVERS = ("axisym", "shell")

#: design-space bounds of SPEC section 5
HBAR_RANGE = (0.005, 0.1)
TBAR_RANGE = (0.005, 0.1)


def _round(x: float) -> float:
    return float(f"{float(x):.12g}")


@dataclass(frozen=True)
class SweepSettings:
    """How every case of a sweep is run and classified.

    Attributes:
        solver: ``"axisym"`` (axisymmetric path + bifurcation screen), ``"shell"`` (3D
            deflation) or ``"package.module:function"`` (a custom case function).
        to: deflation stroke |dVbar| at the end of the run (SPEC: 0.84).
        mesh: solver mesh size (elements along the meridian for axisym, the 3D mesh
            parameter for shell); None lets the solver choose its default.
        method: path following of the 3D solver (``"dynamic"``, or ``"arclength"`` /
            ``"static"`` for static arc-length continuation).
        imperfection: imperfection amplitude as a fraction of the shell thickness (3D).
        dv_step: uniform dVbar step on which M_DC is computed (SPEC: 0.01).
        dc_threshold: M_DC above which a design is destructive (SPEC: 0.15).
        cf_threshold: M_CF above which a design is constructive (SPEC: 0.10).
        uncertain_margin: a screened design whose certainty (relative distance to the
            nearest class boundary, see :mod:`shellgrip.sweep.cases`) is below this is
            marked uncertain and sent to 3D by ``--screen``.
        options: extra keyword options for the case function (JSON values).
    """

    solver: str = "axisym"
    to: float = 0.84
    mesh: int | None = None
    method: str = "dynamic"
    imperfection: float = 0.01
    dv_step: float = 0.01
    dc_threshold: float = 0.15
    cf_threshold: float = 0.10
    uncertain_margin: float = 0.25
    options: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.solver not in SOLVERS and ":" not in self.solver:
            raise ValueError(
                f"solver must be one of {', '.join(SOLVERS)} or 'package.module:function', "
                f"got {self.solver!r}"
            )
        for name in ("to", "dv_step", "dc_threshold", "cf_threshold"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"setting {name} must be a number > 0, got {v!r}")
        if not (0 < self.to < 1):
            raise ValueError(f"setting to (the deflation stroke |dVbar|) must lie in (0, 1), "
                             f"got {self.to!r}")
        if self.mesh is not None and (not isinstance(self.mesh, int) or self.mesh < 1):
            raise ValueError(f"setting mesh must be a positive integer or omitted, "
                             f"got {self.mesh!r}")
        if self.method not in ("dynamic", "arclength", "static"):
            raise ValueError(f"setting method must be 'dynamic' or 'arclength' (= 'static'), "
                             f"got {self.method!r}")
        if not (isinstance(self.imperfection, (int, float)) and self.imperfection >= 0):
            raise ValueError(f"setting imperfection must be >= 0 (fraction of h), "
                             f"got {self.imperfection!r}")
        if not isinstance(self.options, dict):
            raise ValueError(f"setting options must be a table of values, got "
                             f"{self.options!r}")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> SweepSettings:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown sweep setting(s) {unknown}; known: {sorted(known)}")
        return cls(**d)

    def replace(self, **changes) -> SweepSettings:
        return dataclasses.replace(self, **changes)


def material_spec(material) -> dict:
    """A material value as plain JSON: its class name and constructor fields."""
    spec = {"model": type(material).__name__}
    for f in dataclasses.fields(material):
        if f.init:
            spec[f.name] = getattr(material, f.name)
    return spec


def material_from_spec(spec: dict):
    from shellgrip import materials

    model = spec.get("model")
    cls = getattr(materials, str(model), None)
    if not (isinstance(cls, type) and issubclass(cls, materials.Material)):
        raise ValueError(f"unknown material model {model!r}")
    return cls(**{k: v for k, v in spec.items() if k != "model"})


def design_spec(hbar: float, tbar: float, base=None) -> dict:
    """The raw numbers of a design: hbar, tbar and the rest of ``base`` (a GripperDesign).

    Not validated here: :func:`design_from_spec` (run inside the case) raises on a bad value,
    so one bad design fails as one case.
    """
    from shellgrip.design import GripperDesign

    b = base if base is not None else GripperDesign()
    return {
        "hbar": _round(hbar),
        "tbar": _round(tbar),
        "R": b.R,
        "theta": b.theta,
        "valve_angle": b.valve_angle,
        "mass": b.mass,
        "shell": material_spec(b.shell),
        "film": material_spec(b.film),
    }


def design_from_spec(spec: dict):
    """GripperDesign from :func:`design_spec` numbers (raises DesignError on a bad value)."""
    from shellgrip.design import GripperDesign

    return GripperDesign.from_normalized(
        spec["hbar"], spec["tbar"], R=spec["R"], theta=spec["theta"],
        valve_angle=spec["valve_angle"], mass=spec["mass"],
        shell=material_from_spec(spec["shell"]), film=material_from_spec(spec["film"]),
    )


def canonical_json(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"))


#: version of each built-in case function's rules: bumped when a change would alter stored
#: results, so that old rows are not mistaken for new ones (they get other keys)
CASE_VERSIONS = {"axisym": "screen-9", "shell": "deflate3d-16"}


def case_key(design: dict, settings: SweepSettings) -> str:
    """sha256 (hex) of the canonical JSON of the design spec, the settings and the version
    of the solver's case rules (:data:`CASE_VERSIONS`)."""
    text = canonical_json({"design": design, "settings": settings.to_dict(),
                           "version": CASE_VERSIONS.get(settings.solver, "custom")})
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class Case:
    """One design with its settings.  ``design`` is a :func:`design_spec` dict."""

    design: dict
    settings: SweepSettings

    @property
    def key(self) -> str:
        return case_key(self.design, self.settings)

    @property
    def hbar(self) -> float:
        return self.design["hbar"]

    @property
    def tbar(self) -> float:
        return self.design["tbar"]

    def payload(self) -> dict:
        """Plain data sent to a worker (picklable by any executor)."""
        return {"key": self.key, "design": self.design, "settings": self.settings.to_dict()}


def axis_values(lo: float, hi: float, n: int, spacing: str = "lin") -> np.ndarray:
    """n values from lo to hi inclusive, linear or logarithmic, rounded to 12 digits."""
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise ValueError(f"grid size must be an integer >= 1, got {n!r}")
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        raise ValueError(f"range must satisfy 0 < lo <= hi, got {lo!r}:{hi!r}")
    if spacing == "lin":
        v = np.linspace(lo, hi, n)
    elif spacing == "log":
        v = np.geomspace(lo, hi, n)
    else:
        raise ValueError(f"spacing must be 'lin' or 'log', got {spacing!r}")
    return np.array([_round(x) for x in v])


@dataclass(frozen=True)
class SweepDefinition:
    """The cases of a sweep, in run order, plus how they were defined (for the record).

    Attributes:
        cases: tuple of :class:`Case`.
        kind: ``"grid"`` or ``"list"``.
        grid: for a grid, {"hbar": [...], "tbar": [...], "spacing": ...}; else None.
    """

    cases: tuple
    kind: str = "grid"
    grid: dict | None = None

    def to_dict(self) -> dict:
        return {"kind": self.kind, "grid": self.grid,
                "settings": self.cases[0].settings.to_dict() if self.cases else None,
                "designs": [c.design for c in self.cases]}

    @classmethod
    def from_dict(cls, d: dict) -> SweepDefinition:
        settings = SweepSettings.from_dict(d["settings"])
        return cls(tuple(Case(ds, settings) for ds in d["designs"]), d["kind"], d.get("grid"))


def grid_sweep(
    hbar_range=HBAR_RANGE,
    tbar_range=TBAR_RANGE,
    shape=(16, 20),
    spacing: str = "lin",
    settings: SweepSettings | None = None,
    base=None,
) -> SweepDefinition:
    """A shape[0] (hbar) x shape[1] (tbar) grid of designs, hbar varying slowest."""
    settings = settings or SweepSettings()
    hb = axis_values(*hbar_range, shape[0], spacing)
    tb = axis_values(*tbar_range, shape[1], spacing)
    cases = tuple(Case(design_spec(h, t, base), settings) for h in hb for t in tb)
    return SweepDefinition(cases, "grid", {"hbar": hb.tolist(), "tbar": tb.tolist(),
                                           "spacing": spacing})


def list_sweep(designs, settings: SweepSettings | None = None, base=None) -> SweepDefinition:
    """Cases from an explicit list of (hbar, tbar) pairs (not validated until run)."""
    settings = settings or SweepSettings()
    cases = []
    for i, d in enumerate(designs):
        try:
            h, t = (d["hbar"], d["tbar"]) if isinstance(d, dict) else d
            h, t = float(h), float(t)
        except (TypeError, ValueError, KeyError):
            raise ValueError(f"design #{i} must be (hbar, tbar) or {{hbar=..., tbar=...}}, "
                             f"got {d!r}") from None
        cases.append(Case(design_spec(h, t, base), settings))
    return SweepDefinition(tuple(cases), "list", None)


def parse_range(text: str, option: str = "range") -> tuple[float, float]:
    """'0.005:0.1' -> (0.005, 0.1)."""
    parts = str(text).split(":")
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        raise ValueError(f"{option}: expected LO:HI (e.g. 0.005:0.1), got {text!r}") from None
    if not (0 < lo <= hi):
        raise ValueError(f"{option}: need 0 < LO <= HI, got {text!r}")
    return lo, hi


def parse_grid(text: str) -> tuple[int, int]:
    """'16x20' -> (16, 20): 16 values of hbar, 20 of tbar."""
    try:
        a, b = (int(p) for p in str(text).lower().split("x"))
    except ValueError:
        raise ValueError(f"--grid: expected NHxNT (e.g. 16x20), got {text!r}") from None
    if a < 1 or b < 1:
        raise ValueError(f"--grid: both sizes must be >= 1, got {text!r}")
    return a, b


def load_toml(path) -> dict:
    """Read a sweep file.  Layout::

        [grid]                      # or: designs = [[0.05, 0.04], {hbar = 0.02, tbar = 0.06}]
        hbar = "0.005:0.1"          # or [0.005, 0.1]
        tbar = "0.005:0.1"
        shape = "16x20"             # or [16, 20]
        spacing = "lin"             # or "log"

        [settings]                  # any SweepSettings field
        solver = "axisym"
        dc_threshold = 0.15

    Returns a dict with keys ``grid`` (dict or None), ``designs`` (list or None) and
    ``settings`` (dict), each checked for unknown keys.
    """
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise ValueError(f"sweep file {p} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"sweep file {p}: {exc}") from None
    unknown = sorted(set(data) - {"grid", "designs", "settings"})
    if unknown:
        raise ValueError(f"sweep file {p}: unknown section(s) {unknown}; "
                         f"expected [grid] or designs = [...], and [settings]")
    grid = data.get("grid")
    if grid is not None:
        bad = sorted(set(grid) - {"hbar", "tbar", "shape", "spacing"})
        if bad:
            raise ValueError(f"sweep file {p}: unknown [grid] key(s) {bad}; "
                             f"known: hbar, tbar, shape, spacing")
        for k in ("hbar", "tbar"):
            if isinstance(grid.get(k), list):
                grid[k] = f"{grid[k][0]}:{grid[k][1]}"
        if isinstance(grid.get("shape"), list):
            grid["shape"] = f"{grid['shape'][0]}x{grid['shape'][1]}"
    if grid is not None and data.get("designs") is not None:
        raise ValueError(f"sweep file {p}: give either [grid] or designs, not both")
    return {"grid": grid, "designs": data.get("designs"), "settings": data.get("settings", {})}
