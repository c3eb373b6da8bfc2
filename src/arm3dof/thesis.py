"""The thesis's reported numbers, for side-by-side comparison (SPEC §6, Tables 5.3–5.15).

Per controller and joint: rise time [s], settling time [s], overshoot [%], undershoot [%].
Table 5.4 prints the STSMC joint-2 undershoot as 3.7580 % while the text says 0.37580 %
(erratum SPEC §7.5); the text's value is used here.
"""

from __future__ import annotations

__all__ = ["THESIS_STEP"]

THESIS_STEP: dict[str, tuple[tuple[float, float, float, float], ...]] = {
    "pid": ((0.2260, 0.3543, 0.1285, 0.0), (0.3891, 3.2329, 29.0607, 3.3491),
            (0.3602, 1.2746, 1.9405, 0.0)),
    "smc": ((0.1101, 0.2071, 0.0182, 0.0), (0.2675, 0.5316, 0.0, 0.3722),
            (0.2112, 0.4122, 0.0, 0.0)),
    "stsmc": ((0.1001, 0.2051, 0.2914, 0.0), (0.2967, 0.5095, 1.42, 0.3758),
              (0.1228, 0.2683, 0.1605, 0.0)),
}
