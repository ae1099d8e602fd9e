"""The package's shape is checked, not hoped for: layering, no import circles, sizes.

Layers (docs/architecture.md): each module may import only from its own layer or below.
The one allowed exception: a result object's ``plot()`` method may import
:mod:`liftedilc.reporting.plots` lazily (python-control's convention of results that plot
themselves; the figure code lives with the figures).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent / "liftedilc"

#: Layer of each top-level module or subpackage (lower imports nothing higher).
LAYERS = {
    "errors": 0, "_validate": 0, "_version": 0, "outputs": 0, "jsonio": 0, "_forking": 0,
    "operators": 1,
    "lifting": 2,
    "laws": 3,
    "uncertainty": 4,
    "loops": 5, "observers": 5,
    "trialmap": 6, "simulate": 6, "noise": 6, "noreset": 6, "periodic": 6, "repetitive": 6,
    "certification": 7,
    "robust": 8, "robust_members": 8, "robust_factors": 8, "parameter_box": 8,
    "flexible_mode": 8, "mode_regions": 8,
    "synthesis": 9,
    "reporting": 10,
    "scenario": 10.5,
    "apps": 11,
    "cli": 12, "__main__": 12, "__init__": 12,
}

#: Largest module and function, in code lines: docstrings, comments and blank lines do not
#: count, so documentation is never the reason to split a function.
MAX_MODULE_LINES = 650
MAX_FUNCTION_LINES = 80


def _modules():
    return sorted(p for p in ROOT.rglob("*.py"))


def _unit(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    return rel.parts[0]


def _dotted(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = [p for p in rel.parts if p != "__init__"]
    return ".".join(["liftedilc", *parts])


def _imports(path: Path):
    """``(target module, inside a function named plot)`` for every liftedilc import."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    pkg = _dotted(path) if path.name == "__init__.py" else _dotted(path).rsplit(".", 1)[0]
    out = []

    def visit(node, in_plot):
        for child in ast.iter_child_nodes(node):
            plot = in_plot or (isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
                               and child.name == "plot")
            if isinstance(child, ast.ImportFrom):
                if child.level:
                    base = pkg.split(".")
                    base = base[: len(base) - (child.level - 1)]
                    mod = ".".join(base + ([child.module] if child.module else []))
                else:
                    mod = child.module or ""
                if mod.startswith("liftedilc"):
                    out.append((mod, plot))
            elif isinstance(child, ast.Import):
                out.extend((a.name, plot) for a in child.names
                           if a.name.startswith("liftedilc"))
            visit(child, plot)
    visit(tree, False)
    return out


def _layer_of(dotted: str) -> int | None:
    parts = dotted.split(".")
    if len(parts) < 2:
        return LAYERS["__init__"]
    return LAYERS.get(parts[1])


def test_every_module_has_a_layer():
    missing = {_unit(p) for p in _modules()} - set(LAYERS)
    assert not missing, f"add these to LAYERS and docs/architecture.md: {sorted(missing)}"


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_point_down_the_layers(path: Path):
    own = LAYERS[_unit(path)]
    bad = []
    for target, in_plot in _imports(path):
        layer = _layer_of(target)
        if layer is None or layer <= own:
            continue
        if in_plot and target.startswith("liftedilc.reporting"):
            continue
        bad.append(target)
    assert not bad, f"{path.name} (layer {own}) imports upward: {bad}"


def test_the_core_never_imports_an_application():
    for path in _modules():
        if _unit(path) in ("apps", "cli", "__main__"):
            continue
        targets = [t for t, _ in _imports(path)]
        assert not [t for t in targets if t.startswith("liftedilc.apps")], path


def test_the_bearing_never_imports_the_rotor():
    for path in (ROOT / "apps" / "amb").rglob("*.py"):
        assert not [t for t, _ in _imports(path) if t.startswith("liftedilc.apps.rotor")], path


def test_no_import_circles_between_modules():
    graph = {}
    for path in _modules():
        graph[_dotted(path)] = {t for t, in_plot in _imports(path) if not in_plot}
    # Resolve "from liftedilc.x import name" to the module x (or the package).
    nodes = set(graph)
    edges = {n: {t for t in ts if t in nodes and t != n} for n, ts in graph.items()}
    # Package __init__ modules re-export their children; a child importing its own
    # package's __init__ is the only kind of cycle Python resolves by design.
    for n in list(edges):
        edges[n] = {t for t in edges[n] if not n.startswith(t + ".")}
    seen, stack, cycles = set(), [], []

    def dfs(n):
        seen.add(n)
        stack.append(n)
        for t in edges[n]:
            if t in stack:
                cycles.append(stack[stack.index(t):] + [t])
            elif t not in seen:
                dfs(t)
        stack.pop()
    for n in sorted(edges):
        if n not in seen:
            dfs(n)
    assert not cycles, f"import circles: {cycles[:3]}"


def _docstring_lines(tree: ast.AST) -> set[int]:
    """Line numbers taken by docstrings (module, class and function) in ``tree``."""
    lines = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if (body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                    and isinstance(body[0].value.value, str)):
                lines.update(range(body[0].lineno, body[0].end_lineno + 1))
    return lines


def _code_lines(source: list[str], first: int, last: int, skip: set[int]) -> int:
    """Lines ``first..last`` (1-based) that hold code: not blank, comment or docstring."""
    return sum(1 for i in range(first, last + 1)
               if i not in skip and source[i - 1].strip()
               and not source[i - 1].strip().startswith("#"))


def test_code_line_count_ignores_docstrings_comments_and_blanks():
    text = 'def f(x):\n    """Doc.\n\n    More doc.\n    """\n    # why\n\n    return x\n'
    tree = ast.parse(text)
    fn = tree.body[0]
    assert _code_lines(text.splitlines(), fn.lineno, fn.end_lineno, _docstring_lines(tree)) == 2


def test_module_and_function_sizes():
    big_modules, big_functions = [], []
    for path in _modules():
        text = path.read_text(encoding="utf-8")
        source = text.splitlines()
        tree = ast.parse(text)
        skip = _docstring_lines(tree)
        n_module = _code_lines(source, 1, len(source), skip)
        if n_module > MAX_MODULE_LINES:
            big_modules.append((path.name, n_module))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = _code_lines(source, node.lineno, node.end_lineno, skip)
                if n > MAX_FUNCTION_LINES:
                    big_functions.append((f"{path.name}:{node.name}", n))
    assert not big_modules, f"modules over {MAX_MODULE_LINES} code lines: {big_modules}"
    assert not big_functions, (
        f"functions over {MAX_FUNCTION_LINES} code lines: {big_functions}")


def test_no_spec_citations():
    hits = [str(p.relative_to(ROOT)) for p in _modules()
            if "SPEC" in p.read_text(encoding="utf-8")]
    assert not hits, f"the code cites a document that is not in the repository: {hits}"
