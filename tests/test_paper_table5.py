"""``examples/paper_table5.py``: its copy of the paper's Table 5 is the reference transcription, it pairs a
case with the paper's row by mass ratio, and it reads the peaks of a known linear system."""

import csv
import json
from pathlib import Path

import h5py
import numpy as np
import pytest
from paths import SHARED, script_module
from test_paper_table4 import _accelerance

import warpdamp

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "paper_table5.py"
TABLES = SHARED / "reference" / "paper_tables.json"
G = 9.80665


def _script():
    return script_module(EXAMPLE)


@pytest.mark.skipif(not TABLES.is_file(), reason="the shared reference tables are not beside this checkout")
def test_the_scripts_paper_values_are_the_reference_transcription():
    mod, ref = _script(), json.loads(TABLES.read_text())["table5_mass_ratio"]
    assert {r["mass_ratio"]: (r["mode1"], r["mode2"], r["mode3"]) for r in ref["rows"]} == mod.PAPER_TABLE5
    assert {int(k[-1]): tuple(v) for k, v in ref["frequency_shift_Hz"].items()} == mod.PAPER_SHIFT


def test_cases_pair_with_the_nearest_mass_ratio_within_ten_percent():
    row = _script().paper_row
    assert row(0.0) == 0.0
    assert row(0.0193) == 0.019 and row(0.0386) == 0.038 and row(0.1545) == 0.152
    assert row(0.05) is None and row(0.0045) is None and row(0.11) is None


def _result(path, modes, mass_ratio, per_cell=12):
    """A result file: white force through ``modes`` (f_k, zeta_k), periodic, so the FRF holds on its lines."""
    fs, T = 2000.0, 200.0
    n = int(fs * T)
    force = np.random.default_rng(5).standard_normal(n)
    f = np.fft.rfftfreq(n, 1 / fs)
    acc = np.fft.irfft(np.fft.rfft(force) * _accelerance(f, modes, [1.0] * len(modes)), n)[None]
    cfg = warpdamp.load_config({"particles": {"per_cell": per_cell, "radius": 0.001}})
    with h5py.File(path, "w") as fh:
        fh.attrs["config_toml"] = cfg.to_toml()
        fh.attrs["status"] = "complete"
        fh.attrs["summary_json"] = json.dumps({"cases": [{"particles_per_cell": per_cell, "mass_ratio": mass_ratio}]})
        g = fh.create_group("acquisition")
        g.create_dataset("force", data=force[None]).attrs["units"] = "N"
        g.create_dataset("acceleration", data=acc[None]).attrs["units"] = "m/s^2"
        g.attrs["sample_rate"] = fs
    return modes


def _exact_peak(fk, modes):
    """Frequency [Hz] and magnitude [g/N] of the exact accelerance's peak near fk."""
    f = np.arange(0.8 * fk, 1.2 * fk, 0.001)
    mag = np.abs(_accelerance(f, modes, [1.0] * len(modes)))
    return f[np.argmax(mag)], mag.max() / G


def test_the_script_reads_the_peaks_and_the_shift_of_known_linear_systems(tmp_path):
    """Two files, a bare and a loaded linear system: each case's three peaks within 3 % of the exact FRF's
    and two lines (0.5 Hz) of its frequency (measured: within 2.2 %; the Hann window's leakage lowers
    the peak of mode 1, 9 half-power lines wide), in the row of
    its mass ratio; the shift table pairs the bare beam with the highest ratio."""
    bare = _result(tmp_path / "bare.h5", [(45.5, 0.025), (241.5, 0.016), (575.0, 0.011)], 0.0, per_cell=0)
    load = _result(tmp_path / "load.h5", [(38.0, 0.04), (233.0, 0.03), (571.0, 0.02)], 0.0775)
    out = tmp_path / "t5"
    assert _script().main([str(tmp_path / "bare.h5"), str(tmp_path / "load.h5"), "--out", str(out)]) == 0
    with open(f"{out}.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [(float(r["mass_ratio"]), int(r["mode"])) for r in rows] == [(0.0, 1), (0.0, 2), (0.0, 3),
                                                                       (0.0775, 1), (0.0775, 2), (0.0775, 3)]
    for r, modes in zip(rows, [bare] * 3 + [load] * 3):
        k = int(r["mode"]) - 1
        f_peak, peak = _exact_peak(modes[k][0], modes)
        assert float(r["peak_warpdamp"]) == pytest.approx(peak, rel=0.03)
        assert abs(float(r["f_warpdamp"]) - f_peak) <= 0.5
    assert [float(r["peak_paper"]) for r in rows] == [10.8, 26.9, 35.5, 3.3, 10.5, 23.3]
    text = (tmp_path / "t5.md").read_text()
    assert "| 1 | 45.50 -> 38.00 | 45.5 -> 36.0 |" in text
    assert (tmp_path / "t5.png").stat().st_size > 0


def test_cases_at_one_mass_ratio_are_summarized_by_their_spread(tmp_path):
    """The constant-mass study (Sec. 3.8): two cases that pair with one row (12 and 6 balls at ratio 0.0193)
    get a spread table, each mode's frequency range and its peaks' max / min within 3 % of the exact FRFs';
    a single case per row gets none."""
    a = _result(tmp_path / "a.h5", [(45.5, 0.03), (241.5, 0.02), (575.0, 0.011)], 0.0193, per_cell=12)
    b = _result(tmp_path / "b.h5", [(44.0, 0.05), (240.0, 0.03), (575.0, 0.011)], 0.0193, per_cell=6)
    mod = _script()
    assert mod.main([str(tmp_path / "a.h5"), str(tmp_path / "b.h5"), "--out", str(tmp_path / "t")]) == 0
    text = (tmp_path / "t.md").read_text()
    assert "paper's row 0.019; balls per cell 12, 6" in text
    lines = {int(s.split("|")[1]): s for s in text.splitlines() if s.count("|") == 5 and s[2].isdigit()}
    assert sorted(lines) == [1, 2, 3]
    for k in range(3):
        cells = [c.strip() for c in lines[k + 1].split("|")[1:-1]]
        f_lo, f_hi = (float(x) for x in cells[1].split(" - "))
        fa, pa = _exact_peak(a[k][0], a)
        fb, pb = _exact_peak(b[k][0], b)
        assert abs(f_lo - min(fa, fb)) <= 0.5 and abs(f_hi - max(fa, fb)) <= 0.5
        assert float(cells[3]) == pytest.approx(max(pa, pb) / min(pa, pb), rel=0.03)
    assert mod.main([str(tmp_path / "a.h5"), "--out", str(tmp_path / "one")]) == 0
    assert "Cases at one mass ratio" not in (tmp_path / "one.md").read_text()
    _result(tmp_path / "bare.h5", [(45.5, 0.025), (241.5, 0.016), (575.0, 0.011)], 0.0, per_cell=0)
    assert mod.main([str(tmp_path / n) for n in ("bare.h5", "a.h5", "b.h5")] + ["--out", str(tmp_path / "s")]) == 0
    text = (tmp_path / "s.md").read_text()
    assert "Frequency shift" not in text and "Cases at one mass ratio" in text  # one table per reading
