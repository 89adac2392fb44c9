"""Speed of the coupled simulator on the paper's case: prints particle-steps per second, wall seconds per
simulated second and, for a batch, cases per hour.

    python benchmarks/bench_paper.py --device cuda:0 --balls 28 --cases 1 --sim-time 0.01
    python benchmarks/bench_paper.py --device cpu --balls 28 --sim-time 0.0005

The model is built exactly as ``warpdamp run`` builds it (80 hexagonal cells at the tip, acrylic balls,
random drive), settled briefly, then timed over ``--sim-time`` as ``warpdamp run`` records: blocks of
recorder samples, each one CUDA graph on the GPU, with the host copy of each block. One untimed block
first (kernel compilation and graph capture excluded).
"""

from __future__ import annotations

import argparse
import functools
import json
import platform
import sys
import time

import numpy as np


def bench(device: str, balls: int, cases: int, sim_time: float, graph: bool = True, record_rate: float = 50000.0,
          settle: float = 0.001, coupling: str = "stage", n_sub: int = 10, lanes: int | None = None,
          min_blocks: int | None = None, block_rows: int | None = None, contact_precision: str = "float64",
          pre_drive: float = 0.0, phase_clocks: bool = False, trace: str | None = None, layout: str | None = None,
          profiler_window: bool = False, threads: int = 1, skin_radii: float | None = None,
          list_steps: int | None = None, boundary: int = 0, drive_rms: float | None = None):
    import warp as wp

    import warpdamp
    from warpdamp.api import build, settle as settle_fn, static_equilibrium
    from warpdamp.solver import RecordBuffer, SolverRK4, SolverSubcycle, record_block

    wp.config.quiet = True
    wp.init()
    sweep = {"run.seed": list(range(1, cases + 1))} if cases > 1 else {}
    # the drive is generated for the configured duration and is zero after it, so the duration covers the
    # untimed first block, the pre-drive and the timed part: the timed part is driven
    first_block = (block_rows or (1000 if coupling == "subcycle" else 50)) / record_rate
    duration = first_block + pre_drive + sim_time + 0.01
    cfg = warpdamp.load_config({"particles": {"per_cell": balls}, "sweep": sweep,
                                "run": {"device": device, "duration": duration, "settle_time": settle,
                                        "record_rate": record_rate, "cuda_graph": graph},
                                **({"drive": {"rms": drive_rms}} if drive_rms is not None else {})})
    model, modal, infos = build(cfg, device)
    state = model.state()
    solver = SolverRK4(model, use_graph=graph)
    settle_fn(model, state, solver, settle)
    static_equilibrium(model, state, solver)
    if coupling == "subcycle":
        # (the profiling keyword only when asked: gpu_run.sh ab times older packages with this script)
        solver = SolverSubcycle(model, n_sub, lanes=lanes, use_graph=graph, min_blocks=min_blocks,
                                contact_precision=contact_precision,
                                **({"phase_clocks": True} if phase_clocks else {}),
                                **({"layout": layout} if layout else {}),
                                **({"threads": threads} if threads > 1 else {}),
                                **({"skin": skin_radii * float(np.min(model.host["particle_radius"]))}
                                   if skin_radii else {}),
                                **({"list_steps": list_steps} if list_steps else {}))
    every = int(round(1.0 / (record_rate * model.dt)))
    # samples per block, as warpdamp.run records (one CUDA graph per block)
    rows = block_rows or (1000 if coupling == "subcycle" else 50)
    n_blocks = max(1, int(round(sim_time / (rows * every * model.dt))))
    if n_blocks == 1 and rows * every * model.dt > 1.5 * sim_time:
        rows = max(1, int(round(sim_time / (every * model.dt))))
    buf = RecordBuffer(model, rows)
    # warm-up: compile (eager step and sample), then capture and run one block
    solver.step(state, every)
    buf.sample(solver, state, 0)
    t_c = time.perf_counter()
    record_block(solver, state, buf, rows, every)
    wp.synchronize_device(device)
    capture_s = time.perf_counter() - t_c
    # untimed drive first, so that the timed part sees a bed the drive has stirred, as a record does
    for _ in range(int(round(pre_drive / (rows * every * model.dt)))):
        record_block(solver, state, buf, rows, every)
    # graph launches return at once: the untimed blocks must have run before the clock starts
    wp.synchronize_device(device)
    if phase_clocks:
        solver.clock.zero_()
    prof = _kernel_trace(trace)
    if profiler_window:
        _cuda_profiler(True)
    t0 = time.perf_counter()
    block_ends, fold = [], None
    for k in range(n_blocks):
        record_block(solver, state, buf, rows, every)
        host = buf.numpy(rows)  # the host copy of each block, as a run does (it waits for the block)
        block_ends.append(time.perf_counter() - t0)
        # the closure is folded block by block (a 40 s record's rows would not fit in memory); the fold is the
        # benchmark's check, not the run's work, and the device is idle while it runs: the clock stops for it
        t_fold = time.perf_counter()
        fold = _closure_fold(model, host, fold)
        t0 += time.perf_counter() - t_fold
    wp.synchronize_device(device)
    wall = time.perf_counter() - t0
    if profiler_window:
        _cuda_profiler(False)
    if prof is not None:
        prof.__exit__(None, None, None)
        prof.export_chrome_trace(trace)
    if hasattr(solver, "check"):
        solver.check()
    solver.evaluate(state)  # the cell kinematics of the final state, for its fill fraction
    steps = n_blocks * rows * every
    sim = steps * model.dt
    dev = wp.get_device(device)
    out = {
        "device": dev.name if dev.is_cuda else platform.processor() or "cpu",
        "warp": wp.__version__, "balls_per_cell": balls, "cells_per_case": model.n_cells // cases,
        "cases": cases, "particles": model.n_particles, "dt_s": model.dt, "steps": steps, "simulated_s": sim,
        "wall_s": wall, "cuda_graph": bool(graph and dev.is_cuda), "coupling": coupling,
        "subcycle_steps": n_sub if coupling == "subcycle" else None,
        "lanes": getattr(solver, "lanes", None), "block_dim": getattr(solver, "block_dim", None),
        "min_blocks": getattr(solver, "min_blocks", None), "threads": getattr(solver, "threads", 1), "contact_precision": getattr(solver, "contact_precision", "float64"),
        "layout": getattr(solver, "layout", "items (baseline)") if coupling == "subcycle" else None, "samples_per_graph": rows,
        "skin_m": getattr(solver, "skin", None), "list_steps": getattr(solver, "list_steps", None),
        "first_block_s": capture_s, "settle_s": settle, "pre_drive_s": pre_drive,
        "drive_rms_N": float(cfg.data["drive"]["rms"]),
        "us_per_step": wall / steps * 1e6,
        "block_wall_s": np.diff([0.0] + block_ends).tolist(),
        "particle_steps_per_s": model.n_particles * steps / wall,
        "wall_s_per_simulated_s": wall / sim,
        "wall_s_for_40s_record": 40.0 * wall / sim,
        "cases_per_hour_40s": cases * 3600.0 / (40.0 * wall / sim),
        "fill_fraction": float(np.mean(__import__("warpdamp.api", fromlist=["x"]).fill_fractions(model, state))),
    }
    out["energy_closure"] = _fold_result(fold)
    if boundary and coupling == "subcycle":
        out.update(boundary_probe(solver, model, state, boundary, graph))
    if phase_clocks:
        # the particle launches' cycles per phase over the timed part (intervals and recorder samples), per step,
        # mean over the cells and of the slowest cell
        from warpdamp.kernels.subcycle import CLOCK_PHASES

        ck = solver.clock.numpy()[: model.n_cells].astype(np.float64) / steps
        out["phase_cycles_per_step"] = dict(zip(CLOCK_PHASES, ck.mean(axis=0).tolist()))
        out["phase_cycles_per_step_worst_cell"] = dict(zip(CLOCK_PHASES, ck.max(axis=0).tolist()))
        # the gap between launches is least for the block that finishes last: its least is the launch boundary
        out["phase_cycles_per_step_least_cell"] = dict(zip(CLOCK_PHASES, ck.min(axis=0).tolist()))
        out.update(launch_timeline(solver.clock.numpy()[: model.n_cells]))
    return out


