"""Live P-V plot of a running trial: a PNG re-rendered every few seconds plus a tiny HTML
page that reloads it, so it works headless, over SSH, and in a browser next to the rig.

Rendering uses matplotlib's object API on the Agg canvas (no pyplot state), so it is safe
outside the main thread and needs no display.  :meth:`LivePlot.render` can also be called
once at the end for the annotated final figure.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np

PHASE_COLORS = {"deflate": "tab:blue", "idle": "tab:gray", "inflate": "tab:orange"}
EVENT_MARKERS = {"contact": ("o", "tab:green"), "buckling": ("s", "tab:red"),
                 "release": ("^", "tab:purple"), "passage": ("x", "k")}


class LivePlot:
    """Collect samples and re-render ``png`` at most every ``interval_s`` wall seconds.

    Args:
        png: output PNG path; an HTML page with the same stem (``.html``) shows it.
        interval_s: minimum wall time between renders (0 disables periodic renders).
        title: figure title.
        reference: optional (dV (m^3), p (Pa)) arrays of a reference curve to overlay.
    """

    def __init__(self, png, interval_s: float = 2.0, title: str = "",
                 reference: tuple[np.ndarray, np.ndarray] | None = None, refresh_s: int = 2):
        self.png = Path(png)
        self.html = self.png.with_suffix(".html")
        self.interval_s = float(interval_s)
        self.title = title
        self.reference = reference
        self.dV: list[float] = []
        self.p: list[float] = []
        self.phase: list[str] = []
        self.events: list[dict] = []
        self.truth: list[dict] = []
        self._last = 0.0
        self._thread: threading.Thread | None = None
        self.n_renders = 0
        self.html.write_text(
            "<!doctype html><html><head><meta charset='utf-8'>"
            f"<meta http-equiv='refresh' content='{int(refresh_s)}'>"
            f"<title>shellgrip live: {title}</title></head><body style='font-family:sans-serif'>"
            f"<h3>{title}</h3><img src='{self.png.name}' style='max-width:100%'>"
            "<p>Reloads every few seconds while the trial runs.</p></body></html>\n")

    def add(self, dV: float, p: float, phase: str) -> None:
        self.dV.append(dV)
        self.p.append(p)
        self.phase.append(phase)

    def add_event(self, event: dict) -> None:
        self.events.append(event)

    def maybe_render(self) -> bool:
        """Start a background render if ``interval_s`` has passed and none is running (the
        trial loop never waits for matplotlib)."""
        if self.interval_s <= 0 or time.monotonic() - self._last < self.interval_s:
            return False
        if self._thread is not None and self._thread.is_alive():
            return False
        self._last = time.monotonic()
        snap = (list(self.dV), list(self.p), list(self.phase), list(self.events))
        self._thread = threading.Thread(target=self._render, args=(None, snap), daemon=True,
                                        name="live-plot")
        self._thread.start()
        return True

    def wait(self, timeout: float = 30.0) -> None:
        """Wait for a background render to finish."""
        if self._thread is not None:
            self._thread.join(timeout)

    def render(self, path=None) -> Path:
        """Render now (to ``path`` or the live PNG) and return the path."""
        self.wait()
        return self._render(path, (self.dV, self.p, self.phase, self.events))

    def _render(self, path, snap) -> Path:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        dV, p, phase, events = snap

        fig = Figure(figsize=(7.5, 4.8))
        FigureCanvasAgg(fig)
        ax = fig.add_subplot(1, 1, 1)
        if self.reference is not None:
            rv, rp = self.reference
            ax.plot(np.asarray(rv) * 1e6, rp, color="0.7", lw=2.5, label="reference", zorder=1)
        dv = np.asarray(dV) * 1e6
        p = np.asarray(p)
        ph = np.asarray(phase)
        for name, col in PHASE_COLORS.items():
            m = ph == name
            if m.any():
                ax.plot(dv[m], p[m], ".", ms=2, color=col, label=name, zorder=2)
        for ev, style in ((self.truth, "none"), (events, None)):
            for e in ev:
                mk, col = EVENT_MARKERS.get(e.get("kind", ""), ("*", "k"))
                ax.plot([e["dV_mL"]], [e["p_Pa"]], mk, ms=11, zorder=3,
                        mfc=col if style is None else "none", mec=col, mew=2,
                        label=f"{e['kind']} ({'truth' if style else 'detected'})")
        ax.set_xlabel("cavity volume change (mL, compressibility-corrected)")
        ax.set_ylabel("suction (Pa)")
        ax.set_title(self.title)
        ax.grid(alpha=0.3)
        handles, labels = ax.get_legend_handles_labels()
        uniq = dict(zip(labels, handles, strict=True))
        if uniq:
            ax.legend(uniq.values(), uniq.keys(), fontsize=7, loc="best")
        out = Path(path) if path is not None else self.png
        tmp = out.with_name(out.stem + ".tmp.png")
        fig.savefig(tmp, dpi=110, bbox_inches="tight")
        tmp.replace(out)  # atomic: a browser never sees half a PNG
        self.n_renders += 1
        return out
