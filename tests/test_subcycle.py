"""The subcycled coupling against the per-stage RK4 reference, and its FOH modal propagator against
the analytic free and forced response of a mode."""

from pathlib import Path

import numpy as np
import pytest

import warpdamp
from warpdamp.api import build, settle, static_equilibrium
from warpdamp.solver import SolverRK4, SolverSubcycle, foh_propagator

from beds import settled_bed


def test_foh_propagator_is_exact_for_a_mode():
    om, ze, h = 2 * np.pi * 50.0, 0.02, 1e-4
    P = foh_propagator(np.array([om]), np.array([ze]), h)[0]
    phi = P[:4].reshape(2, 2)
    wd = om * np.sqrt(1 - ze**2)
    # free decay from q = 1: q(h) = e^{-ze om h}(cos wd h + ze om / wd sin wd h)
    q_free = np.exp(-ze * om * h) * (np.cos(wd * h) + ze * om / wd * np.sin(wd * h))
    assert phi[0, 0] == pytest.approx(q_free, rel=1e-12)
    # constant unit load per mass from rest: q(h) = (1 - free decay) / om^2
    assert P[4] + P[6] == pytest.approx((1 - q_free) / om**2, rel=1e-9)


@pytest.mark.parametrize("steps, rtol", [(10, 1e-5), (40, 2e-4)])
def test_ledger_quadrature_integrates_a_modes_drive_work_and_damping(steps, rtol):
    """The close's quadrature (:func:`ledger_quadrature`: the propagators to the 3 Gauss-Legendre nodes) against an
    adaptive ODE solution of one 6 kHz mode over an interval of 10 and 40 steps (omega T = 0.38 and 1.5) under a
    force linear between its ends: the drive work int f q_d dt and the damping int q_d^2 dt within ``rtol`` (the
    rule's error grows as (omega T)^6); the trapezoid of the ends, which the close used before, misses the work
    here by 115 % and 80 % (the mode turns within the interval)."""
    from scipy.integrate import solve_ivp

    from warpdamp.solver import ledger_quadrature

    om, ze, T = 2 * np.pi * 6000.0, 0.01, steps * 1e-6
    q0, qd0, u0, u1, f0, f1 = 1e-6, 2e-3, 3.0, -5.0, 1.0, -2.0
    Q = ledger_quadrature(np.array([om]), np.array([ze]), T)[0]
    qd = [Q[g, 2] * q0 + Q[g, 3] * qd0 + Q[g, 5] * u0 + Q[g, 7] * u1 for g in range(3)]
    work = T * sum(Q[g, 9] * (f0 + (f1 - f0) * Q[g, 8]) * qd[g] for g in range(3))
    damp = T * sum(Q[g, 9] * qd[g] ** 2 for g in range(3))

    def rhs(t, x):  # q, q_d, and the two integrals
        f = f0 + (f1 - f0) * t / T
        u = u0 + (u1 - u0) * t / T
        return [x[1], u - 2 * ze * om * x[1] - om**2 * x[0], f * x[1], x[1] ** 2]

    ref = solve_ivp(rhs, [0.0, T], [q0, qd0, 0.0, 0.0], rtol=1e-12, atol=1e-20).y[:, -1]
    assert work == pytest.approx(ref[2], rel=rtol, abs=0.0)  # measured 4.2e-7 at 10 steps, 8.5e-5 at 40
    assert damp == pytest.approx(ref[3], rel=rtol, abs=0.0)  # 1.5e-6 at 10 steps
    P = foh_propagator(np.array([om]), np.array([ze]), T)[0]
    qd1 = P[2] * q0 + P[3] * qd0 + P[5] * u0 + P[7] * u1
    assert abs(0.5 * T * (f0 * qd0 + f1 * qd1) / ref[2] - 1) > 0.5


def _run(solver_kind, n_sub=1, steps=3000, device="cpu", layout="items"):
    cfg = warpdamp.load_config({"cells": {"layout": "list", "positions": [0.80, 0.82, 0.84]},
                                "particles": {"per_cell": 6},
                                "run": {"duration": 0.01, "settle_time": 0.002}})
    model, _, _ = build(cfg, device)
    st = model.state()
    ref = SolverRK4(model)
    settle(model, st, ref, 0.002)
    static_equilibrium(model, st, ref)
    solver = ref if solver_kind == "stage" else SolverSubcycle(model, n_sub=n_sub, layout=layout)
    solver.step(st, steps)
    return st.modal_q.numpy().copy(), st.energy.numpy()[0].copy()


@pytest.mark.parametrize("layout", ["items", "owner"])
def test_subcycle_converges_to_the_per_stage_reference(device, layout):
    q_ref, e_ref = _run("stage", device=device)
    scale = np.max(np.abs(q_ref))
    errors = []
    for n in (1, 5, 10):
        q, e = _run("subcycle", n, device=device, layout=layout)
        errors.append(np.max(np.abs(q - q_ref)) / scale)
        # drive work: the subcycled beam update holds the drive linear over an interval (first-order hold), whose
        # work on the beam the close integrates exactly; at 10 steps it is 0.53 % below the per-stage reference's
        # work of the interpolated drive here, 0.13 % at 5 steps (second order); the trapezoid the close used
        # before read 0.2 % closer by its own error
        assert e[0] == pytest.approx(e_ref[0], rel=1e-2)
        assert e[2] + e[3] == pytest.approx(e_ref[2] + e_ref[3], rel=0.1)  # particle dissipation
    assert errors[0] < 1e-4
    assert errors[2] < 2e-3
    assert errors[0] < errors[2]


