"""What the theory knows of a law, declared as data: its sliding surface, the gains the
stability conditions check, and the terms of its describing function.

``arm3dof certify`` (:mod:`arm3dof.studies.certify`) and the limit-cycle prediction
(:mod:`arm3dof.theory.describing`) read a law's :class:`Theory`, never its gain names, so a plug-in
that declares one is certified and predicted like the built-ins::

    theory = Theory(surface="lam", twisting=("r1", "r2"),
                    describing=(("r1", "root"), ("r2", "integral")))

An adaptive law whose checked gains change over a run says so with ``adaptive=True`` and
returns their current values from ``Controller.theory_gains()``; certify then checks the
range they take over the run (docs/controllers.md).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from ..exceptions import ConfigError

__all__ = ["DESCRIBING_TERMS", "Theory", "switching_df"]

#: The terms a describing function is built of, each a gain times a first-harmonic gain
#: from ``s = A sin ωt``: ``linear`` (1), ``switch`` (``N_sw(A)`` of the law's switching
#: function), ``root`` (``N_½(A)`` of ``|s|^½ sw(s)``), ``integral`` (``N_sw(A)/(jω)``, the
#: integrated switching term).
DESCRIBING_TERMS = ("linear", "switch", "root", "integral")


@dataclass(frozen=True)
class Theory:
    """The theory hooks of a law.

    Attributes:
        surface: the gain that is the slope ``c`` of the sliding variable ``s = c∘e + ė``
            [1/s], or None (no sliding surface: PID, CTC).
        twisting: the super-twisting pair ``(k1, k2)`` (on ``|s|^½ sw(s)`` and integrated),
            checked against the super-twisting conditions (:mod:`arm3dof.theory.supertwisting`).
        reaching: the switching gain ``η`` whose reaching condition ``b η > |φ|`` is checked.
        describing: the describing function ``N(A, ω)`` from ``s`` to ``−u`` as
            ``(gain, term)`` pairs (:data:`DESCRIBING_TERMS`), summed; empty: none.
        adaptive: whether the checked gains adapt during a run (``theory_gains()``).
    """

    surface: str | None = None
    twisting: tuple[str, str] | None = None
    reaching: str | None = None
    describing: tuple[tuple[str, str], ...] = ()
    adaptive: bool = False

    @property
    def kind(self) -> str | None:
        """``"super-twisting"``, ``"reaching"`` or None: which conditions certify checks."""
        if self.twisting is not None:
            return "super-twisting"
        return "reaching" if self.reaching is not None else None

    @property
    def checked(self) -> tuple[str, ...]:
        """The gains the conditions read."""
        if self.twisting is not None:
            return tuple(self.twisting)
        return (self.reaching,) if self.reaching is not None else ()

    def validate(self, law: str, gain_names: tuple[str, ...]) -> None:
        """Refuse hooks that name gains the law does not declare.

        Raises:
            ConfigError: a named gain is not among ``gain_names``, a pair is not two names,
                or a describing term is unknown.
        """
        if self.twisting is not None and (not isinstance(self.twisting, tuple)
                                          or len(self.twisting) != 2):
            raise ConfigError(f"controller {law!r}: twisting gains must be a pair of gain "
                              f"names, got {self.twisting!r}")
        named = [self.surface, self.reaching, *(self.twisting or ()),
                 *(g for g, _ in self.describing)]
        foreign = [g for g in named if g is not None and g not in gain_names]
        if foreign:
            raise ConfigError(f"controller {law!r}: its theory names gain(s) "
                              f"{', '.join(map(repr, foreign))} that it does not declare "
                              f"(its gains: {', '.join(gain_names) or 'none'})")
        bad = [t for _, t in self.describing if t not in DESCRIBING_TERMS]
        if bad:
            raise ConfigError(f"controller {law!r}: describing terms {bad} unknown; "
                              f"allowed: {', '.join(DESCRIBING_TERMS)}")

    def harmonic(self, gains: Mapping[str, Any], joint: int, amplitude: float, omega: float,
                 df: Callable[[float, bool], float]) -> complex | None:
        """``N(A, ω)`` at ``joint`` from :attr:`describing` (None: none declared), with
        ``df(A, root)`` the describing function of ``sw`` (or of ``|s|^½ sw``)."""
        if not self.describing:
            return None
        total = 0j
        for g, term in self.describing:
            k = float(gains[g][0, joint])
            if term == "linear":
                total += k
            elif term == "switch":
                total += k * df(amplitude, False)
            elif term == "root":
                total += k * df(amplitude, True)
            else:
                total += k * df(amplitude, False) / (1j * omega)
        return complex(total)


@lru_cache(maxsize=4096)
def switching_df(switch: Callable[..., Any], kind: str, eps: float, amplitude: float,
                 root: bool = False) -> float:
    """The describing function of the switching function ``switch(s, kind, eps)`` (or,
    with ``root``, of ``|s|^½ sw(s)``) at ``amplitude`` [rad/s]
    (:func:`arm3dof.theory.describing.static_df`); cached."""
    from ..theory.describing import static_df

    def f(x: np.ndarray) -> np.ndarray:
        sw = switch(x, kind, eps)
        return np.sqrt(np.abs(x)) * sw if root else sw

    return static_df(f, amplitude)
