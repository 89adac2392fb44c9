"""The ``[beam]`` section of a config file -> a :class:`~warpdamp.modal.ModalModel`.

The config loader calls :func:`validate_beam_section` and :func:`build_modal_model` with the ``[beam]``
table as a dict (its ``[beam.update]`` subtable as the nested dict ``"update"``). Defaults are the paper's
Table 1 beam; ``[beam.update]`` defaults to its Table 2 / Table 5 test data.
"""

from __future__ import annotations

import numbers

import numpy as np

from ..errors import ConfigError, with_path
from ..modal import EulerBernoulliCantilever, ModalModel, cantilever_roots

#: Defaults of the ``[beam]`` section: the paper's Table 1 beam [SI units].
BEAM_DEFAULTS = {
    "model": "sandwich",  # "sandwich" (Timoshenko FE), "euler_bernoulli" (analytic), "table" (file)
    "length": 0.85,  # [m], clamped root at y = 0, free tip at y = length
    "width": 0.08,  # [m]
    "face_thickness": 0.0005,  # [m], each of the two face sheets
    "core_thickness": 0.0254,  # [m]
    "face_density": 2800.0,  # [kg/m^3], AA 2024 T3
    "face_youngs_modulus": 72e9,  # [Pa]
    "core_density": 32.0,  # [kg/m^3]
    "core_shear_modulus": 0.89e8,  # [Pa], transverse shear modulus G_yz of the core (Table 1)
    "rotary_inertia": True,  # [-], include the section's rotary inertia (sandwich model)
    "n_elements": 160,  # [-], finite elements along the beam (sandwich model)
    "max_frequency": 6000.0,  # [Hz], keep every mode below this (the drive reaches 5 kHz)
    "n_modes": 0,  # [-], > 0: exactly this many modes instead of max_frequency
    "zeta": 0.01,  # [-], scalar or one per mode (modes past the list take its last value); for a
    # table, only modes the table gives no damping
    "point_masses": [],  # list of {y [m], mass [kg], rotary_inertia [kg m^2] (optional)}
    "table": "",  # path of a mode table (.csv, or .uff/.unv dataset 55 (+15)) for model = "table"
    "table_mass_per_length": 0.0,  # [kg/m], > 0: generalized masses computed from the tabulated shapes
}

#: Defaults of the optional ``[beam.update]`` subtable: the paper's bare-beam test (Tables 2 and 5).
UPDATE_DEFAULTS = {
    "method": "processed",  # "processed" (processing bias accounted for), "naive" (paper: substitution)
    "frequencies_hz": [45.6, 241.7, 575.0, 835.5],  # [Hz], test frequencies, modes 1..k (Table 2)
    "zeta": [0.014, 0.016, 0.011, 0.017],  # [-], test half-power damping, modes 1..k (Table 2)
    "peaks_g_per_n": [10.8, 26.9, 35.5],  # [g/N], test peak accelerance at response_y, modes 1..p (Table 5)
    "response_y": 0.85,  # [m], location 1Z (tip)
    "drive_y": 0.275,  # [m], shaker
    "sample_rate": 5000.0,  # [Hz], the test's acquisition
    "block_s": 4.0,  # [s], Welch block of the test (0.25 Hz lines)
    "window": "hann",  # Welch window of the test (scipy.signal.get_window name)
}


_MODELS = ("sandwich", "euler_bernoulli", "table")
_POSITIVE = ("length", "width", "face_thickness", "core_thickness", "face_density", "face_youngs_modulus",
             "core_shear_modulus", "max_frequency")
_NONNEGATIVE = ("core_density", "table_mass_per_length")


def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _number(key, v, minimum=None, strict=False):
    if not _is_number(v) or not np.isfinite(v):
        raise ConfigError(key, f"must be a number, got {v!r}")
    if minimum is not None and (v <= minimum if strict else v < minimum):
        raise ConfigError(key, f"must be {'>' if strict else '>='} {minimum}, got {v!r}")
    return float(v)


def _integer(key, v, minimum):
    if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < minimum:
        raise ConfigError(key, f"must be an integer >= {minimum}, got {v!r}")
    return int(v)


