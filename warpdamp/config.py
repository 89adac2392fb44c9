"""Config files (TOML, SI units): defaults, validation, and the one place keys are documented.

Every key below is listed in README.md with its unit. ``load_config(path)`` returns a :class:`Config`
whose ``data`` is the full config with defaults filled in; unknown keys and bad values raise
:class:`~warpdamp.errors.ConfigError` naming the key.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path

from .errors import ConfigError

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

_POS = "positive"
_NONNEG = "non-negative"
_FRACTION = "fraction"  # (0, 1]
_UNIT = "unit"  # [0, 1]

#: section -> key -> (default, check). ``[beam]`` is checked by :mod:`warpdamp.beam`.
SCHEMA = {
    "cells": {
        "shape": ("hexagon", ("hexagon", "rectangle")),
        "circumradius": (0.003, _POS),  # [m] hexagon circumscribed radius R
        "size_x": (0.005, _POS),  # [m] rectangle pocket across the beam
        "size_y": (0.005, _POS),  # [m] rectangle pocket along the beam
        "height": (0.0254, _POS),  # [m] cell height h (core thickness)
        "layout": ("patch", ("patch", "list")),
        "columns": (16, _POS),  # [-] patch: cells across the width
        "rows": (5, _POS),  # [-] patch: cells along the beam
        "tip_y": (None, _POS),  # [m] patch: outer edge (default: beam length)
        "positions": ([], None),  # [m] layout "list": [[x, y], ...] or [y, ...]
    },
    "particles": {
        "per_cell": (6, _NONNEG),  # [-] balls in every cell
        "radius": (0.00125, _POS),  # [m]
        "density": (1180.0, _POS),  # [kg/m^3]
        "youngs_modulus": (2.0e9, _POS),  # [Pa]
        "poisson": (0.35, (0.0, 0.5)),  # [-]
    },
    "walls": {
        "youngs_modulus": (72e9, _POS),  # [Pa]
        "poisson": (0.33, (0.0, 0.5)),  # [-]
    },
    "contact": {
        "restitution_pp": (0.9, _FRACTION),  # [-] particle-particle
        "restitution_pw": (0.9, _FRACTION),  # [-] particle-wall
        "restitution_model": ("eq17", ("eq17", "exact")),  # alpha from Eq. 17, or solved for the restitution
        "friction_pp": (0.52, _NONNEG),  # [-]
        "friction_pw": (0.45, _NONNEG),  # [-]
        "friction_rate": (5.0e4, _POS),  # [1/s] regularisation of Coulomb friction at vanishing slip
        "moment_feedback": (False, bool),  # feed cell moments back through psi'
    },
    "drive": {
        "type": ("random", ("random", "sine", "sweep", "constant", "none")),
        "position": (0.275, _NONNEG),  # [m] shaker position y_e
        "rms": (10.0, _NONNEG),  # [N] random: RMS force
        "psd": (None, _NONNEG),  # [N^2/Hz] random: PSD level (overrides rms)
        "band": ([5.0, 5000.0], None),  # [Hz] random: band
        "amplitude": (1.0, None),  # [N] sine/sweep/constant
        "frequency": (45.6, _POS),  # [Hz] sine
        "f_start": (5.0, _POS),  # [Hz] sweep
        "f_stop": (1000.0, _POS),  # [Hz] sweep
        "seed": (None, None),  # random seed (default: run.seed)
        "generation_rate": (40000.0, _POS),  # [Hz] sample rate of the generated signal
    },
    "sensors": {
        "positions": ([0.85, 0.75, 0.65, 0.55, 0.45], None),  # [m] accelerometers 1Z..5Z
        "names": (None, None),  # default: "1Z", "2Z", ... one per position
    },
    "rig": {
        "enabled": (False, bool),  # cells follow a prescribed motion instead of the beam
        "amplitude": (0.0, _NONNEG),  # [m] heave amplitude A
        "frequency": (50.0, _POS),  # [Hz]
        "acceleration": (None, _NONNEG),  # [-] Gamma = A omega^2 / g (sets the amplitude)
        "theta_amplitude": (0.0, _NONNEG),  # [rad]
        "cells": (1, _POS),  # [-] number of rig cells
        "history": ("", None),  # CSV "t, z[, theta]" [s, m, rad], uniform t from 0: motion added to the above
    },
    "run": {
        "duration": (0.02, _POS),  # [s] measured record
        "dt": (1.0e-6, _POS),  # [s] RK4 step
        "settle_time": (0.3, _NONNEG),  # [s] particle settling before the record (cells at rest)
        "seed": (1, None),  # seed of the particle filling (and the drive)
        "device": ("cpu", None),  # Warp device: "cpu", "cuda:0"
        "record_rate": (50000.0, _POS),  # [Hz] recorder sample rate (a divisor of 1/dt)
        "gravity": (9.80665, _NONNEG),  # [m/s^2] along -z
        "bare_beam_exact": (True, bool),  # bare beam: exact linear modal integration (no RK4)
        "cuda_graph": (True, bool),  # on CUDA, replay the steps between recorder samples as a graph
        "coupling": ("stage", ("stage", "subcycle")),  # beam-particle coupling: every RK stage (reference)
        "subcycle_steps": (10, _POS),  # [-] coupling "subcycle": particle steps per beam update
        "lanes": (0, _NONNEG),  # [-] coupling "subcycle" on CUDA: threads per particle, a power of 2 up to 32 (0: automatic)
        "contact_precision": ("float64", ("float64", "float32")),  # coupling "subcycle": contact-law arithmetic
        "contact_layout": ("auto", ("auto", "items", "owner")),  # coupling "subcycle": the particle kernel's contact work
        # coupling "subcycle": contact-list skin [m] and steps between list rebuilds (0: automatic, a tenth of the
        # smallest radius and min(subcycle_steps, 5); the item layout a fifth and 10). A particle faster than
        # skin / (4 list_steps dt) stops the run (5 m/s for 1 mm balls): raise the skin or rebuild more often
        "contact_skin": (0.0, _NONNEG),
        "list_steps": (0, _NONNEG),
        # on the CPU: threads the subcycled particle kernel splits the cells over (the settle, and the record of
        # coupling "subcycle"; the per-stage record runs on one), the same run bitwise
        "cpu_threads": (1, _POS),
        "cases": ([], None),  # [-] indices of the [sweep]'s cases to run (empty: all), e.g. one per CPU process
    },
    "output": {
        "acquisition_rate": (5000.0, _POS),  # [Hz] acquisition sample rate
        "discard_time": (0.0, _NONNEG),  # [s] start of the record dropped by the acquisition
        "snapshots": ([], None),  # [s] times of particle snapshots
        # [s] wall time between the record's checkpoints, from which `warpdamp resume` goes on after a stop (0:
        # after every block of recorder samples); one is also written at the record's start
        "checkpoint_interval": (30.0, _NONNEG),
    },
}


@dataclass
class Config:
    """A validated config: ``data[section][key]`` with defaults filled in."""

    data: dict
    source: str = "<dict>"

    def __getitem__(self, key):
        return self.data[key]

    def to_toml(self) -> str:
        """The full config (defaults included) as TOML text, for provenance."""
        return dump_toml(self.data)


def _check(section: str, key: str, value, check):
    name = f"{section}.{key}"
    if check is None or value is None:
        return value
    if check is bool:
        if not isinstance(value, bool):
            raise ConfigError(name, f"must be true or false, got {value!r}")
        return value
    if isinstance(check, tuple) and isinstance(check[0], str):
        if value not in check:
            raise ConfigError(name, f"must be one of {', '.join(check)}, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(name, f"must be a number, got {value!r}")
    if check == _POS and not value > 0:
        raise ConfigError(name, f"must be > 0, got {value!r}")
    if check == _NONNEG and value < 0:
        raise ConfigError(name, f"must be >= 0, got {value!r}")
    if check == _FRACTION and not 0 < value <= 1:
        raise ConfigError(name, f"must be in (0, 1], got {value!r}")
    if isinstance(check, tuple) and not check[0] <= value < check[1]:
        raise ConfigError(name, f"must be in [{check[0]}, {check[1]}), got {value!r}")
    return value


def validate(raw: dict) -> dict:
    """Defaults filled in and every value checked; raises :class:`ConfigError`."""
    from .beam import validate_beam_section

    if not isinstance(raw, dict):
        raise ConfigError("<root>", "the config must be a table")
    unknown = sorted(set(raw) - set(SCHEMA) - {"beam", "sweep"})
    if unknown:
        raise ConfigError(unknown[0], f"unknown section (known: beam, {', '.join(SCHEMA)}, sweep)")
    out = {"beam": validate_beam_section(dict(raw.get("beam", {})))}
    for section, keys in SCHEMA.items():
        given = raw.get(section, {})
        if not isinstance(given, dict):
            raise ConfigError(section, "must be a table")
        bad = sorted(set(given) - set(keys))
        if bad:
            raise ConfigError(f"{section}.{bad[0]}", f"unknown key (known: {', '.join(keys)})")
        out[section] = {k: _check(section, k, copy.deepcopy(given.get(k, d)), c) for k, (d, c) in keys.items()}
    out["sweep"] = _validate_sweep(raw.get("sweep", {}), out)
    _cross_checks(out)
    _case_checks(out)
    return out


# keys one batch shares (its time step, record and acquisition, sensors, cell geometry, the model-wide
# contact options): a sweep of one of them would run every case with the base value, so it is refused
BATCH_WIDE = ({f"run.{k}" for k in SCHEMA["run"]} - {"run.seed"}) | {f"sensors.{k}" for k in SCHEMA["sensors"]} \
    | {f"output.{k}" for k in SCHEMA["output"]} \
    | {"cells.shape", "cells.circumradius", "cells.size_x", "cells.size_y", "cells.height",
       "contact.friction_rate", "contact.moment_feedback", "drive.generation_rate"}


def _validate_sweep(sweep: dict, base: dict) -> dict:
    """``[sweep]``: ``"section.key" = [v1, v2, ...]`` runs one case per value (all lists equally long)."""
    if not isinstance(sweep, dict):
        raise ConfigError("sweep", "must be a table of \"section.key\" = [values]")
    n = None
    for name, values in sweep.items():
        section, _, key = name.partition(".")
        if section not in SCHEMA:
            raise ConfigError(f"sweep.{name}", "must name a key as \"section.key\" of "
                              f"{', '.join(SCHEMA)} (beam keys cannot be swept)")
        if key not in SCHEMA[section]:
            raise ConfigError(f"sweep.{name}", f"[{section}] has no key {key!r} (known: {', '.join(SCHEMA[section])})")
        if name == "run.cases":
            raise ConfigError("sweep.run.cases", "selects the sweep's cases and cannot be swept itself")
        if name in BATCH_WIDE:
            raise ConfigError(f"sweep.{name}", "is one value for every case of a run (the batch shares its time "
                              "step, record, sensors, cell geometry and model-wide contact options); run each "
                              "value as a run of its own")
        if not isinstance(values, list) or not values:
            raise ConfigError(f"sweep.{name}", "must be a non-empty list")
        if n is not None and len(values) != n:
            raise ConfigError(f"sweep.{name}", f"has {len(values)} values, other sweep keys have {n}")
        n = len(values)
        for v in values:
            _check(section, key, v, SCHEMA[section][key][1])
    return dict(sweep)


def sweep_case(data: dict, k: int) -> dict:
    """The config dict of case ``k`` of ``data``'s ``[sweep]``: each swept key set to its ``k``-th value."""
    case = copy.deepcopy(data)
    for name, values in data["sweep"].items():
        section, _, key = name.partition(".")
        case[section][key] = values[k]
    return case


