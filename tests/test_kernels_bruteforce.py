"""``eval_particle_forces`` (through ``SolverRK4.evaluate`` and through a direct launch) against the
NumPy brute force of tests/reference.py: every pair and every wall of every cell, on random states.

Three rig cells in two cases with different materials: case 0 is tilted, heaving, oscillating and
rotating (every RigMotion term non-zero), case 1 is tilted at rest. Particles are polydisperse
(r = 0.9-1.4 mm, unequal densities) and placed in chains of overlapping neighbours
(log-uniform overlaps 1e-7 to 1e-5 m, none deeper than 2e-5 m; an overlap r_i + r_j - |p_j - p_i|
of delta carries a rounding error of ~1e-18 m / delta from positions of ~1e-2 m, so much smaller
overlaps could not be compared at 1e-10) with some pressed into the walls, moving at
log-uniform 1e-4 to 1 m/s and spinning at 0.1 to 300 rad/s; one pair has no slip at all, one particle
per cell leaves a wall at 1 m/s. The states exercise every branch of the contact law (clipped normal
force, Coulomb and viscous friction, no slip). Agreement: 1e-10 relative (with
an absolute floor of 1e-12 of the largest value of each quantity, for sums that cancel).
"""

import numpy as np
import pytest
import warp as wp

import reference as ref
from warpdamp.builder import ContactParameters, ModelBuilder, RigMotion
from warpdamp.geometry import hexagon_cell
from warpdamp.kernels.contact import launch_particle_forces
from warpdamp.solver import SolverRK4, set_particle_state

SHAPE = hexagon_cell(0.003, 0.0254)
DT = 1.0e-6
STEP = 777  # the evaluation time is STEP * DT
RTOL = 1e-10
RIGS = [RigMotion(z0=1e-4, vz=0.03, amplitude=2e-4, frequency=150.0, theta0=0.05, theta_rate=0.4,
                  theta_amplitude=0.02, theta_phase=0.7), RigMotion(z0=-5e-5, theta0=-0.12)]
CONTACTS = [ContactParameters(), ContactParameters(particle_youngs_modulus=3e9, particle_poisson=0.3,
                                                   wall_youngs_modulus=200e9, wall_poisson=0.29,
                                                   restitution_pp=0.5, restitution_pw=0.3,
                                                   friction_pp=0.3, friction_pw=0.6)]
CELLS = [(0, 12), (0, 10), (1, 10)]  # (case, particle count)


def _random_cell(rng, n):
    """Body-frame positions (n, 3), radii, masses of overlapping particles in SHAPE."""
    r = rng.uniform(0.9e-3, 1.4e-3, n)
    m = rng.uniform(1000.0, 2500.0, n) * 4.0 / 3.0 * np.pi * r**3
    x = np.zeros((n, 3))
    walls = SHAPE.normals, SHAPE.offsets
    for i in range(n):
        for _ in range(10000):
            if i == 0 or (i > 1 and rng.random() < 0.25):  # particle 1 touches particle 0
                # pressed into a random wall
                k = rng.integers(len(walls[1]))
                nk = walls[0][k]
                lat = rng.uniform(-1.0, 1.0, 3) * np.array([1.5e-3, 1.5e-3, 1.0e-2])
                cand = lat - (lat @ nk) * nk + (walls[1][k] - r[i] + 10 ** rng.uniform(-7, -5)) * nk
            else:
                j = rng.integers(i)
                u = rng.normal(size=3)
                u /= np.linalg.norm(u)
                cand = x[j] + (r[i] + r[j] - 10 ** rng.uniform(-7, -5)) * u
            gap = walls[1] - walls[0] @ cand
            dist = np.linalg.norm(x[:i] - cand, axis=1)
            if np.all(gap > r[i] - 2e-5) and np.all(dist > r[:i] + r[i] - 2e-5):
                x[i] = cand
                break
        else:
            raise RuntimeError("no room")
    return x, r, m


