"""The benchmark's own check: every timing of ``benchmarks/bench_paper.py`` carries the energy-ledger closure of
the part it timed, so that a GPU figure of a kernel that lost its physics cannot pass for a speed-up."""


import numpy as np
import pytest

from paths import benchmark_module


def _bench_module():
    return benchmark_module("bench_paper")


@pytest.mark.parametrize("coupling", ["stage", "subcycle"])
def test_a_timing_reports_the_closure_of_its_timed_ledger(device, coupling):
    """The paper's 80 cells with 6 balls each, driven 1 ms before 0.4 ms are timed: the closure counts the
    ledger's integrals from the timed part's first row (the drive and the dissipation before it are not in the
    stored energies' change), so it stays under the run's limit; counted from the record's start instead, the
    first row alone would carry all the work done before it."""
    from warpdamp.api import ENERGY_CLOSURE_LIMIT

    r = _bench_module().bench(device, 6, 1, 0.0004, settle=0.002, pre_drive=0.001, coupling=coupling,
                              block_rows=10)
    c = r["energy_closure"]
    assert c is not None and np.isfinite(c)
    assert 0.0 < c < ENERGY_CLOSURE_LIMIT


def test_the_timed_closure_flags_a_ledger_that_does_not_close():
    """``_timed_closure`` on synthetic recorder rows: a case whose drive work all goes into stored beam energy
    closes; with 5 % more work put in than stored it reads 0.05 / 1.05, whatever the integrals held before the
    timed part (an offset of the cumulative columns)."""
    from types import SimpleNamespace

    from warpdamp.kernels.record import SAMPLE_COLUMNS
    from warpdamp.types import ENERGY_NAMES

    n, modes = 50, 1
    t = np.linspace(0.0, 1.0, n)
    qd = np.sqrt(2.0 * t)[:, None, None] * np.ones((n, 1, modes))  # beam kinetic energy = t (unit modal mass)
    q = np.zeros((n, 1, modes))
    model = SimpleNamespace(host={"modal_mass": np.ones((1, modes)), "modal_omega": np.ones((1, modes)),
                                  "case_kind": np.zeros(1, dtype=np.int32)}, moment_feedback=True)
    bench = _bench_module()
    for lost, offset in ((0.0, 0.0), (0.05, 0.0), (0.05, 7.0)):
        case = np.zeros((n, 1, SAMPLE_COLUMNS))
        case[:, 0, ENERGY_NAMES.index("drive_work")] = offset + t * (1.0 + lost)
        c = bench._timed_closure(model, [(q[:25], qd[:25], case[:25]), (q[25:], qd[25:], case[25:])])
        assert c == pytest.approx(lost / (1.0 + lost), abs=1e-12)
        # folded over many blocks (as the timed loop folds them) it reads the same
        assert bench._timed_closure(model, [(q[a:a + 7], qd[a:a + 7], case[a:a + 7]) for a in range(0, n, 7)]) \
            == pytest.approx(c, abs=1e-12)
    # a ledger that went non-finite in a later block reads inf, not a closed ledger
    qd_bad = qd.copy()
    qd_bad[40] = np.nan
    case[:, 0, ENERGY_NAMES.index("drive_work")] = t
    assert bench._timed_closure(model, [(q[:25], qd_bad[:25], case[:25]), (q[25:], qd_bad[25:], case[25:])]) == np.inf


def test_one_rebuild_per_interval_at_twice_the_skin_times_the_same_run(device):
    """``--skin`` and ``--list-steps`` reach the solver and are reported, and the variant they make (skin r/5, one
    rebuild per 10-step interval: the default's speed limit) times the same physics: its lists hold every partner
    the default's do, so the timed ledger is the default's (bitwise on the CPU; to round-off on CUDA)."""
    bench = _bench_module().bench
    kw = dict(settle=0.002, pre_drive=0.001, coupling="subcycle", block_rows=10)
    base = bench(device, 6, 1, 0.0004, **kw)
    alt = bench(device, 6, 1, 0.0004, skin_radii=0.2, list_steps=10, **kw)
    assert base["list_steps"] == 5 and alt["list_steps"] == 10
    assert alt["skin_m"] == pytest.approx(2.0 * base["skin_m"], rel=1e-12)
    assert alt["skin_m"] / (4 * alt["list_steps"]) == pytest.approx(base["skin_m"] / (4 * base["list_steps"]))
    if device == "cpu":
        assert alt["energy_closure"] == base["energy_closure"]
    else:
        assert alt["energy_closure"] == pytest.approx(base["energy_closure"], rel=1e-6, abs=1e-12)


