"""The ``identify`` study: data + robot → base parameters, friction, a physically consistent
model, its URDF and a report.

:func:`identify` computes (nothing written); :func:`write_identification` writes
``DIR/model.urdf`` (:mod:`.model_file`), ``DIR/identified.toml`` and
``DIR/torque_fit.png`` (:mod:`.report`). :func:`run_identify` does both, after every
check, so bad input leaves nothing behind.

Samples where a joint moves slower than ``min_speed`` are left out of that joint's
equations: there the Coulomb friction ``Fs sgn(θ̇)`` is not what acts (the joint sticks,
or its speed chatters about zero), and no smooth friction model fits it — identification
cannot help at low speed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import ConfigError
from ..outputs.rundir import check_out
from ..robots.robot import Robot
from .data import DEFAULT_CUTOFF, IdentificationData, load_data, prepare
from .fit import ConsistentFit, LeastSquaresFit, consistent_fit, least_squares_fit
from .regressor import (
    BaseParameters,
    base_parameters,
    check_excitation,
    nominal_parameters,
    stacked_regressor,
)

__all__ = ["DEFAULT_MIN_SPEED", "Identification", "identify", "relative_rms",
           "run_identify", "write_identification"]

#: Joint speed [rad/s] below which a joint's equation at a sample is not fitted.
DEFAULT_MIN_SPEED = 0.05


@dataclass(frozen=True)
class Identification:
    """An identified model.

    Attributes:
        robot: the robot (its kinematics; its inertials are the nominal model).
        data: the samples used; base: the base parameters; condition: condition number of
        the column-scaled base regressor; ls: the OLS/WLS fit; consistent: the physically
        consistent fit (``consistent.pi``: ten parameters per body, then Fv, Fs per joint);
        rel_rms: relative RMS torque error per joint of the consistent model on the data
        (n,); validation_rel_rms: the same on a validation run (or None); seconds: wall
        time of the identification [s].
    """

    robot: Robot
    data: IdentificationData
    base: BaseParameters
    condition: float
    ls: LeastSquaresFit
    consistent: ConsistentFit
    predicted: np.ndarray
    rel_rms: np.ndarray
    validation: IdentificationData | None = None
    validation_predicted: np.ndarray | None = None
    validation_rel_rms: np.ndarray | None = None
    seconds: float = 0.0

    @property
    def friction(self) -> tuple[np.ndarray, np.ndarray]:
        """Identified viscous [N·m·s/rad] and Coulomb [N·m] coefficients, (n,) each."""
        n = self.robot.nv
        return self.consistent.pi[-2 * n: -n], self.consistent.pi[-n:]


def relative_rms(measured: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    """Per joint RMS(measured − predicted) / RMS(measured), (n,)."""
    num = np.sqrt(np.mean((measured - predicted) ** 2, axis=0))
    den = np.sqrt(np.mean(measured**2, axis=0))
    return np.asarray(num / np.where(den > 0, den, 1.0))


def _predict(robot: Robot, pi: np.ndarray, d: IdentificationData) -> np.ndarray:
    W = stacked_regressor(robot.model, d.q, d.v, d.a)
    return (W @ pi).reshape(d.tau.shape)


def identify(robot: Robot, data: str | Path, *, validate: str | Path | None = None,
             cutoff: float = DEFAULT_CUTOFF, velocity: str = "measured", hold: str = "zoh",
             min_speed: float = DEFAULT_MIN_SPEED, controller: str | None = None
             ) -> Identification:
    """Identify ``robot``'s dynamics from a run directory or CSV (:mod:`.data`).

    Args:
        robot: the arm (kinematics; its inertials are the start and prior of the fit).
        data: a run directory (its ``trajectory.csv``) or a CSV file.
        validate: a second run directory or CSV to check the model on.
        cutoff: low-pass cut-off [Hz]; velocity, hold: see :func:`.data.prepare`.
        min_speed: joint speed [rad/s] below which a joint's equation is not fitted.
        controller: which controller's rows of a multi-controller ``trajectory.csv``.

    Raises:
        ConfigError: bad data (see :func:`.data.load_data`), a cut-off outside
            (0, Nyquist), or data that do not excite every base parameter.
    """
    if not (np.isfinite(min_speed) and min_speed >= 0):
        raise ConfigError(f"min_speed must be a number >= 0 rad/s, got {min_speed}")
    start = time.perf_counter()
    names = robot.joint_names
    d = prepare(load_data(data, names, controller=controller,
                          need_velocity=velocity == "measured"),
                names, cutoff=cutoff, velocity=velocity, hold=hold)
    dv = None
    if validate is not None:
        dv = prepare(load_data(validate, names, controller=controller,
                               need_velocity=velocity == "measured"),
                     names, cutoff=cutoff, velocity=velocity, hold=hold)
    base = base_parameters(robot)
    W = stacked_regressor(robot.model, d.q, d.v, d.a)
    keep = np.abs(d.v) >= min_speed
    rows = keep.reshape(-1)
    cond = check_excitation(base.columns(W)[rows], base, names)
    ls = least_squares_fit(base.columns(W), d.tau, keep)
    nominal = nominal_parameters(robot.model, np.asarray(robot.model.damping),
                                 np.asarray(robot.model.friction))
    cf = consistent_fit(W, d.tau, ls.sigma, nominal, robot.model.njoints - 1, keep=keep)
    pred = (W @ cf.pi).reshape(d.tau.shape)
    vpred = None if dv is None else _predict(robot, cf.pi, dv)
    return Identification(
        robot=robot, data=d, base=base, condition=cond, ls=ls, consistent=cf,
        predicted=pred, rel_rms=relative_rms(d.tau, pred), validation=dv,
        validation_predicted=vpred,
        validation_rel_rms=None if dv is None or vpred is None else relative_rms(dv.tau, vpred),
        seconds=time.perf_counter() - start)


def _toml_tables(res: Identification) -> dict:
    names = res.robot.joint_names
    exprs = res.base.expressions()
    fv, fs = res.friction
    out: dict = {
        "robot": res.robot.name, "data": res.data.source, "samples": int(res.data.t.size),
        "h": res.data.h, "cutoff_hz": res.data.cutoff,
        "condition_number": res.condition, "base_parameter_count": res.base.rank,
        "friction": {"joints": names, "viscous": fv.tolist(), "coulomb": fs.tolist()},
        "fit": {"joints": names, "relative_rms": res.rel_rms.tolist(),
                "residual_std_nm": res.ls.sigma.tolist()},
    }
    if res.validation_rel_rms is not None and res.validation is not None:
        out["validation"] = {"data": res.validation.source, "joints": names,
                             "relative_rms": res.validation_rel_rms.tolist()}
    consistent_beta = res.base.project(res.consistent.pi)
    out["base_parameter"] = [
        {"expression": e, "wls": float(b), "std": float(s),
         "relative_std": float(s / abs(b)) if b != 0 else float("inf"),
         "ols": float(o), "consistent": float(c)}
        for e, b, s, o, c in zip(exprs, res.ls.wls, res.ls.std, res.ls.ols, consistent_beta,
                                 strict=True)]
    out["body"] = [{"joint": j, **{k: float(v) for k, v in zip(
        ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz"),
        res.consistent.pi[10 * i: 10 * i + 10], strict=True)}} for i, j in enumerate(names)]
    return out


def write_identification(res: Identification, out: str | Path) -> list[Path]:
    """Write ``model.urdf``, ``identified.toml`` and ``torque_fit.png`` into ``out``."""
    from .model_file import identified_urdf
    from .report import toml_text, write_text, write_torque_figure

    out = Path(out)
    urdf = identified_urdf(res.robot, res.consistent.pi)  # refused before anything exists
    out.mkdir(parents=True, exist_ok=True)
    paths = [write_text(out / "model.urdf", urdf)]
    comment = ("arm3dof identify: base parameters (Gautier 1990; units kg, kg·m, kg·m²), "
               "WLS with standard deviations\n(Gautier & Poignet 2001), the physically "
               "consistent bodies (Wensing, Kim & Slotine 2018) and friction.")
    paths.append(write_text(out / "identified.toml", toml_text(_toml_tables(res), comment)))
    val = None
    if res.validation is not None and res.validation_predicted is not None:
        val = (res.validation.t, res.validation.tau, res.validation_predicted)
    paths.append(write_torque_figure(out / "torque_fit.png", res.data.t, res.data.tau,
                                     res.predicted, res.robot.joint_names, val))
    return paths


def run_identify(robot: Robot, data: str | Path, out: str | Path, *, force: bool = False,
                 **options: object) -> Identification:
    """:func:`identify` then :func:`write_identification` (``out`` checked first: a new
    or empty directory)."""
    check_out(out, force)
    res = identify(robot, data, **options)  # type: ignore[arg-type]
    write_identification(res, out)
    return res
