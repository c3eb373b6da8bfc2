"""What the MuJoCo plant adds to the ideal rigid-body plant: :class:`MujocoOptions`.

These are the ``[plant]`` keys that only the MuJoCo engine takes (:data:`MUJOCO_KEYS`)::

    [plant]
    engine = "mujoco"
    armature = 0.05          # reflected rotor inertia [kg·m²] added to M's diagonal
    damping = 0.1            # joint viscous damping [N·m·s/rad]
    frictionloss = 0.2       # MuJoCo's dry friction [N·m] (a constraint, not sgn(θ̇))
    limits = true            # the URDF's joint limits as constraints
    motor_lag = 0.005        # first-order motor lag [s]: τa dτ/dt = u − τ
    coulomb = "stage"        # the scenario's Coulomb friction at every RK4 stage

Each of the first three is a number (every joint) or one number per joint, >= 0. This
module does not import MuJoCo: a scenario can be validated without it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ..exceptions import ConfigError

__all__ = ["COULOMB", "MUJOCO_KEYS", "MujocoOptions", "parse_mujoco_keys"]

#: The ``[plant]`` keys only the MuJoCo engine takes.
MUJOCO_KEYS = ("armature", "damping", "frictionloss", "limits", "motor_lag", "coulomb")
#: When the package's Coulomb friction is evaluated on the MuJoCo plant.
COULOMB = ("substep", "stage")

_UNITS = {"armature": "kg·m²", "damping": "N·m·s/rad", "frictionloss": "N·m"}


def _per_joint(value: Any, what: str) -> float | tuple[float, ...]:
    """A coefficient >= 0: a number, or a sequence of numbers (one per joint)."""
    unit = _UNITS[what]
    if isinstance(value, bool) or value is None:
        raise ConfigError(f"{what} must be a number >= 0 {unit} or one per joint, got "
                          f"{value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{what} must be a number >= 0 {unit} or one per joint, got "
                          f"{value!r}") from None
    if arr.ndim > 1 or arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ConfigError(f"{what} must be a finite number >= 0 {unit} or one per joint, "
                          f"got {value!r}")
    if arr.ndim == 0:
        return float(arr)
    return tuple(float(x) for x in arr)


@dataclass(frozen=True)
class MujocoOptions:
    """The MuJoCo plant's effects beyond the rigid-body model (all off by default).

    Attributes:
        armature: reflected rotor inertia [kg·m²] added to ``M(q)``'s diagonal (MuJoCo's
            ``dof_armature``, on top of the model's own), a number or one per joint.
        damping: joint viscous damping [N·m·s/rad] (``dof_damping``, evaluated by MuJoCo at
            every RK4 stage), a number or one per joint.
        frictionloss: dry friction [N·m] (``dof_frictionloss``): MuJoCo's soft friction
            constraint, which holds a joint at rest up to this torque instead of a
            ``sgn(θ̇)`` term; a number or one per joint.
        limits: the model's joint position limits as MuJoCo limit constraints (joints whose
            limits are infinite stay free).
        motor_lag: a first-order motor lag ``τa dτ/dt = u − τ`` [s], >= 0 (0: none),
            through MuJoCo's actuator dynamics (``dyntype = filter``, integrated by RK4
            with the state), the torque starting at the first command.
        coulomb: when the scenario's Coulomb friction ``Fs sgn(θ̇)`` is evaluated:
            ``"substep"`` (at each substep's start, held over its RK4 stages, through
            ``qfrc_applied``) or ``"stage"`` (at every RK4 stage, as the Pinocchio plant,
            through MuJoCo's passive-force callback; such runs are serialised in a process).

    Raises:
        ConfigError: a value outside the ranges above.
    """

    armature: float | tuple[float, ...] = 0.0
    damping: float | tuple[float, ...] = 0.0
    frictionloss: float | tuple[float, ...] = 0.0
    limits: bool = False
    motor_lag: float = 0.0
    coulomb: Literal["substep", "stage"] = "substep"

    def __post_init__(self) -> None:
        for name in ("armature", "damping", "frictionloss"):
            object.__setattr__(self, name, _per_joint(getattr(self, name), name))
        if not isinstance(self.limits, bool | np.bool_):
            raise ConfigError(f"limits must be true or false, got {self.limits!r}")
        object.__setattr__(self, "limits", bool(self.limits))
        lag = self.motor_lag
        if (isinstance(lag, bool) or not isinstance(lag, int | float | np.integer | np.floating)
                or not math.isfinite(float(lag)) or float(lag) < 0):
            raise ConfigError(f"motor_lag must be a finite number >= 0 s, got {lag!r}")
        object.__setattr__(self, "motor_lag", float(lag))
        if self.coulomb not in COULOMB:
            raise ConfigError(f"coulomb must be one of {', '.join(COULOMB)}, got "
                              f"{self.coulomb!r}")

    def vector(self, name: str, n: int) -> np.ndarray:
        """``armature``, ``damping`` or ``frictionloss`` as (n,) per-joint values.

        Raises:
            ConfigError: a per-joint value with another number of joints than ``n``.
        """
        arr = np.asarray(getattr(self, name), dtype=float)
        if arr.ndim == 1 and arr.size != n:
            raise ConfigError(f"{name} has {arr.size} values; the arm has {n} joints (give "
                              f"one number or {n})")
        return np.broadcast_to(arr, (n,)).astype(float)

    @property
    def is_ideal(self) -> bool:
        """True if nothing is added to the rigid-body plant."""
        return (not self.limits and self.motor_lag == 0
                and all(not np.any(np.asarray(getattr(self, k)))
                        for k in ("armature", "damping", "frictionloss")))

    def as_dict(self) -> dict[str, Any]:
        """The options as ``[plant]`` keys (JSON/TOML-friendly)."""
        out: dict[str, Any] = {}
        for k in ("armature", "damping", "frictionloss"):
            v = getattr(self, k)
            out[k] = list(v) if isinstance(v, tuple) else v
        out["limits"] = self.limits
        out["motor_lag"] = self.motor_lag
        out["coulomb"] = self.coulomb
        return out


def parse_mujoco_keys(table: Mapping[str, Any] | None, engine: str = "mujoco") -> MujocoOptions:
    """The :class:`MujocoOptions` among a ``[plant]`` table's keys (others are ignored).

    Args:
        table: the ``[plant]`` table (None: nothing).
        engine: the table's engine; a MuJoCo key with another engine is refused.

    Raises:
        ConfigError: a MuJoCo key with another engine (one line naming the keys and the
            engine that takes them), or a value out of range.
    """
    if table is None:
        return MujocoOptions()
    given = {k: table[k] for k in MUJOCO_KEYS if k in table}
    if given and engine != "mujoco":
        raise ConfigError(f"[plant] {', '.join(sorted(given))}: only the MuJoCo plant takes "
                          f'{"this key" if len(given) == 1 else "these keys"} (engine = '
                          f'"mujoco", pip install "arm3dof[mujoco]"); the {engine} plant '
                          "does not")
    return MujocoOptions(**given)