def test_the_particles_see_the_cells_motion_of_every_stage(device):
    """At one step per beam update the subcycled kernel's particles must follow the per-stage reference, whose cells
    move with the modal state of every RK stage: 18 balls in each of two cells on a beam driven at 50 N RMS, 300
    steps. The particle state's difference from the reference is 5e-5 to 1.3e-4 of its change over the run (the
    predictor's Taylor polynomial against the stages' modal states); a kernel that moved the cell by the first
    stage's heave and tilt at all four stages reads 3e-3 to 6e-3."""
    cfg = {"cells": {"layout": "list", "positions": [0.80, 0.84]}, "particles": {"per_cell": 18},
           "drive": {"rms": 50.0}, "run": {"duration": 0.01, "settle_time": 0.002}}
    model, st = settled_bed(cfg, device)
    a, b = model.copy_state(st), model.copy_state(st)
    SolverRK4(model).step(a, 300)
    SolverSubcycle(model, n_sub=1).step(b, 300)
    for name in ("particle_q", "particle_qd", "particle_w"):
        x, y, x0 = getattr(a, name).numpy(), getattr(b, name).numpy(), getattr(st, name).numpy()
        assert np.max(np.abs(y - x)) < 1e-3 * np.max(np.abs(x - x0)), name


def _settled(per_cell=18, device="cpu"):
    return settled_bed({"cells": {"layout": "list", "positions": [0.80, 0.84]}, "particles": {"per_cell": per_cell},
                        "run": {"duration": 0.01, "settle_time": 0.002}}, device)


def _assert_same_run(a, b, names, device):
    """States ``a`` and ``b`` bitwise equal on the CPU (one lane sums in the same order), within 1e-9 of their
    scale on CUDA (where the lanes split the sums differently)."""
    for name in names:
        x, y = getattr(a, name).numpy(), getattr(b, name).numpy()
        if device == "cpu":
            assert np.array_equal(x, y), name
        else:
            assert np.max(np.abs(x - y)) <= 1e-9 * np.max(np.abs(y)), name


@pytest.mark.parametrize("layout", ["items", "owner"])
def test_contact_lists_miss_no_contact(device, layout):
    """The per-step contact lists with the default skin give the same run as lists holding every cell
    mate and plane (a skin larger than the cell), i.e. the brute-force pair loop: bitwise on the CPU
    (one lane sums in list order, and the extra entries add exact zeros); on CUDA the longer lists
    spread over the lanes differently, so the sums differ in their last bits."""
    model, st = _settled(device=device)
    a, b = model.copy_state(st), model.copy_state(st)
    SolverSubcycle(model, n_sub=5, layout=layout).step(a, 500)
    SolverSubcycle(model, n_sub=5, skin=1.0, layout=layout).step(b, 500)
    _assert_same_run(a, b, ("particle_q", "particle_qd", "particle_w", "modal_q", "energy"), device)


@pytest.mark.parametrize("layout", ["items", "owner"])
def test_contact_list_speed_guard_raises(device, layout):
    """A particle faster than skin / (4 dt) could outrun its contact list: check() must say so."""
    model, st = _settled(6, device)
    solver = SolverSubcycle(model, n_sub=5, skin=1e-6, layout=layout)  # limit 0.25 m/s
    qd = st.particle_qd.numpy()
    qd[0] = (0.0, 0.0, 1.0)
    st.particle_qd.assign(qd)
    st.sync_stage()
    solver.step(st, 5)
    with pytest.raises(RuntimeError, match="contact may have been missed"):
        solver.check()
    model, st = _settled(6, device)
    quiet = SolverSubcycle(model, n_sub=5, layout=layout)
    quiet.step(st, 5)
    quiet.check()


@pytest.mark.parametrize("layout", ["items", "owner"])
def test_contact_item_overflow_raises(device, layout):
    """Lists holding every cell mate and plane of 28 balls (28 x 35 = 980 candidates) overflow the
    kernel's item capacity (the owner layout's lists: 35 candidates each against room for 28): check() must
    say that the record is not valid; the same run with the default skin fits."""
    from warpdamp.kernels.subcycle import ITEM_CAPACITY, MAX_CELL_PARTICLES

    model, st = _settled(28, device)
    assert 28 * (27 + 8) > ITEM_CAPACITY and 27 + 8 > (2 * ITEM_CAPACITY + 2 * MAX_CELL_PARTICLES) // 28
    solver = SolverSubcycle(model, n_sub=5, skin=1.0, layout=layout)
    solver.step(model.copy_state(st), 5)
    with pytest.raises(RuntimeError, match="not valid"):
        solver.check()
    fits = SolverSubcycle(model, n_sub=5, layout=layout)
    fits.step(model.copy_state(st), 5)
    fits.check()


@pytest.mark.parametrize("lanes", [None, 8])
def test_float32_contact_law_in_the_subcycled_kernel(device, lanes):
    """The float32 contact law (kernels/contact_f32.py) in the subcycled kernel: a different compiled law
    (the runs are not bitwise equal) that agrees with float64 over a short run within 1e-5 in the modal
    state and the dissipation ledger (tests/test_precision.py measures the law itself); with the solver's lanes
    (on the CPU one) and with 8 lanes of the owner layout (on the CPU the CUDA block algorithm on fibers)."""
    import warp as wp

    model, st = _settled(device=device)
    a, b = model.copy_state(st), model.copy_state(st)
    saved = wp.config.enable_cpu_blocks
    wp.config.enable_cpu_blocks = lanes is not None
    try:
        s64 = SolverSubcycle(model, n_sub=5, lanes=lanes)
        s32 = SolverSubcycle(model, n_sub=5, lanes=lanes, contact_precision="float32")
        assert s32.layout == "owner" and (s32.block_dim > 1) == (lanes is not None or model.device.is_cuda)
        s64.step(a, 200)
        s32.step(b, 200)
    finally:
        wp.config.enable_cpu_blocks = saved
    qa, qb = a.modal_q.numpy(), b.modal_q.numpy()
    assert not np.array_equal(qa, qb)
    assert np.max(np.abs(qa - qb)) <= 1e-5 * np.max(np.abs(qa))
    ea, eb = a.energy.numpy()[0], b.energy.numpy()[0]
    assert eb[2] + eb[3] == pytest.approx(ea[2] + ea[3], rel=1e-5)
    with pytest.raises(ValueError, match="float64 or float32"):
        SolverSubcycle(model, contact_precision="half")


