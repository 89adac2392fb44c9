"""A sweep's cases run apart (``run.cases``, one process each) and joined by ``warpdamp merge`` give the file
the whole sweep gives as one batch; parts that are not one sweep's complete cases are refused."""

import json
import shutil

import h5py
import numpy as np
import pytest

import warpdamp
from warpdamp.cli import main
from warpdamp.config import stored_config
from warpdamp.errors import ConfigError
from warpdamp.post.cli import read_acquisition
from warpdamp.post.merge import MergeError, merge_results
from stopping import run_and_terminate, stop_appends_after

# two cells, 30 ms at 20 kHz; the middle case has no particles (a bare beam among particle cases is still
# integrated by RK4 as the batch does, not by the exact linear response), the last a different count
CFG = {"cells": {"layout": "list", "positions": [0.83, 0.84]}, "particles": {"per_cell": 3},
       "sweep": {"particles.per_cell": [3, 0, 4]},
       "run": {"duration": 0.03, "settle_time": 0.002, "record_rate": 20000.0, "coupling": "subcycle"},
       "output": {"snapshots": [0.01]}}


def _config(device, **run):
    return warpdamp.load_config({**CFG, "run": {**CFG["run"], "device": device, **run}})


@pytest.fixture(scope="module")
def parts(device, tmp_path_factory):
    """(the batch of all three cases, case 1 alone, cases 2 and 0 together)."""
    d = tmp_path_factory.mktemp("merge")
    paths = d / "batch.h5", d / "part_1.h5", d / "part_20.h5"
    for path, cases in zip(paths, ([], [1], [2, 0])):
        warpdamp.run(_config(device, cases=cases), str(path), progress=False)
    return paths


def _datasets(f):
    names = []
    f.visititems(lambda name, obj: names.append(name) if hasattr(obj, "shape") else None)
    return sorted(names)


def test_merged_parts_are_the_batch(parts, device, tmp_path):
    batch, one, two = parts
    out = tmp_path / "merged.h5"
    assert main(["merge", str(one), str(two), "-o", str(out)]) == 0
    # an existing output is replaced only when asked
    assert main(["merge", str(one), str(two), "-o", str(out)]) == 2
    assert main(["merge", str(one), str(two), "-o", str(out), "--overwrite"]) == 0
    with h5py.File(batch, "r") as a, h5py.File(out, "r") as b:
        assert _datasets(a) == _datasets(b)
        static = ("cells/", "particles/", "modal/", "sensors/", "drive/", "record/time", "acquisition/time")
        for name in _datasets(a):
            x, y = a[name][()], b[name][()]
            assert x.shape == y.shape, name
            if device == "cpu" or name.startswith(static):
                # the CPU runs a case's arithmetic alike alone and in a batch; CUDA packs a batch differently
                assert np.array_equal(x, y), name
            assert dict(a[name].attrs) == dict(b[name].attrs), name
        for group in ("particles", "energy", "record", "acquisition"):
            for key, value in a[group].attrs.items():
                if device == "cpu" or (group, key) != ("energy", "closure"):
                    assert np.array_equal(np.asarray(value), np.asarray(b[group].attrs[key])), (group, key)
        assert b.attrs["config_toml"] == a.attrs["config_toml"]  # the whole sweep, run.cases = []
        for key in a.attrs:
            if key.startswith("warning_case_"):
                assert b.attrs[key] == a.attrs[key]  # renumbered to the sweep, message included
        sa, sb = json.loads(a.attrs["summary_json"]), json.loads(b.attrs["summary_json"])
        assert [c["sweep_index"] for c in sb["cases"]] == [0, 1, 2]
        assert sb["cases"] == sa["cases"] and sb["n_particles"] == sa["n_particles"] == 14
        assert sb["fill_fraction"] == sa["fill_fraction"]
        assert [p["cases"] for p in json.loads(b.attrs["merged_from"])] == [[1], [2, 0]]
        assert "method" not in b["record"].attrs  # case 1 alone was integrated as in the batch
    # the merged file is a result the post-processing reads
    _, force, acc, fs, _ = read_acquisition(out)
    assert force.shape[0] == 3 and np.all(force[1] == force[0])  # one drive realization for the whole sweep


def test_a_subset_is_named_in_its_config(parts, tmp_path):
    _, one, two = parts
    out = tmp_path / "two.h5"
    merge_results([two], out)
    with h5py.File(out, "r") as f:
        assert stored_config(f.attrs).data["run"]["cases"] == [0, 2]
        assert f["cells/case"][()].tolist() == [0, 0, 1, 1]
        assert f["particles/cell"][()].tolist() == [0, 0, 0, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3]


