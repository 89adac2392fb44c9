r"""H1 frequency response functions and coherence (Welch), and conversions between FRF kinds.

Paper Section 3.2: H1 accelerance from the force and five accelerometers, 4 s Hann blocks, 50 % overlap,
16 averages from 40 s, 0.25 Hz lines:

.. math::
    H_1(f) = \frac{G_{fx}(f)}{G_{ff}(f)}, \qquad
    \gamma^2(f) = \frac{|G_{fx}|^2}{G_{ff}\,G_{xx}}

with ``scipy.signal.csd(force, response)`` (``conj(F) X``) and ``welch(force)``. Frequencies ``f`` are in Hz;
circular frequencies ``omega = 2 pi f`` [rad/s] are used only inside the kind conversions
(receptance ``R`` [m/N], mobility ``M = j omega R`` [(m/s)/N], accelerance ``A = -omega^2 R`` [(m/s^2)/N];
``g/N`` is accelerance divided by :data:`G0`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

#: standard gravity [m/s^2] (accelerance in g/N)
G0 = 9.80665

#: derivative order of each FRF kind w.r.t. displacement: H_kind = (j omega)^order R
KIND_ORDER = {"receptance": 0, "mobility": 1, "accelerance": 2}
#: SI units of each kind, and accepted unit strings with their factor to SI
SI_UNITS = {"receptance": "m/N", "mobility": "(m/s)/N", "accelerance": "(m/s^2)/N"}
_UNIT_FACTOR = {
    "m/N": 1.0, "mm/N": 1e-3,
    "(m/s)/N": 1.0, "m/s/N": 1.0, "(mm/s)/N": 1e-3,
    "(m/s^2)/N": 1.0, "m/s^2/N": 1.0, "(m/s2)/N": 1.0, "g/N": G0,
}


@dataclass
class FrfResult:
    """FRFs of several responses to one force."""

    f: np.ndarray
    """frequency lines [Hz], shape (n_freq,)"""
    H: np.ndarray
    """FRF, complex, shape (n_resp, n_freq), in ``units``"""
    coherence: np.ndarray
    """ordinary coherence [-], shape (n_resp, n_freq) (NaN where unknown, e.g. imported data)"""
    kind: str = "accelerance"
    """'accelerance', 'mobility' or 'receptance'"""
    units: str = "g/N"
    """units of H, e.g. 'g/N', '(m/s^2)/N', '(m/s)/N', 'm/N'"""
    n_averages: int = 0
    """number of Welch averages (0 when unknown)"""
    labels: tuple = ()
    """response names, length n_resp (e.g. '1Z'..'5Z')"""
    fs: float = float("nan")
    """sample rate of the records [Hz] (NaN when unknown); with ``df`` it gives the block length"""
    window: object = "hann"
    """Welch window (scipy name or tuple), or None when unknown"""

    @property
    def df(self) -> float:
        """line spacing [Hz]"""
        return float(self.f[1] - self.f[0])

    @property
    def magnitude(self) -> np.ndarray:
        """|H|, shape (n_resp, n_freq)"""
        return np.abs(self.H)

    def to(self, kind: str | None = None, units: str | None = None) -> "FrfResult":
        """The same FRFs as another kind and/or in other units (see :func:`convert`)."""
        kind = self.kind if kind is None else kind
        if units is None:
            units = "g/N" if (kind == "accelerance" and self.units == "g/N") else SI_UNITS[kind]
        H = convert(self.H, self.f, self.kind, kind, self.units, units)
        return replace(self, H=H, kind=kind, units=units)


def unit_factor(units: str) -> float:
    """Factor from ``units`` to SI (e.g. 9.80665 for 'g/N')."""
    try:
        return _UNIT_FACTOR[units.replace(" ", "")]
    except KeyError:
        raise ValueError(f"unknown FRF units '{units}' (known: {sorted(_UNIT_FACTOR)})") from None


def convert(H, f, from_kind: str, to_kind: str, from_units: str | None = None, to_units: str | None = None):
    r"""Convert FRFs between receptance, mobility and accelerance: :math:`H_{to} = (j\omega)^{n_{to}-n_{from}} H`.

    Args:
        H: complex, shape (..., n_freq)
        f: frequencies [Hz], shape (n_freq,); omega = 2 pi f [rad/s]
        from_kind, to_kind: 'receptance' | 'mobility' | 'accelerance'
        from_units, to_units: default SI of the kind

    Returns:
        complex, shape (..., n_freq); lines at f = 0 become NaN when dividing by j omega
    """
    for k in (from_kind, to_kind):
        if k not in KIND_ORDER:
            raise ValueError(f"unknown FRF kind '{k}' (known: {sorted(KIND_ORDER)})")
    from_units = SI_UNITS[from_kind] if from_units is None else from_units
    to_units = SI_UNITS[to_kind] if to_units is None else to_units
    H = np.asarray(H) * unit_factor(from_units)
    omega = 2.0 * np.pi * np.asarray(f, dtype=np.float64)
    order = KIND_ORDER[to_kind] - KIND_ORDER[from_kind]
    if order != 0:
        jw = 1j * omega
        if order > 0:
            factor = jw**order
        else:
            safe = np.where(omega == 0.0, 1.0, jw)
            factor = np.where(omega == 0.0, np.nan, safe ** float(order))
        H = H * factor
    return H / unit_factor(to_units)


def h1(force, response, fs: float, block_s: float = 4.0, overlap: float = 0.5, window="hann",
       kind: str = "accelerance", units: str = "g/N", response_kind: str = "accelerance",
       response_units: str = "(m/s^2)/N", labels=(), n_averages: int | None = None) -> FrfResult:
    """H1 estimate with Welch averaging, and the ordinary coherence.

    Args:
        force: force [N], shape (n,)
        response: responses, shape (n_resp, n) or (n,), in ``response_units`` x N (acceleration [m/s^2] by
            default; give response_kind='receptance', response_units='m/N' for displacements)
        fs: sample rate [Hz]
        block_s: block length [s] (paper 4 s -> 0.25 Hz lines); nperseg = round(block_s fs)
        overlap: fraction of overlap (paper 0.5)
        window: scipy window name or tuple (paper: Hann)
        kind, units: the FRF returned ('accelerance' in 'g/N' by default; 'mobility', 'receptance' by option)
        n_averages: use only the first ``n_averages`` blocks (the paper quotes 16 averages of 4 s at 50 %,
            i.e. 34 s of its 40 s record; 40 s gives 19); default: all the record holds

    Returns:
        :class:`FrfResult` (f from 0 to fs/2 in steps of 1/block_s)
    """
    force = np.asarray(force, dtype=np.float64)
    x = np.atleast_2d(np.asarray(response, dtype=np.float64))
    if force.ndim != 1 or x.shape[-1] != force.shape[0]:
        raise ValueError(f"h1: force must be (n,) and response (n_resp, n); got {force.shape}, {x.shape}")
    nperseg = int(round(block_s * fs))
    if nperseg > force.shape[0]:
        raise ValueError(f"h1: record of {force.shape[0] / fs:.3g} s is shorter than a {block_s} s block")
    noverlap = int(round(overlap * nperseg))
    if n_averages is not None:
        if n_averages < 1:
            raise ValueError(f"h1: n_averages must be at least 1, got {n_averages}")
        n_use = nperseg + (int(n_averages) - 1) * (nperseg - noverlap)
        if n_use > force.shape[0]:
            held = 1 + (force.shape[0] - nperseg) // (nperseg - noverlap) if nperseg > noverlap else 1
            raise ValueError(f"h1: the record ({force.shape[0] / fs:.4g} s) holds {held} averages of {block_s:g} s "
                             f"blocks at {100 * overlap:g} % overlap, fewer than the {n_averages} asked for; ask for "
                             f"at most {held}, or leave the count out to use all")
        force, x = force[:n_use], x[..., :n_use]
    f, gff, gfx, gxx, n_avg = _spectra(force, x, fs, nperseg, noverlap, window)
    return _h1_of_spectra(f, gff, gfx, gxx, n_avg, fs, window, kind, units, response_kind, response_units, labels)


def h1_pooled(forces, responses, fs: float, block_s: float = 4.0, overlap: float = 0.5, window="hann",
              kind: str = "accelerance", units: str = "g/N", response_kind: str = "accelerance",
              response_units: str = "(m/s^2)/N", labels=()) -> FrfResult:
    """H1 of an ensemble: several independent records of one system (the seeds of a sweep), their Welch blocks
    pooled. Each record's force auto-spectrum, force-response cross-spectra and response auto-spectra (the means
    over its blocks, as :func:`h1` makes them) are averaged over the records weighted by their block counts, so
    that every block of every record counts once; then ``H1 = G_fx / G_ff`` and the coherence of the pooled
    spectra, with ``n_averages`` the blocks of all records. Sixteen records of one 4 s block each give the
    paper's 16 averages and 0.25 Hz lines, with blocks that are independent rather than overlapping.

    Args:
        forces: one force record [N] per member, each shape (n_k,) (lengths may differ; each holds a block)
        responses: one response record per member, each shape (n_resp, n_k)
        the rest: as :func:`h1`
    """
    if len(forces) != len(responses) or not len(forces):
        raise ValueError(f"h1_pooled: {len(forces)} force records and {len(responses)} response records")
    nperseg = int(round(block_s * fs))
    noverlap = int(round(overlap * nperseg))
    total = None
    for k, (force, response) in enumerate(zip(forces, responses)):
        force = np.asarray(force, dtype=np.float64)
        x = np.atleast_2d(np.asarray(response, dtype=np.float64))
        if force.ndim != 1 or x.shape[-1] != force.shape[0]:
            raise ValueError(f"h1_pooled: record {k}: force must be (n,) and response (n_resp, n); got "
                             f"{force.shape}, {x.shape}")
        if nperseg > force.shape[0]:
            raise ValueError(f"h1_pooled: record {k} of {force.shape[0] / fs:.3g} s is shorter than a {block_s} s "
                             "block")
        f, gff, gfx, gxx, n = _spectra(force, x, fs, nperseg, noverlap, window)
        if total is not None and gfx.shape != total[1].shape:
            raise ValueError(f"h1_pooled: record {k} has {gfx.shape[0]} responses, record 0 {total[1].shape[0]}")
        part = (n * gff, n * gfx, n * gxx, n)
        total = part if total is None else tuple(a + b for a, b in zip(total, part))
    gff, gfx, gxx, n_avg = total
    return _h1_of_spectra(f, gff / n_avg, gfx / n_avg, gxx / n_avg, n_avg, fs, window, kind, units, response_kind,
                          response_units, labels)


def _spectra(force, x, fs: float, nperseg: int, noverlap: int, window):
    """Welch's force auto-spectrum, force-response cross-spectra and response auto-spectra of one record (block
    means) and its block count: ``(f, G_ff, G_fx, G_xx, n_blocks)``."""
    from scipy.signal import csd, welch

    kw = dict(fs=fs, window=window, nperseg=nperseg, noverlap=noverlap, detrend=False)
    f, gff = welch(force, **kw)
    _, gfx = csd(force[None, :], x, axis=-1, **kw)
    _, gxx = welch(x, axis=-1, **kw)
    return f, gff, gfx, gxx, 1 + (force.shape[0] - nperseg) // (nperseg - noverlap)


def _h1_of_spectra(f, gff, gfx, gxx, n_avg: int, fs: float, window, kind: str, units: str, response_kind: str,
                   response_units: str, labels) -> FrfResult:
    """The :class:`FrfResult` of H1 = G_fx / G_ff and the coherence |G_fx|^2 / (G_ff G_xx)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        H = gfx / gff
        coh = np.abs(gfx) ** 2 / (gff * gxx)
    H = convert(H, f, response_kind, kind, response_units, units)
    return FrfResult(f=f, H=H, coherence=coh.real, kind=kind, units=units, n_averages=int(n_avg),
                     labels=tuple(labels), fs=float(fs), window=window)
