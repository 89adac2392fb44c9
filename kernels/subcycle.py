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
from .modal import rk4_next_c, rk4_weight

wp.set_module_options({"enable_backward": False})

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


_SHFL_DOWN = """
#if defined(__CUDA_ARCH__)
return __shfl_down_sync(0xffffffffu, x, offset, width);
#else
return x;
#endif
"""


@wp.func_native(_SHFL_DOWN)
def shfl_down(x: wp.float64, offset: wp.int32, width: wp.int32) -> wp.float64:
    """``x`` of the lane ``offset`` above within segments of ``width`` lanes (CUDA); identity on the CPU."""
    ...


#: particles per cell the subcycled kernel holds in shared memory
P_SLOTS = wp.constant(32)
#: rows of the double-buffered shared stage state (2 * P_SLOTS)
_SH_ROWS = wp.constant(64)


#: most threads per block of :func:`subcycle_particles` (32 particle segments of up to 16 lanes); the
#: bound lets the compiler keep the float64 contact code within 128 registers per thread
MAX_BLOCK = 512


@wp.kernel(launch_bounds=MAX_BLOCK)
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
    # Out:
    particle_int_out: wp.array2d[wp.float64],
):
    """``n_sub`` RK4 steps of the particles of one cell per thread block (launch_tiled over cells).

    ``cell_coef_in[c] = (w, w_d, w_dd, theta, theta_d, theta_dd)`` [m, m/s, m/s^2, rad, rad/s, rad/s^2] at
    the interval start. The block holds the cell's stage state in shared memory (double-buffered); each
    particle owns a segment of ``lanes`` threads that split its partners (the other particles in index
    order, then the planes), reduce them by warp shuffles and advance the particle. On the CPU a block is
    one thread that does all of it in the same order.
    """
    c, t = wp.tid()
    nb = wp.block_dim()
    L = wp.min(lanes, nb)
    n_groups = nb / L
    g = t / L
    ln = t - g * L
    n_iter = (P_SLOTS + n_groups - 1) / n_groups
    case = cell_case[c]
    start = cell_particle_start[c]
    count = cell_particle_count[c]
    n_planes = plane_offset.shape[0]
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
    sh = wp.tile_zeros(shape=(_SH_ROWS, 9), dtype=wp.float64, storage="shared")
    for p in range(t, count, nb):
        i = start + p
        x = q_stage[i]
        v = qd_stage[i]
        w = w_stage[i]
        for k in range(3):
            sh[p, k] = x[k]
            sh[p, 3 + k] = v[k]
            sh[p, 6 + k] = w[k]
        for k in range(INTERVAL_COLUMNS):
            particle_int_out[i, k] = zero
    block_sync()
    cur = int(0)
    for step in range(n_sub):
        for s in range(4):
            tau = (wp.float64(step) + stage_c(s)) * dt
            cw_t = cw + (cwd + half * cwdd * tau) * tau
            cwd_t = cwd + cwdd * tau
            cth_t = cth + (cthd + half * cthdd * tau) * tau
            cthd_t = cthd + cthdd * tau
            nxt = P_SLOTS - cur
            b = rk4_weight(s)
            for it in range(n_iter):
                p = g + it * n_groups
                active = p < count
                f = wp.vec3d(zero, zero, zero)
                tq = wp.vec3d(zero, zero, zero)
                fz = zero
                mx = zero
                pn = zero
                pf = zero
                u = zero
                i = start + p
                if active:
                    ri = particle_radius[i]
                    mi = particle_mass[i]
                    r = cur + p
                    pi = wp.vec3d(sh[r, 0], sh[r, 1], sh[r, 2])
                    vi = wp.vec3d(sh[r, 3], sh[r, 4], sh[r, 5])
                    wi = wp.vec3d(sh[r, 6], sh[r, 7], sh[r, 8])
                    for k in range(ln, count + n_planes, L):
                        if k < count:
                            if k != p:
                                rj = cur + k
                                fc, tc, dpn, dpf, du = pair_contact(
                                    pi, vi, wi, ri, mi, wp.vec3d(sh[rj, 0], sh[rj, 1], sh[rj, 2]),
                                    wp.vec3d(sh[rj, 3], sh[rj, 4], sh[rj, 5]), wp.vec3d(sh[rj, 6], sh[rj, 7], sh[rj, 8]),
                                    particle_radius[start + k], particle_mass[start + k], kpp, a_pp, mu_pp,
                                    friction_rate)
                                f = f + fc
                                tq = tq + tc
                                pn = pn + dpn
                                pf = pf + dpf
                                u = u + du
                        else:
                            kp = k - count
                            fc, tc, dfz, dmx, dpn, dpf, du = wall_contact(
                                pi, vi, wi, ri, mi, plane_normal[kp], plane_offset[kp], cw_t, cth_t, cwd_t, cthd_t,
                                kpw, a_pw, mu_pw, friction_rate)
                            f = f + fc
                            tq = tq + tc
                            fz = fz + dfz
                            mx = mx + dmx
                            pn = pn + dpn
                            pf = pf + dpf
                            u = u + du
                # reduce the segment's partial sums into its first lane (all lanes take part)
                off = L / 2
                while off > 0:
                    f = wp.vec3d(f[0] + shfl_down(f[0], off, L), f[1] + shfl_down(f[1], off, L),
                                 f[2] + shfl_down(f[2], off, L))
                    tq = wp.vec3d(tq[0] + shfl_down(tq[0], off, L), tq[1] + shfl_down(tq[1], off, L),
                                  tq[2] + shfl_down(tq[2], off, L))
                    fz = fz + shfl_down(fz, off, L)
                    mx = mx + shfl_down(mx, off, L)
                    pn = pn + shfl_down(pn, off, L)
                    pf = pf + shfl_down(pf, off, L)
                    u = u + shfl_down(u, off, L)
                    off = off / 2
                if active and ln == 0:
                    r = cur + p
                    dq = wp.vec3d(sh[r, 3], sh[r, 4], sh[r, 5])
                    dqd = f / particle_mass[i] + gravity
                    dw = tq * particle_inv_inertia[i]
                    aq = acc_q[i] + b * dq
                    aqd = acc_qd[i] + b * dqd
                    aw = acc_w[i] + b * dw
                    xn = wp.vec3d(zero, zero, zero)
                    vn = wp.vec3d(zero, zero, zero)
                    wn = wp.vec3d(zero, zero, zero)
                    if s < 3:
                        cn = rk4_next_c(s) * dt
                        xn = q0[i] + cn * dq
                        vn = qd0[i] + cn * dqd
                        wn = w0[i] + cn * dw
                        acc_q[i] = aq
                        acc_qd[i] = aqd
                        acc_w[i] = aw
                    else:
                        xn = q0[i] + h6 * aq
                        vn = qd0[i] + h6 * aqd
                        wn = w0[i] + h6 * aw
                        q0[i] = xn
                        qd0[i] = vn
                        w0[i] = wn
                        q_stage[i] = xn
                        qd_stage[i] = vn
                        w_stage[i] = wn
                        vz = wp.vec3d(zero, zero, zero)
                        acc_q[i] = vz
                        acc_qd[i] = vz
                        acc_w[i] = vz
                    rn = nxt + p
                    for k in range(3):
                        sh[rn, k] = xn[k]
                        sh[rn, 3 + k] = vn[k]
                        sh[rn, 6 + k] = wn[k]
                    # interval integrals by the same RK4 quadrature
                    bh = b * h6
                    particle_int_out[i, 0] = particle_int_out[i, 0] + bh * fz
                    particle_int_out[i, 1] = particle_int_out[i, 1] + bh * mx
                    particle_int_out[i, 2] = particle_int_out[i, 2] + bh * pn
                    particle_int_out[i, 3] = particle_int_out[i, 3] + bh * pf
                    particle_int_out[i, 4] = u
                    particle_int_out[i, 5] = particle_int_out[i, 5] + bh * fz * cwd_t
                    particle_int_out[i, 6] = particle_int_out[i, 6] + bh * mx * cthd_t
            block_sync()
            cur = nxt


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
    c0 = case_cell_start[case]
    for k in range(lane, case_cell_count[case], nb):
        c = c0 + k
        pn = pn + cell_int_in[c, 2]
        pf = pf + cell_int_in[c, 3]
        pz = pz + cell_int_in[c, 5]
        pm = pm + cell_int_in[c, 6]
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
    if lane == 0:
        energy[case, 0] = energy[case, 0] + s_dw[0]
        energy[case, 1] = energy[case, 1] + s_dm[0]
        energy[case, 2] = energy[case, 2] + s_pn[0]
        energy[case, 3] = energy[case, 3] + s_pf[0]
        energy[case, 4] = energy[case, 4] + s_pz[0]
        energy[case, 5] = energy[case, 5] + s_pm[0]
        energy[case, 6] = energy[case, 6] + mode_power_in[case, 0, 2]
        if case == 0:
            step[0] = step[0] + wp.int64(n_sub)
