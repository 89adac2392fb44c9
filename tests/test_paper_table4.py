"""``examples/paper_table4.py``: its copy of the paper's Tables 2 and 4 is the reference transcription, and
it reads the four modes of a known linear system (frequency, half-power damping) into the right rows."""

import csv
import json
from pathlib import Path

import h5py
import numpy as np
import pytest
from paths import SHARED, script_module

import warpdamp

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "paper_table4.py"
TABLES = SHARED / "reference" / "paper_tables.json"


def _script():
    return script_module(EXAMPLE)


@pytest.mark.skipif(not TABLES.is_file(), reason="the shared reference tables are not beside this checkout")
def test_the_scripts_paper_values_are_the_reference_transcription():
    mod, ref = _script(), json.loads(TABLES.read_text())
    assert {r["mode"]: (r["f_test_Hz"], r["zeta_test"]) for r in ref["table2_bare_beam"]} == mod.PAPER_BARE
    table4 = {row["balls_per_cell"]: {m["mode"]: (m["f_test"], m["f_comp"], m["zeta_test"], m["zeta_comp"])
                                      for m in row["modes"]} for row in ref["table4_fill_fraction"]}
    assert table4 == mod.PAPER_TABLE4
    assert {row["balls_per_cell"]: row["fill_fraction"] for row in ref["table4_fill_fraction"]} == \
        {b: f for b, f in mod.FILL_FRACTION.items() if b}


def _half_power_exact(fk, z, modes, scale):
    """Peak frequency and half-power damping of the exact accelerance of ``modes`` near mode (fk, z), on a
    0.001 Hz grid (the neighbours' tails shift both off fk and z a little)."""
    f = np.arange(0.6 * fk, 1.4 * fk, 0.001)
    mag = np.abs(_accelerance(f, modes, scale))
    lo, hi = fk * (1 - 8 * z), fk * (1 + 8 * z)
    band = (f > lo) & (f < hi)
    i = np.flatnonzero(band)[np.argmax(mag[band])]
    level = mag[i] / np.sqrt(2)
    j = i
    while mag[j] > level:
        j -= 1
    k = i
    while mag[k] > level:
        k += 1
    fl = np.interp(level, [mag[j], mag[j + 1]], [f[j], f[j + 1]])
    fh = np.interp(level, [mag[k], mag[k - 1]], [f[k], f[k - 1]])
    return f[i], (fh - fl) / (2 * f[i])


def _accelerance(f, modes, scale):
    w = 2 * np.pi * np.asarray(f)
    return sum(sk * -w**2 / ((2 * np.pi * fk) ** 2 - w**2 + 2j * z * 2 * np.pi * fk * w)
               for sk, (fk, z) in zip(scale, modes))


def test_the_script_reads_the_modes_of_a_known_linear_system(tmp_path):
    """A result file whose accelerations are white force through four modes (f_k, zeta_k) chosen off the
    paper's values: the table lists each mode in its row, at the peak and half-power damping of the exact
    FRF (on a fine grid) within two frequency lines (0.5 Hz: the peak line of a flat top scatters) and 8 % in
    damping. 99 averages; measured over seeds 1-8: modes 2-4 within 0.5 %, mode 1 +2 to +6 % (its 9-line
    half-power band is the one the Hann window's leakage broadens most)."""
    fs, T = 2000.0, 200.0
    n = int(fs * T)
    rng = np.random.default_rng(3)
    force = rng.standard_normal(n)
    f = np.fft.rfftfreq(n, 1 / fs)
    modes = [(47.0, 0.025), (236.0, 0.018), (590.0, 0.012), (850.0, 0.016)]
    scales = [[1.0 + 0.2 * s + 0.1 * k for k in range(4)] for s in range(5)]
    F = np.fft.rfft(force)
    # periodic: the FRF holds exactly on the record's lines
    acc = np.stack([np.fft.irfft(F * _accelerance(f, modes, scales[s]), n) for s in range(5)])
    path = tmp_path / "linear.h5"
    cfg = warpdamp.load_config({"particles": {"per_cell": 6}})
    with h5py.File(path, "w") as fh:
        fh.attrs["config_toml"] = cfg.to_toml()
        fh.attrs["status"] = "complete"
        g = fh.create_group("acquisition")
        g.create_dataset("force", data=force[None]).attrs["units"] = "N"
        g.create_dataset("acceleration", data=acc[None]).attrs["units"] = "m/s^2"
        g.attrs["sample_rate"] = fs
    out = tmp_path / "t4"
    assert _script().main([str(path), "--out", str(out)]) == 0
    rows = list(csv.DictReader(open(f"{out}.csv")))
    assert [int(r["mode"]) for r in rows] == [1, 2, 3, 4]
    for r, (fk, z) in zip(rows, modes):
        assert int(r["balls"]) == 6 and float(r["zeta_test"]) == _script().PAPER_TABLE4[6][int(r["mode"])][2]
        f_peak, zeta = _half_power_exact(fk, z, modes, scales[0])
        assert abs(float(r["f_warpdamp"]) - f_peak) <= 0.5
        assert float(r["zeta_warpdamp"]) == pytest.approx(zeta, rel=0.08)
    assert (tmp_path / "t4.png").stat().st_size > 0


