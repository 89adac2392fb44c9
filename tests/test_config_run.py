"""Config validation (bad values name their key), the run API's HDF5 result, the CLI, and the example."""

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

import warpdamp
from warpdamp.cli import main
from warpdamp.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("section,key,value,words", [
    ("particles", "radius", -1e-3, "> 0"),
    ("particles", "radius", 0.004, "does not fit"),
    ("particles", "per_cell", 40, "do not fit"),
    ("particles", "colour", "red", "unknown key"),
    ("cells", "height", 0.0, "> 0"),
    ("contact", "restitution_pp", 1.5, "(0, 1]"),
    ("run", "record_rate", 33333.0, "whole number"),
    ("sensors", "positions", [0.9], "outside the beam"),
    ("drive", "type", "hammer", "one of"),
    ("run", "contact_precision", "float32", "subcycled coupling"),
    ("run", "contact_precision", "float16", "one of"),
    ("run", "contact_layout", "pairs", "one of"),
    ("cells", "columns", 100, "wider than the beam's 80 mm"),  # once ran, cells off the beam
    ("cells", "rows", 500, "past the clamped root"),  # once a traceback
    ("cells", "tip_y", 2.0, "past the beam's tip"),
])
def test_bad_values_name_the_key(section, key, value, words):
    with pytest.raises(ConfigError) as info:
        cfg = warpdamp.load_config({section: {key: value}, "run": {"duration": 1e-4, "settle_time": 0.0}}
                                   if section != "run" else {section: {key: value}})
        from warpdamp.api import build

        build(cfg)
    assert info.value.key == f"{section}.{key}"
    assert words in str(info.value)


