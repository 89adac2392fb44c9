"""A sphere sliding on the floor (gravity on, mu_pw = 0.45, v0 = 0.2 m/s, omega0 = 0), started at rest
on the floor at its static indentation delta_s = (m g / k)^{2/3}.

Coulomb sliding: v = v0 - mu g t, omega = (5/2) mu g t / r until the contact point sticks at
t_roll = 2 v0 / (7 mu g), after which the sphere rolls at v = 5/7 v0 = omega r (the friction
regularisation only shapes the last ~1e-5 s of slip).
"""

import numpy as np
import pytest

import reference as ref
from warpdamp.builder import ContactParameters, ModelBuilder, RigMotion
from warpdamp.geometry import rectangle_cell
from warpdamp.solver import SolverRK4, set_particle_state

R_BALL = 1.25e-3  # [m]
M_BALL = 1180.0 * 4.0 / 3.0 * np.pi * R_BALL**3  # [kg]
DT = 1.0e-6  # [s]
G = 9.80665  # [m/s^2]
MU = 0.45
V0 = 0.2  # [m/s]
H = 0.01  # cell height [m]
SAMPLE = 100  # steps between samples


@pytest.fixture(scope="module")
def sliding(device):
    cp = ContactParameters(friction_pw=MU, restitution_pw=0.9)
    mat = ref.Materials.from_contact(cp)
    delta_s = (M_BALL * G / mat.k_wall(R_BALL)) ** (2.0 / 3.0)
    p0 = np.array([[-0.03, 0.0, -0.5 * H + R_BALL - delta_s]])
    b = ModelBuilder(rectangle_cell(0.1, 0.1, H))
    b.add_rig_case(RigMotion(), [[0.0, 0.0]], [(p0, [R_BALL], [M_BALL])], cp)
    model = b.finalize(device, dt=DT, gravity=(0.0, 0.0, -G))
    st = model.state()
    set_particle_state(st, qd=[[V0, 0.0, 0.0]])
    solver = SolverRK4(model)
    t_roll = 2.0 * V0 / (7.0 * MU * G)
    n = int(1.25 * t_roll / DT / SAMPLE)
    t, v, w, z = [0.0], [V0], [0.0], [p0[0, 2]]
    for k in range(1, n + 1):
        solver.step(st, SAMPLE)
        t.append(k * SAMPLE * DT)
        v.append(st.particle_qd.numpy()[0, 0])
        w.append(st.particle_w.numpy()[0, 1])
        z.append(st.particle_q.numpy()[0, 2])
    return np.asarray(t), np.asarray(v), np.asarray(w), np.asarray(z), t_roll, p0[0, 2]


def test_sliding_deceleration_is_mu_g(sliding):
    """Slope of v(t) over the sliding phase equals -mu g within 1 %; the sphere stays on the floor
    (height change < 1e-10 m, ~1 % of delta_s ~ 9e-9 m)."""
    t, v, w, z, t_roll, z0 = sliding
    sl = (t > 0.05 * t_roll) & (t < 0.85 * t_roll)
    slope = np.polyfit(t[sl], v[sl], 1)[0]
    assert slope == pytest.approx(-MU * G, rel=1e-2)
    assert np.max(np.abs(z - z0)) < 1e-10


def test_sliding_reaches_rolling_at_five_sevenths(sliding):
    """v_final = 5/7 v0 within 1 % and equal to omega r within 0.1 %; the time at which the linear
    decay of the slip v - omega r reaches zero equals 2 v0 / (7 mu g) within 1 %."""
    t, v, w, z, t_roll, _ = sliding
    late = t > 1.1 * t_roll
    np.testing.assert_allclose(v[late], 5.0 / 7.0 * V0, rtol=1e-2)
    np.testing.assert_allclose(w[late] * R_BALL, v[late], rtol=1e-3)
    slip = v - w * R_BALL
    sl = (t > 0.05 * t_roll) & (t < 0.85 * t_roll)
    a, b = np.polyfit(t[sl], slip[sl], 1)
    assert -b / a == pytest.approx(t_roll, rel=1e-2)