def test_the_default_lanes_take_one_lane_a_particle_where_two_lanes_would_take_two_waves():
    """``default_lanes`` on a card of 132 SMs (an H100 or H200): 8 lanes for one or two cases of the paper's 80
    cells; in the owner layout 2 while the 64-thread blocks of 28 balls (5 per SM: 660) hold every cell and case
    block (4 and 8 cases: 324 and 648), 1 beyond (16 cases: 1296, one wave at 10 blocks per SM); 4 in the item
    layout; fewer cases at 2 lanes where a cell's 48 particles take 128-thread blocks (2 per SM); 1 on the CPU."""
    from warpdamp.solver import default_lanes

    assert default_lanes(80, 1, 28, "owner", 132) == 8 and default_lanes(160, 2, 28, "owner", 132) == 8
    assert default_lanes(320, 4, 28, "owner", 132) == 2 and default_lanes(640, 8, 28, "owner", 132) == 2
    assert default_lanes(1280, 16, 28, "owner", 132) == 1 and default_lanes(659, 2, 28, "owner", 132) == 1
    assert default_lanes(1280, 16, 28, "items", 132) == 4
    assert default_lanes(240, 3, 48, "owner", 132) == 2 and default_lanes(320, 4, 48, "owner", 132) == 1
    assert default_lanes(80, 1, 28, "owner", 0) == 1


@pytest.mark.parametrize("layout", ["items", "owner"])
@pytest.mark.parametrize("lanes", [1, 4, 8, 16])
def test_cuda_block_algorithm_on_cpu_fibers(lanes, layout):
    """The CUDA path of the subcycled kernel (lane groups per particle, contact items by ballots, one thread
    per item, the lanes' sums per particle, shared cell state, block barriers), run on the CPU as blocks of
    cooperative fibers
    (``wp.config.enable_cpu_blocks``, the intrinsics emulated by a block-wide exchange), against the
    one-lane kernel: the same contacts summed in another order, so equal to round-off."""
    import warp as wp

    model, st = _settled()
    a, b = model.copy_state(st), model.copy_state(st)
    one = SolverSubcycle(model, n_sub=5)
    one.step(a, 100)
    saved = wp.config.enable_cpu_blocks
    wp.config.enable_cpu_blocks = True
    try:
        coop = SolverSubcycle(model, n_sub=5, lanes=lanes, layout=layout)
        assert (coop.lanes, coop.block_dim) == (lanes, -(-18 * lanes // 32) * 32)
        coop.step(b, 100)
        coop.check()
    finally:
        wp.config.enable_cpu_blocks = saved
    assert one.block_dim == 1
    for name in ("particle_q", "particle_qd", "particle_w", "modal_q", "modal_qd", "energy"):
        x, y = getattr(a, name).numpy(), getattr(b, name).numpy()
        assert np.max(np.abs(x - y)) <= 1e-12 * np.max(np.abs(x)), name
    assert np.array_equal(a.step.numpy(), b.step.numpy())


def test_the_close_sums_every_cells_modal_impulse_into_the_exact_modal_update(device):
    """One interval's close against NumPy, on a driven two-cell bed under a beam of 27 modes (the close's two
    reductions of 7 modes, then its loop over the rest) with the cell moments fed back: each cell's impulse on each
    mode, written beside its integrals, is ``psi i_Fz + psi' i_Mx``, and each mode's new state is the first-order
    hold's ``Phi x + Gamma_0 u_0 + Gamma_1 u_1`` of the drive at the interval's ends (Catmull-Rom) plus the cells'
    interval-mean load over the modal mass, to round-off."""
    from warpdamp.drive import interpolate_catmull_rom
    from warpdamp.kernels.subcycle import INTERVAL_COLUMNS

    model, st = settled_bed({"cells": {"layout": "list", "positions": [0.80, 0.84]}, "particles": {"per_cell": 18},
                             "contact": {"moment_feedback": True}, "beam": {"max_frequency": 12000.0},
                             "run": {"duration": 0.01, "settle_time": 0.002}}, device)
    n = model.n_modes
    assert n > 2 * 7 and model.moment_feedback
    sub = SolverSubcycle(model, n_sub=5)
    sub.step(st, 100)  # the bed under the drive
    q0, qd0, k0 = st.modal_q.numpy()[0].copy(), st.modal_qd.numpy()[0].copy(), int(st.step.numpy()[0])
    sub.step(st, 5)  # one interval: one launch and its close
    ci = sub.cell_int.numpy()
    psi, dpsi = model.cell_psi.numpy(), model.cell_dpsi.numpy()
    assert np.all(np.abs(ci[:, 0]) > 0) and np.all(np.abs(ci[:, 1]) > 0)
    impulse = psi * ci[:, :1] + dpsi * ci[:, 1:2]
    np.testing.assert_allclose(ci[:, INTERVAL_COLUMNS:INTERVAL_COLUMNS + n], impulse, rtol=1e-12,
                               atol=1e-14 * np.max(np.abs(impulse)))
    h, dt, interval = model.host, model.dt, 5 * model.dt
    f0, f1 = interpolate_catmull_rom(model.drive_samples.numpy()[0], model.drive_rate,
                                     np.array([k0 * dt, k0 * dt + interval]))
    load = impulse.sum(axis=0) / interval
    u0 = (h["drive_psi"][0] * f0 + load) / h["modal_mass"][0]
    u1 = (h["drive_psi"][0] * f1 + load) / h["modal_mass"][0]
    p = sub.propagator.numpy()[0]
    q1 = p[:, 0] * q0 + p[:, 1] * qd0 + p[:, 4] * u0 + p[:, 6] * u1
    qd1 = p[:, 2] * q0 + p[:, 3] * qd0 + p[:, 5] * u0 + p[:, 7] * u1
    assert int(st.step.numpy()[0]) == k0 + 5
    np.testing.assert_allclose(st.modal_q.numpy()[0], q1, rtol=1e-11, atol=1e-11 * np.max(np.abs(q1)))
    np.testing.assert_allclose(st.modal_qd.numpy()[0], qd1, rtol=1e-11, atol=1e-11 * np.max(np.abs(qd1)))


def test_settle_with_the_particle_kernel_equals_the_per_stage_settle(device):
    """Settling (cells at rest) runs the subcycled particle kernel alone; it must give the per-stage
    solver's settle: bitwise on the CPU (same RK4, same contacts in the same order), to round-off on CUDA."""
    cfg = warpdamp.load_config({"cells": {"layout": "list", "positions": [0.80, 0.84]},
                                "particles": {"per_cell": 18}, "run": {"duration": 0.001, "settle_time": 0.003}})
    out = []
    for fast in (True, False):
        model, _, _ = build(cfg, device)
        st = model.state()
        if not fast:  # a rig case anywhere sends settle to the per-stage solver
            model.host["case_kind"] = model.host["case_kind"] + 1
        settle(model, st, SolverRK4(model), 0.003)
        out.append(st.particle_q.numpy().copy())
    moved = np.max(np.abs(out[0] - build(cfg, device)[0].state().particle_q.numpy()))
    assert moved > 2e-5  # the balls did fall (g t^2 / 2 = 44 um in 3 ms)
    if device == "cpu":
        assert np.array_equal(out[0], out[1])
    else:
        assert np.max(np.abs(out[0] - out[1])) < 1e-9


def test_a_settle_in_short_launches_is_the_settle_in_one(device, monkeypatch):
    """The settle runs in launches of at most ``SETTLE_CHUNK_STEPS`` steps, so that a stop is seen soon; where
    the launches end must not change the bed: bitwise on the CPU, to round-off on CUDA (7 steps a launch, not a
    multiple of the lists' 5, against one launch)."""
    import warpdamp.api as api

    cfg = warpdamp.load_config({"cells": {"layout": "list", "positions": [0.80, 0.84]},
                                "particles": {"per_cell": 18}, "run": {"duration": 0.001, "settle_time": 0.003}})
    out = []
    for cap in (10**9, 7):
        monkeypatch.setattr(api, "SETTLE_CHUNK_STEPS", cap)
        model, _, _ = build(cfg, device)
        st = model.state()
        qd = settle(model, st, SolverRK4(model), 0.003)
        out.append((st.particle_q.numpy().copy(), qd))
    assert np.max(np.abs(out[1][1])) > 0.01  # the balls were moving when it ended
    if device == "cpu":
        assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])
    else:
        assert np.max(np.abs(out[0][0] - out[1][0])) < 1e-9