def test_unknown_section_and_cli_message(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[partcles]\nper_cell = 3\n")
    assert main(["run", str(bad), "-o", str(tmp_path / "x.h5"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "partcles" in err and "Traceback" not in err


def test_rig_run_records_cell_force(device, tmp_path):
    """A rig cell shaken at Gamma = 3 carries the particles: the mean force they exert on the cell over
    whole periods balances their weight (momentum balance over a steady cycle; the window's 8 periods keep
    the change of the particles' momentum between its ends, up to ~m A omega, under ~6 % of the weight's
    impulse, and an even count spans whole cycles of a period-doubled bed). The force is sampled at 100 kHz:
    impacts last tens of microseconds, and the mean of 20 kHz samples of them scattered by +-16 % over seeds
    1-4, against +-2.6 % at 100 kHz."""
    cfg = warpdamp.load_config({
        "rig": {"enabled": True, "frequency": 100.0, "acceleration": 3.0, "cells": 2},
        "particles": {"per_cell": 6},
        "run": {"duration": 0.1, "settle_time": 0.004, "device": device, "record_rate": 100000.0},
    })
    res = warpdamp.run(cfg, str(tmp_path / "rig.h5"), progress=False)
    with h5py.File(res.path) as f:
        fz = f["cells/force_z"][0]
        t = f["record/time"][:]
        assert f["cells/force_z"].attrs["units"] == "N"
    weight = 2 * 6 * res.summary["cases"][0]["particle_mass"] * 9.80665
    last = t > t[-1] - 0.08  # 8 periods
    assert np.mean(fz[last]) == pytest.approx(-weight, rel=0.06)
    assert np.max(np.abs(fz)) > 2 * weight  # impacts


def test_example_runs_and_writes_provenance(device, tmp_path):
    out = tmp_path / "ex.h5"
    cfg = warpdamp.load_config(ROOT / "examples" / "paper_6balls.toml",
                               overrides={"run": {"duration": 0.002, "settle_time": 0.001, "device": device},
                                          "output": {"snapshots": [0.001]}})
    res = warpdamp.run(cfg, str(out), progress=False)
    with h5py.File(out) as f:
        assert f.attrs["status"] == "complete"
        assert f.attrs["warpdamp_version"] == warpdamp.__version__
        again = warpdamp.load_config(dict(__import__("tomllib").loads(f.attrs["config_toml"])))
        assert again.data == cfg.data
        assert f["record/sensor_velocity"].shape[:2] == (1, 5)
        assert f["record/sensor_velocity"].attrs["units"] == "m/s"
        assert f["snapshots/0/positions"].shape == (480, 3)
    assert res.summary["n_particles"] == 480
    assert 0.15 < res.summary["fill_fraction"][0] < 0.3  # paper: 20 % for 6 balls


def test_cli_entry_point_help():
    r = subprocess.run([sys.executable, "-m", "warpdamp.cli", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "run" in r.stdout


@pytest.mark.parametrize("sweep, key, words", [
    ({"run.duration": [0.01, 0.02]}, "sweep.run.duration", "one value for every case"),
    ({"run.dt": [1e-6, 2e-6]}, "sweep.run.dt", "one value for every case"),
    ({"contact.friction_rate": [1e4, 5e4]}, "sweep.contact.friction_rate", "one value for every case"),
    ({"cells.circumradius": [0.003, 0.004]}, "sweep.cells.circumradius", "one value for every case"),
    ({"particles.per_cell": [2, 1.5]}, "particles.per_cell", "case 1 of the sweep: must be a whole number"),
    ({"drive.position": [0.2, 2.0]}, "drive.position", "case 1 of the sweep: 2.0 m lies outside the beam"),
    ({"particles.nope": [1, 2]}, "sweep.particles.nope", "[particles] has no key 'nope'"),
])
def test_a_sweep_that_would_not_run_as_written_is_refused(sweep, key, words):
    """A swept key that the batch shares would run every case with the base value, and a swept value that
    passes its own check may not make a case: each is refused by key (and case), none run silently."""
    with pytest.raises(ConfigError) as info:
        warpdamp.load_config({"sweep": sweep})
    assert info.value.key == key and words in str(info.value)
    assert len(warpdamp.load_config({"sweep": {"run.seed": [1, 2]}}).data["sweep"]["run.seed"]) == 2


def test_rig_cli_characterizes_and_refuses_bad_files(device, tmp_path, capsys):
    out = tmp_path / "rig.h5"
    cfg = warpdamp.load_config({"rig": {"enabled": True, "frequency": 100.0, "acceleration": 0.3},
                                "particles": {"per_cell": 6},
                                "run": {"duration": 0.03, "settle_time": 0.004, "device": device,
                                        "record_rate": 100000.0}})
    res = warpdamp.run(cfg, str(out), progress=False)
    assert main(["rig", str(out)]) == 0
    row = capsys.readouterr().out.strip().splitlines()[-1].split()
    total = 6 * res.summary["cases"][0]["particle_mass"]
    assert float(row[1]) == pytest.approx(0.3, rel=1e-6)  # Gamma
    assert float(row[2]) == pytest.approx(total, rel=0.1)  # a bed on the floor moves as one mass
    assert main(["rig", str(tmp_path / "missing.h5")]) == 2
    assert "no such result file" in capsys.readouterr().err
    beam = tmp_path / "beam.h5"  # a beam case: refused in one line, with no half-printed table above it
    warpdamp.run({"cells": {"layout": "list", "positions": [0.84]}, "particles": {"per_cell": 1},
                  "run": {"duration": 0.002, "settle_time": 0.001, "device": device}}, str(beam), progress=False)
    capsys.readouterr()
    assert main(["rig", str(beam)]) == 2
    got = capsys.readouterr()
    assert got.out == "" and got.err.count("is not a rig case") == 1 and "beam.h5" in got.err


def test_warns_when_the_bed_still_compacts(device, tmp_path, capsys):
    """A fill whose deposition left balls perched (seed 4) still has a ball falling at the end of a 4 ms
    settle: the run warns, naming the speed and run.settle_time; after 50 ms of settling the fastest ball
    moves far slower than the limit and no warning is written (measured: 34 mm/s, then 0.1 mm/s vertically;
    the record then sinks 0.59 mm, then 4 um)."""
    from warpdamp.api import SETTLED_VERTICAL_SPEED

    base = {"rig": {"enabled": True, "frequency": 100.0, "acceleration": 0.3},
            "particles": {"per_cell": 6},
            "run": {"duration": 0.04, "dt": 2e-6, "record_rate": 20000.0, "seed": 4, "device": device}}
    out = {}
    for settle in (0.004, 0.05):
        cfg = dict(base, run=dict(base["run"], settle_time=settle))
        res = warpdamp.run(warpdamp.load_config(cfg), str(tmp_path / f"s{settle}.h5"), progress=False)
        with h5py.File(tmp_path / f"s{settle}.h5") as f:
            a = f["particles"].attrs
            assert a["units_settle_max_vertical_speed"] == "m/s"
            assert a["settle_max_vertical_speed"][0] == res.summary["settle_max_vertical_speed_m_s"][0]
            out[settle] = (res.summary["settle_max_vertical_speed_m_s"][0], res.summary["max_sinking_m"][0],
                           f.attrs.get("warning_case_0", ""), capsys.readouterr().err)
    r = 1.25e-3
    v, sink, warning, err = out[0.004]
    assert v > SETTLED_VERTICAL_SPEED and sink > 0.1 * r
    assert "mm/s" in warning and "lengthen run.settle_time" in warning and warning in err
    v, sink, warning, err = out[0.05]
    assert v < SETTLED_VERTICAL_SPEED and sink < 0.1 * r
    assert warning == "" and "warning" not in err


def test_a_driven_bed_that_rearranges_from_a_settled_start_does_not_warn(device, tmp_path):
    """Under the paper's random drive (10 N RMS) a settled bed of 18 balls fluidizes and rearranges: its balls
    move at an RMS speed far over the settled limit through the record, and where they end up (one a millimetre
    lower, in some builds, which the earlier sinking criterion took for an unsettled start; or all higher) is
    chaotic. The same bed undriven stays at rest and sinks by less than a tenth of a radius, and at the end of
    the 0.15 s settle no ball moved near the limit: neither run warns (measured: 0.092 against 0.00037 m/s RMS
    ball speed, 0.07 mm sunk undriven, 0.57 mm/s at the settle's end; about 22 s on a 2-core CPU)."""
    from warpdamp.api import SETTLED_VERTICAL_SPEED

    out = {}
    for drive in ("random", "none"):
        cfg = {"cells": {"layout": "list", "positions": [0.80, 0.82, 0.84, 0.846]},
               "particles": {"per_cell": 18}, "drive": {"type": drive, "rms": 10.0},
               "run": {"duration": 0.1, "settle_time": 0.15, "seed": 1, "coupling": "subcycle",
                       "record_rate": 20000.0, "device": device}}
        res = warpdamp.run(warpdamp.load_config(cfg), str(tmp_path / f"{drive}.h5"), progress=False)
        with h5py.File(res.path) as f:
            # RMS ball speed over the record, from the particles' kinetic energy
            speed = np.sqrt(2.0 * np.mean(f["energy/particle_kinetic"][0]) / np.sum(f["particles/mass"][:]))
            out[drive] = (res.summary["max_sinking_m"][0], res.summary["settle_max_vertical_speed_m_s"][0],
                          [k for k in f.attrs if k.startswith("warning")], speed)
        # run.contact_layout "auto": the owner layout on the CPU and on CUDA
        assert "owner layout" in res.summary["coupling"]
    r = 1.25e-3
    assert out["random"][3] > 3 * SETTLED_VERTICAL_SPEED > 30 * out["none"][3]
    assert abs(out["none"][0]) < 0.1 * r
    assert out["random"][1] < SETTLED_VERTICAL_SPEED
    assert out["random"][2] == [] and out["none"][2] == []


def test_contact_list_failure_stops_the_record_and_keeps_the_valid_part(device, tmp_path, monkeypatch):
    """A subcycled run whose contact lists fail in a record block stops there: the file keeps the samples
    of the blocks before it, is marked interrupted and says where the lists failed."""
    import h5py

    from warpdamp.solver import SolverSubcycle

    solvers, calls = [], []  # the solvers are held, so that a collected one's id cannot come back as the next's

    def failing_check(self, flags):  # the settle's solver checks once; the record's fails at its second block
        k = next((j for j, s in enumerate(solvers) if s is self), None)
        if k is None:
            solvers.append(self)
            calls.append(0)
            k = len(solvers) - 1
        calls[k] += 1
        if calls[k] == 2:
            raise RuntimeError("subcycled coupling: lists overflowed, the record after that point is not valid")

    monkeypatch.setattr(SolverSubcycle, "check_flags", failing_check)  # check() and the record's block checks
    cfg = {"cells": {"layout": "list", "positions": [0.84]}, "particles": {"per_cell": 4},
           "run": {"duration": 0.003, "settle_time": 0.001, "coupling": "subcycle", "record_rate": 20000.0,
                   "device": device},
           "output": {"snapshots": [0.001, 0.002]}}
    out = tmp_path / "bad.h5"
    with pytest.raises(warpdamp.WarpdampError, match=r"between t = 0.001 s and 0.002 s"):
        warpdamp.run(warpdamp.load_config(cfg), str(out), progress=False)
    with h5py.File(out) as f:
        t = f["record/time"][:]
        assert t[-1] == pytest.approx(0.001) and len(t) == 21  # t = 0 and the first block's 20 samples
        assert f.attrs["status"].startswith("interrupted")
        assert "not valid" in f.attrs["warning_contact_lists"]


def test_cli_run_reports_the_energy_ledger_closure(tmp_path, capsys):
    """``warpdamp run`` prints the worst case's ledger closure, the summary's value, under the 1 % limit."""
    import json

    cfg = tmp_path / "small.toml"
    cfg.write_text('[cells]\nlayout = "list"\npositions = [0.80, 0.82]\n[particles]\nper_cell = 6\n'
                   '[run]\nduration = 0.004\nsettle_time = 0.002\ndevice = "cpu"\nrecord_rate = 20000.0\n')
    assert main(["run", str(cfg), "-o", str(tmp_path / "small.h5"), "--quiet"]) == 0
    out = capsys.readouterr().out
    summary = json.loads(out.strip().splitlines()[-1])
    worst = max(summary["energy_closure"])
    assert 0.0 < worst < warpdamp.api.ENERGY_CLOSURE_LIMIT
    assert f"energy ledger closes to {worst:.2g} of the work put in" in out


@pytest.mark.parametrize("coupling", ["stage", "subcycle"])
def test_the_record_is_the_same_however_its_blocks_fall(device, tmp_path, coupling):
    """The record loop fills two buffers in turn and writes each block while the next runs; snapshots end blocks
    early and drain the pending one. The same run with and without snapshots (other block boundaries, another
    order of buffers) records the same samples bitwise, on a uniform time grid, each sample once."""
    import h5py

    base = {"cells": {"layout": "list", "positions": [0.84]}, "particles": {"per_cell": 4},
            "run": {"duration": 0.006 if coupling == "stage" else 0.05, "settle_time": 0.001, "coupling": coupling,
                    "device": device}}
    records = []
    for snaps in ([], [0.0013, 0.0029, 0.00302] if coupling == "stage" else [0.0213, 0.04, 0.0402]):
        cfg = warpdamp.load_config(dict(base, output={"snapshots": snaps}))
        out = tmp_path / f"blocks_{len(snaps)}.h5"
        warpdamp.run(cfg, str(out), progress=False)
        with h5py.File(out) as f:
            records.append({k: f[f"record/{k}"][()] for k in ("time", "modal_q", "sensor_velocity")}
                           | {"friction": f["energy/friction"][()], "n_snaps": len(f.get("snapshots", {}))})
    plain, cut = records
    assert cut["n_snaps"] == 3 and plain["n_snaps"] == 0
    n = int(round(base["run"]["duration"] * 50000.0)) + 1
    assert plain["time"].shape == (n,)
    np.testing.assert_allclose(np.diff(plain["time"]), 2e-5, rtol=1e-9)
    for k in ("time", "modal_q", "sensor_velocity", "friction"):
        np.testing.assert_array_equal(cut[k], plain[k])


def test_an_existing_result_is_not_replaced_unless_asked(device, tmp_path, capsys):
    """A second run to the same output stops before any work, naming what the file holds, and leaves it as
    it was; ``--overwrite`` replaces it. A folder that does not exist is named before any work too."""
    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[cells]\nlayout = "list"\npositions = [0.84]\n[particles]\nper_cell = 1\n'
                   f'[run]\nduration = 0.002\nsettle_time = 0.001\ndevice = "{device}"\n')
    out = tmp_path / "r.h5"
    assert main(["run", str(cfg), "-o", str(out), "--quiet"]) == 0
    with h5py.File(out) as f:
        created = f.attrs["created"]
    capsys.readouterr()
    assert main(["run", str(cfg), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "r.h5 exists (a warpdamp result, complete, 0.002 s recorded, created" in err and "--overwrite" in err
    with h5py.File(out) as f:
        assert f.attrs["created"] == created
    assert main(["run", str(cfg), "-o", str(out), "--quiet", "--overwrite"]) == 0
    with h5py.File(out) as f:
        assert f.attrs["created"] != created and f.attrs["status"] == "complete"
    assert main(["run", str(cfg), "-o", str(tmp_path / "no" / "r.h5"), "--quiet"]) == 2
    assert "its folder" in capsys.readouterr().err and not (tmp_path / "no").exists()


def test_a_time_step_too_coarse_for_the_impacts_is_warned_before_any_work(device, tmp_path, capsys):
    """The paper's acrylic balls hit a wall for ~20 us at 1 m/s (Hertz): dt = 1 us (20 steps) runs quietly,
    dt = 5 us (4 steps) is warned of at once, and the warning is kept in the file."""
    from warpdamp.builder import ContactParameters

    tc = ContactParameters().shortest_impact(0.00125, 1180.0 * 4.0 / 3.0 * np.pi * 0.00125**3)
    assert 1.5e-5 < tc < 2.5e-5
    for dt, warned in ((1e-6, False), (5e-6, True)):
        out = tmp_path / f"dt{dt:g}.h5"
        warpdamp.run({"cells": {"layout": "list", "positions": [0.84]}, "particles": {"per_cell": 1},
                      "run": {"duration": 0.001, "settle_time": 0.0, "dt": dt, "record_rate": 20000.0,
                              "device": device}, "output": {"acquisition_rate": 2000.0}}, str(out), progress=False)
        err = capsys.readouterr().err
        assert ("fewer than 5" in err) == warned
        with h5py.File(out) as f:
            assert ("warning_time_step" in f.attrs) == warned


def test_a_beam_mesh_too_coarse_for_its_modes_is_warned_and_kept_in_the_file(tmp_path, capsys):
    """16 elements for the modes below 6 kHz (12 of them on that mesh, 1.4 elements per half-wave of the
    highest, 10-20 % off) are warned of before the run and in the file; the default 160 elements (13 modes)
    run quietly (a bare beam, exact path)."""
    for n_elements, warned in ((160, False), (16, True)):
        out = tmp_path / f"ne{n_elements}.h5"
        warpdamp.run({"beam": {"n_elements": n_elements}, "particles": {"per_cell": 0},
                      "run": {"duration": 0.01, "record_rate": 10000.0}, "output": {"acquisition_rate": 2000.0}},
                     str(out), progress=False)
        err = capsys.readouterr().err
        assert ("beam.n_elements = 16 gives the highest of the 12 modes 1.4 elements per half-wave" in err) == warned
        with h5py.File(out) as f:
            assert ("warning_beam_mesh" in f.attrs) == warned and f["modal/omega"].shape == (12 if warned else 13,)


def test_the_subcycled_contact_lists_skin_and_rebuild_interval_are_config_keys(device, tmp_path):
    """run.contact_skin and run.list_steps reach the subcycled solver (the speed guard's two knobs: a run that
    stops at skin / (4 list_steps dt) is told to change them), defaults when 0, and a fractional step count is
    refused by name."""
    import json

    base = {"cells": {"layout": "list", "positions": [0.84]}, "particles": {"per_cell": 2},
            "run": {"duration": 0.0005, "settle_time": 0.0, "record_rate": 20000.0, "device": device,
                    "coupling": "subcycle"}, "output": {"acquisition_rate": 2000.0}}
    for extra, text in (({}, "skin 0.000125 m, lists every 5 steps"),
                        ({"contact_skin": 3e-4, "list_steps": 2}, "skin 0.0003 m, lists every 2 steps")):
        cfg = {**base, "run": {**base["run"], **extra}}
        out = tmp_path / f"s{len(extra)}.h5"
        warpdamp.run(cfg, str(out), progress=False)
        with h5py.File(out) as f:
            assert text in json.loads(f.attrs["summary_json"])["coupling"]
    with pytest.raises(ConfigError, match="run.list_steps.*whole number"):
        warpdamp.run({**base, "run": {**base["run"], "list_steps": 2.5}}, str(tmp_path / "bad.h5"), progress=False)
    assert not (tmp_path / "bad.h5").exists()  # refused before any file is made


def test_the_api_names_a_config_or_output_of_the_wrong_type():
    with pytest.raises(ConfigError, match="must be a Config, a TOML file's path, a dict or None, got int"):
        warpdamp.run(42, "x.h5", progress=False)
    with pytest.raises(warpdamp.WarpdampError, match="the output must be a file path, got NoneType"):
        warpdamp.run(None, None, progress=False)


def test_a_listed_cell_off_the_beams_width_is_refused():
    from warpdamp.api import build

    with pytest.raises(ConfigError, match="cell 1 at x = 0.05 m reaches past the beam's edge") as info:
        build(warpdamp.load_config({"cells": {"layout": "list", "positions": [[0.0, 0.84], [0.05, 0.84]]},
                                    "run": {"duration": 1e-4, "settle_time": 0.0}}))
    assert info.value.key == "cells.positions"


def test_a_result_given_as_the_config_is_named(tmp_path):
    h5 = tmp_path / "result.h5"
    with h5py.File(h5, "w") as f:
        f.attrs["status"] = "complete"
    with pytest.raises(ConfigError, match="is an HDF5 file .a result"):
        warpdamp.load_config(h5)
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(ConfigError, match="not a text file"):
        warpdamp.load_config(tmp_path / "bin.toml")