def launch_timeline(clock: np.ndarray) -> dict:
    """The phase clocks' timeline (the global timer at each cell block's entry and exit of its last
    ``TIMELINE_LAUNCHES`` launches) read launch by launch, ns: the launch's period (its first entry to the next
    launch's first entry), its boundary (its last exit to the next launch's first entry: the kernel's end and the
    next launch's start), the spread of its blocks' entries (last entry less first), its blocks' mean and longest
    span (entry to exit), and its critical span (first entry to last exit) less the mean span (what the launch
    loses to its slowest block, the close it runs and the entries' spread); medians over the launches, each but the
    last (whose period is unknown), without the sample launches (an eval-only launch: its blocks' mean span under
    half the median). Each block's arrival at its case's counter (its particle work done) parts the critical span:
    the last arrival less the blocks' mean arrival (the slowest cell's lateness) and the last-exiting block's exit
    less its arrival (the close it ran, as the case's last block, and the launch's count), and, over the launches
    whose last block closed its case, the close's parts: the counter (fence, count, barrier), the sums, the modes'
    update, the ledger with the launch's count; where the ring keeps them (``TIMELINE_STRIDE`` 10), the sums in parts:
    the closer's fence (with a riding sample's row), the drive's reads, the wave of cell-row loads, the first block
    reduction (the ledger's cell terms), and the rest of the sums (the modes' reductions and the barrier). Also how
    many distinct cells finished a launch last, the most frequent one and its share."""
    from warpdamp.kernels import subcycle
    from warpdamp.kernels.subcycle import LAUNCH_COUNT_COLUMN, TIMELINE_COLUMN, TIMELINE_LAUNCHES

    # a baseline package (gpu_run.sh ab) may keep entry and exit alone
    stride = getattr(subcycle, "TIMELINE_STRIDE", 2)

    counts = clock[:, LAUNCH_COUNT_COLUMN]
    n = int(counts.min())
    if n < 3 or not np.all(counts == n):
        return {}
    k = np.arange(max(0, n - TIMELINE_LAUNCHES), n)
    cols = TIMELINE_COLUMN + stride * (k % TIMELINE_LAUNCHES)
    entry, exit_ = clock[:, cols].astype(np.float64), clock[:, cols + 1].astype(np.float64)
    done, passed, sums, modes, fenced, drive, loaded, reduced = (
        (clock[:, cols + j].astype(np.float64) if j < stride else np.zeros_like(entry)) for j in range(2, 10))
    if not exit_.any():  # the CPU's (no global timer)
        return {}
    span = exit_ - entry
    first = entry.min(axis=0)
    last_exit = exit_.max(axis=0)
    mean_span = span.mean(axis=0)
    keep = mean_span[:-1] > 0.5 * np.median(mean_span)
    period = (first[1:] - first[:-1])[keep]
    rows = {
        "period": period,
        "boundary": (first[1:] - last_exit[:-1])[keep],
        "entry spread": (entry.max(axis=0) - first)[:-1][keep],
        "mean span": mean_span[:-1][keep],
        "longest span": span.max(axis=0)[:-1][keep],
        "critical less mean span": (last_exit - first - mean_span)[:-1][keep],
    }
    last_block = exit_.argmax(axis=0)
    if done.any():
        cols_k = np.arange(exit_.shape[1])
        rows["last arrival less mean arrival"] = (done.max(axis=0) - done.mean(axis=0))[:-1][keep]
        rows["last block's close"] = (exit_[last_block, cols_k] - done[last_block, cols_k])[:-1][keep]
        # the close's parts where the last block closed its case (its sums' end stamped)
        closed = (sums[last_block, cols_k] > 0)[:-1] & keep
        if closed.any():
            at = (last_block, cols_k)
            for key, a, b in (("close: counter", done, passed), ("close: sums", passed, sums),
                              ("close: modes", sums, modes), ("close: ledger and count", modes, exit_)):
                rows[key] = (b[at] - a[at])[:-1][closed]
            if stride >= 10:
                for key, a, b in (("sums: fence", passed, fenced), ("sums: drive", fenced, drive),
                                  ("sums: loads", drive, loaded), ("sums: reduction", loaded, reduced),
                                  ("sums: rest", reduced, sums)):
                    rows[key] = (b[at] - a[at])[:-1][closed]
    lastcell = last_block[:-1][keep]
    tally = np.bincount(lastcell)
    return {"timeline_launches": int(keep.sum()),
            "timeline_ns": {key: float(np.median(v)) for key, v in rows.items()},
            "timeline_last_cells": int(len(np.unique(lastcell))),
            "timeline_last_cell_share": float(tally.max() / max(len(lastcell), 1)),
            "timeline_last_cell": int(tally.argmax())}


