"""Geometric imperfections of the gripper: dome buckling modes (SPEC sections 3 and 4).

The seed is a combination of the first free-dome and the first clamped-dome linear
buckling modes of the gripper's own hemisphere, each normalised to a unit largest vertex
displacement and scaled to ``amplitude * h`` (default 0.01 h each), so that no mode is
favoured by construction.  The modes come from the 3D shell (:class:`ShellModel` on the
hemisphere part of the gripper mesh, the same vertices), by :func:`dome_buckling_mode`:

    (K0 + lam (K_sigma + K_p)) phi = 0

with K0 the tangent at rest, K_sigma = dK/ds along the linear pre-buckling state of a
unit uniform external pressure (K0 d1 = f(1)) and K_p the load stiffness of the follower
pressure on the open dome (non-symmetric at the free edge), the pole clamped over the
valve region and the base edge free or clamped.  The film's interior vertices take the
rim's offset scaled by r / a (zero at the film centre), a smooth extension of the
seeded equator into the (stress-free) film.

A user mode file (.npz) may replace the dome modes: an array ``offsets`` (n, 3) in m is
applied as is; an array ``mode`` (n, 3) is normalised and scaled like a dome mode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from shellgrip.mesh.core import Mesh


@dataclass(frozen=True)
class Imperfection:
    """A seeded imperfection and how it was made (recorded with every result).

    Attributes:
        kind: ``"dome_modes"``, ``"none"`` or ``"file"``.
        offsets: (n, 3) vertex offsets (m) on the gripper mesh.
        amplitude_free, amplitude_clamped: amplitudes as fractions of h.
        eigenvalues: (free, clamped) linear buckling pressures of the dome (Pa, follower
            load), NaN where not computed.
        source: file path for ``"file"``.
        setup_s: wall time of the eigen set-up (s).
    """

    kind: str
    offsets: np.ndarray
    amplitude_free: float = 0.0
    amplitude_clamped: float = 0.0
    eigenvalues: tuple = (math.nan, math.nan)
    source: str | None = None
    setup_s: float = 0.0

    def to_dict(self) -> dict:
        return {"kind": self.kind, "amplitude_free_h": self.amplitude_free,
                "amplitude_clamped_h": self.amplitude_clamped,
                "dome_P_free_Pa": self.eigenvalues[0], "dome_P_clamped_Pa": self.eigenvalues[1],
                "max_offset_m": float(np.linalg.norm(self.offsets, axis=1).max()),
                "source": self.source}


def _skew(w: np.ndarray) -> np.ndarray:
    z = np.zeros(len(w))
    return np.stack([np.stack([z, -w[:, 2], w[:, 1]], -1),
                     np.stack([w[:, 2], z, -w[:, 0]], -1),
                     np.stack([-w[:, 1], w[:, 0], z], -1)], 1)


def pressure_load(points: np.ndarray, triangles: np.ndarray):
    """Uniform external (suction) pressure of 1 Pa on an open surface, follower form.

    Returns:
        f: (3n,) nodal forces (N): each triangle pushes its three vertices by -n2 / 6,
            n2 = (x_b - x_a) x (x_c - x_a) (twice the area along the outward normal).
        Kp: (3n, 3n) load stiffness -df/dx (N/m), CSR, non-symmetric on an open surface.
    """
    n = len(points)
    X = [points[triangles[:, k]] for k in range(3)]
    n2 = np.cross(X[1] - X[0], X[2] - X[0])
    f = np.zeros((n, 3))
    for k in range(3):
        np.add.at(f, triangles[:, k], -n2 / 6.0)
    # d n2 / d x_j = [x_{j+2} - x_{j+1}]_x (cyclic), the same for every receiving vertex
    rows, cols, vals = [], [], []
    for j in range(3):
        block = _skew(X[(j + 2) % 3] - X[(j + 1) % 3]) / 6.0
        for i in range(3):
            r = 3 * triangles[:, i][:, None, None] + np.arange(3)[None, :, None]
            c = 3 * triangles[:, j][:, None, None] + np.arange(3)[None, None, :]
            rows.append(np.broadcast_to(r, block.shape).ravel())
            cols.append(np.broadcast_to(c, block.shape).ravel())
            vals.append(block.ravel())
    Kp = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(3 * n, 3 * n)).tocsr()
    return f.ravel(), Kp


def hemisphere_submesh(mesh: Mesh, part: np.ndarray) -> Mesh:
    """The shell part (``part == 0``) of a gripper mesh, on the same leading vertices.

    :func:`shellgrip.mesh.gripper_mesh` numbers the dome's vertices first, so the submesh's
    vertex k is the gripper's vertex k.  Node sets: ``valve`` and ``base`` (the equator).
    """
    tri = mesh.triangles[np.asarray(part) == 0]
    nd = int(tri.max()) + 1
    if np.any(mesh.triangles[np.asarray(part) != 0] >= nd) is False:  # pragma: no cover
        raise ValueError("film triangles use no film vertex: not a gripper mesh")
    return Mesh(mesh.points[:nd], tri, {"valve": mesh.node_sets["valve"],
                                         "base": mesh.node_sets["equator"]})


def dome_buckling_mode(dome: Mesh, material, h: float, base: str = "free", k: int = 6):
    """First linear buckling mode of a dome under uniform external follower pressure.

    Args:
        dome: the hemisphere mesh (node sets ``valve`` and ``base``), normals outward.
        material: shell material; h: thickness (m).
        base: ``"free"`` or ``"clamped"`` base edge (the pole region is clamped).
        k: eigenpairs computed (the lowest positive one is returned).

    Returns:
        (P_cr (Pa), mode (n, 3) vertex displacement, largest vertex norm 1).
    """
    from shellgrip.shell.gripper import CompositeShellModel
    from shellgrip.shell.model import Supports

    if base not in ("free", "clamped"):
        raise ValueError(f"base must be 'free' or 'clamped', got {base!r}")
    clamped = dome.node_sets["valve"]
    if base == "clamped":
        clamped = np.concatenate([clamped, dome.node_sets["base"]])
    # the gripper's own element kernel (one material, no crease): the compiled kernel is
    # shared with the deflation run
    model = CompositeShellModel(dome, material, h, Supports(clamped=clamped),
                                materials=(material,))
    free = model.free
    n3 = 3 * dome.n_points
    d0 = np.zeros(model.ndof)
    K0 = model.hessian(d0).tocsc()
    f, Kp = pressure_load(dome.points, dome.triangles)
    f_full = np.concatenate([f, np.zeros(model.ndof - n3)])
    from shellgrip.solvers.linear import factorize, trusted_solve

    solve0 = factorize(K0)  # symmetric, diagonal pivots (checked): far less fill
    d1 = model.expand(solve0(f_full[free]))
    Ks = model.hessian_derivative(d0, d1)
    vf = free[free < n3]
    sel = np.flatnonzero(free < n3)
    S = sp.csr_matrix((np.ones(sel.size), (sel, vf)), shape=(len(free), n3))
    B = (Ks + S @ Kp @ S.T).tocsc()
    # (K0 + lam B) phi = 0  <=>  K0^-1 B phi = mu phi, mu = -1/lam: want the largest -mu
    solve = trusted_solve(solve0, K0.shape[0])  # checked once, not at every iteration
    op = spla.LinearOperator(K0.shape, matvec=lambda x: solve(B @ x), dtype=float)
    mu, vec = spla.eigs(op, k=min(k, K0.shape[0] - 2), which="LM", tol=1e-10,
                        v0=np.ones(K0.shape[0]))
    lam = -1.0 / mu.real
    ok = (lam > 0) & (np.abs(mu.imag) <= 1e-6 * np.abs(mu).max())
    if not ok.any():
        raise RuntimeError(f"no positive buckling load among {np.sort(lam)} Pa: "
                           "increase k")
    j = np.flatnonzero(ok)[np.argmin(lam[ok])]
    v = vec[:, j].real
    res = np.linalg.norm(K0 @ v + lam[j] * (B @ v)) / max(np.linalg.norm(K0 @ v), 1e-300)
    if not res <= 1e-6:
        raise RuntimeError(f"the {base}-dome buckling mode has relative residual {res:.1e} "
                           "(> 1e-6): the eigen-solve is inaccurate")
    phi = model.displacements(model.expand(v))
    phi = phi / np.linalg.norm(phi, axis=1).max()
    big = np.argmax(np.abs(phi).ravel())
    phi = phi * np.sign(phi.ravel()[big])  # a deterministic sign
    return float(lam[j]), phi


def extend_into_film(mesh: Mesh, dome_offsets: np.ndarray, centre_z: float) -> np.ndarray:
    """(n, 3) offsets on the whole gripper from those of its dome vertices.

    Film vertices beyond the dome's take the offset of the rim at their angle (linear
    interpolation around the equator) times r / a (a the film radius)."""
    nd = len(dome_offsets)
    out = np.zeros((mesh.n_points, 3))
    out[:nd] = dome_offsets
    rim = mesh.node_sets["equator"]
    ang_rim = np.mod(np.arctan2(mesh.points[rim, 1], mesh.points[rim, 0]), 2 * np.pi)
    order = np.argsort(ang_rim)
    a_s = np.concatenate([ang_rim[order], [ang_rim[order][0] + 2 * np.pi]])
    w_rim = dome_offsets[rim][order]
    w_s = np.vstack([w_rim, w_rim[:1]])
    a_rad = np.linalg.norm(mesh.points[rim, :2], axis=1).mean()
    film = np.arange(nd, mesh.n_points)
    p = mesh.points[film]
    ang = np.mod(np.arctan2(p[:, 1], p[:, 0]), 2 * np.pi)
    ang = np.where(ang < a_s[0], ang + 2 * np.pi, ang)
    r = np.linalg.norm(p[:, :2], axis=1) / a_rad
    for c in range(3):
        out[film, c] = r * np.interp(ang, a_s, w_s[:, c])
    return out


def dome_mode_imperfection(design, mesh: Mesh, part: np.ndarray, amplitude_free: float = 0.01,
                           amplitude_clamped: float = 0.01) -> Imperfection:
    """The SPEC section 4 seed on a (perfect) gripper mesh: first free-dome mode times
    ``amplitude_free * h`` plus first clamped-dome mode times ``amplitude_clamped * h``."""
    import time

    from shellgrip.shell.gripper import shell_material_for_kernels

    for name, a in (("amplitude_free", amplitude_free), ("amplitude_clamped", amplitude_clamped)):
        if not (math.isfinite(a) and a >= 0):
            raise ValueError(f"{name} must be a finite fraction of h >= 0, got {a!r}")
    t0 = time.perf_counter()
    dome = hemisphere_submesh(mesh, part)
    total = np.zeros((dome.n_points, 3))
    eig = []
    for base, amp in (("free", amplitude_free), ("clamped", amplitude_clamped)):
        if amp == 0:
            eig.append(math.nan)
            continue
        P, phi = dome_buckling_mode(dome, shell_material_for_kernels(design.shell),
                                    design.h, base)
        eig.append(P)
        total += amp * design.h * phi
    zc = float(mesh.points[mesh.node_sets["film_centre"], 2].mean())
    offsets = extend_into_film(mesh, total, zc)
    return Imperfection("dome_modes", offsets, amplitude_free, amplitude_clamped, tuple(eig),
                        setup_s=time.perf_counter() - t0)


def file_imperfection(path, mesh: Mesh, h: float, amplitude: float = 0.01) -> Imperfection:
    """Imperfection from a user .npz: ``offsets`` (n, 3) m as is, or ``mode`` (n, 3)
    normalised to a unit largest vertex displacement and scaled to ``amplitude * h``."""
    path = Path(path)
    try:
        data = np.load(path)
    except (OSError, ValueError) as exc:
        raise ValueError(f"cannot read imperfection file {path}: {exc}") from exc
    keys = set(data.files)
    if "offsets" in keys:
        w = np.asarray(data["offsets"], float)
        amp = math.nan
    elif "mode" in keys:
        w = np.asarray(data["mode"], float)
        norm = np.linalg.norm(w, axis=1).max() if w.ndim == 2 else 0.0
        if not norm > 0:
            raise ValueError(f"{path}: array 'mode' is zero or malformed")
        w = amplitude * h * w / norm
        amp = amplitude
    else:
        raise ValueError(f"{path}: expected an array 'offsets' (m) or 'mode', found "
                         f"{sorted(keys)}")
    if w.shape != (mesh.n_points, 3) or not np.all(np.isfinite(w)):
        raise ValueError(f"{path}: imperfection must be finite with shape ({mesh.n_points}, 3) "
                         f"(one row per vertex of this mesh), got {w.shape}")
    return Imperfection("file", w, amp, math.nan, source=str(path))


def no_imperfection(mesh: Mesh) -> Imperfection:
    return Imperfection("none", np.zeros((mesh.n_points, 3)))
