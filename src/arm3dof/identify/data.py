"""Identification data: joint positions, speeds and torques read from a CSV, validated, and
their accelerations estimated as on a real robot.

The CSV is either a run directory's ``trajectory.csv`` (what ``arm3dof run`` writes) or a
file recorded on a real robot with the same columns, one row per sample:

* ``t``: time [s], strictly increasing, uniform step ``h``;
* ``q_<joint>``: joint position [rad] (prismatic: [m]), one column per joint of the robot;
* ``v_<joint>``: joint speed [rad/s] (needed unless ``velocity="differentiate"``);
* ``u_<joint>``: joint torque applied over the sample [N·m] (prismatic: [N]).

Joint names are the robot's (``arm3dof robots --joints`` lists them); the column order
does not matter. Other columns (``controller``, ``q_ref_*``, ``e_*``) are ignored; a
``controller`` column with several controllers needs ``controller=`` to choose whose rows.

The accelerations are not measured: positions (and, with ``velocity="differentiate"``,
speeds) are low-pass filtered with a zero-phase forward-backward Butterworth filter (order
:data:`FILTER_ORDER`; what ``scipy.signal.filtfilt`` computes, see :mod:`.lowpass`) and
differentiated by central differences. The torques are filtered by the same filter
(Gautier's parallel filtering, Gautier & Poignet, Int. J. Adaptive Control and Signal
Processing 2001), so torque and regressor see the same delay-free filter. A torque held
over a period (zero-order hold, as ``arm3dof run`` and most drives apply it) acts at
mid-period: the central difference at sample k spans the torques of samples k − 1 and k,
so their mean is used (``hold="zoh"``; ``hold="sample"`` takes the torque as sampled).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import ConfigError
from .lowpass import zero_phase_lowpass

__all__ = ["DEFAULT_CUTOFF", "MIN_SAMPLES", "IdentificationData", "load_data", "prepare"]

#: Default cut-off of the low-pass filter [Hz] (far above an excitation's harmonics, below
#: the 50 Hz Nyquist frequency of h = 0.01 s; lower it for noisy encoders).
DEFAULT_CUTOFF = 10.0
#: Order of the Butterworth filter (applied forward and backward: twice the order).
FILTER_ORDER = 4
#: Fewest samples a data set may have.
MIN_SAMPLES = 50
#: Samples dropped at each end after filtering (the filter's edge transient).
EDGE = 5
#: Relative tolerance on the time step's uniformity.
STEP_RTOL = 1e-6


@dataclass(frozen=True)
class IdentificationData:
    """Samples ready for the regressor: T samples of n joints.

    Attributes:
        t: times [s] (T,); q, v, a: positions [rad], speeds [rad/s], accelerations
        [rad/s²] (T, n); tau: torques [N·m] (T, n); h: sample step [s]; cutoff: filter
        cut-off [Hz]; joint_names: the robot's joints, in model order; source: the file.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    h: float
    cutoff: float
    joint_names: tuple[str, ...]
    source: str


