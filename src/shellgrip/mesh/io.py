"""Mesh export (VTU, XDMF, anything meshio writes) with point and cell fields."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shellgrip.mesh.core import Mesh


def write_mesh(
    path, mesh: Mesh, point_data: dict | None = None, cell_data: dict | None = None,
    displacement=None,
) -> Path:
    """Write ``mesh`` to ``path`` (format from the suffix: .vtu, .xdmf, ...) via meshio.

    Args:
        point_data: name -> (n,) or (n, k) arrays (SI units, say which in the name).
        cell_data: name -> (m,) or (m, k) arrays, one value per triangle.
        displacement: optional (n, 3) displacement (m), written as the point field
            ``displacement`` (use ParaView's "Warp By Vector" to see the deformed shape).
    """
    import meshio

    path = Path(path)
    pdata = {k: np.asarray(v, float) for k, v in (point_data or {}).items()}
    if displacement is not None:
        pdata["displacement"] = np.asarray(displacement, float).reshape(mesh.n_points, 3)
    for k, v in pdata.items():
        if v.shape[0] != mesh.n_points:
            raise ValueError(
                f"point field {k!r} has {v.shape[0]} rows but the mesh has {mesh.n_points} points"
            )
    cdata = {}
    for k, v in (cell_data or {}).items():
        v = np.asarray(v, float)
        if v.shape[0] != mesh.n_triangles:
            raise ValueError(
                f"cell field {k!r} has {v.shape[0]} rows but the mesh has "
                f"{mesh.n_triangles} triangles"
            )
        cdata[k] = [v]
    path.parent.mkdir(parents=True, exist_ok=True)
    m = meshio.Mesh(np.asarray(mesh.points), [("triangle", np.asarray(mesh.triangles))],
                    point_data=pdata, cell_data=cdata)
    m.write(path)
    return path
