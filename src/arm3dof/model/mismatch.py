"""Model mismatch: a plant that differs from the model the controller was designed on.

The thesis's controllers use the same model as the plant. To test its robustness claim the
controller keeps the *nominal* model while the plant changes (:class:`PlantChange`):

* a payload at the tool: a point mass [kg] (optionally with a rotational inertia
  [kg·m²]) added to the body of the tool frame's parent joint, at the tool frame;
* every link's mass (and rotational inertia) multiplied by ``mass_scale`` (the centre of
  mass stays where it is); the payload is not scaled;
* the joint friction coefficients multiplied by ``friction_scale``.

:func:`plant_model` returns the changed Pinocchio model (a copy), :func:`plant_friction`
the changed friction, and :func:`parse_plant_table` reads a scenario's ``[plant]`` table::

    [plant]
    payload = 1.5                 # [kg] at the tool frame
    payload_inertia = [0.01, 0.01, 0.01]   # [kg·m²]: scalar, 3 principal moments or 3×3
    mass_scale = 1.1              # all link masses × 1.1
    friction_scale = 2.0          # Fv and Fs × 2
    engine = "mujoco"             # the plant on MuJoCo (default "pinocchio")
    armature = 0.05               # MuJoCo-only keys: docs/mujoco.md

The engine (``"pinocchio"``, the default, or ``"mujoco"``: :mod:`arm3dof.simulate.mujoco`)
and the MuJoCo-only keys (:data:`~arm3dof.model.mujoco_options.MUJOCO_KEYS`: armature,
damping, frictionloss, limits, motor_lag, coulomb) travel with the change; the Pinocchio
engine refuses those keys.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigError
from ..robots import Robot
from .mujoco_options import MUJOCO_KEYS, MujocoOptions, parse_mujoco_keys
from .perturbations import Friction

__all__ = [
    "ENGINES",
    "LIMITS",
    "PLANT_KEYS",
    "PlantChange",
    "parse_plant_table",
    "plant_friction",
    "plant_model",
]

#: Keys of a scenario's ``[plant]`` table.
PLANT_KEYS = ("payload", "payload_inertia", "mass_scale", "friction_scale", "engine",
              *MUJOCO_KEYS)
#: The plant's physics engines: the package's own Pinocchio plant, or MuJoCo.
ENGINES = ("pinocchio", "mujoco")
#: The closed ranges a plant change accepts: payload [kg], mass and friction scales.
LIMITS = {"payload": (0.0, 1e6), "mass_scale": (1e-6, 1e6), "friction_scale": (0.0, 1e6)}


def _finite(x: Any, what: str) -> float:
    if isinstance(x, bool) or not isinstance(x, int | float | np.integer | np.floating):
        raise ConfigError(f"{what} must be a number, got {x!r}")
    x = float(x)
    if not math.isfinite(x):
        raise ConfigError(f"{what} must be finite, got {x}")
    return x


def _inertia_matrix(value: Any) -> np.ndarray:
    """A payload inertia as a 3×3 matrix [kg·m²]: scalar, 3 principal moments, or 3×3."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(
            f"payload_inertia must be a number, 3 principal moments or a 3×3 matrix [kg·m²], "
            f"got {value!r}"
        ) from None
    if a.ndim == 0:
        m = np.eye(3) * float(a)
    elif a.shape == (3,):
        m = np.diag(a)
    elif a.shape == (3, 3):
        m = a.copy()
    else:
        raise ConfigError(
            f"payload_inertia must be a number, 3 principal moments or a 3×3 matrix [kg·m²], "
            f"got shape {a.shape}"
        )
    if not np.all(np.isfinite(m)):
        raise ConfigError(f"payload_inertia must be finite, got {m.tolist()}")
    if not np.allclose(m, m.T, rtol=0, atol=1e-12 * max(1.0, float(np.abs(m).max()))):
        raise ConfigError(f"payload_inertia must be symmetric, got {m.tolist()}")
    m = 0.5 * (m + m.T)
    moments = np.linalg.eigvalsh(m)
    tol = 1e-12 * max(1.0, float(np.abs(moments).max()))
    if moments.min() < -tol:
        raise ConfigError(
            f"payload_inertia must be positive semi-definite; its principal moments are "
            f"{[float(x) for x in moments]} kg·m²"
        )
    i1, i2, i3 = (float(x) for x in np.sort(moments))
    if i1 + i2 < i3 - tol:
        raise ConfigError(
            f"payload_inertia is not a physical body: its principal moments {[i1, i2, i3]} "
            "kg·m² break the triangle inequality I1 + I2 >= I3"
        )
    return m


