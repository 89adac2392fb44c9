r"""Modal parameters from an FRF: peak picking, half-power damping, and a curve fit beside it.

For each mode, in a frequency band that holds it:

- **peak**: the line of largest ``|H|`` (frequency and magnitude as read on the FRF, the paper's Table 4);
- **half-power damping** (paper Section 3.2, ref. [37]): the frequencies ``f_1 < f_peak < f_2`` where
  ``|H|`` falls to ``|H_peak| / sqrt(2)``, linearly interpolated between lines,
  :math:`\zeta_{hp} = (f_2 - f_1) / (2 f_{peak})`. When ``f_2 - f_1`` spans fewer than
  :data:`MIN_HALF_POWER_LINES` lines the estimate is coarse and biased by window leakage (read high, peak
  read low): :class:`CoarseResolutionWarning` is issued and the row is flagged;
- **curve fit**: least-squares fit of one mode plus residual terms over the band around the peak,

  .. math::
      H(\omega) \approx \frac{r}{j\omega - \lambda} + \frac{r^*}{j\omega - \lambda^*}
      + a\,(j\omega)^{p-2} + b\,(j\omega)^{p}, \qquad \lambda = -\zeta\omega_r + j\omega_r\sqrt{1-\zeta^2},

  with ``p`` = 0, 1, 2 for receptance, mobility, accelerance, complex ``r`` and real ``a``, ``b`` found by
  linear least squares for each ``(omega_r, zeta)`` (variable projection; ``scipy.optimize.least_squares``
  on the two nonlinear parameters). With ``leakage=True`` the pole terms are multiplied by the Welch
  window's leakage factor (the expected H1 of a pole is the transform of ``e^{lambda t}`` times the window's
  normalised autocorrelation), so the fit returns the true ``zeta`` from a leakage-biased H1.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, asdict

import numpy as np

from .frf import KIND_ORDER

#: fewest frequency lines across the half-power band for a trustworthy half-power estimate [-]
MIN_HALF_POWER_LINES = 4


class CoarseResolutionWarning(UserWarning):
    """The half-power band of a mode spans fewer than MIN_HALF_POWER_LINES frequency lines."""


class NoPeakInBandWarning(UserWarning):
    """A mode's band has no resonance peak inside it: its largest ``|H|`` lies on the band's first or last line (the
    skirt of a mode outside the band)."""


@dataclass
class ModeEstimate:
    """One row of the per-mode table (paper Table 4 form)."""

    mode: int
    """mode number (1-based, in band order)"""
    f_peak: float
    """frequency of the peak line [Hz]"""
    peak: float
    """peak magnitude |H| [units of the FRF, e.g. g/N]"""
    zeta_half_power: float
    """half-power bandwidth damping ratio [-] (NaN when a half-power point lies outside the band)"""
    n_lines_half_power: float
    """width of the half-power band in frequency lines [-]"""
    f_fit: float = float("nan")
    """natural frequency of the curve fit [Hz]"""
    zeta_fit: float = float("nan")
    """damping ratio of the curve fit [-]"""
    coarse: bool = False
    """True when the half-power band spans fewer than MIN_HALF_POWER_LINES lines"""
    f_low: float = float("nan")
    """lower half-power frequency [Hz]"""
    f_high: float = float("nan")
    """upper half-power frequency [Hz]"""
    at_edge: bool = False
    """True when the band's largest ``|H|`` lies on its first or last line: no resonance peak inside the band
    (``f_peak`` and ``peak`` are then that edge line's, and no damping is read)"""

    def as_dict(self) -> dict:
        return asdict(self)


def half_power(f, H, band):
    """Peak and half-power damping of the mode in ``band``.

    Args:
        f: frequency lines [Hz], shape (n_freq,), uniform
        H: FRF of one response, shape (n_freq,) (complex or magnitude)
        band: (f_lo, f_hi) [Hz]

    Returns:
        (f_peak [Hz], peak [|H|], zeta [-], n_lines [-], f_1 [Hz], f_2 [Hz])
    """
    f = np.asarray(f, dtype=np.float64)
    mag = np.abs(np.asarray(H))
    sel = np.flatnonzero((f >= band[0]) & (f <= band[1]) & np.isfinite(mag))
    if sel.size < 3:
        raise ValueError(f"band {band} Hz holds fewer than 3 lines")
    p = sel[np.argmax(mag[sel])]
    peak = mag[p]
    f1, f2 = half_power_crossings(f, mag, p, peak / np.sqrt(2.0), sel[0], sel[-1])
    df = f[1] - f[0]
    zeta = (f2 - f1) / (2.0 * f[p])
    return float(f[p]), float(peak), float(zeta), float((f2 - f1) / df), float(f1), float(f2)


def half_power_crossings(f, mag, p, level, lo, hi):
    """Frequencies [Hz] where ``mag`` falls below ``level`` on either side of line ``p``, searching lines
    ``lo .. hi`` and interpolating linearly between lines; NaN where it does not fall below within them."""
    f1 = f2 = np.nan
    k = p
    while k > lo and mag[k] >= level:
        k -= 1
    if mag[k] < level:
        f1 = f[k] + (level - mag[k]) / (mag[k + 1] - mag[k]) * (f[k + 1] - f[k])
    k = p
    while k < hi and mag[k] >= level:
        k += 1
    if mag[k] < level:
        f2 = f[k - 1] + (mag[k - 1] - level) / (mag[k - 1] - mag[k]) * (f[k] - f[k - 1])
    return f1, f2


def window_autocorrelation(window, nperseg: int) -> np.ndarray:
    r"""Normalised autocorrelation of a Welch window, :math:`\rho_k = \sum_n w_n w_{n+k} / \sum_n w_n^2`.

    Returns:
        shape (nperseg,), lags k = 0..nperseg-1, rho_0 = 1
    """
    from scipy.signal import get_window

    w = get_window(window, nperseg)
    n_fft = 1 << int(np.ceil(np.log2(2 * nperseg)))
    W = np.fft.rfft(w, n_fft)
    r = np.fft.irfft(np.abs(W) ** 2, n_fft)[:nperseg]
    return r / r[0]


def _leakage_factor(lam, line, fs, rho):
    """Ratio of the windowed to the plain discrete transform of e^{lambda t} at the lines ``line * fs / N``.

    The windowed transform :math:`\\sum_k \\rho_k e^{\\lambda k/f_s} e^{-j 2\\pi m k/N}` on the Welch lines is
    one FFT of length N = len(rho).
    """
    n = rho.shape[0]
    zk = np.exp(lam / fs * np.arange(n))
    s_rho = np.fft.fft(rho * zk)[line % n]
    zz = np.exp(lam / fs - 2j * np.pi * line / n)
    return s_rho * (1.0 - zz)


def curve_fit(f, H, band, kind: str = "accelerance", f0=None, zeta0=None, leakage=None):
    """Least-squares fit of one mode with residual terms over ``band`` (see the module docstring).

    Args:
        f: [Hz] (n_freq,); H: complex (n_freq,)
        band: (f_lo, f_hi) [Hz]: the lines fitted
        kind: FRF kind of H (sets the power p)
        f0, zeta0: starting values (default: peak line, half-power)
        leakage: None, or (fs [Hz], nperseg, window) of the Welch estimate to undo its leakage

    Returns:
        (f_n [Hz], zeta [-])
    """
    from scipy.optimize import least_squares

    f = np.asarray(f, dtype=np.float64)
    H = np.asarray(H, dtype=np.complex128)
    sel = (f >= band[0]) & (f <= band[1]) & np.isfinite(H) & (f > 0)
    fw, Hw = f[sel], H[sel]
    if fw.size < 6:
        raise ValueError(f"curve fit: band {band} Hz holds fewer than 6 lines")
    p = KIND_ORDER[kind]
    w = 2.0 * np.pi * fw
    jw = 1j * w
    if f0 is None or zeta0 is None:
        fp, _, zh, _, _, _ = half_power(fw, Hw, (fw[0], fw[-1]))
        f0 = fp if f0 is None else f0
        zeta0 = (zh if np.isfinite(zh) and zh > 0 else 0.01) if zeta0 is None else zeta0
    rho = None
    if leakage is not None:
        fs, nperseg, window = leakage
        rho = window_autocorrelation(window, int(nperseg))
        line = np.rint(fw * nperseg / fs).astype(np.int64)
        if np.max(np.abs(line - fw * nperseg / fs)) > 1e-6:
            raise ValueError("curve fit: leakage correction needs the Welch lines k fs / nperseg")
    scale = np.max(np.abs(Hw))

    def columns(x):
        wr, zeta = 2.0 * np.pi * x[0] * f0, x[1] * zeta0
        lam = -zeta * wr + 1j * wr * np.sqrt(max(1.0 - zeta**2, 1e-12))
        a = 1.0 / (jw - lam)
        b = 1.0 / (jw - np.conj(lam))
        if rho is not None:
            a = a * _leakage_factor(lam, line, fs, rho)
            b = b * _leakage_factor(np.conj(lam), line, fs, rho)
        return np.stack([a + b, 1j * (a - b), jw ** (p - 2), jw**p], axis=1)

    y = np.concatenate([Hw.real, Hw.imag]) / scale

    def residual(x):
        A = columns(x)
        Ar = np.vstack([A.real, A.imag])
        Ar = Ar / np.linalg.norm(Ar, axis=0)  # real coefficients, columns scaled to unit norm
        coef, *_ = np.linalg.lstsq(Ar, y, rcond=None)
        return Ar @ coef - y

    sol = least_squares(residual, x0=[1.0, 1.0], bounds=([0.8, 0.05], [1.2, 20.0]), x_scale=[1e-3, 0.1],
                        xtol=1e-12, ftol=1e-12)
    return float(sol.x[0] * f0), float(sol.x[1] * zeta0)


def mode_table(f, H, bands, kind: str = "accelerance", fit: bool = True, fit_halfwidths: float = 3.0,
               leakage=None, warn: bool = True):
    """Per-mode table: peak, half-power damping, and a curve fit beside it, for one response.

    Args:
        f: [Hz] (n_freq,); H: complex (n_freq,) (one response, e.g. location 1Z)
        bands: sequence of (f_lo, f_hi) [Hz], one per mode
        kind: FRF kind of H
        fit: also run :func:`curve_fit` over ``f_peak +- fit_halfwidths`` half-power bandwidths (clipped to
            the band; at least +- 8 lines)
        leakage: passed to :func:`curve_fit`
        warn: issue :class:`CoarseResolutionWarning` for modes spanning fewer than MIN_HALF_POWER_LINES lines,
            and :class:`NoPeakInBandWarning` for a band whose largest ``|H|`` lies on its edge (the row is then
            flagged ``at_edge``, with no damping and no fit)

    Returns:
        list of :class:`ModeEstimate`
    """
    f = np.asarray(f, dtype=np.float64)
    H = np.asarray(H)
    df = f[1] - f[0]
    rows = []
    for i, band in enumerate(bands):
        fp, peak, zeta, n_lines, f1, f2 = half_power(f, H, band)
        lines = f[(f >= band[0]) & (f <= band[1])]
        if fp <= lines[0] or fp >= lines[-1]:
            if warn:
                warnings.warn(f"mode {i + 1}: no resonance peak inside its band {band[0]:g}-{band[1]:g} Hz: the "
                              f"largest |H| lies on the band's edge ({fp:.2f} Hz), the skirt of a mode outside it; "
                              "no frequency or damping is read for it", NoPeakInBandWarning, stacklevel=2)
            rows.append(ModeEstimate(mode=i + 1, f_peak=fp, peak=peak, zeta_half_power=float("nan"),
                                     n_lines_half_power=float("nan"), at_edge=True))
            continue
        coarse = bool(not np.isfinite(n_lines) or n_lines < MIN_HALF_POWER_LINES)
        if coarse and warn:
            warnings.warn(f"mode {i + 1} at {fp:.2f} Hz: the half-power band spans {n_lines:.1f} lines "
                          f"(< {MIN_HALF_POWER_LINES}); its half-power damping is coarse and leakage-biased",
                          CoarseResolutionWarning, stacklevel=2)
        row = ModeEstimate(mode=i + 1, f_peak=fp, peak=peak, zeta_half_power=zeta, n_lines_half_power=n_lines,
                           coarse=coarse, f_low=f1, f_high=f2)
        if fit and np.iscomplexobj(H):
            bw = (f2 - f1) if np.isfinite(f2 - f1) else 8 * df
            half = max(fit_halfwidths * bw, 8 * df)
            fit_band = (max(band[0], fp - half), min(band[1], fp + half))
            try:
                row.f_fit, row.zeta_fit = curve_fit(f, H, fit_band, kind=kind, f0=fp,
                                                    zeta0=zeta if np.isfinite(zeta) and zeta > 0 else None,
                                                    leakage=leakage)
            except ValueError:
                pass
        rows.append(row)
    return rows


def auto_bands(f, H, f_range=(10.0, 1000.0), prominence_db: float = 10.0, max_modes: int = 12):
    """Bands around the resonance peaks of ``|H|`` in ``f_range``, split midway between neighbouring peaks.

    Peaks are ``scipy.signal.find_peaks`` maxima of ``20 log10 |H|`` with at least ``prominence_db`` of
    prominence [dB]; each band runs from midway to the previous peak to midway to the next one (the outer
    bands stop at the same half-distance, within ``f_range``).

    Args:
        f: [Hz] (n_freq,); H: (n_freq,)

    Returns:
        list of (f_lo, f_hi) [Hz], in frequency order (at most ``max_modes``, the most prominent)
    """
    from scipy.signal import find_peaks

    f = np.asarray(f, dtype=np.float64)
    mag = np.abs(np.asarray(H))
    sel = np.flatnonzero((f >= f_range[0]) & (f <= f_range[1]) & np.isfinite(mag) & (mag > 0))
    if sel.size < 5:
        return []
    db = 20.0 * np.log10(mag[sel])
    peaks, props = find_peaks(db, prominence=prominence_db)
    if peaks.size > max_modes:
        peaks = np.sort(peaks[np.argsort(props["prominences"])[::-1][:max_modes]])
    fp = f[sel][peaks]
    bands = []
    for i, fc in enumerate(fp):
        lo = 0.5 * (fp[i - 1] + fc) if i > 0 else None
        hi = 0.5 * (fp[i + 1] + fc) if i + 1 < fp.size else None
        half = min(x for x in (fc - lo if lo else None, hi - fc if hi else None, 0.3 * fc) if x is not None)
        bands.append((max(f_range[0], lo if lo else fc - half), min(f_range[1], hi if hi else fc + half)))
    return bands


def modal_bands(f_modes, f_range=(10.0, 1000.0)):
    """Bands around known mode frequencies (e.g. the bare beam's, from a result's ``modal/omega``) in ``f_range``.

    Interior edges lie midway between neighbouring modes. The first band reaches down to half its mode's
    frequency (particles lower a mode by their added mass: the paper's heaviest bed moves mode 1 from 45.5 to
    36.0 Hz) and the last up to midway to the next mode, or 1.3 times its frequency; all clipped to ``f_range``. Unlike
    :func:`auto_bands` this needs no resonance peak, so a mode damped to a shoulder keeps its number, and noise
    peaks of a short record (low coherence) add no modes.

    Args:
        f_modes: mode frequencies [Hz], any order (modes outside ``f_range`` bound the outer bands only)

    Returns:
        list of (f_lo, f_hi) [Hz], one per mode in ``f_range``, in frequency order
    """
    fm = np.sort(np.asarray(f_modes, dtype=np.float64).ravel())
    fm = fm[np.isfinite(fm) & (fm > 0)]
    inside = fm[(fm >= f_range[0]) & (fm <= f_range[1])]
    bands = []
    for i, fc in enumerate(inside):
        below, above = fm[fm < fc], fm[fm > fc]
        lo = 0.5 * (below[-1] + fc) if below.size else 0.5 * fc
        hi = 0.5 * (above[0] + fc) if above.size else 1.3 * fc
        bands.append((max(f_range[0], lo), min(f_range[1], hi)))
    return bands
