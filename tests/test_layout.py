"""The layout rules of the package: no module outside ``controllers/`` names a registered
controller (everything a command needs comes from the registry), no import cycles, no
module over ~500 lines, no import from a higher layer of the tree (LAYERS), and no
identifier naming the thesis outside arm3dof/thesis/."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import arm3dof
from arm3dof.controllers import CONTROLLERS

PACKAGE = Path(arm3dof.__file__).parent
MODULES = sorted(PACKAGE.rglob("*.py"))


def _outside_controllers() -> list[Path]:
    # the package's face re-exports the built-in classes as the public API
    return [p for p in MODULES if "controllers" not in p.relative_to(PACKAGE).parts
            and p != PACKAGE / "__init__.py"]


def test_no_module_outside_controllers_names_a_controller():
    names = {n.lower() for n in CONTROLLERS}
    classes = {c.__name__ for c in CONTROLLERS.values()}
    assert {"pid", "smc", "stsmc"} <= names  # the test looks for something real
    found = []
    for path in _outside_controllers():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) \
                    and node.value.strip().lower() in names:
                found.append(f"{path.relative_to(PACKAGE)}:{node.lineno} {node.value!r}")
            elif isinstance(node, ast.Name | ast.alias):
                ident = node.id if isinstance(node, ast.Name) else node.name
                if ident in classes:
                    found.append(f"{path.relative_to(PACKAGE)}:{node.lineno} {ident}")
    assert found == []


def _imports(path: Path, runtime: bool = False) -> set[str]:
    """The arm3dof modules ``path`` imports (absolute dotted names, with the names imported
    from them); ``runtime``: not those under ``if TYPE_CHECKING:`` (annotations only)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip: set[int] = set()
    if runtime:
        for node in ast.walk(tree):
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                skip.update(id(n) for stmt in node.body for n in ast.walk(stmt))
    package = list(path.relative_to(PACKAGE.parent).with_suffix("").parts[:-1])
    out = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.startswith("arm3dof"):
                out.add(mod)
                out.update(f"{mod}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("arm3dof"))
    return out


def test_no_import_cycles():
    mods = {}
    for p in MODULES:
        rel = p.relative_to(PACKAGE.parent).with_suffix("")
        name = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        mods[name] = p
    graph = {m: {i for i in _imports(p) if i in mods and i != m} for m, p in mods.items()}
    # a package's __init__ re-exporting its own submodules is not a cycle of concepts
    graph = {m: {i for i in deps if not (mods[m].name == "__init__.py"
                                         and i.startswith(m + "."))}
             for m, deps in graph.items()}
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                cycles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert cycles == []


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_modules_stay_under_500_lines(path):
    assert len(path.read_text(encoding="utf-8").splitlines()) <= 500


# -- layers: the tree shows the data flow, and nothing imports upward ----------------------
#: Each top-level part of the package and its layer: a module may import its own part and
#: parts of lower layers only (imports under ``if TYPE_CHECKING:`` are annotations, not
#: dependencies). robot -> dynamics -> controllers -> simulate -> result -> metrics / viz /
#: report, studies above them, the app and the CLI on top.
LAYERS = {
    "exceptions": 0, "version": 0, "util": 0,
    "theory": 1,
    "robots": 2,
    "presets": 3,
    "outputs": 4,
    "model": 5,
    "controllers": 6, "thesis": 6,
    "native": 7,
    "export": 8,
    "simulate": 9,
    "scenarios": 10,
    "analysis": 11,
    "identify": 12, "viz": 12,
    "report": 13,
    "studies": 14,
    "app": 15,
    "cli": 16,
    "__init__": 17, "__main__": 17,
}


def _part(path: Path) -> str:
    rel = path.relative_to(PACKAGE)
    return rel.parts[0].removesuffix(".py") if len(rel.parts) > 1 or rel.stem != "__init__" \
        else "__init__"


def test_every_part_has_a_layer():
    parts = {_part(p) for p in MODULES}
    assert parts - set(LAYERS) == set()


def test_no_part_imports_a_higher_layer():
    upward = []
    for path in MODULES:
        here = _part(path)
        for mod in _imports(path, runtime=True):
            there = mod.split(".")[1]
            if there in LAYERS and LAYERS[there] > LAYERS[here]:
                upward.append(f"{path.relative_to(PACKAGE)} -> {mod}")
    assert upward == []


def _thesis_names(path: Path) -> list[str]:
    """Identifiers (not docstrings or strings) of ``path`` that name the thesis."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        ident = None
        if isinstance(node, ast.Name):
            ident = node.id
        elif isinstance(node, ast.Attribute):
            ident = node.attr
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            ident = node.name
        elif isinstance(node, ast.arg):
            ident = node.arg
        elif isinstance(node, ast.keyword):
            ident = node.arg
        elif isinstance(node, ast.alias):
            ident = node.asname or node.name
        if ident and "thesis" in ident.lower():
            found.append(f"{node.lineno} {ident}")
    return found


def test_only_the_thesis_package_names_the_thesis_in_code():
    """Everything specific to the thesis lives in arm3dof/thesis/ (a preset and its arm);
    the library asks :func:`arm3dof.presets.preset_for`. The issue allowed six modules
    outside; there are none."""
    named = {str(p.relative_to(PACKAGE)): _thesis_names(p) for p in MODULES
             if _part(p) != "thesis"}
    assert {k: v for k, v in named.items() if v} == {}
