"""Completing a law's declaration when its class is defined.

A law may declare its gains as a :class:`~.schema.GainSchema` (``schema = ...``) or with the
shorter class attributes ``gain_names`` (and ``gain_doc``, ``strictly_positive``,
``shared_vector``, ``bound_factors``), and its theory as a :class:`~.theory.Theory`
(``theory = ...``) or with ``twisting_gains``, ``reaching_gain`` and ``has_surface`` (a
surface gain named ``c``). :func:`complete` builds the one form from the other, so every
reader finds both (README "Adding a controller")."""

from __future__ import annotations

from typing import Any

from .schema import GainSchema
from .theory import Theory

__all__ = ["complete"]


def complete(cls: Any) -> None:
    """Fill in ``cls.schema`` or its views (``gain_names``, ``gain_doc``,
    ``strictly_positive``), and ``cls.theory`` or its views (``twisting_gains``,
    ``reaching_gain``, ``has_surface``), from whichever the class declares."""
    own = vars(cls)
    if "schema" not in own and "gain_names" in own:
        cls.schema = GainSchema.of(
            cls.gain_names, getattr(cls, "gain_doc", {}), getattr(cls, "strictly_positive", ()),
            shared_vector=bool(getattr(cls, "shared_vector", False)),
            bound_factors=tuple(getattr(cls, "bound_factors", (0.2, 5.0))))
    if hasattr(cls, "schema"):
        cls.gain_names, cls.gain_doc = cls.schema.names, cls.schema.doc
        cls.strictly_positive = cls.schema.positive
    legacy = {"twisting_gains", "reaching_gain", "has_surface"} & set(own)
    if "theory" not in own and legacy:
        surface = "c" if cls.has_surface and "c" in getattr(cls, "gain_names", ()) else None
        cls.theory = Theory(surface=surface, twisting=cls.twisting_gains,
                            reaching=cls.reaching_gain, describing=cls.theory.describing)
    t = cls.theory
    cls.twisting_gains, cls.reaching_gain = t.twisting, t.reaching
    cls.has_surface = bool(cls.has_surface or t.surface is not None)
