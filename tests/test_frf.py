"""The virtual random-vibration test on an analytic MDOF modal model (no particles).

Chain: seeded random force at 40 kHz -> exact modal integration of the Catmull-Rom force -> boxcar
acceleration and force interval means -> anti-alias FIR and 5 kS/s -> Welch H1. Reference: the analytic
Eq. 24 FRF, written here independently of the package.
"""

import warnings

import numpy as np
import pytest
from scipy.signal import freqz

from warpdamp.drive import DEFAULT_GENERATION_RATE, interval_mean, random_force
from warpdamp.linear import modal_response
from warpdamp.modal import EulerBernoulliCantilever
from warpdamp.post.acquisition import acquire, anti_alias_filter, boxcar_acceleration
from warpdamp.post.frf import G0, convert, h1, h1_pooled
from warpdamp.post.modal_params import CoarseResolutionWarning, mode_table

F_TEST = np.array([45.6, 241.7, 575.0, 835.5])  # paper Table 2 [Hz]
ZETA_TEST = np.array([0.014, 0.016, 0.011, 0.017])
BANDS = [(35.0, 55.0), (200.0, 290.0), (530.0, 620.0), (760.0, 920.0)]
Y_DRIVE = 0.275
Y_SENSORS = 0.85 - 0.1 * np.arange(5)  # 1Z at the tip, 0.1 m apart
FS_ACQ = 5000.0


def paper_model():
    beam = EulerBernoulliCantilever(EI=1.0e3, rhoA=2.0, length=0.85, n_modes=4)
    return beam.with_modal_parameters(omega=2 * np.pi * F_TEST, zeta=ZETA_TEST)


def eq24_accelerance(model, y_r, y_e, f):
    """Eq. 24 times -omega^2, in (m/s^2)/N, shape (n_resp, n_freq)."""
    w = 2 * np.pi * np.asarray(f)[None, :]
    out = 0
    for i in range(model.n_modes):
        psi_r = model.shape(np.atleast_1d(y_r))[:, i : i + 1]
        psi_e = model.shape([y_e])[0, i]
        den = model.mass[i] * (model.omega[i] ** 2 - w**2 + 2j * model.zeta[i] * model.omega[i] * w)
        out = out + psi_r * psi_e / den
    return -(w**2) * out


def virtual_test(model, duration, fs_gen, settle, seed, band=(5.0, 5000.0)):
    force = random_force(duration + settle, fs_gen, rms=10.0, band=band, seed=seed)
    res = modal_response(model, Y_DRIVE, force, fs_gen, Y_SENSORS)
    acc = boxcar_acceleration(res.velocity, fs_gen)
    f_mean = interval_mean(force)
    t_mid = (np.arange(f_mean.shape[-1]) + 0.5) / fs_gen
    acq = acquire(t_mid, np.vstack([f_mean[None], acc]), fs_gen, FS_ACQ, settle_time=settle)
    return acq


@pytest.fixture(scope="module")
def record():
    """The paper's 40 s bare-beam record (after 1 s settling)."""
    model = paper_model()
    acq = virtual_test(model, 40.2, DEFAULT_GENERATION_RATE, 1.0, seed=11)
    n = int(40 * FS_ACQ)
    assert acq.data.shape[-1] >= n
    return model, acq.data[0, :n], acq.data[1:, :n]


@pytest.fixture(scope="module")
def frf(record):
    model, force, acc = record
    return h1(force, acc, FS_ACQ)


def test_h1_layout(frf):
    assert frf.H.shape == (5, 10001) and frf.coherence.shape == (5, 10001)
    assert frf.df == pytest.approx(0.25) and frf.n_averages == 19
    assert frf.kind == "accelerance" and frf.units == "g/N"


def test_h1_recovers_eq24_at_well_resolved_peaks(record, frf):
    model = record[0]
    Ht = eq24_accelerance(model, Y_SENSORS, Y_DRIVE, frf.f) / G0
    for i in (1, 2, 3):  # half-power band >= 16 lines (31, 51, 113 lines)
        assert 2 * ZETA_TEST[i] * F_TEST[i] / frf.df >= 16
        k = np.argmin(np.abs(frf.f - F_TEST[i]))
        win = slice(k - 4, k + 5)
        for r in range(5):
            peak_sim = np.abs(frf.H[r, win]).max()
            peak_true = np.abs(Ht[r, win]).max()
            assert peak_sim == pytest.approx(peak_true, rel=0.03)
    # and over the analysed band the FRF agrees to ~1 % in the median
    band = (frf.f > 20) & (frf.f < 1900)
    err = np.abs(frf.H[:, band] / Ht[:, band] - 1)
    assert np.median(err) < 0.01


