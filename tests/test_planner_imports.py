"""The planner's modules import each other in one direction only (no cycles, even deferred ones)."""

import ast
from pathlib import Path

PLANNER = Path(__file__).resolve().parents[1] / "planner"
# the solve path, lower layers first: each may import only modules to its left
ORDER = ["errors", "bar_toes", "problem", "screen", "sequence", "guess", "results", "fixed", "homotopy", "diagnose", "solve"]


def _planner_imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):  # every import, also inside functions
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("planner."):
            out.add(node.module.split(".")[1])
        elif isinstance(node, ast.Import):
            out |= {a.name.split(".")[1] for a in node.names if a.name.startswith("planner.")}
    return out


def test_planner_imports_flow_one_way():
    graph = {p.stem: _planner_imports(p) for p in PLANNER.glob("*.py") if p.stem != "__init__"}
    for name, deps in graph.items():
        if name in ORDER:
            for dep in deps & set(ORDER):
                assert ORDER.index(dep) < ORDER.index(name), f"planner.{name} imports planner.{dep}, a later layer"
    state: dict[str, int] = {}

    def visit(node: str, path: list[str]) -> None:  # depth-first search for a cycle
        state[node] = 1
        for dep in graph.get(node, ()):
            assert state.get(dep) != 1, "import cycle: " + " -> ".join(path + [node, dep])
            if dep not in state:
                visit(dep, path + [node])
        state[node] = 2

    for name in graph:
        if name not in state:
            visit(name, [])
