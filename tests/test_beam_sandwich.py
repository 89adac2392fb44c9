"""Sandwich (Timoshenko) FE beam against analytic references: the Euler–Bernoulli limit, the exact
Timoshenko cantilever (transfer matrix of the beam ODEs), a tip mass, and the paper's FEM value."""

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq

from warpdamp.beam.builder import build_modal_model, BEAM_DEFAULTS
from warpdamp.beam.sandwich import PointMass, SandwichBeamModes, SandwichSection
from warpdamp.beam.tables import generalized_masses

L = 0.85  # [m]
#: clamped-free eigenvalues beta_n L (Blevins, Formulas for natural frequency and mode shape, Table 8-1)
BETA_L = np.array([1.8751, 4.6941, 7.8548, 10.9955])


def table1_section(**kw):
    b = dict(BEAM_DEFAULTS)
    b.update(kw)
    return SandwichSection.from_layers(b["width"], b["face_thickness"], b["core_thickness"], b["face_density"],
                                       b["face_youngs_modulus"], b["core_density"], b["core_shear_modulus"],
                                       b["rotary_inertia"])


def eb_shape(y, bl):
    """Analytic clamped-free EB mode, normalised so that int psi^2 dy = L (psi(L) = +-2)."""
    b = bl / L
    s = (np.cosh(bl) + np.cos(bl)) / (np.sinh(bl) + np.sin(bl))
    psi = np.cosh(b * y) - np.cos(b * y) - s * (np.sinh(b * y) - np.sin(b * y))
    dpsi = b * (np.sinh(b * y) + np.sin(b * y) - s * (np.cosh(b * y) - np.cos(b * y)))
    return psi, dpsi


def test_euler_bernoulli_limit_eigenvalues_and_shapes():
    sec = table1_section(core_shear_modulus=np.inf, rotary_inertia=False)
    m = SandwichBeamModes(sec, L, n_elements=80, n_modes=4)
    beta_l = np.sqrt(m.omega * np.sqrt(sec.rhoA / sec.EI)) * L
    np.testing.assert_allclose(beta_l, BETA_L, rtol=2e-5)
    y = np.linspace(0.0, L, 53)
    for i, bl in enumerate(BETA_L):
        psi, dpsi = eb_shape(y, bl)
        scale = 1.0 / np.sqrt(sec.rhoA * L)  # mass-normalised
        sign = np.sign(psi[-1])
        np.testing.assert_allclose(m.shape(y)[:, i], sign * scale * psi, atol=2e-4 * scale * 2)
        np.testing.assert_allclose(m.slope(y)[:, i], sign * scale * dpsi, atol=2e-3 * scale * np.abs(dpsi).max())


def test_very_stiff_core_via_config_reaches_eb():
    m = build_modal_model({"core_shear_modulus": 1e18, "rotary_inertia": False, "n_modes": 4})
    sec = table1_section()
    beta_l = np.sqrt(m.omega * np.sqrt(sec.rhoA / sec.EI)) * L
    np.testing.assert_allclose(beta_l, BETA_L, rtol=1e-4)


def timoshenko_exact_frequencies(sec, length, n, tip_mass=0.0, f_max=1400.0):
    """Clamped-free Timoshenko beam: roots of det of the free-end block of the 4x4 transfer matrix of
    w' = theta + V/kGA, theta' = M/EI, M' = -V - rhoI w^2 theta, V' = -rhoA w^2 w (+ tip mass at L)."""
    def det(f):
        w2 = (2 * np.pi * f) ** 2
        A = np.array([[0, 1, 0, 1 / sec.kGA], [0, 0, 1 / sec.EI, 0], [0, -sec.rhoI * w2, 0, -1],
                      [-sec.rhoA * w2, 0, 0, 0]])
        T = expm(A * length)
        # start: w = theta = 0, unknown M0, V0; end: M = 0, V - m w^2 w... (V(L) = m w^2 w(L) for a tip mass)
        c = T[:, 2:]
        rows = np.array([c[2], c[3] - tip_mass * w2 * c[0]])
        return np.linalg.det(rows / np.abs(rows).max())
    fs = np.linspace(1.0, f_max, int(10 * f_max))
    d = np.array([det(f) for f in fs])
    roots = [brentq(det, fs[k], fs[k + 1], xtol=1e-10) for k in np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:]))]
    return np.array(roots[:n])


