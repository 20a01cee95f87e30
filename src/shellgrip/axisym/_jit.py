"""JIT plumbing of the axisymmetric kernels: persistent compile cache and shape buckets.

The pointwise kernels take seconds to compile on a small machine (their Hessians are
forward-over-reverse over 18 jet partials), so :func:`enable_compile_cache` turns on
JAX's persistent compilation cache (directory from ``SHELLGRIP_JAX_CACHE``, default
``~/.cache/shellgrip/jax``; set it to ``off`` to disable), and :func:`bucket` pads batch
sizes to powers of two so meshes of different sizes share compiled code.  Called from the
solver entry points (never at import time).
"""

from __future__ import annotations

import numpy as np


def enable_compile_cache() -> None:
    """JAX's persistent compilation cache (:func:`shellgrip.jaxconfig.enable_compilation_cache`)."""
    from shellgrip.jaxconfig import enable_compilation_cache

    enable_compilation_cache()


def bucket(n: int, minimum: int = 64) -> int:
    """The smallest power of two >= max(n, minimum)."""
    return int(max(minimum, 1 << int(np.ceil(np.log2(max(n, 1))))))


def pad_rows(a: np.ndarray, size: int) -> np.ndarray:
    """Pad axis 0 of ``a`` to ``size`` rows by repeating its first row (valid data)."""
    if a.shape[0] == size:
        return a
    extra = np.repeat(a[:1], size - a.shape[0], axis=0)
    return np.concatenate([a, extra], axis=0)


def single_threaded_blas():
    """Context manager limiting BLAS to one thread (threadpoolctl, if installed).

    The axisymmetric problems are small (a few hundred DOFs): on a machine with few,
    shared cores a multi-threaded BLAS spends its time spinning and synchronising (the
    deflation test ran 4x slower with 2 OpenBLAS threads on the loaded 2-core development
    box).  Without threadpoolctl this is a no-op (set OMP_NUM_THREADS=1 instead).  The
    shared :func:`shellgrip.solvers.linear.single_threaded_blas` (threadpoolctl's library
    scan made once per process)."""
    from shellgrip.solvers.linear import single_threaded_blas as shared

    return shared()
