"""FRF interchange: UFF dataset 58 through ``pyuff`` (LMS Test.Lab / Simcenter, ME'scope, ...) and CSV.

UFF 58 export (:func:`write_frf_uff`): one record per response with function type 4 (FRF), complex double
ordinates (type 6), even abscissa in Hz (specific type 18), ordinate acceleration / velocity / displacement
(12 / 11 / 8) over excitation force (13), SI units with their exponents and labels; optionally one record per
response of function type 6 (ordinary coherence). Nodes: responses ``1..n_resp`` (1Z..5Z) in +Z (direction
3), reference (the shaker) node ``ref_node`` in +Z.

Import (:func:`read_uff58`, :func:`import_frf`): all dataset 58 records of a file are read as
:class:`UffFunction`; :func:`frf_from_uff` gathers the FRF (type 4) and coherence (type 6) records into a
:class:`~warpdamp.post.frf.FrfResult`, converting ``g`` and ``mm`` labels to the units asked for.

CSV layout (:func:`write_frf_csv`, :func:`read_frf_csv`)::

    # kind: accelerance
    # units: g/N
    f [Hz],1Z re,1Z im,1Z coh,2Z re,2Z im,2Z coh
    0.0,...

Per response either ``re``/``im`` columns, or ``mag`` (and optionally ``phase deg``) columns, or one
bare-named magnitude column; ``coh`` is optional. Lines starting with ``#`` are metadata or comments.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import WarpdampError, with_path
from .frf import KIND_ORDER, SI_UNITS, FrfResult, convert

#: UFF 58 function types used here
FUNC_TIME, FUNC_FRF, FUNC_COHERENCE, FUNC_PSD = 1, 4, 6, 9
#: UFF specific data types of the FRF numerator per kind, and of frequency / force
_SPEC_BY_KIND = {"receptance": 8, "mobility": 11, "accelerance": 12}
_KIND_BY_SPEC = {v: k for k, v in _SPEC_BY_KIND.items()}
_SPEC_FREQUENCY, _SPEC_FORCE = 18, 13
_SI_LABEL = {"receptance": "m", "mobility": "m/s", "accelerance": "m/s^2"}


class UffError(WarpdampError):
    """A UFF or CSV file that cannot be read as FRFs."""


@dataclass
class UffFunction:
    """One dataset-58 record (any function type)."""

    func_type: int
    """1 time, 2 auto-spectrum, 3 cross-spectrum, 4 FRF, 6 coherence, 9 PSD, ..."""
    x: np.ndarray
    """abscissa, shape (n,) (s or Hz)"""
    data: np.ndarray
    """ordinate, shape (n,), real or complex"""
    rsp_node: int = 0
    rsp_dir: int = 0
    ref_node: int = 0
    ref_dir: int = 0
    name: str = ""
    """id1 / response entity name"""
    ordinate_spec: int = 0
    """specific data type of the ordinate (8 displacement, 11 velocity, 12 acceleration, ...)"""
    ordinate_units: str = ""
    denominator_units: str = ""
    abscissa_units: str = ""
    header: dict = field(default_factory=dict, repr=False)
    """all other fields as pyuff reads them"""


def _records(path):
    import pyuff

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(2, "No such file", str(path))
    try:
        uff = pyuff.UFF(str(path))
        types = list(np.atleast_1d(uff.get_set_types()).astype(int))
    except Exception as exc:  # pyuff raises bare Exceptions on malformed files
        raise UffError(f"{path}: not a readable UFF file ({exc})") from exc
    return uff, types


def uff_set_types(path) -> list:
    """Dataset numbers in a UFF file, in file order (e.g. [151, 164, 18, 15, 82, 82, 82])."""
    return _records(path)[1]


def read_uff58(path) -> list:
    """All dataset-58 records of a UFF file (ASCII or binary 58b), as :class:`UffFunction` (may be empty)."""
    uff, types = _records(path)
    out = []
    for i, t in enumerate(types):
        if t != 58:
            continue
        try:
            s = uff.read_sets(i)
        except Exception as exc:
            raise UffError(f"{path}: dataset 58 #{i} unreadable ({exc})") from exc
        out.append(UffFunction(
            func_type=int(s.get("func_type", 0)), x=np.asarray(s["x"], dtype=np.float64),
            data=np.asarray(s["data"]), rsp_node=int(s.get("rsp_node", 0)), rsp_dir=int(s.get("rsp_dir", 0)),
            ref_node=int(s.get("ref_node", 0)), ref_dir=int(s.get("ref_dir", 0)),
            name=str(s.get("id1", "")).strip(), ordinate_spec=int(s.get("ordinate_spec_data_type", 0)),
            ordinate_units=str(s.get("ordinate_axis_units_lab", "")).strip(),
            denominator_units=str(s.get("orddenom_axis_units_lab", "")).strip(),
            abscissa_units=str(s.get("abscissa_axis_units_lab", "")).strip(),
            header={k: v for k, v in s.items() if k not in ("x", "data")}))
    return out


def write_frf_uff(path, frf: FrfResult, ref_node: int = 100, binary: bool = False, coherence: bool = True,
                  nodes=None, description: str = "warpdamp", load_case_id: int = 0, append: bool = False):
    """Write FRFs (and coherence) as UFF dataset 58 records, SI units, one record per response.

    Args:
        path: output file (replaced)
        frf: :class:`FrfResult` (any kind/units; written in SI: (m/s^2)/N, (m/s)/N or m/N)
        ref_node: node number of the drive point
        binary: write 58b (binary, exact) instead of ASCII (12 significant digits)
        coherence: also write the coherence records (function type 6)
        nodes: response node numbers, default 1..n_resp
        description: id2 text
        load_case_id: UFF load case of these records (e.g. the simulation case)
        append: add to an existing file instead of replacing it
    """
    import pyuff

    path = Path(path)
    si = frf.to(kind=frf.kind, units=SI_UNITS[frf.kind])
    n_resp = si.H.shape[0]
    nodes = list(range(1, n_resp + 1)) if nodes is None else list(nodes)
    labels = list(frf.labels) if len(frf.labels) == n_resp else [f"{n}Z" for n in nodes]
    df = float(frf.f[1] - frf.f[0])
    common = dict(binary=int(binary), id2=description, id3="NONE", id4="NONE", id5="NONE", ver_num=0,
                  load_case_id=int(load_case_id), ref_ent_name="SHAKER", ref_node=int(ref_node), ref_dir=3,
                  abscissa_spacing=1, abscissa_min=float(frf.f[0]), abscissa_inc=df,
                  abscissa_spec_data_type=_SPEC_FREQUENCY, abscissa_axis_units_lab="Hz", x=si.f)
    length_exp = 1
    sets = []
    for r in range(n_resp):
        sets.append(pyuff.prepare_58(
            id1=f"FRF {labels[r]}/{ref_node}Z", func_type=FUNC_FRF, rsp_ent_name=labels[r][:10],
            rsp_node=int(nodes[r]), rsp_dir=3, ord_data_type=6, data=np.asarray(si.H[r], dtype=np.complex128),
            ordinate_spec_data_type=_SPEC_BY_KIND[frf.kind], ordinate_len_unit_exp=length_exp,
            ordinate_force_unit_exp=0, ordinate_axis_units_lab=_SI_LABEL[frf.kind],
            orddenom_spec_data_type=_SPEC_FORCE, orddenom_force_unit_exp=1, orddenom_axis_units_lab="N",
            **common))
        if coherence:
            sets.append(pyuff.prepare_58(
                id1=f"Coherence {labels[r]}/{ref_node}Z", func_type=FUNC_COHERENCE, rsp_ent_name=labels[r][:10],
                rsp_node=int(nodes[r]), rsp_dir=3, ord_data_type=4, data=np.asarray(si.coherence[r], dtype=np.float64),
                ordinate_spec_data_type=0, ordinate_axis_units_lab="NONE", orddenom_spec_data_type=0,
                orddenom_axis_units_lab="NONE", **common))
    if path.exists() and not append:
        path.unlink()
    pyuff.UFF(str(path)).write_sets(sets, mode="add")
    return path


def _units_of(rec: UffFunction, kind: str) -> str:
    lab = rec.ordinate_units.lower().replace(" ", "")
    den = rec.denominator_units.lower().replace(" ", "")
    if den not in ("n", "", "none", "lbf"):
        raise UffError(f"UFF record '{rec.name}': FRF denominator in '{rec.denominator_units}', expected N")
    if den == "lbf":
        raise UffError(f"UFF record '{rec.name}': imperial units (lbf) are not supported")
    if kind == "accelerance" and lab == "g":
        return "g/N"
    if lab.startswith("mm"):
        return {"receptance": "mm/N", "mobility": "(mm/s)/N"}.get(kind, "(m/s^2)/N")
    return {"accelerance": "(m/s^2)/N", "mobility": "(m/s)/N", "receptance": "m/N"}[kind]


def frf_from_uff(records, kind: str | None = None, units: str | None = None, load_case: int | None = None) -> FrfResult:
    """Gather FRF (type 4) and coherence (type 6) records into an FrfResult.

    Args:
        records: :class:`UffFunction` list (from :func:`read_uff58`)
        load_case: keep the records of this UFF load case only (default: the first load case found)
        kind: FRF kind wanted (default: the file's, from the ordinate data type; accelerance if unknown)
        units: units wanted (default g/N for accelerance, else SI)
    """
    frfs = [r for r in records if r.func_type == FUNC_FRF]
    if not frfs:
        found = sorted({r.func_type for r in records})
        raise UffError(f"no FRF (dataset 58, function type 4) records; function types found: {found or 'none'}")
    case_of = lambda r: int(r.header.get("load_case_id", 0))  # noqa: E731
    load_case = case_of(frfs[0]) if load_case is None else int(load_case)
    records = [r for r in records if case_of(r) == load_case]
    frfs = [r for r in records if r.func_type == FUNC_FRF]
    if not frfs:
        raise UffError(f"no FRF records in load case {load_case}")
    f = frfs[0].x
    for r in frfs[1:]:
        if r.x.shape != f.shape or not np.allclose(r.x, f, rtol=1e-9, atol=1e-9):
            raise UffError("the FRF records have different frequency lines")
    file_kind = _KIND_BY_SPEC.get(frfs[0].ordinate_spec, "accelerance")
    kind = file_kind if kind is None else kind
    units = ("g/N" if kind == "accelerance" else SI_UNITS[kind]) if units is None else units
    H = np.stack([convert(np.asarray(r.data, dtype=np.complex128), f, _KIND_BY_SPEC.get(r.ordinate_spec, file_kind),
                          kind, _units_of(r, _KIND_BY_SPEC.get(r.ordinate_spec, file_kind)), units) for r in frfs])
    coh = np.full(H.shape, np.nan)
    cohs = {(r.rsp_node, r.rsp_dir, r.ref_node): r for r in records if r.func_type == FUNC_COHERENCE}
    for i, r in enumerate(frfs):
        c = cohs.get((r.rsp_node, r.rsp_dir, r.ref_node))
        if c is not None and c.data.shape == f.shape:
            coh[i] = np.real(c.data)
    labels = tuple(r.header.get("rsp_ent_name", "").strip() or f"{r.rsp_node}" for r in frfs)
    return FrfResult(f=f, H=H, coherence=coh, kind=kind, units=units, n_averages=0, labels=labels,
                     window=None)


def write_frf_csv(path, frf: FrfResult):
    """Write FRFs as CSV: ``f [Hz]`` then per response ``re``, ``im``, ``coh`` columns (module docstring)."""
    labels = list(frf.labels) if len(frf.labels) == frf.H.shape[0] else [f"{i + 1}Z" for i in range(frf.H.shape[0])]
    with open(path, "w", newline="") as fh:
        fh.write(f"# kind: {frf.kind}\n# units: {frf.units}\n# n_averages: {frf.n_averages}\n")
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["f [Hz]"] + [f"{lab} {c}" for lab in labels for c in ("re", "im", "coh")])
        cols = [frf.f]
        for r in range(frf.H.shape[0]):
            cols += [frf.H[r].real, frf.H[r].imag, frf.coherence[r]]
        for row in np.column_stack(cols):
            w.writerow([repr(float(v)) for v in row])
    return Path(path)


def read_frf_csv(path, kind: str | None = None, units: str | None = None) -> FrfResult:
    """Read measured FRFs from CSV (module docstring for the layout)."""
    path = Path(path)
    meta, rows, header = {}, [], None
    with open(path, newline="") as fh:
        for line in fh:
            s = line.strip()
            if not s:
                continue
            if s.startswith("#"):
                if ":" in s:
                    k, v = s[1:].split(":", 1)
                    meta[k.strip().lower()] = v.strip()
                continue
            cells = next(csv.reader([s]))
            if header is None:
                header = [c.strip() for c in cells]
                continue
            try:
                rows.append([float(c) for c in cells])
            except ValueError as exc:
                raise UffError(f"{path}: non-numeric row '{s[:60]}'") from exc
    if header is None or not rows:
        raise UffError(f"{path}: no header or no data rows")
    data = np.asarray(rows)
    if data.shape[1] != len(header):
        raise UffError(f"{path}: {len(header)} column names but {data.shape[1]} values per row")
    f = data[:, 0]
    groups: dict = {}
    order = []
    for j, name in enumerate(header[1:], start=1):
        parts = name.rsplit(" ", 1)
        suffix = parts[1].lower() if len(parts) == 2 else ""
        if suffix in ("re", "im", "coh", "mag") or name.lower().endswith(" phase deg"):
            if name.lower().endswith(" phase deg"):
                base, suffix = name[: -len(" phase deg")], "phase"
            else:
                base = parts[0]
        else:
            base, suffix = name, "mag"
        if base not in groups:
            groups[base] = {}
            order.append(base)
        groups[base][suffix] = data[:, j]
    H, coh = [], []
    for base in order:
        g = groups[base]
        if "re" in g and "im" in g:
            H.append(g["re"] + 1j * g["im"])
        elif "mag" in g:
            H.append(g["mag"] * np.exp(1j * np.deg2rad(g.get("phase", 0.0))))
        else:
            raise UffError(f"{path}: response '{base}' needs 're'/'im' or magnitude columns")
        coh.append(g.get("coh", np.full(f.shape, np.nan)))
    file_kind = meta.get("kind", "accelerance")
    file_units = meta.get("units", "g/N" if file_kind == "accelerance" else None)
    if file_kind not in KIND_ORDER:
        raise UffError(f"{path}: unknown kind '{file_kind}'")
    kind = file_kind if kind is None else kind
    units = ("g/N" if kind == "accelerance" else SI_UNITS[kind]) if units is None else units
    Hc = convert(np.asarray(H), f, file_kind, kind, file_units, units)
    return FrfResult(f=f, H=Hc, coherence=np.asarray(coh), kind=kind, units=units,
                     n_averages=int(float(meta.get("n_averages", 0))), labels=tuple(order), window=None)


def import_frf(path, kind: str | None = None, units: str | None = None, load_case: int | None = None) -> FrfResult:
    """Measured FRFs from a UFF (dataset 58) or CSV file, chosen by extension (.csv / .txt are CSV)."""
    path = Path(path)
    if path.suffix.lower() in (".csv", ".txt"):
        return _checked(read_frf_csv(path, kind, units), path)
    try:
        return _checked(frf_from_uff(read_uff58(path), kind, units, load_case), path)
    except UffError as exc:
        raise UffError(with_path(path, exc)) from None


def _checked(frf: FrfResult, path) -> FrfResult:
    """Measured FRFs that a comparison can read: at least 3 lines, finite frequencies rising strictly from
    >= 0, responses finite above 0 Hz (a NaN would be read as a missing peak, silently)."""
    f = np.asarray(frf.f, dtype=float)
    if f.size < 3:
        raise UffError(f"{path}: {f.size} frequency line(s); a measured FRF needs at least 3")
    if not np.all(np.isfinite(f)) or f[0] < 0 or np.any(np.diff(f) <= 0):
        k = int(np.argmax(~np.isfinite(f))) if not np.all(np.isfinite(f)) else int(np.argmax(np.diff(f) <= 0)) + 1
        raise UffError(f"{path}: the frequencies must be finite and rise strictly from >= 0 Hz; line {k + 1} "
                       f"reads {float(f[k]):g} Hz" + (f" after {float(f[k - 1]):g} Hz" if k else ""))
    bad = ~np.isfinite(np.asarray(frf.H)) & (f > 0)  # a 0 Hz line may be 0/0 after a change of kind
    if bad.any():
        r, k = (int(v[0]) for v in np.nonzero(bad))
        name = frf.labels[r] if frf.labels and r < len(frf.labels) else f"response {r + 1}"
        raise UffError(f"{path}: response '{name}' is not finite at {float(f[k]):g} Hz (line {k + 1})")
    return frf


__all__ = ["UffError", "UffFunction", "uff_set_types", "read_uff58", "write_frf_uff", "frf_from_uff",
           "write_frf_csv", "read_frf_csv", "import_frf"]
