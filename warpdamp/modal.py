"""Modal data of a beam: the interface between beam models and the coupled solver.

A :class:`ModalModel` holds, for ``n_modes`` bending modes of a beam along ``y`` that bends in ``z``:

- ``omega`` natural circular frequencies [rad/s], shape ``(n_modes,)``
- ``zeta`` viscous modal damping ratios [-], shape ``(n_modes,)``
- ``mass`` generalized masses ``m_i = int rho A psi_i^2 dy`` [kg], shape ``(n_modes,)``
- ``shape(y)`` mode shapes ``psi_i(y)`` [-], shape ``(len(y), n_modes)``
- ``slope(y)`` slopes ``d psi_i / dy`` [1/m], shape ``(len(y), n_modes)``

The physical deflection is ``w(y, t) = sum_i psi_i(y) q_i(t)`` (paper Eq. 2) with ``q_i`` in metres when
``psi`` is dimensionless. Mass-normalised shapes are the special case ``mass == 1`` with ``psi`` in
``kg^-1/2``; both conventions are accepted, the solver only uses ``psi / m`` and ``psi``.

Concrete models: :class:`EulerBernoulliCantilever` (analytic, the default so the solver runs on its own)
and :class:`TabulatedModalModel` (shapes given at points, e.g. from an FE code or a modal test).
"""

from __future__ import annotations

import numpy as np

#: Roots of ``1 + cos(x) cosh(x) = 0``: the cantilever eigenvalues ``beta_n L``.
_CANTILEVER_ROOTS_HEAD = (1.8751040687119611, 4.6940911329741746, 7.8547574382376126, 10.995540734875467)


def cantilever_roots(n_modes: int) -> np.ndarray:
    """First ``n_modes`` roots ``beta_n L`` of the clamped-free characteristic equation [-]."""
    from scipy.optimize import brentq

    roots = []
    for n in range(1, n_modes + 1):
        if n <= len(_CANTILEVER_ROOTS_HEAD):
            guess = _CANTILEVER_ROOTS_HEAD[n - 1]
        else:
            guess = (n - 0.5) * np.pi
        # cos(x) cosh(x) = -1  <=>  cos(x) + 1/cosh(x) = 0 (well scaled for large x)
        f = lambda x: np.cos(x) + 1.0 / np.cosh(x)  # noqa: E731
        roots.append(brentq(f, guess - 0.3, guess + 0.3, xtol=1e-14))
    return np.asarray(roots)


class ModalModel:
    """Base class of modal data. Subclasses provide :meth:`shape` and :meth:`slope`."""

    def __init__(self, omega, zeta, mass, length: float, names=None):
        self.omega = np.asarray(omega, dtype=np.float64).reshape(-1)
        """natural circular frequencies [rad/s], shape (n_modes,)"""
        self.zeta = np.broadcast_to(np.asarray(zeta, dtype=np.float64), self.omega.shape).copy()
        """modal damping ratios [-], shape (n_modes,)"""
        self.mass = np.broadcast_to(np.asarray(mass, dtype=np.float64), self.omega.shape).copy()
        """generalized masses [kg], shape (n_modes,)"""
        self.length = float(length)
        """beam length [m]; y runs from the clamped root (0) to the free tip (length)"""
        self.names = list(names) if names is not None else [f"mode {i + 1}" for i in range(self.n_modes)]
        self._check_parameters()

    def _check_parameters(self):
        ok = ((self.omega > 0) & (self.mass > 0) & (self.zeta >= 0) & (self.zeta < 1)
              & np.isfinite(self.omega) & np.isfinite(self.mass))  # NaN fails every comparison
        if not np.all(ok):
            k = int(np.argmin(ok))
            raise ValueError(f"modal data: omega and mass must be finite and > 0 and 0 <= zeta < 1 (an "
                             f"underdamped mode); {self.names[k]} has f = {self.omega[k] / (2 * np.pi):g} Hz, "
                             f"zeta = {self.zeta[k]:g}, m = {self.mass[k]:g} kg")

    @property
    def n_modes(self) -> int:
        return int(self.omega.shape[0])

    @property
    def frequency_hz(self) -> np.ndarray:
        """natural frequencies [Hz], shape (n_modes,)"""
        return self.omega / (2.0 * np.pi)

    def shape(self, y) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def slope(self, y) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def with_modal_parameters(self, omega=None, zeta=None, mass=None) -> "ModalModel":
        """A copy with some of ``omega``, ``zeta``, ``mass`` replaced (shapes kept)."""
        import copy

        out = copy.copy(self)
        out.omega = self.omega.copy() if omega is None else np.asarray(omega, dtype=np.float64).copy()
        out.zeta = self.zeta.copy() if zeta is None else np.asarray(zeta, dtype=np.float64).copy()
        out.mass = self.mass.copy() if mass is None else np.asarray(mass, dtype=np.float64).copy()
        out._check_parameters()
        return out

    def truncated(self, n_modes: int) -> "ModalModel":
        """The first ``n_modes`` modes."""
        return _Subset(self, np.arange(n_modes))

    def summary_table(self) -> str:
        lines = [f"{'mode':>4} {'f [Hz]':>10} {'zeta [-]':>9} {'m [kg]':>11}"]
        for i in range(self.n_modes):
            lines.append(f"{i + 1:>4} {self.frequency_hz[i]:>10.2f} {self.zeta[i]:>9.4f} {self.mass[i]:>11.5g}")
        return "\n".join(lines)


