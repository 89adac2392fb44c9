"""Excitation signals of the virtual shaker test, and the force interpolation the solver uses.

Signals are sampled on a uniform generation grid ``t_k = k / fs_gen`` [s]; the solver evaluates the force at
every Runge-Kutta stage time by **Catmull-Rom cubic interpolation** of those samples
(:func:`interpolate_catmull_rom`, the NumPy reference of the Warp kernel's ``@wp.func``).

- :func:`random_force`: band-limited Gaussian random force with a flat one-sided PSD (paper Section 3.2:
  0.02 N^2/Hz from 5 Hz to 5 kHz, 10 N RMS), synthesised in the frequency domain, seeded.
- :func:`sine_dwell`, :func:`sine_sweep`: for stepped-sine and swept-sine studies.

The generation rate :data:`DEFAULT_GENERATION_RATE` = 40 kHz is chosen so that the interpolated force is
distorted by less than 0.1 dB over the drive band (:func:`catmull_rom_response`, the interpolator's frequency
response, is -0.039 dB at 5 kHz, -0.001 dB at 2 kHz), and so that it is 8 x the 5 kS/s acquisition rate. The
images of the band (35-45 kHz and up) are attenuated by the kernel and lie far above the beam's modes and the
anti-aliasing filter of the acquisition.
"""

from __future__ import annotations

import numpy as np

#: default force generation rate [Hz]: Catmull-Rom distortion < 0.1 dB up to 5 kHz (see catmull_rom_response)
DEFAULT_GENERATION_RATE = 40000.0

#: paper's drive (Section 3.2): one-sided force PSD [N^2/Hz], band [Hz] and RMS [N]
PAPER_PSD = 0.02
PAPER_BAND = (5.0, 5000.0)
PAPER_RMS = 10.0

#: Catmull-Rom basis: f(s) = sum_m s^m sum_j CATMULL_ROM[m, j] p_j for s in [0, 1) between p_1 and p_2,
#: p_j = f[k - 1 + j], j = 0..3 [-], shape (4 powers, 4 samples)
CATMULL_ROM = 0.5 * np.array(
    [
        [0.0, 2.0, 0.0, 0.0],
        [-1.0, 0.0, 1.0, 0.0],
        [2.0, -5.0, 4.0, -1.0],
        [-1.0, 3.0, -3.0, 1.0],
    ]
)

#: linear (first-order-hold) basis in the same layout as CATMULL_ROM
LINEAR = np.array(
    [
        [0.0, 1.0, 0.0, 0.0],
        [0.0, -1.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0],
    ]
)

#: mean of the Catmull-Rom interpolant over one interval in terms of p_0..p_3 [-]
CATMULL_ROM_INTERVAL_MEAN = np.array([-1.0, 13.0, 13.0, -1.0]) / 24.0


def _check_rate(duration: float, fs: float) -> int:
    if not (duration > 0 and fs > 0):
        raise ValueError("duration and fs must be > 0")
    return int(round(duration * fs))


