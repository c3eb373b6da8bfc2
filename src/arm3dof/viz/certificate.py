"""The k1–k2 plane of a super-twisting certificate, one figure per joint: the region of
each stability condition for the joint's estimated bound ``L`` and input gain ``b̲``
(:mod:`arm3dof.studies.certify`), and the gains checked (and others to compare).

Each condition is a region of the normalised plane ``α = b̲ k1/√L``, ``β = b̲ k2/L``
(:mod:`arm3dof.theory.supertwisting`); its boundary ``α_min(β)`` is found by bisection on ``α``
and drawn in the law's units, ``k1 = α √L / b̲``, ``k2 = β L / b̲``, on log axes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..theory.supertwisting import CONDITIONS, half_turn_ratio
from .plots import save_figure

if TYPE_CHECKING:  # the study's result types, for annotations only (viz sits below studies)
    from ..studies.certify import Certificate, JointCertificate

__all__ = ["plot_certificate", "write_certificate_figures"]

_STYLES = {"seeber_horn": ("#2ca02c", "-"), "moreno_osorio": ("#1f77b4", "--"),
           "levant_1993": ("#9467bd", ":"), "levant_setting": ("#ff7f0e", "-.")}


def _alpha_min(key: str, beta: float) -> float:
    """The smallest ``α`` inside condition ``key`` at ``β`` (normalised: L = 1), or inf."""
    if beta <= 1.0:
        return math.inf
    if key == "moreno_osorio":  # α² (8β − α²) > 16 below α² = 4β, else β > 1
        return math.sqrt(4 * beta - 4 * math.sqrt(beta * beta - 1))
    if key == "levant_1993":
        return math.sqrt(4 * (beta + 1) / (beta - 1))
    if key == "levant_setting":
        return 1.5 if beta >= 1.1 else math.inf
    lo, hi = 1e-3, 1e3  # the necessary and sufficient boundary: r(α, β) = 1
    if half_turn_ratio(hi, beta) >= 1.0:
        return math.inf
    while hi / lo > 1 + 1e-4:
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if half_turn_ratio(mid, beta) < 1.0 else (mid, hi)
    return hi


def plot_certificate(joint: JointCertificate, marks: Mapping[str, tuple[float, float]],
                     title: str = "") -> Figure:
    """The k1–k2 plane of one joint, with ``marks`` (label -> (k1, k2)) drawn on it."""
    fig = Figure(figsize=(6.4, 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    el, b = joint.bound, joint.b_min
    pts = [*marks.values(), (math.sqrt(el) / b, el / b)]
    xmax = max(p[0] for p in pts) * 100
    betas = np.geomspace(1.0005, 1e4, 80)
    for key, (color, style) in _STYLES.items():
        alphas = np.array([_alpha_min(key, float(x)) for x in betas])
        ok = np.isfinite(alphas)
        k1 = alphas[ok] * math.sqrt(el) / b
        k2 = betas[ok] * el / b
        name = next(c.name for c in CONDITIONS if c.key == key)
        # each region is bounded below by its lowest β (κ2 > L; 1.1 L for the setting)
        k1 = np.concatenate([[xmax], k1])
        k2 = np.concatenate([[k2[0]], k2])
        if key == "seeber_horn":
            ax.fill_betweenx(k2, k1, xmax, color=color, alpha=0.12, lw=0,
                             label="inside the necessary and sufficient region")
        ax.plot(k1, k2, color=color, linestyle=style, label=name)
    ax.plot([1.5 * math.sqrt(el) / b], [1.1 * el / b], marker="D", color=_STYLES[
        "levant_setting"][0], linestyle="none", label="Levant's setting for this L")
    for i, (label, (k1, k2)) in enumerate(marks.items()):
        ax.plot([k1], [k2], marker="*^os"[i % 4], markersize=11 if i == 0 else 8,
                linestyle="none", color="black" if i == 0 else "#d62728", label=label)
    ax.set_xscale("log")
    ax.set_yscale("log")
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    ax.set_xlim(min(xs) / 10, max(xs) * 100)
    ax.set_ylim(min(ys) / 10, max(ys) * 100)
    ax.set_xlabel("k1 [N·m/(rad/s)^½]")
    ax.set_ylabel("k2 [N·m/s]")
    ax.set_title(title or f"{joint.joint}: L = {el:.3g} rad/s³, b = {b:.3g} 1/(kg·m²)",
                 fontsize=9)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=7, loc="lower right")
    return fig


def _plottable(joint: JointCertificate, marks: Mapping[str, tuple[float, float]]) -> bool:
    """Whether the joint's plane can be drawn: a finite positive ``L`` and ``b̲``, and every
    point within what log axes (two decades of margin each way) can show."""
    el, b = joint.bound, joint.b_min
    if not (math.isfinite(el) and math.isfinite(b) and el > 0 and b > 0):
        return False
    values = [v for p in (*marks.values(), (math.sqrt(el) / b, el / b)) for v in p]
    return all(math.isfinite(v) and 1e-290 < v < 1e290 for v in values)


def write_certificate_figures(cert: Certificate, out_dir: str | Path,
                              others: Mapping[str, Mapping[str, list[float]]] | None = None
                              ) -> list[Path]:
    """``certificate_<joint>.png`` per joint: the checked gains (a star) and ``others``
    (label -> gains with the same two names) for comparison. Super-twisting laws only; a
    joint whose numbers a log plane cannot show (a diverged run, gains of 1e300) has none."""
    if cert.kind != "super-twisting":
        return []
    out = Path(out_dir)
    paths = []
    for j, joint in enumerate(cert.joints):
        names = list(joint.gains)
        marks = {f"checked ({cert.controller})": (joint.gains[names[0]], joint.gains[names[1]])}
        for label, g in (others or {}).items():
            vals = [np.asarray(g[n], dtype=float).reshape(-1) for n in names]
            marks[label] = tuple(float(v[j] if v.size > 1 else v[0]) for v in vals)  # type: ignore[assignment]
        if not _plottable(joint, marks):  # a diverged run or gains beyond a log axis
            continue
        title = (f"{cert.robot} · {cert.scenario} · {joint.joint}: L = {joint.bound:.3g} "
                 f"rad/s³ (empirical), b = {joint.b_min:.3g}")
        paths.append(save_figure(plot_certificate(joint, marks, title),
                                 out / f"certificate_{joint.joint}.png"))
    return paths
