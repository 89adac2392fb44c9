"""Contact physics of the particles: Tsuji normal force, regularised Coulomb friction, and the
per-particle force kernel over all cells of all cases at once.

Precision: float64 throughout. Indentations under the particles' own weight are ~1e-8 m against
positions of ~1e-2 m (cell-relative), which float32 (ulp ~1e-9 m at 1 cm) resolves only to ~10 %;
the H100's full-rate FP64 and the latency-bound workload make float64 cost little.
"""

import sys

import warp as wp

wp.set_module_options({"enable_backward": False})

_ZERO = wp.constant(wp.float64(0.0))
_HALF = wp.constant(wp.float64(0.5))
_ONE = wp.constant(wp.float64(1.0))
_FIFTH = wp.constant(wp.float64(0.2))
_TWO_FIFTHS = wp.constant(wp.float64(0.4))


# Roots and reciprocals of the contact law on CUDA: a float32 approximation (PTX ``.approx``, ~2^-22) refined by
# two Newton steps in float64 (within 1 ulp for arguments in float32's normal range, ~1.2e-38 .. 3e38, which every
# radius, mass, overlap and squared distance of a contact is in: overlaps are at least one ulp of a reach, ~4e-22 m
# at r = 1e-6 m; zero or subnormal arguments give NaN, which the callers never pass). Unlike CUDA's correctly rounded ``sqrt`` and
# division they have no slow path, so no branch and reconvergence point on the contact's chain of dependent work.
_RSQRT = """
#if defined(__CUDA_ARCH__)
float f = (float)x;
float r;
asm("rsqrt.approx.ftz.f32 %0, %1;" : "=f"(r) : "f"(f));
double y = (double)r;
double e = fma(-x * y, y, 1.0);
y = fma(0.5 * y, e, y);
e = fma(-x * y, y, 1.0);
return fma(0.5 * y, e, y);
#else
return 1.0 / ::sqrt(x);
#endif
"""


@wp.func_native(_RSQRT)
def rsqrt(x: wp.float64) -> wp.float64:
    """``1 / sqrt(x)`` for ``x`` in float32's normal range (within 1 ulp on CUDA: see the note above)."""
    ...


_SQRT_BY = """
#if defined(__CUDA_ARCH__)
double s = x * y;
return fma(0.5 * y, fma(-s, s, x), s);
#else
return ::sqrt(x);
#endif
"""


@wp.func_native(_SQRT_BY)
def sqrt_by(x: wp.float64, y: wp.float64) -> wp.float64:
    """``sqrt(x)`` given ``y = rsqrt(x)``: on CUDA ``x y`` corrected by the exactly computed residual (one Newton
    step: within 0.5 ulp but for rare ties; the overlap ``r_i + r_j - |d|`` cancels, so its distance is
    rounded this well), on the CPU the correctly rounded square root."""
    ...


_RQRT = """
#if defined(__CUDA_ARCH__)
float f = (float)x;
float r;
asm("sqrt.approx.ftz.f32 %0, %1;" : "=f"(r) : "f"(f));
asm("rsqrt.approx.ftz.f32 %0, %0;" : "+f"(r));
double u = (double)r;
double u2 = u * u;
double e = fma(-x * u2, u2, 1.0);
u = fma(0.25 * u, e, u);
u2 = u * u;
e = fma(-x * u2, u2, 1.0);
return fma(0.25 * u, e, u);
#else
return 1.0 / ::sqrt(::sqrt(x));
#endif
"""


@wp.func_native(_RQRT)
def rqrt(x: wp.float64) -> wp.float64:
    """``x^(-1/4)`` for ``x`` in float32's normal range (within 1 ulp on CUDA): the overlap's roots of the Tsuji
    law, ``delta^(1/2) = delta u^2`` and ``delta^(1/4) = delta^(1/2) u``, from one chain."""
    ...


