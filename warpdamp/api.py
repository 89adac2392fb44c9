"""``warpdamp.run(config, output)``: config -> model -> settle -> record -> HDF5 (the CLI's ``run``)."""

from __future__ import annotations

import contextlib
import os
import sys
import time as _time
from dataclasses import dataclass, field

import numpy as np

from .beam.builder import mesh_warning
from .config import Config, load_config
from .errors import ConfigError, WarpdampError
from .recorder import raise_if_stopped


@dataclass
class RunResult:
    """What a run returns: the HDF5 path and a summary (also stored in the file)."""

    path: str
    summary: dict = field(default_factory=dict)


def case_indices(config: Config, selected: bool = True) -> list[int]:
    """The sweep indices of the cases a run simulates: ``run.cases`` (in order), or every case of the sweep
    (also with ``selected=False``)."""
    sweep = config.data["sweep"]
    every = list(range(len(next(iter(sweep.values()))) if sweep else 1))
    return (list(config.data["run"]["cases"]) or every) if selected else every


def case_configs(config: Config, selected: bool = True) -> list[dict]:
    """One config dict per case a run simulates (:func:`case_indices`; with ``selected=False`` every case of
    the sweep): the ``[sweep]`` lists applied one value at a time."""
    from .config import sweep_case

    if not config.data["sweep"]:
        return [config.data]
    return [sweep_case(config.data, k) for k in case_indices(config, selected)]


def cell_shape(cells: dict):
    from .geometry import hexagon_cell, rectangle_cell

    if cells["shape"] == "hexagon":
        return hexagon_cell(cells["circumradius"], cells["height"])
    return rectangle_cell(cells["size_x"], cells["size_y"], cells["height"])


def cell_positions(c: dict) -> np.ndarray:
    """Cell centres (x, y) [m], shape (n_cells, 2)."""
    from .geometry import patch_layout

    cells = c["cells"]
    if c["rig"]["enabled"]:
        n = int(c["rig"]["cells"])
        return np.column_stack([np.arange(n) * 0.01, np.zeros(n)])
    L, half_width = c["beam"]["length"], 0.5 * c["beam"]["width"]
    # the cell's half extent across the beam: a hexagon of the patch has a vertex along x
    half_x = cells["circumradius"] if cells["shape"] == "hexagon" else 0.5 * cells["size_x"]
    if cells["layout"] == "patch":
        tip = cells["tip_y"] if cells["tip_y"] is not None else L
        if tip > L:
            raise ConfigError("cells.tip_y", f"{tip} m lies past the beam's tip ({L} m)")
        x, y = patch_layout(cells["circumradius"], int(cells["columns"]), int(cells["rows"]), tip)
        if np.min(y) < 0:
            raise ConfigError("cells.rows", f"{int(cells['rows'])} rows from y = {tip} m reach y = {np.min(y):.4g} "
                              "m, past the clamped root")
        if np.max(np.abs(x)) + half_x > half_width * (1 + 1e-9):
            raise ConfigError("cells.columns", f"{int(cells['columns'])} columns span "
                              f"{2 * (np.max(np.abs(x)) + half_x) * 1e3:.4g} mm, wider than the beam's "
                              f"{2 * half_width * 1e3:.4g} mm")
        return np.column_stack([x, y])
    pos = np.asarray(cells["positions"], dtype=np.float64)
    if pos.ndim == 1:
        pos = np.column_stack([np.zeros_like(pos), pos])
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ConfigError("cells.positions", "give [y, ...] or [[x, y], ...] in metres")
    if np.any(pos[:, 1] < 0) or np.any(pos[:, 1] > L):
        raise ConfigError("cells.positions", f"a cell lies outside the beam [0, {L}] m")
    if np.any(np.abs(pos[:, 0]) + half_x > half_width * (1 + 1e-9)):
        k = int(np.argmax(np.abs(pos[:, 0])))
        raise ConfigError("cells.positions", f"cell {k} at x = {pos[k, 0]:g} m reaches past the beam's edge "
                          f"(|x| + {half_x:g} m of cell > half the width, {half_width:g} m)")
    return pos


