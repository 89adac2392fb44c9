"""Energy ledger of a driven, damped beam with particles: drive work = stored + dissipated energy."""

import h5py
import numpy as np
import pytest

import warpdamp


def _cfg(device, moment_feedback, coupling="stage"):
    return {
        "beam": {},
        "cells": {"layout": "list", "positions": [0.80, 0.82, 0.84]},
        "particles": {"per_cell": 6},
        "contact": {"moment_feedback": moment_feedback},
        "drive": {"type": "random", "rms": 10.0},
        "run": {"duration": 0.015, "settle_time": 0.004, "device": device, "record_rate": 20000.0,
                "coupling": coupling},
    }


@pytest.mark.parametrize("coupling", ["stage", "subcycle"])
@pytest.mark.parametrize("moment_feedback", [True, False])
def test_energy_ledger_closes(device, tmp_path, moment_feedback, coupling):
    """Through ``warpdamp.run``: the per-stage coupling, and the subcycled one (its ledger and modal update made
    by each case's last cell block, its recorder samples riding on the interval launches)."""
    out = tmp_path / "ledger.h5"
    warpdamp.run(warpdamp.load_config(_cfg(device, moment_feedback, coupling)), str(out), progress=False)
    with h5py.File(out) as f:
        e = {k: f["energy"][k][0] for k in f["energy"]}
        assert f.attrs["status"] == "complete"
    stored = (e["beam_kinetic"] + e["beam_strain"] + e["particle_kinetic"] + e["particle_potential"]
              + e["contact_elastic"])
    dissipated = e["modal_damping"] + e["normal_damping"] + e["friction"]
    # without moment feedback the cells' moments do work on the particles that the beam never feels
    unfed = 0.0 if moment_feedback else e["cell_moment_work"]
    balance = e["drive_work"] - (stored - stored[0]) - dissipated + unfed
    scale = np.max(np.abs(e["drive_work"]))
    assert scale > 1e-5  # the drive did real work
    # many impacts: the particles dissipated a visible share
    assert e["normal_damping"][-1] + e["friction"][-1] > 2e-4 * scale
    assert np.max(np.abs(balance)) < 0.01 * scale
    # the particle side alone: work done on them by the cells = their energy change + their dissipation
    particle = (e["particle_kinetic"] + e["particle_potential"] + e["contact_elastic"])
    w_in = -(e["cell_heave_work"] + e["cell_moment_work"])
    p_bal = w_in - (particle - particle[0]) - e["normal_damping"] - e["friction"]
    assert np.max(np.abs(p_bal)) < 0.01 * max(np.max(np.abs(w_in)), 1e-12)