_RCP = """
#if defined(__CUDA_ARCH__)
float f = (float)x;
float r;
asm("rcp.approx.ftz.f32 %0, %1;" : "=f"(r) : "f"(f));
double y = (double)r;
double e = fma(-x, y, 1.0);
y = fma(y, e, y);
e = fma(-x, y, 1.0);
return fma(y, e, y);
#else
return 1.0 / x;
#endif
"""


@wp.func_native(_RCP)
def recip(x: wp.float64) -> wp.float64:
    """``1 / x`` for ``|x|`` in float32's normal range up to ~8.5e37 (above, the float32 reciprocal flushes to zero;
    within 1 ulp on CUDA)."""
    ...


@wp.func
def coulomb_friction(v_t: wp.vec3d, fn: wp.float64, mu: wp.float64, m_eff: wp.float64, rate: wp.float64):
    """Tangential force [N] opposing the tangential slip velocity ``v_t`` [m/s] (paper Eqs. 21-23).

    Coulomb sliding ``-mu |F_n| v_t/|v_t|``, regularised at vanishing slip by a viscous law of rate
    ``rate`` [1/s]: ``|F_t| = min(mu F_n, m_eff rate |v_t|)``, so that a slip below
    ``mu F_n / (m_eff rate)`` is damped out smoothly instead of chattering: the force is
    ``-min(mu F_n / |v_t|, m_eff rate) v_t``.
    """
    # |v_t| from its square floored at 1e-30 m^2/s^2 (1e-15 m/s, far inside the viscous branch, where the force is
    # m_eff rate v_t unless mu F_n < 1e-15 m_eff rate, a force error under 1e-25 N), so that a vanishing slip
    # needs no branch
    inv = rsqrt(wp.max(wp.dot(v_t, v_t), wp.float64(1.0e-30)))
    return v_t * (-wp.min(mu * fn * inv, m_eff * rate))


@wp.func
def tsuji_force_roots(delta: wp.float64, sq: wp.float64, q: wp.float64, delta_dot: wp.float64, kn: wp.float64,
                      eta: wp.float64):
    """Magnitude of the Tsuji normal contact force [N] (paper Eq. 16, with Tsuji 1992's sqrt(m* k_n)):

    F = k_n delta^(3/2) + eta delta^(1/4) delta_dot,   eta = alpha sqrt(m* k_n)   [N s m^-5/4],

    clipped at zero so that a separating contact does not attract, given the overlap ``delta`` [m] (> 0 in
    contact) and its roots ``sq = delta^(1/2)``, ``q = delta^(1/4)``; ``delta_dot`` [m/s] is its rate (> 0
    approaching). The elastic energy of the contact is ``2/5 k_n delta^(5/2)``.
    """
    return wp.max(kn * delta * sq + eta * q * delta_dot, _ZERO)


@wp.func
def rotate_x(v: wp.vec3d, c: wp.float64, s: wp.float64):
    """Rotate ``v`` about the x axis by the angle with cosine ``c`` and sine ``s``."""
    return wp.vec3d(v[0], c * v[1] - s * v[2], s * v[1] + c * v[2])


@wp.func
def pair_overlap(pi: wp.vec3d, ri: wp.float64, pj: wp.vec3d, rj: wp.float64):
    """Whether particles i and j (centres [m], radii [m]) overlap (1 or 0), their separation ``pj - pi`` [m], its
    reciprocal length [1/m] and the overlap [m]."""
    d = pj - pi
    dist2 = wp.dot(d, d)
    reach = ri + rj
    if dist2 >= reach * reach or dist2 <= _ZERO:
        return 0, d, _ZERO, _ZERO
    # the overlap from the distance rounded as a square root is (it cancels: reach - dist ~ 1e-8 m against
    # 2.5e-3 m) and the normal from the reciprocal square root, both from one chain
    inv = rsqrt(dist2)
    delta = reach - sqrt_by(dist2, inv)
    if delta <= _ZERO:  # dist2 just under reach^2 whose root rounds to reach
        return 0, d, _ZERO, _ZERO
    return 1, d, inv, delta


