"""Static solutions of a :class:`~shellgrip.shell.model.ShellModel`."""

from __future__ import annotations

import numpy as np

from shellgrip.solvers.linear import solve


def solve_linear(model, f) -> np.ndarray:
    """Small-displacement solution K0 d = f about the reference state.

    Args:
        model: the shell model (supports eliminated).
        f: (ndof,) load vector (N).

    Returns the full (ndof,) DOF vector (m, rad).
    """
    K = model.hessian(np.zeros(model.ndof))
    return model.expand(solve(K, np.asarray(f, float)[model.free]))
