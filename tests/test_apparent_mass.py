"""``examples/results/apparent_mass.py`` reads the bed's apparent mass M = F/a, and the damping it adds to a
mode, from a result: checked on a record whose cell force is a known mass and dashpot driven by a random
acceleration, against the dashpot's exact discrete transfer function and the added damping of a dashpot at
a mode's point, psi^2 c / (2 m_k omega_k)."""

from pathlib import Path

import h5py
import numpy as np
import pytest
from paths import script_module

SCRIPT = Path(__file__).resolve().parents[1] / "examples" / "results" / "apparent_mass.py"
FS, DURATION = 50000.0, 9.0  # record rate [Hz], length [s] (1 s skipped, then 4 s blocks at 50 % overlap)
M_E, C = 0.003, 1.5  # the bed: 3 g moving with the cells, a 1.5 N s/m dashpot
OMEGA = 2 * np.pi * np.array([45.6, 241.7, 575.0, 838.9])
MODAL_MASS, PSI = np.array([0.94, 1.1, 1.3, 1.0]), np.array([4.0, 3.8, 3.6, 3.5])


@pytest.fixture(scope="module")
def script():
    return script_module(SCRIPT)


@pytest.fixture(scope="module")
def record(tmp_path_factory):
    rng = np.random.default_rng(4)
    n = int(FS * DURATION) + 1
    v = np.cumsum(rng.standard_normal(n)) * 1e-4  # a random walk: velocity with power at every frequency
    a = np.diff(v) * FS  # what the script reads: the interval-mean acceleration
    v_mid = 0.5 * (v[1:] + v[:-1])
    force = np.concatenate([[0.0], -(M_E * a + C * v_mid)])  # on the cells, from the bed (reaction)
    path = tmp_path_factory.mktemp("apparent") / "dashpot.h5"
    with h5py.File(path, "w") as f:
        f.create_dataset("record/sensor_velocity", data=v[None, None, :])
        f["record"].attrs["sample_rate"] = FS
        f["cells/force_z"] = force[None]
        f["cells/case"] = np.zeros(2, dtype=np.int64)
        f["particles/cell"] = np.array([0, 0, 1, 1])
        f["particles/mass"] = np.full(4, 0.001)
        f["modal/psi_sensors"] = PSI[None]
        f["modal/mass"] = MODAL_MASS
        f["modal/omega"] = OMEGA
    return path


def test_apparent_mass_of_a_dashpot(script, record):
    mp, rows = script.apparent_mass(record)
    assert mp == pytest.approx(0.004)
    for k, r in enumerate(rows):
        f = np.arange(0.0, 2500.0, 0.25)  # the 4 s blocks' lines at the script's 5 kHz
        f = f[(f > r["lo"]) & (f < r["hi"])]
        # the interval mean of v against the difference of v: exactly 1 / (2 fs i tan(pi f / fs))
        m_exact = -(M_E + C / (2 * FS * 1j * np.tan(np.pi * f / FS)))
        assert r["re"] == pytest.approx(-M_E, rel=0.01)
        assert r["im"] == pytest.approx(np.mean(m_exact.imag), rel=0.01)
        assert r["f_mode"] == pytest.approx(OMEGA[k] / (2 * np.pi))
        # a dashpot c at the mode's point adds psi^2 c / (2 m_k omega_k); the band mean of 1 / omega differs
        # from 1 / omega_k by under 2 % in these bands
        assert r["dzeta"] == pytest.approx(PSI[k] ** 2 * C / (2 * MODAL_MASS[k] * OMEGA[k]), rel=0.03)


def test_apparent_mass_cli(script, record, capsys):
    assert script.main([str(record)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "m_p = 0.004 kg" in lines[0] and len(lines) == 2 + 4 + 1
    assert lines[-1].startswith("1Z acceleration RMS:")
    assert float(lines[2].split()[1]) == pytest.approx(-M_E / 0.004, abs=0.01)


def test_a_record_too_short_is_refused_not_read_as_nan(script, record, tmp_path):
    """The first 3 s of the record (under the 1 s dropped and one 4 s block): a named error, not rows of NaN."""
    short = tmp_path / "short.h5"
    n = int(3 * FS)
    with h5py.File(record) as f, h5py.File(short, "w") as g:
        for name in ("record/sensor_velocity", "cells/force_z"):
            g[name] = f[name][..., :n]
        g["record"].attrs["sample_rate"] = FS
        for name in ("cells/case", "particles/cell", "particles/mass", "modal/psi_sensors", "modal/mass",
                     "modal/omega"):
            g[name] = f[name][()]
    with pytest.raises(ValueError, match="a record of 3 s; the apparent mass needs 5 s"):
        script.apparent_mass(short)


def test_acceleration_bands_of_two_sines(script, tmp_path):
    """Two sines, 3 g at 45 Hz and 50 g at 2 kHz: each band holds its sine's RMS (amplitude / sqrt 2), and the
    band between holds next to nothing."""
    t = np.arange(int(FS * 4) + 1) / FS
    amp = np.array([3.0, 50.0]) * script.G
    freq = np.array([45.0, 2000.0])
    v = np.sum(amp[:, None] / (2 * np.pi * freq[:, None]) * np.sin(2 * np.pi * freq[:, None] * t), axis=0)
    path = tmp_path / "sines.h5"
    with h5py.File(path, "w") as f:
        f.create_dataset("record/sensor_velocity", data=v[None, None, :])
        f["record"].attrs["sample_rate"] = FS
    total, rms = script.acceleration_bands(path)
    # the interval-mean acceleration of a sine of frequency f is its amplitude times sinc(f / fs)
    expect = amp / np.sqrt(2) * np.sinc(freq / FS)
    assert rms[0] == pytest.approx(expect[0], rel=0.01)
    assert rms[2] == pytest.approx(expect[1], rel=0.01)
    assert rms[1] < 0.01 * expect[0]
    assert total == pytest.approx(np.hypot(*expect), rel=0.01)
