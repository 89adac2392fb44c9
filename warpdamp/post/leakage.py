r"""Expected value of a Welch H1 estimate: the processing (leakage) bias of a windowed FRF.

With a stationary white force input and Welch averaging of blocks of ``N = nperseg`` samples weighted by a
window ``w``, the expectation of H1 = S_fa / S_ff is (ratio of the expectations, i.e. many averages)

.. math::
    E[H_1(f_k)] = \sum_{\tau=-(N-1)}^{N-1} h[\tau]\, r(\tau)\, e^{-j 2\pi f_k \tau / f_s},\qquad
    r(\tau) = \frac{\sum_n w[n]\,w[n+\tau]}{\sum_n w[n]^2},

where ``h`` is the sampled impulse response from force to response. Equivalently the true FRF is convolved
with the spectral window :math:`|W(f)|^2/\sum w^2`. A lightly damped mode whose half-power band spans only a
few frequency lines is broadened: its half-power damping reads high and its peak low.

The accelerance impulse response holds a delta at ``tau = 0`` (the direct term ``sum_i psi_ri psi_ei / m_i``
of a truncated modal sum); ``r(0) = 1`` leaves it untouched, and the frequency-domain path below keeps it as
the constant part of ``H``.

Two discretizations of a continuous modal model are offered:

- ``"bandlimited"`` (default): ``h`` is the sequence whose DTFT equals the continuous FRF below Nyquist,
  as for continuous signals acquired through ideal anti-alias filters (a modal test). Computed from the
  FRF on a fine frequency grid; also the path taken for any callable ``H(f)``.
- ``"zoh"``: the exact impulse response of the modal equations driven by a force held constant over each
  sample (zero-order hold), as in a time-stepped simulation with a sampled force.

This module also holds a small private peak-picking / half-power estimator used by model updating
(:mod:`warpdamp.beam.update`); ``warpdamp.post.modal_params`` is the project's general one and the two can
be unified later.
"""

from __future__ import annotations

import numpy as np

from .modal_params import half_power_crossings

_POWERS = {"receptance": 0, "mobility": 1, "accelerance": 2}


def lag_window(nperseg: int, window="hann") -> np.ndarray:
    """Normalised window autocorrelation ``r(tau)`` for ``tau = 0 .. nperseg-1`` [-], ``r(0) = 1``.

    The window is ``scipy.signal.get_window(window, nperseg)`` (periodic Hann by default), the one
    ``scipy.signal.welch`` / ``csd`` use.
    """
    from scipy.signal import get_window

    w = np.asarray(get_window(window, nperseg), dtype=np.float64)
    n = len(w)
    W = np.fft.rfft(w, 2 * n)
    ac = np.fft.irfft(np.abs(W) ** 2, 2 * n)[:n]
    return ac / ac[0]


def _zoh_impulse_response(model, response_y, drive_y, fs, n, power):
    """Exact ZOH impulse response h[0..n-1], shape (n_resp, n_drive, n) [response unit / N]."""
    T = 1.0 / fs
    pr = model.shape(np.atleast_1d(response_y))
    pe = model.shape(np.atleast_1d(drive_y))
    res = pr[:, None, :] * pe[None, :, :] / model.mass[None, None, :]  # [1/kg], (r, e, m)
    om, ze = model.omega, model.zeta
    if np.any(np.isclose(ze, 1.0)):
        raise ValueError("expected_h1: critically damped modes (zeta = 1) are not supported")
    sq = np.sqrt((ze**2 - 1.0).astype(complex))
    lam1 = om * (-ze + sq)  # poles [1/s], shape (m,)
    lam2 = om * (-ze - sq)
    h = np.zeros(res.shape[:2] + (n,))
    k = np.arange(n - 1)
    per_mode = np.zeros((len(om), n))
    for lam, other in ((lam1, lam2), (lam2, lam1)):
        c = lam**power / (lam - other)  # residue of s^p / ((s - lam1)(s - lam2)) at lam
        zoh = (np.exp(lam * T) - 1.0) / lam  # ZOH integral over one sample [s]
        per_mode[:, 1:] += np.real((c * zoh)[:, None] * np.exp(np.outer(lam * T, k)))
    if power == 2:
        per_mode[:, 0] += 1.0  # direct term of s^2 / (s^2 + 2 zeta omega s + omega^2)
    h[:] = np.einsum("rem,mn->ren", res, per_mode)
    return h