def test_pooled_h1_of_independent_short_records_recovers_eq24():
    """An ensemble of 8 independent 5 s records (seeds 21-28, each after its own 1 s settle) holds one 4 s block
    each: their pooled H1 has 8 averages and 0.25 Hz lines and recovers Eq. 24's peaks of modes 2-4 at every sensor
    within 3 %, and the band within 1 % in the median, as one 40 s record's 19 averages do above."""
    model = paper_model()
    n = int(5 * FS_ACQ)
    forces, responses = [], []
    for seed in range(21, 29):
        acq = virtual_test(model, 5.2, DEFAULT_GENERATION_RATE, 1.0, seed=seed)
        forces.append(acq.data[0, :n])
        responses.append(acq.data[1:, :n])
    frf = h1_pooled(forces, responses, FS_ACQ)
    assert frf.n_averages == 8 and frf.df == pytest.approx(0.25) and frf.H.shape == (5, 10001)
    Ht = eq24_accelerance(model, Y_SENSORS, Y_DRIVE, frf.f) / G0
    for i in (1, 2, 3):
        k = np.argmin(np.abs(frf.f - F_TEST[i]))
        win = slice(k - 4, k + 5)
        for r in range(5):
            assert np.abs(frf.H[r, win]).max() == pytest.approx(np.abs(Ht[r, win]).max(), rel=0.03)
    band = (frf.f > 20) & (frf.f < 1900)
    assert np.median(np.abs(frf.H[:, band] / Ht[:, band] - 1)) < 0.01


