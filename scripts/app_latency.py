"""Time the app: ``POST /api/simulate`` of the thesis step (native loop) from a client in
another process, and a slider change to a redrawn plot in headless Chromium (Debian's
/usr/bin/chromium through Playwright).

The server runs in a child process (``python -c``: arm3dof.app.make_server); the first
request (which loads the native loop) is reported apart; then ``--requests`` requests give
the median wall time seen by the client and the median ``run_experiment`` time the server
reports. In the browser, a slider is set ``--changes`` times (one at a time, each waited
for) and the page's own clock gives the time from the change to the drawn plots, split into
the request and the drawing::

    python scripts/app_latency.py [--requests 30] [--changes 12] [--no-browser]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request

CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
         "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
SERVER = ("import sys, pathlib\nfrom arm3dof.app import make_server\n"
          "s = make_server(port=0, runs_dir=pathlib.Path(sys.argv[1]))\n"
          "print(s.url, flush=True)\ns.serve_forever()\n")


def _post(url: str, body: dict) -> tuple[float, float]:
    req = urllib.request.Request(url + "api/simulate", data=json.dumps(body).encode(),
                                 headers={"Content-Type": "application/json"})
    t0 = time.perf_counter()
    with urllib.request.urlopen(req, timeout=120) as resp:
        out = json.loads(resp.read())
    return time.perf_counter() - t0, out["elapsed"]


def _browser(url: str, changes: int) -> None:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        page.goto(url)
        page.wait_for_function("window.appState && window.appState.draws > 0", timeout=60_000)
        total, request, draw = [], [], []
        for i in range(changes):
            sims = page.evaluate("window.appState.sims")
            page.evaluate("(p) => { const s = document.querySelector('#gains input[type=range]');"
                          " s.value = p; s.dispatchEvent(new Event('input')); }", 300 + 30 * i)
            page.wait_for_function(f"window.appState.sims > {sims} && !window.appState.busy",
                                   timeout=60_000)
            ms, split = page.evaluate("[window.appState.lastLatency, window.appState.lastTiming]")
            total.append(ms)
            request.append(split["request"])
            draw.append(split["draw"])
        browser.close()
    print(f"slider change -> redrawn plots: median {statistics.median(total):.0f} ms "
          f"(min {min(total):.0f}, max {max(total):.0f}; request {statistics.median(request):.0f}"
          f" ms, drawing {statistics.median(draw):.0f} ms), {changes} changes")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=30)
    parser.add_argument("--changes", type=int, default=12)
    parser.add_argument("--no-browser", dest="browser", action="store_false")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as runs:
        server = subprocess.Popen([sys.executable, "-c", SERVER, runs], stdout=subprocess.PIPE,
                                  text=True)
        try:
            url = (server.stdout.readline() if server.stdout else "").strip()
            first, first_sim = _post(url, {"gains": "thesis"})
            runs_ = [_post(url, {"gains": "thesis"}) for _ in range(args.requests)]
            wall = [r[0] * 1e3 for r in runs_]
            sim = [r[1] * 1e3 for r in runs_]
            print(f"POST /api/simulate, thesis step, STSMC: first {first * 1e3:.0f} ms "
                  f"(run_experiment {first_sim * 1e3:.0f} ms); then median "
                  f"{statistics.median(wall):.0f} ms (min {min(wall):.0f}) at the client, of "
                  f"which run_experiment {statistics.median(sim):.0f} ms; {args.requests} "
                  "requests")
            if args.browser:
                _browser(url, args.changes)
        finally:
            server.terminate()
            server.wait(timeout=30)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