def boundary_probe(solver, model, state, n: int, graph: bool = True) -> dict:
    """What a launch of the particle kernel costs beyond its steps: ``n`` launches of zero steps (each block's start,
    the cell's load and write-back, no stage; the state is unchanged) one after another, in one CUDA graph where the
    device has graphs, then as many launches of a kernel that does nothing over the same blocks and threads: wall
    microseconds per launch of each (``empty_launch_us``, ``noop_launch_us``), and whether the empty launches left
    the particle state bitwise as it was (``empty_launch_keeps_state``)."""
    import warp as wp

    noop_kernel = _noop_kernel()
    st = model.copy_state(state)
    before = st.particle_q.numpy().copy(), st.particle_qd.numpy().copy(), st.particle_w.numpy().copy()
    dev = model.device
    noop_out = wp.zeros(model.n_cells * solver.block_dim, dtype=wp.int32, device=dev)

    def empty():
        solver._particles(st, 0)

    def noop():
        wp.launch(noop_kernel, dim=(model.n_cells, solver.block_dim), inputs=[noop_out], block_dim=solver.block_dim,
                  device=dev)

    out = {}
    for name, one in (("empty_launch_us", empty), ("noop_launch_us", noop)):
        one()  # loaded outside any capture
        wp.synchronize_device(dev)
        if graph and dev.is_cuda:
            with wp.ScopedCapture(device=dev) as capture:
                for _ in range(n):
                    one()
            wp.capture_launch(capture.graph)  # its first replay untimed
            wp.synchronize_device(dev)
            t0 = time.perf_counter()
            wp.capture_launch(capture.graph)
        else:
            t0 = time.perf_counter()
            for _ in range(n):
                one()
        wp.synchronize_device(dev)
        out[name] = (time.perf_counter() - t0) / n * 1e6
    after = st.particle_q.numpy(), st.particle_qd.numpy(), st.particle_w.numpy()
    out["empty_launch_keeps_state"] = all(np.array_equal(x, y) for x, y in zip(before, after))
    out["boundary_launches"] = int(n)
    return out


