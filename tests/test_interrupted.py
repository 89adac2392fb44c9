"""A run stopped mid-record keeps an acquisition of what it recorded, and ``warpdamp frf`` reads a result
that has a record but no acquisition (a run killed before it wrote one) by making it from the record."""

import shutil

import h5py
import numpy as np
import pytest

import warpdamp
from warpdamp.cli import main
from warpdamp.post.cli import read_acquisition
from warpdamp.recorder import ResultWriter
from stopping import run_and_terminate, stop_appends_after

# one cell of 4 balls, 30 ms at 20 kHz; the snapshots split the record into three blocks, so that an
# interruption can fall between two of them. 30 ms is about the shortest record whose 5 kHz acquisition
# keeps samples between the anti-alias filter's trimmed ends (~6 ms each).
CFG = {"cells": {"layout": "list", "positions": [0.84]}, "particles": {"per_cell": 4},
       "run": {"duration": 0.03, "settle_time": 0.002, "record_rate": 20000.0},
       "output": {"snapshots": [0.01, 0.02]}}


@pytest.fixture(scope="module")
def runs(device, tmp_path_factory):
    """(complete result, result interrupted by Ctrl-C after the record passed 300 samples)."""
    d = tmp_path_factory.mktemp("interrupted")
    cfg = {**CFG, "run": {**CFG["run"], "device": device}}
    full, cut = d / "full.h5", d / "cut.h5"
    warpdamp.run(warpdamp.load_config(cfg), str(full), progress=False)
    mp = pytest.MonkeyPatch()
    stop_appends_after(mp, 300)
    try:
        with pytest.raises(KeyboardInterrupt):
            warpdamp.run(warpdamp.load_config(cfg), str(cut), progress=False)
    finally:
        mp.undo()
    return full, cut


def test_an_interrupted_run_keeps_the_acquisition_of_its_record(runs):
    """The acquisition of the interrupted run is the complete run's over the time both recorded (the runs are
    the same up to the interruption), ends where the record stopped, and says it was made from a cut record."""
    full, cut = runs
    with h5py.File(full) as f, h5py.File(cut) as g:
        assert f.attrs["status"] == "complete" and g.attrs["status"].startswith("interrupted")
        t_rec_cut = g["record/time"][()]
        assert 300 < len(t_rec_cut) < len(f["record/time"]) - 100
        ta, tb = f["acquisition/time"][()], g["acquisition/time"][()]
        n = len(tb)
        assert 5 < n < len(ta) - 10
        assert np.array_equal(ta[:n], tb)
        assert tb[-1] < t_rec_cut[-1]
        a, b = f["acquisition/acceleration"][()], g["acquisition/acceleration"][()]
        np.testing.assert_allclose(b, a[..., :n], rtol=0, atol=1e-9 * np.max(np.abs(a)))
        np.testing.assert_allclose(g["acquisition/force"][()], f["acquisition/force"][:, :n], rtol=0,
                                   atol=1e-9 * np.max(np.abs(f["acquisition/force"][()])))
        assert "interrupted record" in g["acquisition"].attrs["note"]


def test_frf_reads_a_result_without_acquisition_from_its_record(runs, tmp_path, capsys):
    """A copy of the complete result with /acquisition deleted reads as the same acquisition (made from the
    record with the run's own discard time and rate), with a note on stderr; ``warpdamp frf`` then runs."""
    full, _ = runs
    bare = tmp_path / "no_acquisition.h5"
    shutil.copy(full, bare)
    with h5py.File(bare, "r+") as fh:
        del fh["acquisition"]
    t0, f0, a0, fs0, names0 = read_acquisition(full)
    t1, f1, a1, fs1, names1 = read_acquisition(bare)
    assert "made it from the record" in capsys.readouterr().err
    assert fs1 == fs0 and names1 == names0
    assert np.array_equal(t1, t0) and np.array_equal(f1, f0) and np.array_equal(a1, a0)
    # the record is too short for a 4 s block: frf gets past the missing group and refuses that by name
    assert main(["frf", str(bare)]) == 2
    err = capsys.readouterr().err
    assert "made it from the record" in err and "shorter than a 4.0 s block" in err


