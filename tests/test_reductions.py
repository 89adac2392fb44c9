"""The block reductions of the per-stage solver (kernels.modal, kernels.record) against NumPy sums.

Each kernel is recorded and replayed as :class:`warpdamp.solver.SolverRK4` does (``wp.launch_tiled``
with its ``block_dim``, ``record_cmd=True``) on random inputs: case sizes of 0 to 80 cells and cells of
0 to 45 particles, so that the lanes of a block get unequal shares and some get none. On the CPU a
block has one lane; the ``lanes`` parametrization also runs 32 lanes per block there through Warp's
cooperative CPU blocks (``wp.config.enable_cpu_blocks``), which checks the lane split itself.
"""

import numpy as np
import pytest
import warp as wp

from warpdamp.drive import interpolate_catmull_rom
from warpdamp.kernels.modal import (
    CELL_LOAD_COLUMNS,
    ENERGY_COLUMNS,
    energy_stage,
    eval_cell_kinematics,
    modal_stage,
    reduce_cell_loads,
)
from warpdamp.kernels.record import SAMPLE_COLUMNS, record_sample
from warpdamp.solver import RecordBuffer, SolverRK4

RTOL = 1e-12
N_MODES = 13
CELLS_PER_CASE = (80, 0, 37, 5)  # case 1 is empty; case 3 is a rig case
RIG_CASE = 3
DT = 1.0e-6  # [s]
DRIVE_RATE = 2000.0  # [Hz]


@pytest.fixture(params=["solver", "32 lanes"])
def lanes(request, device):
    """Blocks as the solver launches them, and (on the CPU) with the CUDA lanes per block (32, the recorder's
    256) as cooperative fibers."""
    if request.param == "solver":
        yield
        return
    if not wp.get_device(device).is_cpu:
        pytest.skip("CUDA runs the solver's 32 lanes already")
    old = wp.config.enable_cpu_blocks
    wp.config.enable_cpu_blocks = True
    try:
        yield
    finally:
        wp.config.enable_cpu_blocks = old


def _run(kernel, dim, inputs, outputs, device, block_dim=SolverRK4.block_dim):
    """Record the tiled launch as the solver does and replay it."""
    cmd = wp.launch_tiled(kernel, dim=dim, inputs=inputs, outputs=outputs, block_dim=block_dim,
                          device=device, record_cmd=True)
    cmd.launch()
    wp.synchronize_device(device)


def _close(actual, expected, terms_abs):
    """``actual == expected`` to RTOL of the sum of the terms' magnitudes (so cancellation is no issue)."""
    err = np.abs(np.asarray(actual) - expected)
    rel = err / np.maximum(terms_abs, np.finfo(float).tiny)
    assert np.all(err <= RTOL * terms_abs), f"largest error {rel.max():.3g} of the terms' magnitude"


@pytest.fixture
def layout():
    """Random cell and particle layout: contiguous cells per case, contiguous particles per cell."""
    rng = np.random.default_rng(12)
    ccount = np.array(CELLS_PER_CASE, dtype=np.int32)
    cstart = np.concatenate([[0], np.cumsum(ccount)[:-1]]).astype(np.int32)
    n_cells = int(ccount.sum())
    cell_case = np.repeat(np.arange(len(ccount)), ccount).astype(np.int32)
    pcount = rng.integers(0, 46, n_cells).astype(np.int32)
    pcount[:3] = (0, 45, 32)
    pstart = np.concatenate([[0], np.cumsum(pcount)[:-1]]).astype(np.int32)
    kind = np.zeros(len(ccount), dtype=np.int32)
    kind[RIG_CASE] = 1
    return dict(rng=rng, ccount=ccount, cstart=cstart, n_cells=n_cells, cell_case=cell_case, pcount=pcount,
                pstart=pstart, n_particles=int(pcount.sum()), kind=kind, n_cases=len(ccount))


def _a(x, device, dtype=wp.float64):
    return wp.array(np.asarray(x), dtype=dtype, device=device)