def expected_h1(model_or_callable, response_y, drive_y, fs: float, nperseg: int, kind: str = "accelerance",
                window="hann", discretization: str = "bandlimited", oversample: int = 8):
    """Expectation of the Welch H1 estimate of a modal model (module docstring).

    Args:
        model_or_callable: a :class:`~warpdamp.modal.ModalModel`, or a callable ``H(f)`` returning the
            continuous FRF at frequencies ``f`` [Hz] (then ``response_y``, ``drive_y`` and ``kind`` are unused)
        response_y: response position(s) [m], scalar or shape (n_resp,)
        drive_y: drive position(s) [m], scalar or shape (n_drive,)
        fs: sample rate [Hz]
        nperseg: samples per Welch block [-] (4 s at 5 kHz: 20000)
        kind: "receptance" [m/N], "mobility" [(m/s)/N] or "accelerance" [(m/s^2)/N]
        window: window name or tuple for ``scipy.signal.get_window``
        discretization: "bandlimited" or "zoh" (models only)
        oversample: fine-grid factor of the bandlimited path [-]; the impulse response must decay within
            ``oversample * nperseg / fs`` seconds

    Returns:
        ``(f, H)``: rfft frequencies of ``nperseg`` at ``fs`` [Hz], shape (nperseg // 2 + 1,), and the
        expected H1, shape (n_resp, n_drive, n_freq), or (n_freq,) for scalar positions or a callable
    """
    n = int(nperseg)
    if n < 2 or fs <= 0:
        raise ValueError("expected_h1: nperseg must be >= 2 and fs > 0")
    r = lag_window(n, window)
    f = np.fft.rfftfreq(n, 1.0 / fs)
    scalar = callable(model_or_callable) and not hasattr(model_or_callable, "omega")
    scalar = scalar or (np.ndim(response_y) == 0 and np.ndim(drive_y) == 0)
    if discretization == "zoh":
        if not hasattr(model_or_callable, "omega"):
            raise ValueError("expected_h1: discretization 'zoh' needs a modal model")
        h = _zoh_impulse_response(model_or_callable, response_y, drive_y, fs, n, _POWERS[kind])
        H = np.fft.rfft(h * r, axis=-1)
    elif discretization == "bandlimited":
        m_fft = int(oversample) * n
        f_fine = np.fft.rfftfreq(m_fft, 1.0 / fs)
        if hasattr(model_or_callable, "omega"):
            from ..beam.frf import modal_frf

            Hf = modal_frf(model_or_callable, f_fine, np.atleast_1d(response_y), np.atleast_1d(drive_y), kind)
        else:
            Hf = np.asarray(model_or_callable(f_fine), dtype=complex)[None, None, :]
        hp = np.fft.irfft(Hf, m_fft, axis=-1)  # periodic impulse response, lags 0..m_fft-1
        tau = np.arange(1, n)
        a = hp[..., :n] * r  # lags 0 .. n-1
        # lag -tau sits at hp[m_fft - tau]; modulo n it adds to index n - tau of the length-n sum
        a[..., n - tau] += hp[..., m_fft - tau] * r[tau]
        H = np.fft.rfft(a, axis=-1)
    else:
        raise ValueError(f"expected_h1: unknown discretization {discretization!r}")
    if scalar:
        H = H[0, 0]
    return f, H


# --- a small peak / half-power estimator (private; see module docstring) --------------------------------


def _estimate_mode(f, H, f_guess, search=0.1):
    """Peak frequency [Hz], peak magnitude and half-power damping [-] of the mode nearest ``f_guess``.

    The maximum of ``|H|`` within ``f_guess * (1 +- search)`` is refined by a parabola through the three
    lines around it (frequency and magnitude); the half-power frequencies are where ``|H|`` crosses
    ``peak / sqrt(2)``, linearly interpolated between lines; ``zeta = (f2 - f1) / (2 f_peak)``.
    """
    f = np.asarray(f, dtype=np.float64)
    a = np.abs(np.asarray(H))
    sel = np.flatnonzero((f >= f_guess * (1 - search)) & (f <= f_guess * (1 + search)))
    if len(sel) < 3:
        raise ValueError(f"too few frequency lines near {f_guess} Hz")
    k = sel[np.argmax(a[sel])]
    if k == 0 or k == len(f) - 1:
        raise ValueError(f"no peak inside the frequency range near {f_guess} Hz")
    ym, y0, yp = a[k - 1], a[k], a[k + 1]
    den = ym - 2 * y0 + yp
    delta = 0.5 * (ym - yp) / den if den != 0 else 0.0
    df = f[1] - f[0]
    f_peak = f[k] + delta * df
    peak = y0 - 0.25 * (ym - yp) * delta
    f1, f2 = half_power_crossings(f, a, k, peak / np.sqrt(2.0), 0, len(a) - 1)
    if not (np.isfinite(f1) and np.isfinite(f2)):
        raise ValueError(f"half-power points of the mode near {f_guess} Hz are outside the range")
    return f_peak, peak, (f2 - f1) / (2.0 * f_peak)


def half_power_damping(f, H, f_guess):
    """Half-power damping ratio [-] of the mode nearest ``f_guess`` [Hz] in an FRF ``H`` on lines ``f`` [Hz]."""
    return _estimate_mode(f, H, f_guess)[2]