def test_sigterm_stops_a_cli_run_with_its_status_and_acquisition(device, tmp_path):
    """``warpdamp run`` stopped by SIGTERM (a scheduler's time limit), sent from outside as a scheduler does,
    closes its file as Ctrl-C does: status 'interrupted: SIGTERM', the acquisition of what it recorded, exit
    code 130."""
    cfg = tmp_path / "cut.toml"
    cfg.write_text('[cells]\nlayout = "list"\npositions = [0.84]\n[particles]\nper_cell = 4\n'
                   f'[run]\nduration = 5.0\nsettle_time = 0.002\nrecord_rate = 20000.0\ndevice = "{device}"\ncoupling = "subcycle"\n')
    out = tmp_path / "cut.h5"
    # 48 ms of record: room for the acquisition's filter ends
    rc, err = run_and_terminate(["run", cfg, "-o", out], r"record t = ([0-9.]+)/", 0.05)
    assert rc == 130 and "interrupted" in err
    with h5py.File(out) as f:
        assert f.attrs["status"].startswith("interrupted: SIGTERM")
        assert 0.045 < f["record/time"][-1] < 4.9 and len(f["acquisition/time"]) > 5


def test_sigterm_handler_is_restored():
    """The run's SIGTERM handler is in place only while the run is, also when the run raises."""
    import signal

    from warpdamp.run_cli import _sigterm_as_interrupt

    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt, match="SIGTERM"):
        with _sigterm_as_interrupt():
            handler = signal.getsignal(signal.SIGTERM)
            assert handler is not before and callable(handler)
            handler(signal.SIGTERM, None)  # what a SIGTERM does inside the run
    assert signal.getsignal(signal.SIGTERM) == before


def test_a_sigterm_whose_exception_was_lost_still_stops_the_run(device, tmp_path):
    """A SIGTERM whose ``KeyboardInterrupt`` is dropped where it was raised (as C code that clears a pending error
    does: seen once in CI, a part of ``warpdamp run --workers`` that ran on to 'complete' after its SIGTERM) still
    stops the run at its next step launch, with its status; the stop ends with the command that asked for it."""
    import signal

    from warpdamp.recorder import STOP
    from warpdamp.run_cli import _sigterm_as_interrupt

    out = tmp_path / "lost.h5"
    with _sigterm_as_interrupt():
        try:
            signal.getsignal(signal.SIGTERM)(signal.SIGTERM, None)  # what a SIGTERM does inside the run
        except KeyboardInterrupt:
            pass  # ... and its exception lost
        with pytest.raises(KeyboardInterrupt, match="SIGTERM"):
            warpdamp.run(warpdamp.load_config({**CFG, "run": {**CFG["run"], "device": device}}), str(out),
                         progress=False)
    with h5py.File(out) as f:
        assert f.attrs["status"].startswith("interrupted: SIGTERM")
    assert STOP["signal"] is None
    warpdamp.run(warpdamp.load_config({**CFG, "run": {**CFG["run"], "device": device}}), str(out), progress=False,
                 overwrite=True)  # a later run is not stopped by it
    with h5py.File(out) as f:
        assert f.attrs["status"] == "complete"


def test_a_second_stop_waits_for_the_file_to_close(device, tmp_path, capsys):
    """A Ctrl-C that comes while an interrupted run closes its file (a user pressing it again) does not cut the
    closing short: it is answered on stderr, the file is closed with its status and acquisition, and the stop
    is raised after."""
    import os
    import signal

    cfg = {**CFG, "run": {**CFG["run"], "device": device}}
    close = ResultWriter.close

    def close_under_a_second_ctrl_c(self, *args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # handled at once, in this thread, before the next line
        return close(self, *args, **kwargs)

    mp = pytest.MonkeyPatch()
    stop_appends_after(mp, 300)
    mp.setattr(ResultWriter, "close", close_under_a_second_ctrl_c)
    before = signal.getsignal(signal.SIGINT)
    out = tmp_path / "cut.h5"
    try:
        with pytest.raises(KeyboardInterrupt):
            warpdamp.run(warpdamp.load_config(cfg), str(out), progress=False)
    finally:
        mp.undo()
    assert "closing the result file" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGINT) == before
    with h5py.File(out) as f:
        assert f.attrs["status"].startswith("interrupted")
        assert len(f["acquisition/time"]) > 5
