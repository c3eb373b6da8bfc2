"""The options a run gives its controllers, declared once: :class:`ControllerOptions`.

Each option is one field of the dataclass: its type, default, allowed values, CLI flag and
help. Everything else follows from the fields: the constructor's validation
(:meth:`ControllerOptions.build`), the CLI flags (:func:`add_option_arguments`,
:func:`options_from_namespace`, :func:`unused_options`), the manifest (each law's
:func:`options_for`) and the native cache key (:meth:`ControllerOptions.key`). Adding an
option is adding a field; a law takes it by listing the name in its ``options`` and reads
it as ``self.<name>``.

A command takes one set of options for all the controllers it runs; each law keeps those
its class lists. A torque limit may be a number [N·m] (every joint), one per joint, or
``"urdf"``: the URDF's ``effort``.
"""

from __future__ import annotations

import argparse
import difflib
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import MISSING, Field, asdict, dataclass, field, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import ConfigError, InvalidGains

if TYPE_CHECKING:
    from ..robots.robot import Robot

#: a law's class (``arm3dof.controllers.Controller``; not imported here: no cycle)
Controller = Any

__all__ = [
    "OPTIONS",
    "ControllerOptions",
    "add_option_arguments",
    "choice",
    "option_flag",
    "options_for",
    "options_from_namespace",
    "select_options",
    "takers",
    "torque_limits",
    "unused_options",
]


def choice(allowed: Sequence[str]) -> Callable[[str], str]:
    """An argparse type: one of ``allowed`` (any case), with a "did you mean" otherwise."""

    def check(text: str) -> str:
        lower = {a.lower(): a for a in allowed}
        if text.lower() in lower:
            return lower[text.lower()]
        close = difflib.get_close_matches(text, allowed, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise argparse.ArgumentTypeError(
            f"invalid choice: {text!r} (choose from {', '.join(allowed)}){hint}")

    check.__name__ = "choice"
    return check


def _torque_limit_arg(text: str) -> float | str:
    if text == "urdf":
        return text
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a number [N·m] or 'urdf', got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"the torque limit must be > 0 and finite, got "
                                         f"{value}")
    return value


def _opt(help: str, *, choices: tuple[str, ...] = (), arg: Callable[[str], Any] | None = None,
         metavar: str | None = None, flag: str | None = None, action: str | None = None,
         explain: str = "") -> dict[str, Any]:
    """A field's metadata: its CLI flag and help (``{takers}`` is replaced by the laws that
    take it, ``{eps}`` by each law's default boundary layer), the allowed values, and why
    a law may not take it (``explain``)."""
    return {"help": help, "choices": choices, "arg": arg, "metavar": metavar, "flag": flag,
            "action": action, "explain": explain}


_SURFACE = " (law, switching and eps shape a sliding-mode law's surface term)"


@dataclass(frozen=True)
class ControllerOptions:
    """The controller options (each a field; see the module docstring).

    Attributes:
        law: ``"thesis"`` (the thesis's law) or ``"full"`` (adds the equivalent-control term
            ``−M c∘ė`` its Lyapunov argument needs; laws with a sliding surface only).
        switching: ``"sign"``, ``"tanh"`` (``tanh(s/eps)``) or ``"sat"``.
        eps: boundary layer of tanh/sat [rad/s]; None: the law's ``default_eps``.
        torque_limit: per-joint saturation ``|u| <= limit`` [N·m], scalar, ``(n,)`` or
            ``"urdf"`` (resolved by :func:`torque_limits` before a law is built).
        anti_windup: with torque limits, stop integrating while saturated.
    """

    law: str = field(default="thesis", metadata=_opt(
        "the thesis's sliding-mode law, or with the equivalent-control term −M c∘ė "
        "(default thesis; {takers})", choices=("thesis", "full"), explain=_SURFACE))
    switching: str = field(default="tanh", metadata=_opt(
        "switching function: tanh(s/eps), sign(s), sat(s/eps) (default tanh; {takers})",
        choices=("tanh", "sign", "sat"), explain=_SURFACE))
    eps: float | None = field(default=None, metadata=_opt(
        "boundary layer of tanh/sat [rad/s] (default: each law's, e.g. {eps})", arg=float,
        metavar="RAD/S", explain=_SURFACE))
    torque_limit: Any = field(default=None, metadata=_opt(
        "saturate |u| at this [N·m], or 'urdf' for the URDF's effort limits ({takers})",
        arg=_torque_limit_arg, metavar="N·m|urdf"))
    anti_windup: bool = field(default=True, metadata=_opt(
        "with a torque limit, keep integrating while saturated ({takers})",
        flag="--no-anti-windup", action="store_false"))

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def build(cls, law: str, takes: Iterable[str], given: Mapping[str, Any]
              ) -> ControllerOptions:
        """The options ``given`` to law ``law`` (which takes the names in ``takes``).

        Raises:
            InvalidGains: an unknown option, or one set that the law does not take.
        """
        takes = frozenset(takes)
        unknown = sorted(set(given) - set(cls.names()))
        if unknown:
            raise InvalidGains(f"{law}: unknown option(s) {', '.join(unknown)}; options are "
                               f"{', '.join(cls.names())}")
        foreign = [f for f in fields(cls) if f.name in given and f.name not in takes
                   and _is_set(given[f.name], f)]
        if foreign:
            why = next((f.metadata["explain"] for f in foreign if f.metadata["explain"]), "")
            raise InvalidGains(f"{law} takes no {', '.join(f.name for f in foreign)} "
                               f"option{why}; it takes {', '.join(sorted(takes)) or 'none'}")
        return cls(**given)

    def check(self) -> None:
        """Refuse a value outside a field's allowed values.

        Raises:
            InvalidGains: ``law`` or ``switching`` not among its choices.
        """
        for f in fields(self):
            allowed = f.metadata["choices"]
            value = getattr(self, f.name)
            if allowed and value not in allowed:
                quoted = " or ".join(map(repr, allowed)) if len(allowed) == 2 else allowed
                raise InvalidGains(f"{f.name} must be {'one of ' if len(allowed) > 2 else ''}"
                                   f"{quoted}, got {value!r}")

    def key(self) -> tuple[tuple[str, Any], ...]:
        """The options as a hashable, repr-stable tuple (a cache key part)."""
        def plain(x: Any) -> Any:
            if isinstance(x, np.ndarray | list | tuple):
                return tuple(float(v) for v in np.asarray(x, dtype=float).reshape(-1))
            return x

        return tuple((k, plain(v)) for k, v in asdict(self).items())


