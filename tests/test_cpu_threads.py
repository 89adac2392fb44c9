"""The subcycled coupling's cells split over CPU threads (``run.cpu_threads``, ``SolverSubcycle(threads=...)``):
each cell's particle work is independent within a coupling interval, so a run on several threads must be the
one-thread run bitwise, whatever the split."""

import json
import os

import h5py
import numpy as np
import pytest
import warp as wp

import warpdamp
from warpdamp.cli import main
from warpdamp.errors import ConfigError
from warpdamp.solver import RecordBuffer, SolverSubcycle, record_block

from beds import settled_bed

# two cases of different beds in five cells each (unequal cells: 2 to 9 balls), so that ranges split cases
_CELLS = [0.76, 0.78, 0.80, 0.82, 0.84]


def _model(device, per_cell=(9, 2)):
    return settled_bed({"cells": {"layout": "list", "positions": _CELLS}, "sweep": {"particles.per_cell": list(per_cell)},
                        "run": {"duration": 0.01, "settle_time": 0.002, "coupling": "subcycle"}}, device)


def test_cells_split_into_ranges_of_about_equal_particles_each_with_its_own_kernel_copy():
    """Contiguous ranges that cover every cell once, no range more than one cell's particles above an equal share;
    each thread's kernel is a module of its own (so its static shared buffers are its own: two copies of the same
    module would share them), and the one-thread solver keeps the kernel it always had."""
    model, st = _model("cpu")
    counts = model.host["cell_particle_count"]
    one = SolverSubcycle(model, n_sub=5)
    for threads in (2, 3, 4):
        s = SolverSubcycle(model, n_sub=5, threads=threads)
        assert s.threads == threads
        r = s.cell_ranges
        assert r[0][0] == 0 and r[-1][1] == model.n_cells and all(a[1] == b[0] for a, b in zip(r, r[1:]))
        shares = [int(counts[a:b].sum()) for a, b in r]
        assert max(shares) - counts.sum() / threads <= counts.max()
        assert s._thread_kernels[0] is one._kernel
        s.step(model.copy_state(st), 5)  # loads every copy
        names = {k.module.name for k in s._thread_kernels}
        assert len(names) == threads
    many = SolverSubcycle(model, n_sub=5, threads=64)  # (not launched: its copies are not compiled)
    assert 2 <= many.threads <= model.n_cells and all(b > a for a, b in many.cell_ranges)  # a cell or more each


@pytest.mark.parametrize("threads", [2, 3])
def test_threads_give_the_one_thread_steps_samples_and_settle_bitwise(threads):
    """Steps, a record block (each row's sample riding on the next interval, the last a sample launch) and a
    settle at rest, on 2 and 3 threads against one: every state array, ledger and recorder row bitwise equal."""
    model, st = _model("cpu")
    runs = []
    for n in (1, threads):
        s = SolverSubcycle(model, n_sub=5, threads=n)
        a = model.copy_state(st)
        a.energy.assign(st.energy)
        a.modal_qd.assign(st.modal_qd)
        s.advance_particles_at_rest(a, 50)
        s.step(a, 100)
        rows = RecordBuffer(model, 6)
        record_block(s, a, rows, 6, 20)
        record_block(s, a, rows, 3, 20)  # a block of other length: packed launches are found again by row
        runs.append((a, rows.numpy(6), s.close_count.numpy().copy()))
    (a, rows_a, cc_a), (b, rows_b, cc_b) = runs
    assert np.all(rows_a[2][:, 0, 10] > 0)  # contact elastic energy in every row: the 9-ball beds press
    assert len(set(rows_a[2][:, 1, 8])) == 6  # and the 2-ball beds move: every row's kinetic energy differs
    for x, y in zip(rows_a, rows_b):
        assert np.array_equal(x, y)
    for name in ("particle_q", "particle_qd", "particle_w", "stage_q", "modal_q", "modal_qd", "energy", "step"):
        assert np.array_equal(getattr(a, name).numpy(), getattr(b, name).numpy()), name
    assert not np.any(cc_a) and not np.any(cc_b)  # the close's counters reset themselves
    assert int(b.step.numpy()[0]) == 100 + 9 * 20


