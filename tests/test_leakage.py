"""expected_h1 (expected Welch H1 with a Hann window) against a Monte-Carlo Welch estimate of an exactly
simulated single mode, and against the analytic FRF in the long-block limit."""

import numpy as np
import pytest
from scipy import signal

from warpdamp.beam.frf import modal_frf
from warpdamp.modal import ModalModel
from warpdamp.post.leakage import _estimate_mode, expected_h1, half_power_damping, lag_window

F0, ZETA = 45.6, 0.014  # [Hz], [-]: the paper's mode 1, half-power band 2 zeta f0 = 1.28 Hz
FS, NPERSEG = 500.0, 2000  # [Hz], [-]: 4 s blocks, 0.25 Hz lines -> ~5 lines in the half-power band


class OneMode(ModalModel):
    """Single mode with psi = 1 everywhere, generalized mass m [kg]."""

    def __init__(self, f0=F0, zeta=ZETA, m=0.5):
        super().__init__([2 * np.pi * f0], [zeta], [m], 1.0)

    def shape(self, y):
        return np.ones((np.size(y), 1))

    def slope(self, y):
        return np.zeros((np.size(y), 1))


def test_lag_window_is_normalised_hann_autocorrelation():
    r = lag_window(16, "hann")
    w = signal.get_window("hann", 16)
    direct = np.array([np.sum(w[: 16 - k] * w[k:]) for k in range(16)]) / np.sum(w**2)
    np.testing.assert_allclose(r, direct, atol=1e-12)


def simulate_h1(model, n_avg, seed):
    """Exact ZOH simulation (scipy cont2discrete of the modal state space, independent of the module's
    closed-form impulse response) of accelerance under white noise; Welch H1, Hann, 50 % overlap."""
    om, ze, m = model.omega[0], model.zeta[0], model.mass[0]
    A = np.array([[0.0, 1.0], [-om**2, -2 * ze * om]])
    B = np.array([[0.0], [1.0 / m]])
    C = np.array([[-om**2, -2 * ze * om]])
    D = np.array([[1.0 / m]])
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((A, B, C, D), 1.0 / FS, method="zoh")
    b, a = signal.ss2tf(Ad, Bd, Cd, Dd)
    rng = np.random.default_rng(seed)
    n = NPERSEG * (n_avg + 1) // 2 + 4 * NPERSEG
    x = rng.standard_normal(n)
    y = signal.lfilter(b[0], a, x)[2 * NPERSEG:]  # drop the start-up transient
    x = x[2 * NPERSEG:]
    f, pxy = signal.csd(x, y, fs=FS, window="hann", nperseg=NPERSEG, detrend=False)
    _, pxx = signal.welch(x, fs=FS, window="hann", nperseg=NPERSEG, detrend=False)
    return f, pxy / pxx


def test_expected_h1_matches_monte_carlo_welch():
    model = OneMode()
    f, H_mc = simulate_h1(model, n_avg=600, seed=1)
    fe, H_ex = expected_h1(model, 0.5, 0.5, FS, NPERSEG, kind="accelerance", discretization="zoh")
    np.testing.assert_allclose(f, fe)
    fp_mc, pk_mc, z_mc = _estimate_mode(f, H_mc, F0)
    fp_ex, pk_ex, z_ex = _estimate_mode(fe, H_ex, F0)
    assert abs(pk_mc / pk_ex - 1) < 0.03
    assert abs(z_mc / z_ex - 1) < 0.03
    assert abs(fp_mc - fp_ex) < 0.02
    # the whole band around the mode, line by line
    band = (f > F0 - 3) & (f < F0 + 3)
    assert np.max(np.abs(H_mc[band] - H_ex[band])) < 0.03 * pk_ex
    # ... and the bias is real: the true FRF's peak is higher and its damping lower by more than the MC scatter
    H_true = modal_frf(model, np.linspace(F0 - 3, F0 + 3, 60001), 0.5, 0.5)
    peak_true = np.abs(H_true).max()
    assert pk_ex < 0.97 * peak_true
    z_true = half_power_damping(np.linspace(F0 - 3, F0 + 3, 60001), H_true, F0)
    assert abs(z_true / ZETA - 1) < 1e-3
    assert z_ex > 1.05 * ZETA


def test_bandlimited_agrees_with_zoh_at_low_frequency_and_with_callable():
    model = OneMode()
    fs, nperseg = 5000.0, 20000  # the test's acquisition: f0 / fs < 0.01
    f, Hz = expected_h1(model, 0.5, 0.5, fs, nperseg, discretization="zoh")
    _, Hb = expected_h1(model, 0.5, 0.5, fs, nperseg)
    band = (f > 30) & (f < 60)
    # ZOH differs from the sampled continuous FRF by a delay, a sinc and aliasing, all small for f << fs
    np.testing.assert_allclose(np.abs(Hz[band]), np.abs(Hb[band]), rtol=0.005)
    _, Hc = expected_h1(lambda ff: modal_frf(model, ff, 0.5, 0.5), None, None, fs, nperseg)
    np.testing.assert_allclose(Hc, Hb, rtol=1e-9, atol=1e-9 * np.abs(Hb).max())


@pytest.mark.parametrize("kind", ["receptance", "mobility", "accelerance"])
def test_long_blocks_recover_the_analytic_frf(kind):
    """With blocks much longer than the mode's decay the spectral window is narrow: E[H1] -> H."""
    model = OneMode(zeta=0.05)  # decay time 1/(zeta omega) = 0.07 s << 40 s blocks
    f, H = expected_h1(model, 0.5, 0.5, FS, 20000, kind=kind, oversample=2)
    Ht = modal_frf(model, f, 0.5, 0.5, kind)
    sel = (f > 5) & (f < 200)
    np.testing.assert_allclose(H[sel], Ht[sel], rtol=2e-3, atol=1e-3 * np.abs(Ht[sel]).max())


def test_accelerance_direct_term_survives_the_lag_window():
    """Far above the mode the accelerance tends to psi_r psi_e / m (the delta at tau = 0); the window's
    r(0) = 1 keeps it, whatever the block length."""
    model = OneMode(m=0.25)
    for nperseg in (256, 2000):
        f, H = expected_h1(model, 0.5, 0.5, FS, nperseg)
        hi = (f > 180) & (f < 220)
        np.testing.assert_allclose(np.abs(H[hi]), np.abs(modal_frf(model, f[hi], 0.5, 0.5)), rtol=0.01)
        assert abs(np.abs(H[hi]).mean() - 4.0) < 0.25  # 1/m = 4 /kg, minus the mode's tail
