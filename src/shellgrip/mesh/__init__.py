"""Triangle surface meshes as immutable values, their generators and file export.

A :class:`Mesh` is data: ``points`` (n, 3) in m, ``triangles`` (m, 3) vertex indices in
counter-clockwise order about the outward normal, and named ``node_sets``.  Generators
return new meshes; nothing mutates one.
"""

from shellgrip.mesh.core import Mesh, merge_meshes
from shellgrip.mesh.generators import (
    cylinder_patch_mesh,
    disk_mesh,
    dome_mesh,
    gripper_mesh,
    mapped_grid,
    plate_mesh,
    sphere_patch_mesh,
)
from shellgrip.mesh.io import write_mesh

__all__ = [
    "Mesh",
    "merge_meshes",
    "mapped_grid",
    "plate_mesh",
    "cylinder_patch_mesh",
    "sphere_patch_mesh",
    "dome_mesh",
    "disk_mesh",
    "gripper_mesh",
    "write_mesh",
]
