r"""Finite-element modes of a sandwich cantilever (Timoshenko beam: core shear and rotary inertia).

Sandwich theory for a symmetric section of two faces (thickness :math:`t_f`, modulus :math:`E_f`) on a core
(thickness :math:`t_c`, transverse shear modulus :math:`G_c`), width :math:`b`, face-centroid distance
:math:`d = t_c + t_f`:

.. math::
    EI = E_f\left(\frac{b t_f^3}{6} + \frac{b t_f d^2}{2}\right),\qquad
    \kappa G A = \frac{G_c b d^2}{t_c},\qquad
    \rho A = b(2\rho_f t_f + \rho_c t_c),\qquad
    \rho I = \rho_f\left(\frac{b t_f^3}{6} + \frac{b t_f d^2}{2}\right) + \rho_c \frac{b t_c^3}{12}

(the faces carry the bending, the core the shear; the core's own bending stiffness, ``E_c`` = 10 kPa in
Table 1, is negligible and left out).

The beam is cut into 2-node Timoshenko elements with the interdependent interpolation of Friedman and
Kosmatka (1993): cubic deflection ``w`` and quadratic rotation ``theta``, exact for the static
homogeneous equations, with :math:`\phi = 12 EI / (\kappa G A\, l_e^2)`. Stiffness and consistent mass
(translational and rotary) follow by Gauss quadrature of those shape functions. The root node is
clamped (``w = theta = 0``); point masses are lumped at nodes inserted at their positions.

The mode shapes are mass normalised (generalized masses ``m_i = 1`` kg, ``psi`` in kg^-1/2) and are
interpolated between nodes by the same element shape functions: :meth:`SandwichBeamModes.shape` gives
``w``, :meth:`SandwichBeamModes.slope` the slope ``dw/dy`` of the deflection (what tilts a cell) and
:meth:`SandwichBeamModes.rotation` the cross-section rotation ``theta`` (``dw/dy - theta`` is the
shear strain).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..modal import ModalModel

#: Gauss–Legendre points on [0, 1] and weights; 4 points integrate the degree-6 mass integrands exactly
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(4)
_GAUSS_X = 0.5 * (_GAUSS_X + 1.0)
_GAUSS_W = 0.5 * _GAUSS_W


@dataclass
class SandwichSection:
    """Section properties of a uniform beam, per unit length."""

    EI: float
    """bending stiffness [N m^2]"""
    kGA: float
    """transverse shear stiffness [N]; ``inf`` gives the Euler–Bernoulli limit"""
    rhoA: float
    """mass per unit length [kg/m]"""
    rhoI: float
    """rotary inertia per unit length [kg m]; 0 switches rotary inertia off"""

    @classmethod
    def from_layers(cls, width, face_thickness, core_thickness, face_density, face_youngs_modulus,
                    core_density, core_shear_modulus, rotary_inertia=True) -> "SandwichSection":
        """Sandwich-theory properties (module docstring) from the layer data, all SI [m, kg/m^3, Pa]."""
        b, tf, tc = float(width), float(face_thickness), float(core_thickness)
        d = tc + tf  # distance between face centroids [m]
        i_faces = b * tf**3 / 6.0 + b * tf * d**2 / 2.0  # second moment of area of both faces [m^4]
        EI = float(face_youngs_modulus) * i_faces
        kGA = float(core_shear_modulus) * b * d**2 / tc if np.isfinite(core_shear_modulus) else np.inf
        rhoA = b * (2.0 * tf * float(face_density) + tc * float(core_density))
        rhoI = float(face_density) * i_faces + float(core_density) * b * tc**3 / 12.0
        return cls(EI, kGA, rhoA, rhoI if rotary_inertia else 0.0)


def _shape_functions(xi, le, phi):
    """Interdependent interpolation on elements of length ``le`` [m] at ``xi`` in [0, 1] (``le`` and
    ``phi`` scalars or one per ``xi``).

    Returns ``Nw, dNw, Nt, dNt``, each of shape (len(xi), 4) for the DOFs (w1, theta1, w2, theta2):
    deflection, its derivative d/dy [1/m], rotation and its derivative d/dy.
    """
    xi = np.atleast_1d(np.asarray(xi, dtype=np.float64))
    le = np.broadcast_to(np.asarray(le, dtype=np.float64), xi.shape)
    phi = np.broadcast_to(np.asarray(phi, dtype=np.float64), xi.shape)
    c = (1.0 / (1.0 + phi))[:, None]
    x2, x3 = xi**2, xi**3
    one, zero = np.ones_like(xi), np.zeros_like(xi)
    Nw = c * np.stack([2 * x3 - 3 * x2 - phi * xi + 1 + phi,
                       le * (x3 - (2 + phi / 2) * x2 + (1 + phi / 2) * xi),
                       -(2 * x3 - 3 * x2 - phi * xi),
                       le * (x3 - (1 - phi / 2) * x2 - (phi / 2) * xi)], axis=1)
    dNw = c / le[:, None] * np.stack([6 * x2 - 6 * xi - phi * one,
                             le * (3 * x2 - (4 + phi) * xi + (1 + phi / 2) * one),
                             -(6 * x2 - 6 * xi - phi * one),
                             le * (3 * x2 - (2 - phi) * xi - (phi / 2) * one)], axis=1)
    Nt = c * np.stack([6.0 / le * (x2 - xi),
                       3 * x2 - (4 + phi) * xi + (1 + phi) * one,
                       -6.0 / le * (x2 - xi),
                       3 * x2 - (2 - phi) * xi + zero], axis=1)
    dNt = c / le[:, None] * np.stack([6.0 / le * (2 * xi - one),
                             6 * xi - (4 + phi) * one,
                             -6.0 / le * (2 * xi - one),
                             6 * xi - (2 - phi) * one], axis=1)
    return Nw, dNw, Nt, dNt


def element_matrices(le: float, section: SandwichSection) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness [N/m, N, N m] and consistent mass [kg, kg m, kg m^2] of one element, DOFs (w1, θ1, w2, θ2).

    .. math::
        K = \\int_0^{l_e} EI\\,\\theta'^2 + \\kappa GA\\,(w' - \\theta)^2\\,dy,\\qquad
        M = \\int_0^{l_e} \\rho A\\, w^2 + \\rho I\\,\\theta^2\\,dy
    """
    phi = 0.0 if np.isinf(section.kGA) else 12.0 * section.EI / (section.kGA * le**2)
    Nw, dNw, Nt, dNt = _shape_functions(_GAUSS_X, le, phi)
    wq = _GAUSS_W * le
    K = section.EI * (dNt * wq[:, None]).T @ dNt
    if phi > 0.0:  # with phi = 0 (Euler–Bernoulli) theta = w' exactly and there is no shear energy
        gam = dNw - Nt
        K = K + section.kGA * (gam * wq[:, None]).T @ gam
    M = section.rhoA * (Nw * wq[:, None]).T @ Nw + section.rhoI * (Nt * wq[:, None]).T @ Nt
    return K, M


