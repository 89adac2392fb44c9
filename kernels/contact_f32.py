"""Float32 contact arithmetic: the physics of :mod:`warpdamp.kernels.contact` with the contact laws
evaluated in float32: the per-particle kernel of the precision measurement (``benchmarks/precision.py``,
``tests/test_precision.py``), and the law of the subcycled kernel with ``contact_precision = "float32"`` (its
owner layout: :func:`pair_kinematics`, :func:`wall_kinematics`, :func:`contact_terms`, with the PTX approximate
roots on CUDA).

Precision split (what stays float64 and why):

* float64 in, float64 out: positions, velocities, spins and the cell kinematics arrive as float64, and
  forces, torques, reactions and powers leave as float64 and are summed per particle in float64.
* float64 for the relative quantities that cancel: the pair separation ``pj - pi`` and its length, the
  overlap ``delta = r_i + r_j - |pj - pi|`` (~1e-8 m under gravity against 2.5e-3 m: float32's ulp at
  2.5e-3 m is 2.3e-10 m, 2 % of such an overlap), the wall gap ``offset - n . x'`` and its overlap, the
  contact point relative to the cell centre and the wall's velocity there, and the relative velocities
  ``vi - vj``, ``vi - v_wall`` (a ball resting on a floor moving at ~0.1 m/s slips at ~1e-5 m/s).
* float32 for the contact law itself: stiffness, damping coefficient, Tsuji normal force, friction,
  torques, the reactions on the cell, the dissipated powers and the elastic energy.

The normal-damping power is formed as the damping force times the rate (``eta delta^(1/4) delta_dot``,
or ``-k delta^(3/2)`` where the force is clipped), which equals ``(F_n - k delta^(3/2)) delta_dot`` of
the float64 kernel without its cancellation (in float32 that difference would lose the small damping
force of a resting contact).
"""

import sys

import warp as wp

from . import contact

wp.set_module_options({"enable_backward": False})

_ZERO = wp.constant(wp.float32(0.0))
_HALF = wp.constant(wp.float32(0.5))
_ZERO64 = wp.constant(wp.float64(0.0))


@wp.func
def to_f32(v: wp.vec3d):
    """``v`` rounded to float32."""
    return wp.vec3f(wp.float32(v[0]), wp.float32(v[1]), wp.float32(v[2]))


@wp.func
def to_f64(v: wp.vec3f):
    """``v`` widened to float64 (exact)."""
    return wp.vec3d(wp.float64(v[0]), wp.float64(v[1]), wp.float64(v[2]))


@wp.func
def tsuji_normal_force(delta: wp.float32, delta_dot: wp.float32, kn: wp.float32, eta: wp.float32):
    """Float32 :func:`warpdamp.kernels.contact.tsuji_force_roots` (paper Eq. 16, Tsuji 1992's
    sqrt(m* k_n)): F = max(0, k_n delta^(3/2) + eta delta^(1/4) delta_dot) [N]."""
    sq = wp.sqrt(delta)
    f = kn * delta * sq + eta * wp.sqrt(sq) * delta_dot
    return wp.max(f, _ZERO)


@wp.func
def damping_force(delta: wp.float32, delta_dot: wp.float32, kn: wp.float32, eta: wp.float32):
    """The normal force minus its elastic part, F_n - k_n delta^(3/2) [N], without cancellation:
    ``eta delta^(1/4) delta_dot`` while F_n > 0, ``-k_n delta^(3/2)`` where F_n is clipped at zero."""
    sq = wp.sqrt(delta)
    fe = kn * delta * sq
    fd = eta * wp.sqrt(sq) * delta_dot
    if fe + fd > _ZERO:
        return fd
    return -fe


@wp.func
def coulomb_friction(v_t: wp.vec3f, fn: wp.float32, mu: wp.float32, m_eff: wp.float32, rate: wp.float32):
    """Float32 :func:`warpdamp.kernels.contact.coulomb_friction` (paper Eqs. 21-23): tangential force [N]
    ``-min(mu F_n, m_eff rate |v_t|) v_t/|v_t|``."""
    speed = wp.length(v_t)
    if speed <= wp.float32(1.0e-30):
        return wp.vec3f(_ZERO, _ZERO, _ZERO)
    ft = wp.min(mu * fn, m_eff * rate * speed)
    return v_t * (-ft / speed)


@wp.func
def elastic_energy(delta: wp.float32, kn: wp.float32):
    """Hertz elastic energy stored in a contact [J]: U = 2/5 k_n delta^(5/2) (float32)."""
    return wp.float32(0.4) * kn * delta * delta * wp.sqrt(delta)


