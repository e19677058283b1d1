"""The contact-law parts, one module each; importing a module registers its part.

A new part is one module here and one line below (see warpdem.contact.part for what it declares).
"""

from . import hertz  # noqa: F401
from . import linear  # noqa: F401
from . import tangential_history  # noqa: F401
from . import rolling_constant_torque  # noqa: F401
from . import rolling_constant_torque_liggghts  # noqa: F401
from . import rolling_epsd  # noqa: F401
from . import cohesion_sjkr  # noqa: F401
from . import liquid_bridge  # noqa: F401
from . import rolling_epsd2  # noqa: F401
from . import normal_hysteretic  # noqa: F401
