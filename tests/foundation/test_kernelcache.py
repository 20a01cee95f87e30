"""shellgrip.kernelcache: batched kernels exported once, loaded by later processes."""

import numpy as np
import pytest

from shellgrip.kernelcache import BatchedKernel, _serializer_available

pytestmark = pytest.mark.skipif(not _serializer_available(),
                                reason="jax.export serialization needs flatbuffers")


def _kernel():
    import jax
    import jax.numpy as jnp

    def energy(q, ref):
        return ref["k"] * jnp.sum(jnp.sin(q) ** 2) + ref["c"]

    return jax.jit(jax.vmap(jax.grad(energy)))


def _args(n, rng):
    return rng.standard_normal((n, 5)), {"k": rng.random(n), "c": rng.random(n)}


def test_a_kernel_is_exported_once_and_loaded_for_any_batch(tmp_path, monkeypatch):
    monkeypatch.setenv("SHELLGRIP_JAX_CACHE", str(tmp_path))
    rng = np.random.default_rng(0)
    fn = _kernel()
    first = BatchedKernel(fn, "toy", "k=1")
    q, ref = _args(7, rng)
    np.testing.assert_allclose(np.asarray(first(q, ref)), np.asarray(fn(q, ref)), rtol=1e-14)
    files = list((tmp_path / "exported").glob("toy-*.jaxexport"))
    assert len(files) == 1

    def never(*args):  # a later process: the program comes from the file, not a trace
        raise AssertionError("traced again")

    later = BatchedKernel(never, "toy", "k=1")
    for n in (7, 3, 64):
        q, ref = _args(n, rng)
        np.testing.assert_allclose(np.asarray(later(q, ref)), np.asarray(fn(q, ref)),
                                   rtol=1e-14)
    assert list((tmp_path / "exported").glob("toy-*.jaxexport")) == files
    # another key or another argument structure is another program
    BatchedKernel(fn, "toy", "k=2")(*_args(2, rng))
    BatchedKernel(fn, "toy", "k=1")(rng.standard_normal((2, 6)), _args(2, rng)[1])
    assert len(list((tmp_path / "exported").glob("toy-*.jaxexport"))) == 3


def test_a_damaged_file_is_traced_and_written_again(tmp_path, monkeypatch):
    monkeypatch.setenv("SHELLGRIP_JAX_CACHE", str(tmp_path))
    rng = np.random.default_rng(1)
    fn = _kernel()
    q, ref = _args(4, rng)
    BatchedKernel(fn, "toy", "k=1")(q, ref)
    (path,) = (tmp_path / "exported").glob("toy-*.jaxexport")
    path.write_bytes(b"not an export")
    np.testing.assert_allclose(np.asarray(BatchedKernel(fn, "toy", "k=1")(q, ref)),
                               np.asarray(fn(q, ref)), rtol=1e-14)
    assert path.stat().st_size > 100 and not list(path.parent.glob("*.tmp"))


def test_with_the_cache_off_the_jitted_function_runs_and_nothing_is_written(tmp_path,
                                                                            monkeypatch):
    monkeypatch.setenv("SHELLGRIP_JAX_CACHE", "off")
    monkeypatch.setenv("HOME", str(tmp_path))
    fn = _kernel()
    kernel = BatchedKernel(fn, "toy", "k=1")
    q, ref = _args(3, np.random.default_rng(2))
    np.testing.assert_array_equal(np.asarray(kernel(q, ref)), np.asarray(fn(q, ref)))
    assert kernel._calls and all(c is fn for c in kernel._calls.values())
    assert not list(tmp_path.rglob("*.jaxexport"))


def test_old_exports_of_other_sources_are_pruned(tmp_path, monkeypatch):
    import os
    import time

    from shellgrip.kernelcache import STALE_AFTER_S, source_hash

    monkeypatch.setenv("SHELLGRIP_JAX_CACHE", str(tmp_path))
    folder = tmp_path / "exported"
    folder.mkdir()
    old = time.time() - 2 * STALE_AFTER_S
    stale = folder / "toy-00000000-abc.jaxexport"       # another source, old: deleted
    recent = folder / "toy-11111111-abc.jaxexport"      # another source, recent: kept
    ours = folder / f"toy-{source_hash()[:8]}-old.jaxexport"  # this source, old: kept
    for p in (stale, recent, ours):
        p.write_bytes(b"x")
    for p in (stale, ours):
        os.utime(p, (old, old))
    BatchedKernel(_kernel(), "toy", "k=1")(*_args(2, np.random.default_rng(3)))
    assert not stale.exists() and recent.exists() and ours.exists()


def test_arguments_without_one_leading_batch_run_the_jitted_function(tmp_path, monkeypatch):
    import jax

    monkeypatch.setenv("SHELLGRIP_JAX_CACHE", str(tmp_path))
    fn = jax.jit(lambda x, s: x * s)
    kernel = BatchedKernel(fn, "toy", "scalar")
    x = np.arange(3.0)
    np.testing.assert_array_equal(np.asarray(kernel(x, np.float64(2.0))), 2 * x)
    np.testing.assert_array_equal(np.asarray(kernel(x, 3.0)), 3 * x)  # a Python float
    assert all(c is fn for c in kernel._calls.values())
    assert not list(tmp_path.rglob("*.jaxexport"))
