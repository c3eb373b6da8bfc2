"""The controllers of the thesis: PID (4.22), SMC (4.20), STSMC (4.13)."""

from .base import CONTROLLERS, Controller, get_controller, switch
from .openloop import OpenLoop
from .pid import PID
from .smc import SMC
from .stsmc import STSMC

__all__ = [
    "CONTROLLERS",
    "PID",
    "SMC",
    "STSMC",
    "Controller",
    "OpenLoop",
    "get_controller",
    "switch",
]
