"""The code's shape, kept by tests: module size, an acyclic import graph, pure cores.

* no module under ``src/`` is over 700 lines (one concern per module);
* the import graph between Khalasi's own modules has no cycle (imports inside
  functions included: a lazy import must not hide a cycle either);
* the flow sim, GPR, thrusters and policy packages are pure cores: only their
  ``node.py`` imports rclpy.
"""
from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
MAX_LINES = 700
CORES = ("khalasi_flow_sim", "khalasi_gpr", "khalasi_thrusters", "khalasi_policy")


def modules() -> dict[str, Path]:
    """Dotted module name -> file, for every Khalasi package under src/<dist>/<package>/."""
    out = {}
    for p in sorted(SRC.glob("khalasi_*/khalasi_*/**/*.py")):
        parts = list(p.relative_to(p.parents[len(p.relative_to(SRC).parts) - 2]).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def imports(name: str, path: Path, mods: dict) -> set[str]:
    """The Khalasi modules ``name`` imports anywhere in its file (``from pkg import sub`` counts as ``pkg.sub``)."""
    pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for n in ast.walk(ast.parse(path.read_text())):
        if isinstance(n, ast.Import):
            out.update(a.name for a in n.names)
        elif isinstance(n, ast.ImportFrom):
            if n.level:
                base = pkg.split(".")[: len(pkg.split(".")) - (n.level - 1)]
                m = ".".join(base + ([n.module] if n.module else []))
            else:
                m = n.module or ""
            out.update(f"{m}.{a.name}" if f"{m}.{a.name}" in mods else m for a in n.names)
    return {d for d in out if d in mods and d != name}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}

    def visit(u, stack):
        state[u] = 1
        stack.append(u)
        for v in sorted(graph[u]):
            if state.get(v) == 1:
                return stack[stack.index(v):] + [v]
            if not state.get(v):
                found = visit(v, stack)
                if found:
                    return found
        stack.pop()
        state[u] = 2
        return None

    for m in sorted(graph):
        if not state.get(m):
            found = visit(m, [])
            if found:
                return found
    return None


def test_no_module_is_over_700_lines():
    mods = modules()
    assert len(mods) > 50
    long = {n: len(p.read_text().splitlines()) for n, p in mods.items()}
    assert {n: k for n, k in long.items() if k > MAX_LINES} == {}


def test_the_import_graph_is_acyclic():
    mods = modules()
    graph = {m: imports(m, p, mods) for m, p in mods.items()}
    assert sum(map(len, graph.values())) > 100           # the parser sees the imports
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))


def test_find_cycle_finds_one():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]


def test_only_the_node_modules_of_the_cores_import_rclpy():
    mods = modules()
    offenders = []
    for name, path in mods.items():
        if name.split(".")[0] in CORES and path.name != "node.py":
            for n in ast.walk(ast.parse(path.read_text())):
                names = ([a.name for a in n.names] if isinstance(n, ast.Import)
                         else [n.module or ""] if isinstance(n, ast.ImportFrom) else [])
                offenders += [name for m in names if m.split(".")[0] == "rclpy"]
    assert offenders == []
