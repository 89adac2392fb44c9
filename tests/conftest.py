import os

import pytest


def pytest_addoption(parser):
    parser.addoption("--device", default="cpu", help="Warp device for the simulator tests (cpu, cuda:0)")


@pytest.fixture(scope="session")
def device(request):
    return request.config.getoption("--device")


@pytest.fixture(scope="session", autouse=True)
def _warp_cache(tmp_path_factory):
    """Keep Warp's kernel cache out of the repository."""
    os.environ.setdefault("WARP_CACHE_PATH", str(tmp_path_factory.getbasetemp() / "warp-cache"))
    yield
