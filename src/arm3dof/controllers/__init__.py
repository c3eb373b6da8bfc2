"""Controllers as plug-ins: the interface (:mod:`.base`) and what a law declares — gains
(:mod:`.schema`), options (:mod:`.options`), theory hooks (:mod:`.theory`) — the registry
(:mod:`.registry`: names, ``FILE.py:Class``, entry points), gain resolution
(:mod:`.gains`), and the laws, one file each: the thesis's PID (4.22), SMC (4.20) and
STSMC (4.13); computed torque (CTC), adaptive-gain super-twisting (ASTA) and implicit
super-twisting (ISTSMC) beyond it; and zero torque for the open-loop scenario."""

from .asta import ASTA
from .base import OPTIONS, Controller, Design, switch
from .ctc import CTC
from .istsmc import ISTSMC
from .openloop import OpenLoop
from .options import ControllerOptions
from .pid import PID
from .registry import CONTROLLERS, available_controllers, get_controller, register
from .schema import Gain, GainSchema
from .smc import SMC
from .stsmc import STSMC
from .theory import Theory

# Listing order (``arm3dof controllers``, ``--controllers all``) is registration order: the
# thesis's three laws first, then those beyond it (the imports above register asta, which
# imports stsmc, before pid).
for _name in ("pid", "smc", "stsmc", "ctc", "asta", "istsmc"):
    CONTROLLERS[_name] = CONTROLLERS.pop(_name)
del _name

#: The controller ``arm3dof run`` uses when none is named: the thesis's proposal.
DEFAULT_CONTROLLER = STSMC.name

__all__ = [
    "ASTA",
    "CONTROLLERS",
    "CTC",
    "DEFAULT_CONTROLLER",
    "ISTSMC",
    "OPTIONS",
    "PID",
    "SMC",
    "STSMC",
    "Controller",
    "ControllerOptions",
    "Design",
    "Gain",
    "GainSchema",
    "OpenLoop",
    "Theory",
    "available_controllers",
    "get_controller",
    "register",
    "switch",
]
