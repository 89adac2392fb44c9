"""Where the subcycled kernel's time goes: the particle kernel alone (no beam update), timed as one CUDA
graph of repeated launches from the same particle state, against the contact items it has and the knobs that
change them; prints one line per variant.

    python benchmarks/profile_subcycle.py --device cuda:0 --balls 28
    python benchmarks/profile_subcycle.py --device cpu --balls 6 --settle 0.002 --drive 0.001 --launches 2

States: ``deposited`` (the benchmark's 1 ms settle after the random deposition) and ``stirred`` (``--settle``
under gravity, then ``--drive`` of the random drive through the subcycled coupling, as a record sees it).
Variants: list rebuild every 5 (default), 10 or 1 steps; skins of r/10 (default), r/1000 (about the closed
contacts only) and r/4; r/5 with one rebuild per 10-step interval (the default speed limit); the float32 law; a law without contact arithmetic; zero steps (the launch's fixed cost: load, tile sums, store); an
empty kernel of the same grid (a graph node's own cost); on CUDA the phase clocks of a profiling build (thread
0's cycles per phase of each block: load, list rebuilds, item evaluations, particle sums and advances, write-back,
the close of a case by its last block).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import warp as wp


def items(model, state, skin):
    """Mean per cell of (pair candidates within ``skin``, closed pairs); pairs do not depend on the cell frame."""
    q = state.particle_q.numpy()
    h = model.host
    r = h["particle_radius"]
    pairs, closed = [], []
    for s, n in zip(h["cell_particle_start"], h["cell_particle_count"]):
        x, rr = q[s:s + n], r[s:s + n]
        d = np.linalg.norm(x[:, None] - x[None], axis=2)
        reach = rr[:, None] + rr[None]
        pairs.append(np.sum(np.triu(d < reach + skin, 1)))
        closed.append(np.sum(np.triu(d < reach, 1)))
    return float(np.mean(pairs)), float(np.max(pairs)), float(np.mean(closed))


def _null_law():
    """A contact law that does no contact arithmetic (forces of ~1e-30 N that keep the state's loads live):
    the kernel with it times everything but the law."""
    import types

    tiny = wp.constant(wp.float64(1.0e-30))
    zero = wp.constant(wp.float64(0.0))

    @wp.func
    def pair_contact(pi: wp.vec3d, vi: wp.vec3d, wi: wp.vec3d, ri: wp.float64, mi: wp.float64, pj: wp.vec3d,
                     vj: wp.vec3d, wj: wp.vec3d, rj: wp.float64, mj: wp.float64, kn_factor: wp.float64,
                     alpha: wp.float64, mu: wp.float64, rate: wp.float64):
        return (pj - pi + vi - vj) * (tiny * (ri + rj)), wi * (tiny * mi), wj * (tiny * mj), zero, zero, zero

    @wp.func
    def wall_contact_cs(pi: wp.vec3d, vi: wp.vec3d, wi: wp.vec3d, ri: wp.float64, mi: wp.float64, normal: wp.vec3d,
                        offset: wp.float64, w: wp.float64, cs: wp.float64, sn: wp.float64, wd: wp.float64,
                        thd: wp.float64, kn_factor: wp.float64, alpha: wp.float64, mu: wp.float64, rate: wp.float64):
        f = (normal * (offset + w * cs + sn) + pi + vi) * (tiny * ri)
        return f, wi * (tiny * mi), f[2], f[1] * (wd + thd), zero, zero, zero

    return types.SimpleNamespace(pair_contact=pair_contact, wall_contact_cs=wall_contact_cs)


def _empty_kernel():
    import warp as wp

    def empty(out: wp.array[wp.int32]):
        c, t = wp.tid()
        if c < 0:
            out[0] = t

    return wp.kernel(empty, module="unique")


def _timed(dev, fn, n):
    """Wall seconds of ``n`` calls of ``fn`` (its launches captured as one CUDA graph on the GPU)."""
    import warp as wp

    wp.synchronize_device(dev)
    if dev.is_cuda:
        with wp.ScopedCapture(device=dev) as cap:
            for _ in range(n):
                fn()
    t0 = time.perf_counter()
    if dev.is_cuda:
        wp.capture_launch(cap.graph)
    else:
        for _ in range(n):
            fn()
    wp.synchronize_device(dev)
    return time.perf_counter() - t0


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="cuda:0")
    p.add_argument("--balls", type=int, default=28)
    p.add_argument("--settle", type=float, default=0.05, help="settle of the stirred state [s]")
    p.add_argument("--drive", type=float, default=0.05, help="drive of the stirred state [s]")
    p.add_argument("--launches", type=int, default=50, help="particle launches (of 10 steps) per timing")
    p.add_argument("--lanes", type=int)
    p.add_argument("--json")
    a = p.parse_args(argv)

    import warp as wp

    import warpdamp
    from warpdamp.api import build, settle as settle_fn, static_equilibrium
    from warpdamp.solver import RecordBuffer, SolverRK4, SolverSubcycle

    wp.config.quiet = True
    wp.init()
    dev = wp.get_device(a.device)
    rows = []
    null_law = _null_law()
    # the drive is generated for the configured duration and is zero after it: the duration covers the
    # stirring and the timings
    for name, settle_s, drive_s in (("deposited", 0.001, 0.0), ("stirred", a.settle, a.drive)):
        cfg = warpdamp.load_config({"particles": {"per_cell": a.balls},
                                    "run": {"device": a.device, "duration": drive_s + 0.02, "settle_time": settle_s}})
        model, _, _ = build(cfg, a.device)
        state = model.state()
        settle_fn(model, state, SolverRK4(model, use_graph=False), settle_s)
        static_equilibrium(model, state, SolverRK4(model, use_graph=False))
        r = float(np.min(model.host["particle_radius"]))
        base = SolverSubcycle(model, 10, lanes=a.lanes)
        if drive_s > 0:
            base.step(state, int(round(drive_s / model.dt / 10)) * 10)
        base.initialize(state)
        # the state every variant starts from, and the modal accelerations of the cell predictor of the interval it
        # times (the launches below do not close the interval: the modal state stays)
        q0, qd0, w0 = (x.numpy().copy() for x in (state.particle_q, state.particle_qd, state.particle_w))
        qdd = base.modal_qdd.numpy().copy()
        n_pairs, max_pairs, n_closed = items(model, state, 0.1 * r)
        for label, kw, n_sub in (("default", {}, 10), ("lists every 10 steps", {"list_steps": 10}, 10),
                                 ("lists every step", {"list_steps": 1}, 10), ("skin r/1000", {"skin": 1e-3 * r}, 10),
                                 ("skin r/4", {"skin": 0.25 * r}, 10),
                                 ("skin r/5, lists every 10", {"skin": 0.2 * r, "list_steps": 10}, 10),
                                 ("float32 law", {"contact_precision": "float32"}, 10),
                                 ("no contact law", {"law": null_law}, 10), ("zero steps", {}, 0)):
            s = SolverSubcycle(model, 10, lanes=a.lanes, **kw)
            s.modal_qdd.assign(qdd)

            def reset():
                state.particle_q.assign(q0)
                state.particle_qd.assign(qd0)
                state.particle_w.assign(w0)
                state.sync_stage()

            reset()
            s._particles(state, n_sub)  # load the kernel
            reset()
            wall = _timed(dev, lambda: s._particles(state, n_sub), a.launches)
            per_launch = wall / a.launches * 1e6
            row = {"device": dev.name if dev.is_cuda else "cpu", "warp": wp.__version__, "state": name,
                   "variant": label, "balls": a.balls, "lanes": s.lanes, "block_dim": s.block_dim,
                   "us_per_launch": per_launch, "us_per_step": per_launch / max(n_sub, 1),
                   "pairs_in_skin_mean": n_pairs, "pairs_in_skin_max": max_pairs, "closed_pairs_mean": n_closed,
                   "items_pairs_at_this_skin": items(model, state, s.skin)[0] if kw.get("skin") else n_pairs}
            rows.append(row)
            print(f"{name:9s} {label:24s} lanes {s.lanes:2d} block {s.block_dim:3d}: {per_launch:9.2f} us per launch "
                  f"({row['us_per_step']:.2f} us per step); pairs in skin {row['items_pairs_at_this_skin']:.1f} "
                  f"(r/10: {n_pairs:.1f}, max {max_pairs:.0f}), closed {n_closed:.1f}", flush=True)
        # an empty kernel of the particle kernel's grid: what a graph node costs by itself
        if name == "deposited":
            empty = _empty_kernel()
            out = wp.zeros(1, dtype=wp.int32, device=dev)

            def launch_empty():
                wp.launch(empty, dim=(model.n_cells, base.block_dim), inputs=[out], block_dim=base.block_dim, device=dev)

            launch_empty()
            wall = _timed(dev, launch_empty, a.launches)
            print(f"{'':9s} {'empty kernel':22s} block {base.block_dim:3d}: {wall / a.launches * 1e6:9.2f} us per launch",
                  flush=True)
            rows.append({"state": "", "variant": "empty kernel", "us_per_launch": wall / a.launches * 1e6})
        # the phase clocks: thread 0's cycles per phase of each block (the profiling build of the kernel)
        if dev.is_cuda:
            from warpdamp.kernels.subcycle import CLOCK_PHASES

            s = SolverSubcycle(model, 10, lanes=a.lanes, phase_clocks=True)
            s.modal_qdd.assign(qdd)
            reset()
            s._particles(state, 10)  # load the kernel
            reset()
            s.clock.zero_()
            wall = _timed(dev, lambda: s._particles(state, 10), a.launches)
            ck = s.clock.numpy()[: model.n_cells].astype(np.float64) / a.launches  # cycles per launch per cell
            mean, worst = ck.mean(axis=0), ck.max(axis=0)
            total = CLOCK_PHASES.index("total")
            ghz = mean[total] / (wall / a.launches) * 1e-9  # cycles of the block over the launch's wall
            names = CLOCK_PHASES
            # per launch, or per stage (10 steps x 4 stages); the gap in ns per launch
            per = tuple(40 if n.startswith("stage") else 1 for n in names)
            print(f"{name:9s} phase clocks (10 steps per launch; {wall / a.launches * 1e6:.2f} us per launch; "
                  f"block clock over launch wall {ghz:.3f} GHz):", flush=True)
            for j, label in enumerate(names):
                unit = "ns per launch" if label == "gap [ns]" else f"cycles per {'stage' if per[j] > 1 else 'launch'}"
                print(f"    {label:20s} {mean[j] / per[j]:10.0f} {unit} (worst cell {worst[j] / per[j]:.0f})",
                      flush=True)
            rows.append({"state": name, "variant": "phase clocks", "us_per_launch": wall / a.launches * 1e6,
                         "ghz_block_over_wall": ghz, **{f"cycles_{label}": float(mean[j]) for j, label in enumerate(names)},
                         **{f"worst_{label}": float(worst[j]) for j, label in enumerate(names)}})
        # the whole interval (particles, modal update, ledger, predictor) as the record runs it
        reset()
        base.initialize(state)
        base.step(state, 10 * a.launches)
        reset()
        base.initialize(state)
        wp.synchronize_device(dev)
        t0 = time.perf_counter()
        base.step(state, 10 * a.launches)
        wp.synchronize_device(dev)
        wall = time.perf_counter() - t0
        print(f"{name:9s} {'whole interval':22s} lanes {base.lanes:2d}: {wall / a.launches * 1e6:9.2f} us per interval "
              f"({wall / a.launches / 10 * 1e6:.2f} us per step)", flush=True)
        rows.append({"state": name, "variant": "whole interval", "us_per_step": wall / a.launches / 10 * 1e6})
        # one recorder sample (the evaluation of the state's cell loads, then the sample kernel): the subcycled
        # solver's own kernel against the per-stage chain
        reset()
        base.initialize(state)
        buf = RecordBuffer(model, 1)
        for label, solver in (("sample, subcycled", base), ("sample, per-stage", SolverRK4(model, use_graph=False))):
            buf.sample(solver, state, 0)  # load the kernels
            wall = _timed(dev, lambda: buf.sample(solver, state, 0), a.launches)
            print(f"{name:9s} {label:24s}: {wall / a.launches * 1e6:9.2f} us per sample", flush=True)
            rows.append({"state": name, "variant": label, "us_per_sample": wall / a.launches * 1e6})
    if a.json:
        with open(a.json, "a") as f:
            for row in rows:
                f.write(json.dumps(row) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
