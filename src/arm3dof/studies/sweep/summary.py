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
    from ...viz.plots import controller_color, save_figure
    from ...viz.plots.drawing import _new_figure
    from ...viz.plots.layout import fit_grid

    # a fixed layout, measured once (constrained layout costs more than the drawing)
    fig = _new_figure(3.2 * len(BOX_METRICS), 3.9, fixed=True)
    axes = fig.subplots(1, len(BOX_METRICS))
    names = list(columns)
    for ax, (key, log_axis) in zip(axes, BOX_METRICS.items(), strict=True):
        label = SUMMARY_METRICS[key]
        data = []
        for name in names:
            x = columns[name][key]
            data.append(x[np.isfinite(x)])
        many = max((d.size for d in data), default=0) > 20000
        # a box needs a few points: fewer are drawn as points, with their values
        keep = [i for i, d in enumerate(data) if d.size >= 5]
        if keep:
            bp = ax.boxplot([data[i] for i in keep], positions=[i + 1 for i in keep],
                            widths=0.6, patch_artist=True, showfliers=not many,
                            flierprops={"markersize": 2, "alpha": 0.4})
            for patch, i in zip(bp["boxes"], keep, strict=True):
                patch.set_facecolor(controller_color(names[i]) or "#999999")
                patch.set_alpha(0.6)
        for i, d in enumerate(data):
            if 0 < d.size < 5:
                ax.scatter(np.full(d.size, i + 1.0), d, s=36, zorder=3,
                           color=controller_color(names[i]) or "#999999",
                           edgecolors="black", linewidths=0.7)
                for v in d:
                    ax.annotate(f"{v:.3g}", (i + 1.0, float(v)), xytext=(7, 0),
                                textcoords="offset points", va="center", fontsize=7)
            elif d.size == 0:
                ax.text(i + 1.0, 0.5, "no value", transform=ax.get_xaxis_transform(),
                        ha="center", va="center", fontsize=8, color="#6c757d")
        ax.set_xlim(0.4, len(names) + 0.6)
        ax.set_xticks(range(1, len(names) + 1))
        ax.set_xticklabels([f"{n.upper()}\n{_rate(columns[n]['failed'])} failed"
                            for n in names], fontsize=8)
        ax.set_title(label, y=1.0)
        if log_axis and any(d.size and d.min() > 0 for d in data):
            ax.set_yscale("log")
        ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle(title + "\nboxes: quartiles; whiskers: 1.5 IQR; fewer than 5 values: the "
                 "points; diverged runs are not drawn (settling: settled runs only)", fontsize=9)
    fit_grid(fig, [list(axes)])
    return save_figure(fig, path)


def _rate(flags: np.ndarray) -> str:
    return f"{100 * flags.mean():.1f} %" if flags.size else "—"