class _Subset(ModalModel):
    def __init__(self, parent: ModalModel, index):
        index = np.asarray(index)
        super().__init__(parent.omega[index], parent.zeta[index], parent.mass[index], parent.length,
                         [parent.names[i] for i in index])
        self._parent = parent
        self._index = index

    def shape(self, y):
        return self._parent.shape(y)[:, self._index]

    def slope(self, y):
        return self._parent.slope(y)[:, self._index]


class EulerBernoulliCantilever(ModalModel):
    r"""Analytic clamped-free Euler–Bernoulli beam.

    .. math::
        \psi_n(y) = \cosh\beta_n y - \cos\beta_n y - \sigma_n(\sinh\beta_n y - \sin\beta_n y),\quad
        \sigma_n = \frac{\cosh\beta_n L + \cos\beta_n L}{\sinh\beta_n L + \sin\beta_n L},\quad
        \omega_n = \beta_n^2\sqrt{EI/\rho A}

    with :math:`\psi_n(L) = \pm 2` and generalized mass :math:`m_n = \rho A L` (the shapes are normalised
    so that :math:`\int_0^L \psi_n^2 dy = L`).

    Args:
        EI: bending stiffness [N m^2]
        rhoA: mass per unit length [kg/m]
        length: beam length [m]
        n_modes: number of modes
        zeta: damping ratio(s) [-]
    """

    def __init__(self, EI: float, rhoA: float, length: float, n_modes: int = 4, zeta=0.01):
        if EI <= 0 or rhoA <= 0 or length <= 0 or n_modes < 1:
            raise ValueError("EulerBernoulliCantilever: EI, rhoA, length must be > 0 and n_modes >= 1")
        self.EI = float(EI)
        self.rhoA = float(rhoA)
        self.beta = cantilever_roots(n_modes) / length
        """wavenumbers beta_n [1/m]"""
        bl = self.beta * length
        self._sigma = (np.cosh(bl) + np.cos(bl)) / (np.sinh(bl) + np.sin(bl))
        omega = self.beta**2 * np.sqrt(EI / rhoA)
        super().__init__(omega, zeta, np.full(n_modes, rhoA * length), length)

    def _terms(self, y):
        y = np.atleast_1d(np.asarray(y, dtype=np.float64))[:, None]
        by = self.beta[None, :] * y
        # exp-scaled form of cosh - sigma sinh, stable for large beta y
        em = np.exp(-by)
        ch_m_ssh = 0.5 * ((1.0 - self._sigma) + (1.0 + self._sigma) * em * em) * np.exp(by)
        sh_m_sch = 0.5 * ((1.0 - self._sigma) - (1.0 + self._sigma) * em * em) * np.exp(by)
        return by, ch_m_ssh, sh_m_sch

    def shape(self, y):
        by, ch_m_ssh, _ = self._terms(y)
        return ch_m_ssh - np.cos(by) + self._sigma * np.sin(by)

    def slope(self, y):
        by, _, sh_m_sch = self._terms(y)
        return self.beta[None, :] * (sh_m_sch + np.sin(by) + self._sigma * np.cos(by))


class TabulatedModalModel(ModalModel):
    """Mode shapes tabulated at stations ``y_nodes`` and interpolated by cubic splines.

    Args:
        y_nodes: stations along the beam [m], shape (n_nodes,), increasing
        psi_nodes: mode shapes at the stations [-], shape (n_nodes, n_modes)
        omega, zeta, mass: as :class:`ModalModel`
        slope_nodes: slopes at the stations [1/m], shape (n_nodes, n_modes); when given the
            interpolation is cubic Hermite (exact for FE beam nodes), else a natural cubic spline
    """

    def __init__(self, y_nodes, psi_nodes, omega, zeta, mass, length=None, slope_nodes=None, names=None):
        from scipy.interpolate import CubicHermiteSpline, CubicSpline

        self.y_nodes = np.asarray(y_nodes, dtype=np.float64)
        self.psi_nodes = np.atleast_2d(np.asarray(psi_nodes, dtype=np.float64))
        if self.psi_nodes.shape[0] != self.y_nodes.shape[0]:
            raise ValueError("TabulatedModalModel: psi_nodes must have one row per station")
        if np.any(np.diff(self.y_nodes) <= 0):
            raise ValueError("TabulatedModalModel: stations y must be strictly increasing")
        super().__init__(omega, zeta, mass, self.y_nodes[-1] if length is None else length, names)
        if self.psi_nodes.shape[1] != self.n_modes:
            raise ValueError("TabulatedModalModel: psi_nodes must have one column per mode")
        if slope_nodes is not None:
            self.slope_nodes = np.asarray(slope_nodes, dtype=np.float64)
            self._spline = CubicHermiteSpline(self.y_nodes, self.psi_nodes, self.slope_nodes, axis=0)
        else:
            self.slope_nodes = None
            self._spline = CubicSpline(self.y_nodes, self.psi_nodes, axis=0)
        self._dspline = self._spline.derivative()

    def shape(self, y):
        return self._spline(np.atleast_1d(np.asarray(y, dtype=np.float64)))

    def slope(self, y):
        return self._dspline(np.atleast_1d(np.asarray(y, dtype=np.float64)))
