"""The 3-D scene opened in a real headless Chromium (Debian's ``chromium`` + Playwright).

Checked: no console error, no request other than the page itself (file:, data:, blob:),
the WebGL canvas shows the arms and changes with the animation time, and the animation
lasts as long as the run. Screenshots go to ``test-artifacts/`` at the repository root.

Skipped (with the reason) when /usr/bin/chromium or playwright is missing; CI installs both
(``scripts/install_browser.sh`` and the ``test`` extra). Never run ``playwright install``.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from arm3dof.robots import load_robot
from arm3dof.viz.scene import SceneTrack, write_scene_html

pytestmark = pytest.mark.browser

CHROMIUM = Path("/usr/bin/chromium")
#: Flags for a headless Chromium with no GPU, no network chatter and a software WebGL
#: (SwiftShader through ANGLE; recent Chromium wants --enable-unsafe-swiftshader for it).
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]
ARTIFACTS = Path(__file__).resolve().parents[1] / "test-artifacts"
VIEWPORT = {"width": 960, "height": 600}
LOCAL_SCHEMES = ("file:", "data:", "blob:")


@pytest.fixture(scope="module")
def browser():
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} is missing (run scripts/install_browser.sh)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install playwright; no browser download)")
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_FLAGS,
                               headless=True)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture(scope="module")
def artifacts() -> Path:
    ARTIFACTS.mkdir(exist_ok=True)
    return ARTIFACTS


class OpenScene:
    """A scene file opened in a fresh page, with its console and network recorded."""

    def __init__(self, browser: Any, path: Path) -> None:
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.page = browser.new_page(viewport=VIEWPORT)
        self.page.on("console", lambda m: m.type == "error" and self.errors.append(m.text))
        self.page.on("pageerror", lambda e: self.errors.append(f"page error: {e}"))
        self.page.on("requestfailed", lambda r: self.errors.append(f"failed: {r.url[:100]}"))
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.goto(path.resolve().as_uri())
        self.page.wait_for_function("window.arm3dofScene && window.arm3dofScene.ready === true",
                                    timeout=60_000)

    def eval(self, expr: str, arg: Any = None) -> Any:
        return self.page.evaluate(expr, arg)

    def show_time(self, t: float) -> None:
        """Pause the animation at time t [s] from its start and render."""
        self.eval("(t) => { const a = viewer.animator; a.pause(); a.seek(t);"
                  " a.display_progress(t); viewer.render(); }", t)
        self.eval("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")

    def screenshot(self, path: Path) -> np.ndarray:
        from PIL import Image

        png = self.page.screenshot(path=str(path))
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)

    def set_arms_visible(self, visible: bool) -> None:
        self.eval("(v) => { viewer.scene_tree.find(['meshcat', 'arms']).object.visible = v;"
                  " viewer.render(); }", visible)
        self.eval("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")

    def check_offline_and_clean(self, path: Path) -> None:
        assert self.errors == [], self.errors
        foreign = [u for u in self.requests if not u.startswith(LOCAL_SCHEMES)]
        assert foreign == [], foreign
        files = [u for u in self.requests if u.startswith("file:")]
        assert files == [path.resolve().as_uri()], files  # the page itself, nothing else

    def close(self) -> None:
        self.page.close()


def changed(a: np.ndarray, b: np.ndarray) -> float:
    """Fraction of pixels that differ visibly between two screenshots."""
    return float(np.mean(np.abs(a - b).max(axis=2) > 24))


def synthetic(n: int, h: float, q0: np.ndarray, q1: np.ndarray):
    t = np.arange(n) * h
    return t, q0 + np.linspace(0.0, 1.0, n)[:, None] * (q1 - q0)


def test_thesis_arm_scene_renders_and_animates(browser, artifacts, tmp_path):
    robot = load_robot("arm3dof")
    t, q = synthetic(1001, 0.01, np.array([5.0, 1.0, 1.0]), np.array([6.0, 2.0, 3.0]))
    tracks = [SceneTrack("PID", q), SceneTrack("SMC", 0.97 * q), SceneTrack("STSMC", 1.02 * q)]
    path = write_scene_html(tmp_path / "scene.html", robot, t, tracks,
                            q_ref=np.tile([6.0, 2.0, 3.0], (t.size, 1)), title="step")
    page = OpenScene(browser, path)
    try:
        # it plays on its own, slowed down to the default speed
        assert page.eval("viewer.animator.playing || viewer.animator.time > 0")
        assert page.eval("viewer.animator.mixer.timeScale") == pytest.approx(0.25)
        # the animation lasts as long as the run: meshcat's animator and the clip's keys
        info = page.eval("""() => {
            const a = viewer.animator, clip = a.actions[0].getClip();
            return {duration: a.duration, clip: clip.duration, n_actions: a.actions.length,
                    tracks: clip.tracks.map(tr => [tr.times[0], tr.times[tr.times.length - 1],
                                                   tr.times.length]),
                    t0: window.arm3dofScene.t0, t1: window.arm3dofScene.t1};
        }""")
        assert info["duration"] == pytest.approx(t[-1] - t[0], abs=1e-4)
        assert info["clip"] == pytest.approx(10.0, abs=1e-4)
        for first, last, n_keys in info["tracks"]:  # adaptive keyframes, both ends kept
            assert first == 0.0 and last == pytest.approx(10.0, abs=1e-4)
            assert 2 <= n_keys <= t.size
        assert info["n_actions"] == 1
        assert (info["t0"], info["t1"]) == (0.0, 10.0)

        page.show_time(0.0)
        start = page.screenshot(artifacts / "scene_arm3dof_t0.png")
        page.show_time(10.0)
        end = page.screenshot(artifacts / "scene_arm3dof_t10.png")
        # the arm in the browser is where Pinocchio puts it at the end of the run
        data = robot.model.createData()
        pin.forwardKinematics(robot.model, data, tracks[1].q[-1])
        js = page.eval("() => viewer.scene.getObjectByName('a1_j3').position.toArray()")
        assert np.allclose(js, data.oMi[3].translation, atol=1e-4)
        page.set_arms_visible(False)
        empty = page.screenshot(artifacts / "scene_arm3dof_no_arms.png")

        assert changed(end, empty) > 0.01  # the arms are drawn: the canvas is not blank
        assert changed(start, end) > 0.005  # and they move
        assert np.unique(end.reshape(-1, 3), axis=0).shape[0] > 50  # shaded, not flat
        assert "t = 10.00 s" in page.eval("document.getElementById('arm3dof-time').textContent")
        page.check_offline_and_clean(path)
    finally:
        page.close()


def test_mesh_robot_scene_renders(browser, artifacts, tmp_path):
    robot = load_robot("ur5")  # Collada meshes
    q0 = np.zeros(robot.nq)
    q1 = np.array([1.0, -1.2, 1.5, -0.5, 0.8, 0.3])
    t, q = synthetic(51, 0.01, q0, q1)
    path = write_scene_html(tmp_path / "ur5.html", robot, t, [SceneTrack("UR5", q)],
                            q_ref=np.tile(q1, (t.size, 1)), fps=30.0)
    page = OpenScene(browser, path)
    try:
        assert page.eval("viewer.animator.duration") == pytest.approx(0.5, abs=1e-4)
        n_meshes = page.eval("() => { let n = 0; viewer.scene.traverse(o => {"
                             " if (o.isMesh && o.geometry.attributes.position &&"
                             " o.geometry.attributes.position.count > 100) n++; }); return n; }")
        assert n_meshes >= 2 * 7  # the arm and its ghost, 7 Collada meshes each
        page.show_time(0.0)
        start = page.screenshot(artifacts / "scene_ur5_t0.png")
        page.show_time(0.5)
        end = page.screenshot(artifacts / "scene_ur5_t05.png")
        page.set_arms_visible(False)
        empty = page.screenshot(artifacts / "scene_ur5_no_arms.png")
        assert changed(end, empty) > 0.01
        assert changed(start, end) > 0.003
        page.check_offline_and_clean(path)
    finally:
        page.close()


def test_collada_image_references_are_not_requested(browser, tmp_path):
    """A COLLADA mesh whose material is textured by a file outside the directory: the
    scene embeds it without its images, so the page requests nothing but itself (three.js's
    Collada loader would fetch ``../../../secret/key.png``) and logs no error."""
    from _urdfs import DAE_WITH_IMAGE, mesh, put, urdf_with

    put(tmp_path / "secret" / "key.png", b"\x89PNG\r\n\x1a\n")
    d = tmp_path / "a" / "b" / "arm"
    put(d / "m.dae", DAE_WITH_IMAGE)
    robot = load_robot(urdf=put(d / "arm.urdf", urdf_with(mesh("m.dae"))))
    t = np.arange(11) * 0.05
    path = write_scene_html(d / "scene.html", robot, t, [SceneTrack("x", np.zeros((11, 1)))])
    page = OpenScene(browser, path)
    try:
        n = page.eval("() => { let n = 0; viewer.scene.traverse(o => {"
                      " if (o.isMesh && o.geometry.attributes.position &&"
                      " o.geometry.attributes.position.count === 3) n++; }); return n; }")
        assert n >= 1  # the triangle is drawn
        page.check_offline_and_clean(path)
    finally:
        page.close()
# --------------------------------------------------------------------------- playback controls


@pytest.fixture(scope="module")
def step_scene(tmp_path_factory):
    """A 10 s thesis-arm scene: the arm moves over the first 4 s, then rests on its
    reference (settled)."""
    robot = load_robot("arm3dof")
    t = np.arange(1001) * 0.01
    q0, q1 = np.array([5.0, 1.0, 1.0]), np.array([6.0, 2.0, 3.0])
    s = np.clip(t / 4.0, 0.0, 1.0)[:, None]
    q = q0 + (3 * s**2 - 2 * s**3) * (q1 - q0)
    path = write_scene_html(tmp_path_factory.mktemp("step") / "scene.html", robot, t,
                            [SceneTrack("STSMC", q)], q_ref=np.tile(q1, (t.size, 1)),
                            title="step")
    return robot, t, q, path


def joint_position(page: OpenScene, name: str) -> np.ndarray:
    return np.array(page.eval(f"() => viewer.scene.getObjectByName('{name}').position"
                              ".toArray()"))


def test_controls_are_visible_on_the_page(browser, step_scene):
    _, _, _, path = step_scene
    page = OpenScene(browser, path)
    try:
        for sel in ("#arm3dof-play", "#arm3dof-slider", "#arm3dof-speed", "#arm3dof-time"):
            assert page.page.is_visible(sel), sel
            box = page.page.locator(sel).bounding_box()
            assert box and 0 <= box["x"] and box["x"] + box["width"] <= VIEWPORT["width"]
            assert box["y"] + box["height"] <= VIEWPORT["height"]
            # nothing (meshcat's menu, the canvas) covers it
            hit = page.eval("([x, y]) => document.elementFromPoint(x, y).id",
                            [box["x"] + box["width"] / 2, box["y"] + box["height"] / 2])
            assert hit == sel[1:] or sel == "#arm3dof-speed", (sel, hit)
        options = page.eval("() => Array.from(document.querySelectorAll('#arm3dof-speed "
                            "option')).map(o => [o.value, o.selected])")
        assert options == [["0.1", False], ["0.25", True], ["0.5", False], ["1", False]]
        assert "ur5" not in page.page.title() and "arm3dof" in page.page.title()
        page.check_offline_and_clean(path)
    finally:
        page.close()


def test_slider_moves_the_arm(browser, artifacts, step_scene):
    robot, t, q, path = step_scene
    page = OpenScene(browser, path)
    try:
        page.page.click("#arm3dof-play")  # it autoplays: pause
        assert page.eval("viewer.animator.playing") is False
        page.eval("() => window.arm3dofScene.player.seek(0)")
        page.eval("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        start = page.screenshot(artifacts / "scene_slider_t0.png")
        box = page.page.locator("#arm3dof-slider").bounding_box()
        assert box is not None
        page.page.mouse.click(box["x"] + 0.2 * box["width"], box["y"] + box["height"] / 2)
        page.eval("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        value = float(page.eval("document.getElementById('arm3dof-slider').value"))
        assert 1.0 < value < 3.0  # about a fifth of the 10 s run
        assert page.eval("viewer.animator.time") == pytest.approx(value, abs=1e-6)
        assert page.eval("viewer.animator.playing") is False  # scrubbing does not play
        # the arm is where Pinocchio puts it at that time (keyframes within 1 mm)
        k = int(np.argmin(np.abs(t - value)))
        data = robot.model.createData()
        pin.forwardKinematics(robot.model, data, q[k])
        assert np.allclose(joint_position(page, "a0_j3"), data.oMi[3].translation, atol=0.02)
        moved = page.screenshot(artifacts / "scene_slider_t2.png")
        assert changed(start, moved) > 0.003
        text = page.eval("document.getElementById('arm3dof-time').textContent")
        assert text.startswith(f"t = {value:.2f} s")
        page.check_offline_and_clean(path)
    finally:
        page.close()


def rate(page: OpenScene, seconds: float) -> float:
    """Animation time advanced per wall-clock second while playing."""
    return page.eval("""(ms) => new Promise(resolve => {
        const a = viewer.animator, w0 = performance.now(), t0 = a.time;
        setTimeout(() => resolve((a.time - t0) / ((performance.now() - w0) / 1000)), ms);
    })""", int(seconds * 1000))


def test_speed_setting_changes_the_playback_rate(browser, step_scene):
    _, _, _, path = step_scene
    page = OpenScene(browser, path)
    try:
        player = "window.arm3dofScene.player"
        page.eval(f"() => {{ {player}.pause(); {player}.seek(0); }}")
        page.page.select_option("#arm3dof-speed", "1")
        assert page.eval("viewer.animator.mixer.timeScale") == 1.0
        page.page.click("#arm3dof-play")
        assert page.eval("viewer.animator.playing") is True
        fast = rate(page, 1.5)
        page.page.select_option("#arm3dof-speed", "0.25")
        slow = rate(page, 1.5)
        assert fast == pytest.approx(1.0, rel=0.3)
        assert slow == pytest.approx(0.25, rel=0.3)
        assert fast / slow == pytest.approx(4.0, rel=0.35)
        # pause stops the clock
        page.page.click("#arm3dof-play")
        assert page.eval("viewer.animator.playing") is False
        assert rate(page, 0.4) == 0.0
        assert page.page.inner_text("#arm3dof-play") == "Play"
    finally:
        page.close()


def test_playing_to_the_end_and_again(browser, step_scene):
    _, t, _, path = step_scene
    page = OpenScene(browser, path)
    try:
        player = "window.arm3dofScene.player"
        page.eval(f"() => {{ {player}.pause(); {player}.setSpeed(1); {player}.seek(9.7); }}")
        page.page.click("#arm3dof-play")
        page.page.wait_for_function("viewer.animator.playing === false", timeout=10_000)
        assert page.eval("viewer.animator.time") == pytest.approx(10.0, abs=1e-3)
        assert float(page.eval("document.getElementById('arm3dof-slider').value")) \
            == pytest.approx(10.0, abs=0.02)
        page.page.keyboard.press("Space")  # the space bar plays again, from the start
        assert page.eval("viewer.animator.playing") is True
        assert page.eval("viewer.animator.time") < 1.0
        page.check_offline_and_clean(path)
    finally:
        page.close()


def test_reference_ghost_visible_after_settling(browser, artifacts, step_scene):
    _, _, _, path = step_scene
    page = OpenScene(browser, path)
    try:
        page.show_time(10.0)  # the arm sits on its reference
        with_ghost = page.screenshot(artifacts / "scene_settled_ghost.png")
        n = page.eval("""() => { let n = 0; viewer.scene.traverse(o => {
            if (/_outline$/.test(o.name)) n++; }); return n; }""")
        assert n >= 2  # the two moving links' ghosts are outlined
        page.eval("""() => { viewer.scene.traverse(o => { if (/^reference\\d+$/.test(o.name))
            o.visible = false; }); viewer.render(); }""")
        page.eval("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        without = page.screenshot(artifacts / "scene_settled_no_ghost.png")
        assert changed(with_ghost, without) > 0.001  # the ghost still shows
        page.check_offline_and_clean(path)
    finally:
        page.close()


def test_live_scene_in_the_browser(browser):
    """serve_scene: meshcat's own viewer page gets the scene from the server and plays it,
    stretched by 1 / speed; closing stops the server."""
    from arm3dof.viz.scene import serve_scene

    robot = load_robot("arm3dof")
    t, q = synthetic(201, 0.01, np.array([5.0, 1.0, 1.0]), np.array([6.0, 2.0, 3.0]))
    live = serve_scene(robot, t, [SceneTrack("STSMC", q)], q_ref=np.tile(q[-1], (t.size, 1)),
                       speed=0.5)
    page = browser.new_page(viewport=VIEWPORT)
    try:
        page.goto(live.url)
        page.wait_for_function("window.viewer && viewer.animator.duration > 0"
                               " && !!viewer.scene.getObjectByName('a0_j3')", timeout=60_000)
        assert page.evaluate("viewer.animator.duration") == pytest.approx(2.0 / 0.5, abs=1e-3)
        assert page.evaluate("viewer.animator.playing") is True
        assert page.evaluate("!!viewer.scene.getObjectByName('reference0')")
    finally:
        page.close()
        live.close()
    assert not live.running
