"""``benchmarks/coupling_decay.py``'s accelerance of an impulse response, against the analytic FRF of a
damped oscillator (the script compares the couplings through it)."""

import numpy as np
import pytest

from paths import benchmark_module
from warpdamp.post.modal_params import half_power


@pytest.fixture(scope="module")
def decay():
    return benchmark_module("coupling_decay")


@pytest.mark.parametrize("f_n, zeta", [(45.0, 0.0124), (575.0, 0.011)])
def test_impulse_accelerance_is_the_oscillators_frf(decay, f_n, zeta):
    m, impulse, fs, T = 0.1, 1e-4, 25000.0, 2.0
    wn = 2 * np.pi * f_n
    wd = wn * np.sqrt(1 - zeta**2)
    t = np.arange(int(T * fs) + 1) / fs
    w = 1e-3 + impulse / (m * wd) * np.exp(-zeta * wn * t) * np.sin(wd * t)  # from a static offset
    f, H = decay.accelerance(w, fs, impulse)
    band = (0.7 * f_n, 1.3 * f_n)
    fp, peak, z = half_power(f, H, band)[:3]
    exact = -(2 * np.pi * f) ** 2 / (m * (wn**2 - (2 * np.pi * f) ** 2 + 2j * zeta * wn * 2 * np.pi * f))
    fe, pe, ze = half_power(f, exact, band)[:3]
    assert fp == pytest.approx(fe, abs=2 * (f[1] - f[0]))
    assert peak == pytest.approx(pe, rel=2e-3)
    assert z == pytest.approx(ze, rel=5e-3)
    assert ze == pytest.approx(zeta, rel=1e-2)


@pytest.mark.parametrize("density, restitution, accel_g, duration, modes, tol10", [
    # 0.8 g balls: a mass ratio large enough for the coupling's error to show; the seated contact rings at
    # ~1.4 kHz, above mode 4 (modes 2-4 compared)
    (1e5, 0.9, 0.02, 0.1, (1, 2, 3), 2e-4),
    # 8 g balls on a lossy contact (e = 0.3) ringing among modes 3 and 4: a tuned-mass damper that triples mode
    # 3's damping, so the coupling exchanges dissipative loads (modes 2-3 compared, over 0.2 s)
    (1e6, 0.3, 0.002, 0.2, (1, 2), 1e-3),
])
def test_subcycled_coupling_converges_at_second_order_on_a_seated_bed(decay, device, density, restitution,
                                                                       accel_g, duration, modes, tol10):
    """On a bed that stays seated (one heavy ball on the floor of each of three tip cells, a small impulse:
    linear and deterministic) the subcycled coupling's impulse-response FRF converges to the per-stage RK4
    one at second order in the interval: 10-step peaks and half-power damping within ``tol10`` of the
    reference, and 100 steps 30-300x further off (a first-order coupling would be 10x)."""
    import warpdamp
    from warpdamp.api import build, settle, static_equilibrium
    from warpdamp.solver import SolverRK4, SolverSubcycle

    cfg = warpdamp.load_config({"cells": {"layout": "list", "positions": [0.83, 0.838, 0.846]},
                                "particles": {"per_cell": 1, "density": density},
                                "contact": {"restitution_pw": restitution}, "drive": {"type": "none"},
                                "run": {"device": device}})
    model, modal, _ = build(cfg, device)
    ref = SolverRK4(model)
    base = model.state()
    settle(model, base, ref, 0.01)
    static_equilibrium(model, base, ref)
    qd0, impulse, tip, edges = decay.drive_impulse(model, modal, 4, accel_g)
    every = 200
    tables = {}
    for n_sub, solver in ((0, ref), (10, SolverSubcycle(model, n_sub=10)), (100, SolverSubcycle(model, n_sub=100))):
        w = decay.impulse_response(model, base, solver, qd0, tip, duration, every)
        rows = decay.mode_readings(w, 1.0 / (every * model.dt), impulse, edges)
        tables[n_sub] = np.array([rows[k][1:3] for k in modes])
    assert np.all(np.isfinite(tables[0]))
    err10 = np.abs(tables[10] / tables[0] - 1)
    err100 = np.abs(tables[100] / tables[0] - 1)
    assert err10.max() < tol10
    assert 3e-3 < err100.max() < 0.2
    k = np.unravel_index(np.argmax(err100), err100.shape)  # the largest error, far above round-off at 10 steps
    assert 30 < err100[k] / err10[k] < 300
