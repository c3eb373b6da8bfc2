"""Results in notebooks and pandas: SimResult.to_frame() (pandas optional), the _repr_html_
of a result, of its metrics and of an experiment, and step_info without a target."""

from __future__ import annotations

import builtins
import dataclasses
import html.parser

import numpy as np
import pytest

from arm3dof.analysis.metrics import run_metrics, step_info
from arm3dof.report.notebook import experiment_html
from arm3dof.util.htmltable import html_table
from test_plots import make_result


class _Checker(html.parser.HTMLParser):
    """Counts tags and checks they nest (a small well-formedness check)."""

    VOID = {"br", "img", "meta", "hr", "input"}

    def __init__(self) -> None:
        super().__init__()
        self.stack: list[str] = []
        self.count: dict[str, int] = {}
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.count[tag] = self.count.get(tag, 0) + 1
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        assert self.stack and self.stack[-1] == tag, (tag, self.stack)
        self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)


def parse(markup: str) -> _Checker:
    c = _Checker()
    c.feed(markup)
    c.close()
    assert c.stack == []
    return c


# ----------------------------------------------------------------------------- to_frame


def test_to_frame_is_tidy():
    pd = pytest.importorskip("pandas")
    res = make_result("SMC", batch=2, T=11)
    lim = dataclasses.replace(res, torque_limit=np.array([1.0, 2.0, 3.0]))
    df = lim.to_frame()
    assert isinstance(df, pd.DataFrame)
    assert len(df) == 2 * 11 * 3
    assert list(df.columns) == ["controller", "scenario", "run", "t", "joint", "q", "v", "u",
                                "q_ref", "v_ref", "a_ref", "e", "s"]
    assert list(df["joint"].cat.categories) == ["joint1", "joint2", "joint3"]
    row = df[(df.run == 1) & (df.joint == "joint3")].iloc[4]
    assert row.t == pytest.approx(res.t[4])
    assert row.q == pytest.approx(res.q[1, 4, 2]) and row.u == pytest.approx(res.u[1, 4, 2])
    assert row.q_ref == pytest.approx(res.q_ref[4, 2]) and row.s == pytest.approx(res.s[1, 4, 2])
    assert set(df.controller) == {"SMC"} and set(df.scenario) == {"step"}
    assert df.attrs["torque_limit"] == [1.0, 2.0, 3.0] and df.attrs["h"] == 0.01
    assert df.attrs["diverged"] == [False, False]
    # several results stack into one table
    both = pd.concat([make_result("PID", T=11).to_frame(), make_result("SMC", T=11).to_frame()])
    assert "s" in both.columns and both[both.controller == "PID"]["s"].isna().all()
    pivot = df[df.run == 0].pivot(index="t", columns="joint", values="q")
    assert np.allclose(pivot.to_numpy(), res.q[0])


def test_to_frame_without_pandas(monkeypatch):
    real = builtins.__import__

    def no_pandas(name, *args, **kwargs):
        if name == "pandas" or name.startswith("pandas."):
            raise ImportError("No module named 'pandas'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pandas)
    with pytest.raises(ImportError, match="pip install pandas"):
        make_result("PID", T=5).to_frame()


# ----------------------------------------------------------------------------- _repr_html_


def test_result_repr_html():
    res = make_result("STSMC", batch=2, diverge_at=3.0)
    markup = res._repr_html_()
    doc = parse(markup)
    assert doc.count["table"] == 1 and doc.count["tr"] == 1 + 3  # header + one row per joint
    text = "".join(doc.text)
    assert "STSMC · step" in text and "joint2" in text and "peak |u| [N·m]" in text
    assert "2 run(s) × 1001 samples" in text and "run 0 at 3 s" in text
    assert "to_frame()" in text
    assert f"{res.q_ref[-1, 1]:.4f}" in text
    assert markup == res._repr_html_()  # deterministic


def test_metrics_repr_html():
    m = run_metrics(make_result("SMC"))
    doc = parse(m._repr_html_())
    assert doc.count["tr"] == 1 + 3
    text = "".join(doc.text)
    assert "settling [s]" in text and "cost J (4.25)" in text
    assert f"{m.step[0].settling_time:.4f}" in text


def test_experiment_html_and_escaping():
    class Spec:
        @staticmethod
        def display_name() -> str:
            return "Super <twisting>"

    class Exp:
        metrics = {"stsmc": run_metrics(make_result("STSMC"))}
        controllers = {"stsmc": Spec}
        robot = type("R", (), {"name": "arm3dof"})()
        scenario = type("S", (), {"name": "step"})()

    markup = experiment_html(Exp())
    parse(markup)
    assert "Super &lt;twisting&gt;" in markup and "<twisting>" not in markup
    assert "step · arm3dof" in markup and markup.count("<table>") == 2
    table = html_table("t", ["a", "b"], [["x", (float("nan"), 2)], [(1.5, 1), "<y>"]])
    assert "—" in table and "&lt;y&gt;" in table and "<th style=\"text-align:left\">1.5</th>" \
        in table


# ----------------------------------------------------------------------------- step_info


def test_step_info_infers_the_final_value():
    t = np.linspace(0.0, 10.0, 2001)
    y = 2.0 + 3.0 * (1.0 - np.exp(-t / 0.5))  # from 2 to ~5 (5 - 3e-9 at the end)
    inferred = step_info(t, y)
    given = step_info(t, y, float(y[-1]))
    assert inferred == given
    assert inferred.settling_time == pytest.approx(0.5 * np.log(50.0), rel=1e-3)
    assert inferred.rise_time == pytest.approx(0.5 * np.log(9.0), rel=1e-3)
    assert step_info(t, y, 5.0).settling_time == pytest.approx(inferred.settling_time, rel=1e-3)
    # a response still moving at the end is measured against where it ended
    ramp = step_info(t, t)
    assert ramp.rise_time == pytest.approx(8.0, rel=1e-3) and ramp.overshoot == 0.0
    with pytest.raises(ValueError, match="same non-zero length"):
        step_info(t, y[:-1])
