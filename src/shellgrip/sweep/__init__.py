"""Design-space sweeps (SPEC section 5): definitions, executors, the SQLite store, the map.

* :mod:`shellgrip.sweep.definition` -- grids / lists of designs, settings, stable case keys;
* :mod:`shellgrip.sweep.cases` -- the case function (axisymmetric screen, 3D, custom);
* :mod:`shellgrip.sweep.executors` -- :func:`run_sweep` on local processes or Dask;
* :mod:`shellgrip.sweep.store` -- :class:`SweepStore`, one SQLite row per case;
* :mod:`shellgrip.sweep.regime_map` -- the regime map figure.
"""

from shellgrip.sweep.definition import (
    Case,
    SweepDefinition,
    SweepSettings,
    grid_sweep,
    list_sweep,
)
from shellgrip.sweep.executors import SweepReport, run_sweep
from shellgrip.sweep.store import SweepStore

__all__ = ["Case", "SweepDefinition", "SweepSettings", "grid_sweep", "list_sweep",
           "SweepReport", "run_sweep", "SweepStore"]
