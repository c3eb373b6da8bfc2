"""The app's JSON API (arm3dof.app), through a real server on a free loopback port.

Checked: /api/simulate gives the numbers of run_experiment (J within 1e-9, the same
trajectories) for the thesis preset, given gains, the defaults and plant changes; bad input
is a 4xx JSON of one line and the server keeps serving; it listens on loopback only; a tune
completes, is refused (409) while another runs and can be cancelled; the downloads hold
what `arm3dof run` writes; the certificate gives each joint's region.
"""

from __future__ import annotations

import argparse
import io
import json
import socket
import time
import urllib.error
import urllib.request
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from arm3dof import load_robot, load_scenario, run_experiment
from arm3dof.app import exposure_warning, make_server
from arm3dof.controllers import CONTROLLERS
from arm3dof.controllers.gains import default_gains, load_gains
from arm3dof.scenarios import resolve_scenario
from arm3dof.util.tomlfile import read_toml

STSMC = "stsmc"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory):
    srv = make_server("arm3dof", port=0, runs_dir=tmp_path_factory.mktemp("runs"))
    srv.start()
    try:
        yield srv
    finally:
        srv.shutdown()
        srv.server_close()


def call(srv: Any, path: str, body: Any = None, method: str | None = None,
         raw: bytes | None = None) -> tuple[int, Any, str]:
    data = raw if raw is not None else None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(srv.url.rstrip("/") + path, data=data, method=method,
                                 headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=120) as resp:
            status, payload, ctype = resp.status, resp.read(), resp.headers["Content-Type"]
    except urllib.error.HTTPError as exc:
        status, payload, ctype = exc.code, exc.read(), exc.headers["Content-Type"]
    if ctype.startswith("application/json"):
        return status, json.loads(payload), ctype
    return status, payload, ctype


@pytest.fixture(scope="module")
def robot():
    return load_robot("arm3dof")


def _reference(robot, gains=None, **plant):
    return run_experiment(robot, load_scenario("step"), [STSMC], gains=gains,
                          on_divergence="mark", plant=plant or None)


