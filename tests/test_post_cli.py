"""``warpdamp frf`` and ``warpdamp compare`` on a result file in the solver's layout (made here by the exact
linear path: a bare beam and a more damped 'treated' beam)."""

import h5py
import numpy as np
import pytest

from warpdamp.cli import main
from warpdamp.drive import interval_mean, random_force
from warpdamp.linear import modal_response
from warpdamp.modal import EulerBernoulliCantilever
from warpdamp.post.acquisition import acquire, boxcar_acceleration
from warpdamp.post.uff import import_frf, read_uff58, write_frf_csv

F_TEST = np.array([45.6, 241.7, 575.0, 835.5])
ZETA_BARE = np.array([0.014, 0.016, 0.011, 0.017])
ZETA_TREATED = np.array([0.043, 0.030, 0.015, 0.014])  # paper Table 4, 93 % fill
Y_SENSORS = 0.85 - 0.1 * np.arange(5)
BANDS = "35:55,200:290,530:620,760:920"


def _acquisition(zeta, seed, duration=16.0, settle=0.5, fs_gen=10000.0):
    beam = EulerBernoulliCantilever(EI=1.0e3, rhoA=2.0, length=0.85, n_modes=4)
    model = beam.with_modal_parameters(omega=2 * np.pi * F_TEST, zeta=zeta)
    force = random_force(duration + settle + 0.1, fs_gen, band=(5.0, 2200.0), seed=seed)
    r = modal_response(model, 0.275, force, fs_gen, Y_SENSORS)
    acc = boxcar_acceleration(r.velocity, fs_gen)
    fm = interval_mean(force)
    t = (np.arange(fm.shape[-1]) + 0.5) / fs_gen
    a = acquire(t, np.vstack([fm[None], acc]), fs_gen, 5000.0, settle_time=settle)
    n = int(duration * 5000)
    return a.t[:n], a.data[0, :n], a.data[1:, :n]


def _write_acquisition(fh, cases):
    """``/acquisition`` of the ``(t, force, acceleration)`` records ``cases`` (one a case) into the open file."""
    g = fh.create_group("acquisition")
    g.create_dataset("time", data=cases[0][0]).attrs["units"] = "s"
    g.create_dataset("force", data=np.stack([c[1] for c in cases])).attrs["units"] = "N"
    g.create_dataset("acceleration", data=np.stack([c[2] for c in cases])).attrs["units"] = "m/s^2"
    g.attrs["sample_rate"] = 5000.0


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    path = tmp_path_factory.mktemp("run") / "result.h5"
    cases = [_acquisition(ZETA_BARE, 1), _acquisition(ZETA_TREATED, 2)]
    with h5py.File(path, "w") as fh:
        _write_acquisition(fh, cases)
        s = fh.create_group("sensors")
        s.create_dataset("positions", data=Y_SENSORS).attrs["units"] = "m"
        s.create_dataset("names", data=np.asarray([f"{i}Z" for i in range(1, 6)], dtype="S"))
    return path


def _table_rows(md_text, case):
    block = md_text.split(f"**case {case}**")[1].split("**case")[0]
    rows = [line for line in block.splitlines() if line.startswith("| ") and line[2].isdigit()]
    return [[c.strip() for c in r.strip("|").split("|")] for r in rows]