def _static_shared_bytes(cubin: bytes) -> int:
    """Static shared memory [B] of the kernels of a CUDA cubin: the sizes of its ``.nv.shared.*`` ELF sections."""
    import struct

    assert cubin[:4] == b"\x7fELF" and cubin[4] == 2  # ELF64
    shoff = struct.unpack_from("<Q", cubin, 0x28)[0]
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", cubin, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", cubin, shoff + i * shentsize) for i in range(shnum)]
    names = sections[shstrndx][4]
    total = 0
    for sec in sections:
        start = names + sec[0]
        if cubin[start:cubin.index(b"\0", start)].startswith(b".nv.shared."):
            total += sec[5]
    return total


def _sm90_cubins(kernel, block_dim: int, folder):
    """The cubins of ``kernel``'s module built for sm_90 by NVRTC here (no GPU needed) at blocks of ``block_dim``
    threads, in ``folder``; skips where this Warp build has no CUDA compiler (a build that fails is a failure)."""
    import warp as wp

    saved = kernel.module.options.get("block_dim")
    kernel.module.options["block_dim"] = block_dim
    try:
        wp.compile_aot_module(kernel.module, arch=90, module_dir=str(folder), use_ptx=False)
    except Exception as exc:
        if "build failed" in str(exc):
            raise
        pytest.skip(f"no CUDA compiler in this Warp build: {exc}")
    finally:
        kernel.module.options["block_dim"] = saved
    return list(Path(folder).glob("*.cubin"))


@pytest.mark.parametrize("max_threads,min_blocks,precision,layout",
                         [(32, 1, "float64", "items"), (128, 4, "float64", "items"), (256, 1, "float64", "items"),
                          (512, 1, "float64", "items"), (512, 1, "float32", "items"), (128, 4, "float64", "owner"),
                          (512, 1, "float64", "owner")])
def test_subcycled_kernel_fits_the_static_shared_memory_limit(tmp_path, max_threads, min_blocks, precision, layout):
    """The CUDA kernel keeps the cell state, the contact items and the tile scratch in static shared memory,
    which a block may hold at most 48 KiB of: compiled for sm_90 by NVRTC here (no GPU needed) at the largest
    block of each launch bound the solver picks, its ``.nv.shared`` sections must fit, or every CUDA launch would
    fail (measured at b2db789: 45,632 B at 32 threads to 48,464 B at 512, 688 B under the limit: one more
    double of ``STRIDE`` per particle costs 384 B). The owner layout never touches the item results, whose buffer is
    its own, so it must hold under 24 KiB (about 20.3 kB: ten blocks to an H100 SM's 228 KiB, a 16-case batch of
    1280 cells in one wave), the item layout over 40 kB."""
    from warpdamp.kernels.subcycle import subcycle_particles_kernel

    kernel = subcycle_particles_kernel(max_threads, min_blocks, precision, layout=layout)
    cubins = _sm90_cubins(kernel, max_threads, tmp_path)
    assert len(cubins) == 1
    shared = _static_shared_bytes(cubins[0].read_bytes())
    assert 15_000 < shared <= 48 * 1024
    if layout == "owner":
        assert shared < 24 * 1024
    else:
        assert shared > 40_000


