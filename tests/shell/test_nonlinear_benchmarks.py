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


def test_slit_annular_plate_coarse_partial_load():
    """#11 on a 6x30 mesh to P/P_max = 0.2 (Sze's path there: w_A 6.725, w_B 9.160, already
    w_B / R_o ~ 0.9): measured -2.6 % and -2.0 %.  At full load the same mesh is -5.8 /
    -4.4 % and the error shrinks 2.8x from 6x30 to 10x80 (-2.1 / -1.6 %), converging from
    below; 4 % bounds the coarse error at this load (a wrong bending or membrane
    stiffness, or a lost load, moves these by far more)."""
    opt = ArcLengthOptions(dlam0=0.05, ds_max=4.0, target_iter=8, max_iter=20)
    for r in b.slit_annulus_case(6, 30, lam_end=0.2, tolerance=0.04, options=opt):
        assert r.passed, r.to_dict()
        assert r.result < r.reference  # the triangles converge from below here


def test_arc_length_solves_keep_diagonal_pivots_on_the_thin_slit_plate(monkeypatch):
    """The thin slit plate's tangents solve to relative residuals of ~5e-8 by conditioning
    alone; the arc length accepts that (its Newton corrections need no more) instead of
    refactorising them with threshold pivoting, which fills far more on fine meshes: with
    the general 1e-8 check 166 of 196 tangents of the 6x30 full-load path were refactorised
    and the 16x128 mesh ran over an hour; with 1e-5 none, the same w_A, w_B to 1e-12 and
    16x128 in 309 s.  Here: no threshold factorisation on the partial-load path."""
    import shellgrip.solvers.linear as lin

    thresholds = []
    orig = lin._splu

    def counting(K, thresh):
        thresholds.append(thresh)
        return orig(K, thresh)

    monkeypatch.setattr(lin, "_splu", counting)
    opt = ArcLengthOptions(dlam0=0.05, ds_max=4.0, target_iter=8, max_iter=20)
    rows = b.slit_annulus_case(6, 30, lam_end=0.2, tolerance=0.04, options=opt)
    assert thresholds and all(t == 0.0 for t in thresholds)
    assert all(r.passed for r in rows)
