"""The preset registry: built-in presets and installed ones, and :func:`preset_for`.

A preset is named by a *spec*:

* a registered name: a built-in (:data:`BUILTIN_PRESETS`, ``"package.module:ATTRIBUTE"``
  imported on first use, so the library has no import edge into a preset's package) or an
  entry point of the group ``arm3dof.presets`` (an installed package's
  ``[project.entry-points."arm3dof.presets"] mylab = "mylab.presets:PRESET"``), whose object
  is a :class:`~arm3dof.presets.preset.Preset` or the path of a preset TOML file;
* ``package.module:ATTRIBUTE``, the same from any importable module;
* the path of a preset TOML file (:func:`~arm3dof.presets.preset.load_preset`).

:func:`preset_for` asks every registered preset, built-ins first and then the installed
ones by name, whether a robot is its arm, and gives the first that says yes. The installed
entry points are read once per process (reading them costs about 10 ms).
"""

from __future__ import annotations

import importlib
import os
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path
from typing import TYPE_CHECKING

from ..exceptions import ConfigError, UnknownName
from .preset import Preset, load_preset

if TYPE_CHECKING:
    from ..robots.robot import Robot

__all__ = ["BUILTIN_PRESETS", "ENTRY_POINT_GROUP", "available_presets", "get_preset",
           "preset_for"]

#: Built-in presets: name -> ``"module:attribute"`` of the :class:`Preset`.
BUILTIN_PRESETS: dict[str, str] = {"thesis": "arm3dof.thesis:PRESET"}
#: The entry-point group installed packages register presets in.
ENTRY_POINT_GROUP = "arm3dof.presets"

#: Loaded presets: spec -> preset.
_loaded: dict[str, Preset] = {}
#: The installed presets' entry points by name (read on first use), or None.
_installed: dict[str, EntryPoint] | None = None


def _entry_points() -> dict[str, EntryPoint]:
    global _installed
    if _installed is None:
        found: dict[str, EntryPoint] = {}
        for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
            if ep.name in BUILTIN_PRESETS:
                raise ConfigError(f"the preset plug-in {ep.name!r} ({ep.value}) takes the "
                                  "name of a built-in preset; give it another name")
            found.setdefault(ep.name, ep)
        _installed = found
    return _installed


def available_presets() -> dict[str, str]:
    """Registered presets: name -> where they come from (built-ins, then entry points)."""
    out = dict(BUILTIN_PRESETS)
    out.update({name: f"entry point {ep.value}" for name, ep in _entry_points().items()})
    return out


def get_preset(spec: str | Path) -> Preset:
    """The preset ``spec`` names (see the module docstring).

    Raises:
        UnknownName: not a registered name, module attribute or preset file.
        ConfigError: it loads, but is not a valid preset.
    """
    key = str(spec)
    if key in _loaded:
        return _loaded[key]
    if key in BUILTIN_PRESETS:
        preset = _check(_attribute(BUILTIN_PRESETS[key], key), key)
    elif isinstance(spec, Path) or key.endswith(".toml"):
        preset = load_preset(key)
    elif ":" in key and not os.path.exists(key):
        preset = _check(_attribute(key, key), None)
    else:
        preset = _entry_point(key)
    _loaded[key] = preset
    return preset


def preset_for(robot: Robot) -> Preset | None:
    """The first registered preset whose arm ``robot`` is, or None (no published figures)."""
    for name in BUILTIN_PRESETS:
        if (preset := get_preset(name)).matches(robot):
            return preset
    for name in _entry_points():
        if (preset := get_preset(name)).matches(robot):
            return preset
    return None


def _attribute(spec: str, name: str) -> object:
    module, _, attr = spec.partition(":")
    try:
        return getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"preset {name!r} ({spec}) failed to load: {exc}") from None


def _entry_point(name: str) -> Preset:
    ep = _entry_points().get(name)
    if ep is not None:
        try:
            obj = ep.load()
        except Exception as exc:  # noqa: BLE001 - a broken plug-in: one line
            raise ConfigError(f"the preset plug-in {name!r} ({ep.value}) failed to load: "
                              f"{exc}") from None
        if isinstance(obj, str | os.PathLike):
            obj = load_preset(Path(obj))
        return _check(obj, name)
    raise UnknownName("preset (or 'module:ATTRIBUTE', or a preset TOML file)", name,
                      available_presets())


def _check(obj: object, name: str | None) -> Preset:
    if not isinstance(obj, Preset):
        raise ConfigError(f"preset {name!r} is a {type(obj).__name__}, not an "
                          "arm3dof.presets.Preset (or the path of a preset TOML file)")
    if name is not None and obj.name != name:
        raise ConfigError(f"preset {name!r} says its name is {obj.name!r}; they must match")
    return obj
