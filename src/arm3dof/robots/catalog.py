"""The named robots: the bundled thesis arms and the example-robot-data arms.

Their names, where their URDF (and SRDF) files lie, and :func:`available_robots`.
"""

from __future__ import annotations

import importlib.resources
import site
import sys
import sysconfig
from pathlib import Path

__all__ = [
    "BUNDLED_ROBOTS",
    "ERD_ROBOTS",
    "ERD_SRDF",
    "available_robots",
    "bundled_urdf_dir",
    "erd_robots_dir",
]

#: Bundled robots: name -> file under ``urdf/``.
BUNDLED_ROBOTS: dict[str, str] = {
    "arm3dof": "arm3dof.urdf",
    "arm3dof-rods": "arm3dof_rods.urdf",
}

#: example-robot-data robots: name -> (URDF path under ``robots/``, joints locked by default).
#: Their SRDF (for named configurations) is :data:`ERD_SRDF`.
ERD_ROBOTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "double_pendulum": ("double_pendulum_description/urdf/double_pendulum.urdf", ()),
    "kinova": ("kinova_description/robots/kinova.urdf", ()),
    "panda": (
        "panda_description/urdf/panda.urdf",
        ("panda_finger_joint1", "panda_finger_joint2"),
    ),
    "so100": ("so_arm_description/urdf/so100.urdf", ()),
    "ur3": ("ur_description/urdf/ur3_robot.urdf", ()),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", ()),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", ()),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", ()),
    "z1": ("z1_description/urdf/z1.urdf", ()),
}

#: example-robot-data SRDF files (named configurations): name -> path under ``robots/``.
ERD_SRDF: dict[str, str] = {
    "kinova": "kinova_description/srdf/kinova.srdf",
    "panda": "panda_description/srdf/panda.srdf",
    "ur5": "ur_description/srdf/ur5.srdf",
    "xarm7": "xarm_description/srdf/xarm7.srdf",
    "z1": "z1_description/srdf/z1.srdf",
}


def bundled_urdf_dir() -> Path:
    """The directory holding the bundled URDFs (inside the wheel, or the checkout's ``urdf/``)."""
    inside = Path(str(importlib.resources.files("arm3dof"))) / "urdf"
    if inside.is_dir():
        return inside
    checkout = Path(__file__).resolve().parents[3] / "urdf"
    if checkout.is_dir():
        return checkout
    raise FileNotFoundError("the bundled URDF directory is missing from this installation")


def _bundled_by_path() -> dict[Path, str]:
    """Resolved path of each bundled URDF -> its bundled name."""
    d = bundled_urdf_dir()
    return {(d / f).resolve(): n for n, f in BUNDLED_ROBOTS.items()}


def erd_robots_dir() -> Path | None:
    """example-robot-data's ``robots`` directory, wherever the installed package put it."""
    roots = [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"], sys.prefix]
    roots += list(site.getsitepackages()) + [site.getusersitepackages()]
    for root in roots:
        for sub in ("cmeel.prefix/share/example-robot-data/robots",
                    "share/example-robot-data/robots"):
            cand = Path(root) / sub
            if cand.is_dir():
                return cand
    try:  # older wheels ship a Python module that knows the path
        import example_robot_data  # type: ignore[import-not-found]

        base = example_robot_data.getModelPath("ur_description/urdf/ur5_robot.urdf")
        return Path(base) / "robots"
    except Exception:  # noqa: BLE001 - any failure means "not installed"
        return None


def available_robots() -> list[str]:
    """Names :func:`load_robot` accepts: the bundled arms and the example-robot-data arms."""
    return sorted(BUNDLED_ROBOTS) + sorted(ERD_ROBOTS)
