"""The subcycled coupling (an option; per-stage RK4 in :mod:`.modal` is the reference).

The beam is advanced once per coupling interval of ``n_sub`` particle steps:

1. ``cell_predictor``: each cell's heave and tilt over the coming interval as the Taylor polynomial of the
   modal state at its start, ``w(tau) = w + w_d tau + w_dd tau^2 / 2`` (and the same for theta), with the
   modal accelerations from the modal equations under the latest cell loads;
2. ``subcycle_particles``: ``n_sub`` RK4 steps of all particles of a cell against that motion inside one
   launch, one thread block per cell, the cell's particle pairs and walls spread over the block's lanes;
   it returns the interval integrals of the cell reactions and dissipated powers;
3. ``modal_interval``: the exact (first-order-hold) update of every mode over the interval under the
   drive and the interval-mean cell loads, and the ledger terms of the interval.

Inside the interval nothing but the cell's own block is touched, so the interval costs one launch of
latency-bound work per RK stage rather than a chain of launches. On the CPU the kernel runs with one
lane per block (Warp's CPU backend has no thread blocks) and gives the same numbers.
"""

import warp as wp

from .contact import pair_contact, wall_contact
from .excitation import catmull_rom
from .integrate import rk4_particle_update
from .modal import rk4_weight

wp.set_module_options({"enable_backward": False})

#: values per interaction slot: force (3), torque (3), F_z, M_x, P_normal, P_friction, U_elastic
SLOT_COLUMNS = 11
#: columns of the per-particle interval integrals: int F_z dt [N s], int M_x dt [N m s], dissipated
#: normal and friction energy [J], elastic energy at the interval end [J], int F_z w_d dt [J],
#: int M_x theta_d dt [J]
INTERVAL_COLUMNS = 7

_SYNC = """
#if defined(__CUDA_ARCH__)
__syncthreads();
#endif
"""


@wp.func_native(_SYNC)
def block_sync():
    """Barrier of the thread block (a no-op on the CPU, where a block has one lane)."""
    ...


@wp.func
def stage_c(s: wp.int32):
    """RK4 stage times as fractions of dt: (0, 1/2, 1/2, 1)."""
    if s == 0:
        return wp.float64(0.0)
    if s == 3:
        return wp.float64(1.0)
    return wp.float64(0.5)