def test_eval_cell_kinematics(layout, lanes, device):
    L, rng = layout, layout["rng"]
    nc, ncase = L["n_cells"], L["n_cases"]
    psi, dpsi = rng.standard_normal((nc, N_MODES)), rng.standard_normal((nc, N_MODES))
    q, qd = rng.standard_normal((ncase, N_MODES)), rng.standard_normal((ncase, N_MODES))
    # rig: (z0, vz, A, omega, theta0, theta_rate, Theta, phi, g_h), no tabulated history
    rig = np.zeros((ncase, 9))
    rig[RIG_CASE] = (1e-3, 2e-2, 3e-4, 2 * np.pi * 50.0, 1e-3, -0.2, 4e-3, 0.7, 0.0)
    step, c_stage = 1234, 0.5
    kin = wp.zeros((nc, 4), dtype=wp.float64, device=device)
    _run(eval_cell_kinematics, [nc],
         [_a(L["cell_case"], device, wp.int32), _a(psi, device), _a(dpsi, device), _a(L["kind"], device, wp.int32),
          _a(rig, device), wp.zeros((ncase, 4), dtype=wp.float64, device=device),
          wp.zeros((ncase, 4), dtype=wp.float64, device=device), wp.float64(1000.0), wp.float64(DT),
          wp.float64(c_stage), _a([step], device, wp.int64), _a(q, device), _a(qd, device)], [kin], device)
    out = kin.numpy()
    beam = L["kind"][L["cell_case"]] == 0
    cq, cqd = q[L["cell_case"]], qd[L["cell_case"]]
    for col, (shape, x) in enumerate(((psi, cq), (dpsi, cq), (psi, cqd), (dpsi, cqd))):
        _close(out[beam, col], np.sum(shape * x, axis=1)[beam], np.sum(np.abs(shape * x), axis=1)[beam])
    t = (step + c_stage) * DT
    z0, vz, amp, om, th0, thr, tha, ph, _ = rig[RIG_CASE]
    ref = (z0 + vz * t + amp * np.sin(om * t), th0 + thr * t + tha * np.sin(om * t + ph),
           vz + amp * om * np.cos(om * t), thr + tha * om * np.cos(om * t + ph))
    np.testing.assert_allclose(out[~beam], np.broadcast_to(ref, out[~beam].shape), rtol=1e-13, atol=0.0)


def test_reduce_cell_loads(layout, lanes, device):
    L, rng = layout, layout["rng"]
    nc, n_p = L["n_cells"], L["n_particles"]
    kin = rng.standard_normal((nc, 4))
    reaction = rng.standard_normal((n_p, 5))
    load = wp.zeros((nc, CELL_LOAD_COLUMNS), dtype=wp.float64, device=device)
    _run(reduce_cell_loads, [nc],
         [_a(L["pstart"], device, wp.int32), _a(L["pcount"], device, wp.int32), _a(kin, device),
          _a(reaction, device)], [load], device)
    out = load.numpy()
    idx = np.repeat(np.arange(nc), L["pcount"])
    ref, mag = np.zeros((nc, 5)), np.zeros((nc, 5))
    np.add.at(ref, idx, reaction)
    np.add.at(mag, idx, np.abs(reaction))
    _close(out[:, :5], ref, mag)
    _close(out[:, 5], ref[:, 0] * kin[:, 2], mag[:, 0] * np.abs(kin[:, 2]))
    _close(out[:, 6], ref[:, 1] * kin[:, 3], mag[:, 1] * np.abs(kin[:, 3]))
    assert np.all(out[L["pcount"] == 0] == 0.0)


