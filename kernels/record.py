"""Recorder sampling on the device: one row of the record buffer per call, no host copy."""

import warp as wp

wp.set_module_options({"enable_backward": False})

#: columns of the per-case sample: the 8 ledger integrals, then particle kinetic [J], gravitational
#: potential [J], contact elastic energy [J], total cell force F_z [N], total cell moment M_x [N m]
SAMPLE_COLUMNS = 13


@wp.kernel
def record_sample(
    # Model:
    case_cell_start: wp.array[wp.int32],
    case_cell_count: wp.array[wp.int32],
    cell_particle_start: wp.array[wp.int32],
    cell_particle_count: wp.array[wp.int32],
    particle_mass: wp.array[wp.float64],
    particle_inv_inertia: wp.array[wp.float64],
    gravity: wp.vec3d,
    row: wp.int32,
    # State in:
    particle_q: wp.array[wp.vec3d],
    particle_qd: wp.array[wp.vec3d],
    particle_w: wp.array[wp.vec3d],
    modal_q: wp.array2d[wp.float64],
    modal_qd: wp.array2d[wp.float64],
    energy: wp.array2d[wp.float64],
    cell_load: wp.array2d[wp.float64],
    # Out:
    rec_q: wp.array3d[wp.float64],
    rec_qd: wp.array3d[wp.float64],
    rec_case: wp.array3d[wp.float64],
):
    """Copy case ``case``'s modal state and ledger into row ``row`` of the buffers and sum its
    particles' energies (one thread per case). ``cell_load`` must hold the loads of the current state."""
    case = wp.tid()
    for m in range(modal_q.shape[1]):
        rec_q[row, case, m] = modal_q[case, m]
        rec_qd[row, case, m] = modal_qd[case, m]
    for k in range(8):
        rec_case[row, case, k] = energy[case, k]
    ke = wp.float64(0.0)
    pe = wp.float64(0.0)
    ue = wp.float64(0.0)
    fz = wp.float64(0.0)
    mx = wp.float64(0.0)
    c0 = case_cell_start[case]
    for kc in range(case_cell_count[case]):
        c = c0 + kc
        ue = ue + cell_load[c, 4]
        fz = fz + cell_load[c, 0]
        mx = mx + cell_load[c, 1]
        s = cell_particle_start[c]
        for kp in range(cell_particle_count[c]):
            i = s + kp
            mi = particle_mass[i]
            v = particle_qd[i]
            w = particle_w[i]
            ke = ke + wp.float64(0.5) * mi * wp.dot(v, v) + wp.float64(0.5) * wp.dot(w, w) / particle_inv_inertia[i]
            pe = pe - mi * wp.dot(gravity, particle_q[i])
    rec_case[row, case, 8] = ke
    rec_case[row, case, 9] = pe
    rec_case[row, case, 10] = ue
    rec_case[row, case, 11] = fz
    rec_case[row, case, 12] = mx
