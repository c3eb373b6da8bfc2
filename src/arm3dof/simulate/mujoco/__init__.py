"""The plant on MuJoCo: a second physics engine for the closed loop.

Importing this package needs the optional ``mujoco`` extra (``pip install
"arm3dof[mujoco]"``); without it the import raises a one-line
:class:`~arm3dof.exceptions.ConfigError` saying so. :func:`simulate_mujoco` is
:func:`arm3dof.simulate.simulate` with the plant integrated by MuJoCo's RK4, and
:class:`MujocoOptions` what MuJoCo adds to the rigid-body plant (armature, damping, dry
friction, joint limits, motor lag).
"""

from ...model.mujoco_options import MUJOCO_KEYS, MujocoOptions, parse_mujoco_keys
from ._require import mujoco  # noqa: F401  (raises the one-line error without MuJoCo)
from .loop import simulate_mujoco
from .model import build_model

__all__ = ["MUJOCO_KEYS", "MujocoOptions", "build_model", "parse_mujoco_keys",
           "simulate_mujoco"]