@functools.cache
def _noop_kernel():
    """A kernel that does nothing but run its blocks (made once, on first use: this script imports Warp late)."""
    import warp as wp

    @wp.kernel
    def noop(out: wp.array(dtype=wp.int32)):
        c, t = wp.tid()
        if c < 0:  # never: a kernel that does nothing but run its blocks
            out[t] = 1

    return noop


def _timed_closure(model, blocks):
    """The worst case's energy-ledger closure over the timed part (``warpdamp.api.energy_closure``, the ledger's
    integrals counted from the timed part's first row), so that every timing says whether its run kept its
    physics; None where the installed package predates the ledger's slab fold (gpu_run.sh times older
    packages). ``blocks``: the timed part's recorder blocks (``RecordBuffer.numpy``) in order."""
    fold = None
    for block in blocks:
        fold = _closure_fold(model, block, fold)
    return _fold_result(fold)


def _closure_fold(model, block, fold):
    """One recorder block folded into the running closure of the timed part (``fold``: None before the first
    block, or "absent" where the installed package predates ``warpdamp.api.LedgerFold``): the integrals
    (ENERGY_NAMES) are counted from the first block's first row, the stored energies' change from their value
    there, as the run's own check folds its file's slabs."""
    if fold == "absent":
        return fold
    try:
        from warpdamp.api import LedgerFold, block_ledger
        from warpdamp.types import ENERGY_NAMES
    except ImportError:
        return "absent"
    energy = block_ledger(model, *block)[3]
    if fold is None:
        fold = (LedgerFold(model.host["case_kind"], model.moment_feedback),
                {k: energy[k][:, :1].copy() for k in ENERGY_NAMES if k in energy})
    ledger, offset = fold
    ledger.add({k: v - offset[k] if k in offset else v for k, v in energy.items()})
    return fold


