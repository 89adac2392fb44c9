"""Float32 contact arithmetic (warpdamp.kernels.contact_f32) against the float64 kernels.

Single contacts: the pair and wall contact of random geometries (overlaps log-uniform from 1e-9 m, well
below the ~1e-8 m of a ball resting under gravity, to 1e-5 m; positions ~1e-2 m from the cell centre;
cells heaving, tilted and moving; relative speeds from 1e-6 to 1 m/s on top of a common motion of the
cell of ~0.1 m/s; spins to 300 rad/s) agree with the float64 functions to ``RTOL`` relative, each
quantity measured against the size of the terms it is made of: a force against the elastic force plus
the damping force at the full relative speed (the normal rate ``v_rel . n`` of a sliding contact is a
small difference of terms of size |v_rel|, and a damping force that nearly cancels the elastic one near
separation cannot be asked for a relative accuracy that no rounding of its inputs could give).

Short run: the same short coupled run with float64 and with float32 contact arithmetic agrees in the
recorded sensor accelerations and in every energy ledger column to ``RUN_RTOL`` (measured: ~4e-10 and
~2e-7, see benchmarks/precision.py; float32 storage of the particle positions fails it at ~1e-3).
"""

import h5py
import numpy as np
import pytest
import warp as wp

import reference as ref
import warpdamp
import warpdamp.solver
from warpdamp.geometry import hexagon_cell
from warpdamp.kernels import contact as c64
from warpdamp.kernels import contact_f32 as c32

wp.set_module_options({"enable_backward": False})

RTOL = 1e-5  # single contacts, relative to the size of the terms
RUN_RTOL = 1e-5  # short run: sensor accelerations and energy ledger columns, relative to their largest value
N = 4000  # random contacts of each kind
RATE = 5.0e4  # friction regularisation rate [1/s]
MAT = ref.Materials()
SHAPE = hexagon_cell(0.003, 0.0254)


@wp.kernel
def pair_both(p: wp.array2d[wp.vec3d], r: wp.array2d[wp.float64], m: wp.array2d[wp.float64],
              kn_factor: wp.float64, alpha: wp.float64, mu: wp.float64, rate: wp.float64,
              out64: wp.array2d[wp.float64], out32: wp.array2d[wp.float64]):
    """Pair contact i = 0, j = 1 of each row by both precisions: force, torque, P_n, P_f, U."""
    k = wp.tid()
    for prec in range(2):
        if prec == 0:
            f, t, _tj, pn, pf, u = c64.pair_contact(p[k, 0], p[k, 1], p[k, 2], r[k, 0], m[k, 0], p[k, 3], p[k, 4], p[k, 5],
                                               r[k, 1], m[k, 1], kn_factor, alpha, mu, rate)
        else:
            f, t, _tj, pn, pf, u = c32.pair_contact(p[k, 0], p[k, 1], p[k, 2], r[k, 0], m[k, 0], p[k, 3], p[k, 4], p[k, 5],
                                               r[k, 1], m[k, 1], kn_factor, alpha, mu, rate)
        row = wp.vector(f[0], f[1], f[2], t[0], t[1], t[2], pn, pf, u, length=9, dtype=wp.float64)
        for c in range(9):
            if prec == 0:
                out64[k, c] = row[c]
            else:
                out32[k, c] = row[c]


