"""Identify an arm's dynamic model from data: an excitation trajectory
(:mod:`.excitation`), the data (:mod:`.data`), the regressor and base parameters
(:mod:`.regressor`), least-squares and physically consistent fits (:mod:`.fit`), the
identified URDF (:mod:`.model_file`) and the ``identify`` study (:mod:`.run`,
:mod:`.report`).

Answers the thesis's own limitation (sections 1.5 and 6.2): the controllers rely on a
model that may be wrong; this estimates it from a run.
"""

from .run import Identification, identify, run_identify, write_identification

__all__ = ["Identification", "identify", "run_identify", "write_identification"]
