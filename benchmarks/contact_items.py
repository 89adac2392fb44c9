"""Contact items of the subcycled kernel on a settled fill: per cell, the pairs of cell mates and the
particle-plane candidates within the skin (a tenth of the radius), as the kernel lays them out at a list
rebuild; prints their mean and largest counts against the kernel's capacity.

    python benchmarks/contact_items.py --balls 28 --settle 0.02
    python benchmarks/contact_items.py --balls 28 --settle 0.02 --skins 0.1,0.2,0.25,0.5
    python benchmarks/contact_items.py --balls 28 --settle 0.02 --skins 0.1,0.2 --lanes 8:224,2:64 [--once]

With ``--lanes L:T`` (threads per particle : block threads) it also prints the owner layout's candidate-loop trips
per warp at a stage: particle ``p`` of a cell is served by group ``p % (T / L)``, its ``L`` lanes taking every
``L``-th candidate, and a warp runs the loop as often as its longest group needs (the stage's instructions per warp
are those outside the loop plus the loop body's times these trips; ``benchmarks/sass_stage.py`` counts both).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def _settled_fill(balls: int, settle: float, device: str, seed: int):
    """The default 80-cell patch of ``balls`` per cell after a ``settle`` [s] under gravity: the particle positions
    (n_particles, 3) [m] and the model's host arrays."""
    import warp as wp

    import warpdamp
    from warpdamp.api import build, settle as settle_fn
    from warpdamp.solver import SolverRK4

    wp.config.quiet = True
    cfg = warpdamp.load_config({"particles": {"per_cell": balls},
                                "run": {"duration": 0.01, "settle_time": settle, "seed": seed, "device": device}})
    model, _, _ = build(cfg, device)
    state = model.state()
    settle_fn(model, state, SolverRK4(model), settle)
    return state.particle_q.numpy(), model.host


def count_items(balls: int, settle: float, device: str = "cpu", seed: int = 1):
    """(pairs, planes) within the skin per cell, arrays (n_cells,), of the default 80-cell patch after a
    ``settle`` [s] under gravity (cells at rest, so positions are relative to the cell and planes fixed)."""
    q, h = _settled_fill(balls, settle, device, seed)
    shape, radius = h["shape"], h["particle_radius"]
    skin = 0.1 * float(radius.min())
    pairs, planes = [], []
    for s, n in zip(h["cell_particle_start"], h["cell_particle_count"]):
        x, r = q[s:s + n], radius[s:s + n]
        d = np.linalg.norm(x[:, None] - x[None], axis=2)
        pairs.append(int(np.sum(np.triu(d < r[:, None] + r[None] + skin, 1))))
        gap = shape.offsets[None, :] - x @ shape.normals.T
        planes.append(int(np.sum(gap < r[:, None] + skin)))
    return np.asarray(pairs), np.asarray(planes)


def candidates_per_particle(balls: int, settle: float, skins, device: str = "cpu", seed: int = 1,
                            once: bool = False):
    """The owner layout's list length of every particle of the settled fill (cell mates and planes within the skin),
    for each skin [in radii of the smallest ball]: {skin: array (n_particles,)}. With ``once``, a pair of mates is
    counted for its lower particle only (each pair evaluated once, as the serial CPU kernel does)."""
    q, h = _settled_fill(balls, settle, device, seed)
    shape, radius = h["shape"], h["particle_radius"]
    out = {}
    for frac in skins:
        skin = frac * float(radius.min())
        counts = []
        for s, n in zip(h["cell_particle_start"], h["cell_particle_count"]):
            x, r = q[s:s + n], radius[s:s + n]
            d = np.linalg.norm(x[:, None] - x[None], axis=2)
            np.fill_diagonal(d, np.inf)
            near = d < r[:, None] + r[None] + skin
            gap = shape.offsets[None, :] - x @ shape.normals.T
            counts.append(np.sum(np.triu(near, 1) if once else near, 1) + np.sum(gap < r[:, None] + skin, 1))
        out[frac] = np.concatenate(counts)
    return out


def warp_trips(counts: np.ndarray, lanes: int, threads: int) -> np.ndarray:
    """The owner layout's candidate-loop trips per warp at a stage, for cells whose particles have ``counts``
    candidates each, an array (n_cells, per_cell): particle ``p`` is served by group ``p % (threads // lanes)`` (a
    group serving several particles runs their loops in turn), a lane of a group takes every ``lanes``-th candidate,
    and a warp of ``32 // lanes`` groups loops as often as its longest group. Returns (n_cells, warps per block);
    a warp with no particle has 0 trips."""
    counts = np.asarray(counts)
    if lanes < 1 or lanes > 32 or lanes & (lanes - 1) or threads % 32 or threads < lanes:
        raise ValueError(f"lanes must be a power of two up to 32 and threads a multiple of 32, got {lanes}, {threads}")
    groups = threads // lanes
    per_group = -(-counts // lanes)  # a particle's trips: ceil(candidates / lanes)
    trips = np.zeros((counts.shape[0], groups), dtype=int)
    for p in range(counts.shape[1]):
        trips[:, p % groups] += per_group[:, p]
    return trips.reshape(counts.shape[0], threads // 32, 32 // lanes).max(axis=2)


def main(argv=None):
    from warpdamp.kernels.subcycle import ITEM_CAPACITY

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--balls", type=int, default=28)
    p.add_argument("--settle", type=float, default=0.02, help="settle under gravity [s]")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--device", default="cpu")
    p.add_argument("--skins", help="comma-separated skins in radii (e.g. 0.1,0.2,0.25): print instead each particle's "
                   "candidates (the owner layout's list length) at each, against the 8 lanes of a group")
    p.add_argument("--lanes", help="with --skins: comma-separated LANES:THREADS (e.g. 8:224,2:64): also print the "
                   "owner layout's candidate-loop trips per warp at a stage for each")
    p.add_argument("--once", action="store_true", help="with --skins: count each pair of mates for its lower "
                   "particle only (each pair evaluated once)")
    a = p.parse_args(argv)
    layouts = []
    for item in (a.lanes.split(",") if a.lanes else []):
        lanes, _, threads = item.partition(":")
        layouts.append((int(lanes), int(threads or 32 * max(1, -(-a.balls * int(lanes) // 32)))))
    if a.skins:
        got = candidates_per_particle(a.balls, a.settle, [float(x) for x in a.skins.split(",")], a.device, a.seed,
                                      once=a.once)
        for frac, c in got.items():
            print(f"skin {frac:g} r: candidates per particle mean {c.mean():.2f}, most {c.max()}, above 8 "
                  f"{np.mean(c > 8):.1%} ({len(c)} particles)")
            for lanes, threads in layouts:
                t = warp_trips(c.reshape(-1, a.balls), lanes, threads)
                busy = t[t > 0]
                print(f"  {lanes} lanes, {threads} threads: loop trips per warp mean {busy.mean():.2f}, most "
                      f"{busy.max()}; lanes busy {c.sum() / (32 * busy.sum()):.0%} of the loop's")
        return 0
    pairs, planes = count_items(a.balls, a.settle, a.device, a.seed)
    items = pairs + planes
    print(f"{a.balls} balls per cell, {len(items)} cells, {a.settle:g} s settle: pair items {pairs.mean():.1f} "
          f"(max {pairs.max()}), plane items {planes.mean():.1f} (max {planes.max()}), items {items.mean():.1f} "
          f"(max {items.max()}) of a capacity of {ITEM_CAPACITY}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
