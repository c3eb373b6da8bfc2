"""Start-up: ``import arm3dof`` and the command's parser load none of the heavy libraries;
the lazy names are the same objects as before; a Ctrl-C, a user's plug-in that exits, a
broken shipped scenario or an output inside the package are each one line, never a
traceback or a silent exit."""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import arm3dof
from _cli import cli
from arm3dof.cli import COMMANDS, _build_parser, get_parser
from arm3dof.scenarios import catalog, scenario

PY = sys.executable
PACKAGE = Path(arm3dof.__file__).resolve().parent
HEAVY = ("numpy", "pinocchio", "scipy", "matplotlib", "pyswarms", "casadi", "pandas", "dask",
         "meshcat", "trimesh", "yourdfpy", "collada")
SHORT = ["--duration", "0.05"]


def _loaded_after(code: str) -> set[str]:
    """The heavy top-level packages a fresh interpreter holds after running ``code``."""
    probe = code + textwrap.dedent(f"""
        import sys
        print(sorted({{m.split(".")[0] for m in sys.modules}} & set({HEAVY!r})))
        """)
    proc = subprocess.run([PY, "-c", probe], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return set(eval(proc.stdout.strip().splitlines()[-1]))  # noqa: S307 - our own print


def _main_of(argv: list[str]) -> str:
    return textwrap.dedent(f"""
        from arm3dof.cli import main
        try:
            main({argv!r})
        except SystemExit:
            pass
        """)


# -- what start-up loads ------------------------------------------------------------------
def test_import_loads_no_heavy_library():
    assert _loaded_after("import arm3dof, arm3dof.cli") == set()


@pytest.mark.parametrize("argv", [["--help"], ["--version"], ["robots", "--help"],
                                  ["report", "--help"], ["nosuchcommand"]])
def test_light_commands_load_no_heavy_library(argv):
    assert _loaded_after(_main_of(argv)) == set()


def test_run_parser_loads_no_pinocchio():
    """`run --help` needs the controllers' names and options (NumPy), not the dynamics."""
    loaded = _loaded_after(_main_of(["run", "--help"]))
    assert "pinocchio" not in loaded and "matplotlib" not in loaded
    assert loaded <= {"numpy"}


# -- the lazy package face ------------------------------------------------------------------
def test_every_public_name_resolves_and_is_listed():
    for name in arm3dof.__all__:
        assert getattr(arm3dof, name) is not None, name
    assert set(arm3dof.__all__) <= set(dir(arm3dof))
    with pytest.raises(AttributeError, match="no attribute 'nosuchname'"):
        arm3dof.nosuchname  # noqa: B018


def test_public_names_are_the_defining_modules_objects():
    from arm3dof.controllers import STSMC
    from arm3dof.scenarios import load_scenario
    from arm3dof.simulate import simulate
    from arm3dof.studies.experiment import run_experiment

    assert arm3dof.simulate is simulate and callable(arm3dof.simulate)
    assert arm3dof.run_experiment is run_experiment
    assert arm3dof.load_scenario is load_scenario
    assert arm3dof.STSMC is STSMC


def test_simulate_stays_the_function_when_its_module_loads_first():
    """``arm3dof.simulate`` is also a submodule: importing it first (as any module that
    needs it does) must not leave the module where the function belongs."""
    code = textwrap.dedent("""
        import arm3dof.simulate
        import arm3dof
        from arm3dof import simulate
        print(type(arm3dof.simulate).__name__, type(simulate).__name__)
        """)
    proc = subprocess.run([PY, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["function", "function"]


# -- the lazily built parser says what the full one says -----------------------------------
def _subparser(parser, name):
    action = next(a for a in parser._actions if a.dest == "command")
    return action.choices[name]


def test_top_level_help_is_the_full_parsers():
    assert _build_parser(set()).format_help() == get_parser().format_help()


@pytest.mark.parametrize("command", [n for _, _, helps in COMMANDS for n in helps])
def test_each_commands_parser_is_the_full_parsers(command):
    lazy, full = _build_parser({command}), get_parser()
    assert _subparser(lazy, command).format_help() == _subparser(full, command).format_help()
    assert lazy.format_help() == full.format_help()


# -- Ctrl-C while the command's modules load -------------------------------------------------
_INTERRUPT_AT = """
import os, signal, sys
class Interrupt:
    def find_spec(self, name, path=None, target=None):
        if name == {module!r}:
            os.kill(os.getpid(), signal.SIGINT)
        return None
sys.meta_path.insert(0, Interrupt())
sys.argv = ["arm3dof", *{argv!r}]
from arm3dof.cli import main  # what the console script does
sys.exit(main())
"""


@pytest.mark.parametrize(("module", "argv"), [("numpy", ["run", "step"]),
                                              ("arm3dof.cli.tune", ["tune", "--help"]),
                                              ("pinocchio", ["robots"])])
def test_ctrl_c_while_a_command_loads(tmp_path, module, argv):
    proc = subprocess.run([PY, "-c", _INTERRUPT_AT.format(module=module, argv=argv)],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.strip().splitlines() == ["arm3dof: interrupted"]
    assert list(tmp_path.iterdir()) == []


# -- a broken shipped scenario breaks only the command that uses it --------------------------
@pytest.fixture
def broken_scenarios(tmp_path, monkeypatch):
    """The shipped scenarios plus one malformed ``zzbroken.toml`` (a copy, not the package)."""
    where = tmp_path / "shipped"
    where.mkdir()
    for name in catalog.available_scenarios():
        shutil.copy(catalog.builtin_dir() / f"{name}.toml", where)
    (where / "zzbroken.toml").write_text("[reference\nkind = 'step'\n")
    monkeypatch.setattr(catalog, "builtin_dir", lambda: where)
    monkeypatch.setattr(scenario, "_builtin_dir", lambda: where)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    return where


def test_broken_scenario_leaves_other_commands_working(broken_scenarios):
    code, out, _ = cli(["--version"])
    assert code == 0 and out.startswith("arm3dof ")
    code, out, _ = cli(["run", "--help"])
    assert code == 0 and "zzbroken" in out  # listed: it is there, only broken
    assert cli(["robots"])[0] == 0
    code, _, err = cli(["run", "step", *SHORT, "--out", "ok"])
    assert code == 0, err
    assert (Path("ok") / "manifest.json").is_file()


def test_broken_scenario_is_one_line_where_it_is_used(broken_scenarios):
    code, out, err = cli(["run", "zzbroken", *SHORT, "--out", "bad"])
    assert code == 3
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert lines[0].startswith("arm3dof: error: ") and "zzbroken.toml: malformed TOML" in lines[0]
    assert not Path("bad").exists()


def test_closed_loop_listing_skips_a_broken_file(broken_scenarios):
    names = scenario.closed_loop_scenarios()
    assert "step" in names and "openloop" not in names and "zzbroken" not in names


# -- no output inside the package --------------------------------------------------------------
def _package_snapshot() -> set[Path]:
    return {p for p in PACKAGE.rglob("*") if "__pycache__" not in p.parts}


def test_out_inside_the_package_is_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    before = _package_snapshot()
    (tmp_path / "link").symlink_to(PACKAGE / "scenarios")
    for out in (PACKAGE / "scenarios" / "new-run", PACKAGE / "new-run", tmp_path / "link" / "x"):
        code, _, err = cli(["run", "step", *SHORT, "--out", str(out)])
        assert code == 3, out
        assert err.count("\n") == 1 and "inside arm3dof's own package directory" in err
    assert _package_snapshot() == before


def test_default_out_inside_the_package_is_refused(monkeypatch):
    monkeypatch.chdir(PACKAGE / "scenarios")
    before = _package_snapshot()
    code, _, err = cli(["run", "step", *SHORT])
    assert code == 3
    assert "the default output directory" in err and "give --out" in err
    assert _package_snapshot() == before


# -- a plug-in that exits --------------------------------------------------------------------
PLUGIN_TAIL = """
from arm3dof.controllers import Controller, Design


class Exits(Controller):
    name = "exits_on_import"
    gain_names = ("kp",)
"""


@pytest.mark.parametrize("body", ["import sys\nsys.exit(0)\n", "raise SystemExit\n",
                                  "class Stop(BaseException):\n    pass\n\nraise Stop('bye')\n"])
def test_plugin_exiting_at_import_is_an_error(tmp_path, monkeypatch, body):
    monkeypatch.chdir(tmp_path)
    plugin = tmp_path / "exiting_plugin.py"
    plugin.write_text(body + PLUGIN_TAIL)
    spec = f"{plugin}:Exits"
    code, out, err = cli(["run", "step", *SHORT, "--controller", spec, "--out", "o"])
    assert code == 3
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("arm3dof: error: ")
    assert str(plugin) in lines[0] and "Exits" in lines[0]
    assert not (tmp_path / "o").exists()


def test_plugin_exiting_through_the_real_entry_point(tmp_path):
    plugin = tmp_path / "exiting_plugin.py"
    plugin.write_text("import sys\nsys.exit(0)\n" + PLUGIN_TAIL)
    proc = subprocess.run([PY, "-m", "arm3dof", "controllers", "--load", f"{plugin}:Exits"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 3
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "exiting_plugin.py:Exits" in proc.stderr and "sys.exit(0)" in proc.stderr


# -- one message format ----------------------------------------------------------------------
def test_library_warnings_read_like_the_commands_own(tmp_path):
    """A library logger's warning (Kinova's default STSMC gains) prints as
    ``arm3dof: warning: …``, like the warnings the commands print themselves."""
    proc = subprocess.run([PY, "-m", "arm3dof", "run", "step", "--robot", "kinova", *SHORT,
                           "--backend", "numpy", "--out", "k"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert any(line.startswith("arm3dof: warning: stsmc on kinova") for line in lines), lines
    assert not any(line.startswith(("WARNING", "INFO")) for line in lines), lines
