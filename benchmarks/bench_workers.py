"""A sweep on the CPU: one batch (one core) against ``warpdamp run --workers N`` (N processes, merged).

    python benchmarks/bench_workers.py [--cases 2] [--workers 2] [--balls 6] [--sim-time 0.05]

Runs the paper's beam with ``--cases`` beds of ``--balls`` per cell in each of its 80 cells (a sweep of
``particles.density``, 1 % apart), subcycled coupling, through the CLI as a user would, and prints the wall time of each whole run (settle, record, merge), the record's wall
seconds per simulated second and the ratio. The datasets of the two results are compared too (they are
equal bit for bit on the CPU). Wall times include each process's start (Warp's import, loading the cached
kernels): a few seconds that a long record makes small.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--balls", type=int, default=6)
    ap.add_argument("--sim-time", type=float, default=0.05, help="record length [s]")
    ap.add_argument("--settle", type=float, default=0.02, help="settle [s]")
    args = ap.parse_args(argv)

    import h5py
    import numpy as np

    import warpdamp

    densities = [1180.0 * (1 + 0.01 * k) for k in range(args.cases)]
    cfg = warpdamp.load_config({"particles": {"per_cell": args.balls}, "sweep": {"particles.density": densities},
                                "run": {"duration": args.sim_time, "settle_time": args.settle, "device": "cpu",
                                        "coupling": "subcycle"}})
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "sweep.toml"
        path.write_text(cfg.to_toml())
        walls, records = {}, {}
        for label, extra in (("one batch", []), (f"--workers {args.workers}", ["--workers", str(args.workers)])):
            out = Path(d) / f"{len(walls)}.h5"
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "warpdamp.cli", "run", str(path), "-o", str(out), "--quiet",
                            *extra], check=True, stdout=subprocess.DEVNULL)
            walls[label] = time.perf_counter() - t0
            with h5py.File(out, "r") as f:
                s = json.loads(f.attrs["summary_json"])
                records[label] = (f["record/modal_q"][()], s)
        (q0, s0), (q1, s1) = records.values()
        rec0 = s0["record_wall_s"]
        rec1 = max(p["record_wall_s"] for p in s1["parts"])
        print(f"{args.cases} cases of {args.balls} balls in each of 80 cells, {args.sim_time:g} s record after a "
              f"{args.settle:g} s settle, CPU, subcycled coupling")
        print(f"{'run':>14} {'whole wall [s]':>15} {'record wall [s]':>16} {'wall s per sim s':>17}")
        for label, rec in (("one batch", rec0), (f"--workers {args.workers}", rec1)):
            print(f"{label:>14} {walls[label]:15.1f} {rec:16.1f} {rec / args.sim_time:17.1f}")
        print(f"speed-up: whole run {walls['one batch'] / walls[f'--workers {args.workers}']:.2f}x, "
              f"record {rec0 / rec1:.2f}x; the records are {'bitwise equal' if np.array_equal(q0, q1) else 'NOT equal'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
