"""One self-contained HTML report of a run directory, to read in a browser or mail on.

:func:`write_report` reads what ``arm3dof run``, ``compare`` or ``tune`` left in a run
directory — ``metrics.json``, ``manifest.json``, the PNG figures, ``scene.html`` and, for a
tuning run, ``gains.toml``, ``history.csv`` and ``convergence.png`` — and writes one
``report.html`` with:

* a title and a one-line summary (scenario, robot, controllers);
* a summary table (cost J per controller) and the metrics table of every controller, one
  row per joint: rise and settling time, overshoot, undershoot, IAE, peak ``|u|``,
  chattering TV(u) and the cost J (4.25) — with the figures a preset reports for the law
  (recorded in the manifest, :meth:`arm3dof.presets.Preset.reported`) beside them when the
  run is their scenario as written, on the nominal plant of the preset's arm;
* for a tuning run, the tuned gains and the PSO history;
* the figures, embedded as base64 ``data:`` URIs;
* the 3-D animation: ``scene.html`` embedded unchanged in an ``<iframe srcdoc="...">``
  (HTML-escaped), so it plays inside the report;
* the configuration: the manifest as a table, and the raw JSON.

The file needs nothing else: no external CSS, JavaScript, fonts or images, and it makes no
network request (the embedded scene's own JavaScript is inlined too). Only the files are
read, so a report can be made later for any run directory. The output is deterministic: the
same run directory gives the same bytes.

The package's modules, one concept each: :mod:`.rundir` (reading and checking the run
directory's JSON files), :mod:`.markup` (number formatting, table cells, the CSS),
:mod:`.metrics_tables` (the metrics section), :mod:`.sections` (tuning, figures, scene,
configuration) and :mod:`.page` (the page assembly and :func:`write_report`).

Python API (the CLI's ``arm3dof report RUN_DIR`` calls the same)::

    from arm3dof.report import write_report
    path = write_report(Path("runs/step-pid-smc-stsmc-20240611-120000"))
"""

from __future__ import annotations

from .page import REPORT_NAME, build_report_html, write_report

__all__ = ["REPORT_NAME", "build_report_html", "write_report"]