def test_a_fast_particle_in_any_thread_stops_the_run():
    """The speed guard of a particle in the last thread's cells reaches :meth:`SolverSubcycle.check`."""
    model, st = _model("cpu")
    s = SolverSubcycle(model, n_sub=5, skin=1e-6, threads=3)  # limit 0.25 m/s
    qd = st.particle_qd.numpy()
    qd[model.n_particles - 1] = (0.0, 0.0, 1.0)
    st.particle_qd.assign(qd)
    st.sync_stage()
    s.step(st, 5)
    with pytest.raises(RuntimeError, match="contact may have been missed"):
        s.check()


def test_threads_are_refused_where_a_launch_runs_every_cell_at_once():
    model, _ = _model("cpu")
    for bad in (0, 1.5):
        with pytest.raises(ValueError, match="whole number >= 1"):
            SolverSubcycle(model, n_sub=5, threads=bad)
    saved = wp.config.enable_cpu_blocks
    wp.config.enable_cpu_blocks = True
    try:  # CPU blocks of cooperative fibers, as on CUDA
        with pytest.raises(ValueError, match="runs every cell at once"):
            SolverSubcycle(model, n_sub=5, lanes=8, threads=2)
    finally:
        wp.config.enable_cpu_blocks = saved
    with pytest.raises(ConfigError, match="run.cpu_threads.*whole number"):
        warpdamp.load_config({"run": {"cpu_threads": 2.5, "coupling": "subcycle"}})


@pytest.mark.parametrize("coupling", ["subcycle", "stage"])
def test_a_run_on_threads_writes_the_one_thread_result(device, tmp_path, capsys, coupling, monkeypatch):
    """``warpdamp run --threads 3`` (a sweep of two beds, snapshots): the record, ledger and snapshots of the
    one-thread run, bitwise, and the summary names the threads; with the per-stage coupling the settle (the
    subcycled kernel's) runs on the threads and the record on one. On CUDA the option is refused before any file."""
    cfg = tmp_path / "c.toml"
    cfg.write_text('[cells]\nlayout = "list"\npositions = [0.76, 0.78, 0.80, 0.82, 0.84]\n'
                   '[sweep]\n"particles.per_cell" = [9, 2]\n'
                   f'[run]\nduration = {0.006 if coupling == "subcycle" else 0.0015}\nsettle_time = 0.002\n'
                   f'coupling = "{coupling}"\ndevice = "{device}"\n'
                   f'[output]\nsnapshots = [{0.0031 if coupling == "subcycle" else 0.0007}]\n')
    if device != "cpu":
        assert main(["run", str(cfg), "-o", str(tmp_path / "t.h5"), "--threads", "2", "--quiet"]) == 2
        assert "run.cpu_threads" in capsys.readouterr().err and not (tmp_path / "t.h5").exists()
        return
    made = []  # the threads of every subcycled solver the runs make (the settle's, the record's)
    init = SolverSubcycle._split_cells

    def split(self, *a):
        init(self, *a)
        made.append(self.threads)

    monkeypatch.setattr(SolverSubcycle, "_split_cells", split)
    got = []
    for n in (1, 3):
        out = tmp_path / f"t{n}.h5"
        capsys.readouterr()
        assert main(["run", str(cfg), "-o", str(out), "--threads", str(n), "--quiet"]) == 0
        # more threads than the cores this process may use: said, and the result is the same
        assert ("more than the" in capsys.readouterr().err) == (n > len(os.sched_getaffinity(0)))
        with h5py.File(out) as f:
            data = {}
            f.visititems(lambda name, obj: data.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset)
                         and name.split("/")[0] in ("record", "energy", "snapshots", "acquisition") else None)
            got.append((data, json.loads(f.attrs["summary_json"])))
    (one, s1), (three, s3) = got
    assert s1["cpu_threads"] == 1 and s3["cpu_threads"] == 3
    assert s3["record_cpu_threads"] == (3 if coupling == "subcycle" else 1)
    assert made == ([1, 1, 3, 3] if coupling == "subcycle" else [1, 3])  # settle (and record) of each run
    assert any(k.startswith("snapshots/") for k in one) and "record/modal_q" in one
    assert one.keys() == three.keys()
    for k in one:
        np.testing.assert_array_equal(three[k], one[k], err_msg=k)
