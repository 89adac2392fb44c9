"""Per-mode tables in the paper's Table 4 form, as Markdown or CSV text (pure functions over rows).

- :func:`mode_table_markdown` / :func:`mode_table_csv`: one FRF's modes (peak, half-power, curve fit);
- :func:`compare_modes` and :func:`comparison_markdown` / :func:`comparison_csv`: test against computed,
  mode by mode (paper Table 4: f test, f comp, zeta test, zeta comp), with the differences.
"""

from __future__ import annotations

import io
import csv
from dataclasses import dataclass, asdict, fields

import numpy as np

from .modal_params import MIN_HALF_POWER_LINES


@dataclass
class ModeComparison:
    """One mode, measured (test) against simulated (computed)."""

    mode: int
    f_test: float
    """peak frequency of the test FRF [Hz]"""
    f_comp: float
    """peak frequency of the simulated FRF [Hz]"""
    zeta_test: float
    """half-power damping of the test FRF [-]"""
    zeta_comp: float
    """half-power damping of the simulated FRF [-]"""
    peak_test: float
    """peak magnitude of the test FRF [FRF units]"""
    peak_comp: float
    """peak magnitude of the simulated FRF [FRF units]"""
    zeta_fit_test: float = float("nan")
    zeta_fit_comp: float = float("nan")

    @property
    def df(self) -> float:
        """f_comp - f_test [Hz]"""
        return self.f_comp - self.f_test

    @property
    def dzeta_rel(self) -> float:
        """zeta_comp / zeta_test - 1 [-]"""
        return self.zeta_comp / self.zeta_test - 1.0

    @property
    def dpeak_rel(self) -> float:
        """peak_comp / peak_test - 1 [-]"""
        return self.peak_comp / self.peak_test - 1.0


def _fmt(x, spec):
    return "-" if x is None or (isinstance(x, float) and not np.isfinite(x)) else format(x, spec)


FIT_DISAGREEMENT = 2.0
"""A half-power damping and a curve fit's further apart than this factor are flagged in the mode table. On a
clean mode of many lines both lie within 5 % of the truth (tests/test_post_cli.py); a noisy top of a short
record, or a mode damped to a shoulder, can cross the half-power level next to its peak line and read several
times low (the heaviest Table 5 bed's mode 1 in 3 averages: 0.037 half-power, 0.19 fitted)."""


def half_power_fit_ratio(r) -> float:
    """max / min of a row's half-power and fitted damping (nan where either is missing or not positive)."""
    a, b = r.zeta_half_power, r.zeta_fit
    if not (np.isfinite(a) and np.isfinite(b) and a > 0 and b > 0):
        return float("nan")
    return max(a, b) / min(a, b)


def mode_table_markdown(rows, units: str = "g/N", title: str | None = None) -> str:
    """Markdown table of :class:`~warpdamp.post.modal_params.ModeEstimate` rows."""
    out = [f"**{title}**", ""] if title else []
    out.append(f"| Mode | f peak [Hz] | peak [{units}] | zeta half-power | lines | f fit [Hz] | zeta fit | note |")
    out.append("|---:|---:|---:|---:|---:|---:|---:|:---|")
    for r in rows:
        notes = [f"< {MIN_HALF_POWER_LINES} lines: coarse"] if r.coarse else []
        if r.at_edge:
            notes.append("no peak inside the band: its largest |H| lies on the band's edge")
        ratio = half_power_fit_ratio(r)
        if ratio > FIT_DISAGREEMENT:
            notes.append(f"half-power and fit differ {ratio:.1f}x: noisy top or shoulder, read with care")
        note = "; ".join(notes)
        out.append(f"| {r.mode} | {_fmt(r.f_peak, '.2f')} | {_fmt(r.peak, '.4g')} "
                   f"| {_fmt(r.zeta_half_power, '.4f')} | {_fmt(r.n_lines_half_power, '.1f')} "
                   f"| {_fmt(r.f_fit, '.2f')} | {_fmt(r.zeta_fit, '.4f')} | {note} |")
    return "\n".join(out) + "\n"


def _csv(records, names) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(names)
    for rec in records:
        w.writerow([repr(float(v)) if isinstance(v, (float, np.floating)) else v for v in rec])
    return buf.getvalue()


def mode_table_csv(rows) -> str:
    """CSV of ModeEstimate rows (all fields, full precision)."""
    names = [f.name for f in fields(rows[0])] if rows else []
    return _csv([[getattr(r, n) for n in names] for r in rows], names)


def compare_modes(test_rows, comp_rows) -> list:
    """Pair test and computed rows mode by mode (same band order). Returns list of :class:`ModeComparison`."""
    if len(test_rows) != len(comp_rows):
        raise ValueError("compare_modes: test and computed tables have different mode counts")
    def read(r):  # a band with no peak inside it reads no frequency and no peak
        return (float("nan"), float("nan")) if r.at_edge else (r.f_peak, r.peak)

    out = []
    for t, c in zip(test_rows, comp_rows):
        (ft, pt), (fc, pc) = read(t), read(c)
        out.append(ModeComparison(mode=t.mode, f_test=ft, f_comp=fc, zeta_test=t.zeta_half_power,
                                  zeta_comp=c.zeta_half_power, peak_test=pt, peak_comp=pc,
                                  zeta_fit_test=t.zeta_fit, zeta_fit_comp=c.zeta_fit))
    return out


def comparison_markdown(cmp, units: str = "g/N", title: str | None = None) -> str:
    """Table 4 form (f test, f comp, zeta test, zeta comp) plus peaks and differences, as Markdown."""
    out = [f"**{title}**", ""] if title else []
    out.append(f"| Mode | f test [Hz] | f comp [Hz] | df [Hz] | zeta test | zeta comp | dzeta [%] "
               f"| peak test [{units}] | peak comp [{units}] | dpeak [%] |")
    out.append("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for c in cmp:
        out.append(f"| {c.mode} | {_fmt(c.f_test, '.2f')} | {_fmt(c.f_comp, '.2f')} | {_fmt(c.df, '+.2f')} "
                   f"| {_fmt(c.zeta_test, '.4f')} | {_fmt(c.zeta_comp, '.4f')} | {_fmt(100 * c.dzeta_rel, '+.1f')} "
                   f"| {_fmt(c.peak_test, '.4g')} | {_fmt(c.peak_comp, '.4g')} | {_fmt(100 * c.dpeak_rel, '+.1f')} |")
    return "\n".join(out) + "\n"


def comparison_csv(cmp) -> str:
    """CSV of ModeComparison rows with the differences."""
    names = [f.name for f in fields(ModeComparison)] + ["df", "dzeta_rel", "dpeak_rel"]
    return _csv([list(asdict(c).values()) + [c.df, c.dzeta_rel, c.dpeak_rel] for c in cmp], names)