@dataclass
class PointMass:
    """A mass attached to the beam (accelerometer, tip mass)."""

    y: float
    """position along the beam [m]"""
    mass: float
    """mass [kg]"""
    rotary_inertia: float = 0.0
    """rotary inertia about the bending axis [kg m^2]"""


def _mesh(length, n_elements, extra_nodes):
    y = np.linspace(0.0, length, int(n_elements) + 1)
    extra = [float(v) for v in extra_nodes if 0.0 < float(v) < length]
    if extra:
        y = np.unique(np.concatenate([y, extra]))
        # drop nodes closer than 1e-9 m to a neighbour (an extra node on a mesh node)
        keep = np.concatenate([[True], np.diff(y) > 1e-9])
        y = y[keep]
    return y


def assemble(y_nodes, section: SandwichSection, point_masses=()):
    """Global K and M of the mesh ``y_nodes`` [m], free DOFs only (root clamped): shape (2n, 2n)."""
    n_nodes = len(y_nodes)
    ndof = 2 * n_nodes
    K = np.zeros((ndof, ndof))
    M = np.zeros((ndof, ndof))
    for e in range(n_nodes - 1):
        ke, me = element_matrices(y_nodes[e + 1] - y_nodes[e], section)
        s = slice(2 * e, 2 * e + 4)
        K[s, s] += ke
        M[s, s] += me
    for pm in point_masses:
        j = int(np.argmin(np.abs(y_nodes - pm.y)))
        if abs(y_nodes[j] - pm.y) > 1e-9:
            raise ValueError(f"point mass at y = {pm.y} m is not on a mesh node")
        M[2 * j, 2 * j] += pm.mass
        M[2 * j + 1, 2 * j + 1] += pm.rotary_inertia
    return K[2:, 2:], M[2:, 2:]