@pytest.mark.parametrize("moment_feedback", [0.0, 1.0])
def test_modal_stage(layout, lanes, device, moment_feedback):
    L, rng = layout, layout["rng"]
    nc, ncase = L["n_cells"], L["n_cases"]
    psi, dpsi = rng.standard_normal((nc, N_MODES)), rng.standard_normal((nc, N_MODES))
    omega = rng.uniform(100.0, 5000.0, (ncase, N_MODES))
    zeta = rng.uniform(0.001, 0.05, (ncase, N_MODES))
    mass = rng.uniform(0.1, 2.0, (ncase, N_MODES))
    drive_psi = rng.standard_normal((ncase, N_MODES))
    drive = rng.standard_normal((ncase, 64))
    cell_load = rng.standard_normal((nc, CELL_LOAD_COLUMNS))
    q0, qd0 = rng.standard_normal((ncase, N_MODES)), rng.standard_normal((ncase, N_MODES))
    qs, qds = rng.standard_normal((ncase, N_MODES)), rng.standard_normal((ncase, N_MODES))
    step, stage, c_stage = 5000, 0, 0.0
    arrs = [_a(x, device) for x in (q0, qd0, qs, qds)]
    acc = wp.zeros((ncase, N_MODES, 2), dtype=wp.float64, device=device)
    power = wp.zeros((ncase, N_MODES, 3), dtype=wp.float64, device=device)
    _run(modal_stage, [ncase, N_MODES],
         [_a(L["kind"], device, wp.int32), _a(L["cstart"], device, wp.int32), _a(L["ccount"], device, wp.int32),
          _a(psi, device), _a(dpsi, device), _a(omega, device), _a(zeta, device), _a(mass, device),
          _a(drive_psi, device), _a(drive, device), wp.float64(DRIVE_RATE), wp.float64(moment_feedback),
          wp.float64(DT), wp.float64(c_stage), stage, _a([step], device, wp.int64), _a(cell_load, device)],
         arrs + [acc, power], device)
    t = (step + c_stage) * DT
    fe = np.array([interpolate_catmull_rom(drive[k], DRIVE_RATE, np.array([t]))[0] for k in range(ncase)])
    terms = (psi * cell_load[:, :1] + moment_feedback * dpsi * cell_load[:, 1:2])
    cells, mag = np.zeros((ncase, N_MODES)), np.zeros((ncase, N_MODES))
    np.add.at(cells, L["cell_case"], terms)
    np.add.at(mag, L["cell_case"], np.abs(terms))
    load = drive_psi * fe[:, None] + cells
    two_zo = 2.0 * zeta * omega
    qdd = load / mass - two_zo * qds - omega**2 * qs
    qdd_mag = (np.abs(drive_psi * fe[:, None]) + mag) / mass + np.abs(two_zo * qds) + np.abs(omega**2 * qs)
    beam = L["kind"] == 0
    p = power.numpy()
    np.testing.assert_allclose(p[beam, :, 2], np.broadcast_to(fe[beam, None], (beam.sum(), N_MODES)),
                               rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(p[beam, :, 0], (drive_psi * fe[:, None] * qds)[beam], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(p[beam, :, 1], (two_zo * mass * qds**2)[beam], rtol=1e-13)
    a = acc.numpy()
    _close(a[beam, :, 1], qdd[beam], qdd_mag[beam])  # stage 0: the accumulator holds b qdd, b = 1
    np.testing.assert_array_equal(a[beam, :, 0], qds[beam])
    h = 0.5 * DT
    _close(arrs[3].numpy()[beam], (qd0 + h * qdd)[beam], (np.abs(qd0) + h * qdd_mag)[beam])
    np.testing.assert_allclose(arrs[2].numpy()[beam], (q0 + h * qds)[beam], rtol=1e-15)
    # rig case: powers zero, modal state untouched
    assert np.all(p[~beam] == 0.0) and np.all(a[~beam] == 0.0)
    for arr, ref in zip(arrs, (q0, qd0, qs, qds)):
        np.testing.assert_array_equal(arr.numpy()[~beam], ref[~beam])


@pytest.mark.parametrize("stage", [1, 3])
def test_energy_stage(layout, lanes, device, stage):
    L, rng = layout, layout["rng"]
    nc, ncase = L["n_cells"], L["n_cases"]
    cell_load = rng.standard_normal((nc, CELL_LOAD_COLUMNS))
    power = rng.standard_normal((ncase, N_MODES, 3))
    e0, eacc = rng.standard_normal((ncase, ENERGY_COLUMNS)), rng.standard_normal((ncase, ENERGY_COLUMNS))
    energy, energy_acc, step = _a(e0, device), _a(eacc, device), _a([77], device, wp.int64)
    _run(energy_stage, [ncase],
         [_a(L["cstart"], device, wp.int32), _a(L["ccount"], device, wp.int32), wp.float64(DT), stage,
          _a(cell_load, device), _a(power, device)], [energy, energy_acc, step], device)
    sums, mag = np.zeros((ncase, ENERGY_COLUMNS)), np.zeros((ncase, ENERGY_COLUMNS))
    sums[:, :2], mag[:, :2] = power[:, :, :2].sum(axis=1), np.abs(power[:, :, :2]).sum(axis=1)
    sums[:, 6], mag[:, 6] = power[:, 0, 2], np.abs(power[:, 0, 2])
    cols = [2, 3, 5, 6, 0]  # P_normal, P_friction, P_z, P_moment, F_z -> ledger columns 2, 3, 4, 5, 7
    cs, cm = np.zeros((ncase, 5)), np.zeros((ncase, 5))
    np.add.at(cs, L["cell_case"], cell_load[:, cols])
    np.add.at(cm, L["cell_case"], np.abs(cell_load[:, cols]))
    sums[:, [2, 3, 4, 5, 7]], mag[:, [2, 3, 4, 5, 7]] = cs, cm
    b = 2.0 if stage in (1, 2) else 1.0
    acc_ref, acc_mag = eacc + b * sums, np.abs(eacc) + b * mag
    if stage < 3:
        _close(energy_acc.numpy(), acc_ref, acc_mag)
        np.testing.assert_array_equal(energy.numpy(), e0)
        assert step.numpy()[0] == 77
    else:
        _close(energy.numpy(), e0 + DT / 6.0 * acc_ref, np.abs(e0) + DT / 6.0 * acc_mag)
        assert np.all(energy_acc.numpy() == 0.0)
        assert step.numpy()[0] == 78


def test_record_sample(layout, lanes, device):
    L, rng = layout, layout["rng"]
    nc, ncase, n_p = L["n_cells"], L["n_cases"], L["n_particles"]
    mass = rng.uniform(1e-4, 1e-3, n_p)
    inv_i = 1.0 / rng.uniform(1e-10, 1e-9, n_p)
    q, qd, w = (rng.standard_normal((n_p, 3)) for _ in range(3))
    gravity = np.array([0.1, -0.2, -9.81])
    mq, mqd = rng.standard_normal((ncase, N_MODES)), rng.standard_normal((ncase, N_MODES))
    energy = rng.standard_normal((ncase, ENERGY_COLUMNS))
    cell_load = rng.standard_normal((nc, CELL_LOAD_COLUMNS))
    n_rows, row = 3, 1
    rec_q = wp.zeros((n_rows, ncase, N_MODES), dtype=wp.float64, device=device)
    rec_qd = wp.zeros((n_rows, ncase, N_MODES), dtype=wp.float64, device=device)
    rec_case = wp.zeros((n_rows, ncase, SAMPLE_COLUMNS), dtype=wp.float64, device=device)
    _run(record_sample, [ncase],
         [_a(L["cstart"], device, wp.int32), _a(L["ccount"], device, wp.int32), _a(L["pstart"], device, wp.int32),
          _a(L["pcount"], device, wp.int32), _a(mass, device), _a(inv_i, device), wp.vec3d(*gravity), int(row),
          _a(q, device, wp.vec3d), _a(qd, device, wp.vec3d), _a(w, device, wp.vec3d), _a(mq, device),
          _a(mqd, device), _a(energy, device), _a(cell_load, device)], [rec_q, rec_qd, rec_case], device,
         block_dim=RecordBuffer.block_dim)
    np.testing.assert_array_equal(rec_q.numpy()[row], mq)
    np.testing.assert_array_equal(rec_qd.numpy()[row], mqd)
    out = rec_case.numpy()
    assert np.all(np.delete(out, row, axis=0) == 0.0)
    out = out[row]
    np.testing.assert_array_equal(out[:, :ENERGY_COLUMNS], energy)
    p_case = L["cell_case"][np.repeat(np.arange(nc), L["pcount"])]
    ke_p = 0.5 * mass * np.sum(qd * qd, axis=1) + 0.5 * np.sum(w * w, axis=1) / inv_i
    pe_p = -mass * (q @ gravity)
    ref, mag = np.zeros((ncase, 5)), np.zeros((ncase, 5))
    np.add.at(ref[:, 0], p_case, ke_p)
    np.add.at(mag[:, 0], p_case, np.abs(ke_p))
    np.add.at(ref[:, 1], p_case, pe_p)
    np.add.at(mag[:, 1], p_case, np.abs(pe_p))
    np.add.at(ref[:, 2:], L["cell_case"], cell_load[:, [4, 0, 1]])
    np.add.at(mag[:, 2:], L["cell_case"], np.abs(cell_load[:, [4, 0, 1]]))
    _close(out[:, 8:], ref, mag)
    assert np.all(out[1, 8:] == 0.0)  # the empty case
