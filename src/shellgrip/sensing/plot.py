"""Annotated detection figure: P-V curves with key points starred, metric panels.

Panels: (a) trial and reference P-V curves, key points starred; (b) pressure against
time with the phases shaded and every event marked; (c) D_contact and D_release against
time with their thresholds; (d) the idle excursion P - baseline with +- the passage
threshold and the passages marked.
"""

from __future__ import annotations

import numpy as np

from shellgrip.sensing.detectors import Detection
from shellgrip.sensing.trial import ML, Trial

_COLORS = {"contact": "tab:red", "buckling": "tab:purple", "release": "tab:green",
           "passage": "tab:orange"}


def plot_detection(trial: Trial, reference: Trial | None, detection: Detection, path,
                   title: str | None = None) -> None:
    """Write the annotated figure to ``path`` (PNG)."""
    from shellgrip.plots import new_figure, save

    fig, axs = new_figure(2, 2, figsize=(13, 8.5))
    (a_pv, a_t), (a_m, a_e) = axs
    if reference is not None:
        a_pv.plot(reference.dV / ML, reference.p, color="0.6", lw=0.8, label="reference")
    a_pv.plot(trial.dV / ML, trial.p, color="tab:blue", lw=0.8, label="trial")
    for ev in (detection.contact, detection.buckling, detection.release):
        if ev is not None:
            a_pv.plot(ev.dV_m3 / ML, ev.p_Pa, "*", ms=15, color=_COLORS[ev.type],
                      mec="k", label=f"{ev.type} (t = {ev.t_s:.2f} s)")
    a_pv.set_xlabel("cavity volume change dV (mL)")
    a_pv.set_ylabel("suction P (Pa)")
    a_pv.set_title("P-V: trial and reference, key points starred")
    a_pv.legend(fontsize=8)

    a_t.plot(trial.t, trial.p, color="tab:blue", lw=0.7)
    shade = {"deflate": "tab:blue", "inflate": "tab:green", "idle": "0.8"}
    for ph, a, b in trial.segments():
        a_t.axvspan(trial.t[a], trial.t[b - 1], color=shade[ph], alpha=0.08)
    for ev in detection.events:
        a_t.plot(ev.t_s, ev.p_Pa, "*", ms=11, color=_COLORS[ev.type], mec="k")
    a_t.set_xlabel("time (s)")
    a_t.set_ylabel("suction P (Pa)")
    a_t.set_title("pressure; phases shaded (deflate / idle / inflate)")

    tr = detection.traces
    s = detection.settings
    a_m.plot(trial.t, tr["contact"], color=_COLORS["contact"], lw=0.8, label="D_contact")
    a_m.axhline(s.contact_threshold, color=_COLORS["contact"], ls="--", lw=0.8,
                label=f"contact threshold {s.contact_threshold:g}")
    if "release" in tr:
        a_m.plot(trial.t, tr["release"], color=_COLORS["release"], lw=0.8, label="D_release")
        a_m.axhline(s.release_threshold, color=_COLORS["release"], ls=":", lw=0.8,
                    label=f"release threshold {s.release_threshold:g}")
    for ev, key in ((detection.contact, "contact"), (detection.release, "release")):
        if ev is not None and key in tr:
            a_m.plot(ev.t_s, tr[key][ev.index], "*", ms=13, color=_COLORS[key], mec="k")
    if detection.buckling is not None:
        a_m.axvline(detection.buckling.t_s, color=_COLORS["buckling"], lw=0.8,
                    label="buckling")
    finite = np.concatenate([v[np.isfinite(v)] for k, v in tr.items()
                             if k in ("contact", "release")] or [np.zeros(1)])
    if finite.size:
        lo, hi = np.percentile(finite, [0.5, 99.5])
        pad = 0.1 * (hi - lo + 1e-3)
        a_m.set_ylim(min(lo, -0.02) - pad, max(hi, 2 * s.contact_threshold) + pad)
    a_m.set_xlabel("time (s)")
    a_m.set_ylabel("metric (1)")
    a_m.set_title("contact / release metrics (30-point centred mean)")
    a_m.legend(fontsize=8)

    e = tr["excursion"]
    a_e.plot(trial.t, e, color="0.3", lw=0.6, label="P - baseline (idle)")
    thr = detection.passage_threshold_Pa
    a_e.axhline(thr, color=_COLORS["passage"], ls="--", lw=0.8, label=f"+-{thr:.1f} Pa")
    a_e.axhline(-thr, color=_COLORS["passage"], ls="--", lw=0.8)
    for ev in detection.passages:
        a_e.plot(ev.t_s, ev.amplitude_Pa, "*", ms=13, color=_COLORS["passage"], mec="k")
        a_e.annotate(ev.kind, (ev.t_s, ev.amplitude_Pa), fontsize=8,
                     xytext=(4, 4), textcoords="offset points")
    idle = np.isfinite(e)
    if idle.any():
        ti = trial.t[idle]
        a_e.set_xlim(ti.min() - 0.5, ti.max() + 0.5)
    a_e.set_xlabel("time (s)")
    a_e.set_ylabel("excursion (Pa)")
    a_e.set_title("passages: idle spikes")
    a_e.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    save(fig, path)
