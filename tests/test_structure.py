"""The house rules of the layout, checked on the source so they stay true.

Each rule reads the files as text or as an AST; nothing here runs the pipeline. A failure names
the file and line that break the rule. The import order itself is written once, as the table
of ``docs/code-organisation.md``, and read from there.
"""

from __future__ import annotations

import ast
import importlib
import pkgutil
import re
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "jaxshade"
ORDER_PAGE = ROOT / "docs" / "code-organisation.md"
MAX_FUNCTION_LINES = 100
MAX_ROOT_ENTRIES = 12


def _python_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*.py") if "__pycache__" not in p.parts)


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in _python_files(PACKAGE)}


def _lazy_names() -> dict[str, str]:
    """The root's public name -> the module it is loaded from (``jaxshade._LAZY``)."""
    import jaxshade

    return {k: "jaxshade" + v for k, v in jaxshade._LAZY.items()}


def _runtime_nodes(tree: ast.AST):
    """Every node except those under ``if TYPE_CHECKING:`` (annotations only)."""
    todo = [tree]
    while todo:
        node = todo.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                todo.extend(child.orelse)
            else:
                todo.append(child)


def _imports(path: Path, *, runtime_only: bool = True) -> list[tuple[int, str]]:
    """(line, module) of every import in ``path``: relative ones resolved, ``from X import Y``
    resolved to the module ``X.Y`` when that is a module of the package, and the root's lazy
    public names (``from jaxshade import Renderer``) resolved to the module that defines them,
    so that importing through the root hides no edge."""
    tree = ast.parse(path.read_text(), filename=str(path))
    inside = path.is_relative_to(PACKAGE)
    if inside:
        name = _module_name(path)
        package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    lazy = _lazy_names()
    out = []
    nodes = _runtime_nodes(tree) if runtime_only else ast.walk(tree)
    for node in nodes:
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                if not inside:
                    continue
                base = package[: len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            for a in node.names:
                full = f"{mod}.{a.name}"
                if full in MODULES:
                    out.append((node.lineno, full))
                elif mod == "jaxshade" and a.name in lazy:
                    out.append((node.lineno, lazy[a.name]))
                else:
                    out.append((node.lineno, mod))
    return out


def _owner(module: str) -> str:
    """The package module that ``module`` (or one of its attributes) belongs to."""
    parts = module.split(".")
    while parts and ".".join(parts) not in MODULES:
        parts.pop()
    return ".".join(parts)


def _edges() -> dict[str, dict[str, int]]:
    """module -> {imported package module: first line}, runtime imports only."""
    out: dict[str, dict[str, int]] = {}
    for name, path in MODULES.items():
        targets: dict[str, int] = {}
        for line, mod in _imports(path):
            if mod == "jaxshade" or mod.startswith("jaxshade."):
                owner = _owner(mod)
                if owner and owner != name:
                    targets.setdefault(owner, line)
        out[name] = targets
    return out


def _stage(module: str) -> str:
    """The root entry a module lives in: ``jaxshade.rendering.raster.exact`` -> ``rendering``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _allowed_order() -> dict[str, set[str]]:
    """The table of ``docs/code-organisation.md``: folder -> the folders it may import."""
    rows = re.findall(r"^\| `(\w+)` \| (.+?) \|$", ORDER_PAGE.read_text(), flags=re.M)
    assert rows, f"{ORDER_PAGE.relative_to(ROOT)} has no import-order table"
    return {a: set(re.findall(r"`(\w+)`", b)) for a, b in rows}


def test_the_root_reads_as_the_pipeline():
    """At most 12 entries at the package root, and the order page lists each one."""
    entries = sorted(p.name for p in PACKAGE.iterdir() if p.name not in ("__pycache__", "py.typed"))
    assert len(entries) <= MAX_ROOT_ENTRIES, entries
    order = _allowed_order()
    stems = {e.removesuffix(".py") for e in entries} - {"__init__"}
    assert stems == set(order), f"entries {sorted(stems)} vs the order page's {sorted(order)}"


def test_imports_follow_the_documented_order():
    """Every import between root entries is one the order page allows (a back-edge fails)."""
    order = _allowed_order()
    bad = []
    for module, targets in _edges().items():
        src = _stage(module)
        for target, line in targets.items():
            dst = _stage(target)
            if dst not in (src, "__init__") and src != "__init__" and dst not in order[src]:
                path = MODULES[module].relative_to(ROOT)
                bad.append(f"{path}:{line} ({src}) imports {target} ({dst})")
    assert not bad, "\n".join(bad)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            connect(v)
    return found


def test_the_order_page_is_itself_without_circles():
    order = _allowed_order()
    assert not _cycles(order), _cycles(order)
    assert all(dep in order for deps in order.values() for dep in deps), order


def test_no_import_circle_between_modules():
    """No module reaches itself through imports (a package's ``__init__`` re-exporting its
    own modules is an edge like any other)."""
    graph = {m: set(t) for m, t in _edges().items()}
    assert not _cycles(graph), _cycles(graph)


def test_no_import_circle_between_root_folders():
    graph: dict[str, set[str]] = {}
    for module, targets in _edges().items():
        for target in targets:
            a, b = _stage(module), _stage(target)
            if a != b and "__init__" not in (a, b):
                graph.setdefault(a, set()).add(b)
    assert not _cycles(graph), _cycles(graph)


def test_the_cycle_finder_finds_a_back_edge():
    """The rule above can fail: a made-up back-edge is a circle."""
    graph = {"scene": {"errors"}, "topology": {"scene"}, "errors": set()}
    assert not _cycles(graph)
    graph["scene"].add("topology")
    assert _cycles(graph) == [["scene", "topology"]]


def test_nothing_but_the_command_line_and_tests_imports_cli():
    """The library and the experiments never import ``jaxshade.cli`` (it is argparse and
    formatting over the library, at the top of the order)."""
    offenders = []
    files = [p for p in _python_files(PACKAGE) if "cli" not in p.relative_to(PACKAGE).parts]
    for path in files + _python_files(ROOT / "experiments"):
        for line, name in _imports(path, runtime_only=False):
            if name == "jaxshade.cli" or name.startswith("jaxshade.cli."):
                offenders.append(f"{path.relative_to(ROOT)}:{line} imports {name}")
    assert not offenders, "\n".join(offenders)


def test_one_module_reads_and_writes_image_files():
    """Image files go through ``jaxshade/io/images.py`` alone (one set of rules for PNG
    depth, alpha and gray/RGB: ``docs/images.md``)."""
    codecs = ("png", "skimage.io", "imageio", "PIL")
    offenders = []
    for path in _python_files(PACKAGE):
        if path == PACKAGE / "io" / "images.py":
            continue
        for line, name in _imports(path, runtime_only=False):
            if any(name == c or name.startswith(c + ".") for c in codecs):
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

    assert name not in jaxshade.__all__, f"jaxshade.{name} is a public name and a module"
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


def test_the_public_names_and_their_eager_twin_agree():
    """``jaxshade._LAZY`` (what ``import jaxshade`` loads on first use) and the
    ``if TYPE_CHECKING:`` imports (what type checkers and IDEs see) name the same modules."""
    import jaxshade

    tree = ast.parse((PACKAGE / "__init__.py").read_text())
    block = next(n for n in tree.body if isinstance(n, ast.If) and "TYPE_CHECKING" in
                 ast.unparse(n.test))  # fmt: skip
    eager = {}
    for node in ast.walk(block):
        if isinstance(node, ast.ImportFrom):
            base = "." * node.level + (node.module or "")
            for a in node.names:
                module = f"{base}.{a.name}" if a.name in jaxshade._SUBMODULES else base
                eager[a.asname or a.name] = module.replace("..", ".")
    assert eager == jaxshade._LAZY


def test_dir_shows_the_public_api_only():
    import jaxshade

    shown = set(dir(jaxshade))
    assert set(jaxshade.__all__) <= shown
    assert not shown & {"Any", "TYPE_CHECKING", "annotations", "importlib", "_importlib"}
