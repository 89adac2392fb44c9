"""ModelBuilder: accumulates cases in plain Python/NumPy, ``finalize(device)`` makes the device
:class:`~warpdamp.types.Model` (the one allocation boundary of the simulator)."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from .geometry import CellShape
from .modal import ModalModel
from .types import Model


def tsuji_alpha(restitution: float) -> float:
    """Damping constant alpha of the Tsuji model from the restitution coefficient (paper Eq. 17)."""
    e = float(restitution)
    if not 0.0 < e <= 1.0:
        raise ValueError("restitution must be in (0, 1]")
    if e == 1.0:
        return 0.0
    le = np.log(e)
    return float(-le * np.sqrt(5.0 / (le * le + np.pi * np.pi)))


def tsuji_restitution(alpha: float) -> float:
    """Coefficient of restitution that the Tsuji law F = k d^(3/2) + alpha sqrt(m k) d^(1/4) d' (clipped at
    zero) gives for a head-on impact. It is independent of the impact speed, the mass and k (the law is
    self-similar), so it is computed once in the units m = k = v0 = 1."""
    from scipy.integrate import solve_ivp

    if alpha <= 0.0:
        return 1.0

    def rhs(t, y):
        x = max(y[0], 0.0)
        f = x**1.5 + alpha * x**0.25 * y[1]
        return [y[1], -max(f, 0.0)]

    def closed(t, y):
        return y[0]

    closed.terminal = True
    closed.direction = -1.0
    sol = solve_ivp(rhs, (0.0, 50.0), [0.0, 1.0], method="DOP853", events=closed, rtol=1e-10,
                    atol=1e-13, first_step=1e-6, max_step=0.01)
    return float(-sol.y_events[0][0][1])


@functools.lru_cache(maxsize=64)
def tsuji_alpha_exact(restitution: float) -> float:
    """Damping constant alpha for which the Tsuji law gives exactly ``restitution`` (Eq. 17 is an
    approximation: it gives 0.902 for 0.9 and 0.55 for 0.5)."""
    from scipy.optimize import brentq

    e = float(restitution)
    if not 0.0 < e <= 1.0:
        raise ValueError("restitution must be in (0, 1]")
    if e == 1.0:
        return 0.0
    hi = 2.0 * tsuji_alpha(e) + 1.0
    while tsuji_restitution(hi) > e:
        hi *= 2.0
    return float(brentq(lambda a: tsuji_restitution(a) - e, 0.0, hi, xtol=1e-12))


def hertz_modulus_factor(E1: float, nu1: float, E2: float, nu2: float) -> float:
    """4/3 E* [Pa] with 1/E* = (1 - nu1^2)/E1 + (1 - nu2^2)/E2 (paper Eqs. 18-19; k_n is this times
    sqrt of the effective radius)."""
    return 4.0 / 3.0 * E1 * E2 / ((1.0 - nu1**2) * E2 + (1.0 - nu2**2) * E1)


def hertz_duration(m_eff: float, k43: float, r_eff: float, speed: float) -> float:
    """Duration [s] of an elastic Hertz impact at normal ``speed`` [m/s]: t_c = c delta_max / v with
    delta_max = (5 m v^2 / (4 k sqrt(R)))^(2/5) and c = 2 sqrt(pi) Gamma(7/5) / Gamma(9/10) = 2.9432 (Johnson,
    Eqs. 11.23-11.24); ``k43`` is 4/3 E* (:func:`hertz_modulus_factor`), ``m_eff`` and ``r_eff`` the effective
    mass [kg] and radius [m]."""
    from math import gamma, pi, sqrt

    delta = (5.0 * m_eff * speed**2 / (4.0 * k43 * np.sqrt(r_eff))) ** 0.4
    return 2.0 * sqrt(pi) * gamma(1.4) / gamma(0.9) * delta / speed


@dataclass
class ContactParameters:
    """Materials and contact laws of one case (SI units)."""

    particle_youngs_modulus: float = 2.0e9  # [Pa], acrylic (paper Table 3)
    particle_poisson: float = 0.35  # [-]
    wall_youngs_modulus: float = 72e9  # [Pa], aluminium
    wall_poisson: float = 0.33  # [-]
    restitution_pp: float = 0.9  # [-]
    restitution_pw: float = 0.9  # [-]
    friction_pp: float = 0.52  # [-]
    friction_pw: float = 0.45  # [-]
    restitution_model: str = "eq17"  # "eq17" (paper) or "exact" (alpha solved for the restitution)

    def shortest_impact(self, radius: float, mass: float, speed: float = 1.0) -> float:
        """The shorter of a ball-ball and a ball-wall Hertz impact at ``speed`` [s] (:func:`hertz_duration`)."""
        k_pp, k_pw = self.row()[:2]
        return min(hertz_duration(mass / 2.0, k_pp, radius / 2.0, speed), hertz_duration(mass, k_pw, radius, speed))

    def row(self) -> list:
        Ep, nup, Ew, nuw = self.particle_youngs_modulus, self.particle_poisson, self.wall_youngs_modulus, self.wall_poisson
        alpha = tsuji_alpha_exact if self.restitution_model == "exact" else tsuji_alpha
        return [hertz_modulus_factor(Ep, nup, Ep, nup), hertz_modulus_factor(Ep, nup, Ew, nuw),
                alpha(self.restitution_pp), alpha(self.restitution_pw), self.friction_pp, self.friction_pw]


@dataclass
class RigMotion:
    """Prescribed rigid motion of a rig case's cells:
    ``w = z0 + vz t + A sin(2 pi f t)``, ``theta = theta0 + theta_rate t + Theta sin(2 pi f t + phi)``."""

    z0: float = 0.0  # [m]
    vz: float = 0.0  # [m/s]
    amplitude: float = 0.0  # A [m]
    frequency: float = 0.0  # f [Hz]
    theta0: float = 0.0  # [rad]
    theta_rate: float = 0.0  # [rad/s]
    theta_amplitude: float = 0.0  # Theta [rad]
    theta_phase: float = 0.0  # phi [rad]
    history_rate: float = 0.0  # [Hz] sample rate of the tabulated histories (0: none)
    history_z: np.ndarray | None = None  # [m] heave added to the motion above, at t_k = k / history_rate
    history_theta: np.ndarray | None = None  # [rad] rotation added likewise

    def row(self) -> list:
        return [self.z0, self.vz, self.amplitude, 2.0 * np.pi * self.frequency, self.theta0, self.theta_rate,
                self.theta_amplitude, self.theta_phase, 1.0 if self.history_rate > 0 else 0.0]


@dataclass
class _Case:
    kind: int
    modal: ModalModel | None
    cell_xy: np.ndarray  # (n_cells, 2)
    particles: list  # per cell: (positions (n,3), radii (n,), masses (n,))
    contact: ContactParameters
    rig: RigMotion
    drive_y: float
    drive: np.ndarray | None
    meta: dict = field(default_factory=dict)


class ModelBuilder:
    """Collects cases, then :meth:`finalize` allocates the device model.

    Args:
        shape: the cell prism shared by all cells
        n_modes: number of modes every beam case carries (rig cases carry zeros)
    """

    def __init__(self, shape: CellShape, n_modes: int = 1):
        self.shape = shape
        self.n_modes = int(n_modes)
        self.cases: list[_Case] = []

    def add_beam_case(self, modal: ModalModel, cell_xy, particles, contact: ContactParameters,
                      drive_y: float, drive: np.ndarray | None, **meta) -> int:
        """A beam case: cells at ``cell_xy`` [m] (x across, y along the beam), ``particles[c] =
        (positions [m] in the cell frame (n, 3), radii [m] (n,), masses [kg] (n,))``, the drive force
        samples [N] applied at ``drive_y`` [m]."""
        if modal.n_modes != self.n_modes:
            raise ValueError(f"beam case has {modal.n_modes} modes, builder expects {self.n_modes}")
        self.cases.append(_Case(0, modal, np.asarray(cell_xy, dtype=np.float64).reshape(-1, 2), list(particles),
                                contact, RigMotion(), float(drive_y), drive, meta))
        return len(self.cases) - 1

    def add_rig_case(self, rig: RigMotion, cell_xy, particles, contact: ContactParameters, **meta) -> int:
        """A rig case: its cells follow ``rig``; the modal state stays at rest."""
        self.cases.append(_Case(1, None, np.asarray(cell_xy, dtype=np.float64).reshape(-1, 2), list(particles),
                                contact, rig, 0.0, None, meta))
        return len(self.cases) - 1

    def finalize(self, device, dt: float = 1.0e-6, gravity=(0.0, 0.0, -9.80665), friction_rate: float = 5.0e4,
                 moment_feedback: bool = False, drive_rate: float = 40960.0) -> Model:
        """Allocate the :class:`Model` on ``device`` (``"cpu"`` or ``"cuda:0"``)."""
        if not self.cases:
            raise ValueError("ModelBuilder: no cases")
        nm = self.n_modes
        ncase = len(self.cases)
        kind, rig, contact = [], [], []
        cstart, ccount = [], []
        omega, zeta, mass, dpsi_e = (np.zeros((ncase, nm)) for _ in range(4))
        omega[:] = 1.0
        mass[:] = 1.0
        cell_case, cell_xy, psi, dpsi, pstart, pcount = [], [], [], [], [], []
        pcell, prad, pmass, ppos = [], [], [], []
        n_drive = max([len(c.drive) for c in self.cases if c.drive is not None] or [4])
        drive = np.zeros((ncase, n_drive))
        for k, case in enumerate(self.cases):
            kind.append(case.kind)
            rig.append(case.rig.row())
            contact.append(case.contact.row())
            cstart.append(len(cell_case))
            ccount.append(len(case.cell_xy))
            if case.modal is not None:
                omega[k], zeta[k], mass[k] = case.modal.omega, case.modal.zeta, case.modal.mass
                dpsi_e[k] = case.modal.shape([case.drive_y])[0]
                ys = case.cell_xy[:, 1]
                psi.append(case.modal.shape(ys) if len(ys) else np.zeros((0, nm)))
                dpsi.append(case.modal.slope(ys) if len(ys) else np.zeros((0, nm)))
            else:
                psi.append(np.zeros((len(case.cell_xy), nm)))
                dpsi.append(np.zeros((len(case.cell_xy), nm)))
            if case.drive is not None:
                drive[k, : len(case.drive)] = case.drive
            if len(case.particles) != len(case.cell_xy):
                raise ValueError("ModelBuilder: one particle set per cell is needed")
            for c, (pos, rad, ms) in enumerate(case.particles):
                cid = len(cell_case)
                cell_case.append(k)
                cell_xy.append(case.cell_xy[c])
                pstart.append(len(pcell))
                pcount.append(len(rad))
                pcell.extend([cid] * len(rad))
                prad.extend(np.asarray(rad, dtype=np.float64).tolist())
                pmass.extend(np.asarray(ms, dtype=np.float64).tolist())
                ppos.append(np.asarray(pos, dtype=np.float64).reshape(-1, 3))
        n_cells, n_particles = len(cell_case), len(pcell)
        psi = np.concatenate(psi) if n_cells else np.zeros((1, nm))
        dpsi = np.concatenate(dpsi) if n_cells else np.zeros((1, nm))
        prad, pmass = np.asarray(prad), np.asarray(pmass)

        def arr(a, dtype, min_len=1):
            a = np.asarray(a)
            if a.shape[0] == 0:
                a = np.zeros((min_len,) + a.shape[1:], dtype=a.dtype)
            return wp.array(a, dtype=dtype, device=device)

        m = Model(device=wp.get_device(device), n_cases=ncase, n_modes=nm, n_cells=n_cells,
                  n_particles=n_particles, dt=float(dt), friction_rate=float(friction_rate),
                  moment_feedback=bool(moment_feedback), gravity=tuple(float(g) for g in gravity),
                  drive_rate=float(drive_rate))
        m.case_kind = arr(np.asarray(kind, dtype=np.int32), wp.int32)
        m.case_rig = wp.array(np.asarray(rig, dtype=np.float64), dtype=wp.float64, device=device)
        rates = {c.rig.history_rate for c in self.cases if c.rig.history_rate > 0}
        if len(rates) > 1:
            raise ValueError("ModelBuilder: rig histories of all cases need one sample rate")
        n_h = max([len(c.rig.history_z) + 1 for c in self.cases if c.rig.history_rate > 0] or [4])
        hz, ht = np.zeros((ncase, n_h)), np.zeros((ncase, n_h))
        def lead(x):  # one linearly extrapolated sample ahead of t = 0 (the kernel starts there)
            x = np.asarray(x, dtype=np.float64)
            return np.concatenate([[2.0 * x[0] - x[1]], x])

        for k, c in enumerate(self.cases):
            if c.rig.history_rate > 0:
                hz[k, : len(c.rig.history_z) + 1] = lead(c.rig.history_z)
                if c.rig.history_theta is not None:
                    ht[k, : len(c.rig.history_theta) + 1] = lead(c.rig.history_theta)
        m.rig_z = wp.array(hz, dtype=wp.float64, device=device)
        m.rig_theta = wp.array(ht, dtype=wp.float64, device=device)
        m.rig_rate = float(rates.pop()) if rates else 1.0
        m.case_contact = wp.array(np.asarray(contact, dtype=np.float64), dtype=wp.float64, device=device)
        m.case_cell_start = arr(np.asarray(cstart, dtype=np.int32), wp.int32)
        m.case_cell_count = arr(np.asarray(ccount, dtype=np.int32), wp.int32)
        m.modal_omega = wp.array(omega, dtype=wp.float64, device=device)
        m.modal_zeta = wp.array(zeta, dtype=wp.float64, device=device)
        m.modal_mass = wp.array(mass, dtype=wp.float64, device=device)
        m.drive_psi = wp.array(dpsi_e, dtype=wp.float64, device=device)
        m.drive_samples = wp.array(drive, dtype=wp.float64, device=device)
        m.cell_case = arr(np.asarray(cell_case, dtype=np.int32), wp.int32)
        m.cell_psi = wp.array(psi, dtype=wp.float64, device=device)
        m.cell_dpsi = wp.array(dpsi, dtype=wp.float64, device=device)
        m.cell_particle_start = arr(np.asarray(pstart, dtype=np.int32), wp.int32)
        m.cell_particle_count = arr(np.asarray(pcount, dtype=np.int32), wp.int32)
        m.plane_normal = wp.array(self.shape.normals, dtype=wp.vec3d, device=device)
        m.plane_offset = wp.array(self.shape.offsets, dtype=wp.float64, device=device)
        m.particle_cell = arr(np.asarray(pcell, dtype=np.int32), wp.int32)
        m.particle_radius = arr(prad.astype(np.float64), wp.float64)
        m.particle_mass = arr(pmass.astype(np.float64), wp.float64)
        inv_i = 1.0 / (0.4 * pmass * prad**2) if n_particles else np.zeros(0)
        m.particle_inv_inertia = arr(inv_i, wp.float64)
        m.host = {
            "case_kind": np.asarray(kind), "case_cell_start": np.asarray(cstart), "case_cell_count": np.asarray(ccount),
            "modal_omega": omega, "modal_zeta": zeta, "modal_mass": mass, "drive_psi": dpsi_e,
            "cell_case": np.asarray(cell_case), "cell_xy": np.asarray(cell_xy).reshape(-1, 2),
            "cell_psi": psi[:n_cells], "cell_dpsi": dpsi[:n_cells],
            "cell_particle_start": np.asarray(pstart), "cell_particle_count": np.asarray(pcount),
            "particle_cell": np.asarray(pcell), "particle_radius": prad, "particle_mass": pmass,
            "particle_q": np.concatenate(ppos) if n_particles else np.zeros((0, 3)),
            "shape": self.shape, "cases": self.cases,
        }
        return m
