"""float32 or float64 per quantity, by measurement: the same short run in float64 (the reference; the CPU unless --device),
with float32 contact arithmetic (:mod:`warpdamp.kernels.contact_f32`), with the particle state stored
in float32 (positions, velocities and spins rounded to float32 after every step, float64 arithmetic),
and in float64 runs that differ from the reference only by round-off: the contacts summed in the reverse
order, and every initial particle coordinate perturbed by 1e-15 relative (two random sign patterns).
These float64 runs are the chaotic-divergence noise floor any precision change must be compared against.
Prints, per variant, the largest relative differences against the reference of the recorded sensor
accelerations and velocities, the cells' vertical force and the energy ledger columns, how well each
run's ledger closes, and how the acceleration difference grows over the record.

    python benchmarks/precision.py [--per-cell 18 28] [--duration 0.01] [--json out.json]
        [--device cuda:0 --coupling subcycle --variants f64_perturbed f64_perturbed_b f32_contact]

Relative difference of a recorded quantity X: max |X_variant - X_ref| / max |X_ref| over cases,
sensors and samples. Ledger closure: the run's own (``warpdamp.api.energy_closure``: max |drive work - stored
energy change - dissipation - unfed moment work| / max |drive work|).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import tempfile

import numpy as np
import warp as wp

from warpdamp.kernels import contact

#: relative perturbation [-] of every initial particle coordinate (random sign) for a noise-floor run
PERTURBATION = 1e-15
#: sign-pattern seeds of the perturbed float64 runs
PERTURBATION_SEEDS = {"f64_perturbed": 7, "f64_perturbed_b": 8}
#: positions of the filled cells along the beam [m]
CELL_Y = [0.80, 0.82, 0.84, 0.846]
LEDGER = ("drive_work", "modal_damping", "normal_damping", "friction", "cell_heave_work", "cell_moment_work",
          "beam_kinetic", "beam_strain", "particle_kinetic", "particle_potential", "contact_elastic")


@wp.kernel
def round_particle_state_f32(q: wp.array[wp.vec3d], qd: wp.array[wp.vec3d], w: wp.array[wp.vec3d],
                             q_stage: wp.array[wp.vec3d], qd_stage: wp.array[wp.vec3d],
                             w_stage: wp.array[wp.vec3d]):
    """Round positions [m], velocities [m/s] and spins [rad/s] to float32 (state and stage buffers)."""
    i = wp.tid()
    a = q[i]
    b = qd[i]
    c = w[i]
    a = wp.vec3d(wp.float64(wp.float32(a[0])), wp.float64(wp.float32(a[1])), wp.float64(wp.float32(a[2])))
    b = wp.vec3d(wp.float64(wp.float32(b[0])), wp.float64(wp.float32(b[1])), wp.float64(wp.float32(b[2])))
    c = wp.vec3d(wp.float64(wp.float32(c[0])), wp.float64(wp.float32(c[1])), wp.float64(wp.float32(c[2])))
    q[i] = a
    qd[i] = b
    w[i] = c
    q_stage[i] = a
    qd_stage[i] = b
    w_stage[i] = c


@wp.kernel
def eval_particle_forces_reversed(
    # Model:
    particle_cell: wp.array[wp.int32],
    particle_radius: wp.array[wp.float64],
    particle_mass: wp.array[wp.float64],
    cell_case: wp.array[wp.int32],
    cell_particle_start: wp.array[wp.int32],
    cell_particle_count: wp.array[wp.int32],
    plane_normal: wp.array[wp.vec3d],
    plane_offset: wp.array[wp.float64],
    case_contact: wp.array2d[wp.float64],
    friction_rate: wp.float64,
    # State in:
    cell_kin_in: wp.array2d[wp.float64],
    particle_q_in: wp.array[wp.vec3d],
    particle_qd_in: wp.array[wp.vec3d],
    particle_w_in: wp.array[wp.vec3d],
    # State out:
    particle_f_out: wp.array[wp.vec3d],
    particle_t_out: wp.array[wp.vec3d],
    particle_reaction_out: wp.array2d[wp.float64],
):
    """``eval_particle_forces`` in float64 with the contacts summed in the reverse order (walls first,
    then the cell mates from last to first): the same physics, different round-off in every sum."""
    i = wp.tid()
    c = particle_cell[i]
    case = cell_case[c]
    z = wp.float64(0.0)
    f = wp.vec3d(z, z, z)
    tq = wp.vec3d(z, z, z)
    p_normal = z
    p_friction = z
    u_elastic = z
    fz_wall = z
    mx_wall = z
    for kk in range(plane_offset.shape[0]):
        k = plane_offset.shape[0] - 1 - kk
        fc, tc, fz, mx, pn, pf, u = contact.wall_contact(
            particle_q_in[i], particle_qd_in[i], particle_w_in[i], particle_radius[i], particle_mass[i],
            plane_normal[k], plane_offset[k], cell_kin_in[c, 0], cell_kin_in[c, 1], cell_kin_in[c, 2],
            cell_kin_in[c, 3], case_contact[case, 1], case_contact[case, 3], case_contact[case, 5], friction_rate)
        f = f + fc
        tq = tq + tc
        fz_wall = fz_wall + fz
        mx_wall = mx_wall + mx
        p_normal = p_normal + pn
        p_friction = p_friction + pf
        u_elastic = u_elastic + u
    start = cell_particle_start[c]
    count = cell_particle_count[c]
    for kk in range(count):
        j = start + count - 1 - kk
        if j != i:
            fc, tc, _tj, pn, pf, u = contact.pair_contact(
                particle_q_in[i], particle_qd_in[i], particle_w_in[i], particle_radius[i], particle_mass[i],
                particle_q_in[j], particle_qd_in[j], particle_w_in[j], particle_radius[j], particle_mass[j],
                case_contact[case, 0], case_contact[case, 2], case_contact[case, 4], friction_rate)
            f = f + fc
            tq = tq + tc
            p_normal = p_normal + pn
            p_friction = p_friction + pf
            u_elastic = u_elastic + u
    particle_f_out[i] = f
    particle_t_out[i] = tq
    particle_reaction_out[i, 0] = fz_wall
    particle_reaction_out[i, 1] = mx_wall
    particle_reaction_out[i, 2] = p_normal
    particle_reaction_out[i, 3] = p_friction
    particle_reaction_out[i, 4] = u_elastic


def launcher(kernel):
    """A drop-in for ``warpdamp.kernels.contact.launch_particle_forces`` that launches ``kernel``."""

    def launch(model, kin, q, qd, w, f_out, t_out, reaction_out, record_cmd=False):
        if model.n_particles == 0:
            return None
        return wp.launch(kernel, dim=model.n_particles,
                         inputs=[model.particle_cell, model.particle_radius, model.particle_mass, model.cell_case,
                                 model.cell_particle_start, model.cell_particle_count, model.plane_normal,
                                 model.plane_offset, model.case_contact, wp.float64(model.friction_rate), kin, q, qd,
                                 w],
                         outputs=[f_out, t_out, reaction_out], device=model.device, record_cmd=record_cmd)

    return launch


@contextlib.contextmanager
def patched(obj, name, value):
    """Set ``obj.name = value`` for the duration of the block, then restore it."""
    old = getattr(obj, name)
    setattr(obj, name, value)
    try:
        yield
    finally:
        setattr(obj, name, old)


@contextlib.contextmanager
def variant(name: str):
    """The solver as the variant ``name`` needs it: 'f64', 'f32_contact', 'f32_state',
    'f64_reordered' (contacts summed in reverse order), 'f64_perturbed', 'f64_perturbed_b' (initial
    positions perturbed)."""
    import warpdamp.api
    import warpdamp.solver
    from warpdamp.kernels.contact_f32 import launch_particle_forces_f32

    if name == "f64":
        yield
    elif name == "f32_contact":
        with patched(warpdamp.solver, "launch_particle_forces", launch_particle_forces_f32):
            yield
    elif name == "f32_state":
        # the rounding joins the step's recorded launches, which SolverRK4.step and record_block replay
        recorded = warpdamp.solver.SolverRK4._recorded_step

        def recorded_rounded(self, state):
            cached = getattr(state, "_recorded_step", None)
            if cached is not None and cached[0] is self:
                return cached[1]
            m = self.model
            launches = list(recorded(self, state)) + [
                wp.launch(round_particle_state_f32, dim=m.n_particles,
                          inputs=[state.particle_q, state.particle_qd, state.particle_w, state.stage_q,
                                  state.stage_qd, state.stage_w], device=m.device, record_cmd=True)]
            state._recorded_step = (self, launches)
            return launches

        with patched(warpdamp.solver.SolverRK4, "_recorded_step", recorded_rounded):
            yield
    elif name == "f64_reordered":
        with patched(warpdamp.solver, "launch_particle_forces", launcher(eval_particle_forces_reversed)):
            yield
    elif name in PERTURBATION_SEEDS:
        settle = warpdamp.api.settle

        def settle_perturbed(model, state, solver, *args, **kwargs):
            q = state.particle_q.numpy()
            sign = np.random.default_rng(PERTURBATION_SEEDS[name]).choice([-1.0, 1.0], size=q.shape)
            q *= 1.0 + PERTURBATION * sign
            state.particle_q.assign(q)
            state.sync_stage()
            return settle(model, state, solver, *args, **kwargs)

        with patched(warpdamp.api, "settle", settle_perturbed):
            yield
    else:
        raise ValueError(f"unknown variant {name!r}")


#: the variants that only the per-stage coupling has (they patch its force launch or its recorded step)
STAGE_ONLY = ("f32_state", "f64_reordered")


def config(per_cell: int, duration: float, settle_time: float, device: str = "cpu", coupling: str = "stage",
           precision: str = "float64"):
    import warpdamp

    return warpdamp.load_config({
        "cells": {"layout": "list", "positions": CELL_Y},
        "particles": {"per_cell": per_cell},
        "run": {"duration": duration, "settle_time": settle_time, "record_rate": 20000.0, "device": device,
                "coupling": coupling, "contact_precision": precision},
    })


def record(cfg, path: str, name: str) -> dict:
    """Run ``cfg`` as variant ``name``; the recorded arrays (case-first, time-last)."""
    import h5py

    import warpdamp

    with variant(name):
        warpdamp.run(cfg, path, progress=False, overwrite=True)  # its own scratch file
    with h5py.File(path) as f:
        fs = float(f["record"].attrs["sample_rate"])
        v = f["record/sensor_velocity"][...]
        out = {"sensor_acceleration": np.diff(v, axis=-1) * fs, "sensor_velocity": v,
               "cell_force_z": f["cells/force_z"][...]}
        out.update({f"energy/{k}": f["energy"][k][...] for k in f["energy"]})
        out["_status"] = f.attrs["status"]
    return out


def ledger_closure(r: dict) -> float:
    """The worst case's closure of one run's ledger, as the run checks it (``warpdamp.api.energy_closure``; beam
    cases, moment feedback off: the cells' moment work on the particles is unfed)."""
    from warpdamp.api import energy_closure

    e = {k: np.atleast_2d(r[f"energy/{k}"]) for k in LEDGER}
    return float(np.max(energy_closure(e, np.zeros(len(e["drive_work"]), dtype=np.int32), False)))


def rel_diff(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), 1e-300))


