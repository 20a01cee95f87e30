"""Linear buckling of a shell of revolution, harmonic by harmonic.

Classical linear bifurcation: the axisymmetric pre-buckling state is the linear response
u1 (m per Pa) to a unit external pressure, and the critical pressure of wave number n is
the smallest lambda > 0 with

    (K0_n + lambda (K1_n + Kp_n)) v = 0,

where K0_n is the harmonic-n second variation of the shell energy at the reference state,
K1_n the initial-stress stiffness of the linear pre-buckling stresses (the second variation
of the strain invariants weighted by those stresses), and Kp_n the load stiffness of a unit
follower pressure (absent for a dead, fixed-direction load).  The initial-displacement
terms (the change of the material stiffness along u1) are left out, as in classical linear
buckling: kept alone, without their quadratic partner, they make the pencil indefinite near
the small clamped pole of thick domes and give spurious local roots (hbar = 0.1 showed
them; the second variation evaluated exactly at lambda u1 has none, and agrees with this
formulation to 0.5 %, see tests/axisym/test_dome.py).  Kp_n is taken directly from
the linearised virtual work, not from a potential: on an open shell (a free edge) the
follower pressure has no potential and Kp_n is not symmetric; its edge part is what makes
the free dome's follower load slightly *less* destabilising than the dead load
(VERIFICATION.md #3b).  The non-symmetric problem is solved by Arnoldi iteration on
K0^-1 (K1 + Kp) (ARPACK via scipy), giving real eigenvalues here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigs

from shellgrip.axisym._jit import single_threaded_blas
from shellgrip.axisym.model import AxisymModel, bandwidth, cholesky_banded

LOADS = ("follower", "dead")


class SupportError(ValueError):
    """A harmonic has a zero-energy (rigid-body) mode: the supports do not hold the shell."""


@dataclass(frozen=True)
class HarmonicBuckling:
    """Critical pressures of one wave number.

    Attributes:
        n: circumferential wave number.
        loads: the lowest critical external pressures (Pa), ascending, shape (k,).
        modes: harmonic mode amplitudes (k, n_nodes, 3): (A, B, C) of
            u = A cos(n phi) e_r + B sin(n phi) e_phi + C cos(n phi) e_z at the branch
            nodes, each mode scaled to a largest amplitude of 1.
        n_dof: number of DOFs of the harmonic problem.
    """

    n: int
    loads: np.ndarray
    modes: np.ndarray
    n_dof: int


def lowest_positive_eigenvalues(A: np.ndarray, B: np.ndarray, k: int = 1, *,
                                dense: bool | None = None, v0: np.ndarray | None = None):
    """Smallest k real lambda > 0 with (A + lambda B) v = 0, A symmetric positive definite.

    mu = 1 / lambda are the largest-real-part eigenvalues of -A^-1 B: implicitly restarted
    Arnoldi (ARPACK, ``scipy.sparse.linalg.eigs``) with one banded Cholesky factor of A
    (LAPACK dpbtrs per matvec), falling back to dense QZ if it does not converge.

    Args:
        A: (N, N) SPD.  B: (N, N), symmetric or not.
        k: number of eigenvalues.
        dense: force the dense QZ solver (default: dense only for N <= 40).
        v0: (N,) ARPACK starting vector (e.g. the mode of a neighbouring harmonic), or None.

    Returns:
        (lam (m,), V (N, m)) with m <= k: eigenvalues ascending and their vectors.

    Raises:
        SupportError: A is not positive definite.
    """
    N = A.shape[0]
    try:
        cb = cholesky_banded(A)
    except sla.LinAlgError:
        raise SupportError("the harmonic stiffness is not positive definite: the supports "
                           "leave a rigid-body or mechanism mode") from None
    if dense is None:
        dense = N <= 40
    if not dense:
        # matvec -A^-1 B x with LAPACK's banded Cholesky solve called directly (dpbtrs):
        # the scipy wrapper's per-call checks cost more than the solve at N ~ 150, and
        # forming -A^-1 B densely (N right-hand sides) costs more than ARPACK's ~40 matvecs
        dpbtrs = sla.lapack.dpbtrs

        def matvec(x):
            y, info = dpbtrs(cb, B @ x, lower=0)
            if info != 0:
                raise sla.LinAlgError(f"dpbtrs failed (info {info})")
            return -y

        M = LinearOperator((N, N), matvec=matvec, dtype=float)
        # nev = k Ritz values on a 12-vector Krylov space: 3-5x faster than nev = k + 2
        # (benchmarks/bench_axisym.py) with the same 1e-10 tolerance; if the k
        # largest-real-part values are not all real and positive (a complex pair), retry
        # with k + 2 and keep the real ones.  Few restarts: when the wanted values sit in a
        # cluster next to many larger negative ones (n = 0, 1 of a thin dome: 80 of them,
        # 300+ matvecs) the shift-invert below is 5x faster.
        slow = False
        for nev in (min(k, N - 2), min(k + 2, N - 2)):
            try:
                mu, V = eigs(M, k=nev, which="LR", tol=1e-10, v0=v0,
                             ncv=min(N - 1, max(2 * nev + 8, 12)), maxiter=LR_RESTARTS)
            except ArpackNoConvergence:
                slow = True
                break
            good = (np.abs(mu.imag) <= 1e-6 * np.abs(mu.real)) & (mu.real > 0)
            if good.sum() >= min(k, nev):
                break
        if slow:
            try:
                mu, V = _shift_invert_largest(A, B, k, v0)
            except (ArpackNoConvergence, RuntimeError, sla.LinAlgError):
                dense = True
    if dense:
        mu, V = sla.eig(-B, A, check_finite=False)
        ok = np.isfinite(mu)
        mu, V = mu[ok], V[:, ok]
    real = (np.abs(mu.imag) <= 1e-6 * np.abs(mu.real)) & (mu.real > 0)
    mu, V = mu[real].real, V[:, real].real
    order = np.argsort(-mu)[:k]
    return 1.0 / mu[order], V[:, order]


#: Arnoldi restarts of the direct (largest-real-part) iteration before the shift-invert one
LR_RESTARTS = 5


def _shift_invert_largest(A, B, k, v0):
    """The k largest real eigenvalues mu of -A^-1 B by shift-invert about a bracketing
    shift tau: (M - tau)^-1 = -(B + tau A)^-1 A.

    tau is found by halving from above while B_s + tau A (B_s the symmetric part of B) is
    positive definite: by Sylvester's law of inertia no eigenvalue of -A^-1 B_s exceeds
    such a tau, and the first failure puts the largest one in (tau / 2, tau].  With
    every mu below tau, the largest mu are the largest-magnitude eigenvalues of the
    inverted operator.  The bracket is exact for a symmetric B (dead load); the follower
    load's edge term makes B slightly non-symmetric, which moves the eigenvalues little
    compared with the factor 2 of the bracket.  Returns the real ones of the k
    eigenvalues nearest tau, (mu (m,), V (N, m)) with m <= k; raises
    RuntimeError when no positive eigenvalue exists.
    """
    import scipy.sparse as sps
    from scipy.sparse.linalg import splu

    Bs = 0.5 * (B + B.T)
    u = min(A.shape[0] - 1, 12)  # the harmonic layouts' band (node-by-node numbering)
    if np.any(np.triu(np.abs(A) + np.abs(Bs), u + 1)):
        u = max(bandwidth(A), bandwidth(Bs))

    def pd(t):
        try:
            cholesky_banded(Bs + t * A, u)
            return True
        except sla.LinAlgError:
            return False

    tau = 1.0
    for _ in range(40):
        if pd(tau):
            break
        tau *= 4.0
    else:
        raise RuntimeError("no positive-definite shift found")
    for _ in range(100):  # by quarters, then one half: the bracket (tau / 2, tau]
        if not pd(0.25 * tau):
            break
        tau *= 0.25
    else:
        raise RuntimeError("no positive eigenvalue (B_s + tau A stays positive definite)")
    if pd(0.5 * tau):
        tau *= 0.5
    N = A.shape[0]
    lu = splu(sps.csc_matrix(B + tau * A), permc_spec="MMD_AT_PLUS_A")

    def matvec(x):
        return -lu.solve(A @ x)

    op = LinearOperator((N, N), matvec=matvec, dtype=float)
    nu, V = eigs(op, k=min(k, N - 2), which="LM", tol=1e-10, v0=v0,
                 ncv=min(N - 1, max(2 * k + 8, 12)), maxiter=20 * N)
    mu = tau + 1.0 / nu
    real = np.abs(mu.imag) <= 1e-6 * np.abs(mu.real)  # complex pairs are not buckling loads
    return mu[real], V[:, real]


def prebuckling(model: AxisymModel):
    """Linear axisymmetric response to a unit external pressure: (u1 (n_dof,), K0)."""
    q0 = np.zeros(model.n_dof)
    _, _, K = model.energy_derivatives(q0)
    f = model.pressure_force(q0)
    try:
        u1 = sla.solve(K, -f, assume_a="sym")
    except sla.LinAlgError:
        raise SupportError("the axisymmetric stiffness is singular: the supports leave a "
                           "rigid-body mode") from None
    return u1, K


def _mode_amplitudes(model: AxisymModel, n: int, v: np.ndarray) -> np.ndarray:
    index, sign, _ = model.harmonic_dofs(n)
    vp = np.append(v, 0.0)
    nodal = vp[np.where(index < 0, len(v), index)] * sign
    amp = nodal[:, :3]
    scale = np.abs(amp).max()
    return amp / scale if scale > 0 else amp


def harmonic_buckling(model: AxisymModel, *, load: str = "follower", harmonics=range(13),
                      k: int = 1) -> list[HarmonicBuckling]:
    """Critical external pressures (Pa) of every harmonic about the unloaded reference.

    Args:
        model: the shell.
        load: ``"follower"`` (pressure on the deformed surface) or ``"dead"``.
        harmonics: wave numbers n >= 0.
        k: eigenvalues per harmonic.
    """
    if load not in LOADS:
        raise ValueError(f"load must be one of {LOADS}, got {load!r}")
    harmonics = [int(n) for n in harmonics]
    if any(n < 0 for n in harmonics):
        raise ValueError(f"wave numbers must be >= 0, got {harmonics}")
    if model.mesh.joints:
        # the linear buckling stiffness has no joint term (the joint moment of the
        # pre-buckling state on the dihedral angle's second variation); the deflation's
        # checks have it (AxisymModel.joint_harmonic_blocks)
        raise ValueError("harmonic_buckling does not handle jointed meshes (no joint term in "
                         "its buckling stiffness); use the harmonic checks of "
                         "shellgrip.axisym.deflation.gripper_deflation")
    with single_threaded_blas():
        return _harmonic_buckling(model, load, harmonics, k)


def _harmonic_buckling(model, load, harmonics, k):
    u1, _ = prebuckling(model)
    q0 = np.zeros(model.n_dof)
    forms = model.point_forms(q0)
    dQ = model.point_initial_stress(u1)
    per_branch = []
    for F, d in zip(forms, dQ, strict=True):
        per_branch.append([F["Q"], d + F["Kp"]] if load == "follower" else [F["Q"], d])
    out = []
    for n, (A, B) in zip(harmonics, model.harmonic_matrices_many(q0, harmonics, per_branch),
                         strict=True):
        lam, V = lowest_positive_eigenvalues(A, B, k)
        modes = np.stack([_mode_amplitudes(model, n, V[:, i]) for i in range(V.shape[1])]) \
            if V.shape[1] else np.zeros((0, model.mesh.n_nodes, 3))
        out.append(HarmonicBuckling(n=n, loads=lam, modes=modes, n_dof=A.shape[0]))
    return out


def ring_band_reference(E: float, nu: float, h: float, r: float, load: str) -> float:
    """Critical pressure of a long tube, k D / r^3 (k = 3 follower, 4 dead), Pa.

    VERIFICATION.md #1 (Timoshenko & Gere); used by the tests and benchmarks.
    """
    D = E * h**3 / (12.0 * (1.0 - nu**2))
    return {"follower": 3.0, "dead": 4.0}[load] * D / r**3


def nan_if_empty(a: np.ndarray) -> float:
    return float(a[0]) if len(a) else math.nan