@pytest.mark.parametrize("layout", ["items", "owner"])
def test_recorder_loads_from_the_particle_kernel_equal_the_per_stage_evaluation(device, layout):
    """The subcycled solver's evaluation with thread blocks (one launch of its particle kernel over the contact
    items of the state; on the CPU the CUDA block algorithm on fibers) against the per-stage brute-force
    evaluation of the same driven state: the cells' reaction force, moment and contact elastic energy and the
    cell kinematics, equal to round-off; and its recorder sample (the same launch, whose last block per case
    writes the row), with thread blocks and with one lane, against the per-stage sample (``record_sample``); the
    state itself unchanged."""
    import warp as wp

    from warpdamp.solver import RecordBuffer

    model, st = _settled(device=device)
    saved = wp.config.enable_cpu_blocks
    wp.config.enable_cpu_blocks = True
    rows = RecordBuffer(model, 3)
    try:
        solver = SolverSubcycle(model, n_sub=5, lanes=8, layout=layout)
        assert solver.block_dim > 1
        solver.step(st, 500)  # 0.5 ms of drive: moving cells, the beds on their floors
        before = {k: getattr(st, k).numpy().copy() for k in ("particle_q", "particle_qd", "particle_w", "modal_q")}
        solver.evaluate(st)
        fast = st.cell_load.numpy()[:, [0, 1, 4]].copy(), st.cell_kin.numpy().copy()
        rows.sample(solver, st, 1)
    finally:
        wp.config.enable_cpu_blocks = saved
    one = SolverSubcycle(model, n_sub=5, layout=layout)
    one.initialize(st)
    rows.sample(one, st, 2)
    for k, v in before.items():
        assert np.array_equal(getattr(st, k).numpy(), v), k
    reference = SolverRK4(model)
    rows.sample(reference, st, 0)
    ref = st.cell_load.numpy()[:, [0, 1, 4]], st.cell_kin.numpy()
    assert np.all(np.abs(ref[0][:, 0]) > 0) and np.all(ref[0][:, 2] > 0)  # the beds touch their cells
    assert np.max(np.abs(fast[0] - ref[0]) / np.max(np.abs(ref[0]), axis=0)) < 1e-9
    assert np.array_equal(fast[1], ref[1])
    q, qd, case = rows.numpy(3)
    assert np.all(np.abs(case[0, 0, 8:]) > 0)  # kinetic, potential, elastic energy, force, moment
    for r in (1, 2):
        assert np.array_equal(q[r], q[0]) and np.array_equal(qd[r], qd[0])
        assert np.array_equal(case[r, :, :8], case[0, :, :8])  # the ledger
        np.testing.assert_allclose(case[r, :, 8:], case[0, :, 8:], rtol=1e-9, atol=0)


def _mixed_bed(device):
    """Two cells of 18 balls, cell 0 mixed (three balls 40 % heavier, three 3 % smaller), settled: the model, its
    state and the per-stage solver."""
    cfg = warpdamp.load_config({"cells": {"layout": "list", "positions": [0.80, 0.84]},
                                "particles": {"per_cell": 18},
                                "run": {"duration": 0.01, "settle_time": 0.002}})
    model, _, _ = build(cfg, device)
    start = model.host["cell_particle_start"][0]
    m, r = model.particle_mass.numpy(), model.particle_radius.numpy()
    m[start + 1:start + 13:4] *= 1.4
    r[start + 3:start + 15:4] *= 0.97  # smaller: no new overlaps where the builder placed them
    model.particle_mass.assign(m)
    model.particle_radius.assign(r)
    st = model.state()
    ref = SolverRK4(model)
    settle(model, st, ref, 0.002)
    static_equilibrium(model, st, ref)
    return model, st, ref


def test_the_one_thread_kernel_takes_a_mixed_cells_own_law_constants_too():
    """The CPU's one-thread blocks (each pair once) check a cell's radii and masses themselves: on the mixed bed of
    the test below, 150 driven steps of them and of the CUDA block algorithm on fibers (checked there against the
    per-stage brute force) agree to round-off in the particles' velocities (the first ball's constants for cell
    0's contacts would part them by ~1e-3)."""
    import warp as wp

    model, st, _ = _mixed_bed("cpu")
    a, b = model.copy_state(st), model.copy_state(st)
    one = SolverSubcycle(model, n_sub=5)
    assert one.serial
    one.step(a, 150)
    saved = wp.config.enable_cpu_blocks
    wp.config.enable_cpu_blocks = True
    try:
        SolverSubcycle(model, n_sub=5, lanes=8, layout="owner").step(b, 150)
    finally:
        wp.config.enable_cpu_blocks = saved
    x, y = a.particle_qd.numpy(), b.particle_qd.numpy()
    assert np.max(np.abs(x - st.particle_qd.numpy())) > 1e-4  # the beds moved
    assert np.max(np.abs(x - y)) <= 1e-9 * np.max(np.abs(x))


@pytest.mark.parametrize("precision,rtol", [("float64", 1e-9), ("float32", 1e-5)])
def test_cells_of_mixed_particles_take_each_contacts_own_law_constants(device, precision, rtol):
    """A cell whose particles are all of one radius and mass takes its contact laws' stiffness and damping from
    constants made once a launch; a cell of mixed particles takes each contact's own. Cell 0 here is mixed (three
    balls 40 % heavier, three 3 % smaller, settled so), cell 1 stays uniform: the owner layout's evaluation with
    thread blocks (on the CPU the CUDA block algorithm on fibers) of a driven state against the per-stage brute
    force of the same state gives both cells' reaction force, moment and contact energy to round-off (float64) or
    to the float32 law's rounding (cell 0's first ball's constants used for all its contacts: 0.6 % off)."""
    import warp as wp

    model, st, ref = _mixed_bed(device)
    saved = wp.config.enable_cpu_blocks
    wp.config.enable_cpu_blocks = True
    try:
        solver = SolverSubcycle(model, n_sub=5, lanes=8, layout="owner", contact_precision=precision)
        assert solver.block_dim > 1
        solver.step(st, 150)  # 0.15 ms of drive: the beds move with their cells (both on their floors then)
        solver.evaluate(st)
        fast = st.cell_load.numpy()[: model.n_cells, [0, 1, 4]].copy()
    finally:
        wp.config.enable_cpu_blocks = saved
    ref.evaluate(st)
    slow = st.cell_load.numpy()[: model.n_cells, [0, 1, 4]]
    assert np.all(np.abs(slow[:, 0]) > 0) and np.all(slow[:, 2] > 0)  # both beds touch their cells
    print("mixed cells, kernel vs brute force:", np.max(np.abs(fast - slow) / np.max(np.abs(slow), axis=0)))
    assert np.max(np.abs(fast - slow) / np.max(np.abs(slow), axis=0)) < rtol