def _case_checks(c: dict):
    """:func:`_cross_checks` of every case of the sweep (a value that passes its own key's check may still
    not make a case: a fractional ball count, a drive position off the beam), named by the case."""
    sweep = c["sweep"]
    if not sweep:
        return
    for k in range(len(next(iter(sweep.values())))):
        case = sweep_case(c, k)
        try:
            _cross_checks(case)
        except ConfigError as exc:
            raise ConfigError(exc.key, f"case {k} of the sweep: {exc.reason}") from None


def _cross_checks(c: dict):
    p = c["particles"]
    if int(p["per_cell"]) != p["per_cell"]:
        raise ConfigError("particles.per_cell", f"must be a whole number, got {p['per_cell']!r}")
    L = float(c["beam"]["length"])
    for k, y in enumerate(c["sensors"]["positions"]):
        if not 0.0 <= float(y) <= L:
            raise ConfigError("sensors.positions", f"position {k + 1} = {y} m lies outside the beam [0, {L}] m")
    if c["sensors"]["names"] is None:
        c["sensors"]["names"] = [f"{k + 1}Z" for k in range(len(c["sensors"]["positions"]))]
    if len(c["sensors"]["names"]) != len(c["sensors"]["positions"]):
        raise ConfigError("sensors.names", "needs one name per sensor position")
    if not c["drive"]["position"] <= L:
        raise ConfigError("drive.position", f"{c['drive']['position']} m lies outside the beam [0, {L}] m")
    band = c["drive"]["band"]
    if not (isinstance(band, list) and len(band) == 2 and 0 <= band[0] < band[1] <= c["drive"]["generation_rate"] / 2):
        raise ConfigError("drive.band", f"must be [f_low, f_high] with 0 <= f_low < f_high <= generation_rate/2, got {band!r}")
    run = c["run"]
    if int(run["list_steps"]) != run["list_steps"]:
        raise ConfigError("run.list_steps", f"must be a whole number of steps, got {run['list_steps']!r}")
    if int(run["cpu_threads"]) != run["cpu_threads"]:
        raise ConfigError("run.cpu_threads", f"must be a whole number of threads, got {run['cpu_threads']!r}")
    ratio = 1.0 / (run["record_rate"] * run["dt"])
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        raise ConfigError("run.record_rate", f"1/(record_rate dt) must be a whole number of steps, got {ratio:g}")
    if run["coupling"] == "subcycle":
        if int(run["subcycle_steps"]) != run["subcycle_steps"] or round(ratio) % int(run["subcycle_steps"]):
            raise ConfigError("run.subcycle_steps", f"must be a whole divisor of the {round(ratio)} steps "
                              "between recorder samples")
        if c["rig"]["enabled"]:
            raise ConfigError("run.coupling", "\"subcycle\" needs the beam (rig runs use \"stage\")")
        lanes = int(run["lanes"])
        if lanes != run["lanes"] or lanes > 32 or lanes & (lanes - 1):
            raise ConfigError("run.lanes", f"must be 0 (automatic) or a power of two up to 32, got {run['lanes']}")
    elif run["contact_precision"] != "float64":
        raise ConfigError("run.contact_precision", "\"float32\" is an option of the subcycled coupling "
                          "(run.coupling = \"subcycle\"); the per-stage reference is float64")
    if 2.0 * c["output"]["acquisition_rate"] > run["record_rate"]:
        raise ConfigError("run.record_rate", "must be at least twice output.acquisition_rate, so that the "
                          "acquisition's anti-aliasing filter has room")
    f_top = {"random": band[1], "sweep": c["drive"]["f_stop"], "sine": c["drive"]["frequency"]}.get(c["drive"]["type"], 0.0)
    if run["record_rate"] < 2.0 * f_top:
        raise ConfigError("run.record_rate", f"{run['record_rate']:g} Hz cannot record a drive that reaches "
                          f"{f_top:g} Hz without aliasing (needs at least twice that)")
    if c["cells"]["layout"] == "list" and not c["cells"]["positions"]:
        raise ConfigError("cells.positions", "layout \"list\" needs a list of cell positions")
    n_cases = len(next(iter(c["sweep"].values()))) if c["sweep"] else 1
    cases = run["cases"]
    if not isinstance(cases, list) or any(isinstance(k, bool) or not isinstance(k, int) for k in cases):
        raise ConfigError("run.cases", f"must be a list of case indices (whole numbers), got {cases!r}")
    if any(not 0 <= k < n_cases for k in cases) or len(set(cases)) != len(cases):
        raise ConfigError("run.cases", f"must list distinct case indices in [0, {n_cases - 1}] (the config has "
                          f"{n_cases} case{'s' * (n_cases > 1)}), got {cases!r}")
    for t in c["output"]["snapshots"]:
        if not 0.0 <= float(t) <= run["duration"]:
            raise ConfigError("output.snapshots", f"snapshot time {t} s lies outside the record [0, {run['duration']}] s")