@wp.func
def pair_kinematics(pi: wp.vec3d, vi: wp.vec3d, wi: wp.vec3d, ri: wp.float64, pj: wp.vec3d, vj: wp.vec3d,
                    wj: wp.vec3d, rj: wp.float64):
    """The kinematics of the contact of particle i with particle j: whether they touch (1 or 0), the normal from i
    to j, the overlap [m], the relative velocity of the contact point [m/s], and the lever arms [m] of i and j
    (from each centre to the contact point)."""
    touch, d, inv, delta = pair_overlap(pi, ri, pj, rj)
    if touch == 0:
        z = wp.vec3d(_ZERO, _ZERO, _ZERO)
        return 0, z, _ZERO, z, _ZERO, _ZERO
    n = d * inv
    ai = ri - _HALF * delta
    aj = rj - _HALF * delta
    return 1, n, delta, vi - vj + wp.cross(ai * wi + aj * wj, n), ai, aj


@wp.func
def pair_factors(ri: wp.float64, rj: wp.float64, mi: wp.float64, mj: wp.float64):
    """The two factors ``a``, ``b`` of the Hertz stiffness ``k = kn_factor a / sqrt(b)`` of a pair of particles
    (radii [m]; ``k = kn_factor sqrt(ri rj / (ri + rj))``) and its effective mass [kg] (masses [kg])."""
    rr = ri * rj
    return rr, rr * (ri + rj), mi * mj * recip(mi + mj)


@wp.func
def pair_geometry(pi: wp.vec3d, vi: wp.vec3d, wi: wp.vec3d, ri: wp.float64, mi: wp.float64,
                  pj: wp.vec3d, vj: wp.vec3d, wj: wp.vec3d, rj: wp.float64, mj: wp.float64):
    """The kinematics of the contact of particle i with particle j (:func:`pair_kinematics`) and the factors of its
    law (:func:`pair_factors`): whether they touch (1 or 0), the normal from i to j, the overlap [m], the relative
    velocity of the contact point [m/s], the two factors ``a``, ``b`` of the Hertz stiffness
    ``k = kn_factor a / sqrt(b)``, the effective mass [kg], and the lever arms [m] of i and j."""
    touch, n, delta, v_rel, ai, aj = pair_kinematics(pi, vi, wi, ri, pj, vj, wj, rj)
    ka, kb, m_eff = pair_factors(ri, rj, mi, mj)
    return touch, n, delta, v_rel, ka, kb, m_eff, ai, aj


@wp.func
def wall_overlap(pi: wp.vec3d, ri: wp.float64, normal: wp.vec3d, offset: wp.float64, w: wp.float64, cs: wp.float64,
                 sn: wp.float64, wd: wp.float64, thd: wp.float64):
    """Whether a particle (centre [m], radius [m]) overlaps one plane of its cell (see :func:`wall_contact_cs`; 1 or
    0), the plane's normal (inertial axes, into the plane), the overlap [m], the contact point relative to the cell
    centre [m], the gap [m] from the particle's centre to the plane (its lever arm) and the wall's velocity at the
    contact point [m/s]."""
    z = wp.vec3d(_ZERO, _ZERO, _ZERO)
    rel = pi - wp.vec3d(_ZERO, _ZERO, w)
    gap = offset - wp.dot(normal, rotate_x(rel, cs, -sn))
    delta = ri - gap
    if delta <= _ZERO:
        return 0, z, _ZERO, z, _ZERO, z
    n = rotate_x(normal, cs, sn)
    arm = rel + gap * n  # contact point relative to the cell centre
    return 1, n, delta, arm, gap, wp.vec3d(_ZERO, -thd * arm[2], wd + thd * arm[1])


