"""The plant as a MuJoCo model, built from the robot's Pinocchio model through ``MjSpec``.

:func:`build_model` stacks one copy of the arm per run as separate trees hanging from
MuJoCo's world body (the runs of a batch share no body, so one ``mj_step`` advances them
all, and each copy may be a different plant: a Monte-Carlo sweep's). Each Pinocchio joint
``j`` becomes a body placed at ``jointPlacements[j]`` in its parent's body, carrying a hinge
(revolute joints) or slide joint (prismatic) on the same axis at the body's origin and the
joint's inertia (mass, centre of mass, rotational inertia diagonalised into principal
moments and axes). No geom is created: nothing collides and no mesh is read.

The thesis arm's links are point masses (zero rotational inertia), which MuJoCo refuses on
a moving body; ``compiler.boundinertia = boundmass = 1e-12`` raises those moments to
1e-12 kg·m², which changes ``M(q)`` by about 1e-12 (tested against Pinocchio's CRBA and
RNEA on every listed arm). Gravity is the Pinocchio model's; Pinocchio's ``armature`` is
carried into ``dof_armature``.

Plant changes (payload, mass scale: :func:`arm3dof.model.mismatch.plant_model`) are applied
to the Pinocchio model first, and the MuJoCo model is built from the changed one, so both
engines see the same parameters. The viscous friction coefficient of the package's law goes
into ``dof_damping`` (so MuJoCo evaluates it at every RK4 stage, as the Pinocchio plant
does); the Coulomb part is applied by the loop (:mod:`arm3dof.simulate.mujoco.loop`).

Reference: E. Todorov, T. Erez, Y. Tassa, "MuJoCo: A physics engine for model-based
control", IEEE/RSJ IROS 2012.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from ...exceptions import UnsupportedModel
from ...model.mujoco_options import MujocoOptions
from ._require import mujoco
from .stages import ENGINE_LOCK

__all__ = ["BOUND_INERTIA", "actuator_addresses", "build_model", "joint_addresses"]

#: The smallest mass [kg] and principal moment [kg·m²] MuJoCo is given for a moving body.
BOUND_INERTIA = 1e-12

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def _joint_kind(jm: pin.JointModel) -> tuple[Any, np.ndarray]:
    """MuJoCo's joint type and the axis (in the joint's frame) of a 1-dof Pinocchio joint."""
    name = jm.shortname()
    if name in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        return mujoco.mjtJoint.mjJNT_HINGE, np.array(_AXES[name[-1]])
    if name in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        return mujoco.mjtJoint.mjJNT_SLIDE, np.array(_AXES[name[-1]])
    if name == "JointModelRevoluteUnaligned":
        return mujoco.mjtJoint.mjJNT_HINGE, np.array(jm.extract().axis, dtype=float)
    if name == "JointModelPrismaticUnaligned":
        return mujoco.mjtJoint.mjJNT_SLIDE, np.array(jm.extract().axis, dtype=float)
    raise UnsupportedModel(f"the MuJoCo plant takes revolute and prismatic joints, not "
                           f"{name}")


def _quat(rotation: np.ndarray) -> list[float]:
    """A rotation matrix as MuJoCo's (w, x, y, z) unit quaternion."""
    x, y, z, w = pin.Quaternion(np.asarray(rotation, dtype=float)).coeffs()
    return [float(w), float(x), float(y), float(z)]


def _inertial(inertia: pin.Inertia) -> tuple[float, np.ndarray, list[float], np.ndarray]:
    """``(mass, centre of mass, principal axes as a quaternion, principal moments)``."""
    rot = 0.5 * (np.asarray(inertia.inertia) + np.asarray(inertia.inertia).T)
    moments, axes = np.linalg.eigh(rot)
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    return (float(inertia.mass), np.array(inertia.lever, dtype=float), _quat(axes),
            np.maximum(moments, 0.0))