@wp.kernel
def wall_both(p: wp.array2d[wp.vec3d], s: wp.array2d[wp.float64], kn_factor: wp.float64, alpha: wp.float64,
              mu: wp.float64, rate: wp.float64, out64: wp.array2d[wp.float64], out32: wp.array2d[wp.float64]):
    """Wall contact of each row (p: position, velocity, spin, plane normal; s: r, m, offset, w, theta,
    w_dot, theta_dot) by both precisions: force, torque, F_z, M_x, P_n, P_f, U."""
    k = wp.tid()
    for prec in range(2):
        if prec == 0:
            f, t, fz, mx, pn, pf, u = c64.wall_contact(p[k, 0], p[k, 1], p[k, 2], s[k, 0], s[k, 1], p[k, 3], s[k, 2],
                                                       s[k, 3], s[k, 4], s[k, 5], s[k, 6], kn_factor, alpha, mu, rate)
        else:
            f, t, fz, mx, pn, pf, u = c32.wall_contact(p[k, 0], p[k, 1], p[k, 2], s[k, 0], s[k, 1], p[k, 3], s[k, 2],
                                                       s[k, 3], s[k, 4], s[k, 5], s[k, 6], kn_factor, alpha, mu, rate)
        row = wp.vector(f[0], f[1], f[2], t[0], t[1], t[2], fz, mx, pn, pf, u, length=11, dtype=wp.float64)
        for c in range(11):
            if prec == 0:
                out64[k, c] = row[c]
            else:
                out32[k, c] = row[c]


def _unit(rng, n):
    u = rng.normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def _log_uniform(rng, lo, hi, n):
    return 10.0 ** rng.uniform(np.log10(lo), np.log10(hi), n)


def _pairs(rng, n):
    """Random overlapping pairs: positions (n, 6, 3) = (pi, vi, wi, pj, vj, wj), radii, masses, overlaps."""
    r = rng.uniform(0.9e-3, 1.4e-3, (n, 2))
    m = 1180.0 * 4.0 / 3.0 * np.pi * r**3
    delta = _log_uniform(rng, 1e-9, 1e-5, n)
    pi = rng.uniform(-1.0, 1.0, (n, 3)) * np.array([2e-3, 2e-3, 1.2e-2])
    pj = pi + (r[:, :1] + r[:, 1:] - delta[:, None]) * _unit(rng, n)
    v_cell = 0.1 * _unit(rng, n)
    vi = v_cell + _log_uniform(rng, 1e-6, 1.0, n)[:, None] * _unit(rng, n)
    vj = v_cell + _log_uniform(rng, 1e-6, 1.0, n)[:, None] * _unit(rng, n)
    wi, wj = (_log_uniform(rng, 1e-2, 300.0, n)[:, None] * _unit(rng, n) for _ in range(2))
    return np.stack([pi, vi, wi, pj, vj, wj], axis=1), r, m, delta


def _walls(rng, n):
    """Random particles pressed into a random plane of a heaving, tilted, moving hexagonal cell."""
    r = rng.uniform(0.9e-3, 1.4e-3, n)
    m = 1180.0 * 4.0 / 3.0 * np.pi * r**3
    delta = _log_uniform(rng, 1e-9, 1e-5, n)
    k = rng.integers(len(SHAPE.offsets), size=n)
    nb, off = SHAPE.normals[k], SHAPE.offsets[k]
    lat = rng.uniform(-1.0, 1.0, (n, 3)) * np.array([1.5e-3, 1.5e-3, 1.2e-2])
    xb = lat - np.sum(lat * nb, axis=1, keepdims=True) * nb + (off - r + delta)[:, None] * nb  # body frame
    w, th = rng.uniform(-5e-4, 5e-4, n), rng.uniform(-5e-3, 5e-3, n)
    wd, thd = rng.uniform(-0.2, 0.2, n), rng.uniform(-20.0, 20.0, n)
    p = np.empty((n, 3))
    v = np.empty((n, 3))
    for i in range(n):
        R = ref.rot_x(th[i])
        p[i] = R @ xb[i] + np.array([0.0, 0.0, w[i]])
        arm = p[i] - np.array([0.0, 0.0, w[i]])
        v[i] = np.array([0.0, -thd[i] * arm[2], wd[i] + thd[i] * arm[1]])  # the wall's velocity there
    v += _log_uniform(rng, 1e-6, 1.0, n)[:, None] * _unit(rng, n)
    spin = _log_uniform(rng, 1e-2, 300.0, n)[:, None] * _unit(rng, n)
    s = np.column_stack([r, m, off, w, th, wd, thd])
    return np.stack([p, v, spin, nb], axis=1), s, delta


