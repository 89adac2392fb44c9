"""What sets a cell's stage time in the subcycled kernel: each particle's contact candidates (cell mates and
planes within the list skin) and touching contacts, cell by cell and interval by interval, on a driven bed (any
device; the counts are made on the host from the state after every ``--every`` intervals).

    python benchmarks/contact_activity.py --balls 28 --settle 0.05 --pre-drive 0.05 --intervals 100 --every 50

The owner layout's ``lanes`` threads of a particle test one candidate each per loop trip, so a cell's trips a stage
are those of its particle with the most candidates; a warp runs the contact law where any of its lanes touches, so
a cell whose bed is in the air skips it. The script prints the candidates per particle (mean, the most in any
cell), the share of cells whose most loaded particle needs a second trip at ``--lanes``, and the touching contacts
per cell (each pair counted from both sides, planes once): their mean and, per interval, the busiest cell's over
the cells' mean.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def cell_activity(q: np.ndarray, radius: np.ndarray, start: np.ndarray, count: np.ndarray, normals: np.ndarray,
                  offsets: np.ndarray, heave: np.ndarray, tilt: np.ndarray, skin: float) -> dict:
    """Per cell ``c`` (particles ``start[c] .. start[c] + count[c] - 1`` at ``q`` [m] with ``radius`` [m], in the
    cell's frame heaving by ``heave[c]`` [m] and tilted by ``tilt[c]`` [rad] about x; the planes ``normals . x' <=
    offsets`` in its body frame): the candidates of its most loaded particle (cell mates whose surfaces are nearer
    than ``skin``, planes whose gap to the surface is under ``skin``: the kernel's list test), the mean candidates
    per particle, and the touching contacts (overlapping mates counted from both sides, planes once), as arrays
    over the cells."""
    n_cells = len(count)
    most = np.zeros(n_cells, dtype=np.int64)
    mean = np.zeros(n_cells)
    touching = np.zeros(n_cells, dtype=np.int64)
    for c in range(n_cells):
        a, n = int(start[c]), int(count[c])
        if n == 0:
            continue
        x, r = q[a:a + n], radius[a:a + n]
        d = np.linalg.norm(x[:, None] - x[None], axis=2)
        other = ~np.eye(n, dtype=bool)
        mates = ((d < r[:, None] + r[None] + skin) & other).sum(axis=1)
        mates_touch = ((d < r[:, None] + r[None]) & other).sum(axis=1)
        cs, sn = np.cos(tilt[c]), np.sin(tilt[c])
        n_in = np.stack([normals[:, 0], cs * normals[:, 1] - sn * normals[:, 2],
                         sn * normals[:, 1] + cs * normals[:, 2]], axis=1)
        gap = offsets[None] - (x - np.array([0.0, 0.0, heave[c]])) @ n_in.T
        planes = (gap < r[:, None] + skin).sum(axis=1)
        planes_touch = (gap < r[:, None]).sum(axis=1)
        cand = mates + planes
        most[c], mean[c] = cand.max(), cand.mean()
        touching[c] = mates_touch.sum() + planes_touch.sum()
    return {"most_candidates": most, "mean_candidates": mean, "touching": touching}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--device", default="cpu")
    p.add_argument("--balls", type=int, default=28, help="balls per cell (the paper's 80 cells)")
    p.add_argument("--settle", type=float, default=0.05, help="settle time [s]")
    p.add_argument("--pre-drive", type=float, default=0.05, help="driven time before the counts [s]")
    p.add_argument("--intervals", type=int, default=100, help="counts made")
    p.add_argument("--every", type=int, default=50,
                   help="intervals between two counts (a bed's contacts change little within a few intervals)")
    p.add_argument("--subcycle-steps", type=int, default=10, help="particle steps per beam update")
    p.add_argument("--lanes", type=int, default=8, help="threads per particle of the trips' reading")
    p.add_argument("--drive-rms", type=float, help="the random drive's RMS [N] (default: the config's, 10 N)")
    a = p.parse_args(argv)

    import warp as wp

    import warpdamp
    from warpdamp.api import build, settle, static_equilibrium
    from warpdamp.solver import SolverRK4, SolverSubcycle

    wp.config.quiet = True
    n = a.subcycle_steps
    cfg = warpdamp.load_config({"particles": {"per_cell": a.balls},
                                "run": {"device": a.device, "settle_time": a.settle,
                                        "duration": a.pre_drive + a.intervals * a.every * n * 1e-6 + 0.01},
                                **({"drive": {"rms": a.drive_rms}} if a.drive_rms is not None else {})})
    model, _, _ = build(cfg, a.device)
    state = model.state()
    ref = SolverRK4(model)
    settle(model, state, ref, a.settle)
    static_equilibrium(model, state, ref)
    solver = SolverSubcycle(model, n)
    solver.step(state, int(round(a.pre_drive / model.dt)) // n * n)
    h = model.host
    args = (model.particle_radius.numpy(), model.cell_particle_start.numpy(), model.cell_particle_count.numpy(),
            model.plane_normal.numpy(), model.plane_offset.numpy())
    most, mean, touching = [], [], []
    for _ in range(a.intervals):
        solver.step(state, n * a.every)
        mq = state.modal_q.numpy()
        case = h["cell_case"]
        heave = np.einsum("cm,cm->c", h["cell_psi"], mq[case])
        tilt = np.einsum("cm,cm->c", h["cell_dpsi"], mq[case])
        r = cell_activity(state.particle_q.numpy(), *args[:3], *args[3:], heave, tilt, solver.skin)
        most.append(r["most_candidates"])
        mean.append(r["mean_candidates"])
        touching.append(r["touching"])
    most, mean, touching = np.array(most), np.array(mean), np.array(touching, dtype=np.float64)
    trips = np.ceil(most / a.lanes)
    print(f"{model.n_cells} cells x {a.balls} balls, {a.intervals} counts {a.every} intervals of {n} steps apart after "
          f"{a.settle} s settle and {a.pre_drive} s drive ({cfg.data['drive']['rms']:g} N RMS), skin {solver.skin:.3g} m")
    print(f"  candidates per particle: mean {mean.mean():.2f}; the most loaded particle of a cell: median "
          f"{np.median(most):.0f}, largest {most.max()}")
    print(f"  cells needing a second trip at {a.lanes} lanes: {100 * (trips > 1).mean():.2f} % of cell-intervals")
    per = touching.mean(axis=1)
    busiest = np.divide(touching.max(axis=1), per, out=np.full_like(per, np.nan), where=per > 0)
    print(f"  touching contacts per cell: mean {touching.mean():.2f}; per interval the busiest cell over the cells' "
          f"mean: {np.nanmean(busiest):.2f}; cells with none: {100 * (touching == 0).mean():.1f} % of cell-intervals")
    return 0


if __name__ == "__main__":
    sys.exit(main())
