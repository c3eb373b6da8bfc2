"""Tests of the figure set (arm3dof.viz.plots) on synthetic SimResults."""

from __future__ import annotations

import dataclasses
import struct
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.figure import Figure

from arm3dof.simulate.result import SimResult
from arm3dof.viz import plots

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def make_result(controller: str = "PID", n: int = 3, *, tau: float = 0.3, batch: int = 1,
                with_s: bool | None = None, diverge_at: float | None = None,
                scenario: str = "step", T: int = 1001, h: float = 0.01) -> SimResult:
    """Exponential step responses from [5, 1, 1, ...] to [6, 2, 3, ...] over (T-1)·h s."""
    t = np.arange(T) * h
    q0 = np.array([5.0, 1.0, 1.0, 0.5, -0.5, 0.2, 0.0, 1.5][:n] + [0.0] * max(0, n - 8))
    qr = q0 + np.array([1.0, 1.0, 2.0, 0.5, 1.0, -0.5, 0.3, 0.7][:n] + [1.0] * max(0, n - 8))
    taus = tau * (1.0 + 0.3 * np.arange(n))
    decay = np.exp(-t[:, None] / taus[None, :])  # (T, n)
    q1 = qr + (q0 - qr) * decay
    v1 = -(q0 - qr) / taus * decay
    q = np.repeat(q1[None], batch, axis=0)
    v = np.repeat(v1[None], batch, axis=0)
    u = 10.0 * (qr - q) - 2.0 * v + 0.5 * np.sin(20 * t)[None, :, None]
    q_ref = np.repeat(qr[None], T, axis=0)
    e = q - q_ref[None]
    c = 5.0
    if with_s is None:
        with_s = controller != "PID"
    s = c * e + v if with_s else None
    diverged = np.zeros(batch, dtype=bool)
    diverged_at = np.full(batch, np.nan)
    if diverge_at is not None:
        k = int(round(diverge_at / h))
        q = q.copy()
        q[0, k:] = np.nan
        u[0, k:] = np.inf
        diverged[0] = True
        diverged_at[0] = diverge_at
    return SimResult(
        t=t, q=q, v=v, u=u, q_ref=q_ref, v_ref=np.zeros((T, n)), a_ref=np.zeros((T, n)),
        e=e, s=s, diverged=diverged, diverged_at=diverged_at,
        joint_names=tuple(f"joint{j + 1}" for j in range(n)), controller=controller,
        scenario=scenario, h=h,
    )


def three(n: int = 3, **kw) -> dict[str, SimResult]:
    return {
        "PID": make_result("PID", n, tau=0.4, **kw),
        "SMC": make_result("SMC", n, tau=0.25, **kw),
        "STSMC": make_result("STSMC", n, tau=0.15, **kw),
    }


@pytest.fixture(autouse=True)
def no_pyplot_leak():
    before = set(plt.get_fignums())
    yield
    assert set(plt.get_fignums()) == before == set()


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


# ----------------------------------------------------------------------------- per joint


@pytest.mark.parametrize("fn, unit, has_ref", [
    (plots.plot_positions, "[rad]", True),
    (plots.plot_velocities, "[rad/s]", True),
    (plots.plot_torques, "[N·m]", False),
    (plots.plot_errors, "[rad]", False),
])
def test_per_joint_axes_and_lines(fn, unit, has_ref):
    runs = three()
    fig = fn(runs)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 3
    for ax, name in zip(fig.axes, ("joint1", "joint2", "joint3"), strict=True):
        assert len(ax.lines) == 3 + int(has_ref)
        assert unit in ax.get_ylabel()
        assert name in ax.get_title()
        labels = [ln.get_label() for ln in ax.lines]
        assert {"PID", "SMC", "STSMC"} <= set(labels)
        assert ("reference" in labels) == has_ref
    assert any("[s]" in ax.get_xlabel() for ax in fig.axes)
    legend_texts = {t.get_text() for leg in fig.legends for t in leg.get_texts()}
    assert {"PID", "SMC", "STSMC"} <= legend_texts


def test_reference_is_dashed_and_data_matches():
    runs = three()
    fig = plots.plot_positions(runs)
    ax = fig.axes[2]
    ref = next(ln for ln in ax.lines if ln.get_label() == "reference")
    assert ref.get_linestyle() == "--"
    np.testing.assert_allclose(ref.get_ydata(), runs["PID"].q_ref[:, 2])
    smc = next(ln for ln in ax.lines if ln.get_label() == "SMC")
    np.testing.assert_allclose(smc.get_ydata(), runs["SMC"].q[0, :, 2])


def test_consistent_controller_colours():
    runs = three()
    a = plots.plot_positions(runs)
    b = plots.plot_torques({"STSMC": runs["STSMC"], "PID": runs["PID"]})
    col = {ln.get_label(): ln.get_color() for ln in a.axes[0].lines}
    colb = {ln.get_label(): ln.get_color() for ln in b.axes[0].lines}
    assert col["PID"] == colb["PID"] == plots.CONTROLLER_COLORS["PID"]
    assert col["STSMC"] == colb["STSMC"] == plots.CONTROLLER_COLORS["STSMC"]
    assert col["SMC"] == plots.CONTROLLER_COLORS["SMC"]
    assert len({col["PID"], col["SMC"], col["STSMC"]}) == 3


