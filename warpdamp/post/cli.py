"""``warpdamp frf RESULT.h5 [--uff FRF.uff]`` and ``warpdamp compare SIM TEST``.

``frf`` reads ``/acquisition`` of a result (force [N] (n_cases, n), acceleration [m/s^2]
(n_cases, n_sensors, n), attr ``sample_rate`` [Hz]), estimates H1 accelerance in g/N with coherence (Welch,
Hann, 4 s blocks, 50 % overlap by default), tabulates the modes of the reference sensor and writes, next to
the result: ``<stem>_frf.h5`` (FRFs of all cases), ``<stem>_modes.md`` (the mode tables), ``<stem>_frf.png``
(the reference sensor's FRF of every case, paper style), and with ``--uff`` the UFF 58 file. With ``--ensemble``
the cases that differ only in ``run.seed`` give one FRF per group, their Welch blocks pooled (:func:`.frf.h1_pooled`).

``compare`` overlays a simulated FRF (a result ``.h5``, a ``_frf.h5``, a UFF 58 or a CSV file) on measured
FRFs (UFF 58 or CSV) and tabulates, per mode, test against computed (paper Table 4 form).
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

from ..errors import ConfigError, WarpdampError
from .frf import FrfResult


class ResultFileError(WarpdampError):
    """A result file that lacks what the command needs."""


def register(sub):
    p = sub.add_parser("frf", help="H1 FRFs, mode table and plot from a result's acquisition")
    p.add_argument("result", help="result file (HDF5) written by 'warpdamp run'")
    p.add_argument("--uff", help="also write the FRFs and coherence as UFF dataset 58 to this file")
    p.add_argument("--uff-binary", action="store_true", help="write binary UFF (58b) instead of ASCII")
    p.add_argument("--ensemble", action="store_true",
                   help="one FRF per group of cases that differ only in run.seed (one system, independent records), "
                        "their Welch blocks pooled: e.g. 16 seeds of one 4 s block each give 16 averages")
    _analysis_args(p)
    p.add_argument("--out", help="output prefix [next to the result: <stem>]")
    p.set_defaults(func=_frf_command)

    c = sub.add_parser("compare", help="overlay a simulated FRF on measured FRFs and tabulate the differences per mode")
    c.add_argument("simulation", help="result .h5, an '_frf.h5' from 'warpdamp frf', UFF 58 or CSV")
    c.add_argument("test", help="measured FRFs: UFF 58 (.uff/.unv) or CSV")
    c.add_argument("--test-response", type=int, default=0, help="response index in the test file [0]")
    _analysis_args(c)
    c.add_argument("--out", help="output prefix [next to the simulation: <stem>_compare]")
    c.set_defaults(func=_compare_command)

    m = sub.add_parser("merge", help="join results of one sweep's cases run apart (run --cases) into one file")
    m.add_argument("parts", nargs="+", help="result files (HDF5) of one config, differing only in run.cases")
    m.add_argument("-o", "--output", required=True, help="merged result file (HDF5)")
    m.add_argument("--overwrite", action="store_true", help="replace an existing output file (refused otherwise)")
    m.set_defaults(func=_merge_command)

    r = sub.add_parser("rig", help="damper-cell characterization of a rig result: effective mass, loss factor")
    r.add_argument("result", help="result file (HDF5) of a run with [rig] enabled")
    r.add_argument("--periods", type=int, help="whole periods at the end of the record to analyse [last half]")
    r.set_defaults(func=_rig_command)


def _rig_command(args) -> int:
    import h5py

    from .rig import characterize_result

    path = Path(args.result)
    if not path.is_file():
        raise ResultFileError(f"no such result file: {path}")
    try:
        with h5py.File(path, "r") as f:
            n_cases = f["cells/force_z"].shape[0]
    except (OSError, KeyError) as exc:
        raise ResultFileError(f"{path} is not a warpdamp result with /cells/force_z ({exc})") from None
    rows = []
    for k in range(n_cases):  # all first, so that an error comes alone, not under a half-printed table
        try:
            rows.append(characterize_result(path, case=k, periods=args.periods))
        except KeyError as exc:
            raise ResultFileError(f"{path}: case {k} cannot be characterized: {exc}") from None
        except ValueError as exc:  # named by file and case once
            raise ResultFileError(str(exc) if str(path) in str(exc) else f"{path}: case {k}: {exc}") from None
    print(f"{'case':>4} {'Gamma':>7} {'|M*| [kg]':>11} {'Re M* [kg]':>11} {'Im M* [kg]':>11} {'loss factor':>11} "
          f"{'P [W]':>10} {'periods':>7}")
    for k, rc in enumerate(rows):
        m = rc.effective_mass
        print(f"{k:>4} {rc.gamma:>7.3f} {abs(m):>11.4g} {m.real:>11.4g} {m.imag:>11.4g} {rc.loss_factor:>11.4g} "
              f"{rc.dissipated_power:>10.4g} {rc.periods:>7d}")
    return 0


def _merge_command(args) -> int:
    import json

    import h5py

    from ..recorder import check_output
    from .merge import merge_results

    check_output(args.output, args.overwrite)
    out = merge_results(args.parts, args.output)
    with h5py.File(out, "r") as f:
        parts = json.loads(f.attrs["merged_from"])
        n = int(f["cells/force_z"].shape[0])
    print(f"wrote {out}: {n} cases from {len(parts)} files")
    return 0


def _analysis_args(p):
    p.add_argument("--case", type=int, help="case index (default: all cases for frf, 0 for compare)")
    p.add_argument("--reference", type=int, default=0, help="sensor index of the mode table (paper: 1Z = 0) [0]")
    p.add_argument("--block", type=float, default=4.0, help="Welch block length [s] [4]")
    p.add_argument("--overlap", type=float, default=0.5, help="Welch block overlap fraction [0.5]")
    p.add_argument("--averages", type=int, help="use only this many blocks (paper: 16) [all]")
    p.add_argument("--kind", choices=("accelerance", "mobility", "receptance"), default="accelerance",
                   help="FRF kind [accelerance, in g/N]")
    p.add_argument("--bands", help="mode bands in Hz, 'lo:hi,lo:hi,...' [frf: around the result's beam modes; "
                   "compare, and a result with no beam: found from the peaks]")
    p.add_argument("--fmax", type=float, default=1000.0, help="upper frequency of tables and plots [Hz] [1000]")
    p.add_argument("--leakage-fit", action="store_true",
                   help="curve fit with the Welch window's leakage modelled (for modes spanning few lines)")


def _units(kind):
    return {"accelerance": "g/N", "mobility": "(m/s)/N", "receptance": "m/N"}[kind]


def parse_bands(text):
    """'35:55,200:290' -> [(35.0, 55.0), (200.0, 290.0)]."""
    bands = []
    for item in text.split(","):
        try:
            lo, hi = (float(v) for v in item.split(":"))
        except ValueError:
            raise ConfigError("--bands", f"'{item}' is not 'lo:hi' in Hz") from None
        if not 0 <= lo < hi:
            raise ConfigError("--bands", f"'{item}' needs 0 <= lo < hi")
        bands.append((lo, hi))
    return bands


def _acquisition_of_record(fh, path):
    """A result without ``/acquisition`` (a run stopped before it wrote one, e.g. killed): the acquisition
    made from its ``/record`` with the run's own ``output.discard_time`` and ``output.acquisition_rate``.
    Returns ``(t [s], force [N] (n_cases, n), acceleration [m/s^2] (n_cases, n_sensors, n), fs [Hz])``."""
    import tomllib

    from ..config import stored_config
    from .acquisition import acquisition_from_record

    rec = fh.get("record")
    if rec is None or "time" not in rec or len(rec["time"]) < 3 or "sample_rate" not in rec.attrs:
        raise ResultFileError(f"{path}: no /acquisition group and no record to make one from "
                              "(was the run long enough to record?)")
    try:
        out = stored_config(fh.attrs).data["output"]
        a = acquisition_from_record(rec, out["acquisition_rate"], out["discard_time"])
    except (KeyError, ValueError, tomllib.TOMLDecodeError, WarpdampError) as exc:
        raise ResultFileError(f"{path}: no /acquisition group, and none could be made from its record: {exc}") \
            from None
    t = rec["time"]
    print(f"note: {path.name} has no /acquisition (status: {fh.attrs.get('status', '?')}); made it from the record, "
          f"{float(t[0]):.6g} to {float(t[-1]):.6g} s", file=sys.stderr)
    return a.t, a.data[:, 0], a.data[:, 1:], a.fs


def _acquisition_group(g, path):
    """``(t, force, acceleration, fs)`` of a result's ``/acquisition`` group, units checked."""
    for name in ("force", "acceleration"):
        if name not in g:
            raise ResultFileError(f"{path}: /acquisition/{name} is missing")
    for name, want in (("force", "N"), ("acceleration", "m/s^2")):
        u = g[name].attrs.get("units", want)
        u = u.decode() if isinstance(u, bytes) else str(u)
        if u not in (want, ""):
            raise ResultFileError(f"{path}: /acquisition/{name} is in '{u}', expected '{want}'")
    force, acc = g["force"][()], g["acceleration"][()]
    fs = g.attrs.get("sample_rate")
    t = g["time"][()] if "time" in g else None
    if fs is None:
        if t is None or len(t) < 2:
            raise ResultFileError(f"{path}: /acquisition has neither a sample_rate attribute nor a time axis")
        fs = 1.0 / float(np.median(np.diff(t)))
    return t, force, acc, fs