@wp.kernel
def subcycle_particles(
    # Model:
    particle_radius: wp.array[wp.float64],
    particle_mass: wp.array[wp.float64],
    particle_inv_inertia: wp.array[wp.float64],
    cell_case: wp.array[wp.int32],
    cell_particle_start: wp.array[wp.int32],
    cell_particle_count: wp.array[wp.int32],
    plane_normal: wp.array[wp.vec3d],
    plane_offset: wp.array[wp.float64],
    case_contact: wp.array2d[wp.float64],
    friction_rate: wp.float64,
    gravity: wp.vec3d,
    dt: wp.float64,
    n_sub: wp.int32,
    lanes: wp.int32,
    slots_per_particle: wp.int32,
    # State in:
    cell_coef_in: wp.array2d[wp.float64],
    # State (in place):
    q0: wp.array[wp.vec3d],
    qd0: wp.array[wp.vec3d],
    w0: wp.array[wp.vec3d],
    q_stage: wp.array[wp.vec3d],
    qd_stage: wp.array[wp.vec3d],
    w_stage: wp.array[wp.vec3d],
    acc_q: wp.array[wp.vec3d],
    acc_qd: wp.array[wp.vec3d],
    acc_w: wp.array[wp.vec3d],
    slot: wp.array2d[wp.float64],
    # Out:
    particle_int_out: wp.array2d[wp.float64],
):
    """``n_sub`` RK4 steps of the particles of cell ``tid // lanes``, lane ``tid % lanes``.

    ``cell_coef_in[c] = (w, w_d, w_dd, theta, theta_d, theta_dd)`` [m, m/s, m/s^2, rad, rad/s, rad/s^2] at
    the interval start. Every (particle, partner) pair of the cell is one slot, partners being the
    other particles (in index order) and then the planes; slots are computed in parallel, then each
    particle sums its slots in order (the same order as ``eval_particle_forces``) and is advanced.
    """
    tid = wp.tid()
    c = tid / lanes
    lane = tid - c * lanes
    case = cell_case[c]
    start = cell_particle_start[c]
    count = cell_particle_count[c]
    n_planes = plane_offset.shape[0]
    n_int = count + n_planes
    kpp = case_contact[case, 0]
    kpw = case_contact[case, 1]
    a_pp = case_contact[case, 2]
    a_pw = case_contact[case, 3]
    mu_pp = case_contact[case, 4]
    mu_pw = case_contact[case, 5]
    cw = cell_coef_in[c, 0]
    cwd = cell_coef_in[c, 1]
    cwdd = cell_coef_in[c, 2]
    cth = cell_coef_in[c, 3]
    cthd = cell_coef_in[c, 4]
    cthdd = cell_coef_in[c, 5]
    zero = wp.float64(0.0)
    half = wp.float64(0.5)
    h6 = dt / wp.float64(6.0)
    for p in range(lane, count, lanes):
        for k in range(INTERVAL_COLUMNS):
            particle_int_out[start + p, k] = zero
    for step in range(n_sub):
        for s in range(4):
            tau = (wp.float64(step) + stage_c(s)) * dt
            w = cw + (cwd + half * cwdd * tau) * tau
            wd = cwd + cwdd * tau
            th = cth + (cthd + half * cthdd * tau) * tau
            thd = cthd + cthdd * tau
            for sl in range(lane, count * n_int, lanes):
                p = sl / n_int
                k = sl - p * n_int
                i = start + p
                row = i * slots_per_particle + k
                fc = wp.vec3d(zero, zero, zero)
                tc = wp.vec3d(zero, zero, zero)
                fz = zero
                mx = zero
                pn = zero
                pf = zero
                u = zero
                if k < count:
                    if k != p:
                        j = start + k
                        fc, tc, pn, pf, u = pair_contact(q_stage[i], qd_stage[i], w_stage[i], particle_radius[i],
                                                         particle_mass[i], q_stage[j], qd_stage[j], w_stage[j],
                                                         particle_radius[j], particle_mass[j], kpp, a_pp, mu_pp,
                                                         friction_rate)
                else:
                    kp = k - count
                    fc, tc, fz, mx, pn, pf, u = wall_contact(q_stage[i], qd_stage[i], w_stage[i], particle_radius[i],
                                                             particle_mass[i], plane_normal[kp], plane_offset[kp],
                                                             w, th, wd, thd, kpw, a_pw, mu_pw, friction_rate)
                slot[row, 0] = fc[0]
                slot[row, 1] = fc[1]
                slot[row, 2] = fc[2]
                slot[row, 3] = tc[0]
                slot[row, 4] = tc[1]
                slot[row, 5] = tc[2]
                slot[row, 6] = fz
                slot[row, 7] = mx
                slot[row, 8] = pn
                slot[row, 9] = pf
                slot[row, 10] = u
            block_sync()
            b = rk4_weight(s)
            for p in range(lane, count, lanes):
                i = start + p
                f = wp.vec3d(zero, zero, zero)
                tq = wp.vec3d(zero, zero, zero)
                fz = zero
                mx = zero
                pn = zero
                pf = zero
                u = zero
                for k in range(n_int):
                    row = i * slots_per_particle + k
                    f = f + wp.vec3d(slot[row, 0], slot[row, 1], slot[row, 2])
                    tq = tq + wp.vec3d(slot[row, 3], slot[row, 4], slot[row, 5])
                    fz = fz + slot[row, 6]
                    mx = mx + slot[row, 7]
                    pn = pn + slot[row, 8]
                    pf = pf + slot[row, 9]
                    u = u + slot[row, 10]
                rk4_particle_update(i, s, dt, qd_stage[i], f / particle_mass[i] + gravity,
                                    tq * particle_inv_inertia[i], q0, qd0, w0, q_stage, qd_stage, w_stage,
                                    acc_q, acc_qd, acc_w)
                # interval integrals by the same RK4 quadrature
                bh = b * h6
                particle_int_out[i, 0] = particle_int_out[i, 0] + bh * fz
                particle_int_out[i, 1] = particle_int_out[i, 1] + bh * mx
                particle_int_out[i, 2] = particle_int_out[i, 2] + bh * pn
                particle_int_out[i, 3] = particle_int_out[i, 3] + bh * pf
                particle_int_out[i, 4] = u
                particle_int_out[i, 5] = particle_int_out[i, 5] + bh * fz * wd
                particle_int_out[i, 6] = particle_int_out[i, 6] + bh * mx * thd
            block_sync()


