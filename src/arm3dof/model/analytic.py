"""compat: remove when call sites switch — the thesis arm's closed-form model moved to
:mod:`arm3dof.thesis.analytic`; this module re-exports it for the importers not yet switched
(tests/conftest.py, tests/test_dynamics.py, tests/test_laws.py, tests/test_mismatch.py and
scripts/_reproduce_*.py)."""

from ..thesis.analytic import *  # noqa: F403
from ..thesis.analytic import __all__ as __all__