@wp.func
def wall_geometry(pi: wp.vec3d, vi: wp.vec3d, wi: wp.vec3d, ri: wp.float64, normal: wp.vec3d, offset: wp.float64,
                  w: wp.float64, cs: wp.float64, sn: wp.float64, wd: wp.float64, thd: wp.float64):
    """The kinematics of the contact of a particle with one plane of its cell (:func:`wall_overlap`): whether they
    touch (1 or 0), the plane's normal (inertial axes, into the plane), the overlap [m], the relative velocity of the
    contact point [m/s], the contact point relative to the cell centre [m], and the gap [m] from the particle's
    centre to the plane (its lever arm)."""
    touch, n, delta, arm, gap, v_wall = wall_overlap(pi, ri, normal, offset, w, cs, sn, wd, thd)
    if touch == 0:
        z = wp.vec3d(_ZERO, _ZERO, _ZERO)
        return 0, z, _ZERO, z, z, _ZERO
    return 1, n, delta, vi + wp.cross(gap * wi, n) - v_wall, arm, gap


@wp.func
def law_constants(kn_factor: wp.float64, ka: wp.float64, kb: wp.float64, alpha: wp.float64, m_eff: wp.float64):
    """The Hertz stiffness ``k = kn_factor ka / sqrt(kb)`` [N m^-3/2] (paper Eqs. 18-19) and the Tsuji damping
    coefficient ``eta = alpha sqrt(m_eff k)`` of a contact of effective mass ``m_eff`` [kg]."""
    kn = kn_factor * ka * rsqrt(kb)
    mk = m_eff * kn
    return kn, alpha * mk * rsqrt(mk)


@wp.func
def contact_law(n: wp.vec3d, delta: wp.float64, v_rel: wp.vec3d, kn: wp.float64, eta: wp.float64, mu: wp.float64,
                m_eff: wp.float64, rate: wp.float64):
    """The contact law (paper Eqs. 16-23) of a touching contact of normal ``n``, overlap ``delta`` [m] and
    contact-point relative velocity ``v_rel`` [m/s], of stiffness ``kn`` and damping coefficient ``eta``
    (:func:`law_constants`) and effective mass ``m_eff`` [kg]: the force on the particle [N], the elastic part
    ``k delta^(3/2)`` of the normal force and the normal force itself [N], the friction force [N], the slip
    velocity [m/s] and the normal rate [m/s]."""
    u = rqrt(delta)
    sq = delta * u * u
    delta_dot = wp.dot(v_rel, n)
    fe = kn * delta * sq  # the elastic part k_n delta^(3/2)
    fn = tsuji_force_roots(delta, sq, sq * u, delta_dot, kn, eta)
    v_t = v_rel - delta_dot * n
    ft = coulomb_friction(v_t, fn, mu, m_eff, rate)
    return ft - fn * n, fe, fn, ft, v_t, delta_dot


@wp.func
def contact_response(n: wp.vec3d, delta: wp.float64, v_rel: wp.vec3d, kn_factor: wp.float64, ka: wp.float64,
                     kb: wp.float64, alpha: wp.float64, mu: wp.float64, m_eff: wp.float64, rate: wp.float64):
    """:func:`contact_law` with the stiffness ``k = kn_factor ka / sqrt(kb)`` and the damping coefficient of
    :func:`law_constants`."""
    kn, eta = law_constants(kn_factor, ka, kb, alpha, m_eff)
    return contact_law(n, delta, v_rel, kn, eta, mu, m_eff, rate)


