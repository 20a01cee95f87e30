"""shellgrip: buckling-based soft grippers -- design, simulate, make, run, sense, evaluate.

Layers (arrows point down, never up)::

    design, materials, theory, coating, units      closed-form foundation
    mesh -> shell / axisym -> solvers -> analysis  mechanics
    sweep                                           design-space studies
    sensing                                         P-V stream key points
    rig                                             devices, simulators, digital twin
    payload, plots, cli                             evaluation and user interface

All quantities are SI inside the package; the CLI and file readers convert at the edge.
Importing shellgrip changes no global configuration; the mechanics entry points call
:func:`shellgrip.jaxconfig.ensure_x64` once.
"""

__all__ = ["Dome", "GripperDesign", "ELITE_DOUBLE_32", "ECOFLEX_00_30", "__version__"]
__version__ = "0.1.0"

_LAZY = {"Dome": "shellgrip.design", "GripperDesign": "shellgrip.design",
         "ELITE_DOUBLE_32": "shellgrip.materials", "ECOFLEX_00_30": "shellgrip.materials"}


def __getattr__(name):
    # lazy, so that `import shellgrip.sensing` (or the rig) does not pull in JAX
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'shellgrip' has no attribute {name!r}")
