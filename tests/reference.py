"""Independent NumPy references for the contact tests.

Written from the paper (Eqs. 4-23) and from Johnson, *Contact Mechanics* (1985) §11.4, not from the
kernel sources:

* the contact laws: Tsuji normal force (Eq. 16-20), regularised Coulomb friction (Eqs. 21-23), the
  pair and wall contact of one particle (force, torque, reactions on the cell, dissipated powers,
  elastic energy) and a brute-force loop over every pair and every wall of every cell;
* analytic Hertz impact results (peak indentation, contact duration);
* a 1-DOF integration of the same contact law with ``scipy.integrate.solve_ivp`` (coefficient of
  restitution of the Tsuji model for a given ``alpha``).

SI units throughout.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.special import gamma

# -- material constants ----------------------------------------------------------------------------


def effective_modulus(E1: float, nu1: float, E2: float, nu2: float) -> float:
    """E* [Pa] with 1/E* = (1 - nu1^2)/E1 + (1 - nu2^2)/E2 (Johnson Eq. 4.22)."""
    return 1.0 / ((1.0 - nu1 * nu1) / E1 + (1.0 - nu2 * nu2) / E2)


def hertz_stiffness(E_star: float, R_star: float) -> float:
    """Hertz constant k [N m^-3/2] of F = k delta^{3/2}: k = 4/3 E* sqrt(R*) (paper Eqs. 18-19)."""
    return 4.0 / 3.0 * E_star * math.sqrt(R_star)


def alpha_from_restitution(e: float) -> float:
    """Tsuji damping constant alpha(e) of paper Eq. 17."""
    if e >= 1.0:
        return 0.0
    le = math.log(e)
    return -le * math.sqrt(5.0) / math.sqrt(le * le + math.pi * math.pi)


class Materials:
    """The contact constants of one case from the materials (paper Table 3 defaults), computed here
    from E and nu rather than taken from the builder."""

    def __init__(self, E_p=2.0e9, nu_p=0.35, E_w=72e9, nu_w=0.33, e_pp=0.9, e_pw=0.9, mu_pp=0.52, mu_pw=0.45):
        self.Es_pp = effective_modulus(E_p, nu_p, E_p, nu_p)
        self.Es_pw = effective_modulus(E_p, nu_p, E_w, nu_w)
        self.alpha_pp = alpha_from_restitution(e_pp)
        self.alpha_pw = alpha_from_restitution(e_pw)
        self.mu_pp = mu_pp
        self.mu_pw = mu_pw

    @classmethod
    def from_contact(cls, cp) -> "Materials":
        """From a :class:`warpdamp.builder.ContactParameters` (reads only its material fields)."""
        return cls(cp.particle_youngs_modulus, cp.particle_poisson, cp.wall_youngs_modulus, cp.wall_poisson,
                   cp.restitution_pp, cp.restitution_pw, cp.friction_pp, cp.friction_pw)

    def k_pair(self, ri, rj):
        return hertz_stiffness(self.Es_pp, ri * rj / (ri + rj))

    def k_wall(self, ri):
        return hertz_stiffness(self.Es_pw, ri)


# -- contact laws ------------------------------------------------------------------------------------


def tsuji_force(delta, delta_dot, k, alpha, m_star):
    """Normal force magnitude [N], paper Eq. 16 with Tsuji's eta = alpha sqrt(m* k):
    F = max(0, k delta^{3/2} + alpha sqrt(m* k) delta^{1/4} delta_dot) for delta > 0, else 0."""
    delta = np.asarray(delta, dtype=np.float64)
    d = np.maximum(delta, 0.0)
    f = k * d**1.5 + alpha * np.sqrt(m_star * k) * d**0.25 * delta_dot
    return np.where(delta > 0.0, np.maximum(f, 0.0), 0.0)


def friction_force(v_t, fn, mu, m_eff, rate):
    """Tangential force [N] opposing the slip ``v_t`` (Eq. 21), its magnitude regularised as
    min(mu F_n, m_eff rate |v_t|)."""
    v_t = np.asarray(v_t, dtype=np.float64)
    s = float(np.sqrt(v_t @ v_t))
    if s <= 1e-30:
        return np.zeros(3)
    return -min(mu * fn, m_eff * rate * s) * v_t / s


def _regime(fn, v_t, mu, m_eff, rate):
    """Which branch a contact takes: 'clipped' (F_n = 0), 'coulomb', 'viscous' or 'no-slip'."""
    s = float(np.linalg.norm(v_t))
    if fn <= 0.0:
        return "clipped"
    if s <= 1e-30:
        return "no-slip"
    return "coulomb" if mu * fn <= m_eff * rate * s else "viscous"


def rot_x(theta):
    """Rotation matrix about x by ``theta`` (body -> inertial)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def pair_contact(pi, pj, vi, vj, wi, wj, ri, rj, mi, mj, mat: Materials, rate):
    """Contact of particle i with particle j (paper Eqs. 5, 6, 16, 18, 20-23).

    Returns None without overlap, else a dict: ``f`` force on i, ``t_i``/``t_j`` torques on i and j,
    ``p_normal``/``p_friction`` the total powers dissipated in the contact, ``u`` its elastic energy."""
    pi, pj, vi, vj, wi, wj = (np.asarray(a, dtype=np.float64) for a in (pi, pj, vi, vj, wi, wj))
    rij = pj - pi
    dist = float(np.linalg.norm(rij))
    delta = ri + rj - dist
    if delta <= 0.0 or dist <= 0.0:
        return None
    n = rij / dist  # from i towards j
    m_star = mi * mj / (mi + mj)
    k = mat.k_pair(ri, rj)
    # contact point: at (r_i - delta/2) from i along n, (r_j - delta/2) from j along -n
    ci, cj = (ri - 0.5 * delta) * n, -(rj - 0.5 * delta) * n
    vci = vi + np.cross(wi, ci)
    vcj = vj + np.cross(wj, cj)
    V = vci - vcj
    dd = float(V @ n)  # > 0 approaching
    fn = float(tsuji_force(delta, dd, k, mat.alpha_pp, m_star))
    Vt = V - dd * n
    ft = friction_force(Vt, fn, mat.mu_pp, m_star, rate)
    f = -fn * n + ft
    elastic = k * delta**1.5
    return dict(f=f, t_i=np.cross(ci, f), t_j=np.cross(cj, -f), p_normal=(fn - elastic) * dd,
                p_friction=-float(ft @ Vt), u=0.4 * k * delta**2.5, delta=delta,
                regime=_regime(fn, Vt, mat.mu_pp, m_star, rate))


