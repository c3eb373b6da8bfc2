"""Start the app, open it in headless Chromium (Debian's /usr/bin/chromium through
Playwright, as the browser tests) and save a screenshot for the README (docs/figures/app.png).

The page shows the thesis's step with STSMC: a PSO tune run from the page (swarm 50, 40
iterations, the thesis's run) whose gains are loaded into the sliders, drawn against the
thesis's gains (dashed), and the certificate of the tuned gains::

    python scripts/app_screenshot.py [--out docs/figures/app.png] [--no-certificate]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
         "--disable-background-networking", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/figures/app.png"))
    parser.add_argument("--no-certificate", dest="certificate", action="store_false")
    args = parser.parse_args()

    from playwright.sync_api import sync_playwright

    from arm3dof.app import make_server

    with tempfile.TemporaryDirectory() as runs:
        server = make_server("arm3dof", port=0, runs_dir=Path(runs))
        server.start()
        try:
            with sync_playwright() as pw:
                browser = pw.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
                page = browser.new_page(viewport={"width": 1440, "height": 1000})
                page.goto(server.url)
                page.wait_for_function("window.appState && window.appState.draws > 0",
                                       timeout=60_000)
                page.click("#tune-start")
                page.wait_for_function(
                    "document.getElementById('tune-status').textContent"
                    ".includes('tuned gains loaded')", timeout=300_000)
                page.select_option("#compare", "thesis")
                page.wait_for_function("window.appState.b !== null && !window.appState.busy",
                                       timeout=60_000)
                if args.certificate:
                    page.click("#cert-run")
                    page.wait_for_selector(".cert-plot", timeout=120_000)
                page.wait_for_timeout(500)
                args.out.parent.mkdir(parents=True, exist_ok=True)
                page.screenshot(path=str(args.out), full_page=True)
                browser.close()
        finally:
            server.shutdown()
            server.server_close()
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
