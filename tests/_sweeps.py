"""Shared by the sweep tests: one-line errors, URDFs with another mass."""

from __future__ import annotations

from pathlib import Path

from arm3dof.robots import bundled_urdf_dir


def one_line_error(code: int, err: str) -> str:
    """The error of a refused command: exit 3, one line on stderr, no traceback."""
    assert code == 3, err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.startswith("arm3dof: error:")]
    assert len(lines) == 1, err
    return lines[0]


def urdf_with_mass(tmp_path: Path, mass: str) -> Path:
    text = (bundled_urdf_dir() / "arm3dof.urdf").read_text()
    path = tmp_path / "myarm.urdf"
    path.write_text(text.replace('<mass value="5.0"/>', f'<mass value="{mass}"/>', 1))
    return path
