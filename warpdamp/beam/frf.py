r"""Analytic FRF of a modal model (paper Eq. 24): receptance, mobility, accelerance.

.. math::
    H^{rec}_{re}(\omega) = \sum_i \frac{\psi_i(y_r)\,\psi_i(y_e)}{m_i(\omega_i^2 - \omega^2 + 2j\zeta_i\omega_i\omega)},
    \qquad H^{mob} = j\omega H^{rec},\qquad H^{acc} = -\omega^2 H^{rec}

(viscous modal damping, the form of Eq. 2; the paper prints ``2 j xi_i omega_i^2`` in Eq. 24, which is the
same at resonance). Units: receptance [m/N], mobility [(m/s)/N], accelerance [(m/s^2)/N] for ``psi``
dimensionless and ``m`` in kg (or ``psi`` in kg^-1/2 with ``m = 1``).
"""

from __future__ import annotations

import numpy as np

#: standard gravity [m/s^2], for FRFs in g/N
G_STANDARD = 9.80665

KINDS = ("receptance", "mobility", "accelerance")


def _power(kind: str) -> int:
    try:
        return KINDS.index(kind)
    except ValueError:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}") from None


def modal_residues(model, response_y, drive_y) -> np.ndarray:
    """``psi_i(y_r) psi_i(y_e) / m_i`` [1/kg], shape (n_resp, n_drive, n_modes)."""
    pr = model.shape(np.atleast_1d(response_y))
    pe = model.shape(np.atleast_1d(drive_y))
    return pr[:, None, :] * pe[None, :, :] / model.mass[None, None, :]


def modal_frf(model, f, response_y, drive_y, kind: str = "accelerance") -> np.ndarray:
    """Eq. 24 FRF at frequencies ``f`` [Hz].

    Args:
        model: a :class:`~warpdamp.modal.ModalModel`
        f: frequencies [Hz], shape (n_freq,)
        response_y: response positions [m], scalar or shape (n_resp,)
        drive_y: drive positions [m], scalar or shape (n_drive,)
        kind: "receptance", "mobility" or "accelerance"

    Returns:
        complex FRF, shape (n_resp, n_drive, n_freq); (n_freq,) when both positions are scalars
    """
    p = _power(kind)
    w = 2.0 * np.pi * np.atleast_1d(np.asarray(f, dtype=np.float64))
    res = modal_residues(model, response_y, drive_y)
    om, ze = model.omega, model.zeta
    den = om[:, None] ** 2 - w[None, :] ** 2 + 2j * ze[:, None] * om[:, None] * w[None, :]
    H = np.einsum("rem,mf->ref", res, 1.0 / den) * (1j * w[None, None, :]) ** p
    if np.ndim(response_y) == 0 and np.ndim(drive_y) == 0:
        return H[0, 0]
    return H


def peak_accelerance(model, response_y, drive_y) -> np.ndarray:
    r"""Single-mode peak accelerance of each mode (Eq. 25 times :math:`\omega_i^2`) [(m/s^2)/N]:
    :math:`|\psi_{ri}\psi_{ei}| / (2 m_i \zeta_i)`, shape (n_modes,)."""
    res = modal_residues(model, response_y, drive_y)[0, 0]
    return np.abs(res) / (2.0 * model.zeta)
