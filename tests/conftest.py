import pytest


def pytest_addoption(parser):
    parser.addoption("--device", default="cpu", help="Warp device for the simulator tests (cpu, cuda:0)")


@pytest.fixture(scope="session")
def device(request):
    """Warp device the simulator tests run on (Warp's kernel cache lives in the user cache, not the repo)."""
    return request.config.getoption("--device")