def test_colour_from_controller_field_and_unknown_labels():
    runs = {"tuned": make_result("STSMC"), "a": make_result("foo"), "b": make_result("bar")}
    fig = plots.plot_errors(runs)
    col = {ln.get_label(): ln.get_color() for ln in fig.axes[0].lines}
    assert col["tuned"] == plots.CONTROLLER_COLORS["STSMC"]
    assert len(set(col.values())) == 3
    assert plots.controller_color("stsmc") == plots.CONTROLLER_COLORS["STSMC"]
    assert plots.controller_color("SMC (sign)") == plots.CONTROLLER_COLORS["SMC"]
    assert plots.controller_color("unknown") is None


def test_single_result_and_joint_selection():
    res = make_result("SMC", batch=4)
    fig = plots.plot_positions(res, joint="joint2", run_index=3)
    assert len(fig.axes) == 1
    assert fig.axes[0].get_title() == "joint2"
    assert len(fig.axes[0].lines) == 2
    fig = plots.plot_velocities(res, joint=[0, 2])
    assert [ax.get_title() for ax in fig.axes] == ["joint1", "joint3"]
    with pytest.raises(ValueError):
        plots.plot_positions(res, joint="elbow")
    with pytest.raises(IndexError):
        plots.plot_positions(res, run_index=4)
    with pytest.raises(ValueError):
        plots.plot_positions({})


def test_sliding_skips_pid():
    fig = plots.plot_sliding(three())
    assert len(fig.axes) == 3
    for ax in fig.axes:
        assert sorted(ln.get_label() for ln in ax.lines) == ["SMC", "STSMC"]
        assert "[rad/s]" in ax.get_ylabel()
    with pytest.raises(ValueError):
        plots.plot_sliding({"PID": make_result("PID")})


def test_diverged_run_is_cut_and_noted():
    runs = three()
    runs["PID"] = make_result("PID", tau=0.4, diverge_at=3.0)
    fig = plots.plot_torques(runs)
    line = next(ln for ln in fig.axes[0].lines if ln.get_label().startswith("PID"))
    assert "diverged at 3 s" in line.get_label()
    assert np.max(line.get_xdata()) <= 3.0 + 1e-9
    assert len(line.get_xdata()) < len(runs["PID"].t)
    assert line.get_marker() == "x"
    legend_texts = {t.get_text() for leg in fig.legends for t in leg.get_texts()}
    assert any("diverged" in s for s in legend_texts)
    # other runs are not cut
    smc = next(ln for ln in fig.axes[0].lines if ln.get_label() == "SMC")
    assert len(smc.get_xdata()) == len(runs["SMC"].t)


def test_different_references_drawn_separately():
    a = make_result("PID")
    b = make_result("SMC", T=501)
    fig = plots.plot_positions({"PID": a, "SMC": b})
    labels = [ln.get_label() for ln in fig.axes[0].lines]
    assert sum(lab.startswith("reference") for lab in labels) == 2


def test_mismatched_joint_counts_rejected():
    with pytest.raises(ValueError, match="joints"):
        plots.plot_positions({"PID": make_result("PID", 3), "SMC": make_result("SMC", 2)})


@pytest.mark.parametrize("n", [1, 2, 4, 7, 9])
def test_any_number_of_joints(n):
    runs = three(n)
    for fn in (plots.plot_positions, plots.plot_torques, plots.plot_velocities,
               plots.plot_errors, plots.plot_sliding):
        fig = fn(runs)
        assert len(fig.axes) == n
        assert {ax.get_title() for ax in fig.axes} == {f"joint{j + 1}" for j in range(n)}
        # every column's bottom-most axes is labelled with time
        ncols = min(n, 3)
        bottoms = fig.axes[-ncols:]
        assert all("[s]" in ax.get_xlabel() for ax in bottoms)
    fig = plots.plot_overview(runs)
    assert len(fig.axes) == 3 * n


# ----------------------------------------------------------------------------- overview


def test_overview_grid():
    runs = three()
    fig = plots.plot_overview(runs)
    assert len(fig.axes) == 9
    pos, tor, err = fig.axes[0:3], fig.axes[3:6], fig.axes[6:9]
    for ax in pos:
        assert len(ax.lines) == 4
    for ax in tor + err:
        assert len(ax.lines) == 3
    assert [ax.get_title() for ax in pos] == ["joint1", "joint2", "joint3"]
    assert "[rad]" in pos[0].get_ylabel()
    assert "[N·m]" in tor[0].get_ylabel()
    assert "[rad]" in err[0].get_ylabel()
    assert all("[s]" in ax.get_xlabel() for ax in err)


# ----------------------------------------------------------------------------- convergence


