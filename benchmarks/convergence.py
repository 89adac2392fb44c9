"""Convergence of the subcycled coupling against the per-stage RK4 reference on the paper's 60 % case
(18 balls in each of the 80 cells): the same settled fills and the same drive realizations are recorded with
``run.coupling = "stage"`` and with ``"subcycle"`` at several ``subcycle_steps``; the H1 FRFs of the
reference sensor give, per mode, the peak frequency, peak and half-power damping, and the table prints
each scheme's relative differences from the reference.

    python benchmarks/convergence.py --device cuda:0 --duration 4 --block 1 --steps 5,10,20 --seeds 16 --out DIR

Two records of a chaotic granular bed part once their particle trajectories part, however small the
scheme's error, so their FRFs differ by the statistical scatter of the estimate as well. ``--seeds N``
records every scheme as one batch of N cases (fill and drive seeds 1..N, the same N in every scheme, one
launch set each); per mode the table gives the mean over the seeds of each scheme's relative difference
from the reference of the same seed, with its standard error (paired by seed), and the spread of the
reference itself over the seeds (the scatter of one record). ``--reference subcycle1`` takes the subcycled
coupling with one step per interval as the reference of long records (two steps of an argument: that scheme
against the per-stage one on short records, then the longer intervals against it on long ones).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np


def record(device, coupling, n_sub, duration, settle, balls, seeds, path, seed_start=1, record_rate=None):
    import warpdamp

    sweep = {"run.seed": list(range(seed_start, seed_start + seeds))} if seeds > 1 else {}
    run = {"device": device, "duration": duration, "settle_time": settle, "coupling": coupling,
           "subcycle_steps": n_sub, "seed": seed_start}
    if record_rate is not None:  # else the config's default
        run["record_rate"] = record_rate
    cfg = warpdamp.load_config({"particles": {"per_cell": balls}, "sweep": sweep, "run": run})
    t0 = time.perf_counter()
    res = warpdamp.run(cfg, path, progress=False, overwrite=True)  # its own scratch file
    return time.perf_counter() - t0, res.summary


def modes(path, block, bands=None, fmax=1000.0):
    """Per case, per mode ``(f_peak [Hz], |peak| [(m/s^2)/N], zeta_half_power)``: array (n_cases, n_modes, 3).
    The bands come from case 0 of the first file read (then passed in, so every record is read alike)."""
    from warpdamp.post.cli import read_acquisition
    from warpdamp.post.frf import h1
    from warpdamp.post.modal_params import auto_bands, mode_table

    _, force, acc, fs, names = read_acquisition(path)
    out = []
    for k in range(force.shape[0]):
        frf = h1(force[k], acc[k], fs, block_s=block, overlap=0.5)
        H = frf.H[0]
        if bands is None:
            bands = auto_bands(frf.f, H, (max(2 * frf.df, 5.0), fmax))
        rows = mode_table(frf.f, H, bands, kind=frf.kind, fit=False, warn=False)
        out.append([(r.f_peak, abs(r.peak), r.zeta_half_power) for r in rows])
    return bands, np.asarray(out, dtype=float)


def paired(rows, ref):
    """Relative differences from the reference of the same seed: mean over seeds and its standard error,
    arrays (n_modes, 3) each."""
    rel = rows / ref - 1.0
    n = rel.shape[0]
    se = rel.std(axis=0, ddof=1) / np.sqrt(n) if n > 1 else np.full(rel.shape[1:], np.nan)
    return rel.mean(axis=0), se


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="cuda:0")
    p.add_argument("--duration", type=float, default=4.0, help="record [s]")
    p.add_argument("--settle", type=float, default=0.05, help="settle [s]")
    p.add_argument("--block", type=float, default=1.0, help="Welch block [s]")
    p.add_argument("--balls", type=int, default=18)
    p.add_argument("--steps", default="5,10,20", help="subcycle steps to compare")
    p.add_argument("--seeds", type=int, default=1, help="fill/drive seeds, one batch case each, in every scheme")
    p.add_argument("--seed-start", type=int, default=1,
                   help="first fill/drive seed (seeds SEED_START .. SEED_START + SEEDS - 1: studies of several calls "
                        "combine their convergence.json files with --combine)")
    p.add_argument("--combine", nargs="+", metavar="JSON",
                   help="print the table of several convergence.json files of the same schemes and bands, their seeds "
                        "pooled (no records are made)")
    p.add_argument("--fmax", type=float, default=1000.0, help="highest mode frequency read [Hz]")
    p.add_argument("--bands", default=None,
                   help="mode bands 'lo:hi,...' [Hz] (default: found in case 0 of the reference; calls to be pooled by "
                        "--combine must read the same bands)")
    p.add_argument("--record-rate", type=float, default=None,
                   help="recorder sample rate [Hz] of every scheme (its steps a multiple of each --steps: 25000 for 40; "
                        "default: the config's run.record_rate)")
    p.add_argument("--out", default="convergence")
    p.add_argument("--drop-h5", action="store_true", help="delete each record's HDF5 file once it is read")
    p.add_argument("--reference", default="stage", choices=("stage", "subcycle1"),
                   help="the reference record: the per-stage coupling, or the subcycled one with 1 step per interval "
                        "(which tests/test_subcycle.py ties to the per-stage one within 1e-4; several times cheaper "
                        "on the GPU, for long records)")
    a = p.parse_args(argv)
    if a.combine:
        return combine(a.combine)
    os.makedirs(a.out, exist_ok=True)
    ref_run = ("stage", 1) if a.reference == "stage" else ("subcycle", 1)
    runs = [ref_run] + [("subcycle", int(n)) for n in a.steps.split(",") if n and ("subcycle", int(n)) != ref_run]
    table, ref = [], None
    bands = None
    if a.bands:
        from warpdamp.post.cli import parse_bands

        bands = parse_bands(a.bands)
    for coupling, n in runs:
        name = f"{coupling}{n if coupling == 'subcycle' else ''}_seeds{a.seeds}"
        path = os.path.join(a.out, name + ".h5")
        wall, summary = record(a.device, coupling, n, a.duration, a.settle, a.balls, a.seeds, path, a.seed_start,
                               a.record_rate)
        bands, rows = modes(path, a.block, bands, a.fmax)
        if a.drop_h5:
            os.remove(path)
        if ref is None:
            ref = rows
            spread = rows.std(axis=0, ddof=1) / rows.mean(axis=0) if a.seeds > 1 else np.full(rows.shape[1:], np.nan)
        mean, se = paired(rows, ref)
        table.append({"run": name, "wall_s": wall, "record_wall_s": summary.get("record_wall_s"),
                      "modes_per_seed": rows.tolist(), "rel_mean": mean.tolist(), "rel_se": se.tolist()})
        print(f"{name:18s} record {summary.get('record_wall_s', float('nan')):8.1f} s wall", flush=True)
        _print_modes(rows, mean, se)
        # after every scheme, so that a call that runs out of time keeps the records it made
        with open(os.path.join(a.out, "convergence.json"), "w") as f:
            json.dump({"args": vars(a), "bands": [list(b) for b in bands], "runs": table,
                       "reference_scatter": spread.tolist()}, f, indent=1)
    _print_scatter(spread)
    return 0


#: the issue's licence of a faster coupling: its FRF peaks and half-power damping within 1 % of the reference
LICENCE = 0.01


def licence(mean, se, tol=LICENCE):
    """Per mode and quantity (f, peak, zeta), whether the scheme is shown within ``tol`` of the reference: the mean
    relative difference over the seeds plus two of its standard errors inside ``tol`` (bool array (n_modes, 3);
    False where the standard error is not finite, as with one seed)."""
    bound = np.abs(mean) + 2.0 * se
    return np.isfinite(bound) & (bound < tol)


def seeds_needed(mean, se, n, tol=LICENCE):
    """Per mode and quantity, the seeds at which the licence would hold if the mean difference and the per-seed
    scatter (``se * sqrt(n)`` over ``n`` seeds) stayed as they are: ``(2 sigma / (tol - |mean|))^2`` rounded up;
    infinite where ``|mean| >= tol`` (no number of seeds licenses it) or the scatter is not finite."""
    sigma = np.asarray(se, dtype=float) * np.sqrt(n)
    room = tol - np.abs(np.asarray(mean, dtype=float))
    with np.errstate(divide="ignore", invalid="ignore"):
        need = np.ceil((2.0 * sigma / room) ** 2)
    return np.where((room > 0) & np.isfinite(need), need, np.inf)


def _print_modes(rows, mean, se):
    ok = licence(mean, se)
    need = seeds_needed(mean, se, rows.shape[0])
    for k in range(rows.shape[1]):
        f, pk, z = rows[:, k].mean(axis=0)
        d, e = mean[k], se[k]
        mark = ["yes" if v else "no" for v in ok[k]]
        print(f"  mode {k + 1}: f {f:8.2f} Hz ({d[0]:+.2%} +- {e[0]:.2%})  peak {pk:8.3f} ({d[1]:+.2%} +- {e[1]:.2%})"
              f"  zeta {z:.4f} ({d[2]:+.2%} +- {e[2]:.2%})  within {LICENCE:.0%} at 2 SE: f {mark[0]}, peak {mark[1]},"
              f" zeta {mark[2]}", flush=True)
        short = [f"{q} ~{need[k, j]:.0f}" if np.isfinite(need[k, j]) else f"{q} none (its mean is outside)"
                 for j, q in enumerate(("f", "peak", "zeta")) if not ok[k, j] and rows.shape[0] > 1]
        if short:
            print(f"    seeds for the licence at this mean and scatter: {', '.join(short)}", flush=True)


def _print_scatter(spread):
    print("scatter of one reference record over the seeds (relative standard deviation): " +
          "  ".join(f"m{k + 1}: f {s[0]:.2%} peak {s[1]:.2%} zeta {s[2]:.2%}" for k, s in enumerate(spread)))


def combine(paths):
    """The study's table over the seeds of several ``convergence.json`` files (``--seed-start`` calls of the same
    reference, duration, block and bands): each scheme's rows of the files that ran it stacked, paired with the
    reference's of the same file (its first run), so that a later call may run fewer schemes than an earlier one."""
    studies = []
    for path in paths:
        with open(path) as f:
            studies.append(json.load(f))
    first = studies[0]

    def schemes(s):
        return [r["run"].split("_seeds")[0] for r in s["runs"]]

    for s in studies[1:]:
        if schemes(s)[:1] != schemes(first)[:1] or s["bands"] != first["bands"]:
            raise SystemExit(f"combine: the studies differ in their reference scheme or bands ({paths})")
        for key in ("duration", "block", "balls", "reference"):
            if s["args"][key] != first["args"][key]:
                raise SystemExit(f"combine: the studies differ in {key}: {s['args'][key]} / {first['args'][key]}")
    seeds = [(s["args"].get("seed_start", 1), s["args"]["seeds"]) for s in studies]
    starts = sorted(seeds)
    for (a0, n0), (a1, _) in zip(starts, starts[1:]):
        if a1 < a0 + n0:
            raise SystemExit(f"combine: the studies' seeds overlap: {seeds}")
    ref = np.concatenate([np.asarray(s["runs"][0]["modes_per_seed"]) for s in studies])
    print(f"{len(studies)} studies, {ref.shape[0]} seeds ({', '.join(f'{a}..{a + n - 1}' for a, n in seeds)}), "
          f"{first['args']['duration']} s records, {first['args']['block']} s blocks")
    names = []
    for s in studies:
        names += [n for n in schemes(s) if n not in names]
    for name in names:
        have = [s for s in studies if name in schemes(s)]
        rows = np.concatenate([np.asarray(s["runs"][schemes(s).index(name)]["modes_per_seed"]) for s in have])
        ref_j = np.concatenate([np.asarray(s["runs"][0]["modes_per_seed"]) for s in have])
        mean, se = paired(rows, ref_j)
        print(name + (f" ({rows.shape[0]} of the {ref.shape[0]} seeds)" if len(have) < len(studies) else ""))
        _print_modes(rows, mean, se)
    _print_scatter(ref.std(axis=0, ddof=1) / ref.mean(axis=0))
    return 0


if __name__ == "__main__":
    sys.exit(main())
