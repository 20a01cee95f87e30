"""Figures (matplotlib, imported lazily with the headless Agg backend)."""

from __future__ import annotations


def new_figure(nrows: int = 1, ncols: int = 1, figsize=(6.4, 4.4)):
    """A figure on the Agg backend (works without a display)."""
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg"):
        try:
            matplotlib.use("Agg")
        except Exception:  # pragma: no cover - a GUI backend already in use
            pass
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(nrows, ncols, figsize=figsize)
    return fig, ax


def save(fig, path) -> None:
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
