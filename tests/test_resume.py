"""``warpdamp resume``: a stopped run goes on from its last checkpoint to the record the uninterrupted run writes,
and files that cannot go on are refused with the reason."""

import json
import shutil

import h5py
import numpy as np
import pytest

import warpdamp
import warpdamp.api as api
from warpdamp.cli import main
from warpdamp.errors import WarpdampError
from stopping import run_and_terminate, stop_appends_after

# two cells of 4 balls, 30 ms at 20 kHz (601 rows); snapshots at rows 200 and 400, so that a subcycled record
# (1024-sample blocks) has block ends there; a checkpoint after every block
CFG = {"cells": {"layout": "list", "positions": [0.84, 0.80]}, "particles": {"per_cell": 4},
       "run": {"duration": 0.03, "settle_time": 0.002, "record_rate": 20000.0},
       "output": {"snapshots": [0.01, 0.02], "checkpoint_interval": 0.0}}
CUT_ROWS = 350  # the stop: the first append after the record holds this many rows
KEPT_ROWS = 201  # the last checkpoint kept: rows 201-350 are recorded, then dropped and made again


def _config(device, coupling):
    return warpdamp.load_config({**CFG, "run": {**CFG["run"], "device": device, "coupling": coupling}})


def _datasets(path) -> dict:
    out = {}
    with h5py.File(path) as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
    return out


def _stop_after_rows(mp):
    """Ctrl-C at the first append past ``CUT_ROWS`` rows; checkpoints of more than ``KEPT_ROWS`` rows are not
    written, so that the last one lies behind rows the stopped run recorded."""
    write = api._write_checkpoint

    def early_checkpoints(writer, model, solver, state, rows, wall):
        if rows <= KEPT_ROWS:
            write(writer, model, solver, state, rows, wall)

    stop_appends_after(mp, CUT_ROWS)
    mp.setattr(api, "_write_checkpoint", early_checkpoints)


@pytest.fixture(scope="module", params=["stage", "subcycle"])
def runs(request, device, tmp_path_factory):
    """(coupling, the whole run's file, the stopped run's file) of one config."""
    coupling = request.param
    d = tmp_path_factory.mktemp(f"resume_{coupling}")
    full, cut = d / "full.h5", d / "cut.h5"
    warpdamp.run(_config(device, coupling), str(full), progress=False)
    mp = pytest.MonkeyPatch()
    _stop_after_rows(mp)
    try:
        with pytest.raises(KeyboardInterrupt):
            warpdamp.run(_config(device, coupling), str(cut), progress=False)
    finally:
        mp.undo()
    return coupling, full, cut


def test_a_stopped_run_keeps_a_checkpoint_behind_its_record(runs):
    """The stopped file: interrupted, its record past the checkpoint's row, the checkpoint whole (its step is
    the row's)."""
    _, _, cut = runs
    with h5py.File(cut) as f:
        assert f.attrs["status"].startswith("interrupted")
        g = f["checkpoint"]
        assert g.attrs["rows"] == KEPT_ROWS < f["record/time"].shape[0]
        every = 50  # 1 us steps, 20 kHz
        assert g.attrs["step"] == g["step"][0] == (KEPT_ROWS - 1) * every
        assert g.attrs["time"] == pytest.approx(f["record/time"][KEPT_ROWS - 1], rel=1e-12)
        # the subcycled record stopped after its block to row 400: its second snapshot lies past the checkpoint
        assert list(f["snapshots"]) == (["0", "1"] if runs[0] == "subcycle" else ["0"])