def _term_scales(delta, v_rel, k, alpha, m_eff, mu):
    """Size of a contact's force terms [N]: the elastic force plus the damping force at the full relative
    speed |v_rel| (the normal rate is a dot product of terms of that size; friction scales with both)."""
    return (k * delta**1.5 + alpha * np.sqrt(m_eff * k) * delta**0.25 * np.linalg.norm(v_rel, axis=1)) * (1.0 + mu)


def _check(name, got, want, scale):
    err = np.abs(got - want)
    worst = int(np.argmax(err / scale))
    assert np.all(err <= RTOL * scale), f"{name}: rel error {err[worst] / scale[worst]:.3g} at row {worst}"
    return float(np.max(err / scale))


def test_pair_contact_f32_matches_f64(device):
    rng = np.random.default_rng(20260314)
    p, r, m, delta = _pairs(rng, N)
    kf = MAT.Es_pp * 4.0 / 3.0
    args = [wp.float64(kf), wp.float64(MAT.alpha_pp), wp.float64(MAT.mu_pp), wp.float64(RATE)]
    o64 = wp.zeros((N, 9), dtype=wp.float64, device=device)
    o32 = wp.zeros((N, 9), dtype=wp.float64, device=device)
    wp.launch(pair_both, dim=N, inputs=[wp.array(p, dtype=wp.vec3d, device=device),
                                        wp.array(r, dtype=wp.float64, device=device),
                                        wp.array(m, dtype=wp.float64, device=device), *args],
              outputs=[o64, o32], device=device)
    a, b = o64.numpy(), o32.numpy()
    # the relative normal speed, from the float64 geometry
    n = (p[:, 3] - p[:, 0]) / np.linalg.norm(p[:, 3] - p[:, 0], axis=1, keepdims=True)
    ai, aj = (r[:, 0] - 0.5 * delta)[:, None], (r[:, 1] - 0.5 * delta)[:, None]
    v_rel = p[:, 1] - p[:, 4] + np.cross(ai * p[:, 2] + aj * p[:, 5], n)
    dd = np.sum(v_rel * n, axis=1)
    k = 4.0 / 3.0 * MAT.Es_pp * np.sqrt(r[:, 0] * r[:, 1] / r.sum(axis=1))
    m_star = m[:, 0] * m[:, 1] / m.sum(axis=1)
    sf = _term_scales(delta, v_rel, k, MAT.alpha_pp, m_star, MAT.mu_pp)
    assert np.mean(np.linalg.norm(a[:, :3], axis=1) > 0.0) > 0.5  # most rows push (the others separate fast)
    assert np.mean(a[:, 6] != 0.0) > 0.5  # and most of them dissipate
    worst = {"force": _check("force", np.linalg.norm(b[:, :3] - a[:, :3], axis=1), 0.0, sf),
             "torque": _check("torque", np.linalg.norm(b[:, 3:6] - a[:, 3:6], axis=1), 0.0, sf * r[:, 0]),
             "p_normal": _check("p_normal", b[:, 6], a[:, 6], sf * np.linalg.norm(v_rel, axis=1)),
             "p_friction": _check("p_friction", b[:, 7], a[:, 7],
                                  sf * np.linalg.norm(v_rel - dd[:, None] * n, axis=1) + 1e-300),
             "elastic": _check("elastic", b[:, 8], a[:, 8], 0.2 * k * delta**2.5)}
    print("pair contact, float32 vs float64, worst relative error:", worst)