@pytest.mark.skipif(not TABLES.is_file(), reason="the shared reference tables are not beside this checkout")
def test_the_script_pools_an_ensemble_of_seeds_into_one_row_per_mode(tmp_path):
    """The same kind of linear system as above, its 200 s record cut into 10 cases of 20 s stored as a sweep over
    run.seed: with ``--ensemble`` the 10 cases give one row per mode with 10 x 9 = 90 averages, at the exact FRF's
    peak within two lines and its half-power damping within 8 %; without it, 40 rows of 9 averages each."""
    fs, T, parts = 2000.0, 200.0, 10
    n = int(fs * T)
    force = np.random.default_rng(5).standard_normal(n)
    f = np.fft.rfftfreq(n, 1 / fs)
    modes = [(47.0, 0.025), (236.0, 0.018), (590.0, 0.012), (850.0, 0.016)]
    scales = [[1.0 + 0.2 * s + 0.1 * k for k in range(4)] for s in range(5)]
    F = np.fft.rfft(force)
    acc = np.stack([np.fft.irfft(F * _accelerance(f, modes, scales[s]), n) for s in range(5)])
    m = n // parts
    path = tmp_path / "ensemble.h5"
    cfg = warpdamp.load_config({"particles": {"per_cell": 6}, "sweep": {"run.seed": list(range(1, parts + 1))}})
    with h5py.File(path, "w") as fh:
        fh.attrs["config_toml"] = cfg.to_toml()
        fh.attrs["status"] = "complete"
        g = fh.create_group("acquisition")
        g.create_dataset("force", data=force.reshape(parts, m)).attrs["units"] = "N"
        g.create_dataset("acceleration", data=acc.reshape(5, parts, m).transpose(1, 0, 2)).attrs["units"] = "m/s^2"
        g.attrs["sample_rate"] = fs
    out = tmp_path / "t4e"
    assert _script().main([str(path), "--out", str(out), "--ensemble"]) == 0
    rows = list(csv.DictReader(open(f"{out}.csv")))
    assert [int(r["mode"]) for r in rows] == [1, 2, 3, 4] and {int(r["averages"]) for r in rows} == {90}
    for r, (fk, z) in zip(rows, modes):
        f_peak, zeta = _half_power_exact(fk, z, modes, scales[0])
        assert abs(float(r["f_warpdamp"]) - f_peak) <= 0.5
        assert float(r["zeta_warpdamp"]) == pytest.approx(zeta, rel=0.08)
        assert float(r["record_s"]) == pytest.approx(T)
    assert _script().main([str(path), "--out", str(tmp_path / "t4c")]) == 0
    rows = list(csv.DictReader(open(f"{tmp_path / 't4c'}.csv")))
    assert len(rows) == 4 * parts and {int(r["averages"]) for r in rows} == {9}
    assert _script().main([str(path), "--out", str(out), "--ensemble", "--averages", "16"]) == 2
