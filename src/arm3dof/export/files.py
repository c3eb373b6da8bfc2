"""An export directory: the controller's C, a CMake file, a README and a manifest, and the
check that a directory fits a run (the same arm, law, options and control period).

Files (docs/export.md): ``arm3dof_controller.h``, ``arm3dof_controller.c``,
``arm3dof_controller.hpp`` (a header-only C++17 wrapper, ``arm3dof::Controller``),
``CMakeLists.txt`` (a static library ``arm3dof_controller``), ``README.md`` (the law, the
gains baked in, the period, units, joint order, how to call it), ``manifest.json`` (what
:func:`check_export` compares: the controller model's fingerprint,
:func:`arm3dof.robots.fingerprint.fingerprint_digest`, the law, its options, the period).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..controllers.base import Controller
from ..outputs.atomic import atomic_write_json, atomic_write_text
from ..robots.fingerprint import fingerprint_digest
from ..robots.robot import Robot
from ..version import __version__
from .law import ExportedLaw, ExportError, law_options

__all__ = ["FILES", "FORMAT", "check_export", "manifest_of", "read_manifest", "write_export"]

#: the manifest's format tag
FORMAT = "arm3dof-controller/1"
#: the files of an export directory
FILES = ("arm3dof_controller.h", "arm3dof_controller.c", "arm3dof_controller.hpp",
         "CMakeLists.txt", "README.md", "manifest.json")


def manifest_of(law: ExportedLaw, robot: Robot, ctrl: Controller) -> dict[str, Any]:
    """manifest.json's content."""
    from ..native.build import casadi_version

    cls = type(ctrl)
    return {
        "format": FORMAT, "arm3dof_version": __version__, "casadi_version": casadi_version(),
        "robot": {"name": robot.name, "fingerprint": fingerprint_digest(ctrl.model.model),
                  "joints": list(law.joint_names)},
        "controller": law.name, "class": f"{cls.__module__}:{cls.__qualname__}",
        "gains": law.gains, "options": law.options, "h": law.h, "nv": law.nv,
        "nx": law.nx, "states": list(law.state_names), "instructions": law.instructions,
        "source_sha256": law.sha256,
    }


def _cmake() -> str:
    return """cmake_minimum_required(VERSION 3.10)
project(arm3dof_controller C)
# the exported controller as a static library: C99, libm only
add_library(arm3dof_controller STATIC arm3dof_controller.c)
set_target_properties(arm3dof_controller PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON
                      POSITION_INDEPENDENT_CODE ON)
target_include_directories(arm3dof_controller PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
if(NOT MSVC)
  # no contraction into fused multiply-adds: the arithmetic of arm3dof's own runs
  target_compile_options(arm3dof_controller PRIVATE -ffp-contract=off)
  target_link_libraries(arm3dof_controller PUBLIC m)
endif()
"""


def _hpp() -> str:
    return """// arm3dof_controller.hpp: a header-only C++17 wrapper of the exported controller.
// Link arm3dof_controller.c (compiled as C) beside it.
#ifndef ARM3DOF_CONTROLLER_HPP
#define ARM3DOF_CONTROLLER_HPP

#include <array>

#include "arm3dof_controller.h"

namespace arm3dof {

class Controller {
 public:
  static constexpr int nv = ARM3DOF_NV;          // joints, in the URDF's order
  static constexpr double period = ARM3DOF_H;    // control period [s]
  using Vector = std::array<double, ARM3DOF_NV>;

  Controller() noexcept { reset(); }

  // the law's internal state to its start (before the first step)
  void reset() noexcept { arm3dof_init(&state_); }

  // one control period: the torque [N m] at the measured state and the reference
  Vector step(const Vector &q, const Vector &v, const Vector &q_ref, const Vector &v_ref,
              const Vector &a_ref) noexcept {
    Vector u{};
    arm3dof_step(&state_, q.data(), v.data(), q_ref.data(), v_ref.data(), a_ref.data(),
                 u.data());
    return u;
  }

  // the same on raw arrays of nv values (u must not alias an input)
  void step(const double *q, const double *v, const double *q_ref, const double *v_ref,
            const double *a_ref, double *u) noexcept {
    arm3dof_step(&state_, q, v, q_ref, v_ref, a_ref, u);
  }

  const arm3dof_state &state() const noexcept { return state_; }
  static const char *version() noexcept { return arm3dof_version(); }

 private:
  arm3dof_state state_{};
};

}  // namespace arm3dof

#endif  // ARM3DOF_CONTROLLER_HPP
"""