def test_wall_contact_f32_matches_f64(device):
    rng = np.random.default_rng(20260315)
    p, s, delta = _walls(rng, N)
    kf = MAT.Es_pw * 4.0 / 3.0
    args = [wp.float64(kf), wp.float64(MAT.alpha_pw), wp.float64(MAT.mu_pw), wp.float64(RATE)]
    o64 = wp.zeros((N, 11), dtype=wp.float64, device=device)
    o32 = wp.zeros((N, 11), dtype=wp.float64, device=device)
    wp.launch(wall_both, dim=N, inputs=[wp.array(p, dtype=wp.vec3d, device=device),
                                        wp.array(s, dtype=wp.float64, device=device), *args],
              outputs=[o64, o32], device=device)
    a, b = o64.numpy(), o32.numpy()
    r, m, th = s[:, 0], s[:, 1], s[:, 4]
    nrm = np.array([ref.rot_x(t) @ nb for t, nb in zip(th, p[:, 3])])
    arm = p[:, 0] - np.column_stack([np.zeros(N), np.zeros(N), s[:, 3]]) - (r - delta)[:, None] * nrm
    v_wall = np.column_stack([np.zeros(N), -s[:, 6] * arm[:, 2], s[:, 5] + s[:, 6] * arm[:, 1]])
    v_rel = p[:, 1] + np.cross((r - delta)[:, None] * p[:, 2], nrm) - v_wall
    dd = np.sum(v_rel * nrm, axis=1)
    k = 4.0 / 3.0 * MAT.Es_pw * np.sqrt(r)
    sf = _term_scales(delta, v_rel, k, MAT.alpha_pw, m, MAT.mu_pw)
    assert np.mean(np.linalg.norm(a[:, :3], axis=1) > 0.0) > 0.5
    lever = np.linalg.norm(arm, axis=1)
    worst = {"force": _check("force", np.linalg.norm(b[:, :3] - a[:, :3], axis=1), 0.0, sf),
             "torque": _check("torque", np.linalg.norm(b[:, 3:6] - a[:, 3:6], axis=1), 0.0, sf * r),
             "cell_fz": _check("cell_fz", b[:, 6], a[:, 6], sf),
             "cell_mx": _check("cell_mx", b[:, 7], a[:, 7], sf * lever),
             "p_normal": _check("p_normal", b[:, 8], a[:, 8], sf * np.linalg.norm(v_rel, axis=1)),
             "p_friction": _check("p_friction", b[:, 9], a[:, 9],
                                  sf * np.linalg.norm(v_rel - dd[:, None] * nrm, axis=1) + 1e-300),
             "elastic": _check("elastic", b[:, 10], a[:, 10], 0.4 * k * delta**2.5)}
    print("wall contact, float32 vs float64, worst relative error:", worst)


def test_resting_contact_relative_error(device):
    """A ball resting under gravity on the floor of a cell moving at 0.1 m/s (overlap ~1e-8 m, almost no
    relative motion): the float32 normal force equals the float64 one to RTOL of itself."""
    r, m = 1.25e-3, 1180.0 * 4.0 / 3.0 * np.pi * 1.25e-3**3
    k = 4.0 / 3.0 * MAT.Es_pw * np.sqrt(r)
    delta = (m * 9.80665 / k) ** (2.0 / 3.0)
    assert 5e-9 < delta < 2e-8
    floor = int(np.argmin(SHAPE.normals[:, 2]))
    off = SHAPE.offsets[floor]
    n_rows = 64
    rng = np.random.default_rng(3)
    x = np.column_stack([rng.uniform(-1e-3, 1e-3, (n_rows, 2)), np.full(n_rows, -(off - r + delta))])
    w = rng.uniform(-5e-4, 5e-4, n_rows)
    wd = 0.1 * np.ones(n_rows)
    p = np.stack([x + np.column_stack([np.zeros((n_rows, 2)), w]),
                  np.column_stack([np.zeros((n_rows, 2)), wd + rng.normal(0.0, 1e-6, n_rows)]),
                  np.zeros((n_rows, 3)), np.tile(SHAPE.normals[floor], (n_rows, 1))], axis=1)
    s = np.column_stack([np.full(n_rows, r), np.full(n_rows, m), np.full(n_rows, off), w, np.zeros(n_rows), wd,
                         np.zeros(n_rows)])
    o64 = wp.zeros((n_rows, 11), dtype=wp.float64, device=device)
    o32 = wp.zeros((n_rows, 11), dtype=wp.float64, device=device)
    wp.launch(wall_both, dim=n_rows, inputs=[wp.array(p, dtype=wp.vec3d, device=device),
                                             wp.array(s, dtype=wp.float64, device=device),
                                             wp.float64(MAT.Es_pw * 4.0 / 3.0), wp.float64(MAT.alpha_pw),
                                             wp.float64(MAT.mu_pw), wp.float64(RATE)], outputs=[o64, o32],
              device=device)
    a, b = o64.numpy(), o32.numpy()
    assert np.all(a[:, 2] > 0.5 * m * 9.80665)  # each ball is held up by the floor
    np.testing.assert_allclose(b[:, 2], a[:, 2], rtol=RTOL)
    np.testing.assert_allclose(b[:, 6], a[:, 6], rtol=RTOL)


