"""User-level computations: :func:`~shellgrip.analysis.buckle.buckle` (linear buckling of a
dome per harmonic or per mode), :func:`~shellgrip.analysis.deflate.deflate` (the gripper's
P-V curve under volume control), and the regime metrics of a deflation."""
