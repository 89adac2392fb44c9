"""Tabulate warpdamp results against the paper's Table 5 (mass ratio): the 1Z accelerance peaks of modes 1-3.

    python examples/paper_table5.py RESULT.h5 [RESULT.h5 ...] [--out PREFIX] [--averages N]

Each result is a ``warpdamp run`` file (one case, or the cases of a ``[sweep]``, e.g.
``examples/study_mass_ratio.toml``). For every case the script reads the mass ratio (total particle mass
over the bare beam's mass) from the run's summary, estimates the H1 accelerance at the reference sensor
(1Z) as the paper did (Welch, Hann, 4 s blocks, 50 % overlap), reads modes 1-3 in the fixed bands of
``paper_table4.py`` (peak line and its frequency), and puts each peak beside the paper's value for the
nearest of its mass ratios (within 10 %). It writes ``PREFIX.md`` (the table), ``PREFIX.csv`` and
``PREFIX.png`` (the FRFs of all cases). Where several cases pair with one row, as in the paper's constant-mass
study (Sec. 3.8, ``examples/study_constant_mass.toml``: the same bed mass as 12, 6 or 3 balls), it adds each
mode's spread in frequency and peak over those cases; the paper finds no shift and no significant change.

The paper's values are those of Ahmad, Ranganath and Ghosal, J. Sound Vib. 2017, Table 5 and Sec. 3.6:
12 acrylic balls of 1 mm radius in each of the 80 cells give a mass ratio of 0.019; the other ratios
scale the particles' density. Peaks in g/N; the text gives the frequency shift from the bare beam to the
highest mass ratio (mode 1: 45.5 -> 36.0 Hz, mode 2: 241.5 -> 232.0 Hz, mode 3: 575.0 -> 570.0 Hz).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import paper_table4  # its reader, H1, mode bands and table writer

# Table 5: mass ratio -> (mode 1, mode 2, mode 3) 1Z accelerance peak [g/N]
PAPER_TABLE5 = {0.0: (10.8, 26.9, 35.5), 0.019: (5.5, 19.9, 32.7), 0.038: (3.5, 15.7, 29.5),
                0.076: (3.3, 10.5, 23.3), 0.152: (2.9, 6.3, 17.2)}
# Sec. 3.6: mode -> (bare-beam frequency, frequency at the highest mass ratio) [Hz]
PAPER_SHIFT = {1: (45.5, 36.0), 2: (241.5, 232.0), 3: (575.0, 570.0)}
BANDS = paper_table4.BANDS[:3]
RATIO_TOLERANCE = 0.10


def paper_row(mass_ratio: float):
    """The paper's Table 5 mass ratio nearest ``mass_ratio`` (within 10 %; 0 only for 0), or None."""
    if not np.isfinite(mass_ratio):
        return None
    if mass_ratio == 0.0:
        return 0.0
    near = min((r for r in PAPER_TABLE5 if r > 0), key=lambda r: abs(r - mass_ratio))
    return near if abs(near - mass_ratio) <= RATIO_TOLERANCE * near else None


def _mass_ratios(path: Path, n_cases: int):
    """Per case: the mass ratio of the run's summary (0 for a bare beam)."""
    import h5py

    with h5py.File(path, "r") as fh:
        if "summary_json" not in fh.attrs:
            raise ValueError(f"{path}: the result has no summary_json attribute (not a warpdamp run result)")
        cases = json.loads(fh.attrs["summary_json"])["cases"]
    if len(cases) != n_cases:
        raise ValueError(f"{path}: its summary lists {len(cases)} cases, its acquisition {n_cases}")
    # a case with particles but no mass ratio (a rig case: no beam) pairs with no row of the paper
    return [float(c.get("mass_ratio", np.nan)) if c.get("particles_per_cell", 0) else 0.0 for c in cases]


def same_ratio_spread(rows) -> list[str]:
    """Markdown lines: for each paper row that several particle cases pair with (the constant-mass study of
    Sec. 3.8, e.g. ``examples/results/cpu_constant_mass_10s.toml``), the spread of each mode's frequency
    and peak over those cases. The paper finds no frequency shift and no significant change in the peaks."""
    out = []
    for ref in sorted({r["paper_mass_ratio"] for r in rows if r["balls"] and np.isfinite(r["paper_mass_ratio"])}):
        group = [r for r in rows if r["balls"] and r["paper_mass_ratio"] == ref]
        balls = sorted({r["balls"] for r in group}, reverse=True)
        if len({(r["result"], r["case"]) for r in group}) < 2:
            continue
        out += ["", f"Cases at one mass ratio (paper's row {ref:.3f}; balls per cell {', '.join(map(str, balls))}; "
                "the paper's Sec. 3.8: no frequency shift, no significant change in the peaks):", "",
                "| mode | f warpdamp [Hz], min - max | peak warpdamp [g/N], min - max | max / min |",
                "|---:|---|---|---:|"]
        for m in sorted({r["mode"] for r in group}):
            f = [r["f_warpdamp"] for r in group if r["mode"] == m]
            p = [r["peak_warpdamp"] for r in group if r["mode"] == m]
            out.append(f"| {m} | {min(f):.2f} - {max(f):.2f} | {min(p):.3g} - {max(p):.3g} | {max(p) / min(p):.2f} |")
    return out