def random_force(duration: float, fs: float = DEFAULT_GENERATION_RATE, rms: float | None = PAPER_RMS,
                 band=PAPER_BAND, seed=0, psd: float | None = None, amplitude: str = "gaussian") -> np.ndarray:
    r"""Band-limited Gaussian random force with a flat one-sided PSD, by frequency-domain synthesis.

    The spectrum of the ``n = round(duration fs)`` samples is set on the FFT lines ``f_k = k fs / n`` inside
    ``band`` (inclusive) and zero elsewhere; the inverse real FFT gives a periodic record of period
    ``duration``. With ``amplitude="gaussian"`` the line coefficients are complex Gaussian (a stationary
    Gaussian process); with ``"flat"`` they have the exact target magnitude and random phase (a random-phase
    multisine, also Gaussian in amplitude distribution by the central limit theorem).

    .. math::
        E|X_k|^2 = \frac{S_0 f_s n}{2}, \qquad \text{one-sided PSD } S_0 \ [\mathrm{N^2/Hz}]

    Args:
        duration: record length [s]
        fs: sample rate [Hz]; default :data:`DEFAULT_GENERATION_RATE`
        rms: RMS of the record [N]; the record is scaled to it exactly (then ``S_0 = rms^2 / bandwidth``,
            0.02 N^2/Hz for 10 N over 5 Hz - 5 kHz). Ignored when ``psd`` is given.
        band: (f_low, f_high) [Hz], f_high <= fs / 2
        seed: seed of ``numpy.random.default_rng`` (or a Generator)
        psd: one-sided PSD level S_0 [N^2/Hz]; overrides ``rms`` (the RMS is then random about
            ``sqrt(S_0 * bandwidth)``)
        amplitude: "gaussian" or "flat"

    Returns:
        force samples [N], shape (n,), at ``t_k = k / fs``
    """
    n = _check_rate(duration, fs)
    f_lo, f_hi = float(band[0]), float(band[1])
    if not (0.0 <= f_lo < f_hi <= fs / 2.0 + 1e-9):
        raise ValueError(f"band {band} must satisfy 0 <= f_low < f_high <= fs/2 = {fs / 2}")
    if psd is None and (rms is None or rms < 0):
        raise ValueError("give rms >= 0 or psd >= 0")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    f = np.fft.rfftfreq(n, 1.0 / fs)
    lines = (f >= f_lo) & (f <= f_hi) & (f > 0.0)
    if n % 2 == 0:
        lines[-1] = False  # the Nyquist line of an even record is real: leave it out
    n_lines = int(lines.sum())
    if n_lines == 0:
        raise ValueError("no FFT line in the band: lengthen the record")
    level = PAPER_PSD if psd is None else float(psd)
    scale = np.sqrt(level * fs * n / 2.0)
    if amplitude == "gaussian":
        coef = (rng.standard_normal(n_lines) + 1j * rng.standard_normal(n_lines)) / np.sqrt(2.0)
    elif amplitude == "flat":
        coef = np.exp(2j * np.pi * rng.random(n_lines))
    else:
        raise ValueError("amplitude must be 'gaussian' or 'flat'")
    spectrum = np.zeros(f.shape, dtype=np.complex128)
    spectrum[lines] = scale * coef
    x = np.fft.irfft(spectrum, n)
    if psd is None:
        x *= rms / np.sqrt(np.mean(x * x))
    return x


def sine_dwell(duration: float, fs: float, frequency: float, amplitude: float = 1.0, phase: float = 0.0,
               ramp: float = 0.0) -> np.ndarray:
    """Sine at one frequency, ``amplitude sin(2 pi frequency t + phase)``, with an optional cosine ramp-in.

    Args:
        duration: record length [s]; fs: sample rate [Hz]; frequency [Hz]; amplitude [N]; phase [rad]
        ramp: length of the raised-cosine fade-in [s] (0: none), limiting the start transient

    Returns:
        force samples [N], shape (n,)
    """
    n = _check_rate(duration, fs)
    t = np.arange(n) / fs
    x = amplitude * np.sin(2.0 * np.pi * frequency * t + phase)
    if ramp > 0:
        x *= np.where(t < ramp, 0.5 - 0.5 * np.cos(np.pi * np.minimum(t / ramp, 1.0)), 1.0)
    return x


def sine_sweep(duration: float, fs: float, f_start: float, f_stop: float, amplitude: float = 1.0,
               method: str = "logarithmic") -> np.ndarray:
    """Swept sine (``scipy.signal.chirp``) from ``f_start`` to ``f_stop`` [Hz] over ``duration`` [s].

    Args:
        method: "logarithmic" (constant time per octave, the usual shaker sweep) or "linear"

    Returns:
        force samples [N], shape (n,)
    """
    from scipy.signal import chirp

    n = _check_rate(duration, fs)
    t = np.arange(n) / fs
    return amplitude * chirp(t, f0=f_start, t1=duration, f1=f_stop, method=method, phi=-90.0)


def stencil(n: int, t, fs_gen: float):
    """Interval index and fraction of times ``t`` on the grid ``k / fs_gen``, with the clamped sample indices.

    Inside the record the stencil indices ``k-1..k+2`` are clamped to ``[0, n-1]``, as the Warp kernel
    (``kernels/excitation.py``) does; outside ``[0, (n-1)/fs_gen]`` the force is zero (``inside`` is False).

    Returns:
        (idx, s, inside): idx int64 shape (len(t), 4) indices of p_0..p_3; s [-] shape (len(t),) in [0, 1);
        inside bool shape (len(t),)
    """
    u = np.asarray(t, dtype=np.float64) * fs_gen
    inside = (u >= 0.0) & (u <= n - 1)
    k = np.floor(np.clip(u, 0.0, n - 1))
    s = np.where(inside, np.clip(u, 0.0, n - 1) - k, 0.0)
    k = k.astype(np.int64)
    idx = np.clip(k[..., None] + np.arange(-1, 3), 0, n - 1)
    return idx, s, inside


