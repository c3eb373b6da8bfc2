"""The result of a batch of closed-loop runs: :class:`SimResult`, typed and read-only; as a
tidy pandas table (:meth:`SimResult.to_frame`) and as a table in a notebook."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["SimResult"]


@dataclass(frozen=True)
class SimResult:
    """A batch of ``B`` closed-loop runs sampled at the control instants.

    ``T = steps + 1`` samples, ``t[0] = 0``. ``u[:, k]`` is the torque the controller
    computed at ``t[k]`` and held until ``t[k+1]`` (the last one is computed, not applied).
    All arrays are read-only.

    Attributes:
        t: sample times [s], shape (T,).
        q: joint positions [rad], shape (B, T, nq).
        v: joint velocities [rad/s], shape (B, T, nv).
        u: controller torques [N·m], shape (B, T, nv).
        q_ref: reference positions [rad], shape (T, nq).
        v_ref: reference velocities [rad/s], shape (T, nv).
        a_ref: reference accelerations [rad/s²], shape (T, nv).
        e: tracking error ``q − q_ref`` [rad], shape (B, T, nv).
        s: sliding variable ``c∘e + ė`` [rad/s], shape (B, T, nv), or None (PID).
        diverged: which runs diverged, shape (B,) bool.
        diverged_at: time of divergence [s] (NaN for the others), shape (B,).
        joint_names: names of the nv joints.
        controller: name of the controller law.
        scenario: name of the scenario.
        h: control period [s].
        torque_limit: the controller's saturation per joint [N·m], or None.
        tau: the actuator's torque at the sample instants [N·m], (B, T, nv), when an
            actuator lag sits between ``u`` and the joint (:mod:`arm3dof.simulate.actuator`), else
            None (the joint gets ``u``).
        backend: the path that ran: ``"numpy"`` or ``"native"`` ("" when not recorded).
            The two agree to rounding, not to the bit (:func:`arm3dof.simulate.simulate`).
        backend_note: why the native loop did not run (the law does not trace, no
            compiler, an actuator or sensor, ``backend="numpy"`` asked for, ...), or "".
        divergence_cause: when a run diverged, the input that caused it where that can be
            told (a sensor or actuator that destabilises finite gains, a law whose torque
            overflows; :mod:`arm3dof.simulate.blame`), as one clause, else "".
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    u: np.ndarray
    q_ref: np.ndarray
    v_ref: np.ndarray
    a_ref: np.ndarray
    e: np.ndarray
    s: np.ndarray | None
    diverged: np.ndarray
    diverged_at: np.ndarray
    joint_names: tuple[str, ...]
    controller: str = ""
    scenario: str = ""
    h: float = 0.01
    torque_limit: np.ndarray | None = None
    tau: np.ndarray | None = None
    backend: str = ""
    backend_note: str = ""
    divergence_cause: str = ""

    def __post_init__(self) -> None:
        for name in ("t", "q", "v", "u", "q_ref", "v_ref", "a_ref", "e", "s", "diverged",
                     "diverged_at", "tau"):
            arr = getattr(self, name)
            if isinstance(arr, np.ndarray):
                arr.flags.writeable = False

    @property
    def batch(self) -> int:
        """Number of runs ``B``."""
        return int(self.q.shape[0])

    def run(self, b: int) -> SimResult:
        """The ``b``-th run alone, as a batch of one."""
        sl = slice(b, b + 1)
        return SimResult(
            t=self.t, q=self.q[sl], v=self.v[sl], u=self.u[sl], q_ref=self.q_ref,
            v_ref=self.v_ref, a_ref=self.a_ref, e=self.e[sl],
            s=None if self.s is None else self.s[sl], diverged=self.diverged[sl],
            diverged_at=self.diverged_at[sl], joint_names=self.joint_names,
            controller=self.controller, scenario=self.scenario, h=self.h,
            torque_limit=self.torque_limit, tau=None if self.tau is None else self.tau[sl],
            backend=self.backend, backend_note=self.backend_note,
            divergence_cause=self.divergence_cause if self.diverged[b] else "",
        )

    def to_frame(self) -> pd.DataFrame:
        """The runs as a tidy pandas table: one row per run, sample and joint.

        Columns: ``controller``, ``scenario`` (the same on every row, so tables of several
        results concatenate), ``run`` (batch index), ``t`` [s], ``joint`` (a categorical in
        the joints' order), ``q`` [rad], ``v`` [rad/s], ``u`` [N·m], ``q_ref`` [rad],
        ``v_ref`` [rad/s], ``a_ref`` [rad/s²], ``e`` [rad], and ``s`` [rad/s] and ``tau``
        [N·m] when the result has them. ``frame.attrs`` holds ``h`` [s], ``torque_limit``
        [N·m] (a list or None), ``diverged`` and ``diverged_at`` [s] per run, ``backend``
        and ``backend_note``.

        Raises:
            ImportError: pandas is not installed (it is optional: ``pip install pandas``).
        """
        try:
            import pandas as pd
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError("SimResult.to_frame() needs pandas, which arm3dof does not "
                              "install: pip install pandas") from exc
        b, n_t, n = self.u.shape
        names = list(self.joint_names) if len(self.joint_names) == n else [
            f"joint {j + 1}" for j in range(n)]
        size = b * n_t * n
        cols: dict[str, Any] = {
            "controller": np.full(size, self.controller, dtype=object),
            "scenario": np.full(size, self.scenario, dtype=object),
            "run": np.repeat(np.arange(b), n_t * n),
            "t": np.tile(np.repeat(np.asarray(self.t, dtype=float), n), b),
            "joint": pd.Categorical.from_codes(np.tile(np.arange(n), b * n_t),
                                               categories=names),
        }
        for name in ("q", "v", "u"):
            cols[name] = np.asarray(getattr(self, name), dtype=float).reshape(-1)
        for name in ("q_ref", "v_ref", "a_ref"):
            cols[name] = np.tile(np.asarray(getattr(self, name), dtype=float).reshape(-1), b)
        cols["e"] = np.asarray(self.e, dtype=float).reshape(-1)
        for name in ("s", "tau"):
            arr = getattr(self, name)
            if arr is not None:
                cols[name] = np.asarray(arr, dtype=float).reshape(-1)
        frame = pd.DataFrame(cols)
        frame.attrs.update({
            "h": float(self.h),
            "torque_limit": None if self.torque_limit is None
            else np.broadcast_to(np.asarray(self.torque_limit, dtype=float), (n,)).tolist(),
            "diverged": [bool(x) for x in self.diverged],
            "diverged_at": [float(x) for x in self.diverged_at],
            "backend": self.backend,
            "backend_note": self.backend_note,
        })
        return frame

    def _repr_html_(self) -> str:
        """The result in a notebook: what was run, and per joint (run 0) the start, end and
        target, the final and largest error and the peak torque."""
        from ..util.htmltable import html_table

        b, n_t, n = self.u.shape
        names = list(self.joint_names) if len(self.joint_names) == n else [
            f"joint {j + 1}" for j in range(n)]
        q, e, u = (np.asarray(x[0], dtype=float) for x in (self.q, self.e, self.u))
        with np.errstate(invalid="ignore"):
            rows: list[list[Any]] = [[names[j], (q[0, j], 4), (q[-1, j], 4), (self.q_ref[-1, j], 4),
                     (e[-1, j], 5), (_nanmax(np.abs(e[:, j])), 4), (_nanmax(np.abs(u[:, j])), 2)]
                    for j in range(n)]
        what = " · ".join(x for x in (self.controller, self.scenario) if x) or "SimResult"
        diverged = [f"run {k} at {self.diverged_at[k]:g} s" for k in range(b)
                    if self.diverged[k]]
        note = (f"{b} run(s) × {n_t} samples, h = {self.h:g} s, "
                f"t = {float(self.t[0]):g}–{float(self.t[-1]):g} s; table: run 0"
                + (f"; diverged: {', '.join(diverged)}" if diverged else "")
                + ". SimResult.to_frame() gives every sample as a pandas table.")
        return html_table(what, ["joint", "q(0) [rad]", "q(T) [rad]", "q_ref(T) [rad]",
                                 "e(T) [rad]", "max |e| [rad]", "peak |u| [N·m]"], rows, note)


def _nanmax(x: np.ndarray) -> float:
    """The largest finite value of ``x``, NaN if none."""
    finite = x[np.isfinite(x)]
    return float(finite.max()) if finite.size else float("nan")