def test_cell_tilt_by_the_angle_sum_equals_cos_and_sin(device):
    """The particle kernel's cos and sin of the cell tilt ``th0 + d`` from those of ``th0`` (the angle sum with
    the series of ``d``, or directly for ``|d| >= 0.01``) against NumPy's, for tilts up to 0.3 rad and steps
    across the switch: within a few units in the last place (CUDA's cos and sin are within 2 ulp)."""
    import warp as wp

    from warpdamp.kernels.subcycle import _tilt

    @wp.kernel
    def tilt(th0: wp.array[wp.float64], d: wp.array[wp.float64], out: wp.array2d[wp.float64]):
        i = wp.tid()
        c, s = _tilt(wp.cos(th0[i]), wp.sin(th0[i]), th0[i], d[i])
        out[i, 0] = c
        out[i, 1] = s

    rng = np.random.default_rng(3)
    th0 = rng.uniform(-0.3, 0.3, 400)
    d = np.concatenate([rng.uniform(-1e-4, 1e-4, 100), rng.uniform(-0.0099, 0.0099, 200),
                        rng.uniform(-0.02, 0.02, 100)])
    out = wp.zeros((400, 2), dtype=wp.float64, device=device)
    wp.launch(tilt, dim=400, inputs=[wp.array(th0, dtype=wp.float64, device=device),
                                     wp.array(d, dtype=wp.float64, device=device)], outputs=[out], device=device)
    got = out.numpy()
    tol = 4e-16 if wp.get_device(device).is_cpu else 6e-16
    np.testing.assert_allclose(got[:, 0], np.cos(th0 + d), rtol=0, atol=tol)
    np.testing.assert_allclose(got[:, 1], np.sin(th0 + d), rtol=0, atol=tol)


def test_owner_layout_equals_the_item_layout(device):
    """The owner layout (each particle's lanes evaluate its own candidates, a pair from both sides) against the
    contact items (each pair once, its force negated for the second particle): a pair's evaluation from the other
    side is its exact negative (``pair_contact``), and one lane sums a particle's contacts in candidate order in
    both, so on the CPU the particle and modal states are bitwise equal and the dissipation ledger (summed in
    another order) equal to round-off; on CUDA the lanes split the sums differently."""
    model, st = _settled(device=device)
    a, b = model.copy_state(st), model.copy_state(st)
    SolverSubcycle(model, n_sub=5, layout="items").step(a, 300)
    owner = SolverSubcycle(model, n_sub=5, layout="owner")
    owner.step(b, 300)
    owner.check()
    _assert_same_run(a, b, ("particle_q", "particle_qd", "particle_w", "modal_q", "modal_qd"), device)
    ea, eb = a.energy.numpy()[0], b.energy.numpy()[0]
    assert ea[2] > 0 and ea[3] > 0
    tol = 1e-11 if device == "cpu" else 1e-8  # on CUDA the two trajectories differ from the last bits on
    np.testing.assert_allclose(eb, ea, rtol=tol, atol=1e-3 * tol * np.max(np.abs(ea)))
    assert SolverSubcycle(model).layout == "owner"  # the default on the CPU and on CUDA
    with pytest.raises(ValueError, match="items or owner"):
        SolverSubcycle(model, layout="pairs")


