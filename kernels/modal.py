"""Beam side of the coupling: cell kinematics from the modal state (paper Eqs. 8-14 with
w_j = sum_i psi_i(y_j) q_i), reduction of particle reactions into cell loads (Eq. 3), and the modal
equations of motion with their RK4 update (Eqs. 2, 26).

The sums over modes, particles and cells are block reductions: one tile block per output (cell, mode or
case), its lanes split the loop and ``wp.tile_sum`` adds their partial sums, so a GPU thread no longer
waits on one load after another (launch with ``wp.launch_tiled``, as :class:`warpdamp.solver.SolverRK4`
does). Lane 0 writes the results. Every lane reaches every tile op (no lane returns before the last
``wp.tile_sum``). On the CPU a block has one lane (unless ``wp.config.enable_cpu_blocks``) and the sums
are the serial ones.

Precision: float64 (modal coordinates of ~1e-6 m carry impact loads of ~1e-3 N; time is float64 from
an integer step counter so that 4e7 steps do not drift).
"""

import warp as wp

from .excitation import catmull_rom, catmull_rom_rate

wp.set_module_options({"enable_backward": False})

#: case kinds
CASE_BEAM = wp.constant(0)
CASE_RIG = wp.constant(1)

#: number of columns of the per-cell load array: (F_z, M_x, P_normal, P_friction, U_elastic, P_z, P_moment)
CELL_LOAD_COLUMNS = 7
#: RK4-integrated ledger per case: drive work, modal damping, normal damping, friction, cell heave work,
#: cell moment work (all [J]), the drive impulse [N s] and the impulse of the cells' vertical force [N s]
ENERGY_COLUMNS = 8


@wp.func
def stage_time(step: wp.array[wp.int64], c: wp.float64, dt: wp.float64):
    """Time [s] of an RK stage: (step + c) dt."""
    return (wp.float64(step[0]) + c) * dt


@wp.kernel
def eval_cell_kinematics(
    # Model:
    cell_case: wp.array[wp.int32],
    cell_psi: wp.array2d[wp.float64],
    cell_dpsi: wp.array2d[wp.float64],
    case_kind: wp.array[wp.int32],
    case_rig: wp.array2d[wp.float64],
    rig_z: wp.array2d[wp.float64],
    rig_theta: wp.array2d[wp.float64],
    rig_rate: wp.float64,
    dt: wp.float64,
    c_stage: wp.float64,
    # State in:
    step: wp.array[wp.int64],
    modal_q_in: wp.array2d[wp.float64],
    modal_qd_in: wp.array2d[wp.float64],
    # State out:
    cell_kin_out: wp.array2d[wp.float64],
):
    """Heave w [m], rotation theta = dw/dy [rad] and their rates of each cell, ``cell_kin_out[c] = (w,
    theta, w_dot, theta_dot)`` (one tile block per cell, lanes over the modes).

    Beam cases sum the modes; rig cases follow ``case_rig[case] = (z0, vz, A, omega, theta0,
    theta_rate, Theta, phi, g_h)``: ``w = z0 + vz t + A sin(omega t) + g_h z_h(t)``,
    ``theta = theta0 + theta_rate t + Theta sin(omega t + phi) + g_h theta_h(t)`` (SI units, omega in
    rad/s), with the tabulated history ``z_h = rig_z[case]``, ``theta_h = rig_theta[case]`` sampled at
    ``rig_rate`` [Hz] from ``t = -1 / rig_rate`` (a linearly extrapolated sample ahead of the user's
    table, so that the cubic is exact to its order at t = 0) and interpolated by Catmull-Rom cubics
    (zero outside the table), evaluated by lane 0.
    """
    c, lane = wp.tid()
    case = cell_case[c]
    rig = case_kind[case] == CASE_RIG
    n_modes = modal_q_in.shape[1]
    if rig:
        n_modes = 0
    w = wp.float64(0.0)
    th = wp.float64(0.0)
    wd = wp.float64(0.0)
    thd = wp.float64(0.0)
    for m in range(lane, n_modes, wp.block_dim()):
        w = w + cell_psi[c, m] * modal_q_in[case, m]
        wd = wd + cell_psi[c, m] * modal_qd_in[case, m]
        th = th + cell_dpsi[c, m] * modal_q_in[case, m]
        thd = thd + cell_dpsi[c, m] * modal_qd_in[case, m]
    s_w = wp.tile_sum(wp.tile(w))
    s_th = wp.tile_sum(wp.tile(th))
    s_wd = wp.tile_sum(wp.tile(wd))
    s_thd = wp.tile_sum(wp.tile(thd))
    w = s_w[0]
    th = s_th[0]
    wd = s_wd[0]
    thd = s_thd[0]
    if lane != 0:
        return
    if rig:
        t = stage_time(step, c_stage, dt)
        om = case_rig[case, 3]
        w = case_rig[case, 0] + case_rig[case, 1] * t + case_rig[case, 2] * wp.sin(om * t)
        wd = case_rig[case, 1] + case_rig[case, 2] * om * wp.cos(om * t)
        ph = om * t + case_rig[case, 7]
        th = case_rig[case, 4] + case_rig[case, 5] * t + case_rig[case, 6] * wp.sin(ph)
        thd = case_rig[case, 5] + case_rig[case, 6] * om * wp.cos(ph)
        gh = case_rig[case, 8]
        if gh != wp.float64(0.0):
            th_ = t + wp.float64(1.0) / rig_rate  # the tables start one sample before t = 0
            w = w + gh * catmull_rom(rig_z, case, th_, rig_rate)
            wd = wd + gh * catmull_rom_rate(rig_z, case, th_, rig_rate)
            th = th + gh * catmull_rom(rig_theta, case, th_, rig_rate)
            thd = thd + gh * catmull_rom_rate(rig_theta, case, th_, rig_rate)
    cell_kin_out[c, 0] = w
    cell_kin_out[c, 1] = th
    cell_kin_out[c, 2] = wd
    cell_kin_out[c, 3] = thd