class SandwichBeamModes(ModalModel):
    """Mass-normalised bending modes of a clamped-free uniform Timoshenko (sandwich) beam by FE.

    Args:
        section: section properties
        length: beam length [m]
        n_elements: number of equal elements before nodes are inserted at point masses [-]
        max_frequency: keep the modes below this frequency [Hz] (at least one mode is kept)
        n_modes: if given, keep exactly the first ``n_modes`` modes instead
        zeta: damping ratio(s) [-], scalar or one per kept mode
        point_masses: :class:`PointMass` items
    """

    def __init__(self, section: SandwichSection, length: float, n_elements: int = 160,
                 max_frequency: float = 6000.0, n_modes: int | None = None, zeta=0.01, point_masses=()):
        from scipy.linalg import eigh

        if length <= 0 or n_elements < 1:
            raise ValueError("SandwichBeamModes: length must be > 0 and n_elements >= 1")
        self.section = section
        self.point_masses = [pm if isinstance(pm, PointMass) else PointMass(**pm) for pm in point_masses]
        for pm in self.point_masses:
            if not 0.0 < pm.y <= length:
                raise ValueError(f"point mass at y = {pm.y} m is off the beam (0, {length}]")
        self.y_nodes = _mesh(length, n_elements, [pm.y for pm in self.point_masses])
        """node positions [m], shape (n_nodes,)"""
        K, M = assemble(self.y_nodes, section, self.point_masses)
        lam, vec = eigh(K, M)  # vec.T M vec = I: mass normalised
        lam = np.clip(lam, 0.0, None)
        freq = np.sqrt(lam) / (2.0 * np.pi)
        if n_modes is not None:
            keep = int(n_modes)
            if keep > len(freq):
                raise ValueError(f"SandwichBeamModes: only {len(freq)} DOFs for {keep} modes")
        else:
            keep = max(1, int(np.sum(freq < max_frequency)))
        vec = vec[:, :keep]
        full = np.zeros((2 * len(self.y_nodes), keep))
        full[2:] = vec
        # sign convention: positive tip deflection
        sign = np.where(full[-2] < 0, -1.0, 1.0)
        full *= sign
        self.w_nodes = full[0::2]
        """nodal deflections [kg^-1/2], shape (n_nodes, n_modes)"""
        self.theta_nodes = full[1::2]
        """nodal cross-section rotations [kg^-1/2 / m], shape (n_nodes, n_modes)"""
        self._gamma_mid = None
        super().__init__(np.sqrt(lam[:keep]), np.broadcast_to(np.asarray(zeta, float), (keep,)),
                         np.ones(keep), length)

    def _interp(self, y, which):
        y = np.atleast_1d(np.asarray(y, dtype=np.float64))
        yn = self.y_nodes
        if np.any(y < -1e-12) or np.any(y > yn[-1] + 1e-12):
            raise ValueError("SandwichBeamModes: y outside the beam")
        out = 0.0
        # at an interior node the FE slope dw/dy jumps (by the change of shear strain): take the mean of
        # the two elements there; w and theta are continuous, so the mean changes nothing for them
        for side in ("left", "right"):
            e = np.clip(np.searchsorted(yn, y, side=side) - 1, 0, len(yn) - 2)
            le = yn[e + 1] - yn[e]
            xi = (y - yn[e]) / le
            s = self.section
            phi = np.zeros_like(le) if np.isinf(s.kGA) else 12.0 * s.EI / (s.kGA * le**2)
            N = _shape_functions(xi, le, phi)[which]  # (n_y, 4)
            d = np.stack([self.w_nodes[e], self.theta_nodes[e], self.w_nodes[e + 1], self.theta_nodes[e + 1]],
                         axis=1)  # (n_y, 4, n_modes)
            out = out + 0.5 * np.einsum("yk,ykm->ym", N, d)
        return out

    def shape(self, y):
        """deflection mode shapes psi_i(y) [kg^-1/2], shape (len(y), n_modes)"""
        return self._interp(y, 0)

    def slope(self, y):
        """slopes d psi_i / dy of the deflection [kg^-1/2 / m], shape (len(y), n_modes).

        ``dw/dy = theta + gamma``: the rotation by the shape functions plus the shear strain ``gamma``,
        which the element holds constant; ``gamma`` is recovered at the element midpoints (where it is
        most accurate) and interpolated linearly between them, so the slope converges as h^2 and is
        continuous (the raw element derivative converges as h only)."""
        y = np.atleast_1d(np.asarray(y, dtype=np.float64))
        yn = self.y_nodes
        if self._gamma_mid is None:
            mid = 0.5 * (yn[1:] + yn[:-1])
            self._gamma_mid = (mid, self._interp(mid, 1) - self._interp(mid, 2))
        mid, gam = self._gamma_mid
        if len(mid) == 1:
            g = np.broadcast_to(gam, (len(y), self.n_modes))
        else:  # linear through the midpoints, extrapolated linearly to the root and tip
            e = np.clip(np.searchsorted(mid, y) - 1, 0, len(mid) - 2)
            t = ((y - mid[e]) / (mid[e + 1] - mid[e]))[:, None]
            g = (1 - t) * gam[e] + t * gam[e + 1]
        return self._interp(y, 2) + g

    def rotation(self, y):
        """cross-section rotations theta_i(y) [kg^-1/2 / m], shape (len(y), n_modes)"""
        return self._interp(y, 2)
