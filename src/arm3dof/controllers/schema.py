"""A law's gain schema: the names of its gains in vector order, their units and sign rules,
how PSO's flat vector maps onto them, and the PSO box off a preset.

The schema is data, not code: a law declares it once (``schema = GainSchema(Gain(...),
...)``, or the older ``gain_names``/``gain_doc``/``strictly_positive`` class attributes,
from which one is built), and everything that checks, stores or searches gains reads it —
the constructor, ``gains.toml``, tuning. The default gains for an arm come from the law's
``default_gains(design)``; a *preset* (published gains of a lab's arm) is any table
``name -> value(s)`` that :meth:`GainSchema.check_table` accepts, so presets can be supplied
from outside the law's class.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import InvalidGains

__all__ = ["Gain", "GainSchema"]


@dataclass(frozen=True)
class Gain:
    """One gain: its name, a description with its unit (``"proportional [N·m/rad]"``), and
    whether it must be > 0 (``positive``; otherwise >= 0)."""

    name: str
    doc: str = ""
    positive: bool = False


@dataclass(frozen=True)
class GainSchema:
    """The gains of a law in vector order.

    Attributes:
        gains: the gains, in the order of the PSO vector.
        shared_vector: whether a tuning vector shares each gain between the joints (one
            entry per gain instead of one per joint), as the thesis's PID vector does.
        bound_factors: PSO bounds off a preset: these factors times the default gains.
    """

    gains: tuple[Gain, ...]
    shared_vector: bool = False
    bound_factors: tuple[float, float] = (0.2, 5.0)

    @classmethod
    def of(cls, names: Iterable[str], doc: Mapping[str, str] | None = None,
           positive: Iterable[str] = (), **kw: Any) -> GainSchema:
        """A schema from gain names, descriptions and the names that must be > 0."""
        doc, pos = dict(doc or {}), set(positive)
        return cls(tuple(Gain(g, doc.get(g, ""), g in pos) for g in names), **kw)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(g.name for g in self.gains)

    @property
    def doc(self) -> dict[str, str]:
        return {g.name: g.doc for g in self.gains if g.doc}

    @property
    def positive(self) -> frozenset[str]:
        return frozenset(g.name for g in self.gains if g.positive)

    # -- checking -------------------------------------------------------------------------
    def check(self, law: str, g: str, value: Any, n: int) -> np.ndarray:
        """Gain ``g`` of law ``law`` as a (B, n) array: a scalar (all joints), ``(n,)``, or
        ``(B, n)``/``(B, 1)``; finite and of the right sign.

        Raises:
            InvalidGains: not numeric, the wrong shape, non-finite or of the wrong sign (the
                message names the gain and the joint).
        """
        try:
            a = np.asarray(value, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise InvalidGains(f"{law}: gain {g!r} is not numeric: {value!r}") from None
        if a.ndim == 0 or (a.ndim == 1 and a.size == 1):
            a = np.full((1, n), float(a.reshape(-1)[0]))
        elif a.ndim == 2 and a.shape[1] == 1 and n != 1:
            a = np.repeat(a, n, axis=1)
        elif a.ndim == 1:
            if a.size != n:
                raise InvalidGains(f"{law}: gain {g!r} has {a.size} values; give 1 (all "
                                   f"joints) or {n} (one per joint)")
            a = a[None, :]
        elif a.ndim != 2 or a.shape[1] != n:
            raise InvalidGains(f"{law}: gain {g!r} must be (B, {n}), got {a.shape}")
        strict = g in self.positive
        if np.isfinite(a).all() and bool((a > 0).all() if strict else (a >= 0).all()):
            return a  # the common case at once; the loop below names the first bad value
        for row in a:
            for j, x in enumerate(row):
                if not np.isfinite(x):
                    raise InvalidGains(f"{law}: gain {g!r} of joint {j + 1} is {x}")
                if strict and not x > 0:
                    raise InvalidGains(f"{law}: gain {g!r} of joint {j + 1} must be > 0, "
                                       f"got {x}")
                if x < 0:
                    raise InvalidGains(f"{law}: gain {g!r} of joint {j + 1} must be >= 0, "
                                       f"got {x}")
        return a

    def check_table(self, law: str, gains: Mapping[str, Any], n: int) -> dict[str, np.ndarray]:
        """Every gain of ``gains`` checked (:meth:`check`), none missing or unknown.

        Raises:
            InvalidGains: a gain missing, unknown or invalid.
        """
        if not isinstance(gains, Mapping):
            raise InvalidGains(f"{law}: the gains must be a table of name = value(s), got "
                               f"{type(gains).__name__}")
        unknown = sorted(set(gains) - set(self.names))
        missing = [g for g in self.names if g not in gains]
        if unknown or missing:
            raise InvalidGains(f"{law}: gains {self.names} are required"
                               + (f"; unknown: {unknown}" if unknown else "")
                               + (f"; missing: {missing}" if missing else ""))
        return {g: self.check(law, g, gains[g], n) for g in self.names}

    # -- the tuning vector ------------------------------------------------------------------
    def vector_layout(self, n: int, per_joint: bool = False) -> list[tuple[str, int]]:
        """How a flat gain vector maps to gains: ``[(name, size), ...]``: ``n`` entries per
        gain, or one shared by all joints when :attr:`shared_vector` and not ``per_joint``."""
        size = 1 if self.shared_vector and not per_joint else n
        return [(g, size) for g in self.names]

    def from_vector(self, law: str, x: Any, n: int,
                    per_joint: bool = False) -> dict[str, np.ndarray]:
        """Flat vectors ``(B, p)`` or ``(p,)`` split into gains of shape ``(B, size)``."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        layout = self.vector_layout(n, per_joint)
        p = sum(size for _, size in layout)
        if x.shape[1] != p:
            names = ", ".join(f"{g}[{s}]" for g, s in layout)
            raise InvalidGains(f"{law}: a gain vector for {n} joints has {p} entries "
                               f"({names}), got {x.shape[1]}")
        out, i = {}, 0
        for g, size in layout:
            out[g] = x[:, i:i + size]
            i += size
        return out

    def bounds(self, defaults: Mapping[str, Any], n: int,
               per_joint: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """PSO bounds :attr:`bound_factors` × ``defaults`` in vector order (a shared gain
        spans the joints' range)."""
        lo_f, hi_f = self.bound_factors
        lower, upper = [], []
        for g, size in self.vector_layout(n, per_joint):
            x = np.broadcast_to(np.asarray(defaults[g], dtype=float), (n,))
            lo, hi = lo_f * x, hi_f * x
            if size == 1:
                lo, hi = lo.min(keepdims=True), hi.max(keepdims=True)
            lower.append(lo)
            upper.append(hi)
        return np.concatenate(lower), np.concatenate(upper)
