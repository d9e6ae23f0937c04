"""The imports flow one way, so that the layout shows the architecture.

Layers, bottom to top (README "Layout"):

0. core data and physics: ``silvia.{errors, exit_codes, yamlio, robot, scenario, kinematics, plan,
   verify, margin, calibration_data, bartoe, obstacles, leg_reach}``;
1. ``planner`` and ``drivers``, each on the core only (never on each other);
2. ``silvia.sim`` (the robot body behind the emulator), ``silvia.execution`` (a plan becomes
   monitored motion), ``calibration`` (routines), ``silvia.recording`` and ``silvia.sweep`` (the
   sweep's Dask engine and picture), on layers 0 and 1; the
   executor and the calibration routines never import the simulation, which sits behind the
   emulator where a real robot would be;
3. the command line and the daemon (``silvia.cli``, ``silvia.commands``, ``silvia.daemon``), which
   wire everything together.

A module that needs something from a higher layer is in the wrong place. Every import is checked,
including the ones inside functions.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("silvia", "planner", "drivers", "calibration")

CORE = {"silvia", "silvia.errors", "silvia.exit_codes", "silvia.yamlio", "silvia.robot", "silvia.scenario",
        "silvia.kinematics", "silvia.plan", "silvia.verify", "silvia.margin", "silvia.calibration_data",
        "silvia.bartoe", "silvia.obstacles", "silvia.leg_reach"}
LAYER2_PREFIXES = ("silvia.sim", "silvia.execution", "calibration", "silvia.recording", "silvia.sweep")
TOP_PREFIXES = ("silvia.cli", "silvia.commands", "silvia.daemon")
FORBIDDEN = [  # (importer prefix, imported prefix, why)
    ("silvia.execution", "silvia.sim", "the executor must work on a real robot: the simulation sits behind the emulator"),
    ("calibration", "silvia.sim", "calibration routines run on hardware and on the emulator through the same code"),
    ("silvia.sim", "silvia.execution", "the simulated robot must not know how it is driven"),
    ("planner", "drivers", "the planner and the driver layer are independent"),
    ("drivers", "planner", "the planner and the driver layer are independent"),
]


def _under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def layer(module: str) -> int:
    """0 core, 1 planner/drivers, 2 execution/sim/calibration/recording, 3 command line."""
    if module in CORE:
        return 0
    if _under(module, "planner") or _under(module, "drivers"):
        return 1
    if any(_under(module, p) for p in LAYER2_PREFIXES):
        return 2
    if any(_under(module, p) for p in TOP_PREFIXES):
        return 3
    raise AssertionError(f"module {module} has no layer: add it to tests/test_architecture.py (core data and "
                         "physics, planner/drivers, execution/sim/calibration, or the command line)")


def _modules() -> list[tuple[str, Path]]:
    out = []
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out.append((".".join(parts), path))
    return out


def _imports(module: str, path: Path) -> list[tuple[str, int]]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found: list[tuple[str, int]] = []
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found.append((target, node.lineno))
    return [(name, line) for name, line in found if name.split(".")[0] in PACKAGES]


MODULES = _modules()


def test_every_module_has_a_layer() -> None:
    for module, _ in MODULES:
        layer(module)


@pytest.mark.parametrize("module,path", MODULES, ids=[m for m, _ in MODULES])
def test_imports_flow_downwards(module: str, path: Path) -> None:
    mine = layer(module)
    problems = []
    for target, line in _imports(module, path):
        theirs = layer(target)
        where = f"{path.relative_to(ROOT)}:{line} imports {target}"
        if theirs > mine:
            problems.append(f"{where}: layer {theirs} from layer {mine} (move the code down, or the import up)")
        for importer, imported, why in FORBIDDEN:
            if _under(module, importer) and _under(target, imported):
                problems.append(f"{where}: {why}")
    assert not problems, "\n".join(problems)


def test_the_checker_sees_a_violation(tmp_path: Path) -> None:
    """The rule above can fail: a core module importing the planner is caught."""
    bad = tmp_path / "verify.py"
    bad.write_text("def f():\n    from planner.solve import plan_transition\n", encoding="utf-8")
    targets = _imports("silvia.verify", bad)
    assert targets == [("planner.solve", 2)]
    assert layer(targets[0][0]) > layer("silvia.verify")

