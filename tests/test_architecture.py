"""The package structure the code promises (README "Layout"): no import cycles between forksim's
packages, the lower floors free of MuJoCo and of the floors above them, and library modules free of
import-time side effects. Read from the source with `ast` (every import, function-level ones too),
and checked once in a fresh interpreter for what `import` really loads."""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys

import pytest

import forksim

SRC = pathlib.Path(forksim.__file__).resolve().parent

#: What each low floor may import from forksim (besides itself).
ALLOWED = {
    "errors": set(),
    "constants": set(),
    "jit": {"errors"},
    "resources": {"errors"},
    "schema": {"errors"},
    "outputs": {"errors"},
    "extras": {"errors"},
    "damper": {"errors", "constants", "jit", "schema", "outputs"},
    "terrain": {"errors", "constants", "resources", "schema", "outputs"},
    "log": {"errors", "jit"},
    "metrics": {"errors", "constants"},
}
#: Packages that must not import MuJoCo at all (numpy in, numbers out; pure hydraulics; profiles).
NO_MUJOCO = ("damper", "terrain", "metrics", "log")


def _unit(path: pathlib.Path) -> str:
    """The package (or top-level module) a source file belongs to: 'bike', 'errors', ..."""
    rel = path.relative_to(SRC).parts
    return rel[0].removesuffix(".py")


def _imports(path: pathlib.Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append(node.module)
            if node.module == "forksim":
                out += [f"forksim.{a.name}" for a in node.names]
    return out


def _graph() -> dict[str, set[str]]:
    g: dict[str, set[str]] = {}
    for path in SRC.rglob("*.py"):
        if path.name == "__main__.py" or path == SRC / "__init__.py":
            continue
        unit = _unit(path)
        deps = g.setdefault(unit, set())
        for name in _imports(path):
            parts = name.split(".")
            if parts[0] == "forksim" and len(parts) > 1 and parts[1] != unit:
                deps.add(parts[1])
    return g


def test_no_import_cycles_between_packages():
    g = _graph()
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(u: str) -> None:
        state[u] = 1
        path.append(u)
        for v in sorted(g.get(u, ())):
            if state.get(v) == 1:
                cycle = path[path.index(v):] + [v]
                pytest.fail("import cycle between forksim packages: " + " -> ".join(cycle))
            if v not in state:
                visit(v)
        path.pop()
        state[u] = 2

    for u in sorted(g):
        if u not in state:
            visit(u)


@pytest.mark.parametrize("unit", sorted(ALLOWED))
def test_low_floors_import_only_what_is_below_them(unit):
    extra = _graph().get(unit, set()) - ALLOWED[unit]
    assert not extra, f"forksim.{unit} imports forksim.{sorted(extra)}, above its floor"


@pytest.mark.parametrize("unit", NO_MUJOCO)
def test_lower_floors_do_not_import_mujoco(unit):
    for path in (SRC / unit).rglob("*.py"):
        bad = [n for n in _imports(path) if n.split(".")[0] == "mujoco"]
        assert not bad, f"{path.relative_to(SRC)} imports {bad}"


def test_importing_the_damper_or_forksim_loads_no_mujoco():
    code = ("import sys, forksim, forksim.damper, forksim.damper.auto, forksim.metrics.summary; "
            "print(sorted(m for m in ('mujoco', 'matplotlib', 'scipy.integrate') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def _module_level_calls(path: pathlib.Path):
    """Calls and assignments that run when the module is imported (not inside a def or class)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            continue
        yield from ast.walk(node)


def test_library_modules_have_no_import_time_side_effects():
    offenders = []
    for path in SRC.rglob("*.py"):
        if _unit(path) == "cli":
            continue   # the CLI is where the process is configured
        for node in _module_level_calls(path):
            text = ast.unparse(node) if isinstance(node, (ast.Call, ast.Assign, ast.Subscript)) else ""
            if "matplotlib.use(" in text or ("MUJOCO_GL" in text and isinstance(node, (ast.Assign, ast.Call))):
                offenders.append(f"{path.relative_to(SRC)}: {text[:80]}")
    assert not offenders, "import-time side effects: " + "; ".join(sorted(set(offenders)))


def test_the_package_and_its_docs_cite_nothing_outside_the_repository():
    """Docs and docstrings cite repository files and published sources only: a reader of a wheel
    or a fresh clone cannot follow a path to a sibling folder or a project-management note."""
    root = SRC.parents[1]
    texts = list(SRC.rglob("*.py")) + list(SRC.rglob("*.toml"))
    if (root / "README.md").is_file():        # a checkout (not an installed wheel): its docs too
        texts += [root / "README.md", *(root / "docs").glob("*.md"), *(root / "models").rglob("*.md")]
    outside = ("shared/design", "../shared", "shared/seed", "design note")
    hits = [f"{p.name}: {word}" for p in texts for word in outside if word in p.read_text(encoding="utf-8")]
    assert not hits, hits


def test_no_test_skips_on_forksims_own_modules():
    # a test that skips when forksim's own module is missing cannot fail for the bug it is for
    tests = pathlib.Path(__file__).resolve().parent
    offenders = []
    for path in tests.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr == "importorskip" and node.args
                    and isinstance(node.args[0], ast.Constant) and str(node.args[0].value).startswith("forksim")):
                offenders.append(f"{path.relative_to(tests)}:{node.lineno}")
    assert not offenders, offenders