def read_acquisition(path):
    """``(t [s] (n,), force [N] (n_cases, n), acceleration [m/s^2] (n_cases, n_sensors, n), fs [Hz], names)``."""
    import h5py

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(2, "No such file", str(path))
    try:
        fh = h5py.File(path, "r")
    except OSError as exc:
        raise ResultFileError(f"{path}: not an HDF5 file ({exc})") from None
    with fh:
        if "acquisition" not in fh:
            t, force, acc, fs = _acquisition_of_record(fh, path)
        else:
            t, force, acc, fs = _acquisition_group(fh["acquisition"], path)
        force, acc = np.atleast_2d(force), (acc[None] if acc.ndim == 2 else acc)
        rt = fh["record/time"] if "record" in fh and "time" in fh["record"] else None
        record = f" ({float(rt[-1]):.3g} s)" if rt is not None and len(rt) else ""
        names = None
        if "sensors" in fh and "names" in fh["sensors"]:
            names = tuple(n.decode() if isinstance(n, bytes) else str(n) for n in fh["sensors/names"][()])
    if force.shape[-1] != acc.shape[-1] or force.shape[0] != acc.shape[0]:
        raise ResultFileError(f"{path}: force {force.shape} and acceleration {acc.shape} do not match")
    if force.shape[-1] == 0:
        raise ResultFileError(f"{path}: its acquisition holds no samples: the record{record} is shorter than "
                              "the acquisition's output.discard_time and the anti-aliasing filter's trimmed ends; "
                              "record longer (run.duration)")
    if names is None or len(names) != acc.shape[1]:
        names = tuple(f"{i + 1}Z" for i in range(acc.shape[1]))
    return t, force, acc, float(fs), names