@wp.kernel
def reduce_cell_intervals(
    # Model:
    cell_particle_start: wp.array[wp.int32],
    cell_particle_count: wp.array[wp.int32],
    # State in:
    particle_int_in: wp.array2d[wp.float64],
    # Out:
    cell_int_out: wp.array2d[wp.float64],
):
    """Sum the particles' interval integrals per cell (one tile block per cell)."""
    c, lane = wp.tid()
    s = cell_particle_start[c]
    n = cell_particle_count[c]
    for k in range(INTERVAL_COLUMNS):
        acc = wp.float64(0.0)
        for p in range(lane, n, wp.block_dim()):
            acc = acc + particle_int_in[s + p, k]
        tot = wp.tile_sum(wp.tile(acc))
        wp.tile_store(cell_int_out[c], tot, offset=k)


@wp.kernel
def modal_interval(
    # Model:
    case_kind: wp.array[wp.int32],
    case_cell_start: wp.array[wp.int32],
    case_cell_count: wp.array[wp.int32],
    cell_psi: wp.array2d[wp.float64],
    cell_dpsi: wp.array2d[wp.float64],
    modal_omega: wp.array2d[wp.float64],
    modal_zeta: wp.array2d[wp.float64],
    modal_mass: wp.array2d[wp.float64],
    drive_psi: wp.array2d[wp.float64],
    drive_samples: wp.array2d[wp.float64],
    drive_rate: wp.float64,
    moment_feedback: wp.float64,
    propagator: wp.array3d[wp.float64],
    interval: wp.float64,
    # State in:
    step: wp.array[wp.int64],
    dt: wp.float64,
    cell_int_in: wp.array2d[wp.float64],
    # State (in place):
    modal_q: wp.array2d[wp.float64],
    modal_qd: wp.array2d[wp.float64],
    modal_qdd: wp.array2d[wp.float64],
    # Out:
    mode_power_out: wp.array3d[wp.float64],
):
    """Exact update of mode (case, m) over one coupling interval of length ``interval`` [s] (one tile block
    per mode, lanes over the cells): the load per unit mass is the drive, linear between the interval
    ends, plus the interval-mean cell loads; ``propagator[case, m] = (Phi (2x2, row major), Gamma_0 (2),
    Gamma_1 (2))`` of ``x = (q, q_d)``. Writes the modal accelerations at the interval end (for the next
    predictor) and the interval's drive work [J], modal damping [J] and drive impulse [N s] per mode."""
    case, m, lane = wp.tid()
    acc = wp.float64(0.0)
    c0 = case_cell_start[case]
    for k in range(lane, case_cell_count[case], wp.block_dim()):
        c = c0 + k
        acc = acc + cell_psi[c, m] * cell_int_in[c, 0] + moment_feedback * cell_dpsi[c, m] * cell_int_in[c, 1]
    tot = wp.tile_sum(wp.tile(acc))
    load = tot[0] / interval  # interval-mean modal load of the cells [N]
    if lane != 0:
        return
    if case_kind[case] != 0:
        return
    t0 = wp.float64(step[0]) * dt
    t1 = t0 + interval
    f0 = catmull_rom(drive_samples, case, t0, drive_rate)
    f1 = catmull_rom(drive_samples, case, t1, drive_rate)
    mass = modal_mass[case, m]
    om = modal_omega[case, m]
    two_zeta_om = wp.float64(2.0) * modal_zeta[case, m] * om
    u0 = (drive_psi[case, m] * f0 + load) / mass
    u1 = (drive_psi[case, m] * f1 + load) / mass
    q = modal_q[case, m]
    qd = modal_qd[case, m]
    qn = propagator[case, m, 0] * q + propagator[case, m, 1] * qd + propagator[case, m, 4] * u0 + propagator[case, m, 6] * u1
    qdn = propagator[case, m, 2] * q + propagator[case, m, 3] * qd + propagator[case, m, 5] * u0 + propagator[case, m, 7] * u1
    modal_q[case, m] = qn
    modal_qd[case, m] = qdn
    modal_qdd[case, m] = u1 - two_zeta_om * qdn - om * om * qn
    hh = wp.float64(0.5) * interval
    mode_power_out[case, m, 0] = hh * drive_psi[case, m] * (f0 * qd + f1 * qdn)
    mode_power_out[case, m, 1] = hh * two_zeta_om * mass * (qd * qd + qdn * qdn)
    mode_power_out[case, m, 2] = hh * (f0 + f1)


