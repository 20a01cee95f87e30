"""Designs as immutable, validated values (SI units).

A :class:`GripperDesign` is the closed gripper: a spherical shell (cap angle theta,
pi/2 for the hemisphere) of mid-surface radius R and thickness h, closed at its base by
a flat film of thickness t.  A :class:`Dome` is a free spherical shell (SPEC section 3).
Both are frozen dataclasses validated on construction; every error names the value and
its admissible range.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass, field, replace

from shellgrip.materials import ECOFLEX_00_30, ELITE_DOUBLE_32
from shellgrip.materials.models import Material

#: hbar above which thin-shell theory is doubtful.
THIN_SHELL_LIMIT = 0.15


class DesignError(ValueError):
    """An invalid design value; the message names the value and the admissible range."""


class ThinShellWarning(UserWarning):
    """The shell is thick (hbar > 0.15): thin-shell models lose accuracy."""


def _positive(name: str, value: float, unit: str) -> None:
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise DesignError(f"{name} must be a finite number > 0 {unit}, got {value!r}")


def _check_theta(theta: float) -> None:
    if not isinstance(theta, (int, float)) or not math.isfinite(theta):
        raise DesignError(f"theta must be a finite angle in (0, pi] rad, got {theta!r}")
    if not (0.0 < theta <= math.pi + 1e-12):
        raise DesignError(
            f"theta must lie in (0, pi] rad (0 < theta <= 180 deg), got {theta!r} rad "
            f"({math.degrees(theta):.4g} deg)"
        )


def _check_valve(valve_angle: float, theta: float) -> None:
    if not (math.isfinite(valve_angle) and 0.0 <= valve_angle < theta):
        raise DesignError(
            f"valve_angle (half-angle of the clamped polar region) must lie in [0, theta) = "
            f"[0, {theta:.4g}) rad, got {valve_angle!r}"
        )


def _thin_warning(hbar: float) -> None:
    if hbar > THIN_SHELL_LIMIT:
        warnings.warn(
            f"hbar = h/R = {hbar:.3g} > {THIN_SHELL_LIMIT}: thin-shell theory is doubtful",
            ThinShellWarning,
            stacklevel=3,
        )


@dataclass(frozen=True)
class Dome:
    """A free spherical shell (SPEC section 3).

    Attributes:
        R: mid-surface radius (m).
        h: thickness (m).
        theta: cap angle (rad), 0 < theta <= pi; pi/2 is the hemisphere.
        material: shell material.
        valve_angle: half-angle (rad) of the clamped polar region (the valve / mount).
            VERIFICATION.md #3b uses 2 degrees.
        base: ``"free"`` or ``"clamped"`` base edge.
    """

    R: float = 0.025
    h: float = 0.0013
    theta: float = math.pi / 2
    material: Material = field(default=ELITE_DOUBLE_32)
    valve_angle: float = math.radians(2.0)
    base: str = "free"

    def __post_init__(self):
        _positive("R", self.R, "m")
        _positive("h", self.h, "m")
        _check_theta(self.theta)
        _check_valve(self.valve_angle, self.theta)
        if self.base not in ("free", "clamped"):
            raise DesignError(f"base must be 'free' or 'clamped', got {self.base!r}")
        if not isinstance(self.material, Material):
            raise DesignError(f"material must be a shellgrip Material, got {self.material!r}")
        _thin_warning(self.hbar)

    @classmethod
    def from_normalized(cls, hbar: float, theta: float = math.pi / 2, R: float = 0.025, **kw):
        """Dome from hbar = h/R (and theta in rad)."""
        _positive("hbar", hbar, "")
        return cls(R=R, h=hbar * R, theta=theta, **kw)

    @property
    def hbar(self) -> float:
        return self.h / self.R

    @property
    def E(self) -> float:
        return self.material.E

    def replace(self, **changes) -> Dome:
        return replace(self, **changes)


@dataclass(frozen=True)
class GripperDesign:
    """The closed gripper: spherical shell + flat film at its base (SPEC sections 1, 4).

    Attributes:
        R: shell mid-surface radius (m); the default mould is 50 mm across.
        h: shell thickness (m).
        t: film thickness (m).
        theta: cap angle of the shell (rad); pi/2 is the hemisphere.
        shell: shell material (default Elite Double 32).
        film: film material (default Ecoflex 00-30).
        valve_angle: half-angle (rad) of the clamped polar region (valve / mount).
        mass: measured gripper mass (kg), used by the payload analysis; the elastomer
            alone is :attr:`elastomer_mass`.
    """

    R: float = 0.025
    h: float = 0.0013
    t: float = 0.0012
    theta: float = math.pi / 2
    shell: Material = field(default=ELITE_DOUBLE_32)
    film: Material = field(default=ECOFLEX_00_30)
    valve_angle: float = math.radians(2.0)
    mass: float = 9.6e-3

    def __post_init__(self):
        _positive("R", self.R, "m")
        _positive("h", self.h, "m")
        _positive("t", self.t, "m")
        _positive("mass", self.mass, "kg")
        _check_theta(self.theta)
        _check_valve(self.valve_angle, self.theta)
        for name in ("shell", "film"):
            if not isinstance(getattr(self, name), Material):
                raise DesignError(
                    f"{name} must be a shellgrip Material, got {getattr(self, name)!r}"
                )
        _thin_warning(self.hbar)

    @classmethod
    def from_normalized(
        cls, hbar: float = 0.052, tbar: float = 0.048, R: float = 0.025, **kw
    ) -> GripperDesign:
        """Design from hbar = h/R and tbar = t/R (R in m)."""
        _positive("hbar", hbar, "")
        _positive("tbar", tbar, "")
        return cls(R=R, h=hbar * R, t=tbar * R, **kw)

    @property
    def hbar(self) -> float:
        return self.h / self.R

    @property
    def tbar(self) -> float:
        return self.t / self.R

    @property
    def base_radius(self) -> float:
        """Radius of the film / base ring, R sin(theta) (m)."""
        return self.R * math.sin(self.theta)

    @property
    def cavity_volume(self) -> float:
        """V0, the undeformed cavity volume bounded by shell and film mid-surfaces (m^3).

        Spherical cap of height R(1 - cos theta) over the base plane.
        """
        a = self.R * (1.0 - math.cos(self.theta))
        return math.pi * a * a * (3.0 * self.R - a) / 3.0

    @property
    def elastomer_mass(self) -> float:
        """Mass of shell and film from their volumes and densities (kg)."""
        shell_area = 2.0 * math.pi * self.R**2 * (1.0 - math.cos(self.theta))
        film_area = math.pi * self.base_radius**2
        return shell_area * self.h * self.shell.density + film_area * self.t * self.film.density

    def dome(self, base: str = "free") -> Dome:
        """The shell alone as a free dome (for the buckling modes used as imperfections)."""
        return Dome(R=self.R, h=self.h, theta=self.theta, material=self.shell,
                    valve_angle=self.valve_angle, base=base)

    def replace(self, **changes) -> GripperDesign:
        return replace(self, **changes)

    def to_dict(self) -> dict:
        """Plain-JSON description (SI units; materials by their parameters)."""
        d = asdict(self)
        d["hbar"] = self.hbar
        d["tbar"] = self.tbar
        return d
