"""Updating to the paper's bare-beam test (Table 2 frequencies and damping, Table 5 peaks at 1Z)."""

import json

import numpy as np
import pytest

from warpdamp.beam.builder import build_modal_model
from warpdamp.beam.frf import G_STANDARD, modal_frf
from warpdamp.beam.update import naive_update, processed_modal_parameters, processed_update
from warpdamp.errors import ConfigError
from paths import SHARED

TABLES = json.loads((SHARED / "reference" / "paper_tables.json").read_text())
F_TEST = np.array([r["f_test_Hz"] for r in TABLES["table2_bare_beam"]])
Z_TEST = np.array([r["zeta_test"] for r in TABLES["table2_bare_beam"]])
bare = TABLES["table5_mass_ratio"]["rows"][0]
assert bare["mass_ratio"] == 0.0
PEAKS = np.array([bare["mode1"], bare["mode2"], bare["mode3"]])  # [g/N] at 1Z
R_Y, E_Y = 0.85, 0.275  # [m]: 1Z at the tip, shaker


@pytest.fixture(scope="module")
def fe():
    return build_modal_model({})


@pytest.fixture(scope="module")
def processed(fe):
    return processed_update(fe, F_TEST, Z_TEST, PEAKS, R_Y, E_Y, fs=5000.0, block_s=4.0)


def dense_peaks(model):
    """Peaks of the analytic Eq. 24 accelerance [g/N] on a fine grid near each test frequency."""
    out = []
    for f0 in F_TEST[:3]:
        f = np.linspace(0.97 * f0, 1.03 * f0, 30001)
        out.append(np.abs(modal_frf(model, f, R_Y, E_Y)).max() / G_STANDARD)
    return np.array(out)


def test_naive_update_substitutes_and_matches_peaks_analytically(fe):
    m = naive_update(fe, F_TEST, Z_TEST, PEAKS, R_Y, E_Y)
    np.testing.assert_allclose(m.frequency_hz[:4], F_TEST, rtol=1e-12)
    np.testing.assert_allclose(m.zeta[:4], Z_TEST, rtol=1e-12)
    # Eq. 25 is single-mode: the full Eq. 24 sum still gives the peaks within 3 %
    np.testing.assert_allclose(dense_peaks(m), PEAKS, rtol=0.03)
    # the higher modes are the FE model's (Eq. 26)
    np.testing.assert_allclose(m.omega[4:], fe.omega[4:])
    np.testing.assert_allclose(m.mass[3:], fe.mass[3:])


def test_naive_update_processed_like_the_test_is_biased(fe):
    """4 s Hann blocks: mode 1 (~5 lines in its half-power band) reads damping high and its peak low."""
    m = naive_update(fe, F_TEST, Z_TEST, PEAKS, R_Y, E_Y)
    f, pk, z = processed_modal_parameters(m, F_TEST, R_Y, E_Y, fs=5000.0, block_s=4.0)
    assert z[0] > 1.05 * Z_TEST[0]
    assert pk[0] < 0.97 * PEAKS[0]
    # modes 2 and 3 have more lines per band: bias below 3 %
    np.testing.assert_allclose(z[1:3], Z_TEST[1:3], rtol=0.03)
    np.testing.assert_allclose(pk[1:3], PEAKS[1:3], rtol=0.03)


def test_processed_update_reproduces_the_processed_test(processed):
    m, rep = processed
    assert rep.max_error < 1e-3
    f, pk, z = processed_modal_parameters(m, F_TEST, R_Y, E_Y, fs=5000.0, block_s=4.0)
    np.testing.assert_allclose(f, F_TEST, rtol=0.03)
    np.testing.assert_allclose(z, Z_TEST, rtol=0.03)
    np.testing.assert_allclose(pk[:3], PEAKS, rtol=0.03)
    # mode 1: the model needs less damping than the test reads, and its analytic peak is above the test's
    assert m.zeta[0] < 0.95 * Z_TEST[0]
    assert dense_peaks(m)[0] > 1.03 * PEAKS[0]


def test_update_from_config(fe, processed):
    naive = build_modal_model({"update": {"method": "naive"}})
    ref = naive_update(fe, F_TEST, Z_TEST, PEAKS, R_Y, E_Y)
    np.testing.assert_allclose(naive.mass, ref.mass, rtol=1e-9)
    proc = build_modal_model({"update": {}})
    np.testing.assert_allclose(proc.zeta, processed[0].zeta, rtol=1e-9)
    with pytest.raises(ConfigError, match="beam.update.peaks_g_per_n"):
        build_modal_model({"update": {"peaks_g_per_n": [1, 2, 3, 4, 5]}})
    with pytest.raises(ConfigError, match="beam.update"):
        build_modal_model({"n_modes": 2, "update": {}})