@pytest.mark.parametrize("lanes", [None, 1, 8])
def test_interval_close_of_cases_without_particles_or_cells(device, lanes):
    """The interval's close inside the particle launch (the block that finishes a case last updates its modes and
    ledger) for a batch without particles: a case of empty cells and a case without cells. Each mode must follow
    SciPy's exact response (``lsim``) to the drive taken linear between the interval ends, 9 modes (two of the
    close's reductions), the ledger the per-stage RK4 bare beam's, the step counter must advance by the steps
    taken, and a recorder sample must hold every case's modal state and ledger; with ``lanes`` 1 or 8 on the CPU
    the blocks are cooperative fibers of 32 threads, as on CUDA (1: the batches' default there)."""
    import warp as wp
    from scipy.signal import lsim

    from warpdamp.builder import ContactParameters, ModelBuilder
    from warpdamp.drive import interpolate_catmull_rom
    from warpdamp.geometry import hexagon_cell
    from warpdamp.modal import EulerBernoulliCantilever
    from warpdamp.solver import RecordBuffer

    modal = EulerBernoulliCantilever(1500.0, 0.45, 0.85, n_modes=9, zeta=0.02)
    rate = 40960.0
    t = np.arange(4096) / rate
    empty = (np.zeros((0, 3)), np.zeros(0), np.zeros(0))
    b = ModelBuilder(hexagon_cell(0.003, 0.0254), modal.n_modes)
    for k, f in enumerate((90.0, 240.0)):  # two drives [Hz]
        cells = np.array([[0.0, 0.80], [0.0, 0.82], [0.0, 0.84]]) if k == 0 else np.zeros((0, 2))
        b.add_beam_case(modal, cells, [empty] * len(cells), ContactParameters(), 0.275,
                        np.sin(2 * np.pi * f * t) + 0.5 * np.sin(2 * np.pi * 3.1 * f * t))
    model = b.finalize(device, drive_rate=rate)
    assert model.n_particles == 0 and model.n_cells == 3
    ref, st = model.state(), model.state()
    SolverRK4(model).step(ref, 2000)
    saved = wp.config.enable_cpu_blocks
    wp.config.enable_cpu_blocks = lanes is not None
    try:
        sub = SolverSubcycle(model, n_sub=10, lanes=lanes)
        sub.step(st, 1000)
        sub.step(st, 1000)  # graph replays on CUDA: the close's counters reset themselves
        rows = RecordBuffer(model, 2)
        rows.case.fill_(1.0)
        sub.sample(st, rows, 1)  # a recorder sample of every case, cells or none, by the kernel's sample launch
    finally:
        wp.config.enable_cpu_blocks = saved
    assert int(st.step.numpy()[0]) == int(ref.step.numpy()[0]) == 2000
    assert not np.any(sub.close_count.numpy())
    h = model.host
    t_ends = np.arange(201) * 10 * model.dt
    q = st.modal_q.numpy()
    for case in range(2):
        force = interpolate_catmull_rom(model.drive_samples.numpy()[case], rate, t_ends)
        exact = np.empty(model.n_modes)
        for m in range(model.n_modes):
            om, ze = h["modal_omega"][case, m], h["modal_zeta"][case, m]
            b_in = h["drive_psi"][case, m] / h["modal_mass"][case, m]
            system = (np.array([[0.0, 1.0], [-om**2, -2 * ze * om]]), np.array([[0.0], [b_in]]), np.eye(2),
                      np.zeros((2, 1)))
            exact[m] = lsim(system, force, t_ends)[1][-1, 0]
        np.testing.assert_allclose(q[case], exact, rtol=1e-9, atol=1e-9 * np.max(np.abs(exact)))
        e, e_ref = st.energy.numpy()[case], ref.energy.numpy()[case]
        assert e[0] == pytest.approx(e_ref[0], rel=1e-3)  # drive work
        assert e[1] == pytest.approx(e_ref[1], rel=1e-3)  # modal damping
        assert e[6] == pytest.approx(e_ref[6], rel=1e-3, abs=1e-9)  # drive impulse
    got_q, got_qd, got_case = rows.numpy(2)
    assert np.array_equal(got_q[1], q) and np.array_equal(got_qd[1], st.modal_qd.numpy())
    assert np.array_equal(got_case[1, :, :8], st.energy.numpy()) and not np.any(got_case[1, :, 8:])


def test_the_close_adds_the_partial_sums_of_every_warp_that_holds_cells(device):
    """The interval's close sums its cells' integrals and impulses by warps (each warp's butterfly, then the warps'
    partial sums): 40 cells of 2 particles in 64-thread blocks (32 lanes a particle), so that the closer's second warp
    holds cells 32-39, against a close whose threads hold every cell in one warp (one thread on the CPU, one lane a
    particle on CUDA): the same run to round-off (on CUDA the lanes also split the contact sums differently). A
    close that dropped the second warp's partials errs by ~1e-3 in the modal velocities and the ledger."""
    import warp as wp

    model, st = settled_bed({"cells": {"layout": "list", "positions": list(np.round(np.linspace(0.40, 0.83, 40), 4))},
                             "particles": {"per_cell": 2}, "run": {"duration": 0.01, "settle_time": 0.002}}, device)
    a, b = model.copy_state(st), model.copy_state(st)
    for x in (a, b):
        x.energy.assign(st.energy)
        x.modal_qd.assign(st.modal_qd)
    one = SolverSubcycle(model, n_sub=5, lanes=None if device == "cpu" else 1)
    one.step(a, 50)
    saved = wp.config.enable_cpu_blocks
    wp.config.enable_cpu_blocks = True
    try:
        two = SolverSubcycle(model, n_sub=5, lanes=32)
        assert two.block_dim == 64 and model.n_cells == 40
        two.step(b, 50)
    finally:
        wp.config.enable_cpu_blocks = saved
    assert one.block_dim == (1 if device == "cpu" else 32)
    for name in ("particle_q", "particle_qd", "modal_q", "modal_qd", "energy"):
        x, y = getattr(a, name).numpy(), getattr(b, name).numpy()
        assert np.max(np.abs(x - y)) <= (1e-12 if device == "cpu" else 1e-9) * np.max(np.abs(x)), name


@pytest.mark.parametrize("lanes", [None, 1, 8])
def test_recorder_samples_riding_on_the_next_interval_equal_sample_launches(device, lanes):
    """A record block of the subcycled solver takes each row's sample in the launch of the next interval (the
    evaluation of the state that launch starts from, then its steps); against steps and a sample launch after
    each row, from the same driven state: the same rows and the same final state, bitwise (the same evaluation
    in the same order, and the first list rebuild of an interval is the sample's); with ``lanes`` 1 or 8 on the
    CPU the CUDA block algorithm on fibers (1: the batches' default there)."""
    import warp as wp

    from warpdamp.solver import RecordBuffer, record_block

    model, st = _settled(device=device)
    saved = wp.config.enable_cpu_blocks
    wp.config.enable_cpu_blocks = lanes is not None
    try:
        solver = SolverSubcycle(model, n_sub=5, lanes=lanes)
        solver.step(st, 300)
        a, b = model.copy_state(st), model.copy_state(st)
        for x in (a, b):
            x.energy.assign(st.energy)
            x.modal_qd.assign(st.modal_qd)
        rows_a, rows_b = RecordBuffer(model, 6), RecordBuffer(model, 6)
        solver.initialize(a)
        record_block(solver, a, rows_a, 6, 20)
        solver.initialize(b)
        for r in range(6):
            solver.step(b, 20)
            solver.sample(b, rows_b, r)
    finally:
        wp.config.enable_cpu_blocks = saved
    got, ref = rows_a.numpy(6), rows_b.numpy(6)
    assert np.all(np.abs(ref[2][:, 0, 8:11]) > 0)  # kinetic, potential and elastic energy in every row
    assert len({float(x) for x in ref[2][:, 0, 10]}) == 6  # the rows differ: the bed moves
    assert np.count_nonzero(ref[2][:, 0, 11]) >= 4  # the beds press on their floors (and lift off at times)
    for x, y in zip(got, ref):
        assert np.array_equal(x, y)
    for name in ("particle_q", "particle_qd", "particle_w", "modal_q", "modal_qd", "energy", "step"):
        assert np.array_equal(getattr(a, name).numpy(), getattr(b, name).numpy()), name


