"""Batched JAX kernels traced once per machine: serialized exports with a symbolic batch.

Every process that builds a shell or contact kernel used to trace it again: Python runs
``jacfwd(grad(energy))`` of the element through JAX's tracer for every batch shape, about
a second per kernel (9.4 s tracing + 2.3 s lowering in the default N = 32 deflation,
session 16; XLA's compilation itself is served by the persistent compilation cache of
:func:`shellgrip.jaxconfig.enable_compilation_cache`).  :class:`BatchedKernel` traces a
kernel once with a *symbolic* leading (batch) dimension (``jax.export``), stores the
serialized export in ``<cache>/exported/``, and later processes deserialize it instead of
tracing; each batch size then only compiles (from the persistent cache).

The file name holds a hash of what the traced program depends on: the kernel's name and
key (its material and options), the argument structure, the JAX version, the x64 flag
and the source of every shellgrip module (any edit makes new files).  Every process calls
the kernel through the export, also the one that wrote it, so all runs evaluate the same
program.  Without the ``flatbuffers`` package (JAX's serializer), with
``SHELLGRIP_JAX_CACHE=off``, or where a kernel cannot be exported, the plain jitted
function is used: the cache only ever saves time.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np


def cache_folder() -> Path | None:
    """``exported/`` under :func:`shellgrip.jaxconfig.cache_root`, or None when the cache
    is off."""
    from shellgrip.jaxconfig import cache_root

    root = cache_root()
    return None if root is None else root / "exported"


@functools.lru_cache(maxsize=1)
def source_hash() -> str:
    """sha256 of the source of every module of the shellgrip package."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def _serializer_available() -> bool:
    try:
        import flatbuffers  # noqa: F401  (what jax.export's serializer needs)
    except ImportError:
        return False
    return True


class BatchedKernel:
    """``kernel(*args)`` for a jitted, batch-vmapped ``fn`` whose every argument leaf has
    the batch as its leading axis, evaluated through a cached export (module docstring).

    Args:
        fn: the jitted function.
        name: a label (the start of the file name).
        key: a string that, with the source hash, identifies the traced program (the
            material's repr, options, constants baked into ``fn``).
    """

    def __init__(self, fn, name: str, key: str):
        self.fn, self.name, self.key = fn, name, key
        self._calls: dict = {}

    def __call__(self, *args):
        import jax

        leaves, tree = jax.tree.flatten(args)
        # a plain Python number has neither: such a call runs the jitted function
        sig = (tree, tuple((tuple(np.shape(a)[1:]), str(getattr(a, "dtype", type(a).__name__)))
                           for a in leaves))
        call = self._calls.get(sig)
        if call is None:
            call = self._calls[sig] = self._load_or_export(args, sig)
        return call(*args)

    def path(self, sig) -> Path | None:
        import jax

        folder = cache_folder()
        if folder is None:
            return None
        ident = repr((self.name, self.key, sig, jax.__version__,
                      bool(jax.config.jax_enable_x64), source_hash()))
        digest = hashlib.sha256(ident.encode()).hexdigest()[:20]
        return folder / f"{self.name}-{source_hash()[:8]}-{digest}.jaxexport"

    def _load_or_export(self, args, sig):
        import jax
        from jax import export

        path = self.path(sig)
        leaves = jax.tree.leaves(args)
        batched = (all(np.ndim(a) >= 1 for a in leaves)
                   and len({np.shape(a)[0] for a in leaves}) == 1)
        if path is None or not batched or not _serializer_available():
            return self.fn
        try:
            exp = export.deserialize(bytearray(path.read_bytes()))
            return jax.jit(exp.call)
        except Exception:  # absent, unreadable or stale: trace and write it again
            pass
        try:
            (b,) = export.symbolic_shape("b")
            specs = jax.tree.map(
                lambda a: jax.ShapeDtypeStruct((b,) + tuple(a.shape[1:]), a.dtype), args)
            exp = export.export(self.fn)(*specs)
            blob = exp.serialize()
        except Exception:  # a kernel JAX cannot export with a symbolic batch
            return self.fn
        _write(path, blob)
        _prune(path.parent)
        return jax.jit(exp.call)


#: exports of other shellgrip sources are deleted once this old (s): an edited or
#: upgraded checkout leaves its old files behind, about 0.1 MB per kernel
STALE_AFTER_S = 7 * 86400.0


def _prune(folder: Path) -> None:
    import time

    now, current = time.time(), source_hash()[:8]
    for p in folder.glob("*.jaxexport"):
        with contextlib.suppress(OSError, IndexError):
            if (p.name.rsplit("-", 2)[-2] != current
                    and now - p.stat().st_mtime > STALE_AFTER_S):
                p.unlink()


def _write(path: Path, blob: bytes) -> None:
    """Write ``blob`` whole to a temporary file, then rename it to ``path``: a concurrent
    reader (another sweep worker) sees the old file or the new one, never part of one.
    A folder that cannot be written is left alone."""
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            fh.write(blob)
        os.replace(tmp, path)
    except OSError:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


_SHARED: dict = {}


def shared_kernel(name: str, key: str, fn) -> BatchedKernel:
    """The process's one :class:`BatchedKernel` for (``name``, ``key``): a second model
    with the same material reuses the first one's loaded programs (``fn`` is then
    unused: the same key means the same program)."""
    kernel = _SHARED.get((name, key))
    if kernel is None:
        kernel = _SHARED[(name, key)] = BatchedKernel(fn, name, key)
    return kernel
