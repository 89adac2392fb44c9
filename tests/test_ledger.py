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
    # without moment feedback the cells' moments put work into the particles (-cell_moment_work) that the beam
    # never supplies: the drive paid for the rest
    unfed = 0.0 if moment_feedback else e["cell_moment_work"]
    balance = e["drive_work"] - (stored - stored[0]) - dissipated - unfed
    scale = np.max(np.abs(e["drive_work"]))
    assert scale > 1e-5  # the drive did real work
    # many impacts: the particles dissipated a visible share
    assert e["normal_damping"][-1] + e["friction"][-1] > 2e-4 * scale
    assert np.max(np.abs(balance)) < 0.01 * scale
    # the run's own check of the ledger: the same closure, stored with the record, under its limit, no warning
    with h5py.File(out) as f:
        closure = f["energy"].attrs["closure"]
        assert not any(k.startswith("warning_energy") for k in f.attrs)
    assert closure[0] == pytest.approx(np.max(np.abs(balance)) / scale, rel=1e-9, abs=1e-15)
    assert closure[0] < warpdamp.api.ENERGY_CLOSURE_LIMIT
    # the particle side alone: work done on them by the cells = their energy change + their dissipation
    particle = (e["particle_kinetic"] + e["particle_potential"] + e["contact_elastic"])
    w_in = -(e["cell_heave_work"] + e["cell_moment_work"])
    p_bal = w_in - (particle - particle[0]) - e["normal_damping"] - e["friction"]
    assert np.max(np.abs(p_bal)) < 0.01 * max(np.max(np.abs(w_in)), 1e-12)
    # the beam side alone: drive work = its own energy change + modal damping + the work of the loads it feeds
    # to the cells (the heave force; the moment only with feedback)
    beam = e["beam_kinetic"] + e["beam_strain"]
    fed = e["cell_heave_work"] + (e["cell_moment_work"] if moment_feedback else 0.0)
    b_bal = e["drive_work"] - (beam - beam[0]) - e["modal_damping"] + fed
    assert np.max(np.abs(b_bal)) < 0.01 * scale


def _closed_ledger(n=200, seed=0):
    """A synthetic ledger of one beam case that closes exactly: drive work = stored energy change + dissipation."""
    rng = np.random.default_rng(seed)
    grow = lambda scale: np.cumsum(np.abs(rng.normal(size=n))) * scale  # noqa: E731
    e = {"beam_kinetic": np.abs(rng.normal(size=n)) * 1e-3, "beam_strain": np.abs(rng.normal(size=n)) * 1e-3,
         "particle_kinetic": np.abs(rng.normal(size=n)) * 1e-5, "particle_potential": rng.normal(size=n) * 1e-6,
         "contact_elastic": np.abs(rng.normal(size=n)) * 1e-7, "modal_damping": grow(1e-4),
         "normal_damping": grow(1e-5), "friction": grow(2e-6), "cell_heave_work": -grow(1e-5),
         "cell_moment_work": -grow(1e-7)}
    stored = sum(e[k] for k in ("beam_kinetic", "beam_strain", "particle_kinetic", "particle_potential",
                                "contact_elastic"))
    e["drive_work"] = stored - stored[0] + e["modal_damping"] + e["normal_damping"] + e["friction"]
    return {k: v[None, :] for k, v in e.items()}


def test_energy_closure_flags_a_ledger_that_does_not_close():
    """``energy_closure`` on synthetic ledgers: one that closes gives round-off; a drive work 3 % of its largest
    value off at the end gives 0.03 (over the limit); without moment feedback the moments' work on the particles
    is counted beside the drive's;
    a rig case balances the cells' work on the particles (a tenth of its friction loss missing shows); a case
    without work put in gives NaN; a record without particle columns (the bare beam) balances the beam alone."""
    from warpdamp.api import ENERGY_CLOSURE_LIMIT, energy_closure

    e = _closed_ledger()
    assert energy_closure(e, [0], True)[0] < 1e-14
    bad = dict(e, drive_work=e["drive_work"].copy())
    bad["drive_work"][0, -1] += 0.03 * np.max(np.abs(e["drive_work"]))
    c = energy_closure(bad, [0], True)[0]
    assert c == pytest.approx(0.03, rel=1e-9) and c > ENERGY_CLOSURE_LIMIT
    # without feedback the moments' work on the particles (-cell_moment_work > 0 here) comes from no drive: the
    # drive pays that much less (beam side: drive = beam energy change + modal damping - heave work; particle
    # side: -(heave + moment work) = particle energy change + particle dissipation)
    assert np.all(e["cell_moment_work"][:, 1:] < 0.0)
    unfed = dict(e, drive_work=e["drive_work"] + e["cell_moment_work"])
    assert energy_closure(unfed, [0], False)[0] < 1e-14
    assert energy_closure(unfed, [0], True)[0] > 1e-6
    # rig: work of the cells on the particles = particle energy change + particle dissipation
    particle = e["particle_kinetic"] + e["particle_potential"] + e["contact_elastic"]
    rig = dict(e, cell_moment_work=np.zeros_like(particle),
               cell_heave_work=-(particle - particle[:, :1] + e["normal_damping"] + e["friction"]))
    assert energy_closure(rig, [1], True)[0] < 1e-14
    lost = dict(rig, friction=rig["friction"] * 0.9)  # a tenth of the friction loss missing from the ledger
    assert energy_closure(lost, [1], True)[0] == pytest.approx(
        0.1 * rig["friction"][0, -1] / np.max(np.abs(rig["cell_heave_work"])), rel=1e-9)
    none = {k: np.zeros_like(v) for k, v in e.items()}
    assert np.isnan(energy_closure(none, [0], True)[0])
    beam = {k: e[k] for k in ("beam_kinetic", "beam_strain", "modal_damping")}
    beam["drive_work"] = (e["beam_kinetic"] + e["beam_strain"] - e["beam_kinetic"][:, :1] - e["beam_strain"][:, :1]
                          + e["modal_damping"])
    assert energy_closure(beam, [0], True)[0] < 1e-14


