"""The public API: every exported name resolves (ruff's RUF022 keeps each ``__all__`` sorted)."""

from __future__ import annotations

import importlib
import pkgutil

import pytest

import arm3dof

MODULES = sorted(
    m.name for m in pkgutil.walk_packages(arm3dof.__path__, prefix="arm3dof.")
    if not m.name.endswith("__main__")
)


@pytest.mark.parametrize("name", ["arm3dof", *MODULES])
def test_exported_names_resolve(name):
    module = importlib.import_module(name)
    exported = getattr(module, "__all__", None)
    if exported is None:
        pytest.skip(f"{name} has no __all__")
    missing = [n for n in exported if not hasattr(module, n)]
    assert missing == [], missing
    assert len(set(exported)) == len(exported)


def test_version_matches_the_package_metadata():
    from importlib.metadata import version

    assert arm3dof.__version__ == version("arm3dof")