def _altered(part, path, edit):
    """A copy of ``part`` at ``path`` with ``edit(h5py.File)`` applied."""
    shutil.copy(part, path)
    with h5py.File(path, "a") as f:
        edit(f)
    return path


def test_parts_that_are_not_one_sweep_are_refused(parts, device, tmp_path):
    batch, one, two = parts
    with pytest.raises(MergeError, match="case 1 of the sweep is in both"):
        merge_results([batch, one], tmp_path / "a.h5")
    other = tmp_path / "other.h5"
    warpdamp.run(_config(device, cases=[1], seed=2), str(other), progress=False)
    with pytest.raises(MergeError, match="differs .* in more than run.cases"):
        merge_results([other, two], tmp_path / "c.h5")
    edits = {"only complete records": lambda f: f.attrs.__setitem__("status", "interrupted: SIGTERM"),
             "other datasets": lambda f: f.__setitem__("record/extra", np.zeros(3)),
             "only parts of one version": lambda f: f.attrs.__setitem__("warpdamp_version", "0.0.1")}
    for k, (match, edit) in enumerate(edits.items()):
        with pytest.raises(MergeError, match=match):
            merge_results([_altered(one, tmp_path / f"altered_{k}.h5", edit), two], tmp_path / f"out_{k}.h5")
        assert not (tmp_path / f"out_{k}.h5").exists() and not (tmp_path / f"out_{k}.h5.part").exists()
    with pytest.raises(MergeError, match="is one of the inputs"):
        merge_results([one, two], one)


@pytest.mark.parametrize("cases, match", [([3], r"in \[0, 2\]"), ([1, 1], "distinct"), ([0.5], "whole numbers"),
                                          ("0", "list")])
def test_bad_case_selection(cases, match):
    with pytest.raises(ConfigError, match=match):
        warpdamp.load_config({**CFG, "run": {"cases": cases}})


def test_case_selection_cli_errors(capsys):
    assert main(["run", "--cases", "0,x", "-o", "never.h5"]) == 2
    assert "--cases" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="cannot be swept"):
        warpdamp.load_config({"sweep": {"run.cases": [[0], [1]]}})


def test_workers_run_the_sweep_as_the_batch(parts, device, tmp_path, capsys):
    """``warpdamp run --workers 2`` (CPU parts in two processes, merged) writes the batch's datasets."""
    if device != "cpu":
        pytest.skip("--workers is for the CPU")
    batch = parts[0]
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(_config(device).to_toml())
    out = tmp_path / "workers.h5"
    assert main(["run", str(cfg), "--workers", "2", "-o", str(out)]) == 0
    assert "in 2 parts" in capsys.readouterr().out
    assert not (tmp_path / ".workers.h5.parts").exists()  # the parts are removed once merged
    with h5py.File(batch, "r") as a, h5py.File(out, "r") as b:
        assert _datasets(a) == _datasets(b)
        for name in _datasets(a):
            assert np.array_equal(a[name][()], b[name][()]), name
        assert [p["cases"] for p in json.loads(b.attrs["merged_from"])] == [[0, 2], [1]]
    assert main(["run", str(cfg), "--workers", "2", "--device", "cuda:0", "-o", str(out)]) == 2
    assert "--workers" in capsys.readouterr().err


def test_a_stopped_workers_run_keeps_its_parts(device, tmp_path):
    """SIGTERM to ``warpdamp run --workers 2`` stops both parts, which close their files as a stopped run
    does; the parts are kept, not merged, and the exit code is 130."""
    if device != "cpu":
        pytest.skip("--workers is for the CPU")
    cfg = tmp_path / "long.toml"
    cfg.write_text(warpdamp.load_config({**CFG, "sweep": {"particles.per_cell": [3, 4]},
                                         "run": {**CFG["run"], "duration": 5.0}}).to_toml())
    out = tmp_path / "long.h5"
    # stopped at 1.5 s of the parts' summed progress (~750 ms of record each, of 5 s), so that even a part that lags
    # far behind the other has more than the ~12 ms an acquisition needs; 0.12, 0.3 and 0.6 each left a part without
    # one under load (CI runs of 2026-12-20, -23, -24)
    rc, err = run_and_terminate(["run", cfg, "--workers", "2", "-o", out], r"t = ([0-9.]+)/", 1.5)
    assert rc == 130 and "kept in" in err
    assert not out.exists()
    parts = sorted((tmp_path / ".long.h5.parts").glob("part_*.h5"))
    assert len(parts) == 2
    # a new run to the same output does not overwrite them
    assert main(["run", str(cfg), "--workers", "2", "-o", str(out)]) == 2
    assert sorted((tmp_path / ".long.h5.parts").glob("part_*.h5")) == parts
    for part in parts:
        with h5py.File(part) as f:
            assert f.attrs["status"].startswith("interrupted: SIGTERM")
            rows = len(f["record/time"]) if "record/time" in f else 0
            assert "acquisition/time" in f, (part.name, rows, f.attrs.get("acquisition_note", ""))
            assert len(f["acquisition/time"]) > 5