def test_a_run_whose_ledger_exceeds_the_limit_is_kept_and_flagged(tmp_path, monkeypatch, capsys):
    """A real run checked against a limit it cannot meet (1e-15): the record stays complete, the file names the
    case and the closure, and the warning reaches stderr."""
    import warpdamp.api as api

    monkeypatch.setattr(api, "ENERGY_CLOSURE_LIMIT", 1e-15)
    out = tmp_path / "flagged.h5"
    res = warpdamp.run(warpdamp.load_config(_cfg("cpu", True)), str(out), progress=False)
    with h5py.File(out) as f:
        assert f.attrs["status"] == "complete"
        msg = f.attrs["warning_energy_case_0"]
    assert f"{res.summary['energy_closure'][0]:.3g}" in msg and "case 0" in msg
    assert "case 0: the energy ledger closes only to" in capsys.readouterr().err


def test_run_check_reads_the_ledger_in_slabs_and_flags_each_bad_case(tmp_path, monkeypatch, capsys):
    """The run's check (``_energy_check``) reads ``/energy`` in slabs (here of 7 samples, so 29 slabs of 200
    samples): the closures equal ``energy_closure`` of the whole arrays; a case 3 % off is flagged with its closure,
    a case with a NaN sample is flagged as not finite, the closed case is not."""
    from types import SimpleNamespace

    import warpdamp.api as api

    e = _closed_ledger()
    three = {k: np.repeat(v, 3, axis=0) for k, v in e.items()}
    three["drive_work"][1, 150] += 0.03 * np.max(np.abs(e["drive_work"]))
    three["friction"][2, 77] = np.nan
    monkeypatch.setattr(api, "_LEDGER_SLAB", 7)
    with h5py.File(tmp_path / "ledger.h5", "w") as f:
        g = f.create_group("energy")
        for k, v in three.items():
            g.create_dataset(k, data=v)
        model = SimpleNamespace(host={"case_kind": np.zeros(3, dtype=np.int32)}, moment_feedback=True)
        closure = api._energy_check(SimpleNamespace(f=f), model)
        attrs = dict(f.attrs)
    whole = api.energy_closure(three, [0, 0, 0], True)
    assert closure[0] == pytest.approx(whole[0], rel=1e-12) and closure[0] < 1e-14
    assert closure[1] == pytest.approx(whole[1], rel=1e-12) and closure[1] == pytest.approx(0.03, rel=1e-9)
    assert closure[2] is None
    assert "warning_energy_case_0" not in attrs
    assert f"{closure[1]:.3g} of the work put in" in attrs["warning_energy_case_1"]
    assert "not finite" in attrs["warning_energy_case_2"]
    err = capsys.readouterr().err
    assert "case 1: the energy ledger" in err and "case 2: the energy ledger" in err


def test_a_failing_ledger_check_fails_no_finished_record(tmp_path, monkeypatch, capsys):
    """The check runs last and only reads: should it fail, the record still ends complete, the file and stderr say
    that the check failed, and the summary has no closure to mislead."""
    import warpdamp.api as api

    def broken(*args, **kwargs):
        raise KeyError("drive_work")

    monkeypatch.setattr(api, "_energy_check", broken)
    out = tmp_path / "unchecked.h5"
    res = warpdamp.run(warpdamp.load_config(_cfg("cpu", True)), str(out), progress=False)
    with h5py.File(out) as f:
        assert f.attrs["status"] == "complete"
        assert "KeyError" in f.attrs["warning_energy_check"]
        assert f["acquisition/force"].shape[-1] > 0
    assert "energy_closure" not in res.summary
    assert "the energy-ledger check failed" in capsys.readouterr().err


