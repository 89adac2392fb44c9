r"""Exact response of a linear modal model to a sampled force: the bare-beam fast path.

A beam without particles is a set of uncoupled modes (paper Eq. 7 with no particle load),

.. math::
    \ddot q_i + 2\zeta_i\omega_i\dot q_i + \omega_i^2 q_i = g_i f(t), \qquad g_i = \psi_i(y_e)/m_i,

driven by the force ``f(t)`` that the solver sees: the Catmull-Rom interpolant of the samples
(:func:`warpdamp.drive.interpolate_catmull_rom`) or their linear interpolant. Each mode is integrated
*exactly* for that piecewise-cubic force: with :math:`\lambda_i = -\zeta_i\omega_i + j\omega_{d,i}` and the
complex coordinate :math:`z_i' = \lambda_i z_i + g_i f(t)`, :math:`z_i(0) = 0`,

.. math::
    q_i = \mathrm{Im}(z_i)/\omega_{d,i},\quad \dot q_i = \mathrm{Im}(\lambda_i z_i)/\omega_{d,i},\quad
    z_{i,k+1} = e^{\lambda_i h} z_{i,k} + g_i h \sum_{m=0}^{3} c_{m,k} E_m(\lambda_i h),\quad
    E_m(\mu) = \int_0^1 e^{\mu(1-s)} s^m\,ds,

where :math:`c_{m,k}` are the interval's polynomial coefficients. The recursion is a first-order complex IIR
filter (``scipy.signal.lfilter``) per mode, so 40 s at 40 kHz takes well under a second on a CPU core; the only
error is float64 round-off. The beam starts at rest (``q = q' = 0`` at ``t = 0``); modes must be underdamped
(``zeta < 1``).
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np

from .drive import CATMULL_ROM, LINEAR, interpolate_catmull_rom, stencil

#: 3-point Gauss-Legendre nodes (fractions of an interval) and weights (summing to 1): the energy ledgers' quadrature
#: of an interval on a mode's exact trajectory (the bare beam's here, the subcycled close's in
#: :func:`warpdamp.solver.ledger_quadrature`)
GAUSS3 = ((0.5 - np.sqrt(0.15), 5.0 / 18.0), (0.5, 8.0 / 18.0), (0.5 + np.sqrt(0.15), 5.0 / 18.0))

_BASES = {"catmull_rom": CATMULL_ROM, "linear": LINEAR}


@dataclass
class ModalResponse:
    """Response of a linear modal model; ``...`` is the leading (case) shape of the force."""

    t: np.ndarray
    """output times [s], shape (n_t,)"""
    q: np.ndarray
    """modal coordinates [m] (for dimensionless shapes), shape (..., n_modes, n_t)"""
    qd: np.ndarray
    """modal velocities [m/s], shape (..., n_modes, n_t)"""
    qdd: np.ndarray
    """modal accelerations [m/s^2], shape (..., n_modes, n_t)"""
    y: np.ndarray
    """sensor positions along the beam [m], shape (n_y,)"""
    displacement: np.ndarray
    """sensor displacements w(y, t) [m], shape (..., n_y, n_t)"""
    velocity: np.ndarray
    """sensor velocities [m/s], shape (..., n_y, n_t)"""
    acceleration: np.ndarray
    """sensor accelerations [m/s^2], shape (..., n_y, n_t)"""
    force: np.ndarray
    """force at the output times [N], shape (..., n_t)"""


def exp_integrals(mu, m_max: int = 3) -> np.ndarray:
    r""":math:`E_m(\mu) = \int_0^1 e^{\mu(1-s)} s^m ds` for m = 0..m_max, stable for small and large |mu|.

    Small :math:`|\mu| < 1/2`: the series :math:`\sum_n \mu^n m!/(m+n+1)!`; otherwise the recurrence
    :math:`E_0 = (e^\mu - 1)/\mu`, :math:`E_m = (m E_{m-1} - 1)/\mu`.

    Args:
        mu: complex, any shape

    Returns:
        shape ``(m_max + 1,) + mu.shape``
    """
    mu = np.asarray(mu, dtype=np.complex128)
    out = np.empty((m_max + 1,) + mu.shape, dtype=np.complex128)
    small = np.abs(mu) < 0.5
    mu_s = np.where(small, mu, 0.0)
    mu_l = np.where(small, 1.0, mu)
    for m in range(m_max + 1):
        acc = np.zeros(mu.shape, dtype=np.complex128)
        term = np.full(mu.shape, factorial(m) / factorial(m + 1), dtype=np.complex128)
        for n in range(24):
            acc += term
            term = term * mu_s / (m + n + 2)
        out[m] = acc
    e = np.expm1(mu_l) / mu_l
    rec = [e]
    for m in range(1, m_max + 1):
        e = (m * e - 1.0) / mu_l
        rec.append(e)
    for m in range(m_max + 1):
        out[m] = np.where(small, out[m], rec[m])
    return out


def _poles(model):
    omega = np.asarray(model.omega, dtype=np.float64)
    zeta = np.asarray(model.zeta, dtype=np.float64)
    if np.any(zeta >= 1.0):
        raise ValueError("modal_response: modes must be underdamped (zeta < 1)")
    wd = omega * np.sqrt(1.0 - zeta**2)
    return -zeta * omega + 1j * wd, wd


def modal_response(model, drive_y: float, force, fs: float, y_out, t_out=None,
                   interp: str = "catmull_rom") -> ModalResponse:
    """Exact response of ``model`` to the interpolated force applied at ``drive_y``, from rest at t = 0.

    Args:
        model: :class:`warpdamp.modal.ModalModel` (omega, zeta, mass, shape(y))
        drive_y: drive point along the beam [m]
        force: force samples at ``t_k = k / fs`` [N], shape (..., n); leading dims are independent cases
        fs: sample rate of ``force`` [Hz]
        y_out: sensor positions [m], shape (n_y,)
        t_out: output times [s] (any; beyond the record the force is zero, as in the Warp kernel, and the
            modes decay freely); default: the sample times ``k / fs``
        interp: "catmull_rom" (the solver's force, default) or "linear" (first-order hold)

    Returns:
        :class:`ModalResponse`
    """
    if interp not in _BASES:
        raise ValueError(f"interp must be one of {sorted(_BASES)}")
    basis = _BASES[interp]
    force = np.asarray(force, dtype=np.float64)
    n = force.shape[-1]
    if n < 2:
        raise ValueError("modal_response: need at least 2 force samples")
    h = 1.0 / float(fs)
    lam, wd = _poles(model)
    g = model.shape(np.atleast_1d(float(drive_y)))[0] / model.mass  # (n_modes,)
    mu = lam * h
    E = exp_integrals(mu)  # (4, n_modes)
    beta = g[:, None] * h * (E.T @ basis)  # (n_modes, 4): weight of p_0..p_3
    idx = np.clip(np.arange(n - 1)[:, None] + np.arange(-1, 3), 0, n - 1)  # (n-1, 4)
    p = force[..., idx]  # (..., n-1, 4)
    u = np.einsum("...kj,ij->...ik", p, beta)  # (..., n_modes, n-1)
    from scipy.signal import lfilter

    z = np.zeros(force.shape[:-1] + (lam.shape[0], n), dtype=np.complex128)
    for i in range(lam.shape[0]):
        z[..., i, 1:] = lfilter([1.0], [1.0, -np.exp(mu[i])], u[..., i, :], axis=-1)

    if t_out is None:
        t = np.arange(n) * h
        f_t = force
        zt = z
    else:
        t = np.asarray(t_out, dtype=np.float64).reshape(-1)
        sidx, s, inside = stencil(n, t, fs)
        k = sidx[:, 1]
        c = force[..., sidx] @ basis.T  # (..., n_t, 4)
        # beyond the record the force is zero: free decay from the last sample
        delta = np.where(inside, s * h, np.maximum(t - (n - 1) * h, 0.0))
        # the weights of each distinct fraction once (output grids commensurate with fs have few; one fraction,
        # as at the intervals' quadrature nodes, needs no (4, n_modes, n_t) array)
        s_unique, s_at = np.unique(s, return_inverse=True)
        Ed = exp_integrals(lam[:, None] * (s_unique * h)[None, :])  # (4, n_modes, n_unique)
        powers = s_unique[None, :] ** np.arange(1, 5)[:, None]  # (4, n_unique): sigma^(m+1)
        w = Ed * powers[:, None, :] * h  # (4, n_modes, n_unique)
        if len(s_unique) == 1:
            forced = np.einsum("...tm,mi->...it", c, w[..., 0])
        else:
            forced = np.einsum("...tm,mit->...it", c, w[..., s_at.reshape(-1)])
        forced = np.where(inside, forced * g[:, None], 0.0)
        zt = np.exp(lam[:, None] * delta[None, :]) * z[..., k] + forced
        zt = np.where(t < 0.0, 0.0, zt)  # at rest before t = 0
        f_t = interpolate_catmull_rom(force, fs, t) if interp == "catmull_rom" else _interp_linear(force, fs, t)

    q = zt.imag / wd[:, None]
    qd = (lam[:, None] * zt).imag / wd[:, None]
    omega = model.omega[:, None]
    qdd = g[:, None] * f_t[..., None, :] - 2.0 * model.zeta[:, None] * omega * qd - omega**2 * q
    y_out = np.atleast_1d(np.asarray(y_out, dtype=np.float64))
    psi = model.shape(y_out)  # (n_y, n_modes)
    return ModalResponse(t=t, q=q, qd=qd, qdd=qdd, y=y_out, displacement=psi @ q, velocity=psi @ qd,
                         acceleration=psi @ qdd, force=f_t)


def _interp_linear(samples, fs, t):
    idx, s, inside = stencil(samples.shape[-1], t, fs)
    return np.where(inside, samples[..., idx[:, 1]] * (1.0 - s) + samples[..., idx[:, 2]] * s, 0.0)
