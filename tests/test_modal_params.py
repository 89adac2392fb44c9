"""Peak picking, half-power damping and the curve fit, on analytic FRFs (closed-form references)."""

import warnings

import numpy as np
import pytest
from scipy.signal import get_window

from warpdamp.post.modal_params import (MIN_HALF_POWER_LINES, CoarseResolutionWarning, NoPeakInBandWarning,
                                        curve_fit, half_power, mode_table, window_autocorrelation)
from warpdamp.post.tables import compare_modes, mode_table_markdown


def sdof(f, fn, zeta, p, m=1.0):
    """(j w)^p / (m (wn^2 - w^2 + 2 j zeta wn w)): p = 0, 1, 2 receptance, mobility, accelerance."""
    w, wn = 2 * np.pi * f, 2 * np.pi * fn
    return (1j * w) ** p / (m * (wn**2 - w**2 + 2j * zeta * wn * w))


def test_half_power_of_sdof_mobility_is_exact():
    # for mobility |M| = w / |D|: the half-power points satisfy w2 - w1 = 2 zeta wn exactly, peak at fn
    f = np.arange(0.0, 400.0, 0.01)
    fn, zeta = 100.0, 0.02
    fp, peak, z, n_lines, f1, f2 = half_power(f, sdof(f, fn, zeta, 1), (80.0, 120.0))
    assert fp == pytest.approx(fn, abs=0.01)
    assert peak == pytest.approx(1 / (2 * zeta * 2 * np.pi * fn), rel=1e-6)
    assert z == pytest.approx(zeta, rel=1e-4)
    assert n_lines == pytest.approx(2 * zeta * fn / 0.01, rel=1e-3)
    # closed-form half-power frequencies of the mobility: wn (sqrt(1 + zeta^2) -+ zeta)
    assert f1 == pytest.approx(fn * (np.sqrt(1 + zeta**2) - zeta), rel=1e-6)
    assert f2 == pytest.approx(fn * (np.sqrt(1 + zeta**2) + zeta), rel=1e-6)


def test_a_band_holding_only_a_neighbours_skirt_reads_no_mode():
    """Two modes, 100 and 600 Hz; the band 150-450 Hz holds neither: the accelerance falls from the 100 Hz mode's
    skirt to an antiresonance and rises on the 600 Hz mode's, so its largest |H| lies on the band's edge. That row
    is flagged, with no damping and no fit (no frequency a mode table could take for a mode), and warned of; the
    modes' own bands read them."""
    f = np.arange(0.0, 1000.0, 0.25)
    H = sdof(f, 100.0, 0.02, 2) + sdof(f, 600.0, 0.02, 2)
    assert np.argmax(np.abs(H[(f >= 150.0) & (f <= 450.0)])) in (0, np.sum((f >= 150.0) & (f <= 450.0)) - 1)
    with pytest.warns(NoPeakInBandWarning, match="mode 2: no resonance peak inside its band 150-450 Hz"):
        rows = mode_table(f, H, [(60.0, 140.0), (150.0, 450.0), (500.0, 700.0)])
    assert [r.at_edge for r in rows] == [False, True, False]
    assert rows[1].f_peak in (150.0, 450.0)
    assert np.isnan(rows[1].zeta_half_power) and np.isnan(rows[1].zeta_fit) and not rows[1].coarse
    for r, fn in ((rows[0], 100.0), (rows[2], 600.0)):
        # each within 0.2 % and 10 % of its own mode (the other mode's residual moves them a little)
        assert r.f_peak == pytest.approx(fn, rel=2e-3) and r.zeta_half_power == pytest.approx(0.02, rel=0.1)
    assert "no peak inside the band" in mode_table_markdown(rows).splitlines()[3]
    cmp = compare_modes(rows, rows)  # nor does a comparison take the edge line for a mode
    assert np.isnan(cmp[1].f_test) and np.isnan(cmp[1].peak_comp) and cmp[0].f_test == rows[0].f_peak


def test_coarse_resolution_warns_and_flags():
    f = np.arange(0.0, 200.0, 0.25)
    H = sdof(f, 45.6, 0.004, 2)  # half-power band 0.36 Hz: 1.5 lines
    with pytest.warns(CoarseResolutionWarning, match="mode 1"):
        (row,) = mode_table(f, H, [(35.0, 55.0)])
    assert row.coarse and row.n_lines_half_power < MIN_HALF_POWER_LINES
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        (row,) = mode_table(f, sdof(f, 45.6, 0.02, 2), [(35.0, 55.0)])  # 7 lines: no warning
    assert not row.coarse
    # a half-power point outside the band: NaN, not a made-up number
    with pytest.warns(CoarseResolutionWarning):
        (row,) = mode_table(f, sdof(f, 45.6, 0.05, 2), [(44.0, 47.0)], fit=False)
    assert np.isnan(row.zeta_half_power)


@pytest.mark.parametrize("p,kind", [(0, "receptance"), (1, "mobility"), (2, "accelerance")])
def test_curve_fit_with_neighbouring_modes(p, kind):
    """The residual terms absorb modes outside the fitted band (a one-mode fit: no close-mode overlap)."""
    f = np.arange(0.0, 1000.0, 0.25)
    H = 3.0 * sdof(f, 241.7, 0.016, p) + 1.5 * sdof(f, 330.0, 0.02, p) + 0.7 * sdof(f, 575.0, 0.011, p)
    fn, zeta = curve_fit(f, H, (225.0, 258.0), kind=kind)
    assert fn == pytest.approx(241.7, rel=1e-4)
    assert zeta == pytest.approx(0.016, rel=0.01)


def test_curve_fit_beats_half_power_on_noisy_frfs():
    f = np.arange(0.0, 600.0, 0.25)
    clean = sdof(f, 241.7, 0.016, 2) + 0.5 * sdof(f, 575.0, 0.011, 2)
    peak = np.abs(clean).max()
    err_hp, err_fit = [], []
    for seed in range(8):
        rng = np.random.default_rng(seed)
        noise = 0.03 * peak * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) / np.sqrt(2)
        (row,) = mode_table(f, clean + noise, [(200.0, 290.0)])
        err_hp.append(abs(row.zeta_half_power / 0.016 - 1))
        err_fit.append(abs(row.zeta_fit / 0.016 - 1))
    assert max(err_fit) < 0.02
    assert np.mean(err_fit) < 0.5 * np.mean(err_hp)


def test_window_autocorrelation_brute_force():
    n = 64
    w = get_window("hann", n)
    ref = np.correlate(w, w, mode="full")[n - 1 :]
    np.testing.assert_allclose(window_autocorrelation("hann", n), ref / ref[0], atol=1e-14)


def test_table_rows_in_band_order():
    f = np.arange(0.0, 1000.0, 0.25)
    H = sdof(f, 241.7, 0.016, 2) + sdof(f, 575.0, 0.011, 2)
    rows = mode_table(f, H, [(200.0, 290.0), (530.0, 620.0)])
    assert [r.mode for r in rows] == [1, 2]
    assert rows[1].f_peak == pytest.approx(575.0, abs=0.25)
    assert rows[1].as_dict()["zeta_fit"] == pytest.approx(0.011, rel=3e-3)