# Roots of the law on CUDA from the float32 PTX approximations (~2^-22 relative, no slow path and so no branch
# on the contact's chain); on the CPU the IEEE float32 operations.
def _approx32(op: str, cpu: str) -> str:
    """The native snippet of a float32 function of ``x``: the PTX ``op.approx.ftz.f32`` on CUDA, ``cpu`` on the CPU."""
    return f"""
#if defined(__CUDA_ARCH__)
float r;
asm("{op}.approx.ftz.f32 %0, %1;" : "=f"(r) : "f"(x));
return r;
#else
return {cpu};
#endif
"""


@wp.func_native(_approx32("rsqrt", "1.0f / ::sqrtf(x)"))
def fast_rsqrt(x: wp.float32) -> wp.float32:
    """``1 / sqrt(x)`` in float32 (the PTX approximation on CUDA) for ``x`` in float32's normal range."""
    ...


@wp.func_native(_approx32("sqrt", "::sqrtf(x)"))
def fast_sqrt(x: wp.float32) -> wp.float32:
    """``sqrt(x)`` in float32 (the PTX approximation on CUDA) for ``x`` in float32's normal range or zero."""
    ...


@wp.func_native(_approx32("rcp", "1.0f / x"))
def fast_rcp(x: wp.float32) -> wp.float32:
    """``1 / x`` in float32 (the PTX approximation on CUDA) for ``|x|`` in float32's normal range."""
    ...


@wp.func
def pair_constants(kn_factor: wp.float32, alpha: wp.float32, ri: wp.float32, rj: wp.float32, mi: wp.float32,
                   mj: wp.float32):
    """The Hertz stiffness ``k = kn_factor sqrt(ri rj / (ri + rj))`` [N m^-3/2] (paper Eq. 18), the Tsuji damping
    coefficient ``eta = alpha sqrt(m* k)`` and the effective mass ``m* = mi mj / (mi + mj)`` [kg] of a pair of
    particles (radii [m], masses [kg]), in float32."""
    rr = ri * rj
    kn = kn_factor * rr * fast_rsqrt(rr * (ri + rj))
    me = mi * mj * fast_rcp(mi + mj)
    return kn, alpha * fast_sqrt(me * kn), me


@wp.func
def wall_constants(kn_factor: wp.float32, alpha: wp.float32, ri: wp.float32, mi: wp.float32):
    """The stiffness ``k = kn_factor sqrt(ri)`` [N m^-3/2] (paper Eq. 19) and the damping coefficient
    ``eta = alpha sqrt(mi k)`` of a particle against a plane (its effective mass is its own, ``mi``), in float32."""
    kn = kn_factor * fast_sqrt(ri)
    return kn, alpha * fast_sqrt(mi * kn)


@wp.func
def pair_kinematics(pi: wp.vec3d, vi: wp.vec3d, wi: wp.vec3f, ri: wp.float64, pj: wp.vec3d, vj: wp.vec3d,
                    wj: wp.vec3d, rj: wp.float64):
    """The kinematics of the contact of particle i (spin ``wi`` in float32) with particle j for the float32 law, as
    :func:`pair_contact` forms them (separation, distance, overlap and ``vi - vj`` in float64; the normal, the lever
    arms and the relative velocity of the contact point then rounded to float32): ``(touch, normal, overlap,
    v_rel, arm_i, arm_j)``."""
    touch, d, inv, delta = contact.pair_overlap(pi, ri, pj, rj)
    if touch == 0:
        z = wp.vec3f(_ZERO, _ZERO, _ZERO)
        return 0, z, _ZERO, z, _ZERO, _ZERO
    n = to_f32(d * inv)
    d32 = wp.float32(delta)
    ai = wp.float32(ri) - _HALF * d32
    aj = wp.float32(rj) - _HALF * d32
    return 1, n, d32, to_f32(vi - vj) + wp.cross(ai * wi + aj * to_f32(wj), n), ai, aj


@wp.func
def wall_kinematics(pi: wp.vec3d, vi: wp.vec3d, wi: wp.vec3f, ri: wp.float64, normal: wp.vec3d, offset: wp.float64,
                    w: wp.float64, cs: wp.float64, sn: wp.float64, wd: wp.float64, thd: wp.float64):
    """The kinematics of the contact of a particle (spin ``wi`` in float32) with one plane of its cell for the float32
    law, as :func:`wall_contact_cs` forms them (gap, overlap, contact point, the wall's velocity there and
    ``vi - v_wall`` in float64; the normal, the relative velocity of the contact point and the lever arm then
    rounded to float32): ``(touch, normal, overlap, v_rel, contact point from the cell centre [m], lever arm)``."""
    touch, n64, delta, arm, gap, v_wall = contact.wall_overlap(pi, ri, normal, offset, w, cs, sn, wd, thd)
    if touch == 0:
        z = wp.vec3f(_ZERO, _ZERO, _ZERO)
        return 0, z, _ZERO, z, arm, _ZERO
    n = to_f32(n64)
    g = wp.float32(gap)
    return 1, n, wp.float32(delta), to_f32(vi - v_wall) + wp.cross(g * wi, n), arm, g