def interpolate_catmull_rom(samples, fs_gen: float, t) -> np.ndarray:
    r"""Catmull-Rom cubic interpolation of uniform samples at arbitrary times (reference of the Warp kernel).

    On :math:`t \in [t_k, t_{k+1})`, :math:`s = (t - t_k) f_{gen}`, with :math:`p_j = f_{k-1+j}`:

    .. math::
        f(t) = \tfrac12\left[2p_1 + (p_2 - p_0)s + (2p_0 - 5p_1 + 4p_2 - p_3)s^2 + (3p_1 - p_0 - 3p_2 + p_3)s^3\right]

    It passes through the samples, is C1, reproduces quadratics exactly, and is an LTI filter of the sample
    sequence with the frequency response :func:`catmull_rom_response`. Stencil indices are clamped at the
    ends; outside ``[0, (n-1)/fs_gen]`` the value is zero, as in the Warp kernel.

    Args:
        samples: values at ``t_k = k / fs_gen``, shape (n,) or (..., n) (interpolated along the last axis)
        fs_gen: generation rate [Hz]
        t: times [s], any shape

    Returns:
        interpolated values, shape ``samples.shape[:-1] + t.shape``
    """
    samples = np.asarray(samples, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    idx, s, inside = stencil(samples.shape[-1], t.reshape(-1), fs_gen)
    p = samples[..., idx]  # (..., n_t, 4)
    c = p @ CATMULL_ROM.T  # (..., n_t, 4) polynomial coefficients c_0..c_3
    out = np.where(inside, c[..., 0] + s * (c[..., 1] + s * (c[..., 2] + s * c[..., 3])), 0.0)
    return out.reshape(samples.shape[:-1] + t.shape)


def catmull_rom_response(f, fs_gen: float) -> np.ndarray:
    r"""Frequency response of Catmull-Rom interpolation as a continuous-time reconstruction filter [-].

    The interpolant is :math:`f(t) = \sum_k f_k\, \kappa(t f_{gen} - k)` with the Keys kernel
    (:math:`a = -1/2`). Its Fourier transform, with :math:`x = \pi f / f_{gen}`, is

    .. math::
        K(f) = 2\int_0^2 \kappa(u)\cos(2\pi u f / f_{gen})\,du

    computed by Gauss-Legendre quadrature, exact for the piecewise-cubic kernel times a cosine to machine
    precision at the frequencies of interest (the kernel is real and even, so K is real). The in-band
    distortion of the interpolated force is ``20 log10 K(f)`` [dB]; images appear at ``m fs_gen +- f`` with
    weight ``K(m fs_gen +- f)``.

    Args:
        f: frequencies [Hz], any shape; fs_gen: generation rate [Hz]

    Returns:
        K(f) [-], same shape as f (K(0) = 1)
    """
    f = np.asarray(f, dtype=np.float64)
    # kernel on [-2, 2] in units of the sample spacing, integrated with Gauss-Legendre per unit interval
    xg, wg = np.polynomial.legendre.leggauss(16)
    nu = f.reshape(-1, 1) / fs_gen  # cycles per sample
    total = np.zeros(nu.shape[0])
    for a in range(0, 2):  # kernel is even: 2 * int_0^2 kappa(u) cos(2 pi nu u) du
        u = a + 0.5 * (xg + 1.0)
        total += 0.5 * (wg * _keys_kernel(u) * np.cos(2.0 * np.pi * nu * u)).sum(axis=1)
    return (2.0 * total).reshape(f.shape)


def _keys_kernel(u):
    """Catmull-Rom (Keys a = -1/2) interpolation kernel of |u| in sample units [-]."""
    u = np.abs(u)
    return np.where(u < 1.0, 1.5 * u**3 - 2.5 * u**2 + 1.0,
                    np.where(u < 2.0, -0.5 * u**3 + 2.5 * u**2 - 4.0 * u + 2.0, 0.0))


def interval_mean(samples, interp: str = "catmull_rom") -> np.ndarray:
    """Mean of the interpolated signal over each interval ``[t_k, t_{k+1}]`` (what a boxcar recorder sees).

    Args:
        samples: shape (..., n) at ``k / fs_gen``
        interp: "catmull_rom" or "linear"

    Returns:
        interval means, shape (..., n - 1)
    """
    samples = np.asarray(samples, dtype=np.float64)
    n = samples.shape[-1]
    if interp == "linear":
        return 0.5 * (samples[..., 1:] + samples[..., :-1])
    if interp != "catmull_rom":
        raise ValueError("interp must be 'catmull_rom' or 'linear'")
    idx = np.clip(np.arange(n - 1)[:, None] + np.arange(-1, 3), 0, n - 1)
    return samples[..., idx] @ CATMULL_ROM_INTERVAL_MEAN