def _fold_result(fold):
    if fold is None or fold == "absent":
        return None
    from warpdamp.api import _closure_ratio

    ledger = fold[0]
    closure = _closure_ratio(ledger.bal, ledger.put)
    # a case whose ledger went non-finite (a kernel that lost its physics) reads inf, never hidden by the others
    closure[~ledger.finite] = np.inf
    return float(np.nanmax(closure)) if not np.all(np.isnan(closure)) else None


def _cuda_profiler(on: bool):
    """cuProfilerStart / cuProfilerStop of the CUDA driver (``--profiler-window``): an external profiler started
    with ``--profile-from-start off`` (Nsight Compute, Nsight Systems) then sees the timed part alone."""
    import ctypes

    lib = ctypes.CDLL("libcuda.so.1")
    rc = lib.cuProfilerStart() if on else lib.cuProfilerStop()
    if rc != 0:
        raise RuntimeError(f"cuProfiler{'Start' if on else 'Stop'} returned CUresult {rc}")


def _kernel_trace(path):
    """A started PyTorch profiler of the process's CUDA kernels (CUPTI: Warp's kernels, graph nodes included)
    when ``path`` is given, else None. PyTorch is needed only for this benchmark option."""
    if not path:
        return None
    from torch.profiler import ProfilerActivity, profile

    prof = profile(activities=[ProfilerActivity.CUDA])
    prof.__enter__()
    return prof