def wall_contact(p, v, w, r, m, n_body, d, heave, theta, heave_rate, theta_rate, mat: Materials, rate):
    """Contact of a particle with the plane ``n_body . x' <= d`` of a cell at heave ``heave`` rotated
    by ``theta`` about x (paper Eqs. 5, 7-14, 16, 19, 21-23). ``p`` is relative to the cell's rest
    centre (inertial axes).

    Returns None without overlap, else a dict: ``f``, ``t`` force and torque on the particle, ``fz``,
    ``mx`` the vertical force and the moment about the cell's (moved) x axis on the cell, ``p_normal``,
    ``p_friction`` dissipated powers, ``u`` elastic energy."""
    p, v, w = (np.asarray(a, dtype=np.float64) for a in (p, v, w))
    Rm = rot_x(theta)
    N = Rm @ np.asarray(n_body, dtype=np.float64)  # inertial outward normal
    centre = np.array([0.0, 0.0, heave])
    dist = d - float(N @ (p - centre))  # distance of the centre from the plane (Eq. 12)
    delta = r - dist
    if delta <= 0.0:
        return None
    xc = p + dist * N  # contact point (Eq. 13)
    omega_cell = np.array([theta_rate, 0.0, 0.0])
    v_wall = np.array([0.0, 0.0, heave_rate]) + np.cross(omega_cell, xc - centre)
    V = v + np.cross(w, dist * N) - v_wall
    dd = float(V @ N)
    k = mat.k_wall(r)
    fn = float(tsuji_force(delta, dd, k, mat.alpha_pw, m))
    Vt = V - dd * N
    ft = friction_force(Vt, fn, mat.mu_pw, m, rate)
    f = -fn * N + ft
    M = np.cross(xc - centre, -f)
    return dict(f=f, t=np.cross(dist * N, f), fz=-f[2], mx=M[0], p_normal=(fn - k * delta**1.5) * dd,
                p_friction=-float(ft @ Vt), u=0.4 * k * delta**2.5, delta=delta, v_rel=V, normal=N,
                regime=_regime(fn, Vt, mat.mu_pw, m, rate))


def rig_kinematics(rig, t):
    """(w, theta, w_dot, theta_dot) of a rig cell at time ``t`` from a
    :class:`warpdamp.builder.RigMotion` (its documented formula)."""
    om = 2.0 * math.pi * rig.frequency
    w = rig.z0 + rig.vz * t + rig.amplitude * math.sin(om * t)
    wd = rig.vz + rig.amplitude * om * math.cos(om * t)
    th = rig.theta0 + rig.theta_rate * t + rig.theta_amplitude * math.sin(om * t + rig.theta_phase)
    thd = rig.theta_rate + rig.theta_amplitude * om * math.cos(om * t + rig.theta_phase)
    return w, th, wd, thd


