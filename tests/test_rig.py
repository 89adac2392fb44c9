"""Damper-cell characterization on the rig (``warpdamp.post.rig``): effective mass and loss factor.

Checked against independent physics: a rigid mass plus a dashpot (exact by construction), a bed that
never leaves the floor (Gamma < 1: it moves with the cell, so M* is its mass), the energy ledger (the
power the cell feeds into the bed is what contacts dissipate in steady state), and the classic drop of
the effective mass with a large loss once the bed flies (Gamma > 1).

The characterization uses the exact interval-mean cell force (from the recorded impulse
``/cells/impulse_z``), so 20 kHz recording suffices although a particle-wall contact lasts only ~30 us;
with the sampled force ``/cells/force_z`` at 20 kHz the force-derived power came out ~10 % low.

The fill is pinned (``run.seed = 1``): a 6-ball bed in these narrow cells is a loose random stack, and
in some fills (seeds 3 and 4 of 1..5) a ball jammed in a hexagon corner keeps rattling on the floor at
Gamma = 0.3 (the ledger closes: the cell feeds it), so the bed is not rigid and |M*| drops to ~0.5 m.
At Gamma = 5 the bed is still compacting slowly; over the last 12 of 25 periods the force power matched
the dissipation rate within 0.2-2.5 % for seeds 1, 2, 4, 5 and 6.5 % for seed 3.
"""

import h5py
import numpy as np
import pytest

import warpdamp
from warpdamp.post.rig import characterize_result, damper_characterization, steady_window

G = 9.80665  # [m/s^2]
F_RIG = 100.0  # [Hz]
GAMMAS = [0.3, 5.0]  # [-] case 0: bed on the floor; case 1: bed flying
PERIODS = 12  # [-] whole periods analysed at the end of the record (after 13 periods of compaction)


def test_rigid_mass_with_dashpot_exact():
    """F = m (w'' + g) + c w' exactly: M* = m - i c / omega, eta = c / (m omega), P = c (A omega)^2 / 2."""
    m, c, A, f = 0.02, 0.3, 1e-4, 80.0  # [kg], [N s/m], [m], [Hz]
    om = 2 * np.pi * f
    t = np.arange(0, 0.1, 1 / 16000.0)  # 8 periods, 200 samples each
    wd, wdd = A * om * np.cos(om * t), -A * om**2 * np.sin(om * t)
    force_z = -(m * (wdd + G) + c * wd)  # what the bed exerts on the cell
    r = damper_characterization(t, force_z, A, f, periods=5)
    assert r.periods == 5
    assert r.gamma == pytest.approx(A * om**2 / G)
    assert r.effective_mass.real == pytest.approx(m, rel=1e-9)
    assert r.effective_mass.imag == pytest.approx(-c / om, rel=1e-9)
    assert r.loss_factor == pytest.approx(c / (m * om), rel=1e-9)
    assert r.dissipated_power == pytest.approx(0.5 * c * (A * om) ** 2, rel=1e-9)
    assert r.mean_force == pytest.approx(m * G, rel=1e-6)
    with pytest.raises(ValueError):
        damper_characterization(t, force_z, A, f, periods=9)


@pytest.fixture(scope="module")
def rig_result(device, tmp_path_factory):
    """One run, two cases (Gamma 0.3 and 5) of 2 cells with 6 balls each, shaken at 100 Hz for 25 periods."""
    cfg = warpdamp.load_config({
        "rig": {"enabled": True, "frequency": F_RIG, "cells": 2},
        "sweep": {"rig.acceleration": GAMMAS},
        "particles": {"per_cell": 6},
        "run": {"duration": 0.25, "dt": 2e-6, "settle_time": 0.004, "device": device, "record_rate": 20000.0,
                "seed": 1},
    })
    res = warpdamp.run(cfg, str(tmp_path_factory.mktemp("rig") / "rig.h5"), progress=False)
    return res.path, res.summary


def test_bed_on_the_floor_is_its_mass(rig_result):
    """Gamma = 0.3 < 1: the bed never leaves the floor and moves rigidly with the cell."""
    path, summary = rig_result
    mass = summary["cases"][0]["total_particle_mass"]
    r = characterize_result(path, case=0, periods=PERIODS)
    print(f"Gamma {r.gamma:.3f}: M*/m = {r.effective_mass / mass:.4f}, eta = {r.loss_factor:.4f}")
    assert r.gamma == pytest.approx(0.3, rel=1e-9)
    assert r.effective_mass_magnitude == pytest.approx(mass, rel=0.02)
    assert abs(r.loss_factor) < 0.05
    assert r.mean_force == pytest.approx(mass * G, rel=0.01)  # the bed's weight


def test_force_power_matches_dissipation(rig_result):
    """Steady state: the mean power of the cell's force on the bed over whole periods equals the rate
    of the recorded contact dissipation (normal damping + friction); the exact ledger (heave work) and
    the bed's energy close the balance tightly."""
    path, summary = rig_result
    r = characterize_result(path, case=1, periods=PERIODS)
    with h5py.File(path) as f:
        t = f["record/time"][:]
        e = {k: f[f"energy/{k}"][1] for k in ("normal_damping", "friction", "cell_heave_work", "particle_kinetic",
                                              "particle_potential", "contact_elastic")}
    mask, _ = steady_window(t, F_RIG, PERIODS)
    i0, i1 = np.flatnonzero(mask)[[0, -1]]
    span = t[i1] - t[i0]
    rate = lambda x: (x[i1] - x[i0]) / span  # noqa: E731  [J/s]
    dissipation = rate(e["normal_damping"]) + rate(e["friction"])
    stored = rate(e["particle_kinetic"]) + rate(e["particle_potential"]) + rate(e["contact_elastic"])
    print(f"P_force = {r.dissipated_power:.4e} W, dD/dt = {dissipation:.4e} W, -dW/dt = "
          f"{-rate(e['cell_heave_work']):.4e} W, dE/dt = {stored:.3e} W")
    assert r.dissipated_power > 0
    assert r.dissipated_power == pytest.approx(dissipation, rel=0.05)
    assert r.dissipated_power == pytest.approx(-rate(e["cell_heave_work"]), rel=0.02)  # sampled vs exact
    assert r.dissipated_power == pytest.approx(dissipation + stored, rel=0.02)


def test_flying_bed_loses_effective_mass(rig_result):
    """Gamma = 5: the bed leaves the floor, the effective mass drops below the particle mass and the
    loss factor is large."""
    path, summary = rig_result
    mass = summary["cases"][1]["total_particle_mass"]
    r = characterize_result(path, case=1, periods=PERIODS)
    print(f"Gamma {r.gamma:.3f}: M*/m = {r.effective_mass / mass:.4f}, |M*|/m = "
          f"{r.effective_mass_magnitude / mass:.4f}, eta = {r.loss_factor:.3f}")
    assert r.gamma == pytest.approx(5.0, rel=1e-9)
    assert r.loss_factor > 0.1
    assert r.effective_mass_magnitude < 0.8 * mass
    assert r.mean_force == pytest.approx(mass * G, rel=0.1)  # momentum balance over whole periods
