"""The native backend: a :class:`~.problem.Problem` as one call to the generated C loop.

:func:`run` hands the problem to :func:`arm3dof.native.loop.attempt` (the law and the RK4
plant step compiled together, :mod:`arm3dof.native`) and turns its output into the same
:class:`~arm3dof.simulate.result.SimResult` (or costs) the NumPy backend gives. When the loop cannot
take the problem it says why; :func:`run` returns that reason for the result's
``backend_note``, and logs one warning line (once per process and reason) when the reason
is the law, the plant or the build rather than a choice (``backend="numpy"``,
``ARM3DOF_NATIVE=0``) or a feature the NumPy path alone has (an actuator or a sensor).
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from .problem import Problem, raise_diverged, result_of
from .result import SimResult

__all__ = ["run", "run_cost"]

log = logging.getLogger("arm3dof.simulate")
_said: set[str] = set()
#: reasons that are a choice or a documented NumPy-only feature: recorded, not warned
_QUIET = ("asked for", "ARM3DOF_NATIVE=0", "an actuator lag or a sensor model")


def _attempt(p: Problem) -> tuple[Any, str]:
    from ..native.loop import attempt

    out, why = attempt(
        p.plant, p.controller, t=p.t, q_ref=p.q_ref, v_ref=p.v_ref, a_ref=p.a_ref,
        tau_d=p.tau_d, q0=p.q0, v0=p.v0, substeps=p.substeps, friction=p.friction,
        max_speed=p.max_speed, wrap=p.wrap, backend=p.backend, threads=p.threads,
        cost_weight=p.cost_weight, extras=p.extras)
    if out is None and why and not any(q in why for q in _QUIET) and why not in _said:
        _said.add(why)
        log.warning("the native closed loop cannot run %s (%s); using NumPy (slower, and "
                    "it rounds differently)", p.controller.name, why)
    return out, why


def run(p: Problem) -> tuple[SimResult | None, str]:
    """``(result, "")`` from the native loop, or ``(None, why)`` for the NumPy backend.

    Raises:
        ConfigError: ``p.backend == "native"`` and the loop cannot take it.
        Diverged: a run diverged and ``p.mode`` is ``"raise"``.
    """
    out, why = _attempt(p)
    if out is None:
        return None, why
    assert out.q is not None and out.v is not None and out.u is not None
    size = p.t.size
    div = out.diverged_k < size
    if div.any() and p.mode == "raise":  # as the NumPy path: the first divergence in time
        first = int(out.diverged_k[div].min())
        runs = np.flatnonzero(out.diverged_k == first)
        raise_diverged(p, int(runs[0]), float(p.t[first]), runs.tolist())
    return result_of(p, out.q, out.v, out.u, out.s if p.controller.has_surface else None,
                     None, div, out.diverged_k, "native", ""), ""


def run_cost(p: Problem) -> tuple[np.ndarray | None, str]:
    """``(J of every run, "")`` (inf for a diverged run) or ``(None, why)``."""
    out, why = _attempt(p)
    return (None, why) if out is None else (out.cost, "")
