"""Exact modal integrator against an adaptive ODE solver and the analytic steady-state sine response."""

import time

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from warpdamp.drive import interpolate_catmull_rom, random_force, sine_dwell
from warpdamp.linear import exp_integrals, modal_response
from warpdamp.modal import EulerBernoulliCantilever

Y_DRIVE = 0.275  # [m] paper's shaker position
Y_OUT = np.array([0.85, 0.55])


@pytest.fixture(scope="module")
def model():
    return EulerBernoulliCantilever(EI=1.0e3, rhoA=2.0, length=0.85, n_modes=4, zeta=[0.014, 0.016, 0.011, 0.017])


def _reference(model, force, fs, t_eval, interp):
    """Adaptive Runge-Kutta (DOP853), interval by interval so the force's kinks at samples are respected."""
    g = model.shape([Y_DRIVE])[0] / model.mass
    n_m = model.n_modes
    if interp == "catmull_rom":
        fun = lambda t: interpolate_catmull_rom(force, fs, np.array([t]))[0]  # noqa: E731
    else:
        fun = lambda t: np.interp(t, np.arange(len(force)) / fs, force)  # noqa: E731

    def rhs(t, x):
        q, v = x[:n_m], x[n_m:]
        return np.r_[v, g * fun(t) - 2 * model.zeta * model.omega * v - model.omega**2 * q]

    out = np.zeros((2 * n_m, len(t_eval)))
    x = np.zeros(2 * n_m)
    k_max = int(np.ceil(t_eval.max() * fs))
    for k in range(k_max):
        a, b = k / fs, (k + 1) / fs
        inside = (t_eval > a) & (t_eval <= b)
        te = np.r_[t_eval[inside], b] if inside.any() else [b]
        sol = solve_ivp(rhs, (a, b), x, t_eval=np.unique(np.clip(te, a, b)), rtol=1e-12, atol=1e-16,
                        method="DOP853")
        if inside.any():
            out[:, inside] = sol.y[:, : inside.sum()]
        x = sol.y[:, -1]
    return out


def test_exp_integrals_against_quadrature():
    xg, wg = np.polynomial.legendre.leggauss(40)
    s = 0.5 * (xg + 1)
    for mu in (1e-4 + 0.003j, 0.3 - 0.2j, -0.49 + 0.01j, 0.8 + 2.0j, -5.0 + 1.0j):
        ref = [0.5 * np.sum(wg * np.exp(mu * (1 - s)) * s**m) for m in range(4)]
        np.testing.assert_allclose(exp_integrals(mu), ref, rtol=1e-12)


@pytest.mark.parametrize("interp", ["catmull_rom", "linear"])
def test_matches_adaptive_ode_solver(model, interp):
    fs = 4000.0
    force = random_force(0.05, fs, band=(5.0, 1500.0), seed=3)
    rng = np.random.default_rng(1)
    t_rand = np.sort(rng.uniform(0.0, 0.045, 7))
    res = modal_response(model, Y_DRIVE, force, fs, Y_OUT, interp=interp)
    ref = _reference(model, force, fs, res.t[1:181], interp)
    n = model.n_modes
    for mine, theirs in ((res.q[:, 1:181], ref[:n]), (res.qd[:, 1:181], ref[n:])):
        assert np.max(np.abs(mine - theirs)) < 1e-9 * np.max(np.abs(theirs))
    # arbitrary output times (the solver's RK stage times), exact as well
    res_t = modal_response(model, Y_DRIVE, force, fs, Y_OUT, t_out=t_rand, interp=interp)
    ref_t = _reference(model, force, fs, t_rand, interp)
    assert np.max(np.abs(res_t.q - ref_t[:n])) < 1e-9 * np.max(np.abs(ref_t[:n]))
    # sensor outputs are the mode-shape sums; the acceleration obeys the equation of motion
    np.testing.assert_allclose(res.displacement, model.shape(Y_OUT) @ res.q)
    g = model.shape([Y_DRIVE])[0] / model.mass
    qdd = g[:, None] * force - 2 * (model.zeta * model.omega)[:, None] * res.qd - model.omega[:, None] ** 2 * res.q
    np.testing.assert_allclose(res.qdd, qdd)


def test_steady_state_sine_matches_analytic_receptance(model):
    fs = 20000.0
    f0 = 230.0
    force = sine_dwell(3.0, fs, f0, amplitude=2.0)  # transients decay within ~1 s (zeta omega >= 4 1/s)
    res = modal_response(model, Y_DRIVE, force, fs, Y_OUT)
    w = 2 * np.pi * f0
    psi_e = model.shape([Y_DRIVE])[0]
    R = (model.shape(Y_OUT) * psi_e) @ (1 / (model.mass * (model.omega**2 - w**2 + 2j * model.zeta * model.omega * w)))
    tail = res.t > 2.5
    t = res.t[tail]
    # complex amplitude by projection over an integer number of periods (0.5 s = 115 periods)
    X = 2 * np.mean(res.displacement[:, tail] * np.exp(-1j * w * t), axis=1)
    # force 2 sin(wt) = Im(2 e^{jwt}) -> response 2 R e^{jwt} / j in the same projection
    np.testing.assert_allclose(X, 2 * R / 1j, rtol=2e-4)
    A = 2 * np.mean(res.acceleration[:, tail] * np.exp(-1j * w * t), axis=1)
    np.testing.assert_allclose(A, -(w**2) * 2 * R / 1j, rtol=2e-4)


def test_free_decay_beyond_the_record(model):
    fs = 4000.0
    force = random_force(0.05, fs, band=(5.0, 1500.0), seed=8)
    res = modal_response(model, Y_DRIVE, force, fs, Y_OUT)
    t_end = (len(force) - 1) / fs
    t_after = t_end + np.array([0.0, 1e-4, 3e-3, 0.02])
    after = modal_response(model, Y_DRIVE, force, fs, Y_OUT, t_out=t_after)
    x0 = np.r_[res.q[:, -1], res.qd[:, -1]]
    n = model.n_modes
    rhs = lambda t, x: np.r_[x[n:], -2 * model.zeta * model.omega * x[n:] - model.omega**2 * x[:n]]  # noqa: E731
    sol = solve_ivp(rhs, (t_end, t_after[-1]), x0, t_eval=t_after, rtol=1e-12, atol=1e-16, method="DOP853")
    np.testing.assert_allclose(after.q, sol.y[:n], rtol=1e-8, atol=1e-10 * np.abs(sol.y[:n]).max())
    assert np.all(after.force[1:] == 0.0)


def test_cases_are_independent_and_40s_is_fast(model):
    fs = 40000.0
    f2 = np.stack([random_force(0.1, fs, seed=s) for s in (0, 1)])
    both = modal_response(model, Y_DRIVE, f2, fs, Y_OUT)
    one = modal_response(model, Y_DRIVE, f2[1], fs, Y_OUT)
    assert both.acceleration.shape == (2, len(Y_OUT), f2.shape[1])
    np.testing.assert_allclose(both.acceleration[1], one.acceleration)
    force = random_force(40.0, fs, seed=0)
    t0 = time.perf_counter()
    res = modal_response(model, Y_DRIVE, force, fs, np.linspace(0.45, 0.85, 5))
    assert time.perf_counter() - t0 < 20.0  # a 40 s bare-beam record at 40 kHz in seconds on one CPU core
    assert np.all(np.isfinite(res.velocity))
