"""The bare beam through the coupled RK4 solver: free decay of each mode and a static tip load,
against the analytic Euler-Bernoulli cantilever."""

import numpy as np
import pytest

from warpdamp.builder import ContactParameters, ModelBuilder
from warpdamp.geometry import hexagon_cell
from warpdamp.modal import EulerBernoulliCantilever
from warpdamp.solver import SolverRK4

EI, RHOA, L = 1500.0, 0.45, 0.85  # [N m^2], [kg/m], [m]: close to the paper's beam


def _bare_model(device, modal, drive, dt, drive_y=L):
    b = ModelBuilder(hexagon_cell(0.003, 0.0254), modal.n_modes)
    b.add_beam_case(modal, np.zeros((0, 2)), [], ContactParameters(), drive_y, drive)
    return b.finalize(device, dt=dt, drive_rate=1000.0)


@pytest.mark.parametrize("mode", [0, 1, 2, 3])
def test_free_decay_gives_omega_and_zeta(device, mode):
    zeta = np.array([0.014, 0.016, 0.011, 0.017])
    modal = EulerBernoulliCantilever(EI, RHOA, L, n_modes=4, zeta=zeta)
    om = modal.omega[mode]
    dt = 0.02 / om  # 314 steps per period: RK4 error ~ (omega dt)^4 / 120, negligible
    model = _bare_model(device, modal, np.zeros(4), dt)
    st = model.state()
    q0 = np.zeros((1, 4))
    q0[0, mode] = 1e-3
    st.modal_q.assign(q0)
    st.sync_stage()
    solver = SolverRK4(model)
    n_per = int(round(2 * np.pi / om / dt))
    periods = 12
    every = max(1, n_per // 64)
    qs = []
    for _ in range(periods * n_per // every):
        solver.step(st, every)
        qs.append(st.modal_q.numpy()[0, mode])
    q = np.asarray([1e-3] + qs)
    t = np.arange(q.size) * every * dt
    # damped frequency from zero crossings (linear interpolation), damping from the log decrement of peaks
    s = np.nonzero(np.diff(np.sign(q)) != 0)[0]
    tz = t[s] - q[s] * (t[s + 1] - t[s]) / (q[s + 1] - q[s])
    wd = np.pi / np.mean(np.diff(tz))
    peaks = [np.max(np.abs(q[(t >= a) & (t < a + np.pi / wd)])) for a in tz[:-1]]
    delta = np.log(peaks[0] / peaks[-1]) / (len(peaks) - 1)  # per half period
    zeta_est = delta / np.sqrt(np.pi**2 + delta**2)
    assert wd == pytest.approx(om * np.sqrt(1 - zeta[mode] ** 2), rel=2e-3)
    assert zeta_est == pytest.approx(zeta[mode], rel=0.03)


def test_static_tip_load_matches_modes_and_beam_theory(device):
    modal = EulerBernoulliCantilever(EI, RHOA, L, n_modes=4, zeta=0.8)
    F = 2.0  # [N]
    dt = 2e-5
    model = _bare_model(device, modal, np.full(64000, F), dt)  # 64 s of constant force at 1 kHz
    st = model.state()
    SolverRK4(model).step(st, int(round(0.4 / dt)))
    q = st.modal_q.numpy()[0]
    psi_tip = modal.shape([L])[0]
    w_tip = float(psi_tip @ q)
    w_modes = float(np.sum(psi_tip**2 * F / (modal.mass * modal.omega**2)))
    assert w_tip == pytest.approx(w_modes, rel=1e-4)
    assert w_tip == pytest.approx(F * L**3 / (3 * EI), rel=2e-3)  # 4-mode truncation ~2e-4
