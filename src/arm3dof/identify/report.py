"""What ``arm3dof identify`` writes besides the model: ``identified.toml`` and the torque
figure ``torque_fit.png``."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..outputs.atomic import atomic_write_bytes, atomic_write_text

__all__ = ["toml_text", "write_torque_figure"]


def _value(x: Any) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int | np.integer):
        return str(int(x))
    if isinstance(x, float | np.floating):
        x = float(x)
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return repr(x)
    if isinstance(x, str):
        return '"' + x.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(x, Sequence):
        return "[" + ", ".join(_value(v) for v in x) + "]"
    raise TypeError(f"cannot write {type(x).__name__} to TOML")


def toml_text(tables: Mapping[str, Any], comment: str = "") -> str:
    """A TOML document: top-level scalars, then ``[table]`` and ``[[array]]`` entries
    (one level of nesting; values are numbers, strings, booleans or lists of them)."""
    lines = [f"# {c}" for c in comment.splitlines()] if comment else []
    for key, val in tables.items():
        if not isinstance(val, Mapping | list) or (isinstance(val, list) and val
                                                    and not isinstance(val[0], Mapping)):
            lines.append(f"{key} = {_value(val)}")
    for key, val in tables.items():
        if isinstance(val, Mapping):
            lines += ["", f"[{key}]", *(f"{k} = {_value(v)}" for k, v in val.items())]
        elif isinstance(val, list) and val and isinstance(val[0], Mapping):
            for row in val:
                lines += ["", f"[[{key}]]", *(f"{k} = {_value(v)}" for k, v in row.items())]
    return "\n".join(lines) + "\n"


def write_torque_figure(path: Path, t: np.ndarray, measured: np.ndarray,
                        predicted: np.ndarray, joint_names: Sequence[str],
                        validation: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
                        ) -> Path:
    """Measured vs predicted torque per joint [N·m] over time [s]; a second column for a
    validation run ``(t, measured, predicted)``."""
    import io

    from matplotlib.figure import Figure  # no pyplot: no global state, a faster import

    n = len(joint_names)
    cols = 1 if validation is None else 2
    fig = Figure(figsize=(6.0 * cols, 1.6 * n + 0.8))
    axes = fig.subplots(n, cols, squeeze=False, sharex="col")
    sets = [(t, measured, predicted, "identification data")]
    if validation is not None:
        sets.append((*validation, "validation run"))
    for c, (tt, meas, pred, title) in enumerate(sets):
        for j in range(n):
            ax = axes[j, c]
            ax.plot(tt, meas[:, j], lw=1.0, color="0.3", label="measured")
            ax.plot(tt, pred[:, j], lw=0.9, color="tab:red", ls="--", label="identified model")
            ax.set_ylabel(f"{joint_names[j]}\n[N·m]", fontsize=7)
            ax.tick_params(labelsize=7)
        axes[0, c].set_title(title, fontsize=9)
        axes[-1, c].set_xlabel("t [s]", fontsize=8)
    axes[0, 0].legend(fontsize=7, loc="upper right")
    fig.subplots_adjust(left=0.12, right=0.98, top=0.94, bottom=0.08, hspace=0.15, wspace=0.3)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    return atomic_write_bytes(path, buf.getvalue())


def write_text(path: Path, text: str) -> Path:
    return atomic_write_text(path, text)
