"""A script that is not a package module (a benchmark, a launch file), loaded as one for its tests."""
import importlib.util
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def load_script(path: Path):
    """The module that running ``path`` defines (its ``__main__`` block not run)."""
    spec = importlib.util.spec_from_file_location(Path(path).stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