@wp.func
def contact_terms(n: wp.vec3f, d: wp.float32, v: wp.vec3f, kn: wp.float32, eta: wp.float32, me: wp.float32,
                  mu: wp.float32, rate: wp.float32, arm_i: wp.float32):
    """The law of :func:`warpdamp.kernels.contact.contact_response` in float32 for a touching contact of normal ``n``,
    overlap ``d`` [m], contact-point relative velocity ``v`` [m/s] and lever arm ``arm_i`` [m] (from
    :func:`pair_kinematics` or :func:`wall_kinematics`), with constants from :func:`pair_constants` or
    :func:`wall_constants`: the force on the particle [N], its torque about the particle's centre [N m], the normal
    damping power ``(F_n - k delta^(3/2)) delta_dot`` [W] (formed without the cancellation), the friction power
    ``F_t . v_t`` [W] (<= 0), and ``k delta^(5/2)`` (2.5 times the elastic energy) [J], each as float64."""
    sq = fast_sqrt(d)
    dd = wp.dot(v, n)
    fe = kn * d * sq
    fd = eta * fast_sqrt(sq) * dd
    fn = wp.max(fe + fd, _ZERO)
    fnm = fd
    if fe + fd <= _ZERO:
        fnm = -fe
    v_t = v - dd * n
    inv = fast_rsqrt(wp.max(wp.dot(v_t, v_t), wp.float32(1.0e-30)))
    ft = v_t * (-wp.min(mu * fn * inv, me * rate))
    fc = ft - fn * n
    return (to_f64(fc), to_f64(wp.cross(arm_i * n, fc)), wp.float64(fnm * dd), wp.float64(wp.dot(ft, v_t)),
            wp.float64(fe * d))


@wp.func
def rotate_x(v: wp.vec3d, c: wp.float64, s: wp.float64):
    """Rotate ``v`` about the x axis by the angle with cosine ``c`` and sine ``s`` (float64)."""
    return wp.vec3d(v[0], c * v[1] - s * v[2], s * v[1] + c * v[2])


@wp.func
def pair_contact(pi: wp.vec3d, vi: wp.vec3d, wi: wp.vec3d, ri: wp.float64, mi: wp.float64,
                 pj: wp.vec3d, vj: wp.vec3d, wj: wp.vec3d, rj: wp.float64, mj: wp.float64,
                 kn_factor: wp.float64, alpha: wp.float64, mu: wp.float64, rate: wp.float64):
    """:func:`warpdamp.kernels.contact.pair_contact` with the contact law in float32 (separation,
    overlap and ``vi - vj`` in float64): force [N] and torque [N m] on i, i's half of the pair's
    dissipated powers [W] (normal, friction) and elastic energy [J], as float64; the torque on j
    after that on i."""
    z = wp.vec3d(_ZERO64, _ZERO64, _ZERO64)
    d = pj - pi
    dist2 = wp.dot(d, d)
    reach = ri + rj
    if dist2 >= reach * reach or dist2 <= _ZERO64:
        return z, z, z, _ZERO64, _ZERO64, _ZERO64
    delta = wp.float32(reach - wp.sqrt(dist2))
    n = to_f32(d * contact.rsqrt(dist2))
    r_i = wp.float32(ri)
    r_j = wp.float32(rj)
    m_i = wp.float32(mi)
    m_j = wp.float32(mj)
    m_star = m_i * m_j / (m_i + m_j)
    kn = wp.float32(kn_factor) * wp.sqrt(r_i * r_j / (r_i + r_j))
    eta = wp.float32(alpha) * wp.sqrt(m_star * kn)
    ai = r_i - _HALF * delta
    aj = r_j - _HALF * delta
    v_rel = to_f32(vi - vj) + wp.cross(ai * to_f32(wi) + aj * to_f32(wj), n)
    delta_dot = wp.dot(v_rel, n)
    fn = tsuji_normal_force(delta, delta_dot, kn, eta)
    v_t = v_rel - delta_dot * n
    ft = coulomb_friction(v_t, fn, wp.float32(mu), m_star, wp.float32(rate))
    fc = ft - fn * n
    pn = _HALF * damping_force(delta, delta_dot, kn, eta) * delta_dot
    pf = -_HALF * wp.dot(ft, v_t)
    return (to_f64(fc), to_f64(wp.cross(ai * n, fc)), to_f64(wp.cross(aj * n, fc)), wp.float64(pn), wp.float64(pf),
            wp.float64(_HALF * elastic_energy(delta, kn)))


