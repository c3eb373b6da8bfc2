"""Exporting a tuned controller as C: the law alone, for one arm, as a self-contained C99
library (docs/export.md), run in the loop against the simulated plant (software in the
loop, :mod:`arm3dof.simulate.sil_backend`) and in a fixed-rate real-time loop
(:mod:`.realtime`).

:mod:`.scalar` writes a traced CasADi function as plain C, :mod:`.law` the controller's
header and source, :mod:`.files` the export directory and the check that one fits a run,
:mod:`.plant` the plant step and loop beside it, :mod:`.compile` builds them, :mod:`.bench`
times one call.
"""

from .law import ExportedLaw, ExportError, export_law

__all__ = ["ExportError", "ExportedLaw", "export_law"]
