"""``examples/results/added_mass_limit.py``: the rigid added-mass frequencies of a cantilever with a tip mass
against the exact root of the Euler-Bernoulli tip-mass frequency equation (an independent reference)."""

from pathlib import Path

import numpy as np
import pytest
from paths import script_module
from scipy.optimize import brentq

from warpdamp.modal import EulerBernoulliCantilever

SCRIPT = Path(__file__).resolve().parents[1] / "examples" / "results" / "added_mass_limit.py"


def _script():
    return script_module(SCRIPT)


def _tip_mass_root(mu, k):
    """k-th root of 1 + cos b cosh b + mu b (cos b sinh b - sin b cosh b) = 0 (b = beta L, mu = m / (rho A L))."""
    def g(b):
        return 1 + np.cos(b) * np.cosh(b) + mu * b * (np.cos(b) * np.sinh(b) - np.sin(b) * np.cosh(b))
    grid = np.linspace(0.1, 12.0, 4000)
    s = np.sign(g(grid))
    brackets = np.flatnonzero(s[:-1] != s[1:])
    return brentq(g, grid[brackets[k]], grid[brackets[k] + 1])


@pytest.mark.parametrize("mu", [0.05, 0.2])
def test_a_tip_mass_lowers_the_modes_to_the_exact_tip_mass_frequencies(mu):
    """40 modes: modes 1-3 within 0.1 % of the exact frequencies (a point mass converges from above in a modal
    basis; measured: within 0.016 %); with no mass, the bare frequencies."""
    EI, rhoA, L = 300.0, 0.29, 0.85
    beam = EulerBernoulliCantilever(EI, rhoA, L, n_modes=40)
    f = _script().rigid_frequencies(beam, [L], [mu * rhoA * L])
    for k in range(3):
        exact = _tip_mass_root(mu, k) ** 2 / L**2 * np.sqrt(EI / rhoA) / (2 * np.pi)
        assert f[k] == pytest.approx(exact, rel=1e-3)
        assert f[k] < beam.frequency_hz[k] * (1 - 0.01 * mu)
    np.testing.assert_allclose(_script().rigid_frequencies(beam, [L], [0.0]), beam.frequency_hz, rtol=1e-12)