def test_the_recorder_sample_names_its_columns_after_the_ledger():
    """The host reads every recorder column by its name in ``SAMPLE_NAMES``: a sample of a state whose ledger
    integrals are set to distinct values holds each under its own name, and the cells' force, moment and contact
    energy and the particles' energies under theirs (the values the per-stage evaluation gives)."""
    from warpdamp.api import build
    from warpdamp.kernels.record import SAMPLE_COLUMNS, SAMPLE_NAMES
    from warpdamp.solver import RecordBuffer, SolverRK4
    from warpdamp.types import ENERGY_NAMES

    assert len(set(SAMPLE_NAMES)) == len(SAMPLE_NAMES) == SAMPLE_COLUMNS
    cfg = warpdamp.load_config({"cells": {"layout": "list", "positions": [0.84]}, "particles": {"per_cell": 3}})
    model, _, _ = build(cfg, "cpu")
    state = model.state()
    ledger = 1.0 + np.arange(len(ENERGY_NAMES), dtype=np.float64)
    state.energy.assign(ledger[None, :])
    solver = SolverRK4(model, use_graph=False)
    # moving balls pressed into the cell's floor: every sample column nonzero and distinct
    q = state.particle_q.numpy()
    q[: model.n_particles, 2] = np.min(q[: model.n_particles, 2]) - 2e-5 * (1 + np.arange(model.n_particles))
    state.particle_q.assign(q)
    state.particle_qd.assign(np.tile([0.01, 0.02, 0.03], (len(q), 1)))
    state.sync_stage()
    solver.evaluate(state)
    buf = RecordBuffer(model, 1)
    buf.sample(solver, state, 0)
    row = buf.numpy(1)[2][0, 0]
    for k, name in enumerate(ENERGY_NAMES):
        assert row[SAMPLE_NAMES.index(name)] == ledger[k]
    load = state.cell_load.numpy()[0]
    assert row[SAMPLE_NAMES.index("force_z")] == load[0] and row[SAMPLE_NAMES.index("moment_x")] == load[1]
    assert row[SAMPLE_NAMES.index("contact_elastic")] == load[4]
    mass = model.host["particle_mass"]
    z = state.particle_q.numpy()[: model.n_particles, 2]
    potential = float(np.sum(mass[: model.n_particles] * 9.80665 * z))
    assert row[SAMPLE_NAMES.index("particle_potential")] == pytest.approx(potential, rel=1e-12)
    kinetic = 0.5 * float(np.sum(mass[: model.n_particles])) * (0.01**2 + 0.02**2 + 0.03**2)
    assert row[SAMPLE_NAMES.index("particle_kinetic")] == pytest.approx(kinetic, rel=1e-12)
    assert len(set(row.tolist())) == SAMPLE_COLUMNS  # no two columns alike, so no swap passes


def test_the_unfed_moments_work_enters_the_ledger_with_its_sign(device, tmp_path):
    """The paper's 80 cells of 28 balls, moment feedback off (the default), 8 ms of drive: the cells' moments put
    ~1.5 % of the drive's work into the particles, more than the 1 % limit, so the ledger closes only with that
    work counted on the right side (counted the other way it read ~3 %, ignored ~1.5 %)."""
    from warpdamp.api import ENERGY_CLOSURE_LIMIT

    out = tmp_path / "dense.h5"
    res = warpdamp.run({"particles": {"per_cell": 28},
                        "run": {"duration": 0.008, "settle_time": 0.02, "coupling": "subcycle", "device": device}},
                       str(out), progress=False)
    with h5py.File(out) as f:
        e = {k: f["energy"][k][0] for k in f["energy"]}
    scale = np.max(np.abs(e["drive_work"]))
    assert np.max(np.abs(e["cell_moment_work"])) > ENERGY_CLOSURE_LIMIT * scale
    assert res.summary["energy_closure"][0] < 0.5 * ENERGY_CLOSURE_LIMIT


@pytest.mark.parametrize("steps", [10, 40])
def test_the_subcycled_beams_drive_work_and_damping_are_integrated_exactly(device, tmp_path, steps):
    """The beam side of a subcycled run's ledger (drive work = the beam's energy change + modal damping + the
    work it feeds the cells) closes within 2e-4 of the drive work at 10 and 40 steps per beam update, with the
    beam's 13 modes to 6 kHz: each interval's drive work and modal damping are integrated on the modes' exact
    trajectory (3-point Gauss-Legendre; measured 1.0e-6 and 2.0e-5). The trapezoid of the interval's ends, which the
    close used before, erred by (omega T)^2 / 12 of a mode's terms: 1.9e-3 and 2.8e-2 here."""
    cfg = _cfg(device, False, "subcycle")
    cfg["run"].update(subcycle_steps=steps, record_rate=25000.0)
    out = tmp_path / "ledger.h5"
    warpdamp.run(warpdamp.load_config(cfg), str(out), progress=False)
    with h5py.File(out) as f:
        e = {k: f["energy"][k][0] for k in f["energy"]}
        assert f["modal/omega"][-1] / (2 * np.pi) > 5000.0  # the beam's modes reach past the drive's band
    beam = e["beam_kinetic"] + e["beam_strain"]
    b_bal = e["drive_work"] - (beam - beam[0]) - e["modal_damping"] + e["cell_heave_work"]
    scale = np.max(np.abs(e["drive_work"]))
    assert np.max(np.abs(b_bal)) < 2e-4 * scale