@pytest.fixture(scope="module")
def scene(device):
    rng = np.random.default_rng(20261213)
    t = STEP * DT
    b = ModelBuilder(SHAPE)
    per_case = {0: [], 1: []}
    cells = []
    for case, n in CELLS:
        xb, r, m = _random_cell(rng, n)
        kin = ref.rig_kinematics(RIGS[case], t)
        p = xb @ ref.rot_x(kin[1]).T + np.array([0.0, 0.0, kin[0]])
        v = rng.normal(size=(n, 3)) * 10 ** rng.uniform(-4.0, 0.0, (n, 1))  # 1e-4 to 1 m/s
        w = rng.normal(size=(n, 3)) * 10 ** rng.uniform(-1.0, 2.5, (n, 1))  # 0.1 to 300 rad/s
        cells.append(dict(p=p, v=v, w=w, r=r, m=m, kin=kin, mat=ref.Materials.from_contact(CONTACTS[case]),
                          case=case))
        per_case[case].append(cells[-1])
    # in every cell, the particle least pressed into a wall leaves it at 1 m/s (a clipped wall force)
    for c in cells:
        hits = []
        for i in range(len(c["r"])):
            for nb, d in zip(SHAPE.normals, SHAPE.offsets):
                h = ref.wall_contact(c["p"][i], c["v"][i], c["w"][i], c["r"][i], c["m"][i], nb, d, *c["kin"],
                                     c["mat"], 5e4)
                if h is not None:
                    hits.append((h["delta"], i, h["normal"]))
        _, i, N = min(hits, key=lambda h: h[0])
        c["v"][i] = -1.0 * N + 0.01 * rng.normal(size=3)
    # a pair without any slip: same velocity, no spin
    c0 = cells[0]
    c0["v"][1] = c0["v"][0]
    c0["w"][0] = c0["w"][1] = 0.0
    q, qd, om = [], [], []
    for case in (0, 1):
        parts = [(c["p"], c["r"], c["m"]) for c in per_case[case]]
        b.add_rig_case(RIGS[case], np.zeros((len(parts), 2)), parts, CONTACTS[case])
    ordered = per_case[0] + per_case[1]  # the builder's cell order
    for c in ordered:
        q.append(c["p"])
        qd.append(c["v"])
        om.append(c["w"])
    model = b.finalize(device, dt=DT, gravity=(0.0, 0.0, -9.81))
    st = model.state()
    set_particle_state(st, q=np.concatenate(q), qd=np.concatenate(qd), w=np.concatenate(om))
    st.step.assign(np.array([STEP], dtype=np.int64))
    return model, st, ordered


def _check(name, sim, want):
    scale = float(np.max(np.abs(want)))
    assert scale > 0.0, name
    np.testing.assert_allclose(sim, want, rtol=RTOL, atol=1e-12 * scale, err_msg=name)


def test_branches_covered(scene):
    """The random state has many pair and wall contacts and reaches every branch of the law."""
    model, st, cells = scene
    *_, regimes = ref.brute_force(cells, SHAPE.normals, SHAPE.offsets, model.friction_rate)
    for kind in ("pair", "wall"):
        for branch in ("clipped", "coulomb", "viscous"):
            assert regimes.get((kind, branch), 0) >= 1, (kind, branch, regimes)
        assert sum(v for (k, _), v in regimes.items() if k == kind) >= 8
    assert regimes.get(("pair", "no-slip"), 0) == 1


def test_evaluate_matches_bruteforce(scene):
    """SolverRK4.evaluate: rig kinematics at t = STEP dt (1e-12), per-particle forces, torques,
    reactions (F_z, M_x, P_normal, P_friction, U) and per-cell loads (incl. F_z w_dot, M_x theta_dot)
    within 1e-10 relative."""
    model, st, cells = scene
    SolverRK4(model).evaluate(st)
    kin = np.array([c["kin"] for c in cells])
    np.testing.assert_allclose(st.cell_kin.numpy()[: len(cells)], kin, rtol=1e-12, atol=1e-15)
    f, t, re, load, _ = ref.brute_force(cells, SHAPE.normals, SHAPE.offsets, model.friction_rate)
    n = model.n_particles
    _check("force", st.particle_f.numpy()[:n], f)
    _check("torque", st.particle_t.numpy()[:n], t)
    for col, name in enumerate(("F_z", "M_x", "P_normal", "P_friction", "U_elastic")):
        _check(name, st.particle_reaction.numpy()[:n, col], re[:, col])
    cl = st.cell_load.numpy()[: len(cells)]
    for col, name in enumerate(("F_z", "M_x", "P_normal", "P_friction", "U_elastic", "P_z", "P_moment")):
        _check("cell " + name, cl[:, col], load[:, col])