@wp.kernel
def reduce_cell_loads(
    # Model:
    cell_particle_start: wp.array[wp.int32],
    cell_particle_count: wp.array[wp.int32],
    # State in:
    cell_kin_in: wp.array2d[wp.float64],
    particle_reaction_in: wp.array2d[wp.float64],
    # State out:
    cell_load_out: wp.array2d[wp.float64],
):
    """Sum the reactions of a cell's particles (paper Eq. 3), one tile block per cell, lanes over its
    particles: ``cell_load_out[c] = (F_z [N], M_x [N m], P_normal [W], P_friction [W], U_elastic [J],
    P_z = F_z w_dot [W], P_moment = M_x theta_dot [W])``."""
    c, lane = wp.tid()
    s = cell_particle_start[c]
    fz = wp.float64(0.0)
    mx = wp.float64(0.0)
    pn = wp.float64(0.0)
    pf = wp.float64(0.0)
    u = wp.float64(0.0)
    for k in range(lane, cell_particle_count[c], wp.block_dim()):
        fz = fz + particle_reaction_in[s + k, 0]
        mx = mx + particle_reaction_in[s + k, 1]
        pn = pn + particle_reaction_in[s + k, 2]
        pf = pf + particle_reaction_in[s + k, 3]
        u = u + particle_reaction_in[s + k, 4]
    s_fz = wp.tile_sum(wp.tile(fz))
    s_mx = wp.tile_sum(wp.tile(mx))
    s_pn = wp.tile_sum(wp.tile(pn))
    s_pf = wp.tile_sum(wp.tile(pf))
    s_u = wp.tile_sum(wp.tile(u))
    if lane == 0:
        fz = s_fz[0]
        mx = s_mx[0]
        cell_load_out[c, 0] = fz
        cell_load_out[c, 1] = mx
        cell_load_out[c, 2] = s_pn[0]
        cell_load_out[c, 3] = s_pf[0]
        cell_load_out[c, 4] = s_u[0]
        cell_load_out[c, 5] = fz * cell_kin_in[c, 2]
        cell_load_out[c, 6] = mx * cell_kin_in[c, 3]


