"""``benchmarks/coupling_decay.py``'s accelerance of an impulse response, against the analytic FRF of a
damped oscillator (the script compares the couplings through it)."""

import numpy as np
import pytest

from paths import benchmark_module
from warpdamp.post.modal_params import half_power


@pytest.fixture(scope="module")
def decay():
    return benchmark_module("coupling_decay")


@pytest.mark.parametrize("f_n, zeta", [(45.0, 0.0124), (575.0, 0.011)])
def test_impulse_accelerance_is_the_oscillators_frf(decay, f_n, zeta):
    m, impulse, fs, T = 0.1, 1e-4, 25000.0, 2.0
    wn = 2 * np.pi * f_n
    wd = wn * np.sqrt(1 - zeta**2)
    t = np.arange(int(T * fs) + 1) / fs
    w = 1e-3 + impulse / (m * wd) * np.exp(-zeta * wn * t) * np.sin(wd * t)  # from a static offset
    f, H = decay.accelerance(w, fs, impulse)
    band = (0.7 * f_n, 1.3 * f_n)
    fp, peak, z = half_power(f, H, band)[:3]
    exact = -(2 * np.pi * f) ** 2 / (m * (wn**2 - (2 * np.pi * f) ** 2 + 2j * zeta * wn * 2 * np.pi * f))
    fe, pe, ze = half_power(f, exact, band)[:3]
    assert fp == pytest.approx(fe, abs=2 * (f[1] - f[0]))
    assert peak == pytest.approx(pe, rel=2e-3)
    assert z == pytest.approx(ze, rel=5e-3)
    assert ze == pytest.approx(zeta, rel=1e-2)
