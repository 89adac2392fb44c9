"""``warpdamp modes CONFIG.toml`` and the [beam] config checks."""

import numpy as np
import pytest

from warpdamp.beam.builder import BEAM_DEFAULTS, build_modal_model, validate_beam_section
from warpdamp.cli import main
from warpdamp.errors import ConfigError


def test_modes_command_prints_table_and_writes_png(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[beam]\nmodel = "sandwich"\nmax_frequency = 1200.0\n'
                   '[beam.update]\nmethod = "naive"\n[sensors]\npositions = [0.85, 0.55]\n[drive]\nposition = 0.275\n')
    png = tmp_path / "m.png"
    assert main(["modes", str(cfg), "-o", str(png)]) == 0
    out = capsys.readouterr().out
    rows = [line.split() for line in out.splitlines() if line.strip()[:1].isdigit()]
    f = np.array([float(r[1]) for r in rows])
    np.testing.assert_allclose(f, [45.6, 241.7, 575.0, 835.5], atol=0.006)  # Table 2, updated
    assert "psi(0.55)" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_modes_command_reports_bad_key(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[beam]\ncore_thicknes = 0.02\n")
    assert main(["modes", str(cfg), "-o", str(tmp_path / "m.png")]) == 2
    assert "beam.core_thicknes" in capsys.readouterr().err


@pytest.mark.parametrize("section, key", [
    ({"core_thickness": -0.01}, "beam.core_thickness"),
    ({"core_shear_modulus": "soft"}, "beam.core_shear_modulus"),
    ({"model": "plate"}, "beam.model"),
    ({"zeta": [0.01, -0.1]}, "beam.zeta[1]"),
    ({"n_elements": 0}, "beam.n_elements"),
    ({"rotary_inertia": 1}, "beam.rotary_inertia"),
    ({"point_masses": [{"y": 0.9, "mass": 0.01}]}, "beam.point_masses[0].y"),
    ({"point_masses": [{"y": 0.5}]}, "beam.point_masses[0]"),
    ({"model": "table"}, "beam.table"),
    ({"update": {"method": "exact"}}, "beam.update.method"),
    ({"update": {"zeta": [0.01]}}, "beam.update.zeta"),
    ({"update": {"response_y": 1.0}}, "beam.update.response_y"),
    ({"update": {"foo": 1}}, "beam.update.foo"),
    ({"zeta": 1.2}, "beam.zeta"),  # overdamped: no peak to read
    ({"zeta": [0.01, 1.0]}, "beam.zeta[1]"),
    ({"update": {"zeta": [0.014, 0.016, 0.011, 1.5], "frequencies_hz": [45.6, 241.7, 575.0, 835.5]}},
     "beam.update.zeta[3]"),
])
def test_bad_values_name_the_key(section, key):
    with pytest.raises(ConfigError) as exc:
        validate_beam_section(section)
    assert exc.value.key == key


def test_more_modes_than_the_elements_hold_is_a_config_error():
    from warpdamp.beam.builder import build_modal_model

    with pytest.raises(ConfigError, match="320 bending DOFs") as exc:
        build_modal_model({"n_modes": 500})
    assert exc.value.key == "beam.n_modes"


def test_modal_data_refuses_an_overdamped_or_nan_mode_on_every_path():
    """The constructor and ``with_modal_parameters`` (the path of beam.zeta and of updating) alike."""
    import numpy as np

    from warpdamp.modal import EulerBernoulliCantilever

    m = EulerBernoulliCantilever(1.0e3, 2.0, 0.85, n_modes=3)
    with pytest.raises(ValueError, match="mode 2 has .* zeta = 1"):
        m.with_modal_parameters(zeta=[0.01, 1.0, 0.01])
    with pytest.raises(ValueError, match="mode 3 has f = nan"):
        m.with_modal_parameters(omega=np.array([1.0, 2.0, np.nan]))


def test_defaults_are_table1_and_validation_is_idempotent():
    b = validate_beam_section({})
    assert (b["length"], b["width"], b["face_thickness"], b["core_thickness"]) == (0.85, 0.08, 0.0005, 0.0254)
    assert (b["face_density"], b["face_youngs_modulus"], b["core_density"]) == (2800.0, 72e9, 32.0)
    assert b["core_shear_modulus"] == 0.89e8 and b["model"] == "sandwich" and b["max_frequency"] == 6000.0
    assert b["update"] is None
    b2 = validate_beam_section({"update": {}})
    assert validate_beam_section(b2) == b2
    assert set(BEAM_DEFAULTS) < set(b)


def test_euler_bernoulli_model_below_max_frequency():
    m = build_modal_model({"model": "euler_bernoulli"})
    # EB: f_n = (beta_n L)^2 sqrt(EI/rhoA) / (2 pi L^2); with Table 1: f_1 = 44.78 Hz
    assert m.frequency_hz[0] == pytest.approx(44.78, abs=0.01)
    # beta_n L ~ (n - 1/2) pi: f_7 = 5.31 kHz < 6 kHz < f_8 = 7.07 kHz
    assert np.all(m.frequency_hz < 6000.0) and m.n_modes == 7
