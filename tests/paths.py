"""Where the shared reference data lies: ``shared/`` beside the checkout (as for CI's clean clone); and the
benchmark and example scripts, loaded as modules for the tests of their own checks."""

import importlib.util
from pathlib import Path

SHARED = Path(__file__).resolve().parents[2] / "shared"
BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def script_module(path: Path):
    """The script at ``path`` (benchmarks/, examples/) as a module (the scripts are not part of the package)."""
    spec = importlib.util.spec_from_file_location(Path(path).stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def benchmark_module(name: str):
    """The script ``benchmarks/<name>.py`` as a module."""
    return script_module(BENCHMARKS / f"{name}.py")
