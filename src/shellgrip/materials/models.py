"""Strain-energy functions W(I1, J) of isotropic rubbers.

The functions use ``jax.numpy`` and accept scalars or arrays (broadcast elementwise), so a
solver can ``vmap`` them over quadrature points and differentiate them to any order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax.numpy as jnp


class Material:
    """Base of the material values: frozen dataclasses with an energy function.

    Subclasses define ``energy(I1, J)`` (J/m^3), the shear modulus ``G`` (Pa), ``nu``
    (Poisson's ratio in the small-strain limit) and ``incompressible``.
    """

    G: float
    density: float
    incompressible: bool = False

    @property
    def nu(self) -> float:  # pragma: no cover - overridden
        raise NotImplementedError

    @property
    def E(self) -> float:
        """Small-strain Young's modulus, E = 2 G (1 + nu) (Pa)."""
        return 2.0 * self.G * (1.0 + self.nu)

    def energy(self, I1, J):  # pragma: no cover - overridden
        raise NotImplementedError

    def _check_common(self) -> None:
        if not (math.isfinite(self.G) and self.G > 0):
            raise ValueError(
                f"{type(self).__name__}: shear modulus G must be > 0 Pa, got {self.G!r}"
            )
        if not (math.isfinite(self.density) and self.density > 0):
            raise ValueError(
                f"{type(self).__name__}: density must be > 0 kg/m^3, got {self.density!r}"
            )


@dataclass(frozen=True)
class CompressibleNeoHookean(Material):
    """Compressible neo-Hookean solid with the volumetric-isochoric split

        W = (G/2) (J^(-2/3) I1 - 3) + (K/2) (J - 1)^2,   K = 2 G (1 + nu) / (3 (1 - 2 nu)),

    which gives exactly E = 2 G (1 + nu) and the given nu at small strain.
    """

    G: float
    poisson: float = 0.4998
    density: float = 1070.0
    name: str = "neo-Hookean"
    incompressible: bool = False

    def __post_init__(self):
        self._check_common()
        if not (-1.0 < self.poisson < 0.5):
            raise ValueError(
                f"CompressibleNeoHookean: nu must lie in (-1, 0.5), got {self.poisson!r}; "
                "use IncompressibleNeoHookean for nu = 0.5"
            )

    @property
    def nu(self) -> float:
        return self.poisson

    @property
    def K(self) -> float:
        """Bulk modulus (Pa)."""
        return 2.0 * self.G * (1.0 + self.poisson) / (3.0 * (1.0 - 2.0 * self.poisson))

    def energy(self, I1, J):
        return 0.5 * self.G * (J ** (-2.0 / 3.0) * I1 - 3.0) + 0.5 * self.K * (J - 1.0) ** 2


@dataclass(frozen=True)
class IncompressibleNeoHookean(Material):
    """Incompressible neo-Hookean solid, W = (G/2)(I1 - 3), constraint J = 1 (nu = 0.5)."""

    G: float
    density: float = 1070.0
    name: str = "incompressible neo-Hookean"
    incompressible: bool = True

    def __post_init__(self):
        self._check_common()

    @property
    def nu(self) -> float:
        return 0.5

    def energy(self, I1, J=1.0):
        return 0.5 * self.G * (I1 - 3.0)


@dataclass(frozen=True)
class Gent(Material):
    """Incompressible Gent solid, W = -(G Jm / 2) ln(1 - (I1 - 3)/Jm), constraint J = 1.

    Jm is the extension limit: W diverges as I1 - 3 -> Jm.  Gent tends to neo-Hookean as
    Jm -> infinity.
    """

    G: float
    Jm: float
    density: float = 1070.0
    name: str = "Gent"
    incompressible: bool = True

    def __post_init__(self):
        self._check_common()
        if not (math.isfinite(self.Jm) and self.Jm > 0):
            raise ValueError(f"Gent: extension limit Jm must be > 0, got {self.Jm!r}")

    @property
    def nu(self) -> float:
        return 0.5

    def energy(self, I1, J=1.0):
        return -0.5 * self.G * self.Jm * jnp.log1p(-(I1 - 3.0) / self.Jm)
