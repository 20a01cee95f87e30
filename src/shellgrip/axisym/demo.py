"""Demo step of the axisymmetric solver: the free-dome curves of SPEC section 2."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def demo_step(out: Path) -> dict:
    """Free-dome study on a small grid (3 hbar x 4 theta) and the default dome's harmonics.

    Writes ``axisym_dome_study.png`` (P_c/(E hbar^3) vs hbar and vs theta/sqrt(hbar),
    numerical beside the ring analogy, Zoelly at 180 deg) and ``axisym_dome_study.csv``.
    """
    from shellgrip.analysis.buckle import buckle
    from shellgrip.axisym.study import dome_study, plot_dome_study
    from shellgrip.design import Dome

    out = Path(out)
    csv_path = out / "axisym_dome_study.csv"
    if csv_path.exists():
        csv_path.unlink()  # a demo starts fresh
    # harmonics 0..8 keep the step short; n = 2 decides the domes and every n within 1 %
    # of the minimum decides the complete sphere (tests/axisym/test_closed_form.py)
    rows = dome_study(np.array([0.005, 0.03, 0.1]), np.radians([45.0, 90.0, 135.0, 180.0]),
                      harmonics=range(0, 9), csv_path=csv_path)
    png = out / "axisym_dome_study.png"
    plot_dome_study(rows, png)
    d = Dome()  # the default shell: hbar = 0.052, hemisphere
    res = buckle(d, harmonics=range(0, 13), modes=1)
    return {"default_dome_hbar": d.hbar, "default_dome_lowest_n": res.lowest["n"],
            "default_dome_P_c_Pa": res.P_c_Pa, "default_dome_P_norm": res.P_norm,
            "ring_analogy_P_norm": res.ring_analogy_P_c_Pa / (d.E * d.hbar**3),
            "shell_over_ring_analogy": res.P_c_Pa / res.ring_analogy_P_c_Pa,
            "designs": len(rows), "theta_deg": sorted({round(r["theta_deg"]) for r in rows}),
            "files": [str(png), str(csv_path)]}
