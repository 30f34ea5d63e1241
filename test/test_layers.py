"""The package's layers only point down: no module imports from a layer above its own.

Every import counts, the lazy ones inside functions too (they are where upward imports used to
hide). A module's layer is that of its longest listed prefix. Within one layer imports are free.
"""
import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "epigraph_vo"
LAYERS = [  # bottom to top
    ("foundation", ["errors", "files", "config", "worker", "throttle", "timing", "__init__"]),
    ("geometry", ["geometry"]),
    ("data, matching, metrics", ["data", "matching", "evaluation"]),
    ("classical estimators", ["solvers.base", "solvers.classical"]),
    ("graph and BA", ["graph", "ba"]),
    ("learned models", ["network", "regressors"]),
    ("solvers", ["solvers"]),
    ("odometry core", ["odometry"]),
    ("applications and ROS", ["apps", "ros"]),
    ("commands", ["commands", "cli"]),
]
LEVEL = {prefix: level for level, (_, prefixes) in enumerate(LAYERS) for prefix in prefixes}


def level_of(module: str) -> int:
    """``epigraph_vo.solvers.network`` -> the level of ``solvers`` (no longer prefix is listed)."""
    parts = module.split(".")[1:] or ["__init__"]
    for n in range(len(parts), 0, -1):
        if ".".join(parts[:n]) in LEVEL:
            return LEVEL[".".join(parts[:n])]
    raise KeyError(f"{module} is in no layer: add it to LAYERS")


def _submodule(name: str) -> str:
    """``from epigraph_vo import NAME``: a submodule, or an attribute of the package itself."""
    is_module = (PACKAGE / f"{name}.py").is_file() or (PACKAGE / name).is_dir()
    return f"epigraph_vo.{name}" if is_module else "epigraph_vo"


def imports(path: Path) -> list[tuple[int, str]]:
    """``(line, module)`` of every epigraph_vo import in a file, wherever it stands."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("epigraph_vo"):
            names = [_submodule(a.name) for a in node.names] if node.module == "epigraph_vo" else [node.module]
            found += [(node.lineno, n) for n in names]
        elif isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names if a.name.startswith("epigraph_vo")]
    return found


def modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        name = ".".join(("epigraph_vo",) + path.relative_to(PACKAGE).with_suffix("").parts)
        yield path, name.removesuffix(".__init__")


def test_every_module_has_a_layer():
    for _, name in modules():
        level_of(name)


@pytest.mark.parametrize("path, name", list(modules()), ids=lambda v: v if isinstance(v, str) else "")
def test_no_import_points_up(path, name):
    own = level_of(name)
    upward = [f"line {line}: {target} ({LAYERS[level_of(target)][0]})" for line, target in imports(path)
              if target != "epigraph_vo" and level_of(target) > own]
    assert not upward, f"{name} ({LAYERS[own][0]}) imports from above: " + "; ".join(upward)


def test_the_core_never_imports_rclpy():
    ros = PACKAGE / "ros"
    for path, _ in modules():
        if ros in path.parents:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            bad = [n for n in names if n.split(".")[0] in ("rclpy", "rclpy_message_converter")
                   or n.split(".")[0].endswith("_msgs")]
            assert not bad, f"{path}: {bad}"