def _h1_cases(args, force, acc, fs, names):
    from .frf import h1

    cases = range(force.shape[0]) if args.case is None else [args.case]
    _check_welch(args)
    if args.averages is not None and args.averages < 1:
        raise ConfigError("--averages", f"must be at least 1, got {args.averages}")
    out = {}
    for c in cases:
        if not 0 <= c < force.shape[0]:
            raise ConfigError("--case", f"{c} is outside 0..{force.shape[0] - 1}")
        try:
            out[c] = h1(force[c], acc[c], fs, block_s=args.block, overlap=args.overlap, kind=args.kind,
                        units=_units(args.kind), labels=names, n_averages=args.averages)
        except ValueError as exc:
            raise ConfigError("--block/--averages", str(exc)) from None
    return out


def _check_welch(args):
    """The Welch block length and overlap asked for, or the ConfigError that names them."""
    if not args.block > 0:
        raise ConfigError("--block", f"must be > 0 s, got {args.block}")
    if not 0 <= args.overlap < 1:
        raise ConfigError("--overlap", f"must be a fraction in [0, 1), got {args.overlap}")


def _h1_ensemble(args, result, force, acc, fs, names):
    """For ``--ensemble``: ``({group: H1 of its cases' blocks pooled}, [group label])``, the groups those of
    :func:`ensemble_groups` (the cases that differ only in ``run.seed``)."""
    if args.case is not None:
        raise ConfigError("--ensemble", "pools the cases of the result; leave --case out")
    if args.averages is not None:
        raise ConfigError("--ensemble", "pools every block of every case; leave --averages out")
    _check_welch(args)
    try:
        groups = ensemble_frfs(result, force, acc, fs, names, block_s=args.block, overlap=args.overlap,
                               kind=args.kind, units=_units(args.kind))
    except ValueError as exc:
        raise ConfigError("--block", str(exc)) from None
    frfs, labels = {}, []
    for g, (label, _, frf) in enumerate(groups):
        frfs[g] = frf
        n = frf.n_averages
        labels.append(f"{label}, {n} average" + ("s" if n != 1 else ""))
    return frfs, labels


