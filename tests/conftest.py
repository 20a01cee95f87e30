import os

import pytest

os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session", autouse=True)
def _jax_x64():
    from shellgrip.jaxconfig import ensure_x64

    ensure_x64()
