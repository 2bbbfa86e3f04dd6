"""The house rules of the layout (issue 13), checked on the source so they stay true.

Each rule reads the files as text or as an AST; nothing here runs the pipeline. A failure names
the file and line that break the rule.
"""

from __future__ import annotations

import ast
import importlib
import pkgutil
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "jaxshade"
MAX_FUNCTION_LINES = 100


def _python_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*.py") if "__pycache__" not in p.parts)


def _imported_modules(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``path`` (relative ones resolved)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    rel = path.relative_to(ROOT).with_suffix("")
    package = list(rel.parts[:-1]) if rel.name != "__init__" else list(rel.parts[:-1])
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            out.append((node.lineno, name))
            out += [(node.lineno, f"{name}.{a.name}") for a in node.names]
    return out


def test_only_the_command_line_imports_commands():
    """Layers run one way: the library and the experiments never import ``jaxshade.commands``."""
    offenders = []
    files = [p for p in _python_files(PACKAGE) if "commands" not in p.parts and p.name != "cli.py"]
    for path in files + _python_files(ROOT / "experiments"):
        for line, name in _imported_modules(path):
            if name == "jaxshade.commands" or name.startswith("jaxshade.commands."):
                offenders.append(f"{path.relative_to(ROOT)}:{line} imports {name}")
    assert not offenders, "\n".join(offenders)


def test_no_sys_path_edits_in_tests_or_experiments():
    """Tests and experiments share code through modules (pytest's ``pythonpath``, the package),
    not by editing ``sys.path``."""
    offenders = []
    for path in _python_files(ROOT / "tests") + _python_files(ROOT / "experiments"):
        for node in ast.walk(ast.parse(path.read_text())):
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr in ("insert", "append", "extend")
                and ast.unparse(node.func.value) == "sys.path"
            ):
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert not offenders, "sys.path edited at:\n" + "\n".join(offenders)


def _public_submodules() -> list[str]:
    import jaxshade

    names = (m.name for m in pkgutil.iter_modules(jaxshade.__path__))
    return sorted(n for n in names if not n.startswith("_"))


@pytest.mark.parametrize("name", _public_submodules())
def test_no_public_name_shadows_a_module(name):
    """``jaxshade.<name>`` is the module ``jaxshade/<name>`` itself, never a function of the
    same name (``import jaxshade.x as m`` must give the module)."""
    import jaxshade

    module = importlib.import_module(f"jaxshade.{name}")
    assert isinstance(getattr(jaxshade, name), types.ModuleType)
    assert getattr(jaxshade, name) is module


def test_no_function_over_the_length_limit():
    """No function or method in ``jaxshade/`` is longer than 100 lines (from its ``def`` to its
    last line, the docstring not counted): long functions are where the patches pile up."""
    long = []
    for path in _python_files(PACKAGE):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                first = node.body[0]
                if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                    n -= first.end_lineno - first.lineno + 1  # the docstring
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name}: {n} lines")
    assert not long, "\n".join(long)