@wp.func
def pair_contact(pi: wp.vec3d, vi: wp.vec3d, wi: wp.vec3d, ri: wp.float64, mi: wp.float64,
                 pj: wp.vec3d, vj: wp.vec3d, wj: wp.vec3d, rj: wp.float64, mj: wp.float64,
                 kn_factor: wp.float64, alpha: wp.float64, mu: wp.float64, rate: wp.float64):
    """Contact of particle i with particle j (paper Eqs. 6, 16-18, 20-23): force [N] on i (j gets its
    negative), torques [N m] on i and on j, and i's half of the pair's dissipated powers [W] (normal,
    friction) and elastic energy [J]. The torque on j is bitwise the one j's own evaluation gives."""
    z = wp.vec3d(_ZERO, _ZERO, _ZERO)
    touch, n, delta, v_rel, ka, kb, m_star, ai, aj = pair_geometry(pi, vi, wi, ri, mi, pj, vj, wj, rj, mj)
    if touch == 0:
        return z, z, z, _ZERO, _ZERO, _ZERO
    fc, fe, fn, ft, v_t, delta_dot = contact_response(n, delta, v_rel, kn_factor, ka, kb, alpha, mu, m_star, rate)
    pn = _HALF * (fn - fe) * delta_dot
    pf = -_HALF * wp.dot(ft, v_t)
    return fc, wp.cross(ai * n, fc), wp.cross(aj * n, fc), pn, pf, _FIFTH * fe * delta


@wp.func
def wall_contact(pi: wp.vec3d, vi: wp.vec3d, wi: wp.vec3d, ri: wp.float64, mi: wp.float64,
                 normal: wp.vec3d, offset: wp.float64, w: wp.float64, th: wp.float64, wd: wp.float64,
                 thd: wp.float64, kn_factor: wp.float64, alpha: wp.float64, mu: wp.float64, rate: wp.float64):
    """Contact of a particle with one plane ``normal . x' <= offset`` of its cell (body frame), the cell
    heaving by ``w`` [m] and rotated by ``th`` [rad] about x, with rates ``wd``, ``thd`` (paper Eqs.
    8-14, 16, 19, 21-23). Returns the force [N] and torque [N m] on the particle, the vertical force [N]
    and moment about x [N m] on the cell, the dissipated powers [W] and the elastic energy [J]."""
    return wall_contact_cs(pi, vi, wi, ri, mi, normal, offset, w, wp.cos(th), wp.sin(th), wd, thd, kn_factor, alpha,
                           mu, rate)


@wp.func
def wall_contact_cs(pi: wp.vec3d, vi: wp.vec3d, wi: wp.vec3d, ri: wp.float64, mi: wp.float64,
                    normal: wp.vec3d, offset: wp.float64, w: wp.float64, cs: wp.float64, sn: wp.float64,
                    wd: wp.float64, thd: wp.float64, kn_factor: wp.float64, alpha: wp.float64, mu: wp.float64,
                    rate: wp.float64):
    """:func:`wall_contact` with the cell rotation given by its cosine ``cs`` and sine ``sn``."""
    z = wp.vec3d(_ZERO, _ZERO, _ZERO)
    touch, n, delta, v_rel, arm, gap = wall_geometry(pi, vi, wi, ri, normal, offset, w, cs, sn, wd, thd)
    if touch == 0:
        return z, z, _ZERO, _ZERO, _ZERO, _ZERO, _ZERO
    # k = kn_factor sqrt(ri)
    fc, fe, fn, ft, v_t, delta_dot = contact_response(n, delta, v_rel, kn_factor, ri, ri, alpha, mu, mi, rate)
    # reaction on the cell: -fc at the contact point
    fz = -fc[2]
    mx = -(arm[1] * fc[2] - arm[2] * fc[1])
    pn = (fn - fe) * delta_dot
    return fc, wp.cross(gap * n, fc), fz, mx, pn, -wp.dot(ft, v_t), _TWO_FIFTHS * fe * delta


