"""Shells of revolution: axisymmetric path and Fourier-harmonic bifurcation (BOSOR-style).

* :mod:`~shellgrip.axisym.mesh` -- meridian meshes (branches of C1 cubic Hermite elements,
  supports, joints) for domes, the gripper, test bands and balloons;
* :mod:`~shellgrip.axisym.kinematics` -- the pointwise Kirchhoff-Love energy of the full 3D
  shell, the enclosed-volume density and the follower-load form (JAX);
* :mod:`~shellgrip.axisym.model` -- :class:`AxisymModel`: energy, volume, loads and their
  derivatives on the axisymmetric state, and the exact harmonic-n second variations;
* :mod:`~shellgrip.axisym.buckling` -- linear buckling per harmonic;
* :mod:`~shellgrip.axisym.deflation` -- the closed gripper under volume control with
  bifurcation checks.

The user-level entry points are :func:`shellgrip.analysis.buckle.buckle` and
:func:`shellgrip.analysis.deflate.deflate`.
"""