def ensemble_frfs(path, force, acc, fs: float, names=(), block_s: float = 4.0, overlap: float = 0.5,
                  kind: str = "accelerance", units: str = "g/N") -> list[tuple[str, list[int], FrfResult]]:
    """The H1 of each ensemble of a result (:func:`ensemble_groups`; ``force`` (n_cases, n) [N] and ``acc``
    (n_cases, n_sensors, n) [m/s^2] its acquisition), the group's Welch blocks pooled (:func:`.frf.h1_pooled`):
    ``(label, case indices, FrfResult)`` per group. ValueError for a record shorter than a block."""
    from .frf import h1_pooled

    return [(label, members, h1_pooled([force[c] for c in members], [acc[c] for c in members], fs, block_s=block_s,
                                       overlap=overlap, kind=kind, units=units, labels=names))
            for label, members in ensemble_groups(path, len(force))]


def ensemble_groups(path, n_cases: int) -> list[tuple[str, list[int]]]:
    """The ``n_cases`` cases of a result (their indices in its arrays) grouped into ensembles: the cases whose
    sweep values agree on every key but ``run.seed`` (one system, independent records), in order of first
    appearance, each with its label (``ensemble of 16 cases: particles.per_cell = 28 (run.seed = 1, ..., 16)``).
    ResultFileError where the file holds no run config to read the sweep from."""

    _, sweep = _case_sweep(path, n_cases)
    keys = [k for k in sweep if k != "run.seed"]
    groups = {}
    for c in range(n_cases):
        groups.setdefault(tuple(repr(sweep[k][c]) for k in keys), []).append(c)
    out = []
    for members in groups.values():
        label = f"ensemble of {len(members)} case" + ("s" if len(members) > 1 else "")
        if keys:
            label += ": " + ", ".join(f"{k} = {_value_text(sweep[k][members[0]])}" for k in keys)
        if "run.seed" in sweep:
            label += f" (run.seed = {', '.join(_value_text(sweep['run.seed'][c]) for c in members)})"
        out.append((label, members))
    return out


def _case_sweep(path, n_cases: int) -> tuple[list, dict]:
    """The sweep indices of a result's ``n_cases`` cases and its sweep over them, ``{key: [value of each case]}``
    ({} for a run of one case). ResultFileError where the file holds no config, or one of other cases."""
    import h5py

    from ..api import case_indices
    from ..config import stored_config

    try:
        with h5py.File(path, "r") as fh:
            config = stored_config(fh.attrs)
    except (OSError, KeyError, WarpdampError):
        raise ResultFileError(f"{path}: no run config stored (config_toml), so whether its cases differ only in "
                              "their seed cannot be told; --ensemble needs a result of 'warpdamp run'") from None
    sweep, index = config.data["sweep"], case_indices(config)
    if len(index) != n_cases:
        raise ResultFileError(f"{path}: its acquisition holds {n_cases} cases, its config {len(index)}")
    return index, {k: [v[i] for i in index] for k, v in sweep.items()}


def _mode_rows(args, frf: FrfResult, response: int, bands=None):
    from .modal_params import CoarseResolutionWarning, NoPeakInBandWarning, auto_bands, mode_table

    if not 0 <= response < frf.H.shape[0]:
        raise ConfigError("--reference", f"{response} is outside 0..{frf.H.shape[0] - 1}")
    H = frf.H[response]
    if bands is None:
        bands = parse_bands(args.bands) if args.bands else auto_bands(frf.f, H, (max(2 * frf.df, 5.0), args.fmax))
    leakage = None
    if args.leakage_fit and np.isfinite(frf.fs) and frf.window is not None:
        leakage = (frf.fs, int(round(frf.fs / frf.df)), frf.window)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CoarseResolutionWarning)
        warnings.simplefilter("always", NoPeakInBandWarning)
        rows = mode_table(frf.f, H, bands, kind=frf.kind, leakage=leakage)
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    return rows, bands


