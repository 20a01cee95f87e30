"""Hyperelastic materials as pure strain-energy functions.

Each material gives its energy per unit reference volume, ``W``, as a function of the
invariants of the right Cauchy-Green tensor ``C = F^T F``: ``I1 = tr C`` and
``J = sqrt(det C)``.  Written with ``jax.numpy``, so stresses and tangents follow by
autodiff (:mod:`shellgrip.materials.stress`) and the same function serves both shell
solvers through the thin-shell reduction (:mod:`shellgrip.materials.thin`).

Units: moduli in Pa, energies in J/m^3.
"""

from shellgrip.materials.models import (
    CompressibleNeoHookean,
    Gent,
    IncompressibleNeoHookean,
    Material,
)
from shellgrip.materials.presets import ECOFLEX_00_30, ELITE_DOUBLE_32
from shellgrip.materials.stress import cauchy_stress, energy_C, pk2_stress, tangent_C
from shellgrip.materials.thin import (
    plane_stress_energy,
    plane_stress_energy_C2,
    thickness_stretch_squared,
)

__all__ = [
    "Material",
    "CompressibleNeoHookean",
    "IncompressibleNeoHookean",
    "Gent",
    "ELITE_DOUBLE_32",
    "ECOFLEX_00_30",
    "energy_C",
    "pk2_stress",
    "tangent_C",
    "cauchy_stress",
    "plane_stress_energy",
    "plane_stress_energy_C2",
    "thickness_stretch_squared",
]