def brute_force(cells, normals, offsets, rate):
    """Every pair and every wall of every cell, by plain loops.

    ``cells``: list of dicts with ``p, v, w`` (n, 3), ``r, m`` (n,), ``kin`` (w, theta, w_dot,
    theta_dot), ``mat`` (:class:`Materials`). Returns per-particle arrays (concatenated over cells)
    ``f, t`` (N, 3), ``reaction`` (N, 5) = (F_z, M_x, P_normal, P_friction, U) with pair powers and
    energies split half-half, and per cell ``load`` (n_cells, 7) = (F_z, M_x, P_normal, P_friction,
    U, F_z w_dot, M_x theta_dot), and ``regimes``: counts of the contacts' branches (see
    :func:`_regime`), keyed ('pair' or 'wall', branch)."""
    F, T, RE, LOAD = [], [], [], []
    regimes = {}
    for cell in cells:
        p, v, w, r, m = cell["p"], cell["v"], cell["w"], cell["r"], cell["m"]
        n = len(r)
        f = np.zeros((n, 3))
        t = np.zeros((n, 3))
        re = np.zeros((n, 5))
        for i in range(n):
            for j in range(i + 1, n):
                c = pair_contact(p[i], p[j], v[i], v[j], w[i], w[j], r[i], r[j], m[i], m[j], cell["mat"], rate)
                if c is None:
                    continue
                regimes[("pair", c["regime"])] = regimes.get(("pair", c["regime"]), 0) + 1
                f[i] += c["f"]
                f[j] -= c["f"]
                t[i] += c["t_i"]
                t[j] += c["t_j"]
                for col, key in ((2, "p_normal"), (3, "p_friction"), (4, "u")):
                    re[i, col] += 0.5 * c[key]
                    re[j, col] += 0.5 * c[key]
            for nb, d in zip(normals, offsets):
                c = wall_contact(p[i], v[i], w[i], r[i], m[i], nb, d, *cell["kin"], cell["mat"], rate)
                if c is None:
                    continue
                regimes[("wall", c["regime"])] = regimes.get(("wall", c["regime"]), 0) + 1
                f[i] += c["f"]
                t[i] += c["t"]
                re[i] += (c["fz"], c["mx"], c["p_normal"], c["p_friction"], c["u"])
        F.append(f)
        T.append(t)
        RE.append(re)
        s = re.sum(axis=0)
        LOAD.append(np.concatenate([s, [s[0] * cell["kin"][2], s[1] * cell["kin"][3]]]))
    return np.concatenate(F), np.concatenate(T), np.concatenate(RE), np.asarray(LOAD), regimes


# -- analytic Hertz impact (Johnson §11.4) -------------------------------------------------------------

#: t_c v / delta_max for an elastic Hertz impact: 2 int_0^1 (1 - x^{5/2})^{-1/2} dx
#: = 2 sqrt(pi) Gamma(7/5) / Gamma(9/10) = 2.9432
HERTZ_DURATION_FACTOR = 2.0 * math.sqrt(math.pi) * gamma(1.4) / gamma(0.9)


def hertz_peak_indentation(m_star, E_star, R_star, v):
    """Peak indentation [m] of an elastic Hertz impact at approach speed ``v`` (Johnson Eq. 11.23):
    delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^{2/5}."""
    return (15.0 * m_star * v * v / (16.0 * E_star * math.sqrt(R_star))) ** 0.4


def hertz_duration(m_star, E_star, R_star, v):
    """Contact duration [s] of an elastic Hertz impact: 2.9432 delta_max / v (Johnson Eq. 11.24)."""
    return HERTZ_DURATION_FACTOR * hertz_peak_indentation(m_star, E_star, R_star, v) / v


def restitution_1dof(m_star, k, alpha, v0):
    """Coefficient of restitution of the 1-DOF contact m* delta'' = -F_n(delta, delta') started at
    delta = 0 with delta' = v0 > 0, integrated with ``solve_ivp`` (DOP853) until the overlap closes;
    the force is clipped at zero (a separating contact does not pull), so after the clip the overlap
    opens at constant rate. Returns (e = -delta'_end / v0, contact duration [s])."""

    def rhs(t, y):
        return [y[1], -float(tsuji_force(y[0], y[1], k, alpha, m_star)) / m_star]

    def closed(t, y):
        return y[0]

    closed.terminal = True
    closed.direction = -1.0
    # a first tiny interval to leave delta = 0 (where the event function vanishes)
    t_scale = 3.0 * (1.25 * m_star * v0 * v0 / k) ** 0.4 / v0
    sol = solve_ivp(rhs, (0.0, 10.0 * t_scale), [0.0, v0], method="DOP853", events=closed, rtol=1e-11,
                    atol=[1e-20, 1e-14], first_step=t_scale * 1e-6, max_step=t_scale / 200.0)
    assert sol.status == 1 and len(sol.t_events[0]) == 1, "contact did not end"
    return -float(sol.y_events[0][0][1]) / v0, float(sol.t_events[0][0])
