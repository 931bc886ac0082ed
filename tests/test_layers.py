"""The packages import downwards only (docs/architecture.md, "Layers"): every import of every
module, lazy and type-checking ones included, checked against the allowed dependencies."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Each package and what it may import besides itself and third-party code.
ALLOWED: dict[str, set[str]] = {
    "config": set(),
    "solver": set(),
    "mqtt_bridge": {"config", "solver"},
    "db": {"config"},
    "sim": {"config", "solver", "mqtt_bridge"},
    "gateways": {"config", "solver", "mqtt_bridge"},
    "engine": {"config", "solver", "mqtt_bridge", "sim"},
    # Files for other tools: the solver's map and scenarios, and the engine's campaign file.
    "exchange": {"solver", "engine"},
    "recorder": {"config", "solver", "mqtt_bridge", "db"},
    "viewers": {"config", "solver", "mqtt_bridge"},
    "backend": {
        "config",
        "solver",
        "mqtt_bridge",
        "db",
        "engine",
        "exchange",
        "recorder",
        "viewers",
    },
    "troublemaker": {
        "config",
        "solver",
        "mqtt_bridge",
        "db",
        "sim",
        "gateways",
        "engine",
        "exchange",
        "recorder",
        "viewers",
        "backend",
        "benchmarks",
    },
    "benchmarks": {
        "config",
        "solver",
        "mqtt_bridge",
        "db",
        "sim",
        "gateways",
        "engine",
        "exchange",
        "recorder",
        "viewers",
        "backend",
        "troublemaker",
    },
}


def _imported_packages(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
    return found & set(ALLOWED)


def test_every_package_imports_only_the_layers_below_it() -> None:
    wrong: list[str] = []
    for package, allowed in ALLOWED.items():
        for path in sorted((ROOT / package).rglob("*.py")):
            for imported in sorted(_imported_packages(path) - allowed - {package}):
                wrong.append(f"{path.relative_to(ROOT)} imports {imported}")
    assert not wrong, "\n".join(wrong)


def test_the_check_sees_a_wrong_import(tmp_path: Path) -> None:
    module = tmp_path / "m.py"
    module.write_text("def f():\n    from backend.app import create_app\n")
    assert _imported_packages(module) == {"backend"}


def _imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module)
    return found


def test_the_vut_zoo_uses_only_the_plug_in_interface() -> None:
    """sim/vuts/ holds VUT models written as a model outside the project is: of the field it
    may use only ``sim.vut`` (the observation and the command), and the pure core's geometry;
    not the plant, the field, the generic driver or anything the planner uses to predict."""
    wrong: list[str] = []
    for path in sorted((ROOT / "sim" / "vuts").rglob("*.py")):
        for module in sorted(_imported_modules(path)):
            top = module.split(".")[0]
            if top not in ALLOWED:
                continue  # third-party or the standard library
            if module in ("sim.vut", "solver.geometry") or module.startswith("sim.vuts"):
                continue
            wrong.append(f"{path.relative_to(ROOT)} imports {module}")
    assert not wrong, "\n".join(wrong)
