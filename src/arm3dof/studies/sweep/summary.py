"""A sweep's summary: per controller the failure rate and the quantiles of each metric
(``summary.json``), and the box plots (``boxplots.png``)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .files import SUMMARY_METRICS

__all__ = ["BOX_METRICS", "boxplots", "summarise"]

#: Metrics drawn in ``boxplots.png`` (those on a log axis marked True).
BOX_METRICS = {"settling_time": False, "overshoot": False, "cost": False, "final_error": True}


def _quantiles(x: np.ndarray) -> dict[str, float | int]:
    x = x[np.isfinite(x)]
    if x.size == 0:
        nan = float("nan")
        return {"n": 0, "min": nan, "q25": nan, "median": nan, "q75": nan, "max": nan,
                "mean": nan}
    q = np.quantile(x, [0.0, 0.25, 0.5, 0.75, 1.0])
    return {"n": int(x.size), "min": float(q[0]), "q25": float(q[1]), "median": float(q[2]),
            "q75": float(q[3]), "max": float(q[4]), "mean": float(x.mean())}


def summarise(columns: Mapping[str, Mapping[str, np.ndarray]], samples: int,
             config: Mapping[str, Any]) -> dict[str, Any]:
    ctrl = {}
    for name, cols in columns.items():
        failed = int(cols["failed"].sum())
        diverged = int(cols["diverged"].sum())
        ctrl[name] = {
            "runs": int(cols["failed"].size),
            "failed": failed,
            "failure_rate": failed / max(1, cols["failed"].size),
            "diverged": diverged,
            "not_settled": failed - diverged,
            **{k: _quantiles(cols[k]) for k in SUMMARY_METRICS},
        }
    return {"samples": samples, "seed": config["seed"], "chunk_size": config["chunk_size"],
            "scenario": config["scenario"]["name"],
            "robot": config["robot"].get("name", config["robot"].get("urdf")),
            "distributions": config["distributions_doc"], "controllers": ctrl,
            "failure": "diverged, or (step/set-point reference) a joint not settled within "
                       "2 % by the end",
            "metrics": {"settling_time": "latest joint settling time [s] (settled runs)",
                        "overshoot": "largest joint overshoot [%]",
                        "final_error": "largest joint error at the end, max_j |e_j(T)| [rad]",
                        "cost": "J (4.25) with the controller's thesis w (finite runs)",
                        "iae": "sum over joints of ∫|e| dt [rad·s]"}}


def boxplots(columns: Mapping[str, Mapping[str, np.ndarray]], path: Path,
              title: str) -> Path:
    """Write ``boxplots.png`` (atomically) at ``path``: a panel per metric of
    :data:`BOX_METRICS`, a box per controller (quartiles, median, whiskers at 1.5 IQR, the
    values beyond as points), drawn by :mod:`.boxplot` without matplotlib."""
    from ...outputs import atomic_write_bytes
    from ...viz.colors import controller_color
    from .boxplot import draw_png, panels

    names = list(columns)
    items = panels(columns, BOX_METRICS, {k: SUMMARY_METRICS[k] for k in BOX_METRICS},
                   [f"{n.upper()}\n{_rate(columns[n]['failed'])} failed" for n in names],
                   [controller_color(n) or "#999999" for n in names])
    subtitle = ("boxes: quartiles; whiskers: 1.5 IQR; fewer than 5 values: the points; "
                "diverged runs are not drawn (settling: settled runs only)")
    return atomic_write_bytes(Path(path), draw_png(items, f"{title}\n{subtitle}"))


def _rate(flags: np.ndarray) -> str:
    return f"{100 * flags.mean():.1f} %" if flags.size else "—"

