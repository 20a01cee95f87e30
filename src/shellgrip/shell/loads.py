"""External loads on a :class:`~shellgrip.shell.model.ShellModel` (full DOF vectors, N).

* point loads and surface dead loads (traction per unit *reference* area): constant
  vectors;
* uniform pressure ``p`` (Pa) on the mid-surface, positive pushing against the normal
  (external pressure, i.e. the SPEC's suction P > 0 on a dome with outward normals):

  - dead: nodal forces -p A0 N0 / 3 per triangle from the reference geometry;
  - follower: -p A(x) n(x) / 3 per triangle on the current geometry; its load stiffness
    -d f / d x is assembled exactly (by JAX) and is *not* symmetric on an open surface:
    the skew part is a boundary term (it integrates to zero on a closed surface).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.sparse as sp


def point_loads(model, nodes, forces) -> np.ndarray:
    """(ndof,) load vector from forces (k, 3) (N) at ``nodes`` (k,)."""
    f = np.zeros(model.ndof)
    nodes = np.atleast_1d(np.asarray(nodes, np.int64))
    forces = np.broadcast_to(np.asarray(forces, float), (len(nodes), 3))
    for k in range(3):
        np.add.at(f, 3 * nodes + k, forces[:, k])
    return f


def surface_dead_load(model, traction, triangles=None) -> np.ndarray:
    """(ndof,) consistent nodal forces of a traction (3,) or (m, 3) (Pa = N/m^2 of
    reference area), e.g. self-weight rho h g; lumped A0/3 per vertex (exact for a
    constant traction on linear triangles)."""
    mesh = model.mesh
    tri = mesh.triangles
    t = np.broadcast_to(np.asarray(traction, float), (len(tri), 3))
    w = mesh.triangle_areas()[:, None] * t / 3.0
    if triangles is not None:
        mask = np.zeros(len(tri), bool)
        mask[np.asarray(triangles)] = True
        w = w * mask[:, None]
    f = np.zeros(model.ndof)
    for v in range(3):
        for k in range(3):
            np.add.at(f, 3 * tri[:, v] + k, w[:, k])
    return f


def dead_pressure_load(model, p: float, triangles=None) -> np.ndarray:
    """(ndof,) nodal forces of a pressure p (Pa) acting on the reference normals."""
    mesh = model.mesh
    n = mesh.triangle_normals()
    return surface_dead_load(model, -p * n, triangles)


@lru_cache(maxsize=4)
def _pressure_kernels():
    import jax
    import jax.numpy as jnp

    def face_force(x9):
        x = x9.reshape(3, 3)
        a = 0.5 * jnp.cross(x[1] - x[0], x[2] - x[0])
        # force per vertex for unit external pressure: -A n / 3
        return jnp.tile(-a / 3.0, 3)

    force = jax.jit(jax.vmap(face_force))
    jac = jax.jit(jax.vmap(jax.jacfwd(face_force)))
    return force, jac


def _face_dofs(model, triangles):
    tri = model.mesh.triangles
    if triangles is not None:
        tri = tri[np.asarray(triangles)]
    return (3 * tri[:, :, None] + np.arange(3)).reshape(len(tri), 9)


def follower_pressure_load(model, d, p: float, triangles=None) -> np.ndarray:
    """(ndof,) nodal forces of a follower pressure p (Pa) on the deformed geometry."""
    import jax.numpy as jnp

    dofs = _face_dofs(model, triangles)
    x = (model.reference_dofs + np.asarray(d, float))[dofs]
    fe = np.asarray(_pressure_kernels()[0](jnp.asarray(x))) * p
    return np.bincount(dofs.ravel(), fe.ravel(), minlength=model.ndof)


def follower_pressure_stiffness(model, d, p: float, triangles=None) -> sp.csr_matrix:
    """Load stiffness -d f/d d of the follower pressure on the free DOFs (CSR, not
    symmetric for an open surface).  Add it to the internal tangent."""
    import jax.numpy as jnp

    dofs = _face_dofs(model, triangles)
    x = (model.reference_dofs + np.asarray(d, float))[dofs]
    ke = -p * np.asarray(_pressure_kernels()[1](jnp.asarray(x)))
    red = -np.ones(model.ndof, np.int64)
    red[model.free] = np.arange(len(model.free))
    ed = red[dofs]
    rows = np.broadcast_to(ed[:, :, None], ke.shape).ravel()
    cols = np.broadcast_to(ed[:, None, :], ke.shape).ravel()
    keep = (rows >= 0) & (cols >= 0)
    nf = len(model.free)
    return sp.csr_matrix((ke.ravel()[keep], (rows[keep], cols[keep])), shape=(nf, nf))
