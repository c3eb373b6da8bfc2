"""Bad identification data: one clear error, nothing written; on the thesis arm, UR5 and
Panda."""

from __future__ import annotations

import numpy as np
import pytest

from _identify import ARMS, excite_run, read, rewrite, robot
from arm3dof.exceptions import ConfigError
from arm3dof.identify.run import run_identify


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    return {name: excite_run(name, root / name) for name in ARMS}


def _drop_joint(h, rows, joint):
    keep = [i for i, c in enumerate(h) if c not in (f"q_{joint}", f"v_{joint}", f"u_{joint}")]
    return [h[i] for i in keep], [[r[i] for i in keep] for r in rows]


def _extra_joint(h, rows):
    return h + ["q_ghost", "v_ghost", "u_ghost"], [r + ["0.0", "0.0", "0.0"] for r in rows]


def _set(h, rows, column, row, value):
    i = h.index(column)
    rows = [list(r) for r in rows]
    rows[row][i] = value
    return h, rows


def _swap_times(h, rows):
    rows = [list(r) for r in rows]
    i = h.index("t")
    rows[10][i], rows[11][i] = rows[11][i], rows[10][i]
    return h, rows


def _stretch(h, rows):
    rows = [list(r) for r in rows]
    i = h.index("t")
    for r in rows[200:]:
        r[i] = repr(float(r[i]) + 0.005)
    return h, rows


def _freeze(h, rows, joint):
    """Joint held still: its position constant, speed and acceleration zero."""
    rows = [list(r) for r in rows]
    iq, iv = h.index(f"q_{joint}"), h.index(f"v_{joint}")
    for r in rows:
        r[iq], r[iv] = rows[0][iq], "0.0"
    return h, rows


CASES = {
    "missing joint": (lambda j: lambda h, r: _drop_joint(h, r, j), "missing column"),
    "extra joint": (lambda j: _extra_joint, "ghost"),
    "nan": (lambda j: lambda h, r: _set(h, r, f"u_{j}", 40, "nan"), "not finite"),
    "text": (lambda j: lambda h, r: _set(h, r, f"q_{j}", 41, "abc"), "not finite"),
    "non-monotone time": (lambda j: _swap_times, "does not increase"),
    "non-uniform step": (lambda j: _stretch, "not uniform"),
    "too few samples": (lambda j: lambda h, r: (h, r[:30]), "at least"),
    "rank-deficient": (lambda j: lambda h, r: _freeze(h, r, j), "do not excite"),
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("name", ARMS)
def test_bad_data_is_refused_and_nothing_written(runs, tmp_path, name, case):
    make, words = CASES[case]
    r = robot(name)
    joint = r.joint_names[-1]
    bad = rewrite(runs[name] / "trajectory.csv", make(joint), tmp_path / "bad.csv")
    out = tmp_path / "out"
    with pytest.raises(ConfigError) as info:
        run_identify(r, bad, out)
    message = str(info.value)
    assert words in message and "\n" not in message
    if case == "rank-deficient":
        assert joint in message  # names the joint that did not move
    if case == "missing joint":
        assert f"q_{joint}" in message
    assert not out.exists()


@pytest.mark.parametrize("name", ARMS)
def test_options_out_of_range_are_refused(runs, tmp_path, name):
    r = robot(name)
    for opts, words in (({"cutoff": 80.0}, "Nyquist"), ({"cutoff": 0.0}, "Nyquist"),
                        ({"min_speed": -1.0}, "min_speed"), ({"velocity": "x"}, "velocity")):
        with pytest.raises(ConfigError, match=words):
            run_identify(r, runs[name], tmp_path / "out", **opts)
        assert not (tmp_path / "out").exists()


def test_velocity_can_be_differentiated_without_v_columns(runs, tmp_path):
    r = robot("arm3dof")
    h, rows = read(runs["arm3dof"] / "trajectory.csv")
    no_v = rewrite(runs["arm3dof"] / "trajectory.csv",
                   lambda h, rows: ([c for c in h if not c.startswith("v_")],
                                    [[x for c, x in zip(h, row, strict=True)
                                      if not c.startswith("v_")] for row in rows]),
                   tmp_path / "no_v.csv")
    with pytest.raises(ConfigError, match="missing column"):
        run_identify(r, no_v, tmp_path / "a")
    res = run_identify(r, no_v, tmp_path / "b", velocity="differentiate")
    assert np.all(res.rel_rms[1:] < 0.05)