def write_frf_h5(path, frfs: dict, ensembles: list | None = None):
    """FRFs of several cases: ``/frf/f`` [Hz], ``/frf/H`` (n_cases, n_resp, n_freq), ``/frf/coherence``,
    ``/frf/averages`` (each case's Welch averages); with ``ensembles`` (their labels, ``/frf/ensembles``) the FRFs
    are those of a result's ensembles (``--ensemble``), one a case."""
    import h5py

    cases = sorted(frfs)
    first = frfs[cases[0]]
    with h5py.File(path, "w") as fh:
        g = fh.create_group("frf")
        g.create_dataset("f", data=first.f).attrs["units"] = "Hz"
        g.create_dataset("H", data=np.stack([frfs[c].H for c in cases])).attrs["units"] = first.units
        g.create_dataset("coherence", data=np.stack([frfs[c].coherence for c in cases])).attrs["units"] = "-"
        g.create_dataset("cases", data=np.asarray(cases))
        g.create_dataset("averages", data=np.asarray([frfs[c].n_averages for c in cases]))
        g.attrs.update(kind=first.kind, units=first.units, n_averages=first.n_averages, sample_rate=first.fs,
                       block_s=1.0 / first.df, window=str(first.window), estimator="H1 (Welch)",
                       labels=np.asarray(first.labels, dtype="S"))
        if ensembles is not None:
            g.create_dataset("ensembles", data=np.asarray(ensembles, dtype="S"))
    return path


def read_frf_h5(path, case: int = 0) -> FrfResult:
    import h5py

    with h5py.File(path, "r") as fh:
        g = fh["frf"]
        cases = list(g["cases"][()])
        if case not in cases:
            raise ConfigError("--case", f"{case} is not among the cases {cases} of {path}")
        i = cases.index(case)
        a = g.attrs
        labels = tuple(x.decode() for x in a.get("labels", []))
        return FrfResult(f=g["f"][()], H=g["H"][i], coherence=g["coherence"][i], kind=str(a["kind"]),
                         units=str(a["units"]), n_averages=int(a["n_averages"]), labels=labels,
                         fs=float(a["sample_rate"]), window="hann" if a["window"] == "hann" else None)


def _frf_command(args) -> int:
    from .plots import plot_frfs
    from .tables import mode_table_markdown
    from .uff import write_frf_uff

    result = Path(args.result)
    _, force, acc, fs, names = read_acquisition(result)
    if args.ensemble:
        frfs, labels = _h1_ensemble(args, result, force, acc, fs, names)
    else:
        frfs = _h1_cases(args, force, acc, fs, names)
        labels = case_labels(result, len(force))
    prefix = Path(args.out) if args.out else result.with_name(result.stem)
    h5_path = write_frf_h5(f"{prefix}_frf.h5", frfs, ensembles=labels if args.ensemble else None)
    md = [f"# Modes of {result.name}", "",
          f"H1 {args.kind} [{_units(args.kind)}], Welch: Hann, {args.block:g} s blocks, {100 * args.overlap:g} % "
          f"overlap, {frfs[min(frfs)].n_averages} averages, {1 / args.block:g} Hz lines, {fs:g} S/s; "
          f"reference sensor {names[args.reference] if args.reference < len(names) else args.reference}.", ""]
    bands = None
    if not args.bands:
        f_beam = beam_mode_frequencies(result)
        if f_beam is not None:
            from .modal_params import modal_bands

            bands = modal_bands(f_beam, (max(2 * frfs[min(frfs)].df, 5.0), args.fmax))
            md += [f"Mode bands around the beam's {len(bands)} modes below {args.fmax:g} Hz (modal/omega; "
                   "midway between neighbours): " + ", ".join(f"{lo:.1f}-{hi:.1f}" for lo, hi in bands) + " Hz.", ""]
    for c, frf in frfs.items():
        rows, _ = _mode_rows(args, frf, args.reference, bands=bands)
        md.append(mode_table_markdown(rows, units=frf.units, title=labels[c]))
    md_path = Path(f"{prefix}_modes.md")
    md_path.write_text("\n".join(md))
    png = plot_frfs([(frf.f, frf.H[args.reference], labels[c]) for c, frf in frfs.items()], f"{prefix}_frf.png",
                    f_range=(0.0, args.fmax), units=_units(args.kind),
                    title=f"{result.name}: {names[args.reference]}",
                    coherence=[(frf.f, frf.coherence[args.reference], labels[c]) for c, frf in frfs.items()])
    print(f"wrote {h5_path}\nwrote {md_path}\nwrote {png}")
    if args.uff:
        for k, (c, frf) in enumerate(frfs.items()):
            write_frf_uff(args.uff, frf, binary=args.uff_binary, load_case_id=c, append=k > 0,
                          description=f"warpdamp {result.name} " + (labels[c] if args.ensemble else f"case {c}"))
        print(f"wrote {args.uff}")
    return 0