@wp.func
def rk4_weight(stage: wp.int32):
    """RK4 weights b = (1, 2, 2, 1) (to be scaled by dt/6)."""
    if stage == 1 or stage == 2:
        return wp.float64(2.0)
    return wp.float64(1.0)


@wp.func
def rk4_next_c(stage: wp.int32):
    """Fraction of dt at which the next stage is evaluated: (1/2, 1/2, 1)."""
    if stage == 2:
        return wp.float64(1.0)
    return wp.float64(0.5)


@wp.kernel
def modal_stage(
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
    dt: wp.float64,
    c_stage: wp.float64,
    stage: wp.int32,
    # State in:
    step: wp.array[wp.int64],
    cell_load_in: wp.array2d[wp.float64],
    # State (RK4 buffers, updated in place by the thread that owns the entry):
    modal_q0: wp.array2d[wp.float64],
    modal_qd0: wp.array2d[wp.float64],
    modal_q_stage: wp.array2d[wp.float64],
    modal_qd_stage: wp.array2d[wp.float64],
    modal_acc: wp.array3d[wp.float64],
    # State out:
    mode_power_out: wp.array3d[wp.float64],
):
    """One RK4 stage of the modal equations (paper Eq. 2), one tile block per (case, mode), lanes over
    the case's cells:

    q_dd + 2 zeta omega q_d + omega^2 q = (sum_j psi(y_j) F_j + [psi'(y_j) M_j] + psi(y_e) f_e(t)) / m

    and the powers of the drive and of the modal damping of this mode [W] and the drive force f_e [N]
    into ``mode_power_out[case, m] = (P_drive, P_modal, f_e)``; lane 0 updates the RK4 buffers. Rig
    cases keep their modal state at rest (powers zero).
    """
    case, m, lane = wp.tid()
    beam = case_kind[case] == 0
    n_cells = case_cell_count[case]
    if not beam:
        n_cells = 0
    acc = wp.float64(0.0)
    c0 = case_cell_start[case]
    for k in range(lane, n_cells, wp.block_dim()):
        c = c0 + k
        acc = acc + cell_psi[c, m] * cell_load_in[c, 0] + moment_feedback * cell_dpsi[c, m] * cell_load_in[c, 1]
    tot = wp.tile_sum(wp.tile(acc))
    cells = tot[0]  # modal load of the cells [N]
    if lane != 0:
        return
    if not beam:
        mode_power_out[case, m, 0] = wp.float64(0.0)
        mode_power_out[case, m, 1] = wp.float64(0.0)
        mode_power_out[case, m, 2] = wp.float64(0.0)
        return
    t = stage_time(step, c_stage, dt)
    fe = catmull_rom(drive_samples, case, t, drive_rate)
    load = drive_psi[case, m] * fe + cells
    om = modal_omega[case, m]
    mass = modal_mass[case, m]
    q = modal_q_stage[case, m]
    qd = modal_qd_stage[case, m]
    two_zeta_om = wp.float64(2.0) * modal_zeta[case, m] * om
    qdd = load / mass - two_zeta_om * qd - om * om * q
    mode_power_out[case, m, 0] = drive_psi[case, m] * fe * qd
    mode_power_out[case, m, 1] = two_zeta_om * mass * qd * qd
    mode_power_out[case, m, 2] = fe

    b = rk4_weight(stage)
    aq = modal_acc[case, m, 0] + b * qd
    aqd = modal_acc[case, m, 1] + b * qdd
    if stage < 3:
        cn = rk4_next_c(stage) * dt
        modal_q_stage[case, m] = modal_q0[case, m] + cn * qd
        modal_qd_stage[case, m] = modal_qd0[case, m] + cn * qdd
        modal_acc[case, m, 0] = aq
        modal_acc[case, m, 1] = aqd
    else:
        h = dt / wp.float64(6.0)
        qn = modal_q0[case, m] + h * aq
        qdn = modal_qd0[case, m] + h * aqd
        modal_q0[case, m] = qn
        modal_qd0[case, m] = qdn
        modal_q_stage[case, m] = qn
        modal_qd_stage[case, m] = qdn
        modal_acc[case, m, 0] = wp.float64(0.0)
        modal_acc[case, m, 1] = wp.float64(0.0)


