import os

# Small dense linear algebra (the exact Timoshenko roots' 4x4 matrix exponentials) runs ~400x slower with
# OpenBLAS's threads when the cores are busy (measured: 8 ms against 18 us a call on this 2-core machine beside
# two runs); one thread, set before numpy loads, keeps the suite's time independent of what else runs.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import pytest


def pytest_addoption(parser):
    parser.addoption("--device", default="cpu", help="Warp device for the simulator tests (cpu, cuda:0)")


@pytest.fixture(scope="session")
def device(request):
    """Warp device the simulator tests run on (Warp's kernel cache lives in the user cache, not the repo)."""
    return request.config.getoption("--device")
