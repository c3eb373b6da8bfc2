"""``arm3dof app``: a local page where the arm re-simulates as you drag a gain.

:mod:`.server` serves the page (:file:`static/`), Plotly.js from the ``plotly`` wheel and
the JSON API of :mod:`.api` (simulate, slider ranges and presets), :mod:`.tunes` (PSO tunes
in a background thread), :mod:`.certificate` (each joint's k1–k2 region) and
:mod:`.downloads` (gains.toml, a run directory as a zip, the 3-D scene). Everything runs
through the library's public functions, so the numbers are those of ``arm3dof run``.
"""

from .server import AppServer, exposure_warning, make_server

__all__ = ["AppServer", "exposure_warning", "make_server"]