def load_config(source=None, overrides: dict | None = None) -> Config:
    """Read and validate a config: a path to a TOML file, a dict, or ``None`` for the defaults.
    ``overrides`` (``{"section": {"key": value}}``) are merged over it before validation."""
    if source is None:
        raw, name = {}, "<defaults>"
    elif isinstance(source, dict):
        raw, name = copy.deepcopy(source), "<dict>"
    elif not isinstance(source, (str, Path)):
        raise ConfigError("<config>", f"must be a Config, a TOML file's path, a dict or None, got "
                          f"{type(source).__name__} {source!r:.40}")
    else:
        path = Path(source)
        if not path.is_file():
            raise ConfigError("<file>", f"no such config file: {path}")
        try:
            raw = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError("<file>", f"{path} is not valid TOML: {exc}") from None
        except UnicodeDecodeError:
            what = ("an HDF5 file (a result? the config it was run with is its config_toml attribute)"
                    if path.read_bytes()[:8] == b"\x89HDF\r\n\x1a\n" else "not a text file")
            raise ConfigError("<file>", f"{path} is {what}; a config is a TOML file") from None
        name = str(path)
    for section, values in (overrides or {}).items():
        raw.setdefault(section, {}).update(values)
    return Config(validate(raw), name)


def stored_config(attrs, overrides: dict | None = None) -> Config:
    """The config a result was run with, from its root attributes (``config_toml``, written by
    :class:`warpdamp.recorder.ResultWriter`), with ``overrides`` as in :func:`load_config`. KeyError when the
    file has none."""
    toml = attrs["config_toml"]
    return load_config(tomllib.loads(toml if isinstance(toml, str) else toml.decode()), overrides=overrides)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dump_toml(data: dict, prefix: str = "") -> str:
    """Minimal TOML writer for configs (tables, numbers, strings, booleans, lists; ``None`` omitted)."""
    lines, tables = [], []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif v is not None:
            key = k if k.replace("_", "").isalnum() else _toml_value(k)
            lines.append(f"{key} = {_toml_value(v)}")
    for k, v in tables:
        name = f"{prefix}{k}"
        lines.append(f"\n[{name}]")
        lines.append(dump_toml(v, prefix=f"{name}.").strip("\n"))
    return "\n".join(line for line in lines if line != "") + "\n"