def particle_forces_kernel(law):
    """The kernel ``eval_particle_forces`` with the contact law of the module ``law`` (its ``pair_contact``
    and ``wall_contact``: this module's float64 law, or :mod:`.contact_f32`), one compiled kernel each."""
    pair_contact = law.pair_contact
    wall_contact = law.wall_contact

    def eval_particle_forces(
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
        """Contact force and torque on each particle from the other particles of its cell and from the
        cell's planes (paper Eqs. 4-7, 12-23), one thread per particle over all cells of all cases.

        Particle positions are relative to the rest position of their cell centre, in inertial axes.
        ``cell_kin_in[c] = (w, theta, w_dot, theta_dot)`` is the cell's heave [m], its rotation about x
        [rad] (the beam slope), and their rates. ``case_contact[case] = (kn_pp_factor, kn_pw_factor,
        alpha_pp, alpha_pw, mu_pp, mu_pw)`` with the factors ``4/3 E*`` [Pa] of Eqs. 18-19.

        ``particle_reaction_out[i] = (F_z, M_x, P_normal, P_friction, U_elastic)``: vertical force [N] and
        moment about the cell's x axis [N m] that particle i exerts on the cell walls, the power [W]
        dissipated by normal damping and by friction in its contacts, and the elastic energy [J] stored in
        them (pair contacts count half for each partner so that sums over particles are totals).
        """
        i = wp.tid()
        c = particle_cell[i]
        case = cell_case[c]
        ri = particle_radius[i]
        mi = particle_mass[i]
        pi = particle_q_in[i]
        vi = particle_qd_in[i]
        wi = particle_w_in[i]
        f = wp.vec3d(_ZERO, _ZERO, _ZERO)
        tq = wp.vec3d(_ZERO, _ZERO, _ZERO)
        p_normal = _ZERO
        p_friction = _ZERO
        u_elastic = _ZERO
        start = cell_particle_start[c]
        for k in range(cell_particle_count[c]):
            j = start + k
            if j != i:
                fc, tc, _tj, pn, pf, u = pair_contact(pi, vi, wi, ri, mi, particle_q_in[j], particle_qd_in[j],
                                                 particle_w_in[j], particle_radius[j], particle_mass[j],
                                                 case_contact[case, 0], case_contact[case, 2], case_contact[case, 4],
                                                 friction_rate)
                f = f + fc
                tq = tq + tc
                p_normal = p_normal + pn
                p_friction = p_friction + pf
                u_elastic = u_elastic + u
        fz_wall = _ZERO
        mx_wall = _ZERO
        for k in range(plane_offset.shape[0]):
            fc, tc, fz, mx, pn, pf, u = wall_contact(pi, vi, wi, ri, mi, plane_normal[k], plane_offset[k],
                                                     cell_kin_in[c, 0], cell_kin_in[c, 1], cell_kin_in[c, 2],
                                                     cell_kin_in[c, 3], case_contact[case, 1], case_contact[case, 3],
                                                     case_contact[case, 5], friction_rate)
            f = f + fc
            tq = tq + tc
            fz_wall = fz_wall + fz
            mx_wall = mx_wall + mx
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

    return wp.kernel(eval_particle_forces, module="unique", module_options={"enable_backward": False})


eval_particle_forces = particle_forces_kernel(sys.modules[__name__])


def launch_particle_forces(model, kin, q, qd, w, f_out, t_out, reaction_out, record_cmd=False,
                           kernel=eval_particle_forces):
    """Host launcher of :func:`eval_particle_forces` (or another ``kernel`` of
    :func:`particle_forces_kernel`; no-op without particles); with ``record_cmd`` returns the recorded
    launch instead of running it."""
    if model.n_particles == 0:
        return None
    return wp.launch(
        kernel,
        dim=model.n_particles,
        inputs=[
            model.particle_cell,
            model.particle_radius,
            model.particle_mass,
            model.cell_case,
            model.cell_particle_start,
            model.cell_particle_count,
            model.plane_normal,
            model.plane_offset,
            model.case_contact,
            wp.float64(model.friction_rate),
            kin,
            q,
            qd,
            w,
        ],
        outputs=[f_out, t_out, reaction_out],
        device=model.device,
        record_cmd=record_cmd,
    )
