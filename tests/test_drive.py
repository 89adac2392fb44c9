"""Drive signals and the Catmull-Rom force interpolation (references: closed forms, brute-force quadrature)."""

import numpy as np
import pytest
from scipy.signal import welch

from warpdamp import drive
from warpdamp.drive import (DEFAULT_GENERATION_RATE, catmull_rom_response, interpolate_catmull_rom, interval_mean,
                            random_force, sine_dwell, sine_sweep)


def _band_means(f, p, edges):
    return np.array([p[(f >= a) & (f < b)].mean() for a, b in zip(edges[:-1], edges[1:])])


def test_random_force_psd_rms_and_band():
    fs = DEFAULT_GENERATION_RATE
    x = random_force(20.0, fs, rms=10.0, seed=4)
    assert x.shape == (int(20 * fs),)
    assert np.sqrt(np.mean(x**2)) == pytest.approx(10.0, rel=1e-12)
    f, p = welch(x, fs=fs, nperseg=int(0.5 * fs), detrend=False)  # 2 Hz lines, 79 averages
    # paper: 10 N RMS over 5 Hz - 5 kHz is 0.02 N^2/Hz; within +-1 dB in 20 Hz bands across the band
    target = 10.0**2 / (5000.0 - 5.0)
    assert target == pytest.approx(0.02, rel=2e-3)
    edges = np.arange(10.0, 4991.0, 20.0)
    db = 10 * np.log10(_band_means(f, p, edges) / target)
    assert np.max(np.abs(db)) < 1.0
    assert abs(np.mean(db)) < 0.05
    # out of band: nothing (window sidelobes only)
    assert p[(f > 5100) & (f < 19000)].max() < 1e-6 * target
    # Gaussian amplitude distribution: kurtosis 3
    kurt = np.mean((x - x.mean()) ** 4) / np.var(x) ** 2
    assert kurt == pytest.approx(3.0, abs=0.05)


def test_random_force_psd_level_and_seed():
    x = random_force(10.0, 20000.0, psd=0.02, band=(5.0, 5000.0), seed=1)
    assert np.sqrt(np.mean(x**2)) == pytest.approx(np.sqrt(0.02 * 4995.0), rel=0.02)
    np.testing.assert_array_equal(x, random_force(10.0, 20000.0, psd=0.02, seed=1))
    assert not np.allclose(x, random_force(10.0, 20000.0, psd=0.02, seed=2))
    for rms in (3.2, 56.2):  # the paper's range of levels
        assert np.std(random_force(2.0, 20000.0, rms=rms, seed=0, amplitude="flat")) == pytest.approx(rms, 1e-9)
    with pytest.raises(ValueError):
        random_force(1.0, 8000.0, band=(5.0, 5000.0))  # above Nyquist


def test_catmull_rom_interpolates_samples_and_quadratics():
    rng = np.random.default_rng(0)
    s = rng.standard_normal(40)
    fs = 100.0
    np.testing.assert_allclose(interpolate_catmull_rom(s, fs, np.arange(40) / fs), s, atol=1e-13)
    t = np.linspace(0.02, 0.36, 301)  # interior: stencil inside the record
    q = lambda t: 3.0 - 2.0 * t + 7.0 * t**2  # noqa: E731
    np.testing.assert_allclose(interpolate_catmull_rom(q(np.arange(40) / fs), fs, t), q(t), rtol=1e-12)
    # leading dims; zero outside the record (as the Warp kernel)
    two = np.stack([s, 2 * s])
    np.testing.assert_allclose(interpolate_catmull_rom(two, fs, t)[1], 2 * interpolate_catmull_rom(s, fs, t))
    np.testing.assert_allclose(interpolate_catmull_rom(s, fs, [-1e-3, 0.0, 0.39, 0.3901]), [0.0, s[0], s[-1], 0.0])


