"""Light versions of the Sze, Liu & Lo 2004 benchmarks that need arc-length continuation
(VERIFICATION.md #10, #11); the converged tables are in docs/shell-formulation.md."""

import numpy as np

from shellgrip.shell import benchmarks as b
from shellgrip.shell.static import ArcLengthOptions


def test_pullout_cylinder_through_the_snap_coarse():
    """#10 (w_A 2.768, -u_B 4.551, -u_C 3.269 at P_max) on a 12x8 octant: measured
    -2.2 %, -1.3 %, +2.2 % (18x12: -1.4/-0.5/+1.1 %; 36x24: -0.9/-0.1/+0.6 %), so the
    issue's 3 % holds already here.  Coarse arc-length steps (the end point does not
    depend on them).  Past the snap near P/P_max = 0.5 the free end C moves back out
    (-u_C peaks near 3.7 and ends at 3.27): the path must show that turn."""
    paths = []
    rows = b.pullout_cylinder_case(12, 8, options=ArcLengthOptions(dlam0=0.02, ds_max=3.0),
                                   path_out=paths)
    for r in rows:
        assert r.passed, r.to_dict()
    model, path, (_, _, C) = paths[0]
    uc = np.array([-model.displacements(d)[C, 0] for d in path.states])
    assert uc.max() > uc[-1] + 0.2
    lam_peak = path.lams[int(np.argmax(uc))]
    assert 0.3 < lam_peak < 0.7


def test_slit_annular_plate_coarse():
    """#11 (w_A 13.891, w_B 17.528 at P_max = 0.8) on a 6x30 mesh: measured -5.8 % and
    -4.4 %, converging from below (4x20: -8.6 / -6.6 %; 10x80: -2.1 / -1.6 %); 7 %
    bounds the coarse error (a wrong bending or membrane stiffness, or a lost load,
    moves these by far more)."""
    opt = ArcLengthOptions(dlam0=0.05, ds_max=4.0, dlam_max=0.1, target_iter=8, max_iter=20)
    for r in b.slit_annulus_case(6, 30, tolerance=0.07, options=opt):
        assert r.passed, r.to_dict()
        assert r.result < r.reference  # the triangles converge from below here