def test_pooled_h1_weights_each_record_by_its_blocks(record):
    """Pooling weights each record's spectra by its block count, so that every block counts once: without
    overlap, a record of 2 blocks and one of 1 pool to the H1 of the 3-block record they were cut from (an
    unweighted mean of the two records' spectra would not); a record pooled with itself is its own H1 (to
    round-off), with twice the averages."""
    _, force, acc = record
    nb = int(4 * FS_ACQ)
    whole = h1(force[: 3 * nb], acc[:, : 3 * nb], FS_ACQ, overlap=0.0)
    pooled = h1_pooled([force[: 2 * nb], force[2 * nb: 3 * nb]], [acc[:, : 2 * nb], acc[:, 2 * nb: 3 * nb]], FS_ACQ,
                       overlap=0.0)
    assert whole.n_averages == pooled.n_averages == 3
    np.testing.assert_allclose(pooled.H, whole.H, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(pooled.coherence, whole.coherence, rtol=1e-9, atol=1e-12)
    one = h1(force[:nb * 2], acc[:, :nb * 2], FS_ACQ)
    twice = h1_pooled([force[:nb * 2]] * 2, [acc[:, :nb * 2]] * 2, FS_ACQ)
    assert twice.n_averages == 2 * one.n_averages
    np.testing.assert_allclose(twice.H, one.H, rtol=1e-12)
    with pytest.raises(ValueError, match="shorter than a 4.0 s block"):
        h1_pooled([force[:nb], force[: nb // 2]], [acc[:, :nb], acc[:, : nb // 2]], FS_ACQ)


def _away_from_antiresonances(Ht, f, half_width=10.0):
    """Lines farther than half_width [Hz] from any local minimum of |Ht| (per response), in 20-1900 Hz."""
    mask = np.zeros(Ht.shape, dtype=bool)
    for r in range(Ht.shape[0]):
        a = np.abs(Ht[r])
        minima = f[1:-1][(a[1:-1] < a[:-2]) & (a[1:-1] < a[2:])]
        m = (f > 20) & (f < 1900)
        for fm in minima:
            m &= np.abs(f - fm) > half_width
        mask[r] = m
    return mask


def test_coherence_away_from_antiresonances(record, frf):
    model, force, acc = record
    Ht = eq24_accelerance(model, Y_SENSORS, Y_DRIVE, frf.f)
    mask = _away_from_antiresonances(Ht, frf.f)
    # mode 1 (5 lines across its half-power band) loses coherence to leakage; it is tested below with
    # longer blocks
    near1 = np.abs(frf.f - F_TEST[0]) < 2.0
    assert frf.coherence[mask & ~near1].min() >= 0.99
    assert frf.coherence[:, near1].min() < 0.99  # leakage, not noise: there is no noise in this test
    longer = h1(force, acc, FS_ACQ, block_s=16.0)
    near1 = np.abs(longer.f - F_TEST[0]) < 2.0
    assert longer.coherence[0, near1].min() >= 0.99


def test_half_power_and_fit_of_well_resolved_modes(record, frf):
    model = record[0]
    Ht = eq24_accelerance(model, Y_SENSORS[:1], Y_DRIVE, frf.f)[0] / G0
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rows = mode_table(frf.f, frf.H[0], BANDS)
        exact = mode_table(frf.f, Ht, BANDS)
    # mode 1 spans 5-6 lines: biased (see below) but above the warning threshold of 4 lines
    assert not [w for w in caught if issubclass(w.category, CoarseResolutionWarning)]
    assert 5.0 < rows[0].n_lines_half_power < 7.0 and not any(r.coarse for r in rows)
    for i in (1, 2):
        assert rows[i].zeta_half_power == pytest.approx(ZETA_TEST[i], rel=0.03)
    for i in (1, 2, 3):
        assert rows[i].zeta_fit == pytest.approx(ZETA_TEST[i], rel=0.02)
        assert rows[i].f_fit == pytest.approx(F_TEST[i], rel=1e-3)
        # the half-power estimate of the simulation equals that of the exact FRF (same estimator bias)
        assert rows[i].zeta_half_power == pytest.approx(exact[i].zeta_half_power, rel=0.01)
    # mode 4 overlaps the tail of mode 3 at 1Z: the half-power method itself reads it 3 % high on the
    # *exact* FRF; the curve fit, which carries residual terms, does not
    assert exact[3].zeta_half_power / ZETA_TEST[3] - 1 > 0.02


def test_mode1_leakage_bias_matches_expected_h1():
    """Mode 1 (zeta 0.014 at 45.6 Hz, 5 lines): Hann leakage reads damping high and the peak low.

    The expected Welch H1 (warpdamp.post.leakage, impulse response times the window's normalised
    autocorrelation) predicts the bias; a long record (300 s, 149 averages) shows the simulation follows it.
    The leakage-aware curve fit, and 16 s blocks, recover the truth.
    """
    from warpdamp.post.leakage import expected_h1

    model = paper_model()
    acq = virtual_test(model, 300.5, 10000.0, 1.0, seed=5, band=(5.0, 2200.0))
    n = int(300 * FS_ACQ)
    force, acc = acq.data[0, :n], acq.data[1:2, :n]
    sim = h1(force, acc, FS_ACQ)
    f_e, H_e = expected_h1(model, Y_SENSORS[0], Y_DRIVE, FS_ACQ, 20000, kind="accelerance")
    np.testing.assert_allclose(f_e, sim.f)
    H_e = H_e / G0
    H_t = eq24_accelerance(model, Y_SENSORS[:1], Y_DRIVE, sim.f)[0] / G0
    band = [BANDS[0]]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CoarseResolutionWarning)
        (r_sim,) = mode_table(sim.f, sim.H[0], band)
        (r_exp,) = mode_table(f_e, H_e, band)
        (r_true,) = mode_table(sim.f, H_t, band, fit=False)
        (r_fix,) = mode_table(sim.f, sim.H[0], band, leakage=(FS_ACQ, 20000, "hann"))
    # the bias: peak ~4 % low, half-power damping ~10 % above the same estimator on the true FRF
    assert r_exp.peak / r_true.peak - 1 < -0.03
    assert r_exp.zeta_half_power / r_true.zeta_half_power - 1 > 0.08
    # the simulation shows it
    assert r_sim.peak == pytest.approx(r_exp.peak, rel=0.015)
    assert r_sim.zeta_half_power == pytest.approx(r_exp.zeta_half_power, rel=0.03)
    # a plain fit inherits part of the bias; the leakage-aware fit recovers the truth
    assert r_sim.zeta_fit / ZETA_TEST[0] - 1 > 0.02
    assert r_fix.zeta_fit == pytest.approx(ZETA_TEST[0], rel=0.02)
    assert r_fix.f_fit == pytest.approx(F_TEST[0], rel=2e-3)
    # longer blocks: 16 s (0.0625 Hz lines, 21 lines across the half-power band)
    longer = h1(force, acc, FS_ACQ, block_s=16.0)
    (r_long,) = mode_table(longer.f, longer.H[0], band)
    assert not r_long.coarse
    assert r_long.zeta_half_power == pytest.approx(ZETA_TEST[0], rel=0.02)
    assert r_long.zeta_fit == pytest.approx(ZETA_TEST[0], rel=0.02)


def test_kind_conversions_against_eq24(record):
    model = record[0]
    f = np.linspace(0.0, 1000.0, 401)
    A = eq24_accelerance(model, Y_SENSORS, Y_DRIVE, f)
    w = 2 * np.pi * f
    with np.errstate(divide="ignore", invalid="ignore"):
        R = np.where(w > 0, A / -(w**2), np.nan)
    R_conv = convert(A / G0, f, "accelerance", "receptance", "g/N", "m/N")
    np.testing.assert_allclose(R_conv[:, 1:], R[:, 1:], rtol=1e-12)
    assert np.all(np.isnan(R_conv[:, 0]))
    M = convert(R_conv, f, "receptance", "mobility")
    np.testing.assert_allclose(M[:, 1:], 1j * w[1:] * R[:, 1:], rtol=1e-12)
    np.testing.assert_allclose(convert(M, f, "mobility", "accelerance")[:, 1:], A[:, 1:], rtol=1e-12)


def test_h1_options(record):
    model, force, acc = record
    r16 = h1(force, acc[:2], FS_ACQ, n_averages=16)  # paper: 16 averages (34 s of data)
    assert r16.n_averages == 16
    mob = h1(force, acc[:1], FS_ACQ, kind="mobility", units="(m/s)/N")
    acc_si = h1(force, acc[:1], FS_ACQ, units="(m/s^2)/N")
    k = 1000
    assert mob.H[0, k] == pytest.approx(acc_si.H[0, k] / (1j * 2 * np.pi * mob.f[k]), rel=1e-12)
    np.testing.assert_allclose(acc_si.to(units="g/N").H, acc_si.H / G0)
    with pytest.raises(ValueError):
        h1(force[:100], acc[:, :100], FS_ACQ)
    # a count the record cannot hold is refused with the count it does hold (10 s: 4 blocks at 50 %)
    n10 = int(10 * FS_ACQ)
    assert h1(force[:n10], acc[:1, :n10], FS_ACQ).n_averages == 4
    with pytest.raises(ValueError, match="holds 4 averages of 4 s blocks at 50 % overlap, fewer than the 16"):
        h1(force[:n10], acc[:1, :n10], FS_ACQ, n_averages=16)
    with pytest.raises(ValueError, match="at least 1"):
        h1(force, acc[:1], FS_ACQ, n_averages=0)


def test_anti_alias_filter_and_acquisition():
    taps, up, down = anti_alias_filter(40000.0, 5000.0)
    assert (up, down) == (1, 8)
    w, H = freqz(taps, worN=8192, fs=40000.0)
    db = 20 * np.log10(np.abs(H) + 1e-300)
    assert np.max(np.abs(db[w <= 5000.0 / 2.56])) < 0.01
    assert np.max(db[w >= 2500.0]) < -99.0
    # tones: 1 kHz passes with its phase (zero-phase), 3.1 kHz (would alias to 1.9 kHz) is gone
    fs = 40000.0
    t = np.arange(int(2.0 * fs)) / fs
    x = np.sin(2 * np.pi * 1000.0 * t) + np.sin(2 * np.pi * 3100.0 * t)
    acq = acquire(t, x, fs, 5000.0, settle_time=0.5)
    assert acq.t[0] == pytest.approx(0.5) and acq.fs == 5000.0
    np.testing.assert_allclose(acq.data, np.sin(2 * np.pi * 1000.0 * acq.t), atol=2e-4)
    # a rational ratio (51.2 kHz front end to 5 kS/s)
    fs = 51200.0
    t = np.arange(int(1.0 * fs)) / fs
    acq = acquire(t, np.cos(2 * np.pi * 700.0 * t), fs, 5000.0, settle_time=0.1)
    np.testing.assert_allclose(acq.data, np.cos(2 * np.pi * 700.0 * acq.t), atol=2e-4)


def test_boxcar_acceleration_is_exact():
    fs = 1000.0
    t = np.arange(50) / fs
    v = 2.0 + 3.0 * t**2  # a = 6 t; its mean over [t_k, t_k+1] is 6 (t_k + 1/(2 fs))
    np.testing.assert_allclose(boxcar_acceleration(v, fs), 6.0 * (t[:-1] + 0.5 / fs), rtol=1e-9)