def kernel_summary(path, steps):
    """Per kernel name of a chrome trace (``--trace``): launches, total and mean device time; and the span
    from the first kernel's start to the last one's end, against the kernels' busy time."""
    with open(path) as f:
        events = [e for e in json.load(f)["traceEvents"] if e.get("cat") == "kernel"]
    if not events:
        return "no kernels in the trace"
    by = {}
    for e in events:
        n, t = by.get(e["name"], (0, 0.0))
        by[e["name"]] = (n + 1, t + float(e["dur"]))
    start = min(float(e["ts"]) for e in events)
    end = max(float(e["ts"]) + float(e["dur"]) for e in events)
    busy = sum(t for _, t in by.values())
    lines = [f"  kernels over {steps} steps: span {end - start:.0f} us ({(end - start) / steps:.2f} us/step), "
             f"busy {busy:.0f} us ({busy / steps:.2f} us/step), gaps {(end - start - busy) / steps:.2f} us/step"]
    for name, (n, t) in sorted(by.items(), key=lambda kv: -kv[1][1]):
        short = name.split("_cuda_kernel")[0][-60:]
        lines.append(f"    {t / steps:8.2f} us/step  {n:7d} launches  {t / n:8.2f} us each  {short}")
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="cpu")
    p.add_argument("--balls", type=int, default=28, help="balls per cell (paper: 6, 18, 28)")
    p.add_argument("--cases", type=int, default=1, help="independent cases in one launch set")
    p.add_argument("--sim-time", type=float, default=0.002, help="simulated time to time [s]")
    p.add_argument("--settle", type=float, default=0.001, help="settle before the drive starts [s] (a run: 0.05)")
    p.add_argument("--pre-drive", type=float, default=0.0,
                   help="untimed drive before the timed part [s], so that the timed bed is stirred as in a record")
    p.add_argument("--drive-rms", type=float,
                   help="the random drive's RMS [N] (default: the config's, the paper's 10 N; a small one leaves the "
                        "bed seated, its contacts held)")
    p.add_argument("--no-cuda-graph", action="store_true")
    p.add_argument("--coupling", default="stage", choices=("stage", "subcycle"))
    p.add_argument("--subcycle-steps", type=int, default=10)
    p.add_argument("--lanes", type=int, help="threads per particle of the subcycled kernel on CUDA")
    p.add_argument("--min-blocks", type=int, help="resident blocks per SM the subcycled kernel is compiled for")
    p.add_argument("--block-rows", type=int, help="recorder samples per CUDA graph")
    p.add_argument("--contact-precision", default="float64", choices=("float64", "float32"),
                   help="contact law precision of the subcycled kernel")
    p.add_argument("--phase-clocks", action="store_true",
                   help="subcycled runs with the profiling build of the particle kernel: print its cycles per phase")
    p.add_argument("--record-rate", type=float, default=50000.0, help="recorder samples per second [Hz]")
    p.add_argument("--trace", help="write a chrome trace of the timed part's CUDA kernels here (needs PyTorch) "
                   "and print the device time per kernel")
    p.add_argument("--profiler-window", action="store_true",
                   help="call cuProfilerStart / cuProfilerStop around the timed part (for ncu or nsys started with "
                        "--profile-from-start off)")
    p.add_argument("--threads", type=int, default=1,
                   help="CPU threads the subcycled kernel's cells are split over (run.cpu_threads)")
    p.add_argument("--skin", type=float, dest="skin_radii",
                   help="contact-list skin of the subcycled kernel, in radii of the smallest particle (default: the "
                        "solver's)")
    p.add_argument("--list-steps", type=int, help="steps between contact-list rebuilds (default: the solver's)")
    p.add_argument("--json", help="append the result as a JSON line to this file")
    p.add_argument("--boundary", type=int, default=0, metavar="N",
                   help="subcycled runs: also time N launches of the particle kernel with no steps, and N of a kernel "
                        "that does nothing over the same blocks (one CUDA graph each): a launch's cost beyond its "
                        "steps")
    p.add_argument("--layout", choices=("items", "owner"),
                   help="contact layout of the subcycled kernel (default: SolverSubcycle's for the device)")
    p.add_argument("--variants", help="several subcycled runs in one process, LANES:PRECISION:CASES[:LAYOUT[:MINBLOCKS]][,...] "
                   "(e.g. 8:float64:1,4:float32:16:owner,1:float64:16:owner:10); --cases, --lanes, "
                   "--contact-precision and --layout are then ignored, and --min-blocks where MINBLOCKS is given")
    a = p.parse_args(argv)
    if a.profiler_window and not a.device.startswith("cuda"):
        p.error("--profiler-window needs a CUDA device")
    if a.variants:
        for v in a.variants.split(","):
            lanes, prec, cases, *rest = v.split(":")
            _report(a, bench(a.device, a.balls, int(cases), a.sim_time, graph=not a.no_cuda_graph,
                             record_rate=a.record_rate,
                             coupling="subcycle", n_sub=a.subcycle_steps, lanes=int(lanes),
                             min_blocks=int(rest[1]) if len(rest) > 1 else a.min_blocks,
                             block_rows=a.block_rows, contact_precision=prec, settle=a.settle,
                             pre_drive=a.pre_drive, phase_clocks=a.phase_clocks, trace=a.trace,
                             layout=rest[0] if rest and rest[0] else None,
                             profiler_window=a.profiler_window, threads=a.threads,
                             skin_radii=a.skin_radii, list_steps=a.list_steps, drive_rms=a.drive_rms,
                             **({"boundary": a.boundary} if a.boundary else {})))
        return 0
    r = bench(a.device, a.balls, a.cases, a.sim_time, graph=not a.no_cuda_graph, record_rate=a.record_rate,
              coupling=a.coupling,
              n_sub=a.subcycle_steps, lanes=a.lanes, min_blocks=a.min_blocks, block_rows=a.block_rows,
              contact_precision=a.contact_precision, settle=a.settle, pre_drive=a.pre_drive,
              phase_clocks=a.phase_clocks and a.coupling == "subcycle", trace=a.trace, layout=a.layout,
              profiler_window=a.profiler_window, threads=a.threads, skin_radii=a.skin_radii,
              list_steps=a.list_steps, drive_rms=a.drive_rms, **({"boundary": a.boundary} if a.boundary else {}))
    _report(a, r)
    return 0