def test_resume_writes_the_uninterrupted_runs_file(runs, device, tmp_path):
    """Resumed from row 201 (on the CPU with 2 threads for the subcycled record, whose result does not depend on
    them), the file's every dataset is the whole run's, bitwise on the CPU: the record, the ledger, the cells'
    loads, the snapshots and the acquisition; it is complete, has no checkpoint left, and its summary says
    where it went on from."""
    coupling, full, cut = runs
    path = tmp_path / "resumed.h5"
    shutil.copy(cut, path)
    threads = 2 if coupling == "subcycle" and device == "cpu" else None
    result = warpdamp.resume(str(path), progress=False, threads=threads)
    a, b = _datasets(full), _datasets(path)
    assert sorted(a) == sorted(b)
    for name in a:
        if device == "cpu":
            assert np.array_equal(a[name], b[name]), name
        else:  # how far from bitwise on CUDA (printed under -s; benchmarks/gpu_run.sh resume)
            assert a[name].shape == b[name].shape, name
            if a[name].dtype.kind == "f" and a[name].size:
                scale = max(float(np.max(np.abs(a[name]))), 1e-300)
                print(f"{coupling} {name}: max |resumed - whole| / max |whole| = "
                      f"{float(np.max(np.abs(a[name] - b[name]))) / scale:.3g}")
    with h5py.File(path) as f:
        assert f.attrs["status"] == "complete" and "checkpoint" not in f
        summary = json.loads(f.attrs["summary_json"])
    assert summary["resumed"][0]["from_s"] == pytest.approx(0.01, rel=1e-12)
    assert summary["resumed"][0]["status_before"].startswith("interrupted")
    assert result.summary["steps"] == 30000 and summary["fill_fraction"]


@pytest.mark.parametrize("runs", ["subcycle"], indirect=True)
def test_resume_makes_again_a_snapshot_that_a_stop_cut(runs, device, tmp_path):
    """A snapshot group that a stop cut before its time was written (files of earlier versions: the snapshot's
    write now holds a stop off) is made again by resume, not read: the resumed file is the whole run's."""
    _, full, cut = runs  # the subcycled record stopped past its second snapshot
    path = tmp_path / "cut_snapshot.h5"
    shutil.copy(cut, path)
    with h5py.File(path, "r+") as f:
        del f["snapshots/1"].attrs["time"]
    warpdamp.resume(str(path), progress=False)
    a, b = _datasets(full), _datasets(path)
    assert sorted(a) == sorted(b)
    if device == "cpu":
        assert all(np.array_equal(a[k], b[k]) for k in a if k.startswith("snapshots"))
    with h5py.File(path) as f:
        assert f["snapshots/1"].attrs["time"] == pytest.approx(0.02, rel=1e-12)


def _run_stopped_in(device, out, owner, name, when=lambda *args, **kwargs: True):
    """A run to ``out`` with Ctrl-C at the first call of ``owner.name`` for which ``when`` holds (the signal is
    handled at once, in this thread, inside whatever deferral the call runs in); it must stop with a
    ``KeyboardInterrupt``."""
    import os
    import signal

    original = getattr(owner, name)

    def interrupted(*args, **kwargs):
        if when(*args, **kwargs):
            os.kill(os.getpid(), signal.SIGINT)
        return original(*args, **kwargs)

    mp = pytest.MonkeyPatch()
    mp.setattr(owner, name, interrupted)
    try:
        with pytest.raises(KeyboardInterrupt):
            warpdamp.run(_config(device, "subcycle"), str(out), progress=False)
    finally:
        mp.undo()


def test_a_stop_while_a_snapshot_is_written_waits_for_it(device, tmp_path, capsys):
    """Ctrl-C while the first snapshot's datasets are written is held until the snapshot is whole, then stops the
    run: the file keeps the whole snapshot and says it was interrupted."""
    out = tmp_path / "cut.h5"
    _run_stopped_in(device, out, h5py.Group, "create_dataset",
                    lambda group, name, *args, **kwargs: name == "positions" and group.name.startswith("/snapshots"))
    assert "writing a snapshot" in capsys.readouterr().err
    with h5py.File(out) as f:
        assert f.attrs["status"].startswith("interrupted")
        g = f["snapshots/0"]
        assert g.attrs["time"] == pytest.approx(0.01, rel=1e-12)
        assert sorted(g) == ["angular_velocities", "positions", "velocities"] and g["positions"].shape == (8, 3)


def _other_particles(f):
    """A checkpoint of three particles, where the config makes eight."""
    del f["checkpoint/particle_q"]
    f["checkpoint"].create_dataset("particle_q", data=np.zeros((3, 3)))


