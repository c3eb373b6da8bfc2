"""The app's certificate panel: each joint's k1–k2 region and where the gains sit.

The verdicts come from :func:`arm3dof.studies.certify.certify` (the same as
``arm3dof certify``). The region of the necessary and sufficient condition (R. Seeber,
M. Horn, Automatica 84, 2017) does not depend on the joint in the normalised plane
``α = b k1 / √L``, ``β = b k2 / L`` (L: the bound on |ρ̇| [rad/s³], b: the joint's input
gain [1/(kg·m²)]): its boundary ``α_min(β)`` is computed once per process from
:func:`arm3dof.theory.supertwisting.half_turn_ratio` (stable iff the ratio is below 1) and mapped
to each joint's gains, ``k1 = α √L / b``, ``k2 = β L / b``.
"""

from __future__ import annotations

import math
import threading
from typing import Any

import numpy as np

from ..exceptions import ConfigError
from .api import AppAPI, finite
from .validate import parse_run, positive_int

__all__ = ["boundary", "certificate"]

#: β values of the drawn boundary (β > 1 is necessary).
BETAS = tuple(float(b) for b in np.geomspace(1.02, 300.0, 14))
_cache: dict[str, list[float]] = {}
_cache_lock = threading.Lock()


def _alpha_min(beta: float) -> float:
    """The smallest α with ``half_turn_ratio(α, β) < 1``, by bisection on log α."""
    from ..theory.supertwisting import half_turn_ratio

    lo, hi = math.log(1e-2), math.log(1e2)
    if half_turn_ratio(math.exp(hi), beta) >= 1.0:
        return math.inf
    for _ in range(11):
        mid = 0.5 * (lo + hi)
        if half_turn_ratio(math.exp(mid), beta) < 1.0:
            hi = mid
        else:
            lo = mid
    return math.exp(hi)


def boundary() -> dict[str, list[float]]:
    """The normalised boundary ``{"beta": [...], "alpha": [...]}`` (computed once)."""
    with _cache_lock:
        if not _cache:
            _cache["beta"] = list(BETAS)
            _cache["alpha"] = [_alpha_min(b) for b in BETAS]
        return dict(_cache)


def certificate(api: AppAPI, body: Any) -> dict[str, Any]:
    """``POST /api/certificate``: the certificate of a run request's gains, with each
    joint's region boundary (super-twisting laws) in the law's units."""
    from ..studies.certify import certify

    if not isinstance(body, dict):
        raise ConfigError("the request body must be a JSON object")
    run_body = dict(body)
    samples = positive_int({"samples": run_body.pop("samples", None)}, "samples", 16)
    req = parse_run(run_body, api.default_robot, api.meta()["controller"])
    robot, setup, cls = api.resolved(req)
    gains = api.gains_spec(req, robot, setup, cls)
    cert = certify(robot, setup, cls, gains, samples=samples or 4, seed=req.seed,
                   options=req.options)
    out = cert.as_dict()
    if cert.kind == "super-twisting":
        edge = boundary()
        beta, alpha = np.array(edge["beta"]), np.array(edge["alpha"])
        ok = np.isfinite(alpha)
        for j, joint in zip(out["joints"], cert.joints, strict=True):
            el, b = joint.bound, joint.b_min
            if not (math.isfinite(el) and el > 0 and b > 0):
                j["region"] = None
                continue
            j["region"] = {"k1": (alpha[ok] * math.sqrt(el) / b).tolist(),
                           "k2": (beta[ok] * el / b).tolist(),
                           "levant": [1.5 * math.sqrt(el) / b, 1.1 * el / b]}
    names = cls.twisting_gains or (cls.reaching_gain,)
    out["axes"] = list(names)
    return finite(out)