def test_frf_command_writes_table_plot_h5_and_uff(result, tmp_path, capsys):
    uff = tmp_path / "frf.uff"
    assert main(["frf", str(result), "--uff", str(uff), "--bands", BANDS]) == 0
    out = capsys.readouterr().out
    stem = result.with_name("result")
    for suffix in ("_frf.h5", "_modes.md", "_frf.png"):
        assert (stem.parent / f"result{suffix}").is_file(), suffix
        assert f"result{suffix}" in out
    png = (stem.parent / "result_frf.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10000
    md = (stem.parent / "result_modes.md").read_text()
    for case, zeta in ((0, ZETA_BARE), (1, ZETA_TREATED)):
        rows = _table_rows(md, case)
        assert len(rows) == 4
        for i in (1, 2):  # well-resolved modes: half-power and fit near the truth
            # peak line: a broad mode's flat top moves with the ~0.5 % random error of 7 averages
            assert float(rows[i][1]) == pytest.approx(F_TEST[i], rel=0.003)
            assert float(rows[i][5]) == pytest.approx(F_TEST[i], abs=0.2)  # fit
            assert float(rows[i][3]) == pytest.approx(zeta[i], rel=0.05)
            assert float(rows[i][6]) == pytest.approx(zeta[i], rel=0.03)
    # UFF: two load cases of 5 FRFs + 5 coherences
    recs = read_uff58(uff)
    assert len(recs) == 20 and sorted({r.header["load_case_id"] for r in recs}) == [0, 1]
    with h5py.File(stem.parent / "result_frf.h5", "r") as fh:
        H = fh["frf/H"][()]
        assert H.shape == (2, 5, 10001)  # 0-2500 Hz in 0.25 Hz lines
        assert fh["frf"].attrs["units"] == "g/N"
    back = import_frf(uff, load_case=1)
    np.testing.assert_allclose(back.H, H[1], rtol=1e-10)


def test_compare_overlays_and_tabulates(result, tmp_path, capsys):
    # "test data": the treated case exported as CSV; "simulation": the bare case from the result
    assert main(["frf", str(result), "--out", str(tmp_path / "r"), "--bands", BANDS]) == 0
    from warpdamp.post.cli import read_frf_h5

    treated = read_frf_h5(tmp_path / "r_frf.h5", case=1)
    csv = write_frf_csv(tmp_path / "test.csv", treated)
    capsys.readouterr()
    prefix = tmp_path / "cmp"
    assert main(["compare", str(result), str(csv), "--case", "0", "--bands", BANDS, "--out", str(prefix)]) == 0
    out = capsys.readouterr().out
    assert "f test [Hz]" in out and "zeta comp" in out
    assert (tmp_path / "cmp.png").is_file() and (tmp_path / "cmp.md").is_file()
    lines = (tmp_path / "cmp.csv").read_text().splitlines()
    head = lines[0].split(",")
    rows = [dict(zip(head, line.split(","))) for line in lines[1:]]
    assert len(rows) == 4
    for i in (1, 2):
        r = rows[i]
        assert float(r["zeta_test"]) == pytest.approx(ZETA_TREATED[i], rel=0.05)
        assert float(r["zeta_comp"]) == pytest.approx(ZETA_BARE[i], rel=0.05)
        assert float(r["dzeta_rel"]) == pytest.approx(float(r["zeta_comp"]) / float(r["zeta_test"]) - 1, rel=1e-9)
        # the peak ratio of two SDOF-like modes at the same frequency goes as 1/zeta
        assert float(r["peak_comp"]) / float(r["peak_test"]) == pytest.approx(ZETA_TREATED[i] / ZETA_BARE[i], rel=0.1)
    # comparing a simulation with itself (through UFF) gives zero differences
    uff = tmp_path / "self.uff"
    assert main(["frf", str(result), "--case", "0", "--uff", str(uff), "--out", str(tmp_path / "s"),
                 "--bands", BANDS]) == 0
    assert main(["compare", str(tmp_path / "s_frf.h5"), str(uff), "--bands", BANDS, "--out", str(tmp_path / "c2")]) == 0
    lines = (tmp_path / "c2.csv").read_text().splitlines()
    head = lines[0].split(",")
    for line in lines[1:]:
        r = dict(zip(head, line.split(",")))
        assert abs(float(r["df"])) < 1e-9 and abs(float(r["dzeta_rel"])) < 1e-8
    # a test FRF with no resonance below --fmax: said, not an empty table
    far = tmp_path / "far.csv"
    f = np.arange(10000.0, 10100.0, 0.25)
    np.savetxt(far, np.c_[f, np.ones_like(f), np.zeros_like(f)], delimiter=",", header="f,1Z re,1Z im",
               comments="")
    capsys.readouterr()
    assert main(["compare", str(result), str(far), "--out", str(tmp_path / "c3")]) == 2
    assert "no resonance of the test FRF (it covers 10000 to 10099.8 Hz)" in capsys.readouterr().err
    assert not (tmp_path / "c3.md").exists()


def test_bad_input_gives_one_line(tmp_path, capsys):
    assert main(["frf", str(tmp_path / "missing.h5")]) == 2
    empty = tmp_path / "empty.h5"
    with h5py.File(empty, "w") as fh:
        fh.create_group("record")
    assert main(["frf", str(empty)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "no /acquisition group" in err[1]
    assert main(["frf", str(empty), "--bands", "50-40"]) == 2
    capsys.readouterr()


@pytest.mark.parametrize("option, match", [(["--block", "0"], "'--block': must be > 0 s"),
                                           (["--overlap", "1.5"], "'--overlap': must be a fraction in [0, 1)"),
                                           (["--averages", "0"], "'--averages': must be at least 1")])
def test_bad_welch_options_are_named(result, capsys, option, match):
    assert main(["frf", str(result), *option]) == 2
    assert match in capsys.readouterr().err


def test_a_record_too_short_for_an_acquisition_is_said_by_run_and_frf(device, tmp_path, capsys):
    """A 2 ms record leaves no acquisition sample between the filter's ends: the run warns when it ends, and
    ``frf`` says why it has nothing to read (not a block-length complaint about a 0 s record)."""
    import warpdamp

    cfg = {"cells": {"layout": "list", "positions": [0.84]}, "particles": {"per_cell": 1},
           "run": {"duration": 0.002, "settle_time": 0.001, "device": device}}
    out = tmp_path / "short.h5"
    warpdamp.run(cfg, str(out), progress=False)
    assert "too short for an acquisition" in capsys.readouterr().err
    assert main(["frf", str(out)]) == 2
    err = capsys.readouterr().err
    assert "its acquisition holds no samples: the record (0.002 s)" in err and "run.duration" in err
    with h5py.File(out) as f:
        assert f.attrs["status"] == "complete" and "too short" in f.attrs["acquisition_note"]


def test_tables_text_forms():
    from warpdamp.post.modal_params import ModeEstimate
    from warpdamp.post.tables import compare_modes, comparison_csv, comparison_markdown, mode_table_csv, mode_table_markdown

    test = [ModeEstimate(1, 45.0, 10.8, 0.031, 5.6, 45.1, 0.030), ModeEstimate(2, 240.0, 26.86, 0.020, 19.0)]
    comp = [ModeEstimate(1, 45.0, 9.0, 0.030, 5.4, coarse=False), ModeEstimate(2, 241.5, 20.0, 0.021, 20.0)]
    md = mode_table_markdown(test, title="test")
    assert "| 1 | 45.00 | 10.8 | 0.0310 | 5.6 | 45.10 | 0.0300 |" in md
    assert "| 2 | 240.00 | 26.86 | 0.0200 | 19.0 | - | - |" in md  # no fit: a dash, not 'nan'
    assert "differ" not in md  # 0.031 against 0.030
    flagged = mode_table_markdown([ModeEstimate(1, 43.5, 0.88, 0.0366, 12.7, 39.98, 0.1889)])
    assert "half-power and fit differ 5.2x" in flagged  # the heaviest Table 5 bed's mode 1, 3 averages
    assert "differ" not in mode_table_markdown([ModeEstimate(1, 41.25, 1.15, 0.0795, 26.2, 40.08, 0.1202)])
    assert mode_table_csv(test).splitlines()[0].startswith("mode,f_peak,peak,zeta_half_power")
    cmp = compare_modes(test, comp)
    assert cmp[1].df == pytest.approx(1.5) and cmp[1].dzeta_rel == pytest.approx(0.05)
    assert cmp[0].dpeak_rel == pytest.approx(9.0 / 10.8 - 1)
    assert "| 2 | 240.00 | 241.50 | +1.50 | 0.0200 | 0.0210 | +5.0 |" in comparison_markdown(cmp)
    assert comparison_csv(cmp).splitlines()[0].endswith("df,dzeta_rel,dpeak_rel")
    with pytest.raises(ValueError):
        compare_modes(test, comp[:1])


def test_frf_bands_follow_the_results_beam_modes(tmp_path):
    """A mode damped to a shoulder (mode 1 at zeta 0.15, as the heaviest Table 5 bed makes it) has no peak of
    10 dB prominence, so bands from the peaks would drop it and number mode 2 as mode 1. With the result's
    ``modal/omega`` the table keeps four modes in the beam's order, each peak line within 0.5 % of its mode;
    without a beam (a rig result) the bands still come from the peaks."""
    from warpdamp.post.modal_params import auto_bands

    zeta = np.array([0.15, 0.016, 0.011, 0.017])
    t, force, acc = _acquisition(zeta, 3)
    path = tmp_path / "heavy.h5"
    with h5py.File(path, "w") as fh:
        g = fh.create_group("acquisition")
        g.create_dataset("time", data=t).attrs["units"] = "s"
        g.create_dataset("force", data=force[None]).attrs["units"] = "N"
        g.create_dataset("acceleration", data=acc[None]).attrs["units"] = "m/s^2"
        g.attrs["sample_rate"] = 5000.0
        fh.create_dataset("modal/omega", data=2 * np.pi * F_TEST).attrs["units"] = "rad/s"
    assert main(["frf", str(path), "--out", str(tmp_path / "m")]) == 0
    md = (tmp_path / "m_modes.md").read_text()
    rows = _table_rows(md, 0)
    assert [int(r[0]) for r in rows] == [1, 2, 3, 4]
    for i in (1, 2, 3):
        assert float(rows[i][1]) == pytest.approx(F_TEST[i], rel=0.005)
    assert 0.8 * F_TEST[0] < float(rows[0][1]) < 1.3 * F_TEST[0]
    # the same FRF read by its peaks loses mode 1 (what the beam's bands guard against)
    with h5py.File(tmp_path / "m_frf.h5", "r") as fh:
        f, H = fh["frf/f"][()], fh["frf/H"][0, 0]
    peaks = auto_bands(f, H, (5.0, 1000.0))
    assert len(peaks) == 3 and peaks[0][0] > F_TEST[0]
    with h5py.File(path, "a") as fh:
        del fh["modal"]
    assert main(["frf", str(path), "--out", str(tmp_path / "r")]) == 0
    assert len(_table_rows((tmp_path / "r_modes.md").read_text(), 0)) == 3


def test_modal_bands_split_midway_and_reach_down_for_added_mass():
    from warpdamp.post.modal_params import modal_bands

    bands = modal_bands([241.7, 45.6, 575.0, 835.5, 1500.0], (5.0, 1000.0))
    assert bands == [(22.8, pytest.approx(143.65)), (pytest.approx(143.65), pytest.approx(408.35)),
                     (pytest.approx(408.35), pytest.approx(705.25)), (pytest.approx(705.25), 1000.0)]
    assert modal_bands([45.6, 241.7], (100.0, 1000.0)) == [(pytest.approx(143.65), pytest.approx(241.7 * 1.3))]


def _seed_result(path, sweep, n_cases=3):
    """A result of ``n_cases`` 5 s records of the treated beam (seeds 1..), with a stored config of ``sweep``."""
    import warpdamp

    cases = [_acquisition(ZETA_TREATED, seed, duration=5.0) for seed in range(1, n_cases + 1)]
    with h5py.File(path, "w") as fh:
        _write_acquisition(fh, cases)
        fh.attrs["config_toml"] = warpdamp.load_config({"sweep": sweep}).to_toml()
    return path


def test_frf_ensemble_pools_the_seeds_of_one_system(result, tmp_path, capsys):
    """``warpdamp frf --ensemble`` on a sweep over run.seed alone: one FRF of the cases' blocks pooled (3 records
    of 5 s: 3 averages of 4 s), written as case 0 with its label, whose modes 2 and 3 lie at the beam's
    frequencies. A sweep over another key as well groups the cases that differ only in their seed, one FRF a
    group (a group of one case is that case's own H1); a file without its run config is refused in one line."""
    from warpdamp.post.frf import h1

    seeds = _seed_result(tmp_path / "seeds.h5", {"run.seed": [1, 2, 3]})
    assert main(["frf", str(seeds), "--ensemble", "--bands", BANDS]) == 0
    capsys.readouterr()
    md = (tmp_path / "seeds_modes.md").read_text()
    assert "**ensemble of 3 cases (run.seed = 1, 2, 3), 3 averages**" in md
    rows = [line for line in md.split("**ensemble")[1].splitlines() if line.startswith("| ") and line[2].isdigit()]
    for i in (1, 2):
        assert float(rows[i].strip("|").split("|")[1]) == pytest.approx(F_TEST[i], rel=0.003)
    with h5py.File(tmp_path / "seeds_frf.h5", "r") as fh:
        assert fh["frf/H"].shape == (1, 5, 10001) and list(fh["frf/averages"][()]) == [3]
        assert fh["frf/ensembles"][()].astype(str).tolist() == ["ensemble of 3 cases (run.seed = 1, 2, 3), 3 averages"]
    mixed = _seed_result(tmp_path / "mixed.h5", {"particles.per_cell": [1, 1, 2], "run.seed": [1, 2, 3]})
    assert main(["frf", str(mixed), "--ensemble", "--bands", BANDS]) == 0
    capsys.readouterr()
    with h5py.File(tmp_path / "mixed_frf.h5", "r") as fh:
        H, averages = fh["frf/H"][()], list(fh["frf/averages"][()])
        assert fh["frf/ensembles"][()].astype(str).tolist() == [
            "ensemble of 2 cases: particles.per_cell = 1 (run.seed = 1, 2), 2 averages",
            "ensemble of 1 case: particles.per_cell = 2 (run.seed = 3), 1 average"]
    assert H.shape == (2, 5, 10001) and averages == [2, 1]
    with h5py.File(mixed, "r") as fh:
        third = h1(fh["acquisition/force"][2], fh["acquisition/acceleration"][2], 5000.0)
    np.testing.assert_allclose(H[1], third.H, rtol=1e-12)
    assert main(["frf", str(result), "--ensemble"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no run config stored" in err[0]
    assert main(["frf", str(seeds), "--ensemble", "--averages", "2"]) == 2
    assert "leave --averages out" in capsys.readouterr().err
