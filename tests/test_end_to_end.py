"""End to end: config -> ``warpdamp.run`` -> HDF5 ``/acquisition`` -> H1 / half-power -> paper Table 2,
and ``warpdamp frf`` (PNG, markdown table, UFF 58) on a short particle run, and its bad-input messages.

References are the paper's numbers (``shared/reference/paper_tables.json``: Table 2 test frequencies
and damping, Table 5 bare-beam peaks at 1Z) and, for the CLI outputs, H1 recomputed here with
``scipy.signal`` directly from ``/acquisition``.

Settings chosen to keep the file fast on 2 CPU cores (measured, see each test):

* The bare beam takes the exact linear path, but its cost is set by ``exp_integrals`` evaluated on every
  record sample for every mode (``warpdamp/linear.py`` ``modal_response(..., t_out=...)``) plus writing the
  record (gzip-compressed when this was measured): 41 s at the default 50 kHz record rate with the 13 modes below 6 kHz take
  ~100 s per run. Here: ``run.record_rate = 10 kHz`` (still above twice the 5 kHz drive band, so the
  acquisition's anti-alias/resampling works as designed), ``drive.generation_rate = 10 kHz`` (the drive
  band 5-5000 Hz is still <= its Nyquist) and ``beam.max_frequency = 2.6 kHz`` (the 6 modes that lie in
  the 2.5 kHz acquisition band; the update is computed on that model, so it still reads Table 2 in
  expectation). One run then takes ~12 s. Modes 1-3 read the same to 4 digits as with all 13 modes.
* The bare path records on the drive's own grid with the exact recursion and the exact drive impulse
  (``warpdamp/api.py`` ``_record_bare_beam``), so its cost no longer depends on ``run.record_rate``.
* One 40 s random record (18 Hann blocks of 4 s, 50 % overlap) carries random error. Over drive seeds
  1-5 (default rates) mode 1 read zeta = 0.0162, 0.0152, 0.0127, 0.0136, 0.0139 (mean 0.0143) and peaks
  10.14, 10.46, 11.28, 11.01, 10.90 g/N (mean 10.76): the processed update reproduces Table 2 on
  average, but a single record scatters by ~9 % (zeta) and ~4 % (peak) in mode 1, whose half-power band
  spans only ~5 lines. Modes 2-4 scatter by < 1.5 %. So modes 2-4 are held to 3 % on one record and mode 1
  to its single-record scatter (see ``test_bare_beam_mode1_within_single_record_scatter``).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

import warpdamp
from warpdamp.cli import main
from warpdamp.post.frf import G0, h1
from warpdamp.post.modal_params import half_power, mode_table
from paths import SHARED

_TABLES = SHARED / "reference" / "paper_tables.json"
if _TABLES.is_file():
    _T = json.loads(_TABLES.read_text())
    F_TABLE2 = np.array([m["f_test_Hz"] for m in _T["table2_bare_beam"]])
    ZETA_TABLE2 = np.array([m["zeta_test"] for m in _T["table2_bare_beam"]])
    PEAKS_TABLE5 = np.array([_T["table5_mass_ratio"]["rows"][0][k] for k in ("mode1", "mode2", "mode3")])
else:  # the same numbers, transcribed from the paper
    F_TABLE2 = np.array([45.6, 241.7, 575.0, 835.5])
    ZETA_TABLE2 = np.array([0.014, 0.016, 0.011, 0.017])
    PEAKS_TABLE5 = np.array([10.8, 26.9, 35.5])

#: one band per mode around Table 2 (1Z accelerance)
BANDS = [(35.0, 55.0), (200.0, 290.0), (530.0, 620.0), (760.0, 920.0)]
DF = 0.25  # [Hz] 4 s blocks


def _bare_config(method: str) -> dict:
    return {
        "beam": {"max_frequency": 2600.0, "update": {"method": method}},  # update defaults: Table 2 + Table 5
        "particles": {"per_cell": 0},
        "drive": {"type": "random", "rms": 10.0, "generation_rate": 10000.0, "seed": 1},
        "run": {"duration": 41.0, "record_rate": 10000.0},
        "output": {"discard_time": 1.0},
    }


def _process_like_the_test(path):
    """H1 at 1Z (sensor 0), Hann, 4 s blocks, 50 % overlap; peak + half-power per Table 2 mode."""
    with h5py.File(path, "r") as fh:
        g = fh["acquisition"]
        fs = float(g.attrs["sample_rate"])
        force, acc = g["force"][0], g["acceleration"][0]
        t = g["time"][()]
    frf = h1(force, acc, fs, block_s=4.0, overlap=0.5, window="hann")
    rows = mode_table(frf.f, frf.H[0], BANDS, fit=False, warn=False)
    hp = np.array([half_power(frf.f, frf.H[0], b)[:3] for b in BANDS])  # f_peak, peak, zeta
    return {"fs": fs, "t": t, "force": force, "frf": frf, "rows": rows,
            "f": hp[:, 0], "peak": hp[:, 1], "zeta": hp[:, 2]}


@pytest.fixture(scope="module")
def bare(tmp_path_factory):
    d = tmp_path_factory.mktemp("bare")
    out = {}
    for method in ("processed", "naive"):
        t0 = time.perf_counter()
        res = warpdamp.run(_bare_config(method), str(d / f"{method}.h5"), progress=False)
        out[method] = _process_like_the_test(res.path)
        out[method]["summary"] = res.summary
        out[method]["wall_s"] = time.perf_counter() - t0
    return out


def test_bare_beam_takes_the_exact_path_and_records_the_test_acquisition(bare):
    p = bare["processed"]
    assert p["summary"]["bare_beam_exact"] is True
    # its ledger: the exact response integrated by 3-point Gauss-Legendre on the 10 kHz drive grid (modes to
    # 2.6 kHz), whose error ~(2 omega h)^6 / 2e6 is ~1e-4 of the drive work (the trapezoid rule had 1.2e-2); a
    # wrong modal load (drive shape or modal mass) would break the balance at the percent level
    assert 0.0 < p["summary"]["energy_closure"][0] < 1e-3
    assert p["fs"] == 5000.0
    # 40 s after the 1 s discard, 18 Welch averages of 4 s (the paper quotes 16, i.e. 34 s of its 40 s)
    assert p["t"][0] == pytest.approx(1.0, abs=1e-3)
    assert p["t"][-1] - p["t"][0] == pytest.approx(40.0, abs=0.05)
    assert p["frf"].n_averages == 18
    assert p["frf"].df == pytest.approx(DF)
    # 10 N RMS flat over 5-5000 Hz: PSD 100 / 4995 = 0.0200 N^2/Hz (the paper's 0.02). The 5 kHz acquisition
    # keeps the band below 2.5 kHz (RMS < 10/sqrt(2) = 7.07 N, less again through the anti-alias filter and
    # the Catmull-Rom interpolation of the 10 kHz drive samples); in 10-1000 Hz the level is the paper's.
    from scipy.signal import welch

    f, pff = welch(p["force"], fs=p["fs"], window="hann", nperseg=20000, noverlap=10000, detrend=False)
    level = float(np.mean(pff[(f >= 10.0) & (f <= 1000.0)]))
    print(f"force PSD 10-1000 Hz: {level:.5f} N^2/Hz, RMS in the acquisition: {np.std(p['force']):.3f} N")
    assert level == pytest.approx(10.0**2 / (5000.0 - 5.0), rel=0.05)
    assert np.std(p["force"]) < 10.0 / np.sqrt(2.0)


def test_bare_beam_processed_reproduces_table2_frequencies(bare):
    p = bare["processed"]
    for m in ("processed", "naive"):
        b = bare[m]
        print(f"\n{m} (run {b['wall_s']:.1f} s)")
        for k in range(4):
            pk = f"{b['peak'][k]:.3f} g/N (Table 5 {PEAKS_TABLE5[k]})" if k < 3 else f"{b['peak'][k]:.3f} g/N"
            print(f"  mode {k + 1}: f {b['f'][k]:.2f} Hz (Table 2 {F_TABLE2[k]}), zeta {b['zeta'][k]:.5f} "
                  f"(Table 2 {ZETA_TABLE2[k]}), peak {pk}")
    for k in range(4):
        tol = max(DF, 0.005 * F_TABLE2[k])
        assert abs(p["f"][k] - F_TABLE2[k]) <= tol + 1e-9, (k + 1, p["f"][k], F_TABLE2[k])
        assert p["rows"][k].f_peak == p["f"][k]


def test_bare_beam_processed_reproduces_table2_damping_modes_2_to_4(bare):
    """Half-power damping within 3 % of Table 2 for modes 2-4.

    Mode 4 is asserted too: at 1Z its half-power reading is distorted by the neighbouring modes' tails
    (the drive at 0.275 m is near a node of mode 4, its peak is only ~3.4 g/N; docs/beam.md), but the
    processed update calibrates exactly that processed reading (model zeta_4 = 0.0138 reads 0.017), so the
    chain must give 0.017 back. The naive model reads 0.024 there (asserted below)."""
    p = bare["processed"]
    for k in (1, 2, 3):
        assert p["zeta"][k] == pytest.approx(ZETA_TABLE2[k], rel=0.03), (k + 1, p["zeta"][k])
    assert np.allclose([r.zeta_half_power for r in p["rows"]], p["zeta"])


def test_bare_beam_processed_reproduces_table5_peaks_modes_2_3(bare):
    p = bare["processed"]
    for k in (1, 2):
        assert p["peak"][k] == pytest.approx(PEAKS_TABLE5[k], rel=0.03), (k + 1, p["peak"][k])


def test_bare_beam_mode1_within_single_record_scatter(bare):
    """Mode 1 of one 40 s record: within its single-record scatter (module docstring: ~9 % in zeta,
    ~4 % in the peak, 1 sigma) of Table 2 / Table 5: 20 % and 8 %."""
    p = bare["processed"]
    assert p["zeta"][0] == pytest.approx(ZETA_TABLE2[0], rel=0.20)
    assert p["peak"][0] == pytest.approx(PEAKS_TABLE5[0], rel=0.08)


@pytest.mark.xfail(strict=True, reason="statistics, not a bug: one 40 s random record scatters ~9 % in "
                   "mode-1 half-power damping (5-lines band); seed 1 reads 0.0161 (+15 %) and 10.18 g/N (-6 %); "
                   "the 3 % holds only for the ensemble mean (seeds 1-5: 0.0143, 10.76 g/N)")
def test_bare_beam_mode1_within_3_percent_on_one_record(bare):
    p = bare["processed"]
    assert p["zeta"][0] == pytest.approx(ZETA_TABLE2[0], rel=0.03)
    assert p["peak"][0] == pytest.approx(PEAKS_TABLE5[0], rel=0.03)


def test_naive_update_shows_the_mode1_processing_bias(bare):
    """The paper's substitution (naive) puts the test's zeta_1 = 0.014 into the model; processed like the
    test it reads higher damping and a lower peak (Hann leakage over a ~5-line half-power band). Same
    drive realisation for both, so the pair's random error is shared."""
    p, n = bare["processed"], bare["naive"]
    assert n["zeta"][0] > ZETA_TABLE2[0] * 1.03, n["zeta"][0]
    assert n["zeta"][0] > p["zeta"][0] * 1.03
    assert n["peak"][0] < p["peak"][0] * 0.98
    # modes 2, 3 hardly care (31 and 51 lines in their half-power bands): both methods within 1 %
    for k in (1, 2):
        assert n["zeta"][k] == pytest.approx(p["zeta"][k], rel=0.01)
        assert n["peak"][k] == pytest.approx(p["peak"][k], rel=0.01)
    # mode 4 in the naive model: the neighbours' tails distort its reading at 1Z (docs/beam.md: 0.024)
    assert n["zeta"][3] > ZETA_TABLE2[3] * 1.25
    assert abs(p["f"][3] - F_TABLE2[3]) < abs(n["f"][3] - F_TABLE2[3])


