"""Scalar runs of explicit and implicit super-twisting under a perturbation the implicit
law's model does not know (docs/controllers.md, "Accuracy under an unmodelled perturbation").

The sliding variable of one joint, ``ṡ = b v + d̃`` with ``b = 1`` and a perturbation ``d̃``
[rad/s²] the controller's one-step prediction leaves out (its model drift is 0), sampled
at ``h`` with a zero-order hold (exact for this plant). The explicit law is STSMC's with
the sign function, ``v = −k1 |s|^½ sgn s + w``, ``w ← w − h k2 sgn s``; the implicit one is
ISTSMC's (:func:`arm3dof.controllers.istsmc.implicit_twist`). In the implicit law's dead
zone the torque lands the *predicted* ``s`` on 0, so the real one lands at ``h d̃``: its
fixed point is ``s = h d̃``, accuracy O(h |d̃|); the explicit law integrates the
perturbation away and keeps the O(h² L) accuracy of second-order sliding (Levant, IJC
58(6), 1993), ``L`` the bound of its derivative, here a sinusoid's ``A ω``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from arm3dof.controllers.istsmc import implicit_twist

__all__ = ["ScalarRun", "scalar_runs"]

#: gains [1/(rad/s)^½ per s, 1/s²] with margin for the perturbations below (L <= 1.6)
K1, K2 = 3.0, 4.0
#: the perturbations: a constant, and the same plus a sinusoid (amplitude, rad/s)
PERTURBATIONS = ((1.0, 0.0, 0.0), (1.0, 0.4, 4.0))
HS = (0.01, 0.005, 0.001)
DURATION = 10.0


@dataclass(frozen=True)
class ScalarRun:
    """The largest |s| over the last half of a run [rad/s], per law."""

    h: float
    d0: float
    amp: float
    omega: float
    explicit: float
    implicit: float


def _run(h: float, d0: float, amp: float, omega: float, implicit: bool) -> float:
    s, w, worst = 0.5, 0.0, 0.0
    steps = int(round(DURATION / h))
    for k in range(steps):
        t = k * h
        if implicit:
            z = s + h * w  # the model's prediction: no drift, b = 1
            r, sigma = implicit_twist(z, h * K1, h * h * K2)
            dw = -h * K2 * float(sigma)
            v = -K1 * float(r) * math.copysign(1.0, z) + w + dw
            w += dw
        else:
            sg = math.copysign(1.0, s) if s != 0 else 0.0
            v = -K1 * math.sqrt(abs(s)) * sg + w
            w -= h * K2 * sg
        # exact over the period: d̃(t) = d0 + amp sin(ωt) integrated from t to t + h
        drift = d0 * h + (amp / omega * (math.cos(omega * t) - math.cos(omega * (t + h)))
                          if amp else 0.0)
        s = s + h * v + drift
        if k >= steps // 2:
            worst = max(worst, abs(s))
    return worst


def scalar_runs() -> list[ScalarRun]:
    """Every h and perturbation of this module, both laws."""
    return [ScalarRun(h, d0, amp, om, _run(h, d0, amp, om, False), _run(h, d0, amp, om, True))
            for d0, amp, om in PERTURBATIONS for h in HS]


if __name__ == "__main__":
    for r in scalar_runs():
        print(f"h={r.h:g} d0={r.d0:g} amp={r.amp:g}: explicit {r.explicit:.3g}, "
              f"implicit {r.implicit:.3g}, h·|d̃| {r.h * r.d0:.3g}")