@wp.func
def wall_contact(pi: wp.vec3d, vi: wp.vec3d, wi: wp.vec3d, ri: wp.float64, mi: wp.float64,
                 normal: wp.vec3d, offset: wp.float64, w: wp.float64, th: wp.float64, wd: wp.float64,
                 thd: wp.float64, kn_factor: wp.float64, alpha: wp.float64, mu: wp.float64, rate: wp.float64):
    """:func:`warpdamp.kernels.contact.wall_contact` with the contact law in float32 (gap, overlap,
    contact point, wall velocity and ``vi - v_wall`` in float64). Returns, as float64, the force [N] and
    torque [N m] on the particle, the vertical force [N] and moment about x [N m] on the cell, the
    dissipated powers [W] and the elastic energy [J]."""
    return wall_contact_cs(pi, vi, wi, ri, mi, normal, offset, w, wp.cos(th), wp.sin(th), wd, thd, kn_factor, alpha,
                           mu, rate)


@wp.func
def wall_contact_cs(pi: wp.vec3d, vi: wp.vec3d, wi: wp.vec3d, ri: wp.float64, mi: wp.float64,
                    normal: wp.vec3d, offset: wp.float64, w: wp.float64, cs: wp.float64, sn: wp.float64,
                    wd: wp.float64, thd: wp.float64, kn_factor: wp.float64, alpha: wp.float64, mu: wp.float64,
                    rate: wp.float64):
    """:func:`wall_contact` with the cell rotation given by its cosine ``cs`` and sine ``sn``."""
    z = wp.vec3d(_ZERO64, _ZERO64, _ZERO64)
    rel = pi - wp.vec3d(_ZERO64, _ZERO64, w)
    gap = offset - wp.dot(normal, rotate_x(rel, cs, -sn))
    delta64 = ri - gap
    if delta64 <= _ZERO64:
        return z, z, _ZERO64, _ZERO64, _ZERO64, _ZERO64, _ZERO64
    n64 = rotate_x(normal, cs, sn)
    arm64 = rel + gap * n64  # contact point relative to the cell centre
    v_wall = wp.vec3d(_ZERO64, -thd * arm64[2], wd + thd * arm64[1])
    delta = wp.float32(delta64)
    n = to_f32(n64)
    arm = to_f32(arm64)
    m_i = wp.float32(mi)
    kw = wp.float32(kn_factor) * wp.sqrt(wp.float32(ri))
    eta = wp.float32(alpha) * wp.sqrt(m_i * kw)
    g = wp.float32(gap)
    v_rel = to_f32(vi - v_wall) + wp.cross(g * to_f32(wi), n)
    delta_dot = wp.dot(v_rel, n)
    fn = tsuji_normal_force(delta, delta_dot, kw, eta)
    v_t = v_rel - delta_dot * n
    ft = coulomb_friction(v_t, fn, wp.float32(mu), m_i, wp.float32(rate))
    fc = ft - fn * n
    # reaction on the cell: -fc at the contact point
    fz = -fc[2]
    mx = -(arm[1] * fc[2] - arm[2] * fc[1])
    pn = damping_force(delta, delta_dot, kw, eta) * delta_dot
    return (to_f64(fc), to_f64(wp.cross(g * n, fc)), wp.float64(fz), wp.float64(mx), wp.float64(pn),
            wp.float64(-wp.dot(ft, v_t)), wp.float64(elastic_energy(delta, kw)))


eval_particle_forces_f32 = contact.particle_forces_kernel(sys.modules[__name__])
"""``eval_particle_forces`` of :mod:`.contact` (same arguments, same outputs, the same order of
summation, sums in float64) with each contact evaluated by the float32 functions above."""


def launch_particle_forces_f32(model, kin, q, qd, w, f_out, t_out, reaction_out, record_cmd=False):
    """Host launcher of :data:`eval_particle_forces_f32`, a drop-in for
    :func:`warpdamp.kernels.contact.launch_particle_forces`."""
    return contact.launch_particle_forces(model, kin, q, qd, w, f_out, t_out, reaction_out, record_cmd,
                                          kernel=eval_particle_forces_f32)