def test_direct_launch_with_arbitrary_kinematics(scene):
    """launch_particle_forces with an arbitrary cell_kin array (heave, large tilt, rates) matches the
    brute force with the same kinematics within 1e-10 relative."""
    model, st, cells = scene
    rng = np.random.default_rng(7)
    kin = np.column_stack([rng.uniform(-2e-5, 2e-5, len(cells)), rng.uniform(-0.3, 0.3, len(cells)),
                           rng.uniform(-0.2, 0.2, len(cells)), rng.uniform(-30.0, 30.0, len(cells))])
    # keep the particles where they are relative to the walls: move them with the cells
    moved = []
    for c, k in zip(cells, kin):
        xb = (c["p"] - np.array([0.0, 0.0, c["kin"][0]])) @ ref.rot_x(c["kin"][1])
        moved.append(dict(c, kin=tuple(k), p=xb @ ref.rot_x(k[1]).T + np.array([0.0, 0.0, k[0]])))
    d = model.device
    q = wp.array(np.concatenate([c["p"] for c in moved]), dtype=wp.vec3d, device=d)
    kin_wp = wp.array(kin, dtype=wp.float64, device=d)
    n = model.n_particles
    f_out = wp.zeros(n, dtype=wp.vec3d, device=d)
    t_out = wp.zeros(n, dtype=wp.vec3d, device=d)
    re_out = wp.zeros((n, 5), dtype=wp.float64, device=d)
    launch_particle_forces(model, kin_wp, q, st.particle_qd, st.particle_w, f_out, t_out, re_out)
    f, t, re, _, _ = ref.brute_force(moved, SHAPE.normals, SHAPE.offsets, model.friction_rate)
    _check("force", f_out.numpy(), f)
    _check("torque", t_out.numpy(), t)
    for col, name in enumerate(("F_z", "M_x", "P_normal", "P_friction", "U_elastic")):
        _check(name, re_out.numpy()[:, col], re[:, col])


@pytest.mark.parametrize("delta", [1e-9, 3e-7, 2e-5])
@pytest.mark.parametrize("delta_dot", [-0.5, -1e-3, 0.0, 0.2])
def test_pair_force_scalar_cases(device, delta, delta_dot):
    """Two particles of unequal size and mass on a diagonal line with a chosen overlap and normal
    rate (spins zero, a tangential slip): force against the closed-form Tsuji + Coulomb law."""
    r1, r2, m1, m2 = 1.0e-3, 1.3e-3, 5e-6, 9e-6
    cp = ContactParameters(restitution_pp=0.7, friction_pp=0.4)
    n = np.array([1.0, 2.0, -2.0]) / 3.0
    p1 = np.zeros(3)
    p2 = p1 + (r1 + r2 - delta) * n
    tang = np.array([2.0, 1.0, 2.0]) / 3.0  # orthogonal to n
    v1 = delta_dot * n + 0.01 * tang
    b = ModelBuilder(hexagon_cell(0.05, 0.1))
    b.add_rig_case(RigMotion(), [[0.0, 0.0]], [(np.array([p1, p2]), [r1, r2], [m1, m2])], cp)
    model = b.finalize(device, dt=DT, gravity=(0.0, 0.0, 0.0))
    st = model.state()
    set_particle_state(st, qd=[v1, [0.0, 0.0, 0.0]])
    SolverRK4(model).evaluate(st)
    # the overlap and normal the float64 positions actually carry (1e-19 m rounding on a 1e-9 m overlap)
    d12 = st.particle_q.numpy()[1] - st.particle_q.numpy()[0]
    delta = r1 + r2 - np.linalg.norm(d12)
    n = d12 / np.linalg.norm(d12)
    delta_dot = v1 @ n
    vt = v1 - delta_dot * n
    tang = vt / np.linalg.norm(vt)
    mat = ref.Materials.from_contact(cp)
    k = ref.hertz_stiffness(mat.Es_pp, r1 * r2 / (r1 + r2))
    ms = m1 * m2 / (m1 + m2)
    fn = max(0.0, k * delta**1.5 + mat.alpha_pp * np.sqrt(ms * k) * delta**0.25 * delta_dot)
    ft = min(mat.mu_pp * fn, ms * model.friction_rate * np.linalg.norm(vt))
    want = -fn * n - ft * tang
    f = st.particle_f.numpy()
    np.testing.assert_allclose(f[0], want, rtol=1e-12, atol=1e-15 * max(fn, 1e-30))
    np.testing.assert_allclose(f[1], -want, rtol=1e-12, atol=1e-15 * max(fn, 1e-30))
    # torques: the friction acts at r_i - delta/2 from each centre
    np.testing.assert_allclose(st.particle_t.numpy()[0], np.cross((r1 - delta / 2) * n, want), rtol=1e-12,
                               atol=1e-30)