def _other_solver(f):
    """A checkpoint of the other coupling's record."""
    g = f["checkpoint"]
    g.attrs["solver"] = "SolverRK4" if g.attrs["solver"] == "SolverSubcycle" else "SolverSubcycle"


def test_resume_refuses_files_it_cannot_go_on_with(runs, tmp_path):
    """Each refusal names its cause, and the file is left as it was (its datasets, and its status)."""
    _, full, cut = runs
    with pytest.raises(WarpdampError, match="no such result"):
        warpdamp.resume(str(tmp_path / "missing.h5"), progress=False)
    with pytest.raises(WarpdampError, match="complete; there is nothing to resume"):
        warpdamp.resume(str(full), progress=False)
    cases = {
        "version": (lambda f: f.attrs.__setitem__("warpdamp_version", "0.0.0"), "written by warpdamp 0.0.0"),
        "no checkpoint": (lambda f: f.__delitem__("checkpoint"), "has no checkpoint"),
        "half-written": (lambda f: f["checkpoint"].attrs.__setitem__("rows", -1), "checkpoint is incomplete"),
        "lists": (lambda f: f.attrs.__setitem__("warning_contact_lists", "dropped contacts"), "contact lists"),
        "foreign": (_other_particles, "does not belong to this config"),
        "other coupling": (_other_solver, "its config makes a"),
    }
    for name, (spoil, message) in cases.items():
        path = tmp_path / f"{name}.h5"
        shutil.copy(cut, path)
        with h5py.File(path, "r+") as f:
            spoil(f)
        before = _datasets(path)
        with pytest.raises(WarpdampError, match=message):
            warpdamp.resume(str(path), progress=False)
        after = _datasets(path)
        assert sorted(before) == sorted(after) and all(np.array_equal(before[k], after[k]) for k in before), name
        with h5py.File(path) as f:
            assert f.attrs["status"].startswith("interrupted"), name


@pytest.mark.parametrize("runs", ["subcycle"], indirect=True)
def test_the_cli_resumes_a_run_stopped_by_sigterm(runs, device, tmp_path, capsys):
    """``warpdamp run`` stopped by SIGTERM from outside once its progress line shows the first block (to row 200),
    wherever in the rest of the record the signal falls, then
    ``warpdamp resume``: the whole run's record, bitwise on the CPU; a file that cannot go on is one line and exit
    code 2."""
    coupling, full, _ = runs
    cfg = tmp_path / "cut.toml"
    cfg.write_text(_config(device, coupling).to_toml())
    out = tmp_path / "cut.h5"
    rc, err = run_and_terminate(["run", cfg, "-o", out], r"record t = ([0-9.]+)/", 0.012)
    assert rc == 130 and "interrupted" in err
    assert main(["resume", str(out), "--quiet"]) == 0
    a, b = _datasets(full), _datasets(out)
    assert sorted(a) == sorted(b)
    if device == "cpu":
        for name in ("record/modal_q", "energy/friction", "cells/force_z", "acquisition/acceleration"):
            assert np.array_equal(a[name], b[name]), name
    capsys.readouterr()
    assert main(["resume", str(out)]) == 2
    assert "nothing to resume" in capsys.readouterr().err


def test_a_stop_during_a_checkpoint_waits_for_it(device, tmp_path, capsys):
    """Ctrl-C while a checkpoint is written (the first of the record) is held until the checkpoint is whole, then
    stops the run: the file keeps a checkpoint that resume goes on from, and stderr says why the stop waited."""
    out = tmp_path / "cut.h5"
    _run_stopped_in(device, out, api, "_put_checkpoint")
    assert "writing a checkpoint" in capsys.readouterr().err
    with h5py.File(out) as f:
        g = f["checkpoint"]
        assert f.attrs["status"].startswith("interrupted")
        assert g.attrs["rows"] == 1 and g.attrs["step"] == g["step"][0] == 0
    warpdamp.resume(str(out), progress=False)
    with h5py.File(out) as f:
        assert f.attrs["status"] == "complete" and f["record/time"].shape == (601,)
