r"""Virtual data acquisition: what a real front end (LMS SCADAS, paper Section 3.2: 5 kS/s) records.

The solver records at a high internal rate ``fs_in`` (e.g. 40 or 50 kHz) the sensor **velocities** at the
interval ends and the **interval mean** of the force. The acceleration over an interval is then formed
exactly as its boxcar mean,

.. math::
    \bar a_k = \frac{1}{T}\int_{t_k}^{t_{k+1}} \ddot w\,dt = \frac{v_{k+1} - v_k}{T},\qquad T = 1/f_{s,in},

so force and acceleration pass through the same boxcar (a ``sinc(f T)`` response and a delay of ``T/2``,
which cancel in any FRF ratio), both attributed to the interval mid-times :math:`t_k + T/2`.
:func:`acquire` then applies a linear-phase FIR anti-aliasing filter and resamples to ``fs_out`` (rational
ratio, ``scipy.signal.resample_poly``), and drops the settling phase. The filter is symmetric and its delay is
compensated, so the channels are zero-phase w.r.t. the input time base: an FRF is not affected, and the
time axis stays honest. Its passband ends at ``fs_out / 2.56`` (the alias-free bandwidth of commercial
analysers: 1953 Hz at 5 kS/s) and its stopband (>= 100 dB) starts at ``fs_out / 2``.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

#: ratio of sample rate to alias-free bandwidth of commercial analysers [-]
ALIAS_FREE_RATIO = 2.56
#: stopband attenuation of the anti-aliasing filter [dB]
STOPBAND_DB = 100.0


@dataclass
class Acquisition:
    """Channels after anti-aliasing, resampling and settling removal."""

    t: np.ndarray
    """sample times [s], shape (n,)"""
    data: np.ndarray
    """channels, shape (..., n), units of the input"""
    fs: float
    """sample rate [Hz]"""


def boxcar_acceleration(v, fs: float) -> np.ndarray:
    """Exact interval-mean acceleration ``(v[k+1] - v[k]) fs`` from velocities at the interval ends.

    Args:
        v: velocities [m/s], shape (..., n), at ``t_k = t_0 + k / fs``
        fs: rate of ``v`` [Hz]

    Returns:
        mean acceleration over each interval [m/s^2], shape (..., n - 1), at mid-times ``t_k + 1/(2 fs)``
    """
    v = np.asarray(v, dtype=np.float64)
    return np.diff(v, axis=-1) * float(fs)


def boxcar_mean(x) -> np.ndarray:
    """Interval mean of a signal known at the interval ends, by the trapezoid rule (for a linear signal).

    For the solver's Catmull-Rom force use :func:`warpdamp.drive.interval_mean`, which is exact.

    Args:
        x: shape (..., n)

    Returns:
        shape (..., n - 1)
    """
    x = np.asarray(x, dtype=np.float64)
    return 0.5 * (x[..., 1:] + x[..., :-1])


def _rational(fs_in: float, fs_out: float):
    ratio = Fraction(fs_out / fs_in).limit_denominator(10000)
    if abs(float(ratio) * fs_in - fs_out) > 1e-9 * fs_out:
        raise ValueError(f"acquire: fs_out / fs_in = {fs_out}/{fs_in} is not a simple rational number")
    return ratio.numerator, ratio.denominator


def anti_alias_filter(fs_in: float, fs_out: float, passband: float | None = None):
    """Linear-phase low-pass FIR for resampling ``fs_in -> fs_out`` (``up/down`` rational).

    Kaiser-window design (``scipy.signal.kaiserord`` / ``firwin``) at the intermediate rate ``up * fs_in``:
    passband to ``passband`` (default ``fs_out / 2.56``), >= :data:`STOPBAND_DB` dB from ``fs_out / 2``
    (or from the input Nyquist frequency if it is lower).

    Returns:
        (taps, up, down): taps shape (odd,), gain 1 at DC
    """
    from scipy.signal import firwin, kaiserord

    up, down = _rational(fs_in, fs_out)
    f_pass = fs_out / ALIAS_FREE_RATIO if passband is None else float(passband)
    f_stop = min(fs_out, fs_in) / 2.0
    if not 0 < f_pass < f_stop:
        raise ValueError(f"acquire: passband {f_pass} Hz must lie below {f_stop} Hz")
    fs_mid = up * fs_in
    numtaps, beta = kaiserord(STOPBAND_DB, (f_stop - f_pass) / (fs_mid / 2.0))
    numtaps |= 1  # odd: symmetric about a sample, integer delay
    taps = firwin(numtaps, 0.5 * (f_pass + f_stop), window=("kaiser", beta), fs=fs_mid)
    return taps, up, down


def acquire(t, channels, fs_in: float, fs_out: float = 5000.0, settle_time: float = 0.0,
            passband: float | None = None, trim: bool = True) -> Acquisition:
    """Anti-alias filter, resample to ``fs_out`` and drop the settling phase.

    Args:
        t: input sample times [s], shape (n,), uniform at ``fs_in`` (only ``t[0]`` is used)
        channels: shape (..., n), e.g. (n_cases, n_channels, n)
        fs_in: input rate [Hz]
        fs_out: output rate [Hz] (paper: 5000)
        settle_time: initial length to drop [s], measured from ``t[0]``
        passband: passband edge [Hz], default ``fs_out / 2.56``
        trim: also drop the output samples within one filter half-length of either record end, where the
            filter window runs past the record (the start is usually inside ``settle_time`` anyway)

    Returns:
        :class:`Acquisition` with ``t = t[0] + j / fs_out`` for the kept ``j``
    """
    from scipy.signal import resample_poly

    channels = np.asarray(channels, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    if channels.shape[-1] != t.shape[-1]:
        raise ValueError("acquire: channels and t must have the same length")
    taps, up, down = anti_alias_filter(fs_in, fs_out, passband)
    y = resample_poly(channels, up, down, axis=-1, window=taps)
    n_out = y.shape[-1]
    j = np.arange(n_out)
    keep = j / fs_out >= settle_time - 1e-12
    if trim:
        edge = int(np.ceil((len(taps) // 2) / down))  # half-length in output samples
        keep &= (j >= edge) & (j < n_out - edge)
        # the last kept output sample must lie within the input record
        keep &= j * down <= (t.shape[-1] - 1) * up
    return Acquisition(t=t[0] + j[keep] / fs_out, data=y[..., keep], fs=float(fs_out))


def acquisition_from_record(record, fs_out: float, discard_time: float) -> Acquisition | None:
    """The virtual test's acquisition from a result's ``/record`` group (an ``h5py.Group``): the interval-mean
    acceleration [m/s^2] (n_cases, n_sensors, n) and force [N] (n_cases, n) at the record rate (the differences
    of the recorded sensor velocity and drive impulse over each sample interval), anti-aliased and resampled to
    ``fs_out`` [Hz] by :func:`acquire`, the first ``discard_time`` [s] dropped. ``data[:, 0]`` is the force,
    ``data[:, 1:]`` the accelerations. None when the record holds fewer than 3 samples; ValueError from
    :func:`acquire` when it is too short for the filter."""
    fs_rec = float(record.attrs["sample_rate"])
    t = record["time"][()]
    if len(t) < 3:
        return None
    acc = np.diff(record["sensor_velocity"][()], axis=-1) * fs_rec
    force = np.diff(record["drive_impulse"][()], axis=-1) * fs_rec
    stacked = np.concatenate([force[:, None, :], acc], axis=1)
    return acquire(t[:-1] + 0.5 / fs_rec, stacked, fs_rec, fs_out, settle_time=discard_time)