def measure(per_cell: int, duration: float, settle_time: float, variants, tmp: str, device: str = "cpu",
            coupling: str = "stage") -> dict:
    """The reference and ``variants`` run and compared. With the subcycled coupling, 'f32_contact' is its own
    float32 law (``run.contact_precision``); the per-stage coupling swaps its force kernel for
    :mod:`warpdamp.kernels.contact_f32`'s."""
    if coupling != "stage":
        bad = [v for v in variants if v in STAGE_ONLY]
        if bad:
            raise SystemExit(f"error: variants {bad} need --coupling stage")
    cfg = config(per_cell, duration, settle_time, device, coupling)
    cfg32 = config(per_cell, duration, settle_time, device, coupling, "float32") if coupling != "stage" else cfg
    runs = {}
    for name in ("f64",) + tuple(variants):
        own32 = name == "f32_contact" and coupling != "stage"
        runs[name] = record(cfg32 if own32 else cfg, os.path.join(tmp, f"{name}_{per_cell}.h5"),
                            "f64" if own32 else name)
    ref = runs["f64"]
    keys = ["sensor_acceleration", "sensor_velocity", "cell_force_z"] + [f"energy/{k}" for k in LEDGER]
    out = {"per_cell": per_cell, "duration_s": duration, "settle_time_s": settle_time, "device": device,
           "coupling": coupling,
           "ledger_closure": {name: ledger_closure(r) for name, r in runs.items()}, "rel_diff": {}}
    n = ref["sensor_acceleration"].shape[-1]
    for name in variants:
        r = runs[name]
        d = {k: rel_diff(r[k], ref[k]) for k in keys}
        # the first tenth of the record: how far the variant had already diverged when the record began
        d["sensor_acceleration_first_tenth"] = rel_diff(r["sensor_acceleration"][..., : max(n // 10, 1)],
                                                        ref["sensor_acceleration"][..., : max(n // 10, 1)])
        # an aggregate: the energy the particles dissipated over the whole run
        diss = [x["energy/normal_damping"][..., -1] + x["energy/friction"][..., -1] for x in (r, ref)]
        d["particle_dissipation_total"] = rel_diff(diss[0], diss[1])
        out["rel_diff"][name] = d
        # growth of the divergence: the acceleration difference up to the end of each tenth of the record
        out.setdefault("sensor_acceleration_growth", {})[name] = [
            rel_diff(r["sensor_acceleration"][..., : max(n * k // 10, 1)],
                     ref["sensor_acceleration"][..., : max(n * k // 10, 1)]) for k in range(1, 11)]
    return out


def print_table(res: dict):
    variants = list(res["rel_diff"])
    floor = [v for v in variants if v.startswith("f64_")]
    if floor:  # the noise floor: the largest difference of the round-off-only float64 runs
        res["rel_diff"]["f64_floor_max"] = {k: max(res["rel_diff"][v][k] for v in floor)
                                            for k in res["rel_diff"][floor[0]]}
        res["ledger_closure"]["f64_floor_max"] = max(res["ledger_closure"][v] for v in floor)
        variants.insert(len(floor), "f64_floor_max")
    print(f"\n{res['per_cell']} balls per cell, {len(CELL_Y)} cells, settle {res['settle_time_s'] * 1e3:g} ms + "
          f"record {res['duration_s'] * 1e3:g} ms, {res['device']}, {res['coupling']} coupling; max relative difference "
          "against float64")
    w = max(len(k) for k in res["rel_diff"][variants[0]]) + 2
    print("quantity".ljust(w) + "".join(v.rjust(16) for v in variants))
    for k in res["rel_diff"][variants[0]]:
        print(k.ljust(w) + "".join(f"{res['rel_diff'][v][k]:16.3g}" for v in variants))
    print("ledger closure".ljust(w) + "".join(f"{res['ledger_closure'][v]:16.3g}" for v in variants)
          + f"   (float64: {res['ledger_closure']['f64']:.3g})")
    print("divergence of sensor_acceleration up to 10 %, 20 %, ... 100 % of the record:")
    for v in res["sensor_acceleration_growth"]:
        print(f"  {v:15s}" + " ".join(f"{x:8.2g}" for x in res["sensor_acceleration_growth"][v]))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--per-cell", type=int, nargs="+", default=[18, 28])
    p.add_argument("--duration", type=float, default=0.01, help="record [s]")
    p.add_argument("--settle-time", type=float, default=0.005, help="settle [s]")
    p.add_argument("--variants", nargs="+",
                   default=["f64_reordered", "f64_perturbed", "f64_perturbed_b", "f32_contact", "f32_state"])
    p.add_argument("--device", default="cpu")
    p.add_argument("--coupling", default="stage", choices=["stage", "subcycle"],
                   help="subcycle: 'f32_contact' is the subcycled kernel's own float32 law")
    p.add_argument("--json")
    a = p.parse_args(argv)
    wp.config.quiet = True
    tmp = tempfile.mkdtemp()
    results = []
    for n in a.per_cell:
        res = measure(n, a.duration, a.settle_time, a.variants, tmp, a.device, a.coupling)
        print_table(res)
        results.append(res)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(results, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
