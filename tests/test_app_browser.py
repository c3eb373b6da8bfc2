"""The app's page in a real headless Chromium (Debian's ``chromium`` + Playwright, as
tests/test_browser.py): dragging a slider changes the plot and the metrics table; "abc" or a
negative gain in a box gives a message and the server keeps serving; a tune started from
the page completes and loads its gains into the boxes; the 3-D scene shows in its iframe;
the page asks nothing of any other host (it works offline).

Skipped (with the reason) when /usr/bin/chromium, playwright or plotly is missing.
"""

from __future__ import annotations

import json
import urllib.request
from pathlib import Path
from typing import Any

import pytest

from arm3dof.app import make_server
from arm3dof.app.server import plotly_js

pytestmark = pytest.mark.browser

CHROMIUM = Path("/usr/bin/chromium")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
ARTIFACTS = Path(__file__).resolve().parents[1] / "test-artifacts"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory):
    if plotly_js() is None:
        pytest.skip("plotly is not installed (pip install '.[app]')")
    srv = make_server("arm3dof", port=0, runs_dir=tmp_path_factory.mktemp("runs"))
    srv.start()
    try:
        yield srv
    finally:
        srv.shutdown()
        srv.server_close()


@pytest.fixture(scope="module")
def browser():
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} is missing (run scripts/install_browser.sh)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install playwright; no browser download)")
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=str(CHROMIUM), args=FLAGS, headless=True)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture(scope="module")
def page(browser: Any, server: Any):
    """The app opened and drawn once, shared by the tests of this module in their order
    (loading Plotly.js once keeps them fast); records page errors and every request."""
    p = browser.new_page(viewport={"width": 1400, "height": 1000})
    p.errors, p.requests = [], []
    p.on("pageerror", lambda e: p.errors.append(str(e)))
    p.on("request", lambda r: p.requests.append(r.url))
    p.goto(server.url)
    p.wait_for_function("window.appState && window.appState.draws > 0", timeout=60_000)
    try:
        yield p
    finally:
        p.close()


def _settled(page: Any, sims: int) -> None:
    """Wait until more than ``sims`` simulations were drawn and none is in flight."""
    page.wait_for_function(
        f"window.appState.sims > {sims} && !window.appState.busy", timeout=60_000)


def _q_trace(page: Any) -> list[float]:
    return page.evaluate("document.getElementById('plot-q').data[0].y.slice(0, 80)")


def test_dragging_a_slider_changes_the_plot_and_the_table(page, server):
    before_q, before_table = _q_trace(page), page.inner_text("#metrics")
    sims = page.evaluate("window.appState.sims")
    slider = page.locator("#gains input[type=range]").first
    box = slider.bounding_box()
    y = box["y"] + box["height"] / 2
    page.mouse.move(box["x"] + box["width"] * 0.72, y)
    page.mouse.down()
    page.mouse.move(box["x"] + box["width"] * 0.2, y, steps=8)
    page.mouse.up()
    _settled(page, sims)
    assert _q_trace(page) != before_q
    assert page.inner_text("#metrics") != before_table
    assert page.input_value("#gains .num") != "4.2638"
    latency = page.evaluate("window.appState.lastLatency")
    print(f"slider change to a redrawn plot: {latency:.0f} ms")
    assert page.errors == []
    assert all(u.startswith((server.url, "data:", "blob:", "about:")) for u in page.requests)
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "app-slider.png"))


def test_bad_boxes_give_a_message_and_the_server_keeps_serving(page, server):
    box = page.locator("#gains .num").first
    for text, words in (("abc", "not numeric"), ("-1", ">= 0")):
        sims = page.evaluate("window.appState.sims")
        box.fill(text)
        box.press("Enter")
        box.blur()
        page.wait_for_function(
            f"document.getElementById('message').textContent.includes({json.dumps(words)})",
            timeout=30_000)
        assert page.is_visible("#message")
        assert "bad" in (box.get_attribute("class") or "")
        assert page.evaluate("window.appState.sims") == sims  # nothing drawn for it
        with urllib.request.urlopen(server.url + "api/meta", timeout=10) as resp:
            assert resp.status == 200
    sims = page.evaluate("window.appState.sims")
    box.fill("5")
    box.press("Enter")
    box.blur()
    _settled(page, sims)
    assert not page.is_visible("#message")


def test_a_tune_from_the_page_completes_and_loads_its_gains(page):
    page.fill("#swarm", "6")
    page.fill("#iters", "3")
    page.click("#tune-start")
    page.wait_for_function(
        "document.getElementById('tune-status').textContent.includes('tuned gains loaded')",
        timeout=120_000)
    tune = page.evaluate("window.appState.tune")
    assert tune["state"] == "done" and len(tune["history"]) == 3
    first = float(page.locator("#gains .num").first.input_value())
    assert first == pytest.approx(tune["gains"]["k1"][0], rel=1e-5)  # shown to 6 digits
    assert page.evaluate("window.appState.gains") == tune["gains"]  # run with all of them
    points = page.evaluate("document.getElementById('plot-tune').data[0].y.length")
    assert points == 3


def test_the_scene_shows(page, server):
    page.click("#scene-show")
    page.wait_for_selector("#scene:not([hidden])", timeout=60_000)
    frame = page.frame_locator("#scene")
    frame.locator("canvas").first.wait_for(timeout=60_000)
    assert page.locator("#scene").bounding_box()["height"] > 300
    # after every panel was used: no page error, and no request to any other host
    assert page.errors == []
    assert all(u.startswith((server.url, "data:", "blob:", "about:")) for u in page.requests)