def _number_list(key, v, minimum=0.0, scalar_ok=False):
    if scalar_ok and _is_number(v):
        return _number(key, v, minimum)
    if not isinstance(v, (list, tuple)) or not v:
        raise ConfigError(key, f"must be a {'number or ' if scalar_ok else ''}non-empty list of numbers, got {v!r}")
    return [_number(f"{key}[{i}]", x, minimum, strict=minimum > 0) for i, x in enumerate(v)]


def _underdamped(key, zeta):
    """Damping ratios of resonant modes: below 1 (a mode at or past critical damping has no peak)."""
    for i, z in enumerate(np.atleast_1d(zeta)):
        if not z < 1.0:
            raise ConfigError(f"{key}[{i}]" if isinstance(zeta, (list, tuple)) else key,
                              f"must be below 1 (an underdamped mode), got {z}")


def _validate_update(section: dict) -> dict:
    if not isinstance(section, dict):
        raise ConfigError("beam.update", "must be a table")
    unknown = sorted(set(section) - set(UPDATE_DEFAULTS))
    if unknown:
        raise ConfigError(f"beam.update.{unknown[0]}", f"unknown key (known: {', '.join(sorted(UPDATE_DEFAULTS))})")
    out = dict(UPDATE_DEFAULTS)
    out.update(section)
    if out["method"] not in ("processed", "naive"):
        raise ConfigError("beam.update.method", f"must be 'processed' or 'naive', got {out['method']!r}")
    out["frequencies_hz"] = _number_list("beam.update.frequencies_hz", out["frequencies_hz"], 1e-300)
    out["zeta"] = _number_list("beam.update.zeta", out["zeta"], 1e-300)
    _underdamped("beam.update.zeta", out["zeta"])
    if len(out["zeta"]) != len(out["frequencies_hz"]):
        raise ConfigError("beam.update.zeta", "needs one damping ratio per entry of frequencies_hz")
    peaks = out["peaks_g_per_n"]
    out["peaks_g_per_n"] = [] if peaks == [] else _number_list("beam.update.peaks_g_per_n", peaks, 1e-300)
    if len(out["peaks_g_per_n"]) > len(out["frequencies_hz"]):
        raise ConfigError("beam.update.peaks_g_per_n", "more peaks than entries of frequencies_hz")
    for key in ("response_y", "drive_y"):
        out[key] = _number(f"beam.update.{key}", out[key], 0.0)
    for key in ("sample_rate", "block_s"):
        out[key] = _number(f"beam.update.{key}", out[key], 0.0, strict=True)
    if not isinstance(out["window"], str):
        raise ConfigError("beam.update.window", f"must be a window name, got {out['window']!r}")
    return out


