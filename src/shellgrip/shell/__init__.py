"""3D thin-shell finite elements: rotation-free Kirchhoff-Love triangles with mid-edge
normals (:mod:`~shellgrip.shell.element`), the assembled model
(:mod:`~shellgrip.shell.model`), loads, static solves, linear buckling of domes and the
verification benchmarks.  See docs/shell-formulation.md.
"""
