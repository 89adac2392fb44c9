r"""Updating a modal model to modal-test data (paper Section 3.3, Eqs. 25–26).

For each measured mode ``i`` the model's ``omega_i`` and ``zeta_i`` are replaced by the test values and the
generalized mass follows from the measured peak accelerance at response point ``r`` for drive ``e``:

.. math::
    |A_{re}|_i = \omega_i^2 |H_{re}|_i = \frac{|\psi_{ri}\psi_{ei}|}{2 m_i \zeta_i}
    \quad\Rightarrow\quad m_i = \frac{|\psi_{ri}\psi_{ei}|}{2\zeta_i |A_{re}|_i}

(Eq. 25; shapes ``psi`` are the model's). The model's higher modes are kept as they are (Eq. 26).

Two variants:

- :func:`naive_update`: the substitution above (what the paper does).
- :func:`processed_update`: the test's numbers carry the bias of its processing (Welch H1, Hann blocks,
  half-power damping, see :mod:`warpdamp.post.leakage`). Here ``omega_i``, ``zeta_i`` and ``m_i`` are
  iterated until the model's *expected processed* FRF gives back the test's frequency, damping and peak.
  Then a simulation processed like the test reproduces the test's bare-beam numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..post.leakage import _estimate_mode, expected_h1
from .frf import G_STANDARD, modal_residues

#: Table 2 of the paper (bare beam): test frequencies [Hz] and damping ratios [-], modes 1–4
TABLE2_FREQUENCIES_HZ = (45.6, 241.7, 575.0, 835.5)
TABLE2_ZETA = (0.014, 0.016, 0.011, 0.017)
#: Table 5 (mass ratio 0): bare-beam peak accelerance at 1Z [g/N], modes 1–3
TABLE5_BARE_PEAKS_G_PER_N = (10.8, 26.9, 35.5)
#: the test's processing: sample rate [Hz], Welch block [s], window
TEST_SAMPLE_RATE_HZ = 5000.0
TEST_BLOCK_S = 4.0
TEST_WINDOW = "hann"


def _check_lengths(frequencies_hz, zeta, peaks, n_modes):
    f = np.asarray(frequencies_hz, dtype=np.float64).reshape(-1)
    z = np.asarray(zeta, dtype=np.float64).reshape(-1)
    p = np.asarray([] if peaks is None else peaks, dtype=np.float64).reshape(-1)
    if len(f) != len(z):
        raise ValueError("update: one damping ratio per measured frequency")
    if len(p) > len(f):
        raise ValueError("update: more peaks than measured modes")
    if len(f) > n_modes:
        raise ValueError(f"update: {len(f)} measured modes but the model has {n_modes}")
    if np.any(f <= 0) or np.any(z <= 0) or np.any(p <= 0):
        raise ValueError("update: frequencies, damping ratios and peaks must be > 0")
    return f, z, p


def naive_update(model, frequencies_hz=TABLE2_FREQUENCIES_HZ, zeta=TABLE2_ZETA,
                 peaks_g_per_n=TABLE5_BARE_PEAKS_G_PER_N, response_y=0.85, drive_y=0.275):
    """Eqs. 25–26 by substitution.

    Args:
        model: :class:`~warpdamp.modal.ModalModel` whose first modes are the measured ones
        frequencies_hz: test natural frequencies [Hz], modes 1..k
        zeta: test damping ratios [-], modes 1..k
        peaks_g_per_n: test peak accelerance [g/N] at ``response_y`` for a drive at ``drive_y``, modes
            1..p with p <= k (modes without a peak keep the model's generalized mass)
        response_y, drive_y: response and drive positions [m]

    Returns:
        the updated model (shapes kept; ``omega``, ``zeta``, ``mass`` replaced for the measured modes)
    """
    f, z, p = _check_lengths(frequencies_hz, zeta, peaks_g_per_n, model.n_modes)
    omega, zz, mass = model.omega.copy(), model.zeta.copy(), model.mass.copy()
    k = len(f)
    omega[:k] = 2.0 * np.pi * f
    zz[:k] = z
    if len(p):
        # |psi_r psi_e| / m of the model, times m gives |psi_r psi_e| in the model's shape scaling
        prod = np.abs(modal_residues(model, response_y, drive_y)[0, 0]) * model.mass
        if np.any(prod[: len(p)] == 0):
            raise ValueError("update: a measured mode has a node at the response or drive point")
        mass[: len(p)] = prod[: len(p)] / (2.0 * z[: len(p)] * p * G_STANDARD)
    return model.with_modal_parameters(omega=omega, zeta=zz, mass=mass)


def processed_modal_parameters(model, frequencies_hz, response_y=0.85, drive_y=0.275,
                               fs=TEST_SAMPLE_RATE_HZ, block_s=TEST_BLOCK_S, window=TEST_WINDOW):
    """Frequencies [Hz], peaks [g/N] and half-power damping [-] that the test's processing would read from
    the model's accelerance (expected Welch H1, :func:`~warpdamp.post.leakage.expected_h1`), for the modes
    near ``frequencies_hz``; each of shape (len(frequencies_hz),)."""
    nperseg = int(round(block_s * fs))
    f, H = expected_h1(model, response_y, drive_y, fs, nperseg, kind="accelerance", window=window)
    out = np.array([_estimate_mode(f, H, fg) for fg in np.atleast_1d(frequencies_hz)])
    return out[:, 0], out[:, 1] / G_STANDARD, out[:, 2]


@dataclass
class UpdateReport:
    """What :func:`processed_update` did."""

    iterations: int
    """fixed-point iterations run [-]"""
    max_error: float
    """largest relative mismatch of processed f, zeta, peak against the test at the end [-]"""
    frequencies_hz: np.ndarray
    """processed frequencies of the updated model [Hz]"""
    zeta: np.ndarray
    """processed half-power damping of the updated model [-]"""
    peaks_g_per_n: np.ndarray
    """processed peaks of the updated model [g/N] (modes with a test peak)"""


def processed_update(model, frequencies_hz=TABLE2_FREQUENCIES_HZ, zeta=TABLE2_ZETA,
                     peaks_g_per_n=TABLE5_BARE_PEAKS_G_PER_N, response_y=0.85, drive_y=0.275,
                     fs=TEST_SAMPLE_RATE_HZ, block_s=TEST_BLOCK_S, window=TEST_WINDOW,
                     rtol=1e-4, max_iter=30):
    """Eqs. 25–26 with the processing bias accounted for (module docstring).

    Starting from :func:`naive_update`, the model's ``omega_i``, ``zeta_i`` and ``m_i`` of the measured modes
    are corrected by the ratios test / processed until the processed model (expected Welch H1 with
    ``block_s`` blocks at ``fs`` and ``window``, peak picking and half-power damping) gives the test's
    numbers within ``rtol``. Arguments as :func:`naive_update`, plus the processing.

    Returns:
        ``(model, report)``: the updated model and an :class:`UpdateReport`
    """
    f_t, z_t, p_t = _check_lengths(frequencies_hz, zeta, peaks_g_per_n, model.n_modes)
    m = naive_update(model, f_t, z_t, p_t, response_y, drive_y)
    k, kp = len(f_t), len(p_t)
    err = np.inf
    for it in range(1, max_iter + 1):
        f_p, pk_p, z_p = processed_modal_parameters(m, f_t, response_y, drive_y, fs, block_s, window)
        errs = np.concatenate([f_p / f_t - 1.0, z_p / z_t - 1.0, pk_p[:kp] / p_t - 1.0])
        err = float(np.max(np.abs(errs)))
        if err < rtol:
            break
        omega, zz, mass = m.omega.copy(), m.zeta.copy(), m.mass.copy()
        omega[:k] *= f_t / f_p
        zz[:k] *= z_t / z_p
        mass[:kp] *= pk_p[:kp] / p_t
        m = m.with_modal_parameters(omega=omega, zeta=zz, mass=mass)
    else:
        f_p, pk_p, z_p = processed_modal_parameters(m, f_t, response_y, drive_y, fs, block_s, window)
    return m, UpdateReport(it, err, f_p, z_p, pk_p[:kp])