# --- warpdamp frf on a short particle run ---------------------------------------------------------------

BLOCK_S = 0.02  # [s] 100 samples at 5 kHz, 50 Hz lines (the 0.1 s record holds 9 averages)


@pytest.fixture(scope="module")
def particle_result(tmp_path_factory):
    d = tmp_path_factory.mktemp("particles")
    cfg = {"beam": {"max_frequency": 2600.0},
           "cells": {"layout": "list", "positions": [0.845, 0.835, 0.825]},
           "particles": {"per_cell": 6},
           "run": {"duration": 0.1, "settle_time": 0.005},
           "drive": {"type": "random", "rms": 10.0}}
    res = warpdamp.run(cfg, str(d / "result.h5"), progress=False)
    assert res.summary["n_particles"] == 18 and not res.summary["bare_beam_exact"]
    return Path(res.path)


def test_frf_cli_writes_png_table_and_uff_that_pyuff_reads_back(particle_result, tmp_path, capsys):
    import pyuff
    from scipy.signal import csd, welch

    uff = tmp_path / "out.uff"
    assert main(["frf", str(particle_result), "--uff", str(uff), "--block", str(BLOCK_S)]) == 0
    stem = particle_result.with_name(particle_result.stem)
    png, md = Path(f"{stem}_frf.png"), Path(f"{stem}_modes.md")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = md.read_text()
    assert "# Modes of result.h5" in text and "**case 0**" in text and "| " in text
    assert f"{BLOCK_S:g} s blocks" in text
    assert uff.is_file()

    # independent H1 from /acquisition with scipy directly, in SI (m/s^2)/N
    with h5py.File(particle_result, "r") as fh:
        fs = float(fh["acquisition"].attrs["sample_rate"])
        force = fh["acquisition/force"][0]
        acc = fh["acquisition/acceleration"][0]
    nper = int(round(BLOCK_S * fs))
    kw = dict(fs=fs, window="hann", nperseg=nper, noverlap=nper // 2, detrend=False)
    f_ref, gff = welch(force, **kw)
    _, gfx = csd(force[None, :], acc, axis=-1, **kw)
    H_ref = gfx / gff  # (5, n_freq)

    sets = pyuff.UFF(str(uff)).read_sets()
    sets = sets if isinstance(sets, list) else [sets]
    frf_sets = [s for s in sets if s["type"] == 58 and int(s["func_type"]) == 4]
    assert len(frf_sets) == acc.shape[0]
    for r, s in enumerate(sorted(frf_sets, key=lambda s: int(s["rsp_node"]))):
        assert np.allclose(s["x"], f_ref)
        H = np.asarray(s["data"])
        good = np.abs(H_ref[r]) > 0
        assert np.allclose(H[good], H_ref[r][good], rtol=1e-8, atol=1e-10 * np.max(np.abs(H_ref[r])))
    # and the _frf.h5 (g/N) agrees with both
    with h5py.File(f"{stem}_frf.h5", "r") as fh:
        assert np.allclose(fh["frf/H"][0] * G0, H_ref, rtol=1e-10, atol=1e-12 * np.max(np.abs(H_ref)))


# --- bad input ----------------------------------------------------------------------------------------

def _one_line_error(capsys):
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if not line.startswith("warning:")]
    assert len(lines) == 1, err
    assert lines[0].startswith("warpdamp frf: error:")
    return lines[0]


def test_frf_cli_rejects_a_non_hdf5_file(tmp_path, capsys):
    bad = tmp_path / "notes.h5"
    bad.write_text("this is not HDF5\n")
    assert main(["frf", str(bad)]) == 2
    assert "not an HDF5 file" in _one_line_error(capsys)


def test_frf_cli_rejects_a_result_without_acquisition(tmp_path, capsys):
    path = tmp_path / "short.h5"
    with h5py.File(path, "w") as fh:
        fh.create_group("record").create_dataset("time", data=np.zeros(2))
    assert main(["frf", str(path)]) == 2
    assert "no /acquisition" in _one_line_error(capsys)


def test_frf_cli_rejects_a_missing_file(tmp_path, capsys):
    assert main(["frf", str(tmp_path / "absent.h5")]) == 2
    assert "absent.h5" in _one_line_error(capsys)

