"""The import graph of liftedilc: no circle among the laws, loops, trial maps and
simulation (simulate imports trialmap, never the reverse), and laws below synthesis."""

import ast
from pathlib import Path

import liftedilc

ROOT = Path(liftedilc.__file__).parent
OWN = ("liftedilc.laws", "liftedilc.lifting", "liftedilc.loops", "liftedilc.observers",
       "liftedilc.trialmap", "liftedilc.simulate")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, name: str) -> set[str]:
    """Every liftedilc module imported anywhere in the file (also inside functions)."""
    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.add(mod)
            out.update(f"{mod}.{a.name}" for a in node.names)
    return {m for m in out if m.startswith("liftedilc")}


def _graph() -> dict[str, set[str]]:
    files = {_module_name(p): p for p in ROOT.rglob("*.py")}
    graph = {}
    for name, path in files.items():
        graph[name] = {m for m in _imports(path, name) if m in files and m != name}
    return graph


def _own(name: str) -> bool:
    return any(name == o or name.startswith(o + ".") for o in OWN)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    found, state, stack = [], {}, []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                found.append(stack[stack.index(m):] + [m])
            elif m not in state:
                visit(m)
        stack.pop()
        state[n] = 2
    for n in sorted(graph):
        if n not in state:
            visit(n)
    return found


def test_no_import_circle_among_the_core_modules():
    graph = {n: {m for m in deps if _own(m)} for n, deps in _graph().items() if _own(n)}
    # A package imports its own submodules from __init__; that is not a circle.
    graph = {n: {m for m in deps if not (n + ".").startswith(m + ".")} for n, deps in
             graph.items()}
    assert _cycles(graph) == []


def test_layering_of_laws_loops_trialmap_simulate():
    graph = _graph()

    def reaches(a, b):
        seen, todo = set(), [a]
        while todo:
            n = todo.pop()
            for m in graph.get(n, ()):
                if m == b or m.startswith(b + "."):
                    return True
                if m not in seen:
                    seen.add(m)
                    todo.append(m)
        return False
    assert reaches("liftedilc.simulate", "liftedilc.trialmap")
    assert not reaches("liftedilc.trialmap", "liftedilc.simulate")
    assert not reaches("liftedilc.loops", "liftedilc.trialmap")
    for law in [n for n in graph if n.startswith("liftedilc.laws")]:
        for above in ("liftedilc.synthesis", "liftedilc.trialmap", "liftedilc.simulate",
                      "liftedilc.certification", "liftedilc.apps"):
            assert not reaches(law, above), (law, above)