def read_rig_history(path, duration: float):
    """A rig motion history from a CSV file with a header and columns ``t [s], z [m][, theta [rad]]``,
    uniformly sampled from t = 0 and covering ``duration`` [s]: returns (rate [Hz], z, theta)."""
    from pathlib import Path

    p = Path(path)
    if not p.is_file():
        raise ConfigError("rig.history", f"no such file: {p}")
    try:
        data = np.loadtxt(p, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise ConfigError("rig.history", f"{p}: not a CSV of numbers after one header line ({exc})") from None
    if data.shape[1] not in (2, 3) or data.shape[0] < 4:
        raise ConfigError("rig.history", f"{p}: needs columns t, z[, theta] and at least 4 rows")
    bad = ~np.all(np.isfinite(data), axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        raise ConfigError("rig.history", f"{p}: row {k + 1} after the header is not finite: {data[k].tolist()}")
    t = data[:, 0]
    dt = np.diff(t)
    if abs(t[0]) > 1e-12 or np.any(dt <= 0) or np.ptp(dt) > 1e-6 * dt.mean():
        raise ConfigError("rig.history", f"{p}: t must start at 0 and be uniformly spaced")
    if t[-1] < duration:
        raise ConfigError("rig.history", f"{p}: ends at {t[-1]:g} s, before the record's {duration:g} s")
    theta = data[:, 2] if data.shape[1] == 3 else None
    return 1.0 / dt.mean(), data[:, 1], theta


def drive_signal(c: dict, duration: float) -> np.ndarray:
    """Drive force samples [N] at ``drive.generation_rate`` covering ``duration`` [s]."""
    from . import drive as drv

    d = c["drive"]
    fs = d["generation_rate"]
    n_dur = duration + 4.0 / fs
    seed = d["seed"] if d["seed"] is not None else c["run"]["seed"]
    if d["type"] == "random":
        # every case of a sweep sees the same realization unless its seed differs (common random numbers,
        # so that a parameter study compares the dampers, not the drives)
        x = drv.random_force(n_dur, fs, rms=d["rms"], band=tuple(d["band"]), seed=int(seed), psd=d["psd"])
    elif d["type"] == "sine":
        x = drv.sine_dwell(n_dur, fs, d["frequency"], d["amplitude"])
    elif d["type"] == "sweep":
        x = drv.sine_sweep(n_dur, fs, d["f_start"], d["f_stop"], d["amplitude"])
    elif d["type"] == "constant":
        x = np.full(int(round(n_dur * fs)), float(d["amplitude"]))
    else:
        x = np.zeros(int(round(n_dur * fs)))
    return np.asarray(x, dtype=np.float64)


def build(config: Config, device: str | None = None):
    """Model builder inputs for every case: returns (model, modal model, per-case info)."""
    from .beam import build_modal_model
    from .beam.sandwich import SandwichSection
    from .builder import ContactParameters, ModelBuilder, RigMotion
    from .geometry import fill_cell

    base = config.data
    modal = build_modal_model(base["beam"])
    shape = cell_shape(base["cells"])
    builder = ModelBuilder(shape, modal.n_modes)
    infos = []
    # k is the case's index in the whole sweep, so that a case run alone (run.cases) fills its cells as it
    # would among all the others
    for k, c in zip(case_indices(config), case_configs(config)):
        p, ct, w = c["particles"], c["contact"], c["walls"]
        contact = ContactParameters(p["youngs_modulus"], p["poisson"], w["youngs_modulus"], w["poisson"],
                                    ct["restitution_pp"], ct["restitution_pw"], ct["friction_pp"], ct["friction_pw"],
                                    ct["restitution_model"])
        xy = cell_positions(c)
        rng = np.random.default_rng([int(c["run"]["seed"]), k])
        n = int(p["per_cell"])
        r = float(p["radius"])
        mass = float(p["density"]) * 4.0 / 3.0 * np.pi * r**3
        particles = [(fill_cell(shape, r, n, rng), np.full(n, r), np.full(n, mass)) for _ in range(len(xy))]
        info = {"sweep_index": k, "cells": len(xy), "particles_per_cell": n, "particle_mass": mass,
                "total_particle_mass": mass * n * len(xy),
                "impact_duration_1m_s": contact.shortest_impact(r, mass) if n else None}
        if c["rig"]["enabled"]:
            rg = c["rig"]
            om = 2.0 * np.pi * rg["frequency"]
            amp = rg["amplitude"] if rg["acceleration"] is None else rg["acceleration"] * c["run"]["gravity"] / om**2
            motion = RigMotion(amplitude=amp, frequency=rg["frequency"], theta_amplitude=rg["theta_amplitude"])
            if rg["history"]:
                motion.history_rate, motion.history_z, motion.history_theta = read_rig_history(
                    rg["history"], c["run"]["duration"])
            builder.add_rig_case(motion, xy, particles, contact)
            info["rig_amplitude"] = amp
        else:
            builder.add_beam_case(modal, xy, particles, contact, c["drive"]["position"],
                                  drive_signal(c, c["run"]["duration"]))
            b = base["beam"]
            section = SandwichSection.from_layers(b["width"], b["face_thickness"], b["core_thickness"],
                                                  b["face_density"], b["face_youngs_modulus"], b["core_density"],
                                                  b["core_shear_modulus"])
            info["beam_mass"] = section.rhoA * b["length"]
            info["mass_ratio"] = info["total_particle_mass"] / info["beam_mass"]
        infos.append(info)
    run = base["run"]
    model = builder.finalize(device or run["device"], dt=run["dt"], gravity=(0.0, 0.0, -run["gravity"]),
                             friction_rate=base["contact"]["friction_rate"],
                             moment_feedback=base["contact"]["moment_feedback"],
                             drive_rate=base["drive"]["generation_rate"])
    return model, modal, infos


# steps of one settle launch at most: a launch runs to its end before Ctrl-C or SIGTERM is seen, so this bounds
# the wait for a stop (2 ms of settle: ~2 s of one CPU core for the paper's 93 % case, was up to 1/20 of the
# settle, ~20 s) and the progress bar's period; a launch's boundary leaves the bed bitwise the same
SETTLE_CHUNK_STEPS = 2000


def settle(model, state, solver, duration: float, restitution: float = 0.3, progress=None, threads: int = 1):
    """Let the particles settle under gravity in cells held at rest, with extra normal damping
    (restitution ``restitution``); the measured record starts afterwards from t = 0, particles at rest.

    ``threads``: CPU threads of the subcycled particle kernel that advances the bed (``run.cpu_threads``).

    Returns the particle velocities at the end of the settle, before they are zeroed [m/s], shape
    (n_particles, 3) (absolute = relative to the cell: the cells are at rest); zeros if nothing settled."""
    import warp as wp

    from .builder import tsuji_alpha

    if model.n_particles == 0 or duration <= 0:
        return np.zeros((model.n_particles, 3))
    # cells at rest need no beam: the subcycled particle kernel alone advances the particles (the same
    # RK4 and contacts, summed in the same order on the CPU), many steps per launch; its lists are rebuilt
    # every 5 steps as in a record (at n_sub = 1, every step: the settle took 1.3x as long, the same bed)
    fast = None
    if np.all(model.host["case_kind"] == 0):
        from .solver import SolverSubcycle

        try:
            fast = SolverSubcycle(model, n_sub=10, use_graph=False, threads=threads)
        except ValueError:  # too many particles in a cell for the shared-memory kernel
            fast = None
    kind, rig, contact = (a.numpy().copy() for a in (model.case_kind, model.case_rig, model.case_contact))
    c2 = contact.copy()
    c2[:, 2] = np.maximum(c2[:, 2], tsuji_alpha(restitution))
    c2[:, 3] = np.maximum(c2[:, 3], tsuji_alpha(restitution))
    model.case_kind.assign(np.ones_like(kind))
    model.case_rig.assign(np.zeros_like(rig))
    model.case_contact.assign(c2)
    n_steps = int(round(duration / model.dt))
    chunk = max(1, min(n_steps // 20, SETTLE_CHUNK_STEPS))
    done = 0
    while done < n_steps:
        raise_if_stopped()
        k = min(chunk, n_steps - done)
        if fast is not None:
            fast.advance_particles_at_rest(state, k)
        else:
            solver.step(state, k)
        done += k
        if progress:
            progress.update(done * model.dt, phase="settle")
    model.case_kind.assign(kind)
    model.case_rig.assign(rig)
    model.case_contact.assign(contact)
    if fast is not None:
        try:
            fast.check()
        except RuntimeError as exc:
            raise WarpdampError(f"{exc} (in the settle, cells at rest: the balls moved too fast, as when run.dt "
                                "is too large for the contacts or a deposition overlaps)") from None
    qd_end = state.particle_qd.numpy()[: model.n_particles].copy()
    # restart the clock and the ledger; particles at rest
    state.step.zero_()
    state.energy.zero_()
    state.particle_qd.zero_()
    state.particle_w.zero_()
    state.sync_stage()
    wp.synchronize_device(model.device)
    return qd_end


def static_equilibrium(model, state, solver):
    """Start beam cases at the static deflection under the settled particles' weight: modal coordinates
    q_i = sum_j psi_i(y_j) F_j / (m_i omega_i^2) and the particles moved with their cells."""
    from .solver import set_particle_state

    h = model.host
    if model.n_particles == 0:
        return
    solver.evaluate(state)
    fz = state.cell_load.numpy()[: model.n_cells, 0]
    q = np.zeros((model.n_cases, model.n_modes))
    for k in range(model.n_cases):
        if h["case_kind"][k] != 0:
            continue
        s, n = h["case_cell_start"][k], h["case_cell_count"][k]
        load = h["cell_psi"][s:s + n].T @ fz[s:s + n]
        q[k] = load / (h["modal_mass"][k] * h["modal_omega"][k] ** 2)
    w = np.einsum("cm,cm->c", h["cell_psi"], q[h["cell_case"]])
    th = np.einsum("cm,cm->c", h["cell_dpsi"], q[h["cell_case"]])
    pos = state.particle_q.numpy()[: model.n_particles]
    pc = h["particle_cell"]
    cth, sth = np.cos(th[pc]), np.sin(th[pc])
    new = np.column_stack([pos[:, 0], cth * pos[:, 1] - sth * pos[:, 2], sth * pos[:, 1] + cth * pos[:, 2] + w[pc]])
    state.modal_q.assign(q)
    set_particle_state(state, q=new)


def fill_fractions(model, state) -> np.ndarray:
    """Packed-bed height over cell height per case, averaged over its cells (the paper's fill fraction)."""
    from .geometry import bed_height

    h = model.host
    shape = h["shape"]
    pos = state.particle_q.numpy()[: model.n_particles]
    out = np.zeros(model.n_cases)
    kin = state.cell_kin.numpy()
    for k in range(model.n_cases):
        s, n = h["case_cell_start"][k], h["case_cell_count"][k]
        vals = []
        for c in range(s, s + n):
            p0, cnt = h["cell_particle_start"][c], h["cell_particle_count"][c]
            if cnt == 0:
                continue
            z = pos[p0:p0 + cnt, 2] - (kin[c, 0] if model.n_cells else 0.0)
            vals.append(bed_height(shape, z, h["particle_radius"][p0:p0 + cnt]) / shape.height)
        out[k] = float(np.mean(vals)) if vals else 0.0
    return out


def run(config=None, output: str = "result.h5", progress: bool = True, device: str | None = None,
        overwrite: bool = False) -> RunResult:
    """Run the simulation a config describes and write the HDF5 result to ``output``.

    Args:
        config: a :class:`~warpdamp.config.Config`, a path to a TOML file, a dict, or None (defaults)
        output: result file path; an existing file is refused (its record would be lost) unless ``overwrite``
        progress: show a progress bar with simulated time, speed and ETA on stderr
        device: Warp device, overriding ``run.device``
        overwrite: replace an existing ``output``
    """
    from .progress import Progress
    from .recorder import ResultWriter, check_output
    from .solver import SolverRK4

    if not isinstance(config, Config):
        config = load_config(config)
    check_output(output, overwrite)
    c = config.data
    run_c = c["run"]
    dev, threads = device or run_c["device"], int(run_c["cpu_threads"])
    _check_device_and_threads(dev, threads)
    t_wall0 = _time.perf_counter()
    model, modal, infos = build(config, dev)
    dt_warning = _time_step_warning(infos, run_c["dt"])
    mesh_msg = mesh_warning(c["beam"], model.n_modes) if model.n_modes else None
    if mesh_msg:
        print(f"warpdamp: warning: {mesh_msg}", file=sys.stderr)
    sensors_y = np.asarray(c["sensors"]["positions"], dtype=np.float64)
    psi_s = modal.shape(sensors_y)  # (n_sensors, n_modes)
    writer = ResultWriter(output, config, dev, model.n_cases, model.n_modes, len(sensors_y))
    summary = {"cases": infos, "n_particles": model.n_particles, "n_cells": model.n_cells,
               "n_modes": model.n_modes, "device": dev, "cpu_threads": threads}
    if dt_warning:
        writer.f.attrs["warning_time_step"] = dt_warning
    if mesh_msg:
        writer.f.attrs["warning_beam_mesh"] = mesh_msg
    with _closed_with_status(writer, c, summary):
        _write_static(writer, model, modal, c, sensors_y)
        state = model.state()
        solver = SolverRK4(model, use_graph=run_c["cuda_graph"])
        bar = Progress(run_c["settle_time"] + run_c["duration"], enabled=progress)
        t0 = _time.perf_counter()
        qd_settled = settle(model, state, solver, run_c["settle_time"], progress=bar, threads=threads)
        summary["settle_wall_s"] = _time.perf_counter() - t0
        static_equilibrium(model, state, solver)
        vz, speed, warnings = _settle_check(writer, model, qd_settled, run_c["settle_time"], run_c["gravity"])
        summary.update(settle_max_vertical_speed_m_s=vz, settle_max_speed_m_s=speed)
        if warnings:  # now, before the record: a long run can be stopped and restarted with a longer settle
            print("\n" * bool(bar.line) + "\n".join(f"warpdamp: warning: {m}" for m in warnings), file=sys.stderr)
        solver.evaluate(state)
        ff = fill_fractions(model, state)
        summary["fill_fraction"] = ff.tolist()
        writer.static("particles", "fill_fraction", ff, "-", definition="packed-bed height / cell height")
        writer.static("particles", "initial_positions", state.particle_q.numpy()[: model.n_particles], "m")
        writer.f["particles"].attrs["initial_cell_heave"] = state.cell_kin.numpy()[: max(model.n_cells, 1), 0]
        # decided over the whole sweep, so that a case run alone (run.cases) is recorded as among the others (no
        # case with balls or a rig: per_cell is the only source of particles, the rig the only other case kind)
        bare = run_c["bare_beam_exact"] and all(int(cc["particles"]["per_cell"]) == 0 and not cc["rig"]["enabled"]
                                                for cc in case_configs(config, selected=False))
        solver = _record_solver(model, run_c, solver, threads, bare, summary)
        _record_and_close(writer, model, modal, solver, state, c, psi_s, bar, summary, bare)
        summary["total_wall_s"] = _time.perf_counter() - t_wall0
    return RunResult(output, summary)


@contextlib.contextmanager
def _closed_with_status(writer, c: dict, summary: dict):
    """The result file closed however the block ends, with its status ("complete", or "interrupted: ..." and the
    acquisition of what was recorded) and ``summary``; Ctrl-C and SIGTERM wait for the closing. The block's error
    is raised after."""
    from .recorder import stops_deferred

    status = "complete"
    try:
        yield
    except KeyboardInterrupt as exc:
        status = f"interrupted: {exc or 'keyboard interrupt'} (the record so far is kept)"
        raise
    except Exception as exc:
        status = f"interrupted: {type(exc).__name__}: {exc} (the record so far is kept)"
        raise
    finally:
        with stops_deferred():  # a second Ctrl-C must not cut the closing of what was recorded
            if status != "complete":
                _salvage_acquisition(writer, c)
            writer.close(status, summary)


def _record_solver(model, run_c, solver, threads: int, bare: bool, summary: dict):
    """The record's solver: the subcycled coupling where the config asks for it (and the record is not the bare
    beam's exact path), else the per-stage ``solver``; its description goes into ``summary``."""
    if run_c["coupling"] == "subcycle" and not bare:
        from .solver import SolverSubcycle

        layout = run_c.get("contact_layout", "auto")
        solver = SolverSubcycle(model, int(run_c["subcycle_steps"]), lanes=int(run_c["lanes"]) or None,
                                use_graph=run_c["cuda_graph"], contact_precision=run_c["contact_precision"],
                                layout=None if layout == "auto" else layout,
                                skin=run_c["contact_skin"] or None, list_steps=int(run_c["list_steps"]) or None,
                                threads=threads)
        summary["coupling"] = (f"subcycle ({int(run_c['subcycle_steps'])} steps, {solver.lanes} lanes, "
                               f"{solver.contact_precision} contact law, {solver.layout} layout, skin "
                               f"{solver.skin:.3g} m, lists every {solver.list_steps} steps)")
        summary["record_cpu_threads"] = solver.threads
    else:
        summary["coupling"] = "stage"
        summary["record_cpu_threads"] = 1
    return solver


def _record_and_close(writer, model, modal, solver, state, c, psi_s, bar, summary: dict, bare: bool,
                      resume: dict | None = None):
    """The record (from its start, or from a checkpoint with ``resume``, see :func:`_record`) and what follows
    it: the final state's sinking, the acquisition and the energy ledger's check, into ``summary``."""
    run_c = c["run"]
    t1 = _time.perf_counter()
    if bare:
        _record_bare_beam(writer, model, modal, c, psi_s)
    else:
        _record(writer, model, solver, state, c, psi_s, bar, settle_offset=run_c["settle_time"], resume=resume)
    wall = _time.perf_counter() - t1 + (resume["record_wall_s"] if resume else 0.0)
    n_steps = int(round(run_c["duration"] / model.dt))
    summary.update(record_wall_s=wall, steps=n_steps, bare_beam_exact=bool(bare),
                   wall_s_per_simulated_s=wall / run_c["duration"],
                   particle_steps_per_s=model.n_particles * n_steps / wall if wall > 0 else 0.0)
    bar.close()
    solver.evaluate(state)  # the cell kinematics of the final state (a recorder sample reads loads only)
    summary["max_sinking_m"] = _max_sinking(writer, model, state)
    _write_acquisition(writer, c)
    # last, once the results are written: it only reads them, and its own failure fails no finished record
    try:
        summary["energy_closure"] = _energy_check(writer, model)
    except Exception as exc:  # noqa: BLE001
        writer.f.attrs["warning_energy_check"] = f"the energy-ledger check failed: {type(exc).__name__}: {exc}"
        print(f"warpdamp: warning: the energy-ledger check failed ({type(exc).__name__}: {exc}); the record "
              "is complete", file=sys.stderr)


def _check_device_and_threads(dev: str, threads: int):
    """Warp initialized, the run's device checked, and its CPU threads (``run.cpu_threads``) checked against it
    and the cores this process may use."""
    import warp as wp

    wp.config.quiet = True
    wp.init()
    try:
        wp.get_device(dev)
    except Exception:
        raise WarpdampError(f"config key 'run.device': Warp has no device {dev!r} here "
                            f"(available: {', '.join(d.alias for d in wp.get_devices())})") from None
    if threads > 1 and wp.get_device(dev).is_cuda:
        raise ConfigError("run.cpu_threads", f"is for CPU runs; a CUDA launch runs every cell at once: leave it at 1 "
                          f"on {dev}")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if threads > cores:
        print(f"warpdamp: warning: run.cpu_threads = {threads} is more than the {cores} cores this process may use: "
              "the threads share them and the run goes no faster (the result is the same)", file=sys.stderr)


def _read_checkpoint(path: str):
    """The checkpoint of a stopped run's result, checked for :func:`resume`: returns (checkpoint: dict with
    ``rows``, ``time``, ``record_wall_s``, ``solver``, ``state`` and ``extra`` (name -> NumPy array), the root
    attributes as a dict). Raises :class:`WarpdampError` saying why a file cannot be resumed."""
    from pathlib import Path

    import h5py

    from ._version import __version__

    p = Path(path)
    if not p.is_file():
        raise WarpdampError(f"no such result file: {p}")
    try:
        f = h5py.File(p, "r")
    except OSError as exc:
        raise WarpdampError(f"cannot read {p} as an HDF5 result ({exc})") from None
    with f:
        attrs = dict(f.attrs)
        if "config_toml" not in attrs or "record" not in f:
            raise WarpdampError(f"{p} is not a warpdamp result (it has no config_toml attribute or /record)")
        status = str(attrs.get("status", ""))
        if status == "complete":
            raise WarpdampError(f"{p}: its record is complete; there is nothing to resume")
        if "warning_contact_lists" in attrs:
            raise WarpdampError(f"{p} stopped on a failure of the contact lists, which a resumed run would meet "
                                f"again: {attrs['warning_contact_lists']}")
        version = str(attrs.get("warpdamp_version", "?"))
        if version != __version__:
            raise WarpdampError(f"{p} was written by warpdamp {version}, this is {__version__}: a record goes on "
                                "only with the code that began it; run it again")
        g = f.get("checkpoint")
        rows = int(g.attrs.get("rows", -1)) if g is not None else -1
        if g is None:
            raise WarpdampError(f"{p} has no checkpoint: the run stopped before its record began (in the settle), "
                                "or its record is a bare beam's exact response; run it again")
        if rows < 1:
            raise WarpdampError(f"{p}: its checkpoint is incomplete (the run was killed while writing it); run it "
                                "again")
        if rows > f["record/time"].shape[0]:
            raise WarpdampError(f"{p}: its checkpoint is of record row {rows - 1}, past the record's "
                                f"{f['record/time'].shape[0]} rows; the file is damaged")
        ckpt = {"rows": rows, "time": float(g.attrs["time"]),
                "record_wall_s": float(g.attrs["record_wall_s"]), "solver": str(g.attrs["solver"]),
                "state": {name: g[name][()] for name in CHECKPOINT_STATE},
                "extra": {str(name): g[str(name)][()] for name in g.attrs["extra"]}}
    return ckpt, attrs


def resume(path, progress: bool = True, device: str | None = None, threads: int | None = None) -> RunResult:
    """Go on with a stopped run's record (Ctrl-C, SIGTERM, a failure or a kill) from its last checkpoint
    (``output.checkpoint_interval``), in the same file, to the record's end: the rows after the checkpoint are
    dropped and made again, then the acquisition and the ledger's check are written as a whole run writes them.
    The file is then the uninterrupted run's, bitwise, on the CPU and on CUDA (``tests/test_resume.py``; an H200).

    Args:
        path: the result file of the stopped run (written by the same warpdamp version)
        progress: show a progress bar on stderr
        device: Warp device (default: the device the run was made on)
        threads: CPU threads of the subcycled kernel (default: the run's ``run.cpu_threads``; the result does not
            depend on them)
    """
    import json

    import warp as wp

    from .config import stored_config
    from .progress import Progress
    from .recorder import ResultWriter
    from .solver import SolverRK4

    path = str(path)
    ckpt, attrs = _read_checkpoint(path)
    config = stored_config(attrs, {"run": {"cpu_threads": int(threads)}} if threads is not None else None)
    c = config.data
    run_c = c["run"]
    kind = "SolverSubcycle" if run_c["coupling"] == "subcycle" else "SolverRK4"
    if kind != ckpt["solver"]:
        raise WarpdampError(f"{path}: its checkpoint is of a {ckpt['solver']} record, its config makes a {kind}; "
                            "the file does not belong to this config")
    dev, threads = device or str(attrs.get("device", run_c["device"])), int(run_c["cpu_threads"])
    _check_device_and_threads(dev, threads)
    t_wall0 = _time.perf_counter()
    model, modal, infos = build(config, dev)
    state = model.state()
    for name, data in ckpt["state"].items():
        arr = getattr(state, name)
        shape = arr.numpy().shape
        if shape != data.shape:
            raise WarpdampError(f"{path}: its checkpoint's {name} has shape {data.shape}, the model built from its "
                                f"config {shape}; the file does not belong to this config")
        arr.assign(data)
    state.sync_stage()
    sensors_y = np.asarray(c["sensors"]["positions"], dtype=np.float64)
    psi_s = modal.shape(sensors_y)
    try:
        writer = ResultWriter.reopen(path, ckpt["rows"])
    except OSError as exc:
        raise WarpdampError(f"cannot open {path} for writing ({exc}); is its run still going?") from None
    f = writer.f
    old = json.loads(f.attrs["summary_json"]) if "summary_json" in f.attrs else {}
    fill = f["particles/fill_fraction"][()].tolist() if "particles/fill_fraction" in f else []
    summary = {"cases": infos, "n_particles": model.n_particles, "n_cells": model.n_cells, "n_modes": model.n_modes,
               "device": dev, "cpu_threads": threads, "fill_fraction": fill, **old}
    summary["resumed"] = list(old.get("resumed", [])) + [
        {"from_s": ckpt["time"], "status_before": str(attrs.get("status", "")), "device": dev, "cpu_threads": threads}]
    # what the stop left behind the checkpoint: made again, or written again at the end
    if "acquisition" in f:
        del f["acquisition"]
    for key in [a for a in f.attrs if a == "acquisition_note" or a.startswith("warning_energy")]:
        del f.attrs[key]
    for key in list(f.get("snapshots", {})):
        t_snap = f[f"snapshots/{key}"].attrs.get("time")  # none: a snapshot cut by a stop (made again)
        if t_snap is None or float(t_snap) > ckpt["time"] * (1 + 1e-12):
            del f[f"snapshots/{key}"]
    f.attrs["status"] = "running"
    with _closed_with_status(writer, c, summary):
        wp.synchronize_device(model.device)
        solver = _record_solver(model, run_c, SolverRK4(model, use_graph=run_c["cuda_graph"]), threads, False,
                                summary)
        if hasattr(solver, "restore"):
            solver.restore(state, ckpt["extra"])
        start = run_c["settle_time"] + ckpt["time"]
        bar = Progress(run_c["settle_time"] + run_c["duration"], enabled=progress, start_s=start)
        _record_and_close(writer, model, modal, solver, state, c, psi_s, bar, summary, False, resume=ckpt)
        summary["resumed"][-1]["wall_s"] = _time.perf_counter() - t_wall0
    return RunResult(path, summary)


# [-] fewest RK4 steps across the shortest elastic impact (at 1 m/s) below which a run is warned of (the
# paper: ~20 at 1 us; at 2 us, ~10, the tests run quietly)
STEPS_PER_IMPACT = 5


def _time_step_warning(infos, dt: float) -> str | None:
    """A warning (printed now, before any work, and kept in the file) when ``dt`` resolves the shortest Hertz
    impact of any case at 1 m/s by fewer than :data:`STEPS_PER_IMPACT` steps: the contact forces are then
    integrated too coarsely to trust (the paper's acrylic balls: ~20 us, 20 steps at its 1 us)."""
    durations = [(i["impact_duration_1m_s"], k) for k, i in enumerate(infos) if i.get("impact_duration_1m_s")]
    if not durations:
        return None
    tc, k = min(durations)
    if dt * STEPS_PER_IMPACT <= tc:
        return None
    msg = (f"run.dt = {dt:g} s resolves the shortest impact (case {k}: {tc:.3g} s, elastic Hertz at 1 m/s) by "
           f"{tc / dt:.2g} steps, fewer than {STEPS_PER_IMPACT}: the contact forces are integrated too coarsely to "
           f"trust; use run.dt <= {tc / STEPS_PER_IMPACT:.3g} s")
    print(f"warpdamp: warning: {msg}", file=sys.stderr)
    return msg


def _salvage_acquisition(writer, c):
    """The acquisition of an interrupted run, from the samples it recorded, so that ``warpdamp frf`` reads
    what was measured up to the interruption. Never raises: the run's own error is the one to report."""
    try:
        if "acquisition" in writer.f or "record" not in writer.f:
            return
        _write_acquisition(writer, c)
        if "acquisition" in writer.f:
            t = writer.f["record/time"]
            writer.f["acquisition"].attrs["note"] = (
                f"made from the interrupted record, {float(t[0]):.6g} to {float(t[-1]):.6g} s")
    except Exception as exc:  # noqa: BLE001
        try:
            writer.f.attrs["acquisition_note"] = f"no acquisition of the interrupted record: {exc}"
        except Exception:  # noqa: BLE001
            pass


# [m/s] largest vertical ball speed at the end of the settle that still counts as a settled bed (measured:
# see _settle_check)
SETTLED_VERTICAL_SPEED = 0.01


def _settle_check(writer, model, qd_settled, settle_time: float, gravity: float):
    """Was the bed still moving when the record started? The largest vertical ball speed at the end of the
    settle (cells at rest: absolute = relative to the cell) per case, against ``SETTLED_VERTICAL_SPEED``.

    The random deposition (``geometry.fill_cell``) leaves balls perched or with a gap below them; they fall
    into place during the settle. Measured on the CPU (dt = 1 us): the largest |v_z| per case at the end of
    the settle [mm/s], in brackets how far a ball then sank in a quiet 0.1 s continuation from rest [mm]
    (r = 1.25 mm, 0.1 r = 0.125 mm):

    - 4 cells, seeds 1-4, 6 | 18 balls: 2 ms 17.7-19.6 | 19.6; 4 ms 33-37 | 39 (free fall, g t); 10 ms
      29-95 | 89-98; 50 ms 0.13-19 | 1.3-31; 150 ms 0.12-1.3 | 0.57-1.2 (18 balls, seed 1: [0.07])
    - 80 cells (the default patch), 6 balls, seeds 1-3: 4 ms 39 [1.4]; 20 ms 109 [1.1]; 50 ms 46, 105
      [0.95, 0.94]; 100 ms 36, 7.4, 15 [0.41, 0.35, 0.92]; 150 ms 6.0, 8.3, 13 [0.17, 0.12, 0.16]; 300 ms
      4.2. 18 balls, seed 1: 4 ms 39 [1.8]; 50 ms 40 [0.96]; 150 ms 24 [0.91]; 300 ms 4.8 [0.38]

    The limit, 10 mm/s (g x 1 ms), lies well above what the 4-cell beds keep after 150 ms (at most 1.3 mm/s;
    18 balls, seed 1, then sank 0.07 mm) and the 80-cell beds after 300 ms (4.2, 4.8), and well below a ball
    still falling after 2-20 ms (18-109 mm/s); in the 80-cell beds after 100-150 ms, where creeping and
    settled cells mix, it parts them as well as any limit does: above 8.3 (sank 0.12), under 13-15 (sank
    0.16, 0.92). The vertical component, because the speed also counts balls rolling along the floor (no
    rolling resistance: up to 27 mm/s after 150 ms), which do not sink. A ball falling freely through 0.1 r
    reaches sqrt(0.2 g r) = 50 mm/s, more than a 4 ms settle leaves (g t = 39 mm/s): no limit. Not caught: a
    ball creeping off its perch more slowly (80-cell beds at 4.8-7.4 mm/s still sank 0.17-0.38 mm in 0.1 s).
    A settle shorter than limit / g (1.0 ms) cannot build up the speed: flagged as too short to tell. The
    record's own sinking is no test: under a drive the bed fluidizes and rearranges, so balls of a settled
    start sink by millimetres (:func:`_max_sinking`).

    Writes ``/particles`` attributes ``settle_max_vertical_speed``, ``settle_max_speed`` (n_cases,) [m/s] and
    ``settled_vertical_speed`` [m/s] (the limit), each with ``units_<name>``, and ``warning_case_{k}`` on
    ``/``. Returns (largest vertical speed per case [m/s], largest speed per case [m/s], warning messages)."""
    case = _particle_case(model)
    vz, speed = np.abs(qd_settled[:, 2]), np.linalg.norm(qd_settled, axis=1)
    vz_max = [float(np.max(vz[case == k], initial=0.0)) for k in range(model.n_cases)]
    speed_max = [float(np.max(speed[case == k], initial=0.0)) for k in range(model.n_cases)]
    a = writer.f["particles"].attrs
    for name, value in (("settle_max_vertical_speed", vz_max), ("settle_max_speed", speed_max),
                        ("settled_vertical_speed", SETTLED_VERTICAL_SPEED)):
        a[name] = value
        a[f"units_{name}"] = "m/s"
    limit = SETTLED_VERTICAL_SPEED * 1e3
    warnings = []
    for k in range(model.n_cases):
        if not np.any(case == k):
            continue
        if settle_time * gravity < SETTLED_VERTICAL_SPEED:
            msg = (f"case {k}: run.settle_time = {settle_time:g} s is too short to tell whether the bed settled "
                   f"(a ball falling freely for that long reaches {settle_time * gravity * 1e3:.3g} mm/s, under "
                   f"the {limit:g} mm/s limit): the record may start from the random deposition; lengthen "
                   "run.settle_time")
        elif vz_max[k] > SETTLED_VERTICAL_SPEED:
            msg = (f"case {k}: at the end of the {settle_time:g} s settle a ball still moved at "
                   f"{vz_max[k] * 1e3:.3g} mm/s vertically (a settled bed: under {limit:g} mm/s): the record "
                   "did not start from a settled bed; lengthen run.settle_time")
        else:
            continue
        writer.f.attrs[f"warning_case_{k}"] = msg
        warnings.append(msg)
    return vz_max, speed_max, warnings


def _max_sinking(writer, model, state) -> list:
    """Largest sinking of a ball relative to its cell over the record [m], per case: reported, not judged.
    Under the paper's random drive the bed fluidizes and rearranges, so balls of a settled start sink by
    millimetres; whether the start was settled is :func:`_settle_check`'s question."""
    if model.n_particles == 0:
        return [0.0] * model.n_cases  # one per case, as with particles (the merge joins them by case)
    h = model.host
    z0 = writer.f["particles/initial_positions"][:, 2]
    kin0 = writer.f["particles"].attrs["initial_cell_heave"]
    z1 = state.particle_q.numpy()[: model.n_particles, 2]
    kin1 = state.cell_kin.numpy()[: model.n_cells, 0]
    pc = h["particle_cell"]
    sink = (z0 - kin0[pc]) - (z1 - kin1[pc])
    case = _particle_case(model)
    return [float(np.max(sink[case == k])) if np.any(case == k) else 0.0 for k in range(model.n_cases)]


def _particle_case(model) -> np.ndarray:
    """The case of every particle, shape (n_particles,) (a particle-free model holds empty float index
    arrays, hence the casts)."""
    h = model.host
    return np.asarray(h["cell_case"], dtype=np.int64)[np.asarray(h["particle_cell"], dtype=np.int64)]


def _write_static(writer, model, modal, c, sensors_y):
    h = model.host
    writer.static("sensors", "positions", sensors_y, "m")
    writer.static("sensors", "names", np.asarray(c["sensors"]["names"], dtype="S"), "")
    writer.static("modal", "omega", modal.omega, "rad/s")
    writer.static("modal", "zeta", modal.zeta, "-")
    writer.static("modal", "mass", modal.mass, "kg")
    writer.static("modal", "psi_sensors", modal.shape(sensors_y), "-")
    writer.static("modal", "psi_drive", modal.shape([c["drive"]["position"]])[0], "-")
    writer.static("cells", "positions", h["cell_xy"], "m")
    writer.static("cells", "case", h["cell_case"], "-")
    writer.static("particles", "radius", h["particle_radius"], "m")
    writer.static("particles", "mass", h["particle_mass"], "kg")
    writer.static("particles", "cell", h["particle_cell"], "-")
    writer.static("drive", "position", c["drive"]["position"], "m")


def _record(writer, model, solver, state, c, psi_s, bar, settle_offset: float, resume: dict | None = None):
    """The record: blocks of recorder samples, each written as the next runs, with the snapshots and the
    checkpoints (``output.checkpoint_interval``) at block ends. With ``resume`` (:func:`_read_checkpoint`) it
    goes on from a checkpoint's row, the state restored, instead of sampling the start."""
    from .recorder import stops_deferred
    from .solver import RecordBuffer, particle_state_numpy, record_block

    run_c = c["run"]
    writer.f["record"].attrs["sample_rate"] = run_c["record_rate"]
    every = int(round(1.0 / (run_c["record_rate"] * model.dt)))
    n_samples = int(round(run_c["duration"] / model.dt)) // every
    # samples per block (one CUDA graph): subcycled, one node per interval (a sample rides on one), ~25 per
    # step per-stage
    chunk = max(1, min(1024 if hasattr(solver, "n_sub") else 64, n_samples))
    # two buffers: the device fills one while the host checks and writes the other (on CUDA the block's copy is
    # queued behind it, and the host waits for that copy only, not for the next block)
    bufs = (RecordBuffer(model, chunk), RecordBuffer(model, chunk))
    snaps = sorted(float(t) for t in c["output"]["snapshots"])
    snap_rows = {int(round(t / (every * model.dt))): t for t in snaps}
    flag = getattr(solver, "flag", None)  # the subcycled solver's contact-list flags
    t_start = _time.perf_counter()
    wall0 = resume["record_wall_s"] if resume else 0.0  # record wall before this run's part
    if resume is None:
        bufs[0].sample(solver, state, 0)
        _flush(writer, model, bufs[0].numpy(1), 0, every, psi_s)
        done = 1
    else:
        done = int(resume["rows"])
    k, pending = done - 1, None
    interval = float(c["output"]["checkpoint_interval"])
    _write_checkpoint(writer, model, solver, state, done, wall0)  # the record's start (or where it went on)
    last_checkpoint = _time.perf_counter()

    def finish(block):
        buf, window, first_row, k_end = block
        rows, flags = buf.finish()
        _check_block(writer, solver, window, flags)
        _flush(writer, model, rows, first_row, every, psi_s)
        bar.update(settle_offset + k_end * every * model.dt, phase="record")

    while k < n_samples:
        raise_if_stopped()
        # blocks of up to `chunk` samples (one CUDA graph each), ending at the snapshot times
        n = min(chunk, n_samples - k, min((r for r in snap_rows if r > k), default=n_samples) - k)
        buf = bufs[0] if pending is None or pending[0] is bufs[1] else bufs[1]
        record_block(solver, state, buf, n, every)
        buf.start_copy(n, flag)
        block = (buf, (k * every * model.dt, (k + n) * every * model.dt), done, k + n)
        k += n
        done += n
        if pending is not None:
            finish(pending)
        pending = block
        if k in snap_rows:
            # the block is checked and written before its end state is kept
            finish(pending)
            pending = None
            q, qd, w = particle_state_numpy(state, model.n_particles)
            # whole or not at all: a stop here waits for it (a group cut before its time was set stopped resume)
            with stops_deferred("writing a snapshot of the particles; stopping once it is written"):
                g = writer.f.create_group(f"snapshots/{sorted(snap_rows).index(k)}")
                g.attrs["time"] = snap_rows[k]
                g.attrs["units_time"] = "s"
                for name, arr, u in (("positions", q, "m"), ("velocities", qd, "m/s"),
                                     ("angular_velocities", w, "rad/s")):
                    ds = g.create_dataset(name, data=arr)
                    ds.attrs["units"] = u
        if k < n_samples and _time.perf_counter() - last_checkpoint >= interval:
            # the state after the last block, once every row before it is written (on CUDA: one wait)
            if pending is not None:
                finish(pending)
                pending = None
            _write_checkpoint(writer, model, solver, state, done, wall0 + _time.perf_counter() - t_start)
            last_checkpoint = _time.perf_counter()
    if pending is not None:
        finish(pending)


#: the state a checkpoint keeps (``/checkpoint/<name>``) and its units; the subcycled solver adds its own
#: (:meth:`~warpdamp.solver.SolverSubcycle.checkpoint_arrays`)
CHECKPOINT_STATE = {"particle_q": "m", "particle_qd": "m/s", "particle_w": "rad/s", "modal_q": "m",
                    "modal_qd": "m/s", "step": "-", "energy": "J (drive and cell impulses: N s)"}


def _write_checkpoint(writer, model, solver, state, rows: int, record_wall_s: float):
    """``/checkpoint``: the state after record row ``rows - 1`` (every row up to it written), from which
    :func:`resume` goes on. Written in place with Ctrl-C and SIGTERM held off (a stop waits the few ms and is
    raised after): its ``rows`` attribute is -1 while it is written and the row count last, so that a kill
    while it is written leaves one that :func:`resume` refuses."""
    from .recorder import stops_deferred

    with stops_deferred("writing a checkpoint of the record; stopping once it is written"):
        _put_checkpoint(writer, model, solver, state, rows, record_wall_s)


def _put_checkpoint(writer, model, solver, state, rows: int, record_wall_s: float):
    arrays = {name: getattr(state, name) for name in CHECKPOINT_STATE}
    units = dict(CHECKPOINT_STATE)
    extra = solver.checkpoint_arrays(state) if hasattr(solver, "checkpoint_arrays") else {}
    for name, (arr, u) in extra.items():
        arrays[name], units[name] = arr, u
    g = writer.f.require_group("checkpoint")
    g.attrs["rows"] = -1  # invalid while it is written
    step = 0
    for name, arr in arrays.items():
        data = arr.numpy()
        if name == "step":
            step = int(data[0])
        if name in g and g[name].shape == data.shape:
            g[name][...] = data
        else:
            if name in g:
                del g[name]
            g.create_dataset(name, data=data).attrs["units"] = units[name]
    g.attrs.update(step=step, time=step * model.dt, units_time="s", record_wall_s=record_wall_s,
                   solver=type(solver).__name__, extra=list(extra))
    g.attrs["rows"] = int(rows)
    writer.f.flush()


# largest relative closure of a record's energy ledger that still counts as closed (measured: see
# energy_closure)
ENERGY_CLOSURE_LIMIT = 0.01


def _ledger_extremes(energy: dict, kinds, moment_feedback: bool, first: dict | None = None):
    """Per case, the largest |imbalance| and the largest |work put in| over a slab of samples of the ledger
    (see :func:`energy_closure`), and whether every value is finite. ``first`` holds the stored energies of the
    record's first sample (``"beam"``, ``"rig"``: arrays (n_cases,)); None takes this slab's first column. Returns
    (imbalance (n_cases,), put in (n_cases,), finite (n_cases,), first)."""
    drive = np.asarray(energy["drive_work"], dtype=float)
    zero = np.zeros_like(drive)

    def e(name):  # a record without particles (the bare beam's exact response) has no particle columns
        return np.asarray(energy.get(name, zero), dtype=float)

    particle = e("particle_kinetic") + e("particle_potential") + e("contact_elastic")
    particle_diss = e("normal_damping") + e("friction")
    cells_in = -(e("cell_heave_work") + e("cell_moment_work"))
    stored = particle + e("beam_kinetic") + e("beam_strain")
    if first is None:
        first = {"beam": stored[:, 0].copy(), "rig": particle[:, 0].copy()}
    # without moment feedback the cells' moments put work into the particles (-cell_moment_work) that the beam
    # never supplies: the drive paid only for the rest
    unfed = 0.0 if moment_feedback else e("cell_moment_work")
    beam = drive - (stored - first["beam"][:, None]) - particle_diss - e("modal_damping") - unfed
    rig = cells_in - (particle - first["rig"][:, None]) - particle_diss
    is_rig = (np.asarray(kinds).reshape(-1) != 0)[:, None]
    bal = np.where(is_rig, rig, beam)
    put = np.where(is_rig, cells_in, drive)
    finite = np.all(np.isfinite(bal), axis=1) & np.all(np.isfinite(put), axis=1)
    with np.errstate(invalid="ignore"):
        return np.max(np.abs(bal), axis=1), np.max(np.abs(put), axis=1), finite, first


def energy_closure(energy: dict, case_kind, moment_feedback: bool) -> np.ndarray:
    """Per case, how far a record's energy ledger is from closing: the largest |imbalance| over the record
    divided by the largest |work put in|, NaN where no work was put in.

    ``energy[name]`` [J], shape (n_cases, n) as in ``/energy``. A beam case (``case_kind`` 0) balances the drive
    work against the change of the stored energy (beam, particles, contacts) and the dissipation (modal damping,
    normal damping, friction); without moment feedback the cells' moments put work into the particles that the
    beam never supplies (``-cell_moment_work``), counted beside the drive's. A rig case (prescribed cell motion,
    no beam) balances the work of the cells on the particles against the particles' energy change and
    dissipation.

    Measured (CPU, float64, the paper's 80 cells of 28 balls, driven; ``benchmarks/bench_paper.py``): the
    per-stage coupling 5.4e-7 over 5 ms; the subcycled one 5.5e-4, 2.3e-3 and 9.0e-3 over 20 ms at 10, 20 and 40
    steps per beam update (the coupling's own error; until 2026-12-20 its close integrated the drive work by the
    trapezoid, which read 2.5e-3 at 10 steps). So ``ENERGY_CLOSURE_LIMIT`` is 1e-2."""
    bal, put, _, _ = _ledger_extremes(energy, case_kind, moment_feedback)
    return _closure_ratio(bal, put)


def _closure_ratio(bal, put):
    out = np.full(len(put), np.nan)
    ok = np.isfinite(put) & (put > 0.0)
    out[ok] = bal[ok] / put[ok]
    return out


class LedgerFold:
    """A ledger read in slabs, in order (as ``/energy``: ``energy[name]`` (n_cases, n_slab)): per case the largest
    |imbalance| (``bal``) and |work put in| (``put``) so far, and whether every value was finite (``finite``);
    the stored energies' change counts from the first slab's first sample (see :func:`energy_closure`)."""

    def __init__(self, case_kind, moment_feedback: bool):
        self.case_kind, self.moment_feedback = case_kind, moment_feedback
        self.first = self.bal = self.put = self.finite = None

    def add(self, slab: dict):
        b, p, f, self.first = _ledger_extremes(slab, self.case_kind, self.moment_feedback, self.first)
        if self.bal is None:
            self.bal, self.put, self.finite = b, p, f
        else:
            self.bal, self.put, self.finite = np.fmax(self.bal, b), np.fmax(self.put, p), self.finite & f


#: samples of the ledger read at a time by the run's check (a 40 s record at 50 kHz has 2e6 per case)
_LEDGER_SLAB = 1 << 17


def _energy_check(writer, model, check: bool = True):
    """After the record: the closure of each case's energy ledger (:func:`energy_closure`, read from the file in
    slabs of ``_LEDGER_SLAB`` samples) into ``/energy`` (attribute ``closure``) and a list for the summary; with
    ``check``, a case over ``ENERGY_CLOSURE_LIMIT``, or with values that are not finite, gets a warning on stderr
    and in ``warning_energy_case_{k}`` on ``/`` (the record is kept: the file says why it is suspect). The bare
    beam's exact path is checked the same way: its ledger integrates the exact response by Gauss-Legendre
    quadrature on the drive's grid (``_record_bare_beam``; measured: 5.7e-5 with modes to 2.6 kHz on a 10 kHz
    grid, 2e-8 on the default 40 kHz)."""
    g = writer.f["energy"]
    if "drive_work" not in g or g["drive_work"].shape[-1] == 0:
        return []
    n = g["drive_work"].shape[-1]
    fold = LedgerFold(model.host["case_kind"], model.moment_feedback)
    for a in range(0, n, _LEDGER_SLAB):
        fold.add({name: g[name][:, a:a + _LEDGER_SLAB] for name in g})
    finite = fold.finite
    closure = _closure_ratio(fold.bal, fold.put)
    closure[~finite] = np.nan
    g.attrs["closure"] = closure
    g.attrs["closure_checked"] = bool(check)
    g.attrs["closure_definition"] = ("per case: max |drive work - stored energy change - dissipation| / "
                                     "max |drive work| (rig cases: the particles' ledger)")
    warnings = []
    for k, v in enumerate(closure if check else []):
        if not finite[k] or (np.isfinite(v) and v > ENERGY_CLOSURE_LIMIT):
            what = "has values that are not finite" if not finite[k] else (
                f"closes only to {v:.3g} of the work put in (limit {ENERGY_CLOSURE_LIMIT:g})")
            msg = (f"case {k}: the energy ledger {what}, so the record is suspect: a time step too large for the "
                   "contact stiffness, or a fault of the solver on this device; compare a short run with "
                   "run.coupling = \"stage\" or on the CPU")
            writer.f.attrs[f"warning_energy_case_{k}"] = msg
            warnings.append(msg)
    if warnings:
        print("\n".join(f"warpdamp: warning: {m}" for m in warnings), file=sys.stderr)
    return [None if not np.isfinite(v) else float(v) for v in closure]


def _check_block(writer, solver, window, flags):
    """After each record block, before it is written: a subcycled solver whose contact lists failed in it
    (:meth:`SolverSubcycle.check_flags` on ``flags``, the host copy of its flags taken with the block; None for
    a solver without them) stops the run. The record keeps the samples before the block, which are valid; the
    file says why it ends there (attribute ``warning_contact_lists``)."""
    if flags is None:
        return
    try:
        solver.check_flags(flags)
    except RuntimeError as exc:
        msg = (f"{exc}. It happened between t = {window[0]:.6g} s and {window[1]:.6g} s of the record; "
               f"the file keeps the valid record before t = {window[0]:.6g} s")
        writer.f.attrs["warning_contact_lists"] = msg
        raise WarpdampError(msg) from None


def block_ledger(model, q, qd, case):
    """A block of recorder rows (``RecordBuffer.numpy``: q, qd (n, n_cases, n_modes), case (n, n_cases,
    SAMPLE_COLUMNS)) as the record stores it: q, qd (n_cases, n_modes, n), case (n_cases, SAMPLE_COLUMNS, n), and
    the energy ledger [J] keyed as
    ``/energy`` (each (n_cases, n)), the beam's energies from the modal state."""
    from .kernels.record import SAMPLE_NAMES
    from .types import ENERGY_NAMES

    q, qd, case = np.moveaxis(q, 0, -1), np.moveaxis(qd, 0, -1), np.moveaxis(case, 0, -1)
    h = model.host
    mass, om = h["modal_mass"][:, :, None], h["modal_omega"][:, :, None]
    col = SAMPLE_NAMES.index
    energy = {name: case[:, col(name)] for name in ENERGY_NAMES if not name.endswith("impulse")}
    energy.update({name: case[:, col(name)] for name in ("particle_kinetic", "particle_potential", "contact_elastic")})
    energy.update(beam_kinetic=0.5 * np.sum(mass * qd**2, axis=1), beam_strain=0.5 * np.sum(mass * om**2 * q**2, axis=1))
    return q, qd, case, energy


def _flush(writer, model, block, done, every, psi_s):
    """Write a block of recorder rows (``RecordBuffer.numpy``), the first of them record sample ``done``."""
    from .kernels.record import SAMPLE_NAMES

    col = SAMPLE_NAMES.index
    rows = len(block[0])
    t = (done + np.arange(rows)) * every * model.dt
    q, qd, case, energy = block_ledger(model, *block)
    cols = {"modal_q": q, "modal_qd": qd, "sensor_displacement": np.einsum("sm,cmn->csn", psi_s, q),
            "sensor_velocity": np.einsum("sm,cmn->csn", psi_s, qd), "drive_impulse": case[:, col("drive_impulse")]}
    cells = {"force_z": case[:, col("force_z")], "moment_x": case[:, col("moment_x")],
             "impulse_z": case[:, col("cell_impulse")]}
    writer.append(t, cols, energy, cells)


def _record_bare_beam(writer, model, modal, c, psi_s):
    """Particle-free beam: exact linear modal response (no RK4, no kernels), recorded on the drive's own
    sample grid (``drive.generation_rate``), where the exact integrator runs as a recursion; the drive
    impulse is the exact integral of the interpolated force."""
    from .drive import interval_mean
    from .linear import GAUSS3, modal_response

    run_c = c["run"]
    fs = c["drive"]["generation_rate"]
    n = int(round(run_c["duration"] * fs)) + 1
    forces = np.stack([cs.drive for cs in model.host["cases"]])[:, :n]
    r = modal_response(modal, c["drive"]["position"], forces, fs, c["sensors"]["positions"])
    t = r.t
    mean_f = interval_mean(forces)  # (n_cases, n - 1)
    impulse = np.concatenate([np.zeros((forces.shape[0], 1)), np.cumsum(mean_f, axis=-1) / fs], axis=-1)
    mass, om, zeta = modal.mass[None, :, None], modal.omega[None, :, None], modal.zeta[None, :, None]
    psi_e = modal.shape([c["drive"]["position"]])[0][None, :, None]
    # the energy integrals by 3-point Gauss-Legendre quadrature on each interval of the drive grid, with the exact
    # response at the nodes: a relative error of ~(2 omega h)^6 / 2e6 for a mode of omega (the trapezoid rule on
    # the grid alone had ~(2 omega h)^2 / 12: a closure of 1.2e-2 with modes to 2.6 kHz on a 10 kHz grid)
    h = 1.0 / fs
    drive_power = damping_power = 0.0
    for x, weight in GAUSS3:
        node = modal_response(modal, c["drive"]["position"], forces, fs, c["sensors"]["positions"],
                              t_out=t[:-1] + x * h)
        drive_power = drive_power + weight * node.force * np.sum(psi_e * node.qd, axis=1)
        damping_power = damping_power + weight * np.sum(2 * zeta * om * mass * node.qd**2, axis=1)
    zero = np.zeros((model.n_cases, 1))
    energy = {"drive_work": np.concatenate([zero, np.cumsum(h * drive_power, axis=-1)], axis=-1),
              "modal_damping": np.concatenate([zero, np.cumsum(h * damping_power, axis=-1)], axis=-1),
              "beam_kinetic": 0.5 * np.sum(mass * r.qd**2, axis=1),
              "beam_strain": 0.5 * np.sum(mass * om**2 * r.q**2, axis=1)}
    cols = {"modal_q": r.q, "modal_qd": r.qd, "sensor_displacement": r.displacement, "sensor_velocity": r.velocity,
            "drive_impulse": impulse}
    fz = np.zeros((model.n_cases, len(t)))
    writer.append(t, cols, energy, {"force_z": fz, "moment_x": fz, "impulse_z": fz})
    writer.f["record"].attrs["method"] = "exact linear modal response (bare beam)"
    writer.f["record"].attrs["sample_rate"] = fs


def _write_acquisition(writer, c):
    """Interval-mean acceleration and force at the record rate, anti-aliased and resampled to the
    acquisition rate (``/acquisition``; :func:`warpdamp.post.acquisition.acquisition_from_record`)."""
    from .post.acquisition import acquisition_from_record

    writer.f.flush()
    try:
        a = acquisition_from_record(writer.f["record"], c["output"]["acquisition_rate"], c["output"]["discard_time"])
    except ValueError as exc:
        writer.f.attrs["acquisition_note"] = f"no acquisition: {exc}"
        return
    if a is None:
        return
    if len(a.t) == 0:  # kept (empty), so that frf names the cause; said now, while the run's output is read
        rt = writer.f["record/time"]
        note = (f"the record ({float(rt[-1]) if len(rt) else 0.0:.3g} s) is too short for an acquisition: no sample "
                "lies between output.discard_time and the anti-aliasing filter's trimmed ends")
        writer.f.attrs["acquisition_note"] = note
        print(f"warpdamp: warning: {note}", file=sys.stderr)
    writer.static("acquisition", "time", a.t, "s")
    writer.static("acquisition", "force", a.data[:, 0], "N")
    writer.static("acquisition", "acceleration", a.data[:, 1:], "m/s^2")
    writer.f["acquisition"].attrs["sample_rate"] = a.fs
    writer.f["acquisition"].attrs["anti_alias"] = "interval means at the record rate, then FIR resampling"