def _report(a, r):
    print(f"{r['device']}  warp {r['warp']}  {r['cases']} case(s) x {r['cells_per_case']} cells x "
          f"{r['balls_per_cell']} balls = {r['particles']} particles, graph={r['cuda_graph']}, "
          f"coupling={r['coupling']}" + (f" ({r['subcycle_steps']} steps, {r['lanes']} lanes, block {r['block_dim']}, "
             f"min blocks {r['min_blocks']}, {r.get('threads', 1)} CPU threads, contact {r['contact_precision']}, layout {r.get('layout')}, "
             f"skin {r.get('skin_m') or 0:.3g} m, lists every {r.get('list_steps')} steps)" if r["subcycle_steps"] else "") + f", {r['samples_per_graph']} samples per graph")
    print(f"  after {r['settle_s']:.3g} s settle and {r['pre_drive_s']:.3g} s untimed drive "
          f"({r.get('drive_rms_N', 10.0):g} N RMS): "
          f"{r['steps']} steps ({r['simulated_s']:.4g} s simulated) in {r['wall_s']:.3f} s wall: "
          f"{r['us_per_step']:.2f} us/step (blocks: " + ", ".join(f"{b:.3f}" for b in r["block_wall_s"]) + " s)")
    print(f"  particle-steps per second   {r['particle_steps_per_s']:.4g}")
    print(f"  wall s per simulated s      {r['wall_s_per_simulated_s']:.4g}  (40 s record: {r['wall_s_for_40s_record']:.4g} s)")
    print(f"  cases per hour (40 s each)  {r['cases_per_hour_40s']:.4g}")
    if r.get("energy_closure") is not None:
        from warpdamp.api import ENERGY_CLOSURE_LIMIT

        c = r["energy_closure"]
        print(f"  energy ledger closure       {c:.3g} of the work put in (worst case; "
              + ("within" if c <= ENERGY_CLOSURE_LIMIT else "OVER") + f" the {ENERGY_CLOSURE_LIMIT:g} limit)")
    if a.trace:
        print(kernel_summary(a.trace, r["steps"]))
    if "phase_cycles_per_step" in r:
        ph = {k: v for k, v in r["phase_cycles_per_step"].items() if k != "gap [ns]"}
        print("  particle kernel cycles per step: " + ", ".join(
            f"{k} {v:.0f} (worst cell {r['phase_cycles_per_step_worst_cell'][k]:.0f})" for k, v in ph.items()))
        if "gap [ns]" in r["phase_cycles_per_step"]:
            print(f"  a block's exit to its next launch's entry, ns per step: mean over the cells "
                  f"{r['phase_cycles_per_step']['gap [ns]']:.0f}, least "
                  f"{r['phase_cycles_per_step_least_cell']['gap [ns]']:.0f}, most "
                  f"{r['phase_cycles_per_step_worst_cell']['gap [ns]']:.0f}")
    if "timeline_ns" in r:
        print(f"  launch timeline, median ns over {r['timeline_launches']} launches: " + ", ".join(
            f"{k} {v:.0f}" for k, v in r["timeline_ns"].items()) + f"; {r['timeline_last_cells']} distinct cells "
            f"finished last, the most frequent (cell {r['timeline_last_cell']}) "
            f"{100 * r['timeline_last_cell_share']:.0f} % of the launches")
    if "empty_launch_us" in r:
        print(f"  a launch beyond its steps ({r['boundary_launches']} in a row): {r['empty_launch_us']:.2f} us with "
              f"no steps (start, load, write-back; state " + ("unchanged" if r["empty_launch_keeps_state"] else
                                                                  "CHANGED") +
              f"), {r['noop_launch_us']:.2f} us for a kernel that does nothing over the same blocks")
    sys.stdout.flush()
    if a.json:
        with open(a.json, "a") as f:
            f.write(json.dumps(r) + "\n")


if __name__ == "__main__":
    sys.exit(main())
