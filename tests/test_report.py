"""The HTML report of a run directory (:mod:`arm3dof.report`).

The run directories are real: ``arm3dof run step --controller pid,smc,stsmc --viz html
--duration 2`` (built once for the module), a short ``sine`` run and a tiny ``tune``. The
browser test opens the report in Debian's headless Chromium with Playwright (skipped when
either is missing) and saves ``test-artifacts/report.png``.
"""

from __future__ import annotations

import base64
import io
import json
import math
import re
import shutil
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from arm3dof.cli import main
from arm3dof.exceptions import ConfigError
from arm3dof.presets import get_preset
from arm3dof.report import build_report_html, write_report
from arm3dof.viz.scene import find_external_references, scene_time_range

#: The thesis's step figures: controller -> metric -> per joint (its preset).
THESIS_STEP = {n: c.reported["step"] for n, c in get_preset("thesis").controllers.items()
               if "step" in c.reported}

#: Decimals of the metrics table columns (run value; the thesis column has the same).
STEP_DIGITS = {"rise_time": 4, "settling_time": 4, "overshoot": 3, "undershoot": 3}
EFFORT_DIGITS = {"iae": 4, "peak_torque": 2, "chattering": 1}
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
DURATION = 2.0


# --------------------------------------------------------------------------- helpers


class Page(HTMLParser):
    """The parts of a report the tests look at: tables, headings, attributes, <details>."""

    def __init__(self, text: str) -> None:
        super().__init__(convert_charrefs=True)
        self.tables: list[dict[str, Any]] = []  # {"class": ..., "rows": [[cell text]]}
        self.h3: list[str] = []
        self.attrs: list[tuple[str, str, str]] = []  # (tag, attribute, value)
        self.images: list[dict[str, str]] = []
        self.iframes: list[dict[str, str]] = []
        self.details: list[tuple[str, str]] = []  # (summary, pre text)
        self._table: dict[str, Any] | None = None
        self._cell: list[str] | None = None
        self._text: list[str] | None = None
        self._summary: str = ""
        self.feed(text)
        self.close()

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = {k: v or "" for k, v in attrs}
        for k, v in a.items():
            self.attrs.append((tag, k, v))
        if tag == "table":
            self._table = {"class": a.get("class", ""), "rows": []}
        elif tag == "tr" and self._table is not None:
            self._table["rows"].append([])
        elif tag in ("td", "th") and self._table is not None:
            self._cell = []
        elif tag in ("h3", "summary", "pre"):
            self._text = []
        elif tag == "img":
            self.images.append(a)
        elif tag == "iframe":
            self.iframes.append(a)

    def handle_endtag(self, tag: str) -> None:
        if tag in ("td", "th") and self._cell is not None and self._table is not None:
            self._table["rows"][-1].append("".join(self._cell).strip())
            self._cell = None
        elif tag == "table" and self._table is not None:
            self.tables.append(self._table)
            self._table = None
        elif tag == "h3" and self._text is not None:
            self.h3.append("".join(self._text).strip())
            self._text = None
        elif tag == "summary" and self._text is not None:
            self._summary = "".join(self._text).strip()
            self._text = None
        elif tag == "pre" and self._text is not None:
            self.details.append((self._summary, "".join(self._text)))
            self._summary, self._text = "", None

    def handle_data(self, data: str) -> None:
        if self._cell is not None:
            self._cell.append(data)
        if self._text is not None:
            self._text.append(data)

    def metrics_tables(self) -> list[list[list[str]]]:
        return [t["rows"] for t in self.tables if "metrics" in t["class"].split()]


def matches(cell: str, value: float | None, digits: int) -> bool:
    """A table cell shows ``value`` rounded to ``digits`` decimals (— for NaN)."""
    if value is None or math.isnan(value):
        return cell == "—"
    return abs(float(cell) - value) <= 0.5 * 10.0**-digits + 1e-9


def copy_run(src: Path, dst: Path, **manifest_changes: Any) -> Path:
    """metrics.json and manifest.json of ``src`` in ``dst``, top-level manifest keys changed."""
    dst.mkdir(parents=True)
    shutil.copy(src / "metrics.json", dst / "metrics.json")
    manifest = json.loads((src / "manifest.json").read_text())
    for key, value in manifest_changes.items():
        if isinstance(value, dict):
            manifest[key] = {**manifest[key], **value}
        else:
            manifest[key] = value
    (dst / "manifest.json").write_text(json.dumps(manifest))
    return dst