def test_convergence_log_and_linear():
    fig = plots.plot_convergence([500.0, 120.0, 40.0, 9.0, 8.5, 8.5], title="STSMC tuning")
    ax = fig.axes[0]
    assert len(fig.axes) == 1 and len(ax.lines) == 1
    assert ax.get_yscale() == "log"
    assert ax.get_title() == "STSMC tuning"
    assert "iteration" in ax.get_xlabel()
    np.testing.assert_allclose(ax.lines[0].get_xdata(), np.arange(1, 7))

    fig = plots.plot_convergence([12.0, 11.0, 10.5, 10.4])
    assert fig.axes[0].get_yscale() == "linear"

    fig = plots.plot_convergence({"PID": [30, 20, 15], "SMC": [40, 10, 2], "STSMC": [9, 3, 1]})
    ax = fig.axes[0]
    assert len(ax.lines) == 3
    assert ax.get_yscale() == "log"
    col = {ln.get_label(): ln.get_color() for ln in ax.lines}
    assert col["SMC"] == plots.CONTROLLER_COLORS["SMC"]
    assert ax.get_legend() is not None

    with pytest.raises(ValueError):
        plots.plot_convergence([])


# ----------------------------------------------------------------------------- writing


def test_write_figure_set(tmp_path: Path):
    out = tmp_path / "figs"
    paths = plots.write_figure_set(three(), out, prefix="step_")
    names = [p.name for p in paths]
    assert names == ["step_positions.png", "step_torques.png", "step_velocities.png",
                     "step_errors.png", "step_sliding.png", "step_overview.png"]
    for p in paths:
        assert p.parent == out and p.is_file()
        size = p.stat().st_size
        assert 5_000 < size < 300_000, (p.name, size)
        w, h = png_size(p)
        assert 300 < w < 3000 and 200 < h < 2000
    assert sorted(out.iterdir()) == sorted(paths)  # no temp files left


def test_write_figure_set_without_sliding(tmp_path: Path):
    paths = plots.write_figure_set({"PID": make_result("PID")}, tmp_path)
    assert [p.name for p in paths] == ["positions.png", "torques.png", "velocities.png",
                                       "errors.png", "overview.png"]


@pytest.mark.parametrize("n", [1, 7])
def test_write_figure_set_n_joints(tmp_path: Path, n: int):
    runs = three(n)
    runs["PID"] = make_result("PID", n, diverge_at=2.5)
    paths = plots.write_figure_set(runs, tmp_path)
    for p in paths:  # the insets draw every line twice; this data's 20 rad/s ripple is dense
        assert p.stat().st_size < 450_000
        png_size(p)


def test_save_figure_overwrites_atomically(tmp_path: Path):
    dest = tmp_path / "a.png"
    dest.write_bytes(b"old")
    fig = plots.plot_convergence([3.0, 2.0, 1.0])
    assert plots.save_figure(fig, dest) == dest
    assert dest.read_bytes()[:8] == PNG_SIGNATURE
    assert list(tmp_path.iterdir()) == [dest]
    svg = plots.save_figure(fig, tmp_path / "a.svg")
    assert b"<svg" in svg.read_bytes()[:2000]


@pytest.mark.parametrize("partial", [False, True])
def test_interrupted_write_leaves_nothing(tmp_path: Path, monkeypatch, partial: bool):
    """Interrupted while the first figure is drawn, or once its bytes are in the
    temporary file (before the rename): nothing is left."""
    def boom(*args, **kwargs):
        raise KeyboardInterrupt("interrupted")

    if partial:
        monkeypatch.setattr("arm3dof.outputs.atomic.os.fsync", boom)
    else:
        monkeypatch.setattr("arm3dof.viz.plots.raster.draw_png", boom)
    with pytest.raises(KeyboardInterrupt):
        plots.write_figure_set(three(), tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_interrupted_overwrite_keeps_old_file(tmp_path: Path, monkeypatch):
    dest = tmp_path / "positions.png"
    dest.write_bytes(b"old")

    def boom(self, *args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(Figure, "savefig", boom)
    with pytest.raises(OSError):
        plots.save_figure(plots.plot_positions(three()), dest)
    assert dest.read_bytes() == b"old"
    assert list(tmp_path.iterdir()) == [dest]


def test_written_file_respects_umask(tmp_path: Path):
    import os

    old = os.umask(0o022)
    try:
        p = plots.save_figure(plots.plot_convergence([2.0, 1.0]), tmp_path / "c.png")
    finally:
        os.umask(old)
    assert p.stat().st_mode & 0o777 == 0o644


def test_diverged_run_does_not_squash_the_others():
    runs = three()
    bad = make_result("PID", tau=0.4, diverge_at=3.0)
    u = np.array(bad.u)
    u[0, 200:300] = np.geomspace(1.0, 1e9, 100)[:, None]  # blows up before t = 3 s
    runs["PID"] = dataclasses.replace(bad, u=u)
    fig = plots.plot_torques(runs)
    lo, hi = fig.axes[0].get_ylim()
    others = np.concatenate([runs[k].u[0, :, 0] for k in ("SMC", "STSMC")])
    span = others.max() - others.min()
    assert hi < others.max() + 1.2 * span and lo > others.min() - 1.2 * span
    # without other runs the diverged one sets the limits itself
    fig = plots.plot_torques({"PID": runs["PID"]})
    assert fig.axes[0].get_ylim()[1] > 1e8
