"""Join the results of one sweep's cases, run apart (``run.cases``), into one result file.

Warp's CPU backend runs a launch on one thread, so a sweep run as one batch on a CPU uses one core. Run as
one process per case (``warpdamp run STUDY.toml --cases K -o part_K.h5``), it uses as many cores as there are
processes; :func:`merge_results` then writes the file the single batch would have written: cases in sweep
order, cells and particles renumbered, the per-case attributes and summary joined. On the CPU the merged
file's datasets equal the batch's bit for bit (``tests/test_merge.py``).

Every dataset of a result is named below by how it joins; a dataset not named is an error, never dropped.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..api import case_indices
from ..config import stored_config
from ..errors import WarpdampError

#: datasets every part must hold identically (the beam, the sensors, the time axes)
SHARED = ("record/time", "acquisition/time", "sensors/positions", "sensors/names", "modal/omega", "modal/zeta",
          "modal/mass", "modal/psi_sensors", "modal/psi_drive", "drive/position")
#: datasets whose first axis is the case
PER_CASE_GROUPS = ("record", "energy", "acquisition")
PER_CASE = ("cells/force_z", "cells/moment_x", "cells/impulse_z", "particles/fill_fraction")
#: datasets whose first axis is the cell, or the particle
PER_CELL = ("cells/positions", "cells/case")
PER_PARTICLE = ("particles/radius", "particles/mass", "particles/cell", "particles/initial_positions")
#: summary entries that are lists with one item per case
SUMMARY_PER_CASE = ("cases", "settle_max_vertical_speed_m_s", "settle_max_speed_m_s", "fill_fraction",
                    "max_sinking_m", "energy_closure")
#: root attributes each part writes for itself (its own config, provenance and status)
ROOT_OWN = ("warpdamp_version", "config_toml", "config_source", "created", "device", "status", "summary_json")


class MergeError(WarpdampError):
    """Parts that cannot be joined into one sweep result."""


def _part_cases(path, f) -> list[int]:
    try:
        return case_indices(stored_config(f.attrs))
    except KeyError:
        raise MergeError(f"{path}: not a warpdamp result (no config_toml)") from None


def _sweep_config_text(f, cases: list[int], every: list[int]) -> str:
    config = stored_config(f.attrs)
    config.data["run"]["cases"] = [] if cases == every else list(cases)
    return config.to_toml()


def _datasets(f) -> list[str]:
    names = []
    f.visititems(lambda name, obj: names.append(name) if hasattr(obj, "shape") else None)
    return names


def _kind(name: str) -> str:
    if name in SHARED:
        return "shared"
    if name in PER_CASE or name.split("/")[0] in PER_CASE_GROUPS:
        return "case"
    if name in PER_CELL:
        return "cell"
    if name in PER_PARTICLE or name.startswith("snapshots/"):
        return "particle"
    raise MergeError(f"/{name}: this version of warpdamp does not know how to join this dataset")


def merge_results(inputs, output) -> Path:
    """Write ``output``: the parts ``inputs`` (results of one config that differ only in ``run.cases``) joined
    in sweep order. Every part must be a complete record of the same length. Returns the output path."""
    import h5py

    paths = [Path(p) for p in inputs]
    if not paths:
        raise MergeError("no result files to merge")
    output = Path(output)
    if any(p.resolve() == output.resolve() for p in paths if p.exists()):
        raise MergeError(f"{output} is one of the inputs; write the merged result to a new file")
    files = []
    try:
        for p in paths:
            if not p.is_file():
                raise FileNotFoundError(2, "No such file", str(p))
            try:
                files.append(h5py.File(p, "r"))
            except OSError as exc:
                raise MergeError(f"{p}: not an HDF5 file ({exc})") from None
        return _merge(paths, files, output)
    finally:
        for f in files:
            f.close()


def _merge(paths, files, output) -> Path:
    first = files[0]
    base = _comparable_config(first, paths[0])
    every = case_indices(stored_config(first.attrs), selected=False)
    order = []  # (sweep index, part, case within the part)
    for i, (p, f) in enumerate(zip(paths, files)):
        status = str(f.attrs.get("status", ""))
        if status != "complete":
            raise MergeError(f"{p}: its status is {status!r}; only complete records can be joined")
        if f.attrs.get("warpdamp_version") != first.attrs.get("warpdamp_version"):
            raise MergeError(f"{p}: written by warpdamp {f.attrs.get('warpdamp_version')}, {paths[0]} by "
                             f"{first.attrs.get('warpdamp_version')}; only parts of one version are joined")
        if _comparable_config(f, p) != base:
            raise MergeError(f"{p}: its config differs from {paths[0]}'s in more than run.cases; only the "
                             "cases of one sweep can be joined")
        order += [(k, i, j) for j, k in enumerate(_part_cases(p, f))]
    seen = {}
    for k, i, _ in order:
        if k in seen:
            raise MergeError(f"case {k} of the sweep is in both {paths[seen[k]]} and {paths[i]}")
        seen[k] = i
    order.sort()
    cases = [k for k, _, _ in order]
    names = _datasets(first)
    for p, f in zip(paths[1:], files[1:]):
        if sorted(_datasets(f)) != sorted(names):
            missing = sorted(set(names) ^ set(_datasets(f)))
            raise MergeError(f"{p}: holds other datasets than {paths[0]} ({', '.join(missing[:4])})")
    summaries = [json.loads(f.attrs["summary_json"]) if "summary_json" in f.attrs else {} for f in files]
    n_cells = [int(f["cells/case"].shape[0]) for f in files]
    cell_case = [f["cells/case"][()] for f in files]
    particle_cell = [f["particles/cell"][()] for f in files]
    # the new index of each part's cells and particles: those of case (part i, case j) in sweep order
    cell_rows, particle_rows = [], []
    for _, i, j in order:
        cells_ij = np.flatnonzero(cell_case[i] == j)
        cell_rows.append((i, cells_ij))
        particle_rows.append((i, np.flatnonzero(np.isin(particle_cell[i], cells_ij))))
    tmp = output.with_name(output.name + ".part")
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
        _write(tmp, paths, files, names, order, cell_rows, particle_rows, particle_cell, summaries, n_cells,
               cases, every)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise MergeError(f"cannot write {output}: {exc}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    tmp.replace(output)
    return output


def _write(tmp, paths, files, names, order, cell_rows, particle_rows, particle_cell, summaries, n_cells, cases,
           every):
    import h5py

    first = files[0]
    with h5py.File(tmp, "w") as out:
        for name in names:
            kind = _kind(name)
            ds = [f[name] for f in files]
            if kind == "shared":
                data = ds[0][()]
                for p, d in zip(paths[1:], ds[1:]):
                    if d.shape != ds[0].shape or not np.array_equal(d[()], data):
                        raise MergeError(f"{p}: /{name} differs from {paths[0]}'s (records of different length "
                                         "or another beam); only the cases of one sweep can be joined")
            elif kind == "case":  # case by case: a long record's datasets are large
                o = out.create_dataset(name, shape=(len(order),) + ds[0].shape[1:], dtype=ds[0].dtype)
                for n, (_, i, j) in enumerate(order):
                    o[n] = ds[i][j]
                for key, value in ds[0].attrs.items():
                    o.attrs[key] = value
                continue
            elif kind == "cell":
                data = np.concatenate([ds[i][()][rows] for i, rows in cell_rows])
            else:
                data = np.concatenate([ds[i][()][rows] for i, rows in particle_rows])
            if name == "cells/case":
                data = np.repeat(np.arange(len(order)), [len(rows) for _, rows in cell_rows]).astype(data.dtype)
            elif name == "particles/cell":
                new_cell = {}
                for (i, rows) in cell_rows:
                    for c in rows:
                        new_cell[(i, int(c))] = len(new_cell)
                data = np.asarray([new_cell[(i, int(c))] for i, rows in particle_rows
                                   for c in particle_cell[i][rows]], dtype=data.dtype)
            o = out.create_dataset(name, data=data)
            for key, value in ds[0].attrs.items():
                o.attrs[key] = value
        _group_attrs(out, files, paths, order, cell_rows)
        a = out.attrs
        for key in ("warpdamp_version", "config_source"):
            a[key] = first.attrs[key]
        a["config_toml"] = _sweep_config_text(first, cases, every)
        a["created"] = first.attrs["created"]
        a["device"] = ", ".join(dict.fromkeys(str(f.attrs["device"]) for f in files))
        a["merged_from"] = json.dumps([{"file": str(p), "cases": _part_cases(p, f), "device": str(f.attrs["device"]),
                                        "created": str(f.attrs["created"])} for p, f in zip(paths, files)])
        _root_warnings(out, files, paths, order)
        a["summary_json"] = json.dumps(_summary(summaries, order, paths, n_cells))
        a["status"] = "complete"


def _comparable_config(f, path) -> str:
    try:
        config = stored_config(f.attrs)
    except KeyError:
        raise MergeError(f"{path}: not a warpdamp result (no config_toml)") from None
    config.data["run"]["cases"] = []
    return config.to_toml()


def _group_attrs(out, files, paths, order, cell_rows):
    """Group attributes: the same in every part, or one value per case (``energy`` closure, the settle speeds)
    or per cell (``initial_cell_heave``)."""
    per_case = {("energy", "closure"), ("particles", "settle_max_speed"), ("particles", "settle_max_vertical_speed")}
    groups = set()
    files[0].visititems(lambda name, obj: groups.add(name) if not hasattr(obj, "shape") else None)
    for g in sorted(groups):
        for key, value in files[0][g].attrs.items():
            values = [f[g].attrs[key] for f in files]
            if (g, key) in per_case:
                merged = np.asarray([values[i][j] for _, i, j in order])
            elif (g, key) == ("particles", "initial_cell_heave"):
                merged = np.concatenate([np.asarray(values[i])[rows] for i, rows in cell_rows])
            elif (g, key) == ("energy", "closure_checked"):
                merged = bool(all(values))
            else:
                merged = value
                for p, v in zip(paths[1:], values[1:]):
                    if not np.array_equal(np.asarray(v), np.asarray(value)):
                        raise MergeError(f"{p}: /{g} attribute {key!r} differs from {paths[0]}'s")
            out.require_group(g).attrs[key] = merged


def _root_warnings(out, files, paths, order):
    """The parts' warnings: those of a case renumbered to the case's place in the sweep, the others kept with
    the part's file name."""
    new_index = {(i, j): n for n, (_, i, j) in enumerate(order)}
    joined = {}
    for i, (p, f) in enumerate(zip(paths, files)):
        for key, value in f.attrs.items():
            if key in ROOT_OWN:
                continue
            head, _, tail = key.rpartition("_")
            if head.startswith("warning") and head.endswith("case") and tail.isdigit():
                n = new_index[(i, int(tail))]
                text = str(value)
                if text.startswith(f"case {tail}:"):  # the message names the case as its part numbered it
                    text = f"case {n}:" + text[len(f"case {tail}:"):]
                out.attrs[f"{head}_{n}"] = text
            else:
                joined.setdefault(key, []).append(f"{p.name}: {value}")
    for key, values in joined.items():
        out.attrs[key] = "; ".join(values)


def _summary(summaries, order, paths, n_cells) -> dict:
    s0 = summaries[0]
    n_part = [sum(1 for _, i, _ in order if i == part) for part in range(len(summaries))]
    joinable = [key for key in SUMMARY_PER_CASE
                if all(isinstance(s.get(key), list) and len(s[key]) == n for s, n in zip(summaries, n_part))]
    out = {key: [summaries[i][key][j] for _, i, j in order] for key in joinable}
    if len(joinable) < len(SUMMARY_PER_CASE):  # a part without one item per case (files of older versions)
        out["not_joined"] = [key for key in SUMMARY_PER_CASE if key not in joinable]
    out["n_particles"] = int(sum(s.get("n_particles", 0) for s in summaries))
    out["n_cells"] = int(sum(n_cells))
    for key in ("n_modes", "coupling", "steps", "bare_beam_exact"):
        if key in s0:
            out[key] = s0[key]
    out["device"] = ", ".join(dict.fromkeys(str(s.get("device", "")) for s in summaries))
    # walls are a part's own: the parts ran side by side
    out["parts"] = [{"file": str(p), **{k: v for k, v in s.items() if k not in SUMMARY_PER_CASE}}
                    for p, s in zip(paths, summaries)]
    return out