def test_a_dropped_state_cannot_hand_its_prepared_predictor_to_a_new_one(device):
    """The solver knows the states whose cell predictor it prepared, and its captured graphs, by id: it holds
    those states, so that one the caller drops cannot pass its id (and with it a stale predictor, or a graph
    over freed arrays) to the next state made. A new state is then prepared afresh: its run equals a fresh
    solver's, bitwise."""
    import gc
    import weakref

    model, st = _settled(6, device)
    solver = SolverSubcycle(model, n_sub=10)
    a = model.copy_state(st)
    solver.step(a, 50)
    held = weakref.ref(a)
    del a
    gc.collect()
    assert held() is not None
    b = model.copy_state(st)
    assert id(b) not in solver._ready
    solver.step(b, 50)
    c = model.copy_state(st)
    SolverSubcycle(model, n_sub=10).step(c, 50)
    for name in ("modal_q", "modal_qd", "particle_q", "energy"):
        assert np.array_equal(getattr(b, name).numpy(), getattr(c, name).numpy()), name


def test_the_phase_clocks_build_runs_the_same_interval_and_compiles_for_sm90(device, tmp_path):
    """The profiling build (``phase_clocks``: thread 0's cycles per phase, the global timer's gap between launches)
    changes no value of the run: bitwise the same particle, modal and ledger state on the CPU (where its clocks read
    0 and only its launch count counts), within the lanes' round-off on CUDA (where the start, total and gap columns
    count up, the gap's bookkeeping holds the last exit and the timeline each block's entries and exits). Its CUDA
    build compiles for sm_90 with NVRTC here."""
    from warpdamp.kernels.subcycle import (CLOCK_COLUMNS, CLOCK_PHASES, LAUNCH_COUNT_COLUMN, TIMELINE_COLUMN,
                                           TIMELINE_LAUNCHES, TIMELINE_STRIDE, subcycle_particles_kernel)

    model, st = _settled(device=device)
    a, b = model.copy_state(st), model.copy_state(st)
    SolverSubcycle(model, n_sub=5).step(a, 200)
    clocked = SolverSubcycle(model, n_sub=5, phase_clocks=True)
    clocked.step(b, 200)
    _assert_same_run(a, b, ("particle_q", "particle_qd", "particle_w", "modal_q", "modal_qd", "energy"), device)
    ck = clocked.clock.numpy()
    assert ck.shape == (model.n_cells, CLOCK_COLUMNS) and TIMELINE_COLUMN == len(CLOCK_PHASES) + 2
    # every cell block counts its launches: the 40 intervals and the initialization's load (its evaluation, before
    # the cell predictor holds the state, is the reference's, not this kernel's)
    assert np.all(ck[:, LAUNCH_COUNT_COLUMN] == 41)
    if device == "cpu":
        assert not np.delete(ck, LAUNCH_COUNT_COLUMN, axis=1).any()
    else:
        total, gap = CLOCK_PHASES.index("total"), CLOCK_PHASES.index("gap [ns]")
        assert np.all(ck[:, total] > ck[:, CLOCK_PHASES.index("start")]) and np.all(ck[:, gap] > 0)
        assert np.all(ck[:, len(CLOCK_PHASES)] > 0)
        # the timeline's ring holds the 41 launches in its first slots (the rest empty), each block's arrival at
        # its counter between its entry and its exit, and its exit before its next entry
        assert 41 < TIMELINE_LAUNCHES
        ring = ck[:, TIMELINE_COLUMN:].reshape(model.n_cells, TIMELINE_LAUNCHES, TIMELINE_STRIDE)
        entry, exit_, done, passed, sums, modes, fenced, drive, loaded, reduced = (ring[..., j] for j in range(10))
        assert np.all(entry[:, :41] > 0) and np.all(exit_[:, :41] >= done[:, :41])
        assert np.all(done[:, :41] >= entry[:, :41])
        # every interval's launch passes its counter (the initialization's evaluation has none)
        assert np.all(passed[:, 1:41] >= done[:, 1:41]) and np.all(exit_[:, 1:41] >= passed[:, 1:41])
        # at most one cell a launch closed its case (the case's block may have), its close's parts in order; the
        # initialization's launch closes nothing
        closer = sums[:, :41] > 0
        assert closer.sum(axis=0).max() <= 1 and closer.sum() >= 30 and not closer[:, 0].any()
        sums, modes = sums[:, :41], modes[:, :41]
        assert np.all(sums[closer] >= passed[:, :41][closer]) and np.all(modes[closer] >= sums[closer])
        assert np.all(exit_[:, :41][closer] >= modes[closer]) and not modes[~closer].any()
        # the sums' parts in order between the passing and the sums' end, each stamped once its values are in
        parts = [passed[:, :41]] + [a[:, :41] for a in (fenced, drive, loaded, reduced)] + [sums]
        assert all(np.all(b[closer] >= a[closer]) for a, b in zip(parts[:-1], parts[1:]))
        assert not any(a[:, :41][~closer].any() or a[:, 41:].any() for a in (fenced, drive, loaded, reduced))
        assert np.all(entry[:, 1:41] > exit_[:, :40]) and not entry[:, 41:].any()
    # the build a CUDA run of one case takes (8 lanes, 224 threads)
    kernel = subcycle_particles_kernel(224, 1, "float64", True, lanes=8, layout="owner")
    assert len(_sm90_cubins(kernel, 224, tmp_path)) == 1