def test_a_failed_part_is_reported_and_the_others_kept(device, tmp_path, capsys):
    """A part that fails at run time (a case whose balls do not fit its cells) is reported when it ends, and
    ``--workers`` ends with that part's own error and exit code 2; the other part's finished record is kept, not merged or removed."""
    if device != "cpu":
        pytest.skip("--workers is for the CPU")
    cfg = tmp_path / "bad.toml"
    # the good part runs long enough (0.3 s) to be running when the bad one fails, at its build
    cfg.write_text(warpdamp.load_config({**CFG, "sweep": {"particles.radius": [0.00125, 0.004]},
                                         "run": {**CFG["run"], "duration": 0.3}}).to_toml())
    out = tmp_path / "bad.h5"
    assert main(["run", str(cfg), "--workers", "2", "--quiet", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "the part of cases [1] failed (exit 2)" in err and "radius 0.004 m" in err and "does not fit" in err
    # reported when it ended, while the other part still ran
    assert "1 other part(s) go on, their records kept" in err
    assert "Warp CUDA" not in err
    assert not out.exists()
    kept = sorted((tmp_path / ".bad.h5.parts").glob("part_*.h5"))
    assert [p.name for p in kept] == ["part_0.h5"]
    with h5py.File(kept[0]) as f:
        assert f.attrs["status"] == "complete"
        assert stored_config(f.attrs).data["run"]["cases"] == [0]


def test_cases_are_labelled_by_their_sweep_values(parts):
    from warpdamp.post.cli import case_labels

    batch, one, two = parts
    assert case_labels(two, 2) == ["case 2: particles.per_cell = 4", "case 0: particles.per_cell = 3"]
    assert case_labels(batch, 3)[1] == "case 1: particles.per_cell = 0"
    assert case_labels(batch, 2) == ["case 0", "case 1"]  # not the file's cases: plain indices


def test_resume_goes_on_with_a_stopped_workers_runs_parts_and_merges_them(parts, device, tmp_path, capsys):
    """The parts of a stopped ``--workers`` run, one complete (case 1) and one stopped mid-record (cases 2 and 0,
    its checkpoint the record's start: the default interval is 30 s of wall): ``warpdamp resume OUTPUT`` resumes
    the stopped part, merges both into OUTPUT and removes the parts; on the CPU the result's datasets are the one
    batch's, bitwise."""
    if device != "cpu":
        pytest.skip("--workers is for the CPU")
    batch, one, _ = parts
    out = tmp_path / "study.h5"
    parts_dir = tmp_path / ".study.h5.parts"
    parts_dir.mkdir()
    shutil.copy(one, parts_dir / "part_0.h5")
    mp = pytest.MonkeyPatch()
    stop_appends_after(mp, 100)  # after the block to the snapshot at row 200
    try:
        with pytest.raises(KeyboardInterrupt):
            warpdamp.run(_config(device, cases=[2, 0]), str(parts_dir / "part_1.h5"), progress=False)
    finally:
        mp.undo()
    with h5py.File(parts_dir / "part_1.h5") as f:
        assert f.attrs["status"].startswith("interrupted") and f["checkpoint"].attrs["rows"] == 1
    assert main(["resume", str(out), "--quiet"]) == 0
    assert "wrote" in capsys.readouterr().out and not parts_dir.exists()
    with h5py.File(batch) as f, h5py.File(out) as g:
        assert g.attrs["status"] == "complete"
        for name in ("record/modal_q", "energy/friction", "cells/force_z", "acquisition/acceleration"):
            assert np.array_equal(f[name][()], g[name][()]), name


def test_resume_merges_parts_that_are_all_complete(parts, device, tmp_path, capsys):
    """A ``--workers`` run stopped while its finished parts were merged: ``warpdamp resume OUTPUT`` runs nothing
    and merges them into the batch's file."""
    batch, one, two = parts
    out = tmp_path / "study.h5"
    parts_dir = tmp_path / ".study.h5.parts"
    parts_dir.mkdir()
    shutil.copy(one, parts_dir / "part_0.h5")
    shutil.copy(two, parts_dir / "part_1.h5")
    assert main(["resume", str(out), "--quiet"]) == 0
    assert not parts_dir.exists()
    with h5py.File(batch) as f, h5py.File(out) as g:
        assert np.array_equal(f["record/modal_q"][()], g["record/modal_q"][()])