def main(argv=None) -> int:
    from warpdamp.post.modal_params import mode_table

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", nargs="+", help="result files of 'warpdamp run'")
    ap.add_argument("--out", default="table5", help="output prefix [table5]")
    ap.add_argument("--averages", type=int, default=None,
                    help="use at most this many Welch blocks (paper: 16) [all]; a shorter record uses all it holds")
    ap.add_argument("--reference", type=int, default=0, help="sensor index (paper: 1Z = 0) [0]")
    args = ap.parse_args(argv)

    rows, curves = [], []
    for name in args.results:
        path = Path(name)
        if not path.is_file():
            print(f"paper_table5: error: {path}: no such file", file=sys.stderr)
            return 2
        cases = paper_table4._cases(path)
        for c, ((b, force, acc, fs, names, rec_s, status), mr) in enumerate(zip(cases, _mass_ratios(path, len(cases)))):
            try:
                frf = paper_table4.accelerance_h1(force, acc, fs, names, args.averages)
            except ValueError as exc:
                print(f"paper_table5: error: {path}, case {c}: {exc}", file=sys.stderr)
                return 2
            H = frf.H[args.reference]
            curves.append((frf.f, H, f"mass ratio {mr:.3f}, {b} balls ({path.name}, case {c})"))
            ref = paper_row(mr)
            for est in mode_table(frf.f, H, BANDS, kind="accelerance", fit=False, warn=False):
                m = est.mode
                rows.append(dict(result=path.name, case=c, balls=b, mass_ratio=mr,
                                 paper_mass_ratio=np.nan if ref is None else ref, status=status, record_s=rec_s,
                                 averages=frf.n_averages, mode=m, f_warpdamp=np.nan if est.at_edge else est.f_peak,
                                 peak_paper=np.nan if ref is None else PAPER_TABLE5[ref][m - 1],
                                 peak_warpdamp=np.nan if est.at_edge else est.peak))

    def fmt(x, spec):
        return "-" if x is None or (isinstance(x, float) and not np.isfinite(x)) else format(x, spec)

    md = ["| mass ratio | paper's row | balls | record [s] | averages | mode | f warpdamp [Hz] "
          "| peak paper [g/N] | peak warpdamp [g/N] | warpdamp / paper |",
          "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        md.append(f"| {r['mass_ratio']:.4f} | {fmt(r['paper_mass_ratio'], '.3f')} | {r['balls']} "
                  f"| {r['record_s']:.1f} | {r['averages']} | {r['mode']} | {fmt(r['f_warpdamp'], '.2f')} "
                  f"| {fmt(r['peak_paper'], '.1f')} | {fmt(r['peak_warpdamp'], '.3g')} "
                  f"| {fmt(r['peak_warpdamp'] / r['peak_paper'], '.2f')} |")
    # the frequency shift, bare beam -> highest mass ratio, where both are among the results
    bare = {r["mode"]: r["f_warpdamp"] for r in rows if r["mass_ratio"] == 0.0}
    top = max((r["mass_ratio"] for r in rows if np.isfinite(r["mass_ratio"])), default=0.0)
    at_top = {(r["result"], r["case"]) for r in rows if r["mass_ratio"] == top}
    if bare and top > 0.0 and len(at_top) == 1:  # several cases at the top ratio: the spread table below
        md += ["", f"Frequency shift, bare beam -> mass ratio {top:.3f} (paper: 0 -> 0.152):", "",
               "| mode | warpdamp [Hz] | paper [Hz] |", "|---:|---|---|"]
        for r in rows:
            if r["mass_ratio"] == top and r["mode"] in bare:
                p0, p1 = PAPER_SHIFT[r["mode"]]
                md.append(f"| {r['mode']} | {bare[r['mode']]:.2f} -> {r['f_warpdamp']:.2f} | {p0:.1f} -> {p1:.1f} |")
    md += same_ratio_spread(rows)
    paper_table4.write_table(args.out, md, rows, curves, f_max=700.0)
    return 0


if __name__ == "__main__":
    from warpdamp.errors import WarpdampError

    try:
        raise SystemExit(main())
    except (WarpdampError, ValueError, OSError) as exc:
        print(f"paper_table5: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
