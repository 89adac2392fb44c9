"""Head-on impacts against analytic Hertz theory and against a 1-DOF integration of the contact law.

Two spheres (or a sphere and the floor of a large static cell) start just touching (delta = 0 at
t = 0) with an approach speed v, no gravity, no friction; the overlap is read back every step
(dt = 1e-6 s, the paper's step; a contact lasts ~30 steps). The contact ends between two steps where
the overlap changes sign (linear interpolation: the flight after the clip is force-free); the peak is
refined by a parabola through the three largest samples.
"""

import numpy as np
import pytest

import reference as ref
from warpdamp.builder import ContactParameters, ModelBuilder, RigMotion
from warpdamp.geometry import rectangle_cell
from warpdamp.solver import SolverRK4, set_particle_state

R_BALL = 1.25e-3  # [m]
M_BALL = 1180.0 * 4.0 / 3.0 * np.pi * R_BALL**3  # [kg], acrylic
DT = 1.0e-6  # [s]
V = 0.2  # approach speed [m/s]
H_BOX = 0.1  # [m], walls far away


def _simulate(device, kind, e, v=V):
    """Run one impact; returns (overlap per step (n+1,), final velocities (2 or 1, 3), contact params)."""
    cp = ContactParameters(restitution_pp=e, restitution_pw=e, friction_pp=0.0, friction_pw=0.0)
    b = ModelBuilder(rectangle_cell(H_BOX, H_BOX, H_BOX))
    if kind == "pair":
        pos = np.array([[-R_BALL, 0.0, 0.0], [R_BALL, 0.0, 0.0]])
        b.add_rig_case(RigMotion(), [[0.0, 0.0]], [(pos, [R_BALL] * 2, [M_BALL] * 2)], cp)
        qd = [[0.5 * v, 0.0, 0.0], [-0.5 * v, 0.0, 0.0]]
    else:
        pos = np.array([[0.0, 0.0, -0.5 * H_BOX + R_BALL]])
        b.add_rig_case(RigMotion(), [[0.0, 0.0]], [(pos, [R_BALL], [M_BALL])], cp)
        qd = [[0.0, 0.0, -v]]
    model = b.finalize(device, dt=DT, gravity=(0.0, 0.0, 0.0))
    st = model.state()
    set_particle_state(st, qd=qd)
    solver = SolverRK4(model)
    mat = ref.Materials.from_contact(cp)
    m_star, E_star, R_star = _effective(kind, mat)
    n = int(1.4 * ref.hertz_duration(m_star, E_star, R_star, v) / DT) + 2
    delta = [0.0]
    for _ in range(n):
        solver.step(st, 1)
        delta.append(_overlap(kind, st.particle_q.numpy()))
    return np.asarray(delta), st.particle_qd.numpy()[: model.n_particles], mat


def _effective(kind, mat):
    if kind == "pair":
        return 0.5 * M_BALL, mat.Es_pp, 0.5 * R_BALL
    return M_BALL, mat.Es_pw, R_BALL


def _overlap(kind, q):
    if kind == "pair":
        return 2.0 * R_BALL - float(np.linalg.norm(q[1] - q[0]))
    return R_BALL - (q[0, 2] + 0.5 * H_BOX)


def _contact_end(delta):
    """Time [s] at which the overlap closes (linear interpolation between steps)."""
    last = int(np.nonzero(delta > 0.0)[0][-1])
    assert last + 1 < len(delta), "contact did not end within the run"
    return (last + delta[last] / (delta[last] - delta[last + 1])) * DT


def _peak(delta):
    k = int(np.argmax(delta))
    y0, y1, y2 = delta[k - 1: k + 2]
    return y1 + (y2 - y0) ** 2 / (8.0 * (2.0 * y1 - y0 - y2))


def _rebound_ratio(kind, qd, v):
    if kind == "pair":
        return (qd[1, 0] - qd[0, 0]) / v
    return qd[0, 2] / v


@pytest.mark.parametrize("kind", ["pair", "wall"])
def test_elastic_impact_matches_hertz(device, kind):
    """e = 1: peak indentation (Johnson Eq. 11.23) and duration t_c = 2.9432 delta_max / v (Eq. 11.24)
    within 1 %, rebound speed equal to the approach speed within 1e-4."""
    delta, qd, mat = _simulate(device, kind, 1.0)
    m_star, E_star, R_star = _effective(kind, mat)
    dmax = ref.hertz_peak_indentation(m_star, E_star, R_star, V)
    # the builder's k = 4/3 E* sqrt(R*) form gives the same number: (5 m* v^2 / (4 k))^{2/5}
    k = ref.hertz_stiffness(E_star, R_star)
    assert dmax == pytest.approx((5.0 * m_star * V**2 / (4.0 * k)) ** 0.4, rel=1e-12)
    assert _peak(delta) == pytest.approx(dmax, rel=1e-2)
    assert _contact_end(delta) == pytest.approx(ref.hertz_duration(m_star, E_star, R_star, V), rel=1e-2)
    assert _rebound_ratio(kind, qd, V) == pytest.approx(1.0, abs=1e-4)
    # the package's own duration (run.dt's warning) is the same formula
    from warpdamp.builder import hertz_duration

    assert hertz_duration(m_star, 4.0 / 3.0 * E_star, R_star, V) == pytest.approx(
        ref.hertz_duration(m_star, E_star, R_star, V), rel=1e-12)


@pytest.mark.parametrize("e", [0.9, 0.5])
@pytest.mark.parametrize("kind", ["pair", "wall"])
def test_restitution_matches_1dof_integration(device, kind, e):
    """Rebound/approach speed ratio within 0.5 % (and contact duration within 1 %) of a solve_ivp
    integration of m* delta'' = -F_n(delta, delta') with the same k, alpha(e) and m*."""
    delta, qd, mat = _simulate(device, kind, e)
    m_star, E_star, R_star = _effective(kind, mat)
    alpha = mat.alpha_pp if kind == "pair" else mat.alpha_pw
    e_ref, t_ref = ref.restitution_1dof(m_star, ref.hertz_stiffness(E_star, R_star), alpha, V)
    assert _rebound_ratio(kind, qd, V) == pytest.approx(e_ref, rel=5e-3)
    assert _contact_end(delta) == pytest.approx(t_ref, rel=1e-2)
    # the motion stays on the line of centres
    assert np.all(np.abs(qd[:, 1]) < 1e-15)