@dataclass(frozen=True)
class PlantChange:
    """How the plant differs from the nominal model (the controller's).

    Attributes:
        payload: point mass at the tool frame [kg], >= 0.
        payload_inertia: the payload's rotational inertia about its centre [kg·m²]: None
            (a point mass), a scalar (isotropic), 3 principal moments (about the tool
            frame's axes) or a 3×3 matrix. Needs ``payload > 0``.
        mass_scale: factor on every link's mass and rotational inertia, > 0 (centre of
            mass unchanged; the payload is not scaled).
        friction_scale: factor on the viscous and Coulomb friction coefficients, >= 0.
        engine: the plant's physics engine, ``"pinocchio"`` (the package's RK4 over
            Pinocchio's ABA) or ``"mujoco"`` (:func:`arm3dof.simulate.mujoco.simulate_mujoco`).
        armature, damping, frictionloss, limits, motor_lag, coulomb: what the MuJoCo plant
            adds (:class:`~arm3dof.model.mujoco_options.MujocoOptions`; None: not given,
            MuJoCo's default); refused with the Pinocchio engine.

    Raises:
        ConfigError: a value outside the ranges above (the message names it).
    """

    payload: float = 0.0
    payload_inertia: float | tuple[float, ...] | tuple[tuple[float, ...], ...] | None = None
    mass_scale: float = 1.0
    friction_scale: float = 1.0
    engine: str = "pinocchio"
    armature: float | tuple[float, ...] | None = None
    damping: float | tuple[float, ...] | None = None
    frictionloss: float | tuple[float, ...] | None = None
    limits: bool | None = None
    motor_lag: float | None = None
    coulomb: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.engine, str) or self.engine not in ENGINES:
            raise ConfigError(f"engine must be one of {', '.join(ENGINES)}, got "
                              f"{self.engine!r}")
        if self.engine == "mujoco" and importlib.util.find_spec("mujoco") is None:
            raise ConfigError('engine = "mujoco" needs MuJoCo: pip install "arm3dof[mujoco]"')
        given = self._mujoco_given()
        if given:  # none given (a sweep's draws): nothing to refuse or normalise
            opts = parse_mujoco_keys(given, self.engine)  # refuses them on the Pinocchio plant
            for k in given:  # normalised (per-joint values as tuples), still hashable
                object.__setattr__(self, k, getattr(opts, k))
        payload = _finite(self.payload, "payload [kg]")
        scale = _finite(self.mass_scale, "mass_scale")
        fscale = _finite(self.friction_scale, "friction_scale")
        for key, x, unit in (("payload", payload, " kg"), ("mass_scale", scale, ""),
                             ("friction_scale", fscale, "")):
            lo, hi = LIMITS[key]
            if not lo <= x <= hi:
                raise ConfigError(f"{key} must be in [{lo:g}, {hi:g}]{unit}, got {x}")
        object.__setattr__(self, "payload", payload)
        object.__setattr__(self, "mass_scale", scale)
        object.__setattr__(self, "friction_scale", fscale)
        if self.payload_inertia is not None:
            m = _inertia_matrix(self.payload_inertia)
            if payload == 0 and np.any(m != 0):
                raise ConfigError("payload_inertia needs a payload mass > 0 kg")
            # store hashable plain tuples
            value: Any = self.payload_inertia
            if isinstance(value, np.ndarray) or isinstance(value, list | tuple):
                arr = np.asarray(value, dtype=float)
                value = (tuple(float(x) for x in arr) if arr.ndim == 1
                         else tuple(tuple(float(x) for x in row) for row in arr))
            else:
                value = float(value)
            object.__setattr__(self, "payload_inertia", value)

    def _mujoco_given(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in MUJOCO_KEYS if getattr(self, k) is not None}

    @property
    def mujoco(self) -> MujocoOptions | None:
        """What the MuJoCo plant adds (its options), or None on the Pinocchio plant."""
        if self.engine != "mujoco":
            return None
        return MujocoOptions(**self._mujoco_given())

    def engine_words(self) -> str:
        """The engine and its options in words ("" on the Pinocchio plant), e.g.
        ``MuJoCo (armature 0.05 kg·m², motor lag 5 ms)``."""
        if self.engine != "mujoco":
            return ""
        units = {"armature": "kg·m²", "damping": "N·m·s/rad", "frictionloss": "N·m"}
        words = []
        for k, v in self._mujoco_given().items():
            if k in units:
                text = (f"{v:g}" if isinstance(v, float)
                        else "[" + ", ".join(f"{x:g}" for x in v) + "]")
                words.append(f"{k} {text} {units[k]}")
            elif k == "limits":
                words.append("joint limits" if v else "no joint limits")
            elif k == "motor_lag":
                words.append(f"motor lag {v * 1e3:g} ms")
            else:
                words.append(f"Coulomb friction per {v}")
        return "MuJoCo" + (f" ({', '.join(words)})" if words else "")

    def with_engine_of(self, other: PlantChange) -> PlantChange:
        """This change on ``other``'s engine, with ``other``'s MuJoCo keys."""
        return replace(self, engine=other.engine,
                       **{k: getattr(other, k) for k in MUJOCO_KEYS})

    @property
    def is_nominal(self) -> bool:
        """True if the plant is the nominal model (nothing changed, the Pinocchio engine)."""
        return (self.engine == "pinocchio" and self.payload == 0 and self.mass_scale == 1.0
                and self.friction_scale == 1.0
                and (self.payload_inertia is None
                     or not np.any(_inertia_matrix(self.payload_inertia))))

    def inertia_matrix(self) -> np.ndarray:
        """The payload's rotational inertia as a 3×3 matrix [kg·m²] (zero for a point mass)."""
        if self.payload_inertia is None:
            return np.zeros((3, 3))
        return _inertia_matrix(self.payload_inertia)

    def as_dict(self) -> dict[str, Any]:
        """The change as a ``[plant]`` table (JSON/TOML-friendly)."""
        out: dict[str, Any] = {"payload": self.payload, "mass_scale": self.mass_scale,
                               "friction_scale": self.friction_scale}
        if self.payload_inertia is not None:
            out["payload_inertia"] = np.asarray(self.payload_inertia, dtype=float).tolist()
        if self.engine != "pinocchio":  # the Pinocchio plant's table stays as it was
            out["engine"] = self.engine
            for k, v in self._mujoco_given().items():
                out[k] = list(v) if isinstance(v, tuple) else v
        return out