def _readme(law: ExportedLaw, robot: Robot, command: str) -> str:
    rows = "\n".join(f"| {g} | {', '.join(f'{x:.6g}' for x in v)} |" for g, v in law.gains.items())
    opts = "\n".join(f"- {k}: {v}" for k, v in law.options.items())
    joints = "\n".join(f"{i}. {name}" for i, name in enumerate(law.joint_names))
    return f"""# {law.name} controller for {robot.name}, exported by arm3dof {__version__}

Written by `{command}`.

- Law: `{law.name}`, traced from its `control()` ({law.instructions:,} operations), with
  the model terms of the controller's model of {robot.name} baked in.
- Control period: ARM3DOF_H = {law.h:g} s (call `arm3dof_step` once per period).
- Joints: ARM3DOF_NV = {law.nv}; internal state: ARM3DOF_NX = {law.nx}
  ({', '.join(law.state_names) or 'none'}).
- Units: q [rad], v [rad/s], a_ref [rad/s²], u [N·m] (revolute joints; m, m/s, N for
  prismatic ones).

## Gains (baked in)

| gain | per joint |
|---|---|
{rows}

## Options

{opts}

## Joint order (the URDF's)

{joints}

## Calling it

```c
#include "arm3dof_controller.h"
arm3dof_state s;
double q[ARM3DOF_NV], v[ARM3DOF_NV], u[ARM3DOF_NV];
double q_ref[ARM3DOF_NV], v_ref[ARM3DOF_NV], a_ref[ARM3DOF_NV];
arm3dof_init(&s);                 /* once, before the first period */
/* every ARM3DOF_H seconds: read q, v; set the reference; then */
arm3dof_step(&s, q, v, q_ref, v_ref, a_ref, u);   /* send u to the drives */
```

Build: `cmake -S . -B build && cmake --build build` (a static library), or compile
`arm3dof_controller.c` with any C99 compiler and link libm. The code allocates nothing and
has no global state (one `arm3dof_state` per arm; calls on different states may run in
parallel). C++17: `#include "arm3dof_controller.hpp"` gives `arm3dof::Controller`
(`reset()`, `step(q, v, q_ref, v_ref, a_ref)` on `std::array`s). `manifest.json` names
the robot's fingerprint, the law, gains and options.
"""


def write_export(out: Path, law: ExportedLaw, robot: Robot, ctrl: Controller,
                 command: str) -> list[Path]:
    """Write the files of an export directory (:data:`FILES`) into ``out`` (made if missing)."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [atomic_write_text(out / "arm3dof_controller.h", law.header),
             atomic_write_text(out / "arm3dof_controller.c", law.source),
             atomic_write_text(out / "arm3dof_controller.hpp", _hpp()),
             atomic_write_text(out / "CMakeLists.txt", _cmake()),
             atomic_write_text(out / "README.md", _readme(law, robot, command))]
    paths.append(atomic_write_json(out / "manifest.json", manifest_of(law, robot, ctrl)))
    return paths


def read_manifest(folder: Path) -> dict[str, Any]:
    """An export directory's manifest, checked to be one.

    Raises:
        ExportError: a file is missing, or the manifest is not arm3dof's.
    """
    missing = [f for f in FILES if not (folder / f).is_file()]
    if missing:
        raise ExportError(f"{folder} is not an arm3dof export directory (no "
                          f"{', '.join(missing)}); write one with `arm3dof export`")
    try:
        meta = json.loads((folder / "manifest.json").read_text())
    except (OSError, ValueError) as exc:
        raise ExportError(f"{folder}/manifest.json is unreadable ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ExportError(f"{folder}/manifest.json is not an {FORMAT} manifest")
    return meta


def check_export(folder: Path, ctrl: Controller, h: float) -> dict[str, Any]:
    """The manifest of ``folder`` if it was exported for ``ctrl``'s arm (its model's
    fingerprint), law, options (after :meth:`~Controller.reset` for the run) and period
    ``h`` [s]; the gains are the directory's.

    Raises:
        ExportError: it was exported for something else; the message names the difference.
    """
    meta = read_manifest(folder)
    fp = fingerprint_digest(ctrl.model.model)
    robot = meta.get("robot", {})
    if robot.get("fingerprint") != fp:
        raise ExportError(f"{folder} was exported for another controller model "
                          f"({robot.get('name')}, or its --model; fingerprint differs) than "
                          "this run's")
    if meta.get("controller") != ctrl.name:
        raise ExportError(f"{folder} was exported for the law {meta.get('controller')!r}, "
                          f"this run's is {ctrl.name!r}")
    if abs(float(meta.get("h", -1.0)) - h) > 1e-12 * max(1.0, h):
        raise ExportError(f"{folder} was exported for a control period of "
                          f"{meta.get('h')} s, this run's is {h:g} s")
    opts = law_options(ctrl)
    theirs = meta.get("options", {})
    for k in sorted(set(opts) | set(theirs)):
        if opts.get(k) != theirs.get(k):
            raise ExportError(f"{folder} was exported with {k} = {theirs.get(k)!r}, this "
                              f"run's is {opts.get(k)!r}")
    return meta
