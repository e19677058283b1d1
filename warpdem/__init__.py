"""warpdem: discrete element simulation of soil-tool interaction on NVIDIA Warp.

Public API (everything else is internal)::

    from warpdem import Material, ModelBuilder, ContactLaw, Simulation
"""

from .contact_law import ContactLaw
from .guards import SimulationError, TimeStepError
from .materials import Material
from .model import Model, ModelBuilder, ModelError
from .simulation import Interaction, Simulation
from .state import State

__all__ = [
    "ContactLaw",
    "Interaction",
    "Material",
    "Model",
    "ModelBuilder",
    "ModelError",
    "Simulation",
    "SimulationError",
    "State",
    "TimeStepError",
]
__version__ = "0.1.0"
