"""Through-thickness energy densities for the shell element.

The shell element needs the energy per unit reference volume as a function of the
in-plane invariants ``trC2 = tr(G^-1 g)`` and ``detC2 = det g / det G``.  Rubbers use the
plane-stress reduction of :mod:`shellgrip.materials`; the classic shell benchmarks
(steel-like, small strain, any nu including 0) use the plane-stress Saint Venant-Kirchhoff
material below, whose small-strain limit is the same linear isotropic law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shellgrip.materials import plane_stress_energy
from shellgrip.materials.models import Material


@dataclass(frozen=True)
class KirchhoffPlaneStress:
    """Plane-stress Saint Venant-Kirchhoff solid (the linear isotropic law in Green strain).

        W = E / (2 (1 - nu^2)) * ((1 - nu) tr(Ehat^2) + nu (tr Ehat)^2),  Ehat = (C2 - I)/2

    E in Pa.  Valid for small strains with large rotations (the shell benchmarks of
    VERIFICATION.md #5-#11); not a rubber model.
    """

    E: float
    poisson: float = 0.3

    def __post_init__(self):
        if not (math.isfinite(self.E) and self.E > 0):
            raise ValueError(f"KirchhoffPlaneStress: E must be > 0 Pa, got {self.E!r}")
        if not (-1.0 < self.poisson < 0.5):
            raise ValueError(
                f"KirchhoffPlaneStress: nu must lie in (-1, 0.5), got {self.poisson!r}"
            )

    @property
    def nu(self) -> float:
        return self.poisson

    def plane_stress_energy(self, trC2, detC2, nu=None):
        """Energy per unit volume (J/m^3); ``nu`` may override Poisson's ratio with a
        traced value (so one compiled kernel serves every nu)."""
        trE = 0.5 * (trC2 - 2.0)
        trE2 = 0.25 * (trC2 * trC2 - 2.0 * detC2 - 2.0 * trC2 + 2.0)
        nu = self.poisson if nu is None else nu
        return 0.5 * self.E / (1.0 - nu * nu) * ((1.0 - nu) * trE2 + nu * trE * trE)


def shell_energy_density(material, trC2, detC2, nu=None):
    """Energy per unit reference volume (J/m^3) of a shell material at one thickness point
    (``nu``: optional traced Poisson's ratio for :class:`KirchhoffPlaneStress`)."""
    if isinstance(material, KirchhoffPlaneStress):
        return material.plane_stress_energy(trC2, detC2, nu)
    if isinstance(material, Material):
        return plane_stress_energy(material, trC2, detC2)
    raise ValueError(
        f"unsupported shell material {material!r}: use a shellgrip.materials Material or "
        "KirchhoffPlaneStress"
    )


def young_poisson(material) -> tuple[float, float]:
    """Small-strain (E in Pa, nu) of a shell material."""
    return float(material.E), float(material.nu)
