"""Presets: the published gains, PSO bounds and reported figures of a particular arm.

The library asks one small interface for everything a publication fixes about an arm:
:func:`preset_for` gives the :class:`Preset` whose arm a robot is (or None), and the preset
answers per controller name with its gains, its PSO bounds and whether their vector shares
gains between the joints, and its reported figures per scenario. :mod:`.preset` holds the
data classes and the TOML reader, :mod:`.registry` the built-in presets (the thesis's,
:mod:`arm3dof.thesis`, loaded by name) and the installed ones (entry-point group
``arm3dof.presets``), so a lab ships the published gains of its own arm as one TOML file.
"""

from .preset import (
    ControllerPreset,
    Preset,
    ScenarioPreset,
    fingerprint_digest,
    load_preset,
    preset_from_table,
)
from .registry import (
    BUILTIN_PRESETS,
    ENTRY_POINT_GROUP,
    available_presets,
    get_preset,
    preset_for,
)

__all__ = ["BUILTIN_PRESETS", "ENTRY_POINT_GROUP", "ControllerPreset", "Preset",
           "ScenarioPreset", "available_presets", "fingerprint_digest", "get_preset",
           "load_preset", "preset_for", "preset_from_table"]