# --------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def step_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The run directory of ``arm3dof run step --controller pid,smc,stsmc --viz html
    --duration 2`` (the thesis's three laws: its Tables 5.3–5.15 give each a thesis column)."""
    out = tmp_path_factory.mktemp("report") / "run"
    assert main(["run", "step", "--controller", "pid,smc,stsmc", "--viz", "html", "--out",
                 str(out),
                 "--duration", str(DURATION)]) == 0
    return out


@pytest.fixture(scope="module")
def step_report(step_run: Path) -> Path:
    return write_report(step_run)


@pytest.fixture(scope="module")
def step_page(step_report: Path) -> Page:
    return Page(step_report.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def step_metrics(step_run: Path) -> dict[str, Any]:
    return json.loads((step_run / "metrics.json").read_text())


@pytest.fixture(scope="module")
def sine_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("report") / "sine"
    assert main(["run", "sine", "--controller", "stsmc", "--out", str(out),
                 "--duration", "1"]) == 0
    return out


@pytest.fixture(scope="module")
def tune_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("report") / "tune"
    assert main(["tune", "smc", "--swarm", "4", "--iters", "2", "--duration", "1", "--plots",
                 "--out", str(out)]) == 0
    return out


# --------------------------------------------------------------------------- unit tests


def test_written_atomically_to_the_default_path(step_run: Path, step_report: Path) -> None:
    assert step_report == step_run / "report.html"
    assert step_report.stat().st_size > 100_000
    assert [p.name for p in step_run.iterdir() if p.name.startswith(".")] == []  # no temp left
    text = step_report.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>") and text.rstrip().endswith("</html>")
    assert build_report_html(step_run) == text  # deterministic


def test_out_argument(step_run: Path, tmp_path: Path) -> None:
    out = write_report(step_run, tmp_path / "mail" / "step.html")
    assert out == tmp_path / "mail" / "step.html" and out.is_file()
    assert write_report(step_run, tmp_path / "mail") == tmp_path / "mail" / "report.html"
    assert out.read_bytes() == (tmp_path / "mail" / "report.html").read_bytes()


def test_title_and_summary(step_report: Path) -> None:
    text = step_report.read_text(encoding="utf-8")
    title = re.search(r"<title>(.*?)</title>", text, re.S)
    assert title is not None and "step" in title.group(1) and "arm3dof" in title.group(1)
    summary = re.search(r'<p class="summary">(.*?)</p>', text, re.S)
    assert summary is not None
    s = summary.group(1)
    assert "Scenario step" in s and "robot arm3dof" in s and "PID, SMC, STSMC" in s
    assert "2 s simulated" in s


def test_every_controller_table_with_the_thesis_values(
    step_page: Page, step_metrics: dict[str, Any]
) -> None:
    assert step_page.h3 == [name.upper() for name in step_metrics]  # one table each
    tables = step_page.metrics_tables()
    assert len(tables) == len(step_metrics) == 3
    for (name, m), rows in zip(step_metrics.items(), tables, strict=True):
        head, sub, body, foot = rows[0], rows[1], rows[2:-1], rows[-1]
        assert head[:5] == ["joint", "rise [s]", "settling [s]", "overshoot [%]",
                            "undershoot [%]"]
        assert head[5:] == ["IAE [rad·s]", "peak |u| [N·m]", "chattering TV(u) [N·m/s]"]
        assert sub == ["run", "thesis"] * 4
        assert [r[0] for r in body] == m["joint_names"]
        for j, row in enumerate(body):
            assert len(row) == 1 + 2 * 4 + 3
            for i, (key, digits) in enumerate(STEP_DIGITS.items()):
                assert matches(row[1 + 2 * i], m["step"][j][key], digits), (name, j, key)
                assert matches(row[2 + 2 * i], THESIS_STEP[name][key][j], digits), (name, j, key)
            for i, (key, digits) in enumerate(EFFORT_DIGITS.items()):
                assert matches(row[9 + i], m[key][j], digits), (name, j, key)
        assert foot[0] == f"cost J (4.25) = {m['cost']:.4f} with w = {m['w']:.3f}"
    # a step run of 2 s does not settle joint 2 with PID: shown as —, and explained
    assert tables[0][3][3] == "—" and math.isnan(step_metrics["pid"]["step"][1]["settling_time"])


def test_summary_table_has_every_cost(step_page: Page, step_metrics: dict[str, Any]) -> None:
    (summary,) = [t["rows"] for t in step_page.tables if "summary-table" in t["class"]]
    assert [r[0] for r in summary[1:]] == ["PID", "SMC", "STSMC"]
    for row, m in zip(summary[1:], step_metrics.values(), strict=True):
        assert matches(row[1], m["cost"], 4) and row[-1] == "ok"


def test_no_thesis_values_for_the_sine_scenario(sine_run: Path) -> None:
    text = write_report(sine_run).read_text(encoding="utf-8")
    page = Page(text)
    (rows,) = page.metrics_tables()
    assert "thesis" not in rows[0] and all(len(r) == 8 for r in rows[1:-1])
    assert "Tables 5.3" not in text
    assert "Scenario sine" in text


@pytest.mark.parametrize(("robot", "thesis"), [("arm3dof-rods", True), ("ur5", False)])
def test_thesis_values_only_for_the_thesis_arms(
    step_run: Path, tmp_path: Path, robot: str, thesis: bool
) -> None:
    run = copy_run(step_run, tmp_path / "run",
                   robot={"name": robot, "preset": "thesis" if thesis else None})
    page = Page(build_report_html(run))
    tables = page.metrics_tables()
    assert len(tables) == 3
    assert all((t[1] == ["run", "thesis"] * 4) is thesis for t in tables)


def test_manifest_records_the_preset_and_its_figures(step_run: Path) -> None:
    """The manifest names the robot's preset and holds each law's reported figures."""
    manifest = json.loads((step_run / "manifest.json").read_text())
    assert manifest["robot"]["preset"] == "thesis" and "thesis_arm" not in manifest["robot"]
    for name, entry in manifest["controllers"].items():
        assert "thesis_step" not in entry
        rec = entry["reported"]
        assert rec["preset"] == "thesis" and rec["scenario"] == "step"
        assert rec["duration"] == 10.0 and rec["label"] == "thesis"
        assert rec["metrics"] == {k: list(v) for k, v in THESIS_STEP[name].items()}


def _previous_version(manifest: dict[str, Any], thesis_arm: bool) -> dict[str, Any]:
    """The manifest as the previous version wrote it: robot.thesis_arm, per-controller
    thesis_step rows (rise, settling, overshoot, undershoot per joint)."""
    old = json.loads(json.dumps(manifest))
    robot = old["robot"]
    del robot["preset"]
    robot["thesis_arm"] = thesis_arm
    for entry in old["controllers"].values():
        rec = entry.pop("reported")
        m = rec["metrics"]
        entry["thesis_step"] = [list(row) for row in zip(
            m["rise_time"], m["settling_time"], m["overshoot"], m["undershoot"], strict=True)]
    return old


@pytest.mark.parametrize("thesis_arm", [True, False])
def test_previous_manifests_are_read(step_run: Path, tmp_path: Path, thesis_arm: bool) -> None:
    """A run directory of the previous version (robot.thesis_arm, thesis_step) gives the
    same metrics tables as the new one (thesis values on the thesis arm only)."""
    manifest = json.loads((step_run / "manifest.json").read_text())
    run = copy_run(step_run, tmp_path / "old")
    (run / "manifest.json").write_text(json.dumps(_previous_version(manifest, thesis_arm)))
    old_tables = Page(build_report_html(run)).metrics_tables()
    new = copy_run(step_run, tmp_path / "new",
                   robot={"preset": "thesis" if thesis_arm else None})
    assert old_tables == Page(build_report_html(new)).metrics_tables()
    assert all((t[1] == ["run", "thesis"] * 4) is thesis_arm for t in old_tables)


def test_reported_figures_only_on_the_nominal_plant(step_run: Path, tmp_path: Path) -> None:
    run = copy_run(step_run, tmp_path / "run")
    manifest = json.loads((run / "manifest.json").read_text())
    manifest["plant"] = {"payload": 1.0, "mass_scale": 1.0, "friction_scale": 1.0}
    (run / "manifest.json").write_text(json.dumps(manifest))
    assert all("thesis" not in t[0] for t in Page(build_report_html(run)).metrics_tables())


def test_thesis_values_only_for_the_step_scenario(step_run: Path, tmp_path: Path) -> None:
    run = copy_run(step_run, tmp_path / "run", scenario={"name": "setpoint"})
    assert all("thesis" not in t[0] for t in Page(build_report_html(run)).metrics_tables())


def test_plots_are_embedded_pngs(step_run: Path, step_page: Page) -> None:
    from PIL import Image

    pngs = sorted(p.name for p in step_run.glob("*.png"))
    assert len(pngs) == 6
    assert sorted(img["alt"] for img in step_page.images) == pngs
    assert step_page.images[0]["alt"] == "overview.png"  # the overview comes first
    for img in step_page.images:
        prefix = "data:image/png;base64,"
        assert img["src"].startswith(prefix)
        data = base64.b64decode(img["src"][len(prefix):], validate=True)
        assert data.startswith(PNG_SIGNATURE)
        assert data == (step_run / img["alt"]).read_bytes()
        with Image.open(io.BytesIO(data)) as im:
            assert im.format == "PNG"
            assert im.size == (int(img["width"]), int(img["height"]))


def test_scene_embedded_unchanged(step_run: Path, step_page: Page) -> None:
    (iframe,) = step_page.iframes
    scene = (step_run / "scene.html").read_text(encoding="utf-8")
    assert iframe["srcdoc"] == scene  # escaped in the attribute, unescaped by the parser
    assert scene_time_range(iframe["srcdoc"]) == (0.0, DURATION)
    assert "src" not in iframe


def test_offline_no_network_reference(step_report: Path, step_page: Page) -> None:
    text = step_report.read_text(encoding="utf-8")
    urls = re.findall(r"https?://[^\s\"'<>&]+", text)
    assert urls  # the scene's inlined JavaScript names the XHTML namespace ...
    assert all(u.startswith("http://www.w3.org/") for u in urls), set(urls)  # ... only
    assert find_external_references(text) == []
    assert "<link" not in text and "@import" not in text and "<script" not in text.lower()
    for tag, attr, value in step_page.attrs:  # the report's own references are local
        if attr in ("src", "href"):
            assert value.startswith(("data:", "#")), (tag, attr, value[:60])


def test_configuration_table_and_raw_manifest(step_run: Path, step_page: Page) -> None:
    manifest = json.loads((step_run / "manifest.json").read_text())
    (config,) = [t["rows"] for t in step_page.tables if "config" in t["class"]]
    cells = {r[0]: r[1] for r in config if len(r) == 2}
    assert cells["urdf_sha256"] == manifest["robot"]["urdf_sha256"]
    assert cells["duration"] == "2.0" and cells["name"] in ("arm3dof", "step")
    assert cells["smc.gains.c"] == json.dumps(manifest["controllers"]["smc"]["gains"]["c"])
    assert cells["command"].startswith("arm3dof run step --controller pid,smc,stsmc")
    raw = dict(step_page.details)
    assert json.loads(raw["manifest.json (raw)"]) == manifest
    assert "metrics.json (raw)" in raw


def test_tuning_run(tune_run: Path) -> None:
    text = write_report(tune_run).read_text(encoding="utf-8")
    page = Page(text)
    assert page.h3[:2] == ["SMC · tuned gains", "SMC · thesis gains"]
    tables = page.metrics_tables()
    assert len(tables) == 2
    assert all(t[1] == ["run", "thesis"] * 4 for t in tables)  # step on the thesis arm
    gains = (tune_run / "gains.toml").read_text()
    assert any(pre == gains for _, pre in page.details)
    # the tuned gains' response over the thesis gains' response, then the convergence
    assert [img["alt"] for img in page.images] == [
        "overview.png", "positions.png", "errors.png", "velocities.png", "torques.png",
        "sliding.png", "convergence.png"]
    assert "PSO tuning of SMC" in text and "PSO history" in text
    assert page.iframes == []


def test_minimal_directory(step_run: Path, tmp_path: Path) -> None:
    run = copy_run(step_run, tmp_path / "bare")
    text = build_report_html(run)
    page = Page(text)
    assert len(page.metrics_tables()) == 3
    assert page.images == [] and page.iframes == [] and 'id="plots"' not in text


def test_errors(tmp_path: Path, step_run: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist.*metrics.json and manifest.json"):
        write_report(tmp_path / "nowhere")
    (tmp_path / "file").write_text("x")
    with pytest.raises(ConfigError, match="not a directory"):
        write_report(tmp_path / "file")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ConfigError, match="has no metrics.json"):
        write_report(empty)
    shutil.copy(step_run / "metrics.json", empty / "metrics.json")
    with pytest.raises(ConfigError, match="has no manifest.json"):
        write_report(empty)
    (empty / "manifest.json").write_text("{}")
    (empty / "metrics.json").write_text("{not json")
    with pytest.raises(ConfigError, match="cannot read it as JSON"):
        write_report(empty)
    (empty / "metrics.json").write_text("[1, 2]")
    with pytest.raises(ConfigError, match="expected a JSON object mapping controller names"):
        write_report(empty)
    (empty / "metrics.json").write_text('{"pid": {"cost": 1.0}}')
    with pytest.raises(ConfigError, match="per-joint step metrics"):
        write_report(empty)
    assert not (empty / "report.html").exists()


# --------------------------------------------------------------------------- browser

from test_browser import ARTIFACTS, browser  # noqa: E402, F401, F811 - one launch recipe

LOCAL_SCHEMES = ("file:", "data:", "about:srcdoc", "blob:")




def _pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def _next_frames(frame: Any) -> None:
    frame.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


@pytest.mark.browser
def test_report_in_chromium(browser: Any, step_report: Path) -> None:  # noqa: F811
    errors: list[str] = []
    requests: list[str] = []
    page = browser.new_page(viewport={"width": 1200, "height": 900})
    page.on("console", lambda m: m.type == "error" and errors.append(m.text))
    page.on("pageerror", lambda e: errors.append(f"page error: {e}"))
    page.on("requestfailed", lambda r: errors.append(f"failed: {r.url[:100]}"))
    page.on("request", lambda r: requests.append(r.url))
    try:
        page.goto(step_report.resolve().as_uri())
        # every embedded figure decodes in the browser
        assert page.evaluate("Array.from(document.images).map(i => i.complete && "
                             "i.naturalWidth > 0)") == [True] * 6
        # the embedded scene loads and animates the run's time range
        page.wait_for_function("document.querySelector('iframe.scene').contentWindow"
                               ".arm3dofScene?.ready === true", timeout=60_000)
        (frame,) = [f for f in page.frames if f.url == "about:srcdoc"]
        info = frame.evaluate("() => ({duration: viewer.animator.duration, "
                              "t0: arm3dofScene.t0, t1: arm3dofScene.t1, "
                              "errors: arm3dofScene.errors})")
        assert info["duration"] == pytest.approx(DURATION, abs=1e-4)
        assert (info["t0"], info["t1"]) == (0.0, DURATION) and info["errors"] == 0

        # the canvas shows the arms: the scene at the end of the run, with and without them
        iframe = page.locator("iframe.scene")
        iframe.scroll_into_view_if_needed()
        frame.evaluate("(t) => { const a = viewer.animator; a.pause(); a.seek(t);"
                       " a.display_progress(t); viewer.render(); }", DURATION)
        _next_frames(frame)
        shown = _pixels(iframe.screenshot())
        frame.evaluate("() => { viewer.scene_tree.find(['meshcat', 'arms']).object.visible ="
                       " false; viewer.render(); }")
        _next_frames(frame)
        empty = _pixels(iframe.screenshot())
        frame.evaluate("() => { viewer.scene_tree.find(['meshcat', 'arms']).object.visible ="
                       " true; viewer.render(); }")
        _next_frames(frame)
        assert float(np.mean(np.abs(shown - empty).max(axis=2) > 24)) > 0.01
        assert np.unique(shown.reshape(-1, 3), axis=0).shape[0] > 50  # shaded, not flat
        assert "t = 2.00 s" in frame.evaluate(
            "document.getElementById('arm3dof-time').textContent")

        ARTIFACTS.mkdir(exist_ok=True)
        page.evaluate("window.scrollTo(0, 0)")
        page.screenshot(path=str(ARTIFACTS / "report.png"), full_page=True)

        assert errors == [], errors
        foreign = [u for u in requests if not u.startswith(LOCAL_SCHEMES)]
        assert foreign == [], foreign
        files = [u for u in requests if u.startswith("file:")]
        assert files == [step_report.resolve().as_uri()], files  # the report, nothing else
    finally:
        page.close()
