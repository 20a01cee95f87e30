"""JAX configuration for the mechanics layer.

The shell energies involve differences of nearly equal numbers (thin shells, nearly
incompressible rubber), so float32 is not enough: every mechanics entry point calls
:func:`ensure_x64` before it creates an array.  Nothing is changed at import time.
"""

from __future__ import annotations

import os
from pathlib import Path

_done = False
_cache_done = False


def ensure_x64() -> None:
    """Enable JAX 64-bit mode and pin JAX to the CPU (idempotent, cheap after the first call)."""
    global _done
    if _done:
        return
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    import jax

    jax.config.update("jax_enable_x64", True)
    _done = True


def cache_root() -> Path | None:
    """The folder of shellgrip's JAX caches: ``$SHELLGRIP_JAX_CACHE``, default
    ``~/.cache/shellgrip/jax``; None when that variable is ``off`` (or ``0``, ``none``)."""
    where = os.environ.get("SHELLGRIP_JAX_CACHE", "")
    if where.lower() in ("off", "0", "none"):
        return None
    return Path(where) if where else Path.home() / ".cache" / "shellgrip" / "jax"


def enable_compilation_cache() -> None:
    """Point JAX's persistent compilation cache at :func:`cache_root` (once; cheap after).

    The shell and axisymmetric kernels take seconds to minutes to compile; the cache makes
    that a one-time cost per machine.  A cache the user configured already is left alone,
    and a folder that cannot be made (read-only home) just means compiling each time.
    """
    global _cache_done
    if _cache_done:
        return
    _cache_done = True
    import jax

    folder = cache_root()
    if folder is None or jax.config.jax_compilation_cache_dir:
        return
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
