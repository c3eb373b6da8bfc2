"""Physics engines other than the package's own Pinocchio plant.

Each engine is a subpackage that needs an optional extra; importing one without its
extra raises :class:`~arm3dof.exceptions.ConfigError` saying which extra to install.

* :mod:`arm3dof.engines.mujoco`: the plant as a MuJoCo model (``pip install
  "arm3dof[mujoco]"``), with rotor armature, joint damping, dry friction, joint limits as
  constraints and a first-order motor lag.
"""
