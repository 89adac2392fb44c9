"""Mode tables: CSV and UFF 55/15 round trips, the pyuff sample files, mass-normalisation checks."""


import numpy as np
import pytest

from warpdamp.beam.builder import build_modal_model
from warpdamp.beam.tables import (check_mass_normalisation, generalized_masses, read_mode_table,
                                  read_mode_table_csv, read_mode_table_uff, write_mode_table_csv,
                                  write_mode_table_uff)
from warpdamp.errors import ConfigError
from paths import SHARED

UFF_DIR = SHARED / "reference" / "uff"
Y = np.linspace(0.0, 0.85, 121)


@pytest.fixture(scope="module")
def fe_model():
    return build_modal_model({"rotary_inertia": False, "max_frequency": 2000.0}).with_modal_parameters(
        zeta=[0.014, 0.016, 0.011, 0.017, 0.02])


@pytest.mark.parametrize("ext", ["csv", "uff"])
def test_round_trip(fe_model, tmp_path, ext):
    path = tmp_path / f"modes.{ext}"
    (write_mode_table_csv if ext == "csv" else write_mode_table_uff)(fe_model, path)
    t = read_mode_table(path)
    np.testing.assert_allclose(t.frequency_hz, fe_model.frequency_hz, rtol=1e-5)  # UFF: 6 digits
    np.testing.assert_allclose(t.zeta, fe_model.zeta, rtol=1e-6)
    np.testing.assert_allclose(t.mass, fe_model.mass, rtol=1e-6)
    nodes = fe_model.y_nodes
    np.testing.assert_allclose(t.shape(nodes), fe_model.shape(nodes), rtol=1e-5, atol=1e-5 * 4)  # UFF: 6 digits
    # between stations: cubic Hermite on the written slopes
    scale = np.abs(fe_model.shape(Y)).max(axis=0)
    assert np.all(np.abs(t.shape(Y) - fe_model.shape(Y)).max(axis=0) < 1e-3 * scale)
    # independent check of the normalisation of the re-read shapes: int rhoA psi^2 dy = 1
    rhoA = fe_model.section.rhoA
    np.testing.assert_allclose(generalized_masses(t, rhoA), 1.0, rtol=2e-3)
    check_mass_normalisation(t, rhoA)


def test_csv_without_masses_takes_them_from_rho_a(tmp_path):
    # an analytic shape in its own scaling: psi = 1 - cos(pi y / 2L) (not a mode; a normalisation check)
    L = 0.85
    y = np.linspace(0, L, 201)
    psi = 1 - np.cos(np.pi * y / (2 * L))
    path = tmp_path / "t.csv"
    path.write_text("# my FE export\ny [m],44.8\n" + "".join(f"{a},{b}\n" for a, b in zip(y, psi)))
    t = read_mode_table_csv(path, mass_per_length=0.3)
    # int_0^L (1 - cos(pi y/2L))^2 dy = L (3/2 - 4/pi)
    np.testing.assert_allclose(t.mass, 0.3 * L * (1.5 - 4 / np.pi), rtol=1e-5)
    assert t.frequency_hz[0] == pytest.approx(44.8)
    # a stated mass that contradicts rho A is refused
    path.write_text("# mass,1.0\ny,44.8\n" + "".join(f"{a},{b}\n" for a, b in zip(y, psi)))
    with pytest.raises(ValueError, match="generalized mass"):
        read_mode_table_csv(path, mass_per_length=0.3)


def test_pyuff_sample_dataset55_files_import():
    t = read_mode_table_uff(UFF_DIR / "uff55_translation.uff", node_y={1: 0.0, 2: 0.2, 3: 0.4, 4: 0.6})
    assert t.n_modes == 3
    np.testing.assert_allclose(t.frequency_hz, [10.0, 12.0, 13.0])
    np.testing.assert_allclose(t.shape([0.0, 0.2, 0.4, 0.6])[:, 0], [-1.46518, 0.150162, -0.376396, 0.724863])
    c = read_mode_table_uff(UFF_DIR / "uff55_sample_record10.uff", node_y={111111: 0.1, 60101: 0.5})
    eig = complex(-0.1111111, 41.11111)  # [rad/s], in the file
    np.testing.assert_allclose(c.frequency_hz, abs(eig) / (2 * np.pi), rtol=1e-6)
    np.testing.assert_allclose(c.zeta, 0.1111111 / abs(eig), rtol=1e-6)
    # complex shape (r3) made real by turning its dominant component real
    v = np.array([0.00711111 + 0.00411111j, -0.04111111 - 0.01111111j])
    np.testing.assert_allclose(c.shape([0.1, 0.5])[:, 0], np.real(v * np.exp(-1j * np.angle(v[1]))), rtol=1e-5)
    with pytest.raises(ValueError, match="dataset 15"):
        read_mode_table_uff(UFF_DIR / "uff55_translation.uff")


def test_table_model_from_config(fe_model, tmp_path):
    path = tmp_path / "modes.uff"
    write_mode_table_uff(fe_model, path)
    m = build_modal_model({"model": "table", "table": str(path), "max_frequency": 1000.0})
    assert m.n_modes == int(np.sum(fe_model.frequency_hz < 1000.0))
    np.testing.assert_allclose(m.zeta, fe_model.zeta[: m.n_modes])  # the table's damping is kept
    with pytest.raises(ConfigError, match="beam.table"):
        build_modal_model({"model": "table", "table": str(tmp_path / "missing.csv")})


@pytest.mark.parametrize("text, match", [
    ("y,psi1,psi2\n0,0,0\n0.85,1,1\n", "must name each mode's natural frequency"),
    ("y,45,240\n0,0,0\n0.4,0.3\n0.85,1,1\n", "station row 2 has 2 values, the header 3 columns"),
    ("y,45,240\n0,0,0\n0.4,0.3,nan\n0.85,1,1\n", "station row 2 holds a value that is not finite"),
    ("y,45,240\n0,0,0\n0.4,0.3,x\n0.85,1,1\n", "station row 2 is not numeric"),
    ("# zeta,0.01,abc\ny,45,240\n0,0,0\n0.85,1,1\n", "'# zeta' must list numbers"),
    ("# zeta,0.01,1.5\ny,45,240\n0,0,0\n0.85,1,1\n", "0 <= zeta < 1 .*mode 2 has f = 240 Hz, zeta = 1.5"),
])
def test_a_mode_table_that_cannot_be_read_is_refused_by_row_and_reason(tmp_path, text, match):
    """A user's table with a wrong header, a short or non-numeric or NaN row, or an overdamped mode: one
    message naming the table, the row or mode and the reason (a NaN row once failed inside the spline with a
    message about ``y``; zeta 1.5 was read)."""
    path = tmp_path / "modes.csv"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match) as info:
        build_modal_model({"model": "table", "table": str(path)})
    assert str(info.value).count("modes.csv") == 1