def test_catmull_rom_frequency_response_against_projection():
    """K(f) from the kernel's transform equals the amplitude a dense interpolated sinusoid actually has."""
    fs_gen = 40000.0
    for f0 in (1000.0, 5000.0, 9000.0):
        n = int(fs_gen / 1000.0) * 40  # 40 ms: an integer number of periods of every f0
        tk = np.arange(-4, n + 4) / fs_gen
        samples = np.cos(2 * np.pi * f0 * tk)
        t = np.arange(0, n * 16) / (16 * fs_gen)  # 16 x dense, interior
        y = interpolate_catmull_rom(samples, fs_gen, t - tk[0])
        amp = 2 * np.mean(y * np.cos(2 * np.pi * f0 * t))
        # (the image at 16 fs_gen - f0 aliases onto f0 on the dense grid: weight ~1e-7)
        assert amp == pytest.approx(float(catmull_rom_response(f0, fs_gen)), rel=1e-6)
    # the default rate keeps the drive band within 0.1 dB; half that rate would not
    band_db = 20 * np.log10(catmull_rom_response(np.linspace(5.0, 5000.0, 500), DEFAULT_GENERATION_RATE))
    assert band_db.min() > -0.1
    assert 20 * np.log10(catmull_rom_response(5000.0, DEFAULT_GENERATION_RATE / 2)) < -0.1


def test_dense_resampled_record_keeps_the_band():
    """PSD of the force the solver sees (interpolated at 4x) against the PSD of the samples: < 0.1 dB."""
    fs = DEFAULT_GENERATION_RATE
    x = random_force(4.0, fs, seed=3)
    up = 4
    t = np.arange(len(x) * up) / (up * fs)
    y = interpolate_catmull_rom(x, fs, t)
    nps = int(0.1 * fs)  # 10 Hz lines, same time blocks for both
    f, px = welch(x, fs=fs, nperseg=nps, detrend=False)
    fy, py = welch(y, fs=up * fs, nperseg=up * nps, detrend=False)
    band = (f >= 20.0) & (f <= 4990.0)
    ratio_db = 10 * np.log10(py[: len(f)][band] / px[band])
    assert np.max(np.abs(ratio_db)) < 0.1
    np.testing.assert_allclose(ratio_db, 20 * np.log10(catmull_rom_response(f[band], fs)), atol=0.01)


def test_interval_mean_is_exact_for_the_interpolant():
    rng = np.random.default_rng(2)
    s = rng.standard_normal(12)
    fs = 10.0
    xg, wg = np.polynomial.legendre.leggauss(8)
    for k in range(len(s) - 1):
        t = (k + 0.5 * (xg + 1)) / fs
        ref = 0.5 * np.sum(wg * interpolate_catmull_rom(s, fs, t))
        assert interval_mean(s)[k] == pytest.approx(ref, abs=1e-13)
    np.testing.assert_allclose(interval_mean(s, "linear"), 0.5 * (s[1:] + s[:-1]))


def test_sine_dwell_and_sweep():
    fs = 10000.0
    x = sine_dwell(1.0, fs, 120.0, amplitude=2.5, ramp=0.1)
    assert np.max(np.abs(x[2000:])) == pytest.approx(2.5, rel=1e-3)
    assert abs(x[0]) < 1e-12 and np.max(np.abs(x[:50])) < 0.05
    s = sine_sweep(2.0, fs, 10.0, 1000.0, amplitude=1.0, method="logarithmic")
    # instantaneous frequency from zero crossings: 10 Hz at the start, 100 Hz at mid-record, 1000 Hz at the end
    z = np.flatnonzero(np.diff(np.signbit(s)))
    tz = (z + s[z] / (s[z] - s[z + 1])) / fs  # crossings interpolated between samples
    f_inst = 0.5 / np.diff(tz)
    tm = 0.5 * (tz[1:] + tz[:-1])
    assert np.interp(1.0, tm, f_inst) == pytest.approx(100.0, rel=0.02)
    assert np.interp(1.9, tm, f_inst) == pytest.approx(10 * 100 ** 0.95, rel=0.02)
    assert drive.PAPER_PSD == 0.02