def validate_beam_section(section: dict) -> dict:
    """Check the keys and values of ``[beam]``; return it merged over :data:`BEAM_DEFAULTS`.

    A ``"update"`` entry (the ``[beam.update]`` subtable) is merged over :data:`UPDATE_DEFAULTS`; without
    it the returned dict has ``"update": None`` (no updating). Raises :class:`~warpdamp.errors.ConfigError`
    naming the key for unknown keys and bad values.
    """
    if not isinstance(section, dict):
        raise ConfigError("beam", "must be a table")
    known = set(BEAM_DEFAULTS) | {"update"}
    unknown = sorted(set(section) - known)
    if unknown:
        raise ConfigError(f"beam.{unknown[0]}", f"unknown key (known: {', '.join(sorted(known))})")
    out = dict(BEAM_DEFAULTS)
    out.update(section)
    if out["model"] not in _MODELS:
        raise ConfigError("beam.model", f"unknown beam model {out['model']!r} (known: {', '.join(_MODELS)})")
    for key in _POSITIVE:
        out[key] = _number(f"beam.{key}", out[key], 0.0, strict=True)
    for key in _NONNEGATIVE:
        out[key] = _number(f"beam.{key}", out[key], 0.0)
    if not isinstance(out["rotary_inertia"], bool):
        raise ConfigError("beam.rotary_inertia", f"must be true or false, got {out['rotary_inertia']!r}")
    out["n_elements"] = _integer("beam.n_elements", out["n_elements"], 1)
    out["n_modes"] = _integer("beam.n_modes", out["n_modes"], 0)
    out["zeta"] = _number_list("beam.zeta", out["zeta"], 0.0, scalar_ok=True)
    _underdamped("beam.zeta", out["zeta"])
    if not isinstance(out["table"], str):
        raise ConfigError("beam.table", f"must be a file path, got {out['table']!r}")
    if out["model"] == "table" and not out["table"]:
        raise ConfigError("beam.table", "model = 'table' needs the path of a mode table")
    pms = out["point_masses"]
    if not isinstance(pms, (list, tuple)):
        raise ConfigError("beam.point_masses", "must be a list of tables {y, mass, rotary_inertia}")
    checked = []
    for i, pm in enumerate(pms):
        key = f"beam.point_masses[{i}]"
        if not isinstance(pm, dict) or not {"y", "mass"} <= set(pm) or set(pm) - {"y", "mass", "rotary_inertia"}:
            raise ConfigError(key, f"must be a table with y [m], mass [kg] and optional rotary_inertia, got {pm!r}")
        y = _number(f"{key}.y", pm["y"], 0.0, strict=True)
        if y > out["length"]:
            raise ConfigError(f"{key}.y", f"must lie on the beam (0, {out['length']}] m, got {y}")
        checked.append({"y": y, "mass": _number(f"{key}.mass", pm["mass"], 0.0),
                        "rotary_inertia": _number(f"{key}.rotary_inertia", pm.get("rotary_inertia", 0.0), 0.0)})
    out["point_masses"] = checked
    if checked and out["model"] != "sandwich":
        raise ConfigError("beam.point_masses", f"point masses need model = 'sandwich', not {out['model']!r}")
    out["update"] = None if section.get("update") is None else _validate_update(section["update"])
    if out["update"] is not None:
        for key in ("response_y", "drive_y"):
            if out["update"][key] > out["length"]:
                raise ConfigError(f"beam.update.{key}", f"must lie on the beam [0, {out['length']}] m")
    return out


def sandwich_section_properties(b: dict) -> tuple[float, float]:
    """Bending stiffness EI [N m^2] (faces only, membrane faces about the mid-plane) and mass per
    length rhoA [kg/m] of a symmetric sandwich section."""
    tf, tc, w = float(b["face_thickness"]), float(b["core_thickness"]), float(b["width"])
    d = tc + tf  # distance between face centroids [m]
    EI = float(b["face_youngs_modulus"]) * (w * tf**3 / 6.0 + w * tf * d**2 / 2.0)
    rhoA = w * (2.0 * tf * float(b["face_density"]) + tc * float(b["core_density"]))
    return EI, rhoA


def _zeta_per_mode(zeta, n):
    z = np.atleast_1d(np.asarray(zeta, dtype=np.float64))
    return np.concatenate([z[:n], np.full(max(0, n - len(z)), z[-1])])


