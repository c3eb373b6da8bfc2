"""Identify an arm's dynamic model from data: an excitation trajectory
(:mod:`.excitation`), the data (:mod:`.data`), the regressor and base parameters
(:mod:`.regressor`), least-squares and physically consistent fits (:mod:`.fit`), the
identified URDF (:mod:`.model_file`) and the ``identify`` study (:mod:`.run`,
:mod:`.report`).

Answers the thesis's own limitation (sections 1.5 and 6.2): the controllers rely on a
model that may be wrong; this estimates it from a run.
"""

from typing import Any

__all__ = ["Identification", "identify", "run_identify", "write_identification"]


def __getattr__(name: str) -> Any:  # PEP 562: the command line imports this package cheaply
    if name in __all__:
        from . import run

        return getattr(run, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
