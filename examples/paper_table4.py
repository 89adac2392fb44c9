"""Tabulate warpdamp results against the paper's Table 4 (fill fraction) and Table 2 (bare beam).

    python examples/paper_table4.py RESULT.h5 [RESULT.h5 ...] [--out PREFIX] [--averages N | --ensemble]

Each result is a ``warpdamp run`` file (one case, or the cases of a ``[sweep]``). For every case (with
``--ensemble``: every group of cases that differ only in ``run.seed``, their Welch blocks pooled, as
``warpdamp frf --ensemble`` does) the script estimates the H1 accelerance at the reference sensor (1Z) as the
paper did (Welch, Hann, 4 s blocks, 50 % overlap), reads each of the four modes in a fixed band around the
paper's frequency (peak line and half-power damping, ``warpdamp.post.modal_params.mode_table``), and puts it
beside the paper's test and computed values for the same balls per cell. It writes ``PREFIX.md`` (the table),
``PREFIX.csv`` and ``PREFIX.png`` (the FRFs of all cases).

The paper's values are those of Ahmad, Ranganath and Ghosal, J. Sound Vib. 2017, Tables 2 and 4: the
bare beam's test frequencies and damping, and for 6, 18 and 28 balls per cell the test and computed
frequency [Hz] and half-power damping ratio [-] of modes 1-4.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

# Table 2: bare beam, test (mode: f [Hz], zeta [-])
PAPER_BARE = {1: (45.6, 0.014), 2: (241.7, 0.016), 3: (575.0, 0.011), 4: (835.5, 0.017)}

# Table 4: balls per cell -> mode -> (f test, f comp [Hz], zeta test, zeta comp [-])
PAPER_TABLE4 = {
    6: {1: (45.0, 45.0, 0.031, 0.030), 2: (240.0, 241.5, 0.020, 0.021),
        3: (574.25, 575.0, 0.012, 0.011), 4: (835.0, 835.0, 0.023, 0.021)},
    18: {1: (44.0, 43.0, 0.044, 0.042), 2: (240.0, 240.0, 0.027, 0.028),
         3: (574.0, 575.0, 0.016, 0.014), 4: (834.0, 835.0, 0.021, 0.020)},
    28: {1: (42.25, 41.5, 0.043, 0.043), 2: (240.0, 240.0, 0.030, 0.029),
         3: (574.0, 574.0, 0.015, 0.014), 4: (830.5, 830.0, 0.014, 0.013)},
}
FILL_FRACTION = {0: 0.0, 6: 0.20, 18: 0.60, 28: 0.93}

# fixed bands [Hz] around the paper's four modes, so that modes pair by number whatever the peaks do
BANDS = ((25.0, 120.0), (150.0, 400.0), (450.0, 700.0), (700.0, 1000.0))


def _cases(path: Path):
    """Per case of a result: (balls per cell, force [N], acceleration [m/s^2], sample rate [Hz], sensor names,
    record length [s], the run's status)."""
    import h5py

    from warpdamp.api import case_configs
    from warpdamp.config import stored_config
    from warpdamp.post.cli import read_acquisition

    _, force, acc, fs, names = read_acquisition(path)
    with h5py.File(path, "r") as fh:
        if "config_toml" not in fh.attrs:
            raise ValueError(f"{path}: not a warpdamp result (it has no config_toml attribute)")
        config = stored_config(fh.attrs)
        status = str(fh.attrs.get("status", "?"))
    balls = [int(c["particles"]["per_cell"]) for c in case_configs(config)]
    return [(balls[c], force[c], acc[c], fs, names, force.shape[1] / fs, status) for c in range(force.shape[0])]


def accelerance_h1(force, acc, fs, names, averages=None):
    """H1 accelerance [g/N] as the paper's (Welch, Hann, 4 s blocks, 50 % overlap), at most ``averages`` blocks;
    a shorter record uses all the blocks it holds (the FRF's ``n_averages`` says how many)."""
    from warpdamp.post.frf import h1

    kw = dict(block_s=4.0, overlap=0.5, kind="accelerance", units="g/N", labels=names)
    try:
        return h1(force, acc, fs, n_averages=averages, **kw)
    except ValueError:  # a shorter record: all the blocks it holds
        return h1(force, acc, fs, **kw)


def _estimates(path: Path, args):
    """The H1 accelerances of a result: ``(case, balls per cell, FrfResult, record [s], status, what)`` per case,
    or with ``args.ensemble`` per group of cases that differ only in ``run.seed`` (``case`` then the group's
    index, the record the sum of its cases'). ValueError, naming the result, for a record too short."""
    cases = _cases(path)
    if not args.ensemble:
        out = []
        for c, (b, force, acc, fs, names, rec_s, status) in enumerate(cases):
            try:
                out.append((c, b, accelerance_h1(force, acc, fs, names, args.averages), rec_s, status, f"case {c}"))
            except ValueError as exc:
                raise ValueError(f"{path}, case {c}: {exc}") from None
        return out
    from warpdamp.post.cli import ensemble_frfs

    out = []
    try:
        groups = ensemble_frfs(path, [c[1] for c in cases], [c[2] for c in cases], cases[0][3], cases[0][4])
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    for g, (label, members, frf) in enumerate(groups):
        b, status = cases[members[0]][0], cases[members[0]][6]
        out.append((g, b, frf, sum(cases[c][5] for c in members), status, label))
    return out


def main(argv=None) -> int:
    from warpdamp.post.modal_params import mode_table

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", nargs="+", help="result files of 'warpdamp run'")
    ap.add_argument("--out", default="table4", help="output prefix [table4]")
    ap.add_argument("--averages", type=int, default=None,
                    help="use at most this many Welch blocks (paper: 16) [all]; a shorter record uses all it holds")
    ap.add_argument("--reference", type=int, default=0, help="sensor index (paper: 1Z = 0) [0]")
    ap.add_argument("--ensemble", action="store_true",
                    help="one FRF per group of cases that differ only in run.seed, their blocks pooled (the "
                         "record column then sums the group's records)")
    args = ap.parse_args(argv)
    if args.ensemble and args.averages is not None:
        print("paper_table4: error: --ensemble pools every block of every case; leave --averages out",
              file=sys.stderr)
        return 2

    rows, curves = [], []
    for name in args.results:
        path = Path(name)
        if not path.is_file():
            print(f"paper_table4: error: {path}: no such file", file=sys.stderr)
            return 2
        try:
            estimates = _estimates(path, args)
        except ValueError as exc:
            print(f"paper_table4: error: {exc}", file=sys.stderr)
            return 2
        for c, b, frf, rec_s, status, what in estimates:
            H = frf.H[args.reference]
            label = f"{b} balls per cell ({path.name}, {what})"
            curves.append((frf.f, H, label))
            for est in mode_table(frf.f, H, BANDS, kind="accelerance"):
                m = est.mode
                paper = PAPER_TABLE4.get(b, {}).get(m)
                bare = PAPER_BARE[m] if b == 0 else None
                rows.append(dict(result=path.name, case=c, balls=b, fill=FILL_FRACTION.get(b, float("nan")),
                                 status=status, record_s=rec_s, averages=frf.n_averages, mode=m,
                                 f_test=paper[0] if paper else (bare[0] if bare else np.nan),
                                 f_paper=paper[1] if paper else np.nan,
                                 f_warpdamp=np.nan if est.at_edge else est.f_peak,
                                 zeta_test=paper[2] if paper else (bare[1] if bare else np.nan),
                                 zeta_paper=paper[3] if paper else np.nan, zeta_warpdamp=est.zeta_half_power,
                                 peak_warpdamp=np.nan if est.at_edge else est.peak, coarse=est.coarse,
                                 no_peak=est.at_edge))

    def fmt(x, spec):
        return "-" if x is None or (isinstance(x, float) and not np.isfinite(x)) else format(x, spec)

    md = ["| balls | fill | record [s] | averages | mode | f test [Hz] | f paper [Hz] | f warpdamp [Hz] "
          "| zeta test | zeta paper | zeta warpdamp | warpdamp / test | peak warpdamp [g/N] |",
          "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        ratio = r["zeta_warpdamp"] / r["zeta_test"] if np.isfinite(r["zeta_test"]) else np.nan
        md.append(f"| {fmt(r['balls'], 'd')} | {fmt(r['fill'], '.0%')} | {r['record_s']:.1f} | {r['averages']} "
                  f"| {r['mode']} | {fmt(r['f_test'], '.2f')} | {fmt(r['f_paper'], '.2f')} "
                  f"| {fmt(r['f_warpdamp'], '.2f')} | {fmt(r['zeta_test'], '.3f')} | {fmt(r['zeta_paper'], '.3f')} "
                  f"| {fmt(r['zeta_warpdamp'], '.4f')}{' (coarse)' if r['coarse'] else ''}"
                  f"{' (no peak in the band)' if r['no_peak'] else ''} | {fmt(ratio, '.2f')} "
                  f"| {fmt(r['peak_warpdamp'], '.3g')} |")
    write_table(args.out, md, rows, curves, f_max=1000.0)
    return 0


def write_table(prefix: str, md: list[str], rows: list[dict], curves, f_max: float) -> None:
    """Write ``PREFIX.md`` (the lines ``md``), ``PREFIX.csv`` (``rows``) and ``PREFIX.png`` (the 1Z FRFs
    ``curves`` up to ``f_max`` [Hz]), and print the table."""
    from warpdamp.post.plots import plot_frfs

    text = "\n".join(md) + "\n"
    Path(f"{prefix}.md").write_text(text)
    with open(f"{prefix}.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]) if rows else ["result"])
        w.writeheader()
        w.writerows(rows)
    plot_frfs(curves, f"{prefix}.png", f_range=(0.0, f_max), units="g/N", title="1Z accelerance, H1")
    print(text)
    print(f"wrote {prefix}.md, {prefix}.csv, {prefix}.png")


if __name__ == "__main__":
    from warpdamp.errors import WarpdampError

    try:
        raise SystemExit(main())
    except (WarpdampError, ValueError, OSError) as exc:
        print(f"paper_table4: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