def parse_plant_table(table: Mapping[str, Any] | None) -> PlantChange:
    """A :class:`PlantChange` from a scenario's ``[plant]`` table (None: no change).

    Keys: ``payload`` [kg], ``payload_inertia`` [kg·m²], ``mass_scale``,
    ``friction_scale``, ``engine`` and the MuJoCo-only keys
    (:data:`~arm3dof.model.mujoco_options.MUJOCO_KEYS`); all optional.

    Raises:
        ConfigError: not a table, an unknown key, a value out of range, or a MuJoCo-only
            key with the Pinocchio engine.
    """
    if table is None:
        return PlantChange()
    if not isinstance(table, Mapping):
        raise ConfigError(f"[plant] must be a table, got {type(table).__name__}")
    unknown = sorted(set(table) - set(PLANT_KEYS))
    if unknown:
        raise ConfigError(f"[plant]: unknown key(s) {unknown}; allowed: {sorted(PLANT_KEYS)}")
    return PlantChange(
        payload=table.get("payload", 0.0),
        payload_inertia=table.get("payload_inertia"),
        mass_scale=table.get("mass_scale", 1.0),
        friction_scale=table.get("friction_scale", 1.0),
        engine=table.get("engine", "pinocchio"),
        **{k: table[k] for k in MUJOCO_KEYS if k in table},
    )


def plant_model(robot: Robot, change: PlantChange, frame: str | None = None) -> pin.Model:
    """A copy of ``robot``'s model with ``change`` applied (the robot is not touched).

    The link masses and rotational inertias are scaled first; the payload is then added
    to the body of the frame's parent joint, at the frame's placement.

    Args:
        robot: the nominal robot.
        change: what changes.
        frame: the frame carrying the payload (default: the robot's tool frame).

    Raises:
        ConfigError: ``frame`` is not a frame of the model.
    """
    model = pin.Model(robot.model)
    scale = change.mass_scale
    if scale != 1.0:
        for j in range(1, model.njoints):
            inert = model.inertias[j]
            model.inertias[j] = pin.Inertia(inert.mass * scale, np.array(inert.lever),
                                            np.array(inert.inertia) * scale)
    if change.payload > 0:
        name = frame or robot.tool_frame
        if not model.existFrame(name):
            frames = [f.name for f in model.frames]
            raise ConfigError(f"no frame {name!r} for the payload; frames: {frames}")
        f = model.frames[model.getFrameId(name)]
        body = pin.Inertia(change.payload, np.zeros(3), change.inertia_matrix())
        j = f.parentJoint
        if j == 0:
            raise ConfigError(f"frame {name!r} is fixed to the world: a payload there does "
                              "not load any joint")
        model.inertias[j] = model.inertias[j] + f.placement.act(body)
    return model


def plant_friction(friction: Friction | None, change: PlantChange) -> Friction | None:
    """The plant's friction: ``friction`` with its coefficients × ``change.friction_scale``.

    None (no friction) stays None; a scale of 1 returns ``friction`` itself.
    """
    if friction is None or change.friction_scale == 1.0:
        return friction
    return friction.scaled(change.friction_scale)
