"""Meridian meshes of shells of revolution: branches of C1 cubic Hermite elements.

A shell of revolution is one or more *branches*, each a meridian curve X(S) = (R0(S), Z0(S))
parametrised by its reference arc length S (m), split into cubic Hermite elements.  The
nodes sit on the exact curve (sphere, cylinder or flat plate) with its exact unit tangents;
between them the reference and the current meridians are both Hermite-interpolated
(isoparametric, O(L^4) from the exact sphere), so the reference state is strain-free.

Degrees of freedom, per branch node (the flattened layout used everywhere in
:mod:`shellgrip.axisym`):

* axisymmetric state, 4 per node, ``(a, c, eps, beta)``: radial and axial displacement (m),
  and the meridian tangent x_S = (1 + eps) (cos beta t0 + sin beta n0), with t0 = X_S the
  reference unit tangent and n0 = (-t0_z, t0_r) the reference normal (outward for the
  orientations used here): eps is the meridional stretch minus one, beta the rotation (rad);
* harmonic perturbation, 6 per node, ``(a, b, c, eps, beta, gamma)``: displacement
  amplitudes along e_r, e_phi, e_z (m) and the derivative
  u_S = eps t + lambda beta n + gamma e_phi about the current state (t, n current unit
  tangent and normal, lambda the current stretch).

Ends of a branch: ``"clamped"`` (a = b = c = beta = 0), ``"free"``, ``"axis"`` (the branch
reaches r = 0: regularity conditions per harmonic) and ``"joint"`` (shares a, b, c and beta
with the node of another branch: a rigid joint, equal displacement and equal rotation) and
``"sliding"`` (a cylinder end on a plane of symmetry z = const: c = beta = 0, the slice of
a long tube in plane strain) and ``"pole"`` (an axis end that also holds the axial position,
removing the rigid translation of a free closed shell).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from shellgrip.materials.models import Material

#: Gauss points per element along the meridian
MERIDIAN_GAUSS = 4

_KINDS = ("sphere", "cylinder", "plate")
_ENDS = ("clamped", "free", "axis", "joint", "sliding", "pole")


@dataclass(frozen=True, eq=False)
class Branch:
    """One meridian curve of Hermite elements.

    Attributes:
        name: label ("shell", "film", ...).
        kind: ``"sphere"`` (centre on the axis at z = 0, S = radius * zenith angle),
            ``"cylinder"`` (r = radius, z = z0 - S) or ``"plate"`` (r = radius - S, z = z0).
        radius: sphere / cylinder / plate outer radius (m).
        nodes: node coordinates S (m), increasing, shape (n_nodes,).
        h: reference thickness (m).
        material: the branch material.
        start, end: end conditions (see module docstring).
        z0: axial position for cylinder and plate (m).
    """

    name: str
    kind: str
    radius: float
    nodes: np.ndarray
    h: float
    material: Material
    start: str = "free"
    end: str = "free"
    z0: float = 0.0

    def __post_init__(self):
        if self.kind not in _KINDS:
            raise ValueError(f"branch kind must be one of {_KINDS}, got {self.kind!r}")
        for e in (self.start, self.end):
            if e not in _ENDS:
                raise ValueError(f"branch end must be one of {_ENDS}, got {e!r}")
        s = np.asarray(self.nodes, dtype=float)
        if s.ndim != 1 or len(s) < 3 or np.any(np.diff(s) <= 0):
            raise ValueError(f"branch {self.name!r}: need >= 3 increasing node coordinates")
        object.__setattr__(self, "nodes", s)

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    @property
    def n_elements(self) -> int:
        return len(self.nodes) - 1

    def geometry(self, S):
        """Reference position, tangent and its derivative at S: three (k, 2) arrays (r, z)."""
        S = np.asarray(S, dtype=float)
        if self.kind == "sphere":
            p = S / self.radius
            X = self.radius * np.stack([np.sin(p), np.cos(p)], -1)
            X1 = np.stack([np.cos(p), -np.sin(p)], -1)
            X2 = np.stack([-np.sin(p), -np.cos(p)], -1) / self.radius
        elif self.kind == "cylinder":
            X = np.stack([np.full_like(S, self.radius), self.z0 - S], -1)
            X1 = np.stack([np.zeros_like(S), -np.ones_like(S)], -1)
            X2 = np.zeros_like(X)
        else:
            X = np.stack([self.radius - S, np.full_like(S, self.z0)], -1)
            X1 = np.stack([-np.ones_like(S), np.zeros_like(S)], -1)
            X2 = np.zeros_like(X)
        return X, X1, X2


@dataclass(frozen=True, eq=False)
class MeridianMesh:
    """Branches plus the joints between their ends.

    Attributes:
        branches: the branches, in DOF order.
        joints: pairs ``((i, "end"), (j, "start"))``: the end node of branch i and the start
            node of branch j are one node with a rigid joint.
    """

    branches: tuple[Branch, ...]
    joints: tuple = field(default=())

    @property
    def n_elements(self) -> int:
        return sum(b.n_elements for b in self.branches)

    @property
    def n_nodes(self) -> int:
        """Branch nodes (a joint node counts once per branch)."""
        return sum(b.n_nodes for b in self.branches)

    def node_offsets(self) -> list[int]:
        return list(np.cumsum([0] + [b.n_nodes for b in self.branches]))

    def dof_map(self, n: int | None):
        """Global DOF numbering with boundary conditions and ties.

        Args:
            n: circumferential wave number (0, 1, 2, ...) for the harmonic layout
                ``(a, b, c, eps, beta, gamma)``, or None for the axisymmetric state layout
                ``(a, c, eps, beta)``.

        Returns:
            (index, sign, n_dof): index (n_nodes, k) int, the global DOF of each node DOF
            or -1 where it is held at zero; sign (n_nodes, k) = +-1 (a tie b = -a at the
            axis for n = 1); n_dof the number of free DOFs.
        """
        harmonic = n is not None
        k = 6 if harmonic else 4
        A, B, C, EPS, BETA, GAM = (0, 1, 2, 3, 4, 5) if harmonic else (0, None, 1, 2, 3, None)
        offs = self.node_offsets()
        index = np.full((self.n_nodes, k), -2, dtype=int)  # -2: not yet numbered
        sign = np.ones((self.n_nodes, k))
        # ties: (node, dof) -> (node, dof, sign) resolved before numbering
        tie: dict[tuple[int, int], tuple[int, int, float]] = {}
        fixed: set[tuple[int, int]] = set()
        for bi, br in enumerate(self.branches):
            for end, node in (("start", offs[bi]), ("end", offs[bi + 1] - 1)):
                cond = getattr(br, end)
                if cond == "clamped":
                    fixed.update((node, d) for d in (A, B, C, BETA) if d is not None)
                elif cond == "sliding":
                    if br.kind != "cylinder":
                        raise ValueError("a 'sliding' end (symmetry plane z = const) needs a "
                                         f"cylinder branch, got {br.kind!r}")
                    fixed.update((node, d) for d in (C, BETA))
                elif cond in ("axis", "pole"):
                    if not harmonic or n == 0:
                        fixed.update((node, d) for d in (A, B, BETA) if d is not None)
                        if cond == "pole":  # also hold the axial rigid translation
                            fixed.add((node, C))
                    elif n == 1:
                        fixed.add((node, C))
                        tie[(node, B)] = (node, A, -1.0)
                    elif n == 2:
                        fixed.update((node, d) for d in (A, B, C, BETA))
                        tie[(node, GAM)] = (node, EPS, 1.0)
                    else:
                        fixed.update((node, d) for d in (A, B, C, BETA, EPS, GAM))
        for (bi, be), (bj, bs) in self.joints:
            ni = offs[bi] if be == "start" else offs[bi + 1] - 1
            nj = offs[bj] if bs == "start" else offs[bj + 1] - 1
            for d in (A, B, C, BETA):
                if d is not None:
                    tie[(nj, d)] = (ni, d, 1.0)
        count = 0
        for node in range(self.n_nodes):
            for d in range(k):
                if (node, d) in fixed:
                    index[node, d] = -1
                elif (node, d) in tie:
                    continue
                else:
                    index[node, d] = count
                    count += 1
        for (node, d), (tn, td, s) in tie.items():
            if (node, d) in fixed:
                continue
            index[node, d] = index[tn, td]
            sign[node, d] = s * sign[tn, td]
        index[index == -2] = -1
        return index, sign, count


def graded_nodes(s0: float, s1: float, n_elements: int, cluster: str = "both",
                 strength: float = 0.75) -> np.ndarray:
    """Node coordinates on [s0, s1], denser near the ends where boundary layers live.

    ``cluster`` is ``"both"``, ``"start"``, ``"end"`` or ``"none"``; ``strength`` in [0, 1)
    sets the end element size to about (1 - strength) times the mean.
    """
    if not 0 <= strength < 1:
        raise ValueError(f"grading strength must lie in [0, 1), got {strength!r}")
    t = np.linspace(0.0, 1.0, int(n_elements) + 1)
    if cluster == "both":
        g = t - strength * np.sin(2 * np.pi * t) / (2 * np.pi)
    elif cluster == "start":
        g = t - strength * np.sin(np.pi * t) / np.pi
        g = g / g[-1]
    elif cluster == "end":
        g = 1.0 - (lambda u: (u - strength * np.sin(np.pi * u) / np.pi))(1.0 - t)
        g = g / g[-1]
    elif cluster == "none":
        g = t
    else:
        raise ValueError(f"cluster must be both|start|end|none, got {cluster!r}")
    return s0 + (s1 - s0) * g


#: default number of meridian elements of a hemisphere; the default mesh takes the larger of
#: this (scaled with theta) and 1.7 theta / sqrt(hbar), about 8 elements per wavelength of
#: the short sphere-like modes (2 pi sqrt(R h) / (3 (1 - nu^2))^(1/4)) that decide domes
#: near theta = pi.  A hemisphere converges fast (hbar = 0.005, n = 2: 16 elements are
#: within 0.04 % of 72); the 2 % refinement criterion is tested in tests/axisym.
DOME_ELEMENTS = 24


def default_dome_elements(dome) -> int:
    """Default meridian element count of a dome (see :data:`DOME_ELEMENTS`), 16..120."""
    n = max(DOME_ELEMENTS * dome.theta / (math.pi / 2), 1.7 * dome.theta / math.sqrt(dome.hbar))
    return int(min(120, max(16, round(n))))


def dome_mesh(dome, n_elements: int | None = None) -> MeridianMesh:
    """One sphere branch from the valve edge (clamped) to the base (free or clamped).

    A dome with theta = pi closes at the bottom pole: that end is an ``"axis"`` end.
    ``n_elements`` defaults to :func:`default_dome_elements`.
    """
    if n_elements is None:
        n_elements = default_dome_elements(dome)
    R = dome.R
    s0, s1 = R * dome.valve_angle, R * dome.theta
    end = "axis" if dome.theta > math.pi - 1e-9 else dome.base
    nodes = graded_nodes(s0, s1, n_elements, "both", 0.8)
    br = Branch("shell", "sphere", R, nodes, dome.h, dome.material, start="clamped", end=end)
    return MeridianMesh((br,))


def band_mesh(radius: float, length: float, h: float, material: Material,
              n_elements: int = 8, ends: str = "sliding") -> MeridianMesh:
    """A short cylindrical band (the ring / long tube of VERIFICATION.md #1).

    ``ends="sliding"`` puts both edges on symmetry planes: the band is a slice of an
    infinitely long tube in plane strain; ``"free"`` gives a free-edged ring band.
    """
    nodes = graded_nodes(0.0, length, n_elements, "none")
    return MeridianMesh((Branch("band", "cylinder", radius, nodes, h, material,
                                start=ends, end=ends, z0=0.5 * length),))


def balloon_mesh(radius: float, t: float, material: Material,
                 n_elements: int = 16) -> MeridianMesh:
    """A complete sphere from pole to pole (both ends on the axis): the balloon of #4."""
    nodes = graded_nodes(0.0, math.pi * radius, n_elements, "none")
    return MeridianMesh((Branch("balloon", "sphere", radius, nodes, t, material,
                                start="pole", end="axis"),))


#: default element counts of the gripper's shell and film branches
GRIPPER_SHELL_ELEMENTS = 40
GRIPPER_FILM_ELEMENTS = 24


def gripper_mesh(design, n_shell: int | None = None, n_film: int | None = None
                 ) -> MeridianMesh:
    """Hemisphere (valve clamped) + flat film, joined rigidly at the equator node.

    The film lies in the base plane z = R cos(theta) and runs from the equator to the
    axis.  Only theta = pi/2 gives the perpendicular joint of the reference gripper; other
    cap angles are accepted (the joint keeps whatever angle the two meridians make).
    """
    n_shell = n_shell or GRIPPER_SHELL_ELEMENTS
    n_film = n_film or GRIPPER_FILM_ELEMENTS
    R = design.R
    rb = R * math.sin(design.theta)
    shell = Branch("shell", "sphere", R,
                   graded_nodes(R * design.valve_angle, R * design.theta, n_shell, "both", 0.8),
                   design.h, design.shell, start="clamped", end="joint")
    film = Branch("film", "plate", rb, graded_nodes(0.0, rb, n_film, "start", 0.75),
                  design.t, design.film, start="joint", end="axis",
                  z0=R * math.cos(design.theta))
    return MeridianMesh((shell, film), joints=(((0, "end"), (1, "start")),))