@wp.kernel
def energy_stage(
    # Model:
    case_cell_start: wp.array[wp.int32],
    case_cell_count: wp.array[wp.int32],
    dt: wp.float64,
    stage: wp.int32,
    # State in:
    cell_load_in: wp.array2d[wp.float64],
    mode_power_in: wp.array3d[wp.float64],
    # State (RK4, in place):
    energy0: wp.array2d[wp.float64],
    energy_acc: wp.array2d[wp.float64],
    step: wp.array[wp.int64],
):
    """RK4 quadrature of the energy ledger of each case (one tile block per case, lanes over its cells
    and modes; lane 0 updates the ledger):
    ``energy0[case] = (W_drive, D_modal, D_normal, D_friction, W_cell_z, W_cell_moment)`` [J], where
    W_cell_* is the work of the particles' reactions on the cells (heave and rotation), and
    ``energy0[case, 6]`` the drive impulse [N s] (its increments over a record interval give the
    interval-mean force, consistent with velocity increments) and ``energy0[case, 7]`` the impulse of
    the particles' total vertical force on the cells [N s]. The block of
    case 0 advances the step counter after the last stage."""
    case, lane = wp.tid()
    nb = wp.block_dim()
    pdrive = wp.float64(0.0)
    pmodal = wp.float64(0.0)
    for m in range(lane, mode_power_in.shape[1], nb):
        pdrive = pdrive + mode_power_in[case, m, 0]
        pmodal = pmodal + mode_power_in[case, m, 1]
    pn = wp.float64(0.0)
    pf = wp.float64(0.0)
    pz = wp.float64(0.0)
    pm = wp.float64(0.0)
    fz = wp.float64(0.0)
    c0 = case_cell_start[case]
    for k in range(lane, case_cell_count[case], nb):
        c = c0 + k
        fz = fz + cell_load_in[c, 0]
        pn = pn + cell_load_in[c, 2]
        pf = pf + cell_load_in[c, 3]
        pz = pz + cell_load_in[c, 5]
        pm = pm + cell_load_in[c, 6]
    s_pdrive = wp.tile_sum(wp.tile(pdrive))
    s_pmodal = wp.tile_sum(wp.tile(pmodal))
    s_pn = wp.tile_sum(wp.tile(pn))
    s_pf = wp.tile_sum(wp.tile(pf))
    s_pz = wp.tile_sum(wp.tile(pz))
    s_pm = wp.tile_sum(wp.tile(pm))
    s_fz = wp.tile_sum(wp.tile(fz))
    pdrive = s_pdrive[0]
    pmodal = s_pmodal[0]
    pn = s_pn[0]
    pf = s_pf[0]
    pz = s_pz[0]
    pm = s_pm[0]
    fz = s_fz[0]
    if lane != 0:
        return
    b = rk4_weight(stage)
    energy_acc[case, 0] = energy_acc[case, 0] + b * pdrive
    energy_acc[case, 1] = energy_acc[case, 1] + b * pmodal
    energy_acc[case, 2] = energy_acc[case, 2] + b * pn
    energy_acc[case, 3] = energy_acc[case, 3] + b * pf
    energy_acc[case, 4] = energy_acc[case, 4] + b * pz
    energy_acc[case, 5] = energy_acc[case, 5] + b * pm
    energy_acc[case, 6] = energy_acc[case, 6] + b * mode_power_in[case, 0, 2]
    energy_acc[case, 7] = energy_acc[case, 7] + b * fz
    if stage == 3:
        h = dt / wp.float64(6.0)
        for k in range(8):
            energy0[case, k] = energy0[case, k] + h * energy_acc[case, k]
            energy_acc[case, k] = wp.float64(0.0)
        if case == 0:
            step[0] = step[0] + wp.int64(1)