def _add_arm(spec, model: pin.Model, prefix: str, options: MujocoOptions,
             viscous: np.ndarray) -> None:
    """One copy of ``model`` under the world body, its names prefixed by ``prefix``."""
    n = int(model.nv)
    armature = np.asarray(model.armature, dtype=float) + options.vector("armature", n)
    damping = options.vector("damping", n) + viscous
    frictionloss = options.vector("frictionloss", n)
    bodies = {0: spec.worldbody}
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if jm.nq != 1 or jm.nv != 1:
            raise UnsupportedModel(f"the MuJoCo plant takes 1-dof joints; joint "
                                   f"{model.names[j]!r} is {jm.shortname()}")
        kind, axis = _joint_kind(jm)
        placement = model.jointPlacements[j]
        body = bodies[int(model.parents[j])].add_body()
        body.name = f"{prefix}{model.names[j]}"
        body.pos = np.asarray(placement.translation, dtype=float)
        body.quat = _quat(placement.rotation)
        mass, com, iquat, moments = _inertial(model.inertias[j])
        body.explicitinertial = True
        body.mass = mass
        body.ipos = com
        body.iquat = iquat
        body.inertia = moments
        joint = body.add_joint()
        joint.name = f"{prefix}{model.names[j]}"
        joint.type = kind
        joint.axis = axis
        iv = jm.idx_v
        joint.armature = float(armature[iv])
        if np.ndim(joint.damping):  # MuJoCo 4: [linear, polynomial terms]
            joint.damping = [float(damping[iv])] + [0.0] * (np.size(joint.damping) - 1)
        else:
            joint.damping = float(damping[iv])
        joint.frictionloss = float(frictionloss[iv])
        lo = float(model.lowerPositionLimit[jm.idx_q])
        hi = float(model.upperPositionLimit[jm.idx_q])
        bounded = options.limits and np.isfinite(lo) and np.isfinite(hi) and lo < hi
        joint.limited = (mujoco.mjtLimited.mjLIMITED_TRUE if bounded
                         else mujoco.mjtLimited.mjLIMITED_FALSE)
        if bounded:
            joint.range = [lo, hi]
        if options.motor_lag > 0:
            act = spec.add_actuator()
            act.name = f"{prefix}{model.names[j]}"
            act.trntype = mujoco.mjtTrn.mjTRN_JOINT
            act.target = joint.name
            act.dyntype = mujoco.mjtDyn.mjDYN_FILTER
            act.dynprm = [options.motor_lag] + [0.0] * 9
            act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
            act.gainprm = [1.0] + [0.0] * 9
            act.biastype = mujoco.mjtBias.mjBIAS_NONE
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
            act.actlimited = mujoco.mjtLimited.mjLIMITED_FALSE
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
        bodies[j] = body


def build_model(models: Sequence[pin.Model], *, timestep: float,
                options: MujocoOptions | None = None,
                viscous: Sequence[np.ndarray] | None = None):
    """A compiled ``mujoco.MjModel`` of ``len(models)`` independent arms, RK4 at ``timestep``.

    Args:
        models: one Pinocchio model per run (plant changes already applied), all with
            the same joint layout (``nq == nv``).
        timestep: MuJoCo's step [s] (the control period over the substeps).
        options: armature, damping, dry friction, limits, motor lag (None: none).
        viscous: per run, the viscous friction coefficients [N·m·s/rad], (n,), added to
            ``dof_damping`` (None: none).

    Raises:
        UnsupportedModel: a joint MuJoCo cannot take here (not revolute or prismatic).
        ConfigError: a per-joint option with the wrong number of joints.
    """
    options = options or MujocoOptions()
    spec = mujoco.MjSpec()
    spec.compiler.boundinertia = BOUND_INERTIA
    spec.compiler.boundmass = BOUND_INERTIA
    spec.compiler.autolimits = False
    spec.compiler.degree = False  # joint ranges in radians, as Pinocchio
    first = models[0]
    spec.option.gravity = np.asarray(first.gravity.linear, dtype=float)
    spec.option.timestep = float(timestep)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.disableflags |= (int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
                                 | int(mujoco.mjtDisableBit.mjDSBL_AUTORESET))
    n = int(first.nv)
    for k, model in enumerate(models):
        if model.nv != n or model.nq != n:
            raise UnsupportedModel(f"plant model {k} has {model.nv} joints, model 0 has {n}")
        visc = np.zeros(n) if viscous is None else np.broadcast_to(
            np.asarray(viscous[k], dtype=float), (n,))
        _add_arm(spec, model, f"{k}/", options, visc)
    with ENGINE_LOCK:  # no compile while a Python passive callback is installed
        return spec.compile()


def joint_addresses(mj_model, batch: int, model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    """The qpos and dof addresses of each run's joints in Pinocchio's order, each (B, n)."""
    n = int(model.nv)
    qadr = np.empty((batch, n), dtype=int)
    dadr = np.empty((batch, n), dtype=int)
    for j in range(1, model.njoints):
        jm = model.joints[j]
        for k in range(batch):
            jid = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT,
                                    f"{k}/{model.names[j]}")
            qadr[k, jm.idx_v] = mj_model.jnt_qposadr[jid]
            dadr[k, jm.idx_v] = mj_model.jnt_dofadr[jid]
    return qadr, dadr


def actuator_addresses(mj_model, batch: int, model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    """The ctrl and act addresses of each run's motors in Pinocchio's joint order, (B, n)
    each (the model must have been built with a motor lag)."""
    n = int(model.nv)
    ctrl = np.empty((batch, n), dtype=int)
    act = np.empty((batch, n), dtype=int)
    for j in range(1, model.njoints):
        iv = model.joints[j].idx_v
        for k in range(batch):
            aid = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_ACTUATOR,
                                    f"{k}/{model.names[j]}")
            ctrl[k, iv] = aid
            act[k, iv] = mj_model.actuator_actadr[aid]
    return ctrl, act