@pytest.mark.parametrize("case", ["thesis", "given", "defaults", "payload"])
def test_simulate_gives_the_numbers_of_run_experiment(server, robot, case):
    body: dict[str, Any] = {"robot": "arm3dof", "scenario": "step", "controller": STSMC}
    if case == "thesis":
        body["gains"], ref = "thesis", _reference(robot, "thesis")
    elif case == "given":
        gains = {"k1": [3.0, 12.0, 15.0], "k2": [0.5, 0.2, 1.0], "c": [5.0, 6.0, 12.0]}
        body["gains"], ref = gains, _reference(robot, {STSMC: gains})
    elif case == "defaults":
        setup = resolve_scenario(robot, load_scenario("step"))
        table = default_gains(STSMC, robot, setup.q0, h=setup.scenario.h)
        body["gains"], ref = "defaults", _reference(robot, {STSMC: table})
    else:
        body.update(gains="thesis", payload=2.0)
        ref = _reference(robot, "thesis", payload=2.0)
    status, out, _ = call(server, "/api/simulate", body)
    assert status == 200, out
    res = ref.results[STSMC]
    assert out["controller"] == STSMC
    assert abs(out["cost"] - ref.metrics[STSMC].cost) <= 1e-9
    assert out["metrics"]["cost"] == pytest.approx(ref.metrics[STSMC].cost, abs=1e-9)
    np.testing.assert_array_equal(np.array(out["t"]), res.t)
    np.testing.assert_allclose(np.array(out["q"]), res.q[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.array(out["u"]), res.u[0], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(np.array(out["q_ref"]), res.q_ref)
    assert np.array(out["v"]).shape == res.v[0].shape


def test_the_thesis_step_carries_its_reported_figures_and_the_zoom(server):
    _, out, _ = call(server, "/api/simulate", {"gains": "thesis"})
    assert out["reported"]["metrics"]["settling_time"] == [0.2051, 0.5095, 0.2683]  # Table 5.4
    assert out["zoom"] is not None and 0 < out["zoom"][1] < out["t"][-1]


BAD = {
    "letters": ({"gains": "abc"}, "gains must be"),
    "letters in a gain": ({"gains": {"k1": ["abc", 1, 1], "k2": 1, "c": 1}}, "not numeric"),
    "negative gain": ({"gains": {"k1": [-1.0, 1, 1], "k2": 1, "c": 1}}, "must be >= 0"),
    "unknown robot": ({"robot": "nosuchbot"}, "unknown robot"),
    "unknown controller": ({"controller": "nosuch"}, "unknown controller"),
    "a controller file": ({"controller": "evil.py:Law"}, "registered name"),
    "huge duration": ({"duration": 1e9}, "<= 60"),
    "too many periods": ({"duration": 50, "h": 1e-4}, "periods"),
    "unknown key": ({"durations": 5}, "unknown key"),
    "unknown scenario": ({"scenario": "nosuch"}, "scenario"),
    "not an object": ([1, 2], "JSON object"),
    "missing gain": ({"gains": {"k1": 1.0}}, "required"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_bad_input_is_a_4xx_json_line_and_the_server_keeps_serving(server, name):
    body, words = BAD[name]
    status, out, ctype = call(server, "/api/simulate", body)
    assert 400 <= status < 500
    assert ctype.startswith("application/json")
    assert words in out["error"]
    assert "\n" not in out["error"] and "Traceback" not in out["error"]
    assert call(server, "/api/meta")[0] == 200


def test_a_body_that_is_not_json_and_unknown_routes(server):
    status, out, _ = call(server, "/api/simulate", raw=b"{not json")
    assert status == 400 and "not JSON" in out["error"]
    assert call(server, "/api/nothing")[0] == 404
    assert call(server, "/api/simulate")[0] == 405  # GET
    assert call(server, "/api/tune/t999")[0] == 400
    status, page, ctype = call(server, "/")
    assert status == 200 and b"app.js" in page and ctype.startswith("text/html")


def _own_addresses() -> set[str]:
    """This machine's IPv4 addresses other than loopback (a UDP socket's route choice sends
    nothing)."""
    out = {info[4][0] for info in socket.getaddrinfo(socket.gethostname(), None,
                                                     socket.AF_INET)}
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp:
        try:
            udp.connect(("10.254.254.254", 9))
            out.add(udp.getsockname()[0])
        except OSError:
            pass
    return {a for a in out if not a.startswith("127.") and a != "0.0.0.0"}


def test_it_listens_on_loopback_only(server):
    host, port = server.server_address[:2]
    assert host == "127.0.0.1"
    # and nothing answers on the same port at this machine's other addresses
    for address in _own_addresses():
        with pytest.raises(OSError), socket.create_connection((address, port), timeout=2):
            pass
    assert exposure_warning("127.0.0.1") is None and exposure_warning("localhost") is None
    assert "anyone" in (exposure_warning("0.0.0.0") or "")


def test_setup_gives_slider_ranges_and_presets(server):
    status, out, _ = call(server, "/api/setup", {"controller": STSMC})
    assert status == 200
    assert set(out["sliders"]) == set(CONTROLLERS[STSMC].gain_names)
    for g, spec in out["sliders"].items():
        thesis = out["presets"]["thesis"][g]
        assert all(0 < lo <= x <= hi for lo, x, hi in
                   zip(spec["lower"], thesis, spec["upper"], strict=True))
    assert "defaults" in out["presets"]
    status, out, _ = call(server, "/api/setup", {"robot": "double_pendulum",
                                                 "controller": STSMC})
    assert status == 200 and "thesis" not in out["presets"] and len(out["joints"]) == 2


def _wait(server, tune_id: str, until: tuple[str, ...], timeout: float = 120.0) -> dict:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        _, rep, _ = call(server, f"/api/tune/{tune_id}")
        if rep["state"] in until:
            return rep
        time.sleep(0.1)
    raise AssertionError(f"tune {tune_id} still {rep['state']} after {timeout} s")


def test_a_tune_completes_and_its_gains_become_a_preset(server):
    status, rep, _ = call(server, "/api/tune", {"controller": STSMC, "swarm": 6, "iters": 3,
                                                "payload": 0.5})
    assert status == 202, rep
    done = _wait(server, rep["id"], ("done", "failed", "cancelled"))
    assert done["state"] == "done", done
    assert len(done["history"]) == 3 and done["history"] == sorted(done["history"],
                                                                   reverse=True)
    out = Path(done["out"])
    written = load_gains(out / "gains.toml", STSMC)
    assert {g: pytest.approx(v, rel=1e-12) for g, v in written.items()} == done["gains"]
    _, setup, _ = call(server, "/api/setup", {"controller": STSMC})
    assert f"tune: {out.name}" in setup["presets"]
    command = json.loads((out / "manifest.json").read_text())["command"]
    args = _parses(command)
    assert (args.command, args.controller, args.swarm, args.iters) == ("tune", STSMC, 6, 3)


def test_a_second_tune_is_refused_while_one_runs_and_cancel_stops_it(server):
    status, rep, _ = call(server, "/api/tune", {"controller": STSMC, "swarm": 50,
                                                "iters": 200})
    assert status == 202, rep
    try:
        status, out, _ = call(server, "/api/tune", {"controller": STSMC, "swarm": 5,
                                                    "iters": 2})
        assert status == 409 and "a tune is running" in out["error"]
    finally:
        call(server, f"/api/tune/{rep['id']}", method="DELETE")
    end = _wait(server, rep["id"], ("done", "failed", "cancelled"))
    assert end["state"] == "cancelled" and end["iteration"] < 200
    assert call(server, "/api/tune", {"controller": STSMC, "swarm": 0})[0] == 400


def test_gains_toml_reads_back(server, tmp_path):
    gains = {"k1": [3.0, 12.0, 15.0], "k2": [0.5, 0.2, 1.0], "c": [5.0, 6.0, 12.0]}
    status, text, ctype = call(server, "/api/gains.toml", {"gains": gains})
    assert status == 200 and ctype.startswith("application/toml")
    path = tmp_path / "gains.toml"
    path.write_bytes(text)
    assert read_toml(path)[STSMC] == gains
    query = urllib.parse.quote(json.dumps({"gains": "thesis"}))
    status, text, _ = call(server, f"/api/gains.toml?request={query}")
    assert status == 200 and b"4.2638" in text
    status, out, _ = call(server, "/api/gains.toml", {"gains": {"k1": -1, "k2": 1, "c": 1}})
    assert status == 400 and ">= 0" in out["error"]


@pytest.mark.slow
def test_the_run_zip_holds_what_arm3dof_run_writes(server, robot):
    status, data, ctype = call(server, "/api/run.zip", {"gains": "thesis"})
    assert status == 200 and ctype == "application/zip"
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        names = set(zf.namelist())
        metrics = json.loads(zf.read("metrics.json"))
        command = json.loads(zf.read("manifest.json"))["command"]
    assert {"trajectory.csv", "metrics.json", "manifest.json", "positions.png",
            "torques.png", "overview.png"} <= names
    assert metrics[STSMC]["cost"] == pytest.approx(_reference(robot, "thesis")
                                                   .metrics[STSMC].cost, abs=1e-9)
    assert command[:2] == ["arm3dof", "run"] and "--gains" in command
    _parses(command)


def _parses(command: list[str]) -> argparse.Namespace:
    """The manifest's command is one the CLI accepts."""
    from arm3dof.cli import get_parser

    return get_parser().parse_args(command[1:])


def test_the_scene_is_offline_html(server):
    from arm3dof.viz.scene import find_external_references

    status, html, ctype = call(server, "/api/scene.html", {"gains": "thesis", "duration": 2})
    assert status == 200 and ctype.startswith("text/html")
    assert find_external_references(html.decode()) == []


def test_the_certificate_gives_each_joints_region(server):
    status, out, _ = call(server, "/api/certificate", {"gains": "thesis", "samples": 1,
                                                      "duration": 2})
    assert status == 200, out
    assert out["axes"] == list(CONTROLLERS[STSMC].twisting_gains)
    assert len(out["joints"]) == 3
    for j in out["joints"]:
        region = j["region"]
        assert region is not None and len(region["k1"]) == len(region["k2"]) >= 5
        assert np.all(np.diff(region["k2"]) > 0)
    status, out, _ = call(server, "/api/certificate", {"controller": "pid"})
    assert status == 400 and "certify" in out["error"]


def test_the_command_parser():
    from arm3dof.cli.app import add_parser

    parser = argparse.ArgumentParser(prog="arm3dof")
    add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["app", "--port", "0"])
    assert (args.host, args.port, args.robot) == ("127.0.0.1", 0, "arm3dof")
    with pytest.raises(SystemExit):
        parser.parse_args(["app", "--port", "70000"])


def test_the_command_prints_its_url_serves_and_stops_on_ctrl_c(tmp_path):
    import os
    import signal
    import subprocess
    import sys

    code = ("import argparse, sys\nfrom arm3dof.cli.app import add_parser\n"
            "p = argparse.ArgumentParser(prog='arm3dof')\nadd_parser(p.add_subparsers())\n"
            "a = p.parse_args(sys.argv[1:])\nsys.exit(a.func(a))\n")
    proc = subprocess.Popen([sys.executable, "-c", code, "app", "--port", "0", "--runs",
                             str(tmp_path / "runs")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ})
    try:
        line = proc.stdout.readline()
        assert line.startswith("arm3dof app for arm3dof at http://127.0.0.1:"), line
        url = line.split(" at ")[1].split()[0]
        with urllib.request.urlopen(url + "api/meta", timeout=30) as resp:
            assert json.loads(resp.read())["robot"] == "arm3dof"
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "stopped" in out and "Traceback" not in err
