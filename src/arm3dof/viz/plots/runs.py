"""The ``runs`` argument of the figures: a mapping ``label -> SimResult`` (or one result)
checked, the joints selected by index or name, and a diverged run cut at its divergence."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from arm3dof.simulate import SimResult

__all__ = ["JointSelector", "Runs"]

JointSelector = int | str | Sequence[int | str] | None
Runs = Mapping[str, SimResult] | SimResult


def _as_runs(runs: Runs) -> dict[str, SimResult]:
    if isinstance(runs, SimResult):
        return {runs.controller or "run": runs}
    out = dict(runs)
    if not out:
        raise ValueError("runs is empty: give at least one label -> SimResult")
    for label, res in out.items():
        if not isinstance(res, SimResult):
            raise TypeError(f"runs[{label!r}] is {type(res).__name__}, not SimResult")
    return out


def _n_joints(runs: Mapping[str, SimResult]) -> int:
    ns = {res.u.shape[-1] for res in runs.values()}
    if len(ns) != 1:
        raise ValueError(f"runs have different numbers of joints: {sorted(ns)}")
    return ns.pop()


def _joint_names(res: SimResult, n: int) -> list[str]:
    names = list(res.joint_names)
    if len(names) != n:
        return [f"joint {j + 1}" for j in range(n)]
    return names


def _select_joints(joint: JointSelector, names: Sequence[str]) -> list[int]:
    if joint is None:
        return list(range(len(names)))
    items = [joint] if isinstance(joint, (int, str, np.integer)) else list(joint)
    out = []
    for item in items:
        if isinstance(item, str):
            if item not in names:
                raise ValueError(f"unknown joint {item!r}; joints are {list(names)}")
            out.append(list(names).index(item))
        else:
            j = int(item)
            if not -len(names) <= j < len(names):
                raise IndexError(f"joint index {j} out of range for {len(names)} joints")
            out.append(j % len(names))
    if not out:
        raise ValueError("no joint selected")
    return out


def _check_index(runs: Mapping[str, SimResult], run_index: int) -> None:
    for label, res in runs.items():
        if not -res.batch <= run_index < res.batch:
            raise IndexError(f"run_index {run_index} out of range for {label!r} "
                             f"(batch of {res.batch})")


def _cut(res: SimResult, run_index: int) -> tuple[int, str]:
    """Number of samples to draw and the legend suffix, for a possibly diverged run."""
    n = res.t.shape[0]
    if not bool(res.diverged[run_index]):
        return n, ""
    at = float(res.diverged_at[run_index])
    if math.isfinite(at):
        n = int(np.searchsorted(res.t, at, side="right"))
        return max(n, 1), f" (diverged at {at:.3g} s)"
    return n, " (diverged)"
