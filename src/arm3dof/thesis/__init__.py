"""Everything specific to the thesis ("Optimal Super Twisting Sliding Mode Control of 3-DOF
Manipulator"): its preset and the arm it belongs to, the closed-form model and kinematics,
and their cross-check against Pinocchio.

:data:`PRESET` is the thesis's :class:`~arm3dof.presets.Preset`, read from ``preset.toml``
(the gains of Tables 4.1–4.3, the PSO bounds of Tables 5.1/5.6/5.11, the step figures of
Tables 5.3–5.15); the library reaches it by name (``arm3dof.presets.get_preset("thesis")``)
or through :func:`arm3dof.presets.preset_for`, never by importing this package.
:mod:`.arm` recognises the arm, :mod:`.analytic` and :mod:`.kinematics` are the closed forms
of ``docs/model.md``, :mod:`.crosscheck` compares Pinocchio with them (``arm3dof check``).
"""

from __future__ import annotations

from pathlib import Path

from ..presets.preset import Preset, load_preset

__all__ = ["PRESET", "PRESET_FILE"]

#: The preset's data file.
PRESET_FILE = Path(__file__).with_name("preset.toml")
#: The thesis's preset.
PRESET: Preset = load_preset(PRESET_FILE)