def _base_model(b: dict) -> ModalModel:
    if b["model"] == "sandwich":
        from .sandwich import SandwichBeamModes, SandwichSection

        section = SandwichSection.from_layers(b["width"], b["face_thickness"], b["core_thickness"],
                                              b["face_density"], b["face_youngs_modulus"], b["core_density"],
                                              b["core_shear_modulus"], b["rotary_inertia"])
        n = b["n_modes"] or None
        if n is not None and n > 2 * b["n_elements"]:
            raise ConfigError("beam.n_modes", f"{n} modes need more than the {b['n_elements']} elements' "
                              f"{2 * b['n_elements']} bending DOFs: raise beam.n_elements (for accurate modes, "
                              "several elements per half-wave of the highest)")
        m = SandwichBeamModes(section, b["length"], b["n_elements"], b["max_frequency"], n_modes=n,
                              point_masses=b["point_masses"])
    elif b["model"] == "euler_bernoulli":
        EI, rhoA = sandwich_section_properties(b)
        n = b["n_modes"]
        if not n:  # every mode below max_frequency: omega_n = (beta_n L)^2 sqrt(EI / rhoA) / L^2
            c = np.sqrt(EI / rhoA) / b["length"] ** 2 / (2.0 * np.pi)  # [Hz]
            n = max(1, int(np.sum(cantilever_roots(int(np.sqrt(b["max_frequency"] / c) / np.pi) + 2) ** 2 * c
                                  < b["max_frequency"])))
        m = EulerBernoulliCantilever(EI, rhoA, b["length"], n_modes=n)
    else:
        from .tables import read_mode_table

        try:
            m = read_mode_table(b["table"], mass_per_length=b["table_mass_per_length"] or None)
        except (OSError, ValueError) as exc:
            raise ConfigError("beam.table", with_path(b["table"], exc)) from exc
        if b["n_modes"]:
            if b["n_modes"] > m.n_modes:
                raise ConfigError("beam.n_modes", f"the table has only {m.n_modes} modes")
            m = m.truncated(b["n_modes"])
        else:
            keep = max(1, int(np.sum(m.frequency_hz < b["max_frequency"])))
            m = m.truncated(keep) if keep < m.n_modes else m
        # a table's own damping is kept; beam.zeta fills the modes that have none
        z = np.where(m.zeta > 0, m.zeta, _zeta_per_mode(b["zeta"], m.n_modes))
        return m.with_modal_parameters(zeta=z)
    return m.with_modal_parameters(zeta=_zeta_per_mode(b["zeta"], m.n_modes))


# [-] fewest sandwich-beam elements per half-wave of the highest retained mode (a cantilever's mode k has about
# k - 1/2 half-waves) below which a run is warned of. Against the exact Timoshenko cantilever of Table 1's
# section (tests/test_beam_sandwich.py) every mode is then within 1 % in frequency (measured, 4-160 elements,
# up to 13 modes: 0.8 % at 5.8 per half-wave, 0.3 % or less from 9); the default mesh gives 12.8 for 13 modes.
ELEMENTS_PER_HALF_WAVE = 6.0


def mesh_warning(section: dict, n_modes: int) -> str | None:
    """A message when ``beam.n_elements`` resolves the highest of ``n_modes`` sandwich-beam modes by fewer than
    :data:`ELEMENTS_PER_HALF_WAVE` elements per half-wave (its frequency and shape may then be off by more than
    1 %), else None (also for beams that are not the built-in sandwich model)."""
    b = validate_beam_section(section)
    if b["model"] != "sandwich" or n_modes < 1:
        return None
    per_half_wave = b["n_elements"] / (n_modes - 0.5)
    if per_half_wave >= ELEMENTS_PER_HALF_WAVE:
        return None
    need = int(np.ceil(ELEMENTS_PER_HALF_WAVE * (n_modes - 0.5)))
    return (f"beam.n_elements = {b['n_elements']} gives the highest of the {n_modes} modes {per_half_wave:.2g} elements "
            f"per half-wave, fewer than {ELEMENTS_PER_HALF_WAVE:g}: its frequency and shape may be off by more than "
            f"1 %; use beam.n_elements >= {need}, or fewer modes (beam.n_modes, beam.max_frequency)")


def build_modal_model(section: dict) -> ModalModel:
    """Modal model of the beam described by a ``[beam]`` section (validated here).

    With a ``[beam.update]`` subtable the model is then updated to the test data
    (:mod:`warpdamp.beam.update`): ``method = "processed"`` (default) or ``"naive"``.
    """
    b = validate_beam_section(section)
    model = _base_model(b)
    u = b["update"]
    if u is None:
        return model
    from .update import naive_update, processed_update

    args = (model, u["frequencies_hz"], u["zeta"], u["peaks_g_per_n"], u["response_y"], u["drive_y"])
    try:
        if u["method"] == "naive":
            return naive_update(*args)
        return processed_update(*args, fs=u["sample_rate"], block_s=u["block_s"], window=u["window"])[0]
    except ValueError as exc:
        raise ConfigError("beam.update", str(exc)) from exc