def beam_mode_frequencies(path):
    """The beam's mode frequencies [Hz] stored in a result (``modal/omega``), or None (a rig result: no beam)."""
    import h5py

    with h5py.File(path, "r") as fh:
        if "modal/omega" not in fh:
            return None
        f = np.asarray(fh["modal/omega"][()], dtype=np.float64) / (2.0 * np.pi)
    return f if f.size else None


def case_labels(path, n_cases: int) -> list[str]:
    """A label per case of a result: ``case K`` and, for a sweep, its values (``case 1: particles.per_cell =
    6``), K the case's index in the sweep (which is the file's index unless the run chose cases, run.cases)."""
    try:
        index, sweep = _case_sweep(path, n_cases)
    except ResultFileError:
        return [f"case {c}" for c in range(n_cases)]
    return [f"case {k}" + (": " + ", ".join(f"{name} = {_value_text(values[j])}" for name, values in sweep.items())
                           if sweep else "") for j, k in enumerate(index)]


def _value_text(v) -> str:
    """A sweep value as the labels print it (numbers by ``:g``)."""
    return f"{v:g}" if isinstance(v, (int, float)) else str(v)


def _load_any(path, args, case: int):
    """FRF from a result .h5 (H1 of its acquisition), an '_frf.h5', a UFF 58 or a CSV file."""
    from .uff import import_frf

    path = Path(path)
    if path.suffix.lower() in (".h5", ".hdf5"):
        import h5py

        if not path.is_file():
            raise FileNotFoundError(2, "No such file", str(path))
        with h5py.File(path, "r") as fh:
            has_frf = "frf" in fh
        if has_frf:
            return read_frf_h5(path, case).to(kind=args.kind, units=_units(args.kind))
        _, force, acc, fs, names = read_acquisition(path)
        saved, args.case = args.case, case
        try:
            return _h1_cases(args, force, acc, fs, names)[case]
        finally:
            args.case = saved
    return import_frf(path, kind=args.kind, units=_units(args.kind))


def _compare_command(args) -> int:
    from .plots import plot_frfs
    from .tables import compare_modes, comparison_csv, comparison_markdown

    case = 0 if args.case is None else args.case
    sim = _load_any(args.simulation, args, case)
    test = _load_any(args.test, args, case)
    r_sim, r_test = args.reference, args.test_response
    if not 0 <= r_test < test.H.shape[0]:
        raise ConfigError("--test-response", f"{r_test} is outside 0..{test.H.shape[0] - 1}")
    test_rows, bands = _mode_rows(args, test, r_test)
    if not test_rows:
        raise ResultFileError(f"{args.test}: no resonance of the test FRF (it covers {test.f[0]:g} to "
                              f"{test.f[-1]:g} Hz) was found below --fmax {args.fmax:g} Hz, so there is nothing "
                              "to compare; name the modes' bands with --bands or raise --fmax")
    sim_rows, _ = _mode_rows(args, sim, r_sim, bands=bands)
    cmp = compare_modes(test_rows, sim_rows)
    prefix = Path(args.out) if args.out else Path(args.simulation).with_name(Path(args.simulation).stem + "_compare")
    title = f"{Path(args.test).name} (test) against {Path(args.simulation).name} (computed)"
    text = comparison_markdown(cmp, units=_units(args.kind), title=title)
    Path(f"{prefix}.md").write_text(text)
    Path(f"{prefix}.csv").write_text(comparison_csv(cmp))
    plot_frfs([(test.f, test.H[r_test], "test"), (sim.f, sim.H[r_sim], "simulation")], f"{prefix}.png",
              f_range=(0.0, args.fmax), units=_units(args.kind), title=title)
    print(text)
    print(f"wrote {prefix}.md, {prefix}.csv, {prefix}.png")
    return 0