def _run(tmp_path, device, name, launcher=None):
    cfg = warpdamp.load_config({
        "cells": {"layout": "list", "positions": [0.80, 0.82, 0.84, 0.846]},
        "particles": {"per_cell": 18},
        "run": {"duration": 0.002, "settle_time": 0.001, "record_rate": 20000.0, "device": device},
    })
    path = tmp_path / f"{name}.h5"
    original = warpdamp.solver.launch_particle_forces
    if launcher is not None:
        warpdamp.solver.launch_particle_forces = launcher
    try:
        warpdamp.run(cfg, str(path), progress=False)
    finally:
        warpdamp.solver.launch_particle_forces = original
    with h5py.File(path) as f:
        fs = float(f["record"].attrs["sample_rate"])
        return {"acc": np.diff(f["record/sensor_velocity"][...], axis=-1) * fs,
                **{k: f["energy"][k][...] for k in f["energy"]}}


def test_short_run_f32_contact_agrees(tmp_path, device):
    """The same 3 ms run (1 ms settling, 2 ms record) with float64 and float32 contact arithmetic: sensor
    accelerations and every ledger column agree to RUN_RTOL of their largest value."""
    from warpdamp.kernels.contact_f32 import launch_particle_forces_f32

    ref64 = _run(tmp_path, device, "f64")
    f32 = _run(tmp_path, device, "f32", launch_particle_forces_f32)
    assert warpdamp.solver.launch_particle_forces is c64.launch_particle_forces  # restored
    diffs = {}
    for k in ref64:
        scale = np.max(np.abs(ref64[k]))
        if scale == 0.0:
            assert np.all(f32[k] == 0.0), k
            continue
        diffs[k] = float(np.max(np.abs(f32[k] - ref64[k])) / scale)
    print("short run, float32 contact vs float64, max rel diff:", diffs)
    assert max(diffs.values()) > 0.0  # the float32 law was in use
    assert np.max(np.abs(ref64["acc"])) > 1.0  # the drive shakes the beam (m/s^2)
    assert ref64["normal_damping"][0, -1] > 0.0 and ref64["friction"][0, -1] > 0.0  # the particles work
    assert set(diffs) >= {"acc", "drive_work", "normal_damping", "friction", "contact_elastic", "particle_kinetic"}
    bad = {k: v for k, v in diffs.items() if v > RUN_RTOL}
    assert not bad, bad


def test_precision_script_measures_the_subcycled_float32_law(tmp_path, device):
    """``benchmarks/precision.py --coupling subcycle``: its 'f32_contact' variant is the subcycled kernel's own
    float32 law (``run.contact_precision``), which differs from float64 (the law was in use) by less than RUN_RTOL
    in the sensor accelerations over a short run from a settled bed; the per-stage-only variants are refused."""
    from paths import benchmark_module

    prec = benchmark_module("precision")
    with pytest.raises(SystemExit, match="need --coupling stage"):
        prec.measure(6, 0.001, 0.001, ["f32_state"], str(tmp_path), device, "subcycle")
    res = prec.measure(6, 0.002, 0.004, ["f32_contact"], str(tmp_path), device, "subcycle")
    d = res["rel_diff"]["f32_contact"]
    print("subcycled float32 law vs float64:", d["sensor_acceleration"], d["particle_dissipation_total"])
    assert res["coupling"] == "subcycle"
    assert 0.0 < d["sensor_acceleration"] < RUN_RTOL
    assert res["ledger_closure"]["f32_contact"] < 1e-2