@dataclass(frozen=True)
class RawData:
    """The validated columns of a CSV: t (T,), q, v, u (T, n) (v None if absent)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray | None
    u: np.ndarray
    h: float
    source: str


def _csv_path(path: str | Path) -> Path:
    p = Path(path)
    if p.is_dir():
        p = p / "trajectory.csv"
    if not p.is_file():
        raise ConfigError(f"identification data not found: {p} (give a run directory with a "
                          "trajectory.csv, or a CSV file with columns t, q_*, v_*, u_*)")
    return p


def load_data(path: str | Path, joint_names: list[str], *, controller: str | None = None,
              need_velocity: bool = True) -> RawData:
    """Read and validate a CSV (see the module docstring for its columns).

    Raises:
        ConfigError: a missing file; missing or extra joint columns; a value that is not a
            finite number; time not strictly increasing or not uniformly stepped; fewer
            than :data:`MIN_SAMPLES` samples; an ambiguous ``controller`` column.
    """
    p = _csv_path(path)
    with p.open(newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ConfigError(f"{p}: empty file; expected a header t, q_*, v_*, u_*")
    header, body = rows[0], rows[1:]
    col = {name: i for i, name in enumerate(header)}
    if "t" not in col:
        raise ConfigError(f"{p}: no column 't' (time [s]); columns: {header[:8]}")
    if "controller" in col:
        names = sorted({r[col["controller"]] for r in body if len(r) > col["controller"]})
        if controller is None and len(names) > 1:
            raise ConfigError(f"{p} holds the runs of controllers {names}; choose one")
        chosen = controller if controller is not None else (names[0] if names else "")
        if controller is not None and controller not in names:
            raise ConfigError(f"{p}: no controller {controller!r}; it has {names}")
        body = [r for r in body if r[col["controller"]] == chosen]
    kinds = ("q", "v", "u") if need_velocity else ("q", "u")
    missing = [f"{k}_{j}" for k in kinds for j in joint_names if f"{k}_{j}" not in col]
    if missing:
        raise ConfigError(f"{p}: missing column(s) {', '.join(missing[:6])}"
                          f"{', …' if len(missing) > 6 else ''}; the robot's joints are "
                          f"{', '.join(joint_names)}")
    known = set(joint_names) | {f"ref_{j}" for j in joint_names}
    extra = sorted({name[2:] for name in header
                    if name[:2] in ("q_", "v_", "u_") and name[2:] not in known})
    if extra:
        raise ConfigError(f"{p}: column(s) for joint(s) {', '.join(extra)} that the robot "
                          f"does not have; its joints are {', '.join(joint_names)}")
    if len(body) < MIN_SAMPLES:
        raise ConfigError(f"{p}: {len(body)} samples; identification needs at least "
                          f"{MIN_SAMPLES} (a longer recording)")
    wanted = ["t", *(f"{k}_{j}" for k in ("q", "v", "u") for j in joint_names
                     if f"{k}_{j}" in col)]
    arr = np.empty((len(body), len(wanted)))
    for r, row in enumerate(body):
        for c, name in enumerate(wanted):
            try:
                arr[r, c] = float(row[col[name]])
            except (ValueError, IndexError):
                arr[r, c] = np.nan
    bad = ~np.isfinite(arr)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise ConfigError(f"{p}: {int(bad.sum())} value(s) are not finite numbers, the first "
                          f"in column {wanted[c]} of data row {r + 1}; identification needs "
                          "every sample finite (cut a diverged run before it diverged)")
    t = arr[:, 0]
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        raise ConfigError(f"{p}: time does not increase at data row {k + 2} "
                          f"(t = {t[k]:g} s then {t[k + 1]:g} s); samples must be in time "
                          "order, each time once")
    h = float(np.median(dt))
    off = np.abs(dt - h) > STEP_RTOL * h + 1e-12
    if off.any():
        k = int(np.argmax(off))
        raise ConfigError(f"{p}: the time step is not uniform (h = {h:g} s, but "
                          f"{dt[k]:g} s at data row {k + 2}); resample the data to one step")

    def block(kind: str) -> np.ndarray:
        return np.stack([arr[:, wanted.index(f"{kind}_{j}")] for j in joint_names], axis=1)

    v = block("v") if all(f"v_{j}" in col for j in joint_names) else None
    return RawData(t, block("q"), v, block("u"), h, str(p))


def _lowpass(x: np.ndarray, h: float, cutoff: float) -> np.ndarray:
    return zero_phase_lowpass(x, h, cutoff, FILTER_ORDER)


def prepare(raw: RawData, joint_names: list[str], *, cutoff: float = DEFAULT_CUTOFF,
            velocity: str = "measured", hold: str = "zoh") -> IdentificationData:
    """Filter and differentiate validated samples (see the module docstring).

    Args:
        cutoff: the low-pass filter's cut-off [Hz], 0 < cutoff < 1/(2h).
        velocity: ``"measured"`` (the ``v_*`` columns, filtered) or ``"differentiate"``
            (central differences of the filtered positions).
        hold: ``"zoh"`` (the torque is held over each period) or ``"sample"``.

    Raises:
        ConfigError: a cut-off outside (0, Nyquist), an unknown option, or no speeds.
    """
    nyquist = 0.5 / raw.h
    if not (np.isfinite(cutoff) and 0 < cutoff < nyquist):
        raise ConfigError(f"the filter cut-off must be between 0 and the Nyquist frequency "
                          f"{nyquist:g} Hz of h = {raw.h:g} s, got {cutoff:g} Hz")
    if velocity not in ("measured", "differentiate"):
        raise ConfigError(f"velocity must be 'measured' or 'differentiate', got {velocity!r}")
    if hold not in ("zoh", "sample"):
        raise ConfigError(f"hold must be 'zoh' or 'sample', got {hold!r}")
    if velocity == "measured" and raw.v is None:
        raise ConfigError(f"{raw.source}: no v_* columns; give them or differentiate the "
                          "positions (velocity='differentiate')")
    h = raw.h
    qf = _lowpass(raw.q, h, cutoff)
    u = raw.u if hold == "sample" else np.vstack([raw.u[:1], 0.5 * (raw.u[1:] + raw.u[:-1])])
    uf = _lowpass(u, h, cutoff)
    a = (qf[2:] - 2.0 * qf[1:-1] + qf[:-2]) / h**2
    if velocity == "measured":
        v = _lowpass(raw.v, h, cutoff)[1:-1]  # type: ignore[arg-type]
    else:
        v = (qf[2:] - qf[:-2]) / (2.0 * h)
    keep = slice(EDGE, a.shape[0] - EDGE)
    return IdentificationData(
        t=raw.t[1:-1][keep], q=qf[1:-1][keep], v=v[keep], a=a[keep], tau=uf[1:-1][keep],
        h=h, cutoff=float(cutoff), joint_names=tuple(joint_names), source=raw.source)
