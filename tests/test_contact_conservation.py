"""Conservation over many impacts of ten balls (r = 1.25 mm, random velocities of 0.2 m/s, no gravity).

* e = 1, no friction, closed hexagonal cell (R = 3 mm, h = 25.4 mm; dt = 5e-7 s, see DT_ENERGY):
  particle kinetic (translation and spin) plus elastic contact energy constant to 1e-4 relative.
* e = 0.9 with friction in the same cell: that energy plus the ledger's normal-damping and friction
  dissipation stays constant to 1e-4 relative (the dissipated powers are consistent with the forces).
* a heaving, rocking rig cell with gravity: the energy balance including the ledger's cell work
  (1e-4 of the work).
* particle-particle contacts only (walls far away), e = 0.9, friction on, random spins: linear
  momentum and angular momentum about the origin (orbital plus spin I omega) conserved to 1e-10
  relative.
"""

import numpy as np

from warpdamp.builder import ContactParameters, ModelBuilder, RigMotion
from warpdamp.geometry import fill_cell, hexagon_cell, rectangle_cell
from warpdamp.solver import SolverRK4, set_particle_state
from warpdamp.types import ENERGY_NAMES

R_BALL = 1.25e-3  # [m]
M_BALL = 1180.0 * 4.0 / 3.0 * np.pi * R_BALL**3  # [kg]
I_BALL = 0.4 * M_BALL * R_BALL**2  # [kg m^2]
N_BALLS = 10
DT = 1.0e-6  # [s]
#: the energy tests use dt / 2: RK4 over a contact that starts inside a step (F ~ delta^{3/2} is not
#: smooth at delta = 0) errs by up to ~1.6e-4 of the impact's energy at dt = 1e-6 s and 0.2 m/s
#: (~2e-5 at 5e-7 s); over ~100 impacts at dt = 1e-6 the total drifts by ~1e-4
DT_ENERGY = 5.0e-7  # [s]
HEX = hexagon_cell(0.003, 0.0254)


def _build(device, shape, cp, rng, speed=0.2, spin=0.0, dt=DT):
    pos = fill_cell(HEX, R_BALL, N_BALLS, rng)  # in the hexagonal cell (centred in a larger one)
    b = ModelBuilder(shape)
    b.add_rig_case(RigMotion(), [[0.0, 0.0]], [(pos, [R_BALL] * N_BALLS, [M_BALL] * N_BALLS)], cp)
    model = b.finalize(device, dt=dt, gravity=(0.0, 0.0, 0.0))
    st = model.state()
    d = rng.normal(size=(N_BALLS, 3))
    qd = speed * d / np.linalg.norm(d, axis=1, keepdims=True)
    # converge on the bed's centre as well, for more pair impacts
    qd -= 0.5 * speed * (pos - pos.mean(axis=0)) / np.linalg.norm(pos - pos.mean(axis=0), axis=1, keepdims=True)
    w = spin * rng.normal(size=(N_BALLS, 3))
    set_particle_state(st, qd=qd, w=w)
    return model, st, SolverRK4(model)


def _sample(solver, st):
    solver.evaluate(st)
    q, v, w = st.particle_q.numpy(), st.particle_qd.numpy(), st.particle_w.numpy()
    re = st.particle_reaction.numpy()
    e = 0.5 * M_BALL * np.sum(v * v) + 0.5 * I_BALL * np.sum(w * w) + re[:, 4].sum()
    return q, v, w, re, e


def _run_energy(device, cp, seed, n_samples=800, every=10):
    """4 ms at DT_ENERGY, sampled every 5 us (contacts last ~30 us)."""
    model, st, solver = _build(device, HEX, cp, np.random.default_rng(seed), dt=DT_ENERGY)
    _, _, _, re, e0 = _sample(solver, st)
    energies, onsets = [], 0
    touching = re[:, 4] > 0.0
    for _ in range(n_samples):
        solver.step(st, every)
        _, _, _, re, e = _sample(solver, st)
        now = re[:, 4] > 0.0
        onsets += int(np.sum(now & ~touching))
        touching = now
        led = st.energy.numpy()[0]
        energies.append(e + led[ENERGY_NAMES.index("normal_damping")] + led[ENERGY_NAMES.index("friction")])
    return e0, np.asarray(energies), onsets, st.energy.numpy()[0]


def test_elastic_frictionless_energy_conserved(device):
    """e = 1, mu = 0: kinetic + elastic energy constant to 1e-4 relative over 4 ms and >= 30 impacts."""
    cp = ContactParameters(restitution_pp=1.0, restitution_pw=1.0, friction_pp=0.0, friction_pw=0.0)
    e0, e, onsets, led = _run_energy(device, cp, 1)
    assert onsets >= 30
    assert np.max(np.abs(e - e0)) / e0 <= 1e-4
    assert led[ENERGY_NAMES.index("normal_damping")] == 0.0 and led[ENERGY_NAMES.index("friction")] == 0.0