def test_the_launch_boundary_probe_times_launches_that_change_nothing(device):
    """``--boundary N``: N launches of the particle kernel with no steps (each block loads its cell and writes it
    back) must leave the particle state bitwise as it was, on a copy of the timed state (the timing's own closure
    is that of the run without the probe); both per-launch times are positive."""
    bench = _bench_module().bench
    kw = dict(settle=0.002, pre_drive=0.001, coupling="subcycle", block_rows=10)
    base = bench(device, 6, 1, 0.0004, **kw)
    probed = bench(device, 6, 1, 0.0004, boundary=5, **kw)
    assert "empty_launch_us" not in base and probed["boundary_launches"] == 5
    assert probed["empty_launch_keeps_state"] is True
    assert probed["empty_launch_us"] > 0.0 and probed["noop_launch_us"] > 0.0
    if device == "cpu":
        assert probed["energy_closure"] == base["energy_closure"]


def test_the_launch_timeline_reads_its_ring_launch_by_launch():
    """``launch_timeline`` on a made-up clock table of 3 cells and 70 launches (the ring wrapped): entries 0, 10 and
    20 ns after the launch's first, spans 500, 600 and 700 ns, launch k's first entry 1000 + 10 k ns after launch
    k - 1's, and launch 60 a sample launch (10 ns spans), which is left out. The medians are those of the kept
    launches 6-68 (the ring's 64 but the last, less the sample launch): the period's 1000 + 10 * 37.5, the
    boundary 280 ns less, the entries' spread 20, the mean span 600, the longest 700, and the critical span less
    the mean 120; cell 2 finishes every launch last. Each block arrives at its counter 5 ns before its exit, but
    cell 2 100 ns before (its close): the last arrival (620) less the mean (1720 / 3) and cell 2's close of 100,
    whose counter takes 2 ns, its sums 28 (fence 3, drive 5, loads 7, reduction 11, rest 2), its modes 30 and its
    ledger and count 40. A ring read in slot order, not launch order, shifts the period's median."""
    from warpdamp.kernels.subcycle import (CLOCK_COLUMNS, LAUNCH_COUNT_COLUMN, TIMELINE_COLUMN, TIMELINE_LAUNCHES,
                                           TIMELINE_STRIDE)

    n = 70
    ck = np.zeros((3, CLOCK_COLUMNS), dtype=np.int64)
    ck[:, LAUNCH_COUNT_COLUMN] = n
    start = 10_000
    for k in range(n):
        if k:
            start += 1000 + 10 * k
        col = TIMELINE_COLUMN + TIMELINE_STRIDE * (k % TIMELINE_LAUNCHES)
        for c, (off, span, tail) in enumerate(zip((0, 10, 20), (500, 600, 700), (5, 5, 100))):
            ck[c, col] = start + off
            ck[c, col + 1] = start + off + (10 if k == 60 else span)
            done = start + off + (5 if k == 60 else span - tail)
            ck[c, col + 2] = done
            ck[c, col + 3] = done + 2
            if c == 2 and k != 60:  # cell 2 closes: its sums and modes end 30 and 60 ns after its arrival
                ck[c, col + 4] = done + 30
                ck[c, col + 5] = done + 60
                ck[c, col + 6: col + 10] = done + np.cumsum([2 + 3, 5, 7, 11])
    t = _bench_module().launch_timeline(ck)
    assert t["timeline_launches"] == 62
    ns = t["timeline_ns"]
    assert ns["period"] == pytest.approx(1000 + 10 * 37.5)
    assert ns["boundary"] == pytest.approx(1000 + 10 * 37.5 - 720)
    assert ns["entry spread"] == 20 and ns["mean span"] == 600 and ns["longest span"] == 700
    assert ns["critical less mean span"] == 120
    assert ns["last arrival less mean arrival"] == pytest.approx(620 - 1720 / 3)
    assert ns["last block's close"] == 100
    close = ("close: counter", "close: sums", "close: modes", "close: ledger and count")
    assert tuple(ns[key] for key in close) == (2, 28, 30, 40)
    parts = ("sums: fence", "sums: drive", "sums: loads", "sums: reduction", "sums: rest")
    assert tuple(ns[key] for key in parts) == (3, 5, 7, 11, 2) and sum(ns[key] for key in parts) == ns["close: sums"]
    assert t["timeline_last_cells"] == 1 and t["timeline_last_cell_share"] == 1.0 and t["timeline_last_cell"] == 2
    # cells whose launch counts differ (a table of several solvers, or a cut run) give no timeline, nor a table
    # whose timer read 0 (the CPU's)
    ck[0, LAUNCH_COUNT_COLUMN] = n - 1
    assert _bench_module().launch_timeline(ck) == {}
    ck[0, LAUNCH_COUNT_COLUMN] = n
    ck[:, TIMELINE_COLUMN:] = 0
    assert _bench_module().launch_timeline(ck) == {}


