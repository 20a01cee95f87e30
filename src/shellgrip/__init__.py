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

from shellgrip.design import Dome, GripperDesign
from shellgrip.materials import ECOFLEX_00_30, ELITE_DOUBLE_32

__all__ = ["Dome", "GripperDesign", "ELITE_DOUBLE_32", "ECOFLEX_00_30", "__version__"]
__version__ = "0.1.0"