def test_dissipative_energy_ledger_closes(device):
    """e = 0.9, friction on: kinetic + elastic + dissipated (ledger) constant to 1e-4 of the initial
    energy, while a sizeable part of it (> 5 %) is dissipated."""
    cp = ContactParameters(restitution_pp=0.9, restitution_pw=0.9)
    e0, e, onsets, led = _run_energy(device, cp, 2)
    assert onsets >= 30
    dissipated = led[ENERGY_NAMES.index("normal_damping")] + led[ENERGY_NAMES.index("friction")]
    assert dissipated > 0.05 * e0
    assert led[ENERGY_NAMES.index("friction")] > 0.0
    assert np.max(np.abs(e - e0)) / e0 <= 1e-4


def test_pair_contacts_conserve_momentum(device):
    """Walls 50 mm away (never touched), e = 0.9, friction on, spins ~ 100 rad/s: total linear momentum
    (relative to sum m |v|) and angular momentum about the origin incl. I omega (relative to
    sum m |p| |v| + I |omega|) constant to 1e-10 over 3 ms."""
    shape = rectangle_cell(0.1, 0.1, 0.1)
    cp = ContactParameters(restitution_pp=0.9)
    model, st, solver = _build(device, shape, cp, np.random.default_rng(3), spin=100.0)

    def moments():
        q, v, w, re, _ = _sample(solver, st)
        assert np.all(re[:, :2] == 0.0)  # no wall contact
        P = M_BALL * v.sum(axis=0)
        L = M_BALL * np.cross(q, v).sum(axis=0) + I_BALL * w.sum(axis=0)
        scale_p = M_BALL * np.linalg.norm(v, axis=1).sum()
        scale_l = (M_BALL * np.linalg.norm(q, axis=1) * np.linalg.norm(v, axis=1)).sum() \
            + I_BALL * np.linalg.norm(w, axis=1).sum()
        return P, L, scale_p, scale_l, q

    P0, L0, sp, sl, _ = moments()
    for _ in range(60):
        solver.step(st, 50)
        P, L, _, _, _ = moments()
        assert np.max(np.abs(P - P0)) <= 1e-10 * sp
        assert np.max(np.abs(L - L0)) <= 1e-10 * sl
    led = st.energy.numpy()[0]
    assert led[ENERGY_NAMES.index("normal_damping")] > 0.0 and led[ENERGY_NAMES.index("friction")] > 0.0


def test_moving_rig_energy_ledger_closes(device):
    """A rig cell heaving (A = 0.3 mm at 200 Hz) and rocking (0.02 rad at 200 Hz plus 1 rad/s), gravity
    on, e = 0.9, friction on, 3 ms: particle kinetic + elastic + gravitational energy + dissipation
    equals the work the cell does on the particles, -(W_cell_z + W_cell_moment) of the ledger (the
    reactions' work), to 1e-4 of the work put in (observed ~1e-5). With 0.05 rad (side walls at up to
    0.8 m/s) the balance errs by ~1e-3 at dt = 5e-7 s and by 6x less at dt / 2: RK4 error of the
    impacts, not an inconsistency of the ledger."""
    rig = RigMotion(amplitude=3e-4, frequency=200.0, theta_rate=1.0, theta_amplitude=0.02, theta_phase=0.3)
    cp = ContactParameters(restitution_pp=0.9, restitution_pw=0.9)
    rng = np.random.default_rng(5)
    pos = fill_cell(HEX, R_BALL, N_BALLS, rng)
    b = ModelBuilder(HEX)
    b.add_rig_case(rig, [[0.0, 0.0]], [(pos, [R_BALL] * N_BALLS, [M_BALL] * N_BALLS)], cp)
    g = np.array([0.0, 0.0, -9.80665])
    model = b.finalize(device, dt=DT_ENERGY, gravity=tuple(g))
    st = model.state()
    solver = SolverRK4(model)
    names = [ENERGY_NAMES.index(k) for k in ("normal_damping", "friction", "cell_heave_work", "cell_moment_work")]

    def balance():
        q, _, _, _, e = _sample(solver, st)
        dn, df, wz, wm = st.energy.numpy()[0][names]
        return e - M_BALL * np.sum(q @ g) + dn + df, -(wz + wm)

    b0, _ = balance()
    worst, work = 0.0, 0.0
    for _ in range(300):
        solver.step(st, 20)
        bal, work = balance()
        worst = max(worst, abs(bal - b0 - work))
    assert work > 1e-7  # the cell pumps energy in (J)
    assert worst <= 1e-4 * work
