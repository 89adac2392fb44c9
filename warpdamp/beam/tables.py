"""Mode tables from an FE code or a modal test: CSV and UFF (datasets 55 and 15, through ``pyuff``).

CSV layout (comma separated; ``#`` lines are metadata or comments)::

    # warpdamp mode table
    # zeta,0.014,0.016            optional: damping ratios [-], one per mode
    # mass,1.0,1.0                optional: generalized masses [kg], one per mode
    y,45.6,241.7,slope 45.6,slope 241.7
    0.0,0.0,0.0,0.0,0.0
    ...

The header holds the natural frequencies [Hz] above the mode-shape columns ``psi_i(y)``; optional
``slope ...`` columns give ``d psi_i / dy`` [1/m] (then the interpolation is cubic Hermite). Stations
``y`` [m] run from the clamped root.

UFF: each mode is one dataset 55 (normal modes, ``analysis_type = 2``, frequency, ``modal_m``,
``modal_damp_vis``; complex modes, ``analysis_type = 3``, are turned real by their dominant phase).
The bending deflection is the ``z`` component (``r3``) and, with six values per node, the slope is the
rotation about ``x`` (``r4``). Node positions along the beam come from a dataset 15 in the same file
(its ``y`` coordinate) or from a ``node_y`` mapping.

Generalized masses: taken from the file when given; else, with ``mass_per_length`` [kg/m], computed as
``int rho A psi^2 dy``; else the shapes are taken as mass normalised (``m = 1``). When both are given,
:func:`check_mass_normalisation` checks them against each other.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from ..modal import ModalModel, TabulatedModalModel


def generalized_masses(model: ModalModel, mass_per_length, point_masses=(), n_points: int = 2001):
    """``m_i = int_0^L rho A psi_i^2 dy + sum_p M_p psi_i(y_p)^2`` [kg], shape (n_modes,).

    Args:
        model: modal model (its ``shape``)
        mass_per_length: ``rho A`` [kg/m], scalar or callable of y
        point_masses: items with ``y`` [m] and ``mass`` [kg] (dicts or objects)
        n_points: Simpson stations along the beam [-] (odd)
    """
    from scipy.integrate import simpson

    y = np.linspace(0.0, model.length, n_points | 1)
    rho = mass_per_length(y) if callable(mass_per_length) else np.full_like(y, float(mass_per_length))
    m = simpson(rho[:, None] * model.shape(y) ** 2, x=y, axis=0)
    for pm in point_masses:
        py, pmass = (pm["y"], pm["mass"]) if isinstance(pm, dict) else (pm.y, pm.mass)
        m = m + pmass * model.shape([py])[0] ** 2
    return m


def check_mass_normalisation(model: ModalModel, mass_per_length, point_masses=(), rtol: float = 0.02):
    """Relative deviation of the stated generalized masses from ``int rho A psi^2`` [-], shape (n_modes,);
    raises ``ValueError`` when any exceeds ``rtol``."""
    dev = model.mass / generalized_masses(model, mass_per_length, point_masses) - 1.0
    if np.any(np.abs(dev) > rtol):
        bad = int(np.argmax(np.abs(dev)))
        raise ValueError(f"mode {bad + 1}: stated generalized mass differs by {dev[bad]:+.1%} from "
                         f"int rho A psi^2 dy (tolerance {rtol:.0%})")
    return dev


def _finish(y, psi, freq_hz, zeta, mass, slope, mass_per_length, length, names=None):
    order = np.argsort(y)
    y, psi = y[order], psi[order]
    slope = None if slope is None else slope[order]
    omega = 2.0 * np.pi * np.asarray(freq_hz, dtype=np.float64)
    zeta = np.zeros_like(omega) if zeta is None else np.asarray(zeta, dtype=np.float64)
    given = mass is not None
    m0 = np.ones_like(omega) if mass is None else np.asarray(mass, dtype=np.float64)
    model = TabulatedModalModel(y, psi, omega, zeta, m0, length=length, slope_nodes=slope, names=names)
    if mass_per_length is not None:
        if given:
            check_mass_normalisation(model, mass_per_length)
        else:
            model = model.with_modal_parameters(mass=generalized_masses(model, mass_per_length))
    return model


# --- CSV -----------------------------------------------------------------------------------------------


def read_mode_table_csv(path, mass_per_length=None, length=None) -> TabulatedModalModel:
    """Read a CSV mode table (module docstring); ``length`` [m] defaults to the last station."""
    meta, rows = {}, []
    with open(path, newline="") as fh:
        for row in csv.reader(fh):
            if not row or not "".join(row).strip():
                continue
            if row[0].lstrip().startswith("#"):
                key = row[0].lstrip()[1:].strip().lower()
                if key in ("zeta", "mass") and len(row) > 1:
                    try:
                        meta[key] = [float(v) for v in row[1:] if v.strip()]
                    except ValueError:
                        raise ValueError(f"{path}: '# {key}' must list numbers, one per mode, got "
                                         f"{','.join(row[1:])[:60]}") from None
                continue
            rows.append([c.strip() for c in row])
    if len(rows) < 3:
        raise ValueError(f"{path}: a header and at least two stations are needed")
    header = rows[0]
    for i, r in enumerate(rows[1:], start=1):
        if len(r) != len(header):
            raise ValueError(f"{path}: station row {i} has {len(r)} values, the header {len(header)} columns")
        try:
            vals = [float(c) for c in r]
        except ValueError:
            raise ValueError(f"{path}: station row {i} is not numeric: {','.join(r)[:60]}") from None
        if not np.all(np.isfinite(vals)):
            raise ValueError(f"{path}: station row {i} holds a value that is not finite: {','.join(r)[:60]}")
    data = np.array(rows[1:], dtype=np.float64)
    cols = header[1:]
    is_slope = [c.lower().startswith("slope") for c in cols]
    n_psi = is_slope.index(True) if any(is_slope) else len(cols)
    try:
        freq = [float(c.lower().replace("hz", "")) for c in cols[:n_psi]]
    except ValueError:
        raise ValueError(f"{path}: the header's mode columns must name each mode's natural frequency [Hz] "
                         f"(y,45.6,241.7,...), got {','.join(header)[:60]}") from None
    slope = None
    if any(is_slope):
        if len(cols) != 2 * n_psi or not all(is_slope[n_psi:]):
            raise ValueError(f"{path}: slope columns must follow all mode-shape columns, one per mode")
        slope = data[:, 1 + n_psi:]
    for key in ("zeta", "mass"):
        if key in meta and len(meta[key]) != n_psi:
            raise ValueError(f"{path}: '# {key}' needs {n_psi} values, got {len(meta[key])}")
    return _finish(data[:, 0], data[:, 1:1 + n_psi], freq, meta.get("zeta"), meta.get("mass"), slope,
                   mass_per_length, length)


def write_mode_table_csv(model: ModalModel, path, y=None, slopes: bool = True) -> None:
    """Write ``model`` at stations ``y`` [m] (default: its FE nodes, else 101 stations) as a CSV table."""
    y = _stations(model, y)
    psi = model.shape(y)
    f = model.frequency_hz
    header = ["y"] + [repr(float(v)) for v in f]
    body = [y[:, None], psi]
    if slopes:
        header += [f"slope {float(v)!r}" for v in f]
        body.append(model.slope(y))
    data = np.hstack(body)
    with open(path, "w", newline="") as fh:
        fh.write("# warpdamp mode table: y [m]; header = natural frequencies [Hz]; psi per mode; slopes [1/m]\n")
        w = csv.writer(fh)
        w.writerow(["# zeta"] + [repr(float(v)) for v in model.zeta])
        w.writerow(["# mass"] + [repr(float(v)) for v in model.mass])
        w.writerow(header)
        for row in data:
            w.writerow([repr(float(v)) for v in row])


def _stations(model, y):
    if y is not None:
        return np.asarray(y, dtype=np.float64)
    if hasattr(model, "y_nodes"):
        return np.asarray(model.y_nodes, dtype=np.float64)
    return np.linspace(0.0, model.length, 101)


# --- UFF -----------------------------------------------------------------------------------------------


def read_mode_table_uff(path, node_y=None, mass_per_length=None, length=None,
                        direction: str = "z", axis: str = "y") -> TabulatedModalModel:
    """Read modes from UFF datasets 55 (and node coordinates from dataset 15).

    Args:
        path: UFF file
        node_y: mapping node number -> y [m]; default: the ``axis`` coordinate of dataset 15
        mass_per_length: ``rho A`` [kg/m] for masses not in the file / for the normalisation check
        length: beam length [m], default the last station
        direction: response direction of the bending deflection, "x", "y" or "z" (-> r1, r2, r3)
        axis: coordinate of dataset 15 along the beam
    """
    import pyuff

    sets = pyuff.UFF(str(path)).read_sets()
    sets = sets if isinstance(sets, list) else [sets]
    modes = [s for s in sets if s.get("type") == 55]
    if not modes:
        raise ValueError(f"{path}: no dataset 55 (modal data)")
    if node_y is None:
        coords = {}
        for s in sets:
            if s.get("type") == 15:
                coords.update(zip(np.asarray(s["node_nums"]).tolist(), np.asarray(s[axis]).tolist()))
        if not coords:
            raise ValueError(f"{path}: no dataset 15 with node coordinates; pass node_y (node -> y [m])")
        node_y = coords
    comp = "r" + str("xyz".index(direction) + 1)
    nodes = np.asarray(modes[0]["node_nums"])
    freq, zeta, mass, psi, slope = [], [], [], [], []
    for s in modes:
        if not np.array_equal(np.asarray(s["node_nums"]), nodes):
            raise ValueError(f"{path}: modes with different node sets")
        v = np.asarray(s[comp])
        rot = np.asarray(s["r4"]) if s.get("n_data_per_node") == 6 and "r4" in s else None
        if s.get("analysis_type") == 3 or np.iscomplexobj(v):  # complex mode: eig = -sigma + j omega_d
            eig = complex(s.get("eig", 0.0))
            wn = abs(eig)
            freq.append(wn / (2.0 * np.pi))
            zeta.append(-eig.real / wn if wn > 0 else 0.0)
            phase = np.exp(-1j * np.angle(v[np.argmax(np.abs(v))]))
            v = np.real(v * phase)
            rot = None if rot is None else np.real(rot * phase)
            mass.append(0.0)
        else:
            freq.append(float(s["freq"]))
            zeta.append(float(s.get("modal_damp_vis", 0.0)))
            mass.append(float(s.get("modal_m", 0.0)))
        psi.append(np.asarray(v, dtype=np.float64))
        slope.append(rot)
    try:
        y = np.array([float(node_y[int(n)]) for n in nodes])
    except KeyError as exc:
        raise ValueError(f"{path}: no position for node {exc.args[0]}") from None
    order = np.argsort(freq)
    psi = np.stack(psi, axis=1)[:, order]
    have_slope = all(s is not None for s in slope)
    slope_a = np.stack(slope, axis=1)[:, order].astype(np.float64) if have_slope else None
    mass = np.asarray(mass)[order]
    mass = mass if np.all(mass > 0) else None
    return _finish(y, psi, np.asarray(freq)[order], np.asarray(zeta)[order], mass, slope_a, mass_per_length, length)


def write_mode_table_uff(model: ModalModel, path, y=None, slopes: bool = True) -> None:
    """Write ``model`` at stations ``y`` [m] as dataset 15 (nodes 1.. at (0, y, 0)) and one dataset 55 per
    mode (normal modes; deflection in ``z``, with ``slopes`` the rotation about ``x`` as well)."""
    import pyuff

    y = _stations(model, y)
    nodes = np.arange(1, len(y) + 1)
    zero = np.zeros_like(y)
    sets = [pyuff.prepare_15(node_nums=nodes, def_cs=np.zeros(len(y), int), disp_cs=np.zeros(len(y), int),
                             color=np.ones(len(y), int), x=zero, y=y, z=zero)]
    psi = model.shape(y)
    sl = model.slope(y) if slopes else None
    for i in range(model.n_modes):
        r = {"r1": zero, "r2": zero, "r3": psi[:, i]}
        if slopes:
            r.update(r4=sl[:, i], r5=zero, r6=zero)
        sets.append(pyuff.prepare_55(
            id1="warpdamp mode table", id2="NONE", id3="NONE", id4="NONE", id5="NONE", model_type=1,
            analysis_type=2, data_ch=2, spec_data_type=8, data_type=2, n_data_per_node=6 if slopes else 3,
            load_case=1, mode_n=i + 1, freq=float(model.frequency_hz[i]), modal_m=float(model.mass[i]),
            modal_damp_vis=float(model.zeta[i]), modal_damp_his=0.0, node_nums=nodes, **r))
    Path(path).unlink(missing_ok=True)
    pyuff.UFF(str(path)).write_sets(sets, mode="add")


def read_mode_table(path, mass_per_length=None, **kwargs) -> TabulatedModalModel:
    """Read a mode table by extension: ``.csv`` or ``.uff`` / ``.unv``."""
    ext = Path(path).suffix.lower()
    if ext == ".csv":
        return read_mode_table_csv(path, mass_per_length=mass_per_length, **kwargs)
    if ext in (".uff", ".unv"):
        return read_mode_table_uff(path, mass_per_length=mass_per_length, **kwargs)
    raise ValueError(f"{path}: unknown mode-table format {ext!r} (use .csv, .uff or .unv)")