def test_the_launch_timeline_reads_a_baseline_packages_two_stamp_ring(monkeypatch):
    """A baseline package (``gpu_run.sh ab``) whose ring keeps each block's entry and exit alone (no
    ``TIMELINE_STRIDE``): the period and spans read as before, and no close parts are made up."""
    from warpdamp.kernels import subcycle

    monkeypatch.delattr(subcycle, "TIMELINE_STRIDE")
    n = 10
    ck = np.zeros((2, subcycle.TIMELINE_COLUMN + 2 * subcycle.TIMELINE_LAUNCHES), dtype=np.int64)
    ck[:, subcycle.LAUNCH_COUNT_COLUMN] = n
    for k in range(n):
        col = subcycle.TIMELINE_COLUMN + 2 * k
        for c, span in enumerate((300, 400)):
            ck[c, col] = 10_000 + 1000 * k
            ck[c, col + 1] = 10_000 + 1000 * k + span
    t = _bench_module().launch_timeline(ck)
    assert t["timeline_ns"]["period"] == 1000 and t["timeline_ns"]["longest span"] == 400
    assert not any("close" in key or "arrival" in key for key in t["timeline_ns"])
    assert t["timeline_last_cell"] == 1


def test_the_bitwise_state_comparison_fails_on_one_changed_bit(tmp_path, capsys):
    """``benchmarks/bitwise_state.py --compare``: two equal state files compare equal (exit 0); flipping the lowest
    bit of one modal coordinate, or a different number of modes, makes it exit 1 and name the arrays."""
    tool = benchmark_module("bitwise_state")
    rng = np.random.default_rng(3)
    fields = {name: rng.standard_normal((2, 3)) for name in ("particle_q", "particle_qd", "modal_q", "modal_qd",
                                                             "energy")}
    a, b, c, d = (str(tmp_path / f"{k}.npz") for k in "abcd")
    np.savez(a, **fields)
    np.savez(b, **fields)
    assert tool.main(["--compare", a, b]) == 0
    flipped = dict(fields, modal_q=fields["modal_q"].copy())
    flipped["modal_q"].view(np.int64)[0, 0] ^= 1
    np.savez(c, **flipped)
    capsys.readouterr()
    assert tool.main(["--compare", a, c]) == 1
    out = capsys.readouterr().out
    assert "modal_q: DIFFERENT" in out and "particle_q: bitwise equal" in out
    np.savez(d, **dict(fields, modal_q=np.zeros((2, 4))))
    assert tool.main(["--compare", a, d]) == 1 and "shapes" in capsys.readouterr().out
