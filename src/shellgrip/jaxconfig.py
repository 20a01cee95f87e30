"""JAX configuration for the mechanics layer.

The shell energies involve differences of nearly equal numbers (thin shells, nearly
incompressible rubber), so float32 is not enough: every mechanics entry point calls
:func:`ensure_x64` before it creates an array.  Nothing is changed at import time.
"""

from __future__ import annotations

import os

_done = False


def ensure_x64() -> None:
    """Enable JAX 64-bit mode and pin JAX to the CPU (idempotent, cheap after the first call)."""
    global _done
    if _done:
        return
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    import jax

    jax.config.update("jax_enable_x64", True)
    _done = True