def _is_set(value: Any, f: Field[Any]) -> bool:
    """Whether ``value`` differs from the field's default (None counts as unset)."""
    default = None if f.default is MISSING else f.default
    if default is None:
        return value is not None
    return bool(value != default)


#: The controller options a command may set; each class says which of them it takes.
OPTIONS: tuple[str, ...] = ControllerOptions.names()


def option_flag(name: str) -> str:
    """The CLI flag of option ``name`` (``--torque-limit``, ``--no-anti-windup``)."""
    f = {f.name: f for f in fields(ControllerOptions)}[name]
    return f.metadata["flag"] or "--" + name.replace("_", "-")


def takers(name: str, controllers: Mapping[str, type[Controller]]) -> str:
    """The laws of ``controllers`` that take option ``name``, comma-separated (or ``none``)."""
    names = [n for n, c in controllers.items() if name in c.options]
    return ", ".join(names) or "none"


def add_option_arguments(parser: argparse.ArgumentParser,
                         controllers: Mapping[str, type[Controller]]) -> None:
    """Add one flag per option to ``parser`` (the group "controller options"); the help says
    which of ``controllers`` (the registered ones: ``CONTROLLERS``) take each."""
    laws = controllers
    g = parser.add_argument_group("controller options", "each law takes the options it lists "
                                  "(`arm3dof controllers`); the others ignore them")
    eps = ", ".join(f"{c.default_eps:g} {n}" for n, c in laws.items() if "eps" in c.options)
    for f in fields(ControllerOptions):
        meta = f.metadata
        text = meta["help"].format(takers=takers(f.name, laws), eps=eps)
        kw: dict[str, Any] = {"help": text}
        if meta["action"]:
            kw.update(dest=f.name, action=meta["action"])
        else:
            kw["type"] = choice(meta["choices"]) if meta["choices"] else meta["arg"]
            if f.default is not None:
                kw["default"] = f.default
            if meta["metavar"]:
                kw["metavar"] = meta["metavar"]
        g.add_argument(option_flag(f.name), **kw)


def options_from_namespace(ns: argparse.Namespace) -> dict[str, Any]:
    """The options of parsed arguments (from :func:`add_option_arguments`), by name."""
    return {name: getattr(ns, name) for name in ControllerOptions.names()}


def unused_options(options: Mapping[str, Any], classes: Sequence[type[Controller]],
                   controllers: Mapping[str, type[Controller]]) -> list[tuple[str, str]]:
    """The options set (not at their default) that none of ``classes`` takes, as
    ``(flag, laws of controllers that take it)`` pairs, for a note to the user."""
    out = []
    for f in fields(ControllerOptions):
        if f.name in options and _is_set(options[f.name], f) and not any(
                f.name in c.options for c in classes):
            out.append((option_flag(f.name), takers(f.name, controllers)))
    return out


def torque_limits(robot: Robot, spec: float | Sequence[float] | str | None
                  ) -> float | Sequence[float] | None:
    """The torque limits ``spec`` names for ``robot`` [N·m]: ``"urdf"`` becomes the URDF's
    effort limits, anything else is returned as it is.

    Raises:
        ConfigError: another string, or a URDF without a positive effort on every joint.
    """
    if not isinstance(spec, str):
        return spec
    if spec != "urdf":
        raise ConfigError(f"torque limit must be a number or 'urdf', got {spec!r}")
    eff = robot.effort
    if not np.all(eff > 0):
        raise ConfigError(f"{robot.name}: the URDF gives no effort limit for every joint")
    return [float(x) for x in eff]


def select_options(takes: Iterable[str], options: Mapping[str, Any]) -> dict[str, Any]:
    """The entries of ``options`` named in ``takes``, without the unset (None) ones.

    Raises:
        ConfigError: an unknown option name.
    """
    unknown = sorted(set(options) - set(OPTIONS))
    if unknown:
        raise ConfigError(f"unknown controller option(s) {unknown}; allowed: "
                          f"{', '.join(OPTIONS)}")
    takes = frozenset(takes)
    return {k: v for k, v in options.items() if k in takes and v is not None}


def options_for(cls: type[Controller], robot: Robot,
                options: Mapping[str, Any]) -> dict[str, Any]:
    """The options of ``options`` that law ``cls`` takes (unset ones dropped), torque limits
    resolved.

    Raises:
        ConfigError: an unknown option name, or a bad torque-limit string.
    """
    out = select_options(cls.options, options)
    if "torque_limit" in out:
        out["torque_limit"] = torque_limits(robot, out["torque_limit"])
    return out
