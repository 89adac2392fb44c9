"""RK4 update of the particles (paper Eqs. 4-5 integrated by classic RK4)."""

import warp as wp

from .modal import rk4_next_c, rk4_weight

wp.set_module_options({"enable_backward": False})


@wp.func
def rk4_particle_update(
    i: wp.int32,
    stage: wp.int32,
    dt: wp.float64,
    dq: wp.vec3d,
    dqd: wp.vec3d,
    dw: wp.vec3d,
    q0: wp.array[wp.vec3d],
    qd0: wp.array[wp.vec3d],
    w0: wp.array[wp.vec3d],
    q_stage: wp.array[wp.vec3d],
    qd_stage: wp.array[wp.vec3d],
    w_stage: wp.array[wp.vec3d],
    acc_q: wp.array[wp.vec3d],
    acc_qd: wp.array[wp.vec3d],
    acc_w: wp.array[wp.vec3d],
):
    """RK4 stage ``stage`` of particle ``i`` from its derivatives (dp/dt, dv/dt, d omega/dt): accumulate
    them with weight b, set the next stage state, or after the last stage the new state."""
    b = rk4_weight(stage)
    aq = acc_q[i] + b * dq
    aqd = acc_qd[i] + b * dqd
    aw = acc_w[i] + b * dw
    if stage < 3:
        cn = rk4_next_c(stage) * dt
        q_stage[i] = q0[i] + cn * dq
        qd_stage[i] = qd0[i] + cn * dqd
        w_stage[i] = w0[i] + cn * dw
        acc_q[i] = aq
        acc_qd[i] = aqd
        acc_w[i] = aw
    else:
        h = dt / wp.float64(6.0)
        qn = q0[i] + h * aq
        qdn = qd0[i] + h * aqd
        wn = w0[i] + h * aw
        q0[i] = qn
        qd0[i] = qdn
        w0[i] = wn
        q_stage[i] = qn
        qd_stage[i] = qdn
        w_stage[i] = wn
        z = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
        acc_q[i] = z
        acc_qd[i] = z
        acc_w[i] = z


@wp.kernel
def particle_stage(
    # Model:
    particle_mass: wp.array[wp.float64],
    particle_inv_inertia: wp.array[wp.float64],
    gravity: wp.vec3d,
    dt: wp.float64,
    stage: wp.int32,
    # State in:
    particle_f_in: wp.array[wp.vec3d],
    particle_t_in: wp.array[wp.vec3d],
    # State (RK4 buffers, in place, each thread its own particle):
    q0: wp.array[wp.vec3d],
    qd0: wp.array[wp.vec3d],
    w0: wp.array[wp.vec3d],
    q_stage: wp.array[wp.vec3d],
    qd_stage: wp.array[wp.vec3d],
    w_stage: wp.array[wp.vec3d],
    acc_q: wp.array[wp.vec3d],
    acc_qd: wp.array[wp.vec3d],
    acc_w: wp.array[wp.vec3d],
):
    """One RK4 stage for each particle: dp/dt = v, dv/dt = f/m + g, d omega/dt = I^-1 tau, with
    I = 2/5 m r^2. Stage states are overwritten after all forces of the stage are known."""
    i = wp.tid()
    rk4_particle_update(i, stage, dt, qd_stage[i], particle_f_in[i] * (wp.float64(1.0) / particle_mass[i]) + gravity,
                        particle_t_in[i] * particle_inv_inertia[i], q0, qd0, w0, q_stage, qd_stage, w_stage,
                        acc_q, acc_qd, acc_w)
