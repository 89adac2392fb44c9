"""The subcycled coupling's own error in FRF peaks and half-power damping, without the chaos of a driven bed.

A driven granular bed is chaotic: two records of it part within ~15 ms whatever the coupling, so the
FRF comparison of ``benchmarks/convergence.py`` sees the coupling's error only through the scatter of many
seeds. Here the paper's 60 % case (18 balls in each of the 80 cells, its beam updated to the bare-beam
test) is settled once; from that one state each coupling then records the response to an impulse at the
drive point (275 mm) held to modes 1-4 and small enough (``--accel``, peak cell acceleration in g) that the
bed stays seated: a linear, deterministic system. The tip's accelerance is the Fourier transform of that
impulse response (zero-padded; the record long enough for mode 1 to decay, ``--duration``), and its peaks
and half-power damping per mode are compared with the per-stage RK4 reference. A second reference run from
the state perturbed by ``--perturb`` (relative, in the particle positions) gives the floor at which two
runs of one scheme part.

    python benchmarks/coupling_decay.py --duration 2 --steps 10,20 --json decay.json

What it covers: the coupling's phase and amplitude errors in the loads it exchanges with a bed that moves
with the beam (its mass, and its contact and friction damping, linearized). What it does not: the impacts
and lift-off of a bed driven at 10 N, whose share of the 1 % licence is the seed study of ``convergence.py``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def _config(balls, device, friction=None):
    from pathlib import Path

    import warpdamp

    cfg = warpdamp.load_config(str(Path(__file__).resolve().parents[1] / "examples" / "paper_6balls.toml"))
    data = cfg.data
    data["particles"]["per_cell"] = balls
    data["drive"]["type"] = "none"
    data["run"]["device"] = device
    if friction is not None:  # a frictionless bed comes to rest; a regularized-Coulomb one creeps on slopes
        data["contact"]["friction_pp"] = data["contact"]["friction_pw"] = friction
    return warpdamp.load_config(data)


def impulse_response(model, base, solver, impulse_qd, tip_psi, duration, every, perturb=0.0):
    """Tip displacement [m] after the modal velocities ``impulse_qd`` (n_modes,) are set at t = 0 on a copy
    of ``base``, the particles moving with their cells; sampled every ``every`` steps for ``duration`` [s]."""
    from warpdamp.solver import set_particle_state

    h = model.host
    st = model.copy_state(base)
    qd = st.modal_qd.numpy()
    qd[0] += impulse_qd
    st.modal_qd.assign(qd)
    v = np.zeros((model.n_particles, 3))
    v[:, 2] = h["cell_psi"][h["particle_cell"]] @ impulse_qd
    q = st.particle_q.numpy()[: model.n_particles] * (1.0 + perturb)
    set_particle_state(st, q=q if perturb else None, qd=v)
    n = int(round(duration / model.dt / every))
    w = np.zeros(n + 1)
    w[0] = st.modal_q.numpy()[0] @ tip_psi
    for i in range(1, n + 1):
        solver.step(st, every)
        w[i] = st.modal_q.numpy()[0] @ tip_psi
    return w


def accelerance(w, fs, impulse, pad=16):
    """(f [Hz], H [(m/s^2)/N]) of the impulse response ``w`` [m] to ``impulse`` [N s], sampled at ``fs`` [Hz]:
    the zero-padded Fourier transform of the displacement's departure from its start, times -(2 pi f)^2,
    over the impulse (the FRF of the linear system, the record long enough to have decayed)."""
    x = w - w[0]
    n = pad * len(x)
    X = np.fft.rfft(x, n) / fs
    f = np.fft.rfftfreq(n, 1.0 / fs)
    return f, -(2 * np.pi * f) ** 2 * X / impulse


def drive_impulse(model, modal, n_modes, accel_g):
    """(modal velocities [m/s] (n_modes_all,), impulse [N s], tip shape (n_modes_all,), mode bands [Hz]
    (n_modes + 1 edges)): an impulse at the drive point held to the first ``n_modes`` modes, scaled so that the
    largest cell acceleration sum_k omega_k |psi_k(cell)| qd_k is ``accel_g`` [g]."""
    h = model.host
    om, m = h["modal_omega"][0], h["modal_mass"][0]
    unit = np.where(np.arange(len(om)) < n_modes, h["drive_psi"][0] / m, 0.0)
    impulse = accel_g * 9.80665 / float(np.max(np.abs(h["cell_psi"]) @ np.abs(om * unit)))
    tip_psi = np.asarray(modal.shape([0.85])[0])  # location 1Z, the beam tip
    fk = om[:n_modes] / (2 * np.pi)
    edges = np.concatenate([[0.5 * fk[0]], 0.5 * (fk[1:] + fk[:-1]), [fk[-1] + 0.5 * (fk[-1] - fk[-2])]])
    return impulse * unit, impulse, tip_psi, edges


def mode_readings(w, fs, impulse, edges):
    """Per band of ``edges``: (f_peak [Hz], peak [(m/s^2)/N], half-power zeta) of the accelerance of ``w``."""
    from warpdamp.post.modal_params import half_power

    f, H = accelerance(w, fs, impulse)
    return [tuple(half_power(f, H, (edges[k], edges[k + 1]))[:3]) for k in range(len(edges) - 1)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--balls", type=int, default=18)
    ap.add_argument("--steps", default="10,20", help="subcycle_steps values to compare with the reference")
    ap.add_argument("--modes", type=int, default=4, help="modes set moving by the impulse (and compared)")
    ap.add_argument("--duration", type=float, default=2.0, help="impulse response recorded [s]")
    ap.add_argument("--settle", type=float, default=0.05, help="settle time [s]")
    ap.add_argument("--accel", type=float, default=0.02, help="bound on the peak cell acceleration [g]")
    ap.add_argument("--perturb", type=float, default=1e-12, help="relative perturbation of the floor run")
    ap.add_argument("--friction", type=float, help="friction coefficient of every contact (default: the "
                    "paper's); a bed of more than one ball per cell creeps under regularized friction, so "
                    "that a run from a perturbed state parts from the reference (see the floor line)")
    ap.add_argument("--every", type=int, default=40, help="steps between samples (a multiple of every --steps)")
    ap.add_argument("--json", help="write the table here")
    a = ap.parse_args(argv)

    import warp as wp

    wp.config.quiet = True
    from warpdamp.api import build, settle, static_equilibrium
    from warpdamp.solver import SolverRK4, SolverSubcycle

    steps = [int(s) for s in a.steps.split(",") if s]
    if any(a.every % s for s in steps):
        ap.error(f"--every {a.every} must be a multiple of every --steps value")
    config = _config(a.balls, a.device, a.friction)
    model, modal, _ = build(config, a.device)
    ref = SolverRK4(model)
    base = model.state()
    t0 = time.perf_counter()
    settled = settle(model, base, ref, a.settle)
    static_equilibrium(model, base, ref)
    vmax = float(np.max(np.linalg.norm(settled, axis=1))) if model.n_particles else 0.0
    print(f"{model.n_cells} cells x {a.balls} balls settled in {time.perf_counter() - t0:.0f} s", flush=True)
    qd0, impulse, tip_psi, edges = drive_impulse(model, modal, a.modes, a.accel)
    print(f"impulse {impulse:.3e} N s at the drive point, modes 1-{a.modes}; settled bed's fastest ball "
          f"{vmax:.1e} m/s", flush=True)
    fs = 1.0 / (a.every * model.dt)
    schemes = [("stage", ref, 0.0), ("floor", ref, a.perturb)] + [
        (f"subcycle {s}", SolverSubcycle(model, n_sub=s), 0.0) for s in steps]
    table = {}
    for name, solver, perturb in schemes:
        t0 = time.perf_counter()
        w = impulse_response(model, base, solver, qd0, tip_psi, a.duration, a.every, perturb)
        wall = time.perf_counter() - t0
        table[name] = {"wall_s": wall, "modes": [{"mode": k + 1, "f_peak_Hz": fp, "peak": pk, "zeta": z}
                                                 for k, (fp, pk, z) in enumerate(mode_readings(w, fs, impulse, edges))]}
        print(f"{name:12s} {wall:7.0f} s wall  " + "  ".join(
            f"{r['f_peak_Hz']:.3f} Hz {r['peak']:.4g} {r['zeta']:.5f}" for r in table[name]["modes"]), flush=True)
    print("\n| scheme | mode | f | peak | zeta |\n|---|---|---|---|---|")
    r0 = table["stage"]["modes"]
    print("\n".join(f"| stage (reference) | {r['mode']} | {r['f_peak_Hz']:.3f} Hz | {r['peak']:.4g} (m/s^2)/N | "
                    f"{r['zeta']:.5f} |" for r in r0))
    for name in table:
        if name == "stage":
            continue
        for r, q in zip(table[name]["modes"], r0):
            r.update(df_rel=r["f_peak_Hz"] / q["f_peak_Hz"] - 1, dpeak_rel=r["peak"] / q["peak"] - 1,
                     dzeta_rel=r["zeta"] / q["zeta"] - 1)
            print(f"| {name} | {r['mode']} | {100 * r['df_rel']:+.4f} % | {100 * r['dpeak_rel']:+.4f} % | "
                  f"{100 * r['dzeta_rel']:+.4f} % |")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"args": vars(a), "impulse_N_s": impulse, "settle_max_speed_m_s": vmax, "schemes": table},
                      fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
