"""A cheap, real case function for the sweep-infrastructure tests (not a gripper model).

``ring_case`` builds a bilinear P-V curve from the closed-form ring-analogy buckling
pressure (shellgrip.theory, SPEC section 2): linear up to P_c with a stiffness set by the
film thickness, then a softer branch; a thin shell with a thick film gets a pressure drop
instead.  The regime metrics then come from shellgrip.analysis.regimes.  Options (in
settings.options): ``log`` (file to which each computation appends its key), ``sleep`` (s),
``fail_tbar`` (raise for that tbar), ``stop_tbar`` (a deterministic solver stop,
CaseStopped, for that tbar), ``crash_tbar`` (kill the worker process for that tbar).
"""

import math
import os
import time

import numpy as np

from shellgrip import theory
from shellgrip.analysis.regimes import classify, detect_onset, drop_metric
from shellgrip.sweep.cases import CaseStopped


def ring_case(design, settings):
    opts = settings.options
    if "log" in opts:
        fd = os.open(opts["log"], os.O_WRONLY | os.O_APPEND | os.O_CREAT)
        os.write(fd, f"{design.hbar:.12g} {design.tbar:.12g} {os.getpid()}\n".encode())
        os.close(fd)
    if opts.get("sleep"):
        time.sleep(opts["sleep"])
    if opts.get("fail_tbar") is not None and math.isclose(design.tbar, opts["fail_tbar"]):
        raise RuntimeError(f"deliberate failure for tbar={design.tbar}")
    if opts.get("stop_tbar") is not None and math.isclose(design.tbar, opts["stop_tbar"]):
        raise CaseStopped(f"stopped at dVbar = -0.5 for tbar={design.tbar}",
                          {"partial": {"dVbar_end": -0.5}})
    if opts.get("crash_tbar") is not None and math.isclose(design.tbar, opts["crash_tbar"]):
        os._exit(3)
    E, nu = design.shell.E, design.shell.nu
    pc = float(theory.dome_ring_analogy_pressure(E, nu, design.hbar, design.theta))
    s = np.linspace(0, settings.to, 85)
    k = pc / 0.2 * (1 + design.tbar / design.hbar)
    s_c = pc / k
    p = np.where(s < s_c, k * s, pc + 0.2 * k * (s - s_c))
    if design.tbar > 2 * design.hbar:  # "snap": drop by 40 % after P_c
        p = np.where(s < s_c, k * s, 0.6 * pc + 0.2 * k * (s - s_c))
    m_dc, _ = drop_metric(-s, p, settings.dv_step)
    on = detect_onset(-s, p, settings.dv_step, settings.dc_threshold)
    m_cf = 0.2 if design.tbar > 0.5 * design.hbar else 0.05
    reg = classify(m_dc, m_cf, settings.dc_threshold, settings.cf_threshold)
    return {
        "metrics": {"regime": int(reg), "regime_name": reg.label, "M_DC": m_dc, "M_CF": m_cf,
                    "onset_dVbar": on.dVbar, "onset_P_Pa": on.P, "onset_method": on.method,
                    "certainty": 1.0, "uncertain": 0},
        "curve": {"dVbar": -s, "P_Pa": p, "P_norm": p / (E * design.hbar**3)},
        "details": {"P_c_ring_Pa": pc},
    }
