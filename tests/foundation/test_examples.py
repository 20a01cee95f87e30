"""Examples are tested code (STYLE.md principle 10)."""

import importlib.util
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_closed_form_design_example():
    out = load("closed_form_design").main()
    assert out["P_c_Pa"] == pytest.approx(52.707, rel=1e-4)  # 0.33324 E hbar^3, VERIFICATION #3
    assert out["n_layers"] == 4