@wp.kernel
def cell_predictor(
    # Model:
    cell_case: wp.array[wp.int32],
    cell_psi: wp.array2d[wp.float64],
    cell_dpsi: wp.array2d[wp.float64],
    # State in:
    modal_q: wp.array2d[wp.float64],
    modal_qd: wp.array2d[wp.float64],
    modal_qdd: wp.array2d[wp.float64],
    # Out:
    cell_coef_out: wp.array2d[wp.float64],
):
    """Heave and tilt of each cell and their first two rates from the modal state (one tile block per
    cell, lanes over the modes): ``(w, w_d, w_dd, theta, theta_d, theta_dd)``."""
    c, lane = wp.tid()
    case = cell_case[c]
    for j in range(2):
        for r in range(3):
            acc = wp.float64(0.0)
            for m in range(lane, modal_q.shape[1], wp.block_dim()):
                x = modal_q[case, m]
                if r == 1:
                    x = modal_qd[case, m]
                elif r == 2:
                    x = modal_qdd[case, m]
                shape = cell_psi[c, m]
                if j == 1:
                    shape = cell_dpsi[c, m]
                acc = acc + shape * x
            tot = wp.tile_sum(wp.tile(acc))
            wp.tile_store(cell_coef_out[c], tot, offset=3 * j + r)


@wp.kernel
def energy_interval(
    # Model:
    case_cell_start: wp.array[wp.int32],
    case_cell_count: wp.array[wp.int32],
    n_sub: wp.int32,
    # State in:
    cell_int_in: wp.array2d[wp.float64],
    mode_power_in: wp.array3d[wp.float64],
    # State (in place):
    energy: wp.array2d[wp.float64],
    step: wp.array[wp.int64],
):
    """Add one interval's ledger terms to each case (one tile block per case) and advance the step
    counter by ``n_sub`` (block of case 0)."""
    case, lane = wp.tid()
    nb = wp.block_dim()
    pn = wp.float64(0.0)
    pf = wp.float64(0.0)
    pz = wp.float64(0.0)
    pm = wp.float64(0.0)
    iz = wp.float64(0.0)
    c0 = case_cell_start[case]
    for k in range(lane, case_cell_count[case], nb):
        c = c0 + k
        pn = pn + cell_int_in[c, 2]
        pf = pf + cell_int_in[c, 3]
        pz = pz + cell_int_in[c, 5]
        pm = pm + cell_int_in[c, 6]
        iz = iz + cell_int_in[c, 0]
    dw = wp.float64(0.0)
    dm = wp.float64(0.0)
    for m in range(lane, mode_power_in.shape[1], nb):
        dw = dw + mode_power_in[case, m, 0]
        dm = dm + mode_power_in[case, m, 1]
    s_pn = wp.tile_sum(wp.tile(pn))
    s_pf = wp.tile_sum(wp.tile(pf))
    s_pz = wp.tile_sum(wp.tile(pz))
    s_pm = wp.tile_sum(wp.tile(pm))
    s_dw = wp.tile_sum(wp.tile(dw))
    s_dm = wp.tile_sum(wp.tile(dm))
    s_iz = wp.tile_sum(wp.tile(iz))
    if lane == 0:
        energy[case, 0] = energy[case, 0] + s_dw[0]
        energy[case, 1] = energy[case, 1] + s_dm[0]
        energy[case, 2] = energy[case, 2] + s_pn[0]
        energy[case, 3] = energy[case, 3] + s_pf[0]
        energy[case, 4] = energy[case, 4] + s_pz[0]
        energy[case, 5] = energy[case, 5] + s_pm[0]
        energy[case, 6] = energy[case, 6] + mode_power_in[case, 0, 2]
        energy[case, 7] = energy[case, 7] + s_iz[0]
        if case == 0:
            step[0] = step[0] + wp.int64(n_sub)
