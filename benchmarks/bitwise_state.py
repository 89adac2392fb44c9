"""The state after a short driven run of the subcycled kernel on the CPU, for a bitwise A/B of two builds of the
kernel (this checkout against another package on ``PYTHONPATH``): two cells of 18 balls at 0.80 and 0.84 m, settled
1 ms by the per-stage reference, then ``--steps`` steps at 5 steps a beam update, one case or a batch of seeds.

    python benchmarks/bitwise_state.py OUT.npz [--cases 3] [--max-frequency 10000] [--steps 2000]
    PYTHONPATH=/path/to/other/package python benchmarks/bitwise_state.py OTHER.npz [same options]
    python benchmarks/bitwise_state.py --compare OUT.npz OTHER.npz

``--compare`` prints whether every array (particle positions and velocities, modal coordinates and velocities, the
energy ledger) is bitwise equal and exits 1 where one is not. A tool for kernel changes that must not change a bit
(a read path, a handover); it is not a test of the physics.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

_FIELDS = ("particle_q", "particle_qd", "modal_q", "modal_qd", "energy")


def run(out: str, cases: int, max_frequency: float | None, steps: int) -> None:
    import warpdamp
    from warpdamp.api import build, settle
    from warpdamp.solver import SolverRK4, SolverSubcycle

    cfg = {"cells": {"layout": "list", "positions": [0.80, 0.84]}, "particles": {"per_cell": 18},
           "run": {"device": "cpu", "duration": 0.01, "settle_time": 0.001}}
    if cases > 1:
        cfg["sweep"] = {"run.seed": list(range(1, cases + 1))}
    if max_frequency:
        cfg["beam"] = {"max_frequency": max_frequency}
    model, _, _ = build(warpdamp.load_config(cfg), "cpu")
    state = model.state()
    settle(model, state, SolverRK4(model), 0.001)
    SolverSubcycle(model, n_sub=5).step(state, steps)
    np.savez(out, **{name: getattr(state, name).numpy() for name in _FIELDS})
    print(f"{warpdamp.__file__}: {model.n_cases} case(s), {model.n_modes} modes, {steps} steps -> {out}")


def compare(a: str, b: str) -> int:
    x, y = np.load(a), np.load(b)
    same = {name: bool(np.array_equal(x[name], y[name])) for name in _FIELDS}
    for name, eq in same.items():
        if eq:
            print(f"{name}: bitwise equal")
        elif x[name].shape != y[name].shape:
            print(f"{name}: DIFFERENT shapes {x[name].shape} and {y[name].shape}")
        else:
            print(f"{name}: DIFFERENT (max |diff| {np.abs(x[name] - y[name]).max():.3g})")
    return 0 if all(same.values()) else 1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", help="the .npz to write")
    ap.add_argument("--cases", type=int, default=1)
    ap.add_argument("--max-frequency", type=float, default=None, help="the beam's modes up to this [Hz]")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--compare", nargs=2, metavar=("A", "B"))
    args = ap.parse_args(argv)
    if args.compare:
        return compare(*args.compare)
    if not args.out:
        ap.error("give OUT.npz or --compare A B")
    run(args.out, args.cases, args.max_frequency, args.steps)
    return 0


if __name__ == "__main__":
    sys.exit(main())
