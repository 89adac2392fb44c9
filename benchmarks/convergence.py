"""Convergence of the subcycled coupling against the per-stage RK4 reference on the paper's 60 % case
(18 balls in each of the 80 cells): the same settled fill and the same drive realization are recorded with
``run.coupling = "stage"`` and with ``"subcycle"`` at several ``subcycle_steps``; the H1 FRFs of the
reference sensor give, per mode, the peak frequency, peak and half-power damping, and the table prints
each scheme's relative differences from the reference.

    python benchmarks/convergence.py --device cuda:0 --duration 4 --block 1 --steps 5,10,20 --out DIR

Two records of a chaotic granular bed part once their particle trajectories part, however small the
scheme's error, so their FRFs differ by the statistical scatter of the estimate as well; ``--seeds N``
records the reference with N fill/drive seeds, whose spread is that scatter (the noise floor).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np


def record(device, coupling, n_sub, duration, settle, balls, seed, path):
    import warpdamp

    cfg = warpdamp.load_config({"particles": {"per_cell": balls},
                                "run": {"device": device, "duration": duration, "settle_time": settle,
                                        "coupling": coupling, "subcycle_steps": n_sub, "seed": seed}})
    t0 = time.perf_counter()
    res = warpdamp.run(cfg, path, progress=False)
    return time.perf_counter() - t0, res.summary


def modes(path, block, bands=None, fmax=1000.0):
    from warpdamp.post.cli import read_acquisition
    from warpdamp.post.frf import h1
    from warpdamp.post.modal_params import auto_bands, mode_table

    _, force, acc, fs, names = read_acquisition(path)
    frf = h1(force[0], acc[0], fs, block_s=block, overlap=0.5)
    H = frf.H[0]
    if bands is None:
        bands = auto_bands(frf.f, H, (max(2 * frf.df, 5.0), fmax))
    rows = mode_table(frf.f, H, bands, kind=frf.kind, fit=False, warn=False)
    return bands, [(r.f_peak, abs(r.peak), r.zeta_half_power) for r in rows]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="cuda:0")
    p.add_argument("--duration", type=float, default=4.0, help="record [s]")
    p.add_argument("--settle", type=float, default=0.05, help="settle [s]")
    p.add_argument("--block", type=float, default=1.0, help="Welch block [s]")
    p.add_argument("--balls", type=int, default=18)
    p.add_argument("--steps", default="5,10,20", help="subcycle steps to compare")
    p.add_argument("--seeds", type=int, default=1, help="drive/fill seeds for the reference (spread = noise floor)")
    p.add_argument("--out", default="convergence")
    a = p.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    runs = [("stage", 1, s) for s in range(1, a.seeds + 1)] + [("subcycle", int(n), 1) for n in a.steps.split(",") if n]
    table, bands, ref = [], None, None
    for coupling, n, seed in runs:
        name = f"{coupling}{n if coupling == 'subcycle' else ''}_seed{seed}"
        path = os.path.join(a.out, name + ".h5")
        wall, summary = record(a.device, coupling, n, a.duration, a.settle, a.balls, seed, path)
        bands, rows = modes(path, a.block, bands)
        if ref is None:
            ref = rows
        rel = [(fp / r[0] - 1, pk / r[1] - 1, z / r[2] - 1) for (fp, pk, z), r in zip(rows, ref)]
        table.append({"run": name, "wall_s": wall, "record_wall_s": summary.get("record_wall_s"),
                      "modes": rows, "rel_to_reference": rel})
        print(f"{name:18s} record {summary.get('record_wall_s', float('nan')):8.1f} s wall  " +
              "  ".join(f"m{k + 1}: f {fp:7.2f} Hz ({d[0]:+.2%}) peak {pk:6.3f} ({d[1]:+.2%}) "
                        f"zeta {z:.4f} ({d[2]:+.2%})" for k, ((fp, pk, z), d) in enumerate(zip(rows, rel))),
              flush=True)
    with open(os.path.join(a.out, "convergence.json"), "w") as f:
        json.dump({"args": vars(a), "bands": [list(b) for b in bands], "runs": table}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