def test_timoshenko_exact_and_mesh_convergence():
    sec = table1_section()
    exact = timoshenko_exact_frequencies(sec, L, 4)
    errs = []
    for ne in (10, 20, 40, 80):
        m = SandwichBeamModes(sec, L, n_elements=ne, n_modes=4)
        errs.append(np.abs(m.frequency_hz / exact - 1.0))
    errs = np.array(errs)
    assert errs[-1].max() < 5e-4
    assert np.abs(SandwichBeamModes(sec, L, n_elements=160, n_modes=4).frequency_hz / exact - 1).max() < 1e-4
    # monotone, roughly second-order convergence (error ratio ~4 per halving)
    assert np.all(errs[1:] < errs[:-1])
    ratio = errs[:-1, 3] / errs[1:, 3]
    assert np.all(ratio > 3.0)


def test_first_mode_within_two_percent_of_paper_fem():
    m = build_modal_model({})
    assert abs(m.frequency_hz[0] / 44.8 - 1.0) < 0.02
    # shear deformation lowers every mode below the Euler–Bernoulli value
    sec = table1_section()
    eb = BETA_L**2 * np.sqrt(sec.EI / sec.rhoA) / L**2 / (2 * np.pi)
    assert np.all(m.frequency_hz[:4] < eb)


def test_tip_mass_against_frequency_equation():
    sec = table1_section(core_shear_modulus=np.inf, rotary_inertia=False)
    mu = 0.2  # tip mass / beam mass [-]
    M = mu * sec.rhoA * L
    m = SandwichBeamModes(sec, L, n_elements=80, n_modes=3, point_masses=[PointMass(L, M)])
    # 1 + cos x cosh x + mu x (cos x sinh x - sin x cosh x) = 0 (Blevins Table 8-8)
    g = lambda x: 1 + np.cos(x) * np.cosh(x) + mu * x * (np.cos(x) * np.sinh(x) - np.sin(x) * np.cosh(x))
    xs = np.linspace(0.5, 12, 2000)
    gx = g(xs)
    roots = [brentq(g, xs[k], xs[k + 1]) for k in np.flatnonzero(np.sign(gx[:-1]) != np.sign(gx[1:]))][:3]
    f_exact = np.array(roots) ** 2 * np.sqrt(sec.EI / sec.rhoA) / L**2 / (2 * np.pi)
    np.testing.assert_allclose(m.frequency_hz, f_exact, rtol=1e-4)
    # generalized mass includes the tip mass: int rhoA psi^2 + M psi(L)^2 = 1
    np.testing.assert_allclose(generalized_masses(m, sec.rhoA, [{"y": L, "mass": M}]), 1.0, rtol=1e-4)


def test_point_mass_inside_beam_with_timoshenko_exact():
    sec = table1_section()
    # a mass at the tip, Timoshenko: exact transfer matrix with V(L) = m w^2 w(L)
    M = 0.02  # [kg], an accelerometer-sized mass
    exact = timoshenko_exact_frequencies(sec, L, 3, tip_mass=M)
    m = SandwichBeamModes(sec, L, n_elements=80, n_modes=3, point_masses=[{"y": L, "mass": M}])
    np.testing.assert_allclose(m.frequency_hz, exact, rtol=3e-4)
    # an inboard mass is put on a node of its own
    m2 = SandwichBeamModes(sec, L, n_elements=80, n_modes=3, point_masses=[{"y": 0.4321, "mass": M}])
    assert np.any(np.isclose(m2.y_nodes, 0.4321))
    assert np.all(m2.frequency_hz < SandwichBeamModes(sec, L, n_elements=80, n_modes=3).frequency_hz)


