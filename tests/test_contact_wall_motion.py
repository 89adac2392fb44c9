"""Impacts on a moving, tilted wall (the floor of a rig cell), e = 0.8, no friction, no gravity.

A translating wall is an inertial frame: in it the impact is the 1-DOF Tsuji contact at the normal
approach speed, so the normal relative velocity reverses times e_eff (from ``solve_ivp`` of the same
law) and, without friction, the tangential one is unchanged. On a rotating wall the check is the
normal relative velocity at the contact point, just before and just after the contact (the wall turns
by only ~1e-4 rad during the ~30 us contact).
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
E = 0.8
SHAPE = rectangle_cell(0.1, 0.1, 0.02)
FLOOR = int(np.argmin(SHAPE.normals[:, 2]))  # outward normal (0, 0, -1)


def _floor_relative(p, v, kin):
    """(overlap [m], relative velocity of the particle at its nearest floor point [m/s], inertial
    outward floor normal) for a cell with kinematics kin = (w, theta, w_dot, theta_dot)."""
    w, th, wd, thd = kin
    N = ref.rot_x(th) @ SHAPE.normals[FLOOR]
    centre = np.array([0.0, 0.0, w])
    dist = SHAPE.offsets[FLOOR] - N @ (p - centre)
    xc = p + dist * N
    v_wall = np.array([0.0, 0.0, wd]) + np.cross([thd, 0.0, 0.0], xc - centre)
    return R_BALL - dist, v - v_wall, N


def _run(device, rig, y_body, v0):
    """Particle just touching the floor at t = 0 at body position (0, y_body, floor), velocity v0;
    returns (approach relative velocity, rebound relative velocity, normals at both times)."""
    cp = ContactParameters(restitution_pw=E, friction_pw=0.0, friction_pp=0.0)
    kin0 = ref.rig_kinematics(rig, 0.0)
    x_body = np.array([0.0, y_body, -(SHAPE.offsets[FLOOR] - R_BALL)])
    p0 = ref.rot_x(kin0[1]) @ x_body + np.array([0.0, 0.0, kin0[0]])
    b = ModelBuilder(SHAPE)
    b.add_rig_case(rig, [[0.0, 0.0]], [(p0[None, :], [R_BALL], [M_BALL])], cp)
    model = b.finalize(device, dt=DT, gravity=(0.0, 0.0, 0.0))
    st = model.state()
    set_particle_state(st, qd=[v0])
    solver = SolverRK4(model)
    d0, u0, n0 = _floor_relative(p0, np.asarray(v0, dtype=float), kin0)
    assert abs(d0) < 1e-15 and u0 @ n0 > 0.0
    for k in range(1, 200):
        solver.step(st, 1)
        d, u, n = _floor_relative(st.particle_q.numpy()[0], st.particle_qd.numpy()[0],
                                  ref.rig_kinematics(rig, k * DT))
        if d < 0.0:
            return u0, n0, u, n, cp
    raise AssertionError("contact did not end")


def _e_eff(cp, un):
    mat = ref.Materials.from_contact(cp)
    return ref.restitution_1dof(M_BALL, mat.k_wall(R_BALL), mat.alpha_pw, un)[0]


def test_translating_tilted_wall(device):
    """theta0 = 0.2 rad, wall moving at +0.05 m/s into the particle: in the wall frame the normal
    relative velocity reverses times e_eff within 0.5 %, the tangential one is kept within 1e-9
    relative."""
    rig = RigMotion(vz=0.05, theta0=0.2)
    u0, n0, u1, n1, cp = _run(device, rig, 0.0, [0.03, 0.1, -0.3])
    assert np.allclose(n0, n1, rtol=0.0, atol=1e-15)  # the normal does not turn
    un0, un1 = u0 @ n0, u1 @ n1
    assert -un1 / un0 == pytest.approx(_e_eff(cp, un0), rel=5e-3)
    ut0, ut1 = u0 - un0 * n0, u1 - un1 * n1
    np.testing.assert_allclose(ut1, ut0, rtol=0.0, atol=1e-9 * np.linalg.norm(u0))


def test_rotating_wall_normal_rebound(device):
    """theta = 0.2 rad + 3 rad/s t, heave 0.05 m/s, particle 30 mm off the rotation axis (the floor
    point moves at ~(0, 0.03, 0.14) m/s): the normal relative velocity at the contact point reverses
    times e_eff within 1 %."""
    rig = RigMotion(vz=0.05, theta0=0.2, theta_rate=3.0)
    u0, n0, u1, n1, cp = _run(device, rig, 0.03, [0.0, 0.05, -0.2])
    un0, un1 = u0 @ n0, u1 @ n1
    assert -un1 / un0 == pytest.approx(_e_eff(cp, un0), rel=1e-2)
