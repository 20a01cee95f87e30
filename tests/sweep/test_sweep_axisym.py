"""End to end with the real axisymmetric solver (coarse meridian mesh, stroke 0.7).

Reference: the default design's first n >= 2 bifurcation on the axisymmetric path is at
dVbar = -0.3688 with the solver's default mesh (40 shell elements) and -0.3700 with 20
(run by the sweep engineer, docs/sweep.md); the coarse 10-element mesh here must land
within 0.03 of it.  The thick shell with a thin film (hbar 0.09, tbar 0.01) has no
bifurcation within the stroke (film deformation).
"""

import json

import pytest

from shellgrip.sweep import SweepSettings, SweepStore, list_sweep, run_sweep
from shellgrip.sweep.regime_map import plot_regime_map

pytestmark = pytest.mark.slow  # two real solver runs (the heaviest test of tests/sweep)


def test_axisym_screen_sweep_end_to_end(tmp_path):
    # harmonics 2 and 3 only: the first bifurcation of these designs is n = 2 or none.  The
    # stroke must leave 5 hbar after the default design's bifurcation at 0.369 (screen-9's
    # rule 2: 0.7 - 5 x 0.052 = 0.44 > 0.369), or its screen is film deformation
    s = SweepSettings(solver="axisym", mesh=10, to=0.7, options={"harmonics": [2, 3]})
    defn = list_sweep([(0.052, 0.048), (0.09, 0.01)], s)
    rep = run_sweep(defn, tmp_path / "s.sqlite", workers=2)
    assert rep.computed == 2 and rep.failed == 0
    with SweepStore(tmp_path / "s.sqlite", readonly=True) as st:
        rows = {(r["hbar"], r["tbar"]): r for r in st.rows()}
        default = rows[(0.052, 0.048)]
        assert default["regime_name"] == "constructive"
        assert default["onset_method"] == "bifurcation n=2"
        assert default["onset_dVbar"] == pytest.approx(-0.369, abs=0.03)
        assert default["M_CF"] is None  # not computable on the axisymmetric path
        curve = st.read_curve(default)
        assert curve["dVbar"][-1] == pytest.approx(default["onset_dVbar"], abs=0.02)
        assert json.loads(default["details"])["screen"] is True
        thick = rows[(0.09, 0.01)]
        assert thick["regime_name"] == "film deformation" and thick["onset_method"] == "none"
        assert st.read_curve(thick)["dVbar"][-1] == pytest.approx(-0.7)
    m = plot_regime_map(tmp_path / "s.sqlite", tmp_path / "map.png")
    assert m["solvers"] == ["axisym"] and m["regime_counts"]["constructive"] == 1