def exact_timoshenko_mode(sec, length, f, y):
    """Exact deflection w and slope dw/dy = theta + V/kGA of the clamped-free mode at frequency f."""
    w2 = (2 * np.pi * f) ** 2
    A = np.array([[0, 1, 0, 1 / sec.kGA], [0, 0, 1 / sec.EI, 0], [0, -sec.rhoI * w2, 0, -1],
                  [-sec.rhoA * w2, 0, 0, 0]])
    c = expm(A * length)[2:, 2:]  # free end: [M, V](L) = c [M0, V0] = 0
    _, _, vt = np.linalg.svd(c)
    z0 = np.concatenate([[0.0, 0.0], vt[-1]])
    z = np.array([expm(A * yy) @ z0 for yy in y])
    return z[:, 0], z[:, 1] + z[:, 3] / sec.kGA


def test_shapes_and_slopes_against_exact_timoshenko_modes():
    sec = table1_section()
    exact = timoshenko_exact_frequencies(sec, L, 4)
    m = SandwichBeamModes(sec, L, n_elements=160, n_modes=4)
    y = np.linspace(0.0, L, 41) + 0.003  # off the nodes
    y[-1] = L
    psi, dpsi = m.shape(y), m.slope(y)
    for i in range(4):
        w, dw = exact_timoshenko_mode(sec, L, exact[i], y)
        a = psi[:, i] @ w / (w @ w)  # best scale (and sign) of the exact shape onto the FE one
        np.testing.assert_allclose(psi[:, i], a * w, atol=5e-4 * np.abs(a * w).max())
        np.testing.assert_allclose(dpsi[:, i], a * dw, atol=2e-3 * np.abs(a * dw).max())


def test_mass_normalised():
    sec = table1_section(rotary_inertia=False)
    m = SandwichBeamModes(sec, L, n_elements=160)
    np.testing.assert_allclose(generalized_masses(m, sec.rhoA)[:6], 1.0, rtol=1e-4)
    # the tip deflection is positive by convention, root clamped
    assert np.all(m.shape([L])[0] > 0) and np.allclose(m.shape([0.0]), 0.0)


@pytest.mark.parametrize("max_frequency", [1000.0, 6000.0])
def test_modes_below_max_frequency(max_frequency):
    m = build_modal_model({"max_frequency": max_frequency})
    assert np.all(m.frequency_hz < max_frequency)
    m_all = build_modal_model({"max_frequency": 2 * max_frequency})
    assert m_all.frequency_hz[m.n_modes] >= max_frequency


def test_the_mesh_warning_guards_one_percent_in_frequency():
    """``beam.n_elements`` too coarse for the retained modes is warned of (before a run, and by ``warpdamp
    modes``); where it is not, every mode is within 1 % of the exact Timoshenko cantilever (13 modes to 5.6 kHz,
    the default model's count)."""
    from warpdamp.beam.builder import mesh_warning

    sec = table1_section()
    exact = timoshenko_exact_frequencies(sec, L, 13, f_max=6000.0)
    assert exact.size == 13
    silent = 0
    for ne in (4, 8, 16, 24, 32, 48, 64, 160):
        for n in (4, 8, 13):
            if n > 2 * ne:
                continue
            err = np.abs(SandwichBeamModes(sec, L, n_elements=ne, n_modes=n).frequency_hz / exact[:n] - 1).max()
            msg = mesh_warning({"n_elements": ne}, n)
            if msg is None:
                silent += 1
                assert err < 0.01, (ne, n, err)
            else:
                assert f"beam.n_elements = {ne}" in msg and "beam.n_elements >=" in msg
    assert silent >= 8
    assert mesh_warning({"n_elements": 16}, 13) is not None  # 20 % off in mode 13
    assert mesh_warning({}, 13) is None  # the default, 160 elements
    assert mesh_warning({"model": "euler_bernoulli", "n_elements": 2}, 13) is None
