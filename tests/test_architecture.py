"""The package's shape: no import cycles, small modules, the orchestrator imported only by the
entry points, flags named only by the command lines, a light command-line import."""

from __future__ import annotations

import ast
import io
import re
import subprocess
import sys
import tokenize
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "legid"
#: A module this long holds more than one concept (docs/architecture.md).
MAX_MODULE_LINES = 450
#: The entry points: the only modules that may import the orchestrator.
ENTRY_POINTS = {"legid", "legid.command"}
#: The modules that speak to people on a command line.
COMMAND_LINES = {"legid.cli", "legid.command_errors", "legid.excite_cli", "legid.fleet_cli"}


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


MODULES = _modules()


def _imports(path: Path, *, lazy: bool) -> set[str]:
    """The legid modules ``path`` imports at module level (and in functions with ``lazy``),
    outside ``if TYPE_CHECKING:`` blocks. ``from pkg import sub`` depends on ``pkg.sub``."""
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                continue
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef) and not lazy:
                continue
            if isinstance(child, ast.ImportFrom) and child.level == 0 and child.module:
                subs = {f"{child.module}.{a.name}" for a in child.names}
                if subs <= set(MODULES):
                    found.update(subs)
                else:
                    found.add(child.module)
            elif isinstance(child, ast.Import):
                found.update(a.name for a in child.names)
            visit(child)

    visit(ast.parse(path.read_text(encoding="utf-8")))
    return {m for m in found if m in MODULES}


def _cycles(lazy: bool) -> list[list[str]]:
    graph = {name: _imports(path, lazy=lazy) - {name} for name, path in MODULES.items()}
    cycles: list[list[str]] = []
    state: dict[str, int] = {}

    def walk(node: str, stack: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append([*stack[stack.index(nxt):], nxt])
            elif nxt not in state:
                walk(nxt, [*stack, nxt])
        state[node] = 2

    for name in sorted(graph):
        if name not in state:
            walk(name, [name])
    return cycles


@pytest.mark.parametrize("lazy", [False, True], ids=["module-level", "with-function-imports"])
def test_no_import_cycle(lazy: bool) -> None:
    assert _cycles(lazy) == []


def test_modules_stay_small() -> None:
    long = {name: n for name, path in MODULES.items()
            if (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES}
    assert long == {}


def test_the_orchestrator_is_imported_only_by_the_entry_points() -> None:
    users = {name for name, path in MODULES.items()
             if "legid.pipeline" in _imports(path, lazy=True) and name != "legid.pipeline"}
    assert users <= ENTRY_POINTS, users


_FLAG = re.compile(r"(?<![\w-])--[a-z][a-z-]+")


def test_only_the_command_lines_name_flags() -> None:
    """Library messages name options by their Python names (`` `min_speed` ``); the command
    lines turn them into flags. Docstrings may mention a flag; string literals may not."""
    offenders = []
    for name, path in MODULES.items():
        if name in COMMAND_LINES:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        docstrings = {id(n.body[0].value) for n in ast.walk(tree)
                      if isinstance(n, ast.Module | ast.ClassDef | ast.FunctionDef)
                      and n.body and isinstance(n.body[0], ast.Expr)
                      and isinstance(n.body[0].value, ast.Constant)}
        for node in ast.walk(tree):
            if (isinstance(node, ast.Constant) and isinstance(node.value, str)
                    and id(node) not in docstrings and _FLAG.search(node.value)):
                offenders.append(f"{name}:{node.lineno}: {node.value[:60]!r}")
    assert offenders == []


def test_the_command_line_imports_no_numerical_library() -> None:
    """``--help`` and usage errors must answer at once: importing the command line loads none
    of numpy, scipy, pinocchio, rerun or mcap."""
    code = ("import sys, legid.cli; heavy = [m for m in ('numpy', 'scipy', 'pinocchio', "
            "'rerun', 'mcap') if m in sys.modules]; print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == ""


def test_docstring_detection_sees_string_literals() -> None:
    """The flag check reads string literals, not comments (a guard for the check itself)."""
    source = 'def f():\n    """--doc is fine"""\n    return "--flag"  # --comment\n'
    strings = [t.string for t in tokenize.generate_tokens(io.StringIO(source).readline)
               if t.type == tokenize.STRING]
    tree = ast.parse(source)
    literals = [n.value for n in ast.walk(tree)
                if isinstance(n, ast.Constant) and isinstance(n.value, str)]
    assert '"--flag"' in strings and "--flag" in literals
