"""Type hub: the static :class:`Model` (device arrays and counts) and the changing :class:`State`.

Every per-case array carries the case index first (``n_cases`` independent simulations advance in
one launch set). Cells and particles of all cases are flattened; ``cell_case`` and ``particle_cell``
map them back, and each case's cells (each cell's particles) are contiguous.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import warp as wp

from .kernels.record import SAMPLE_NAMES

#: columns of ``Model.case_contact``
CONTACT_KN_PP, CONTACT_KN_PW, CONTACT_ALPHA_PP, CONTACT_ALPHA_PW, CONTACT_MU_PP, CONTACT_MU_PW = range(6)
#: columns of ``State.energy``: the ledger integrals, which the recorder sample copies into its first columns
ENERGY_NAMES = SAMPLE_NAMES[:8]


@dataclass
class Model:
    """Static description of ``n_cases`` coupled beam-particle simulations, on ``device``."""

    device: wp.context.Device
    n_cases: int
    n_modes: int
    n_cells: int
    n_particles: int
    dt: float
    """time step [s]"""
    friction_rate: float
    """regularisation rate of Coulomb friction at vanishing slip [1/s]"""
    moment_feedback: bool
    """feed the cells' moments back through the mode slopes psi'"""
    gravity: tuple
    """gravitational acceleration [m/s^2], (3,)"""
    drive_rate: float
    """sample rate of the drive signal [Hz]"""

    # per case
    case_kind: wp.array = None
    """0 = beam, 1 = rig (prescribed cell motion), shape (n_cases,)"""
    case_rig: wp.array = None
    """rig motion (z0 [m], vz [m/s], A [m], omega [rad/s], theta0 [rad], theta_rate [rad/s], Theta [rad],
    phi [rad], history gain [-]), shape (n_cases, 9)"""
    rig_z: wp.array = None
    """tabulated rig heave history [m] at t_k = k / rig_rate, shape (n_cases, n_history)"""
    rig_theta: wp.array = None
    """tabulated rig rotation history [rad], shape (n_cases, n_history)"""
    rig_rate: float = 1.0
    """sample rate of the rig histories [Hz]"""
    case_contact: wp.array = None
    """(4/3 E*_pp [Pa], 4/3 E*_pw [Pa], alpha_pp, alpha_pw, mu_pp, mu_pw), shape (n_cases, 6)"""
    case_cell_start: wp.array = None
    """first cell of each case, shape (n_cases,)"""
    case_cell_count: wp.array = None
    """number of cells of each case, shape (n_cases,)"""
    modal_omega: wp.array = None
    """natural circular frequencies [rad/s], shape (n_cases, n_modes)"""
    modal_zeta: wp.array = None
    """modal damping ratios [-], shape (n_cases, n_modes)"""
    modal_mass: wp.array = None
    """generalized masses [kg], shape (n_cases, n_modes)"""
    drive_psi: wp.array = None
    """mode shapes at the drive point [-], shape (n_cases, n_modes)"""
    drive_samples: wp.array = None
    """drive force samples [N] at t_k = k / drive_rate, shape (n_cases, n_samples)"""

    # per cell
    cell_case: wp.array = None
    """case of each cell, shape (n_cells,)"""
    cell_psi: wp.array = None
    """mode shapes at the cell centres [-], shape (n_cells, n_modes)"""
    cell_dpsi: wp.array = None
    """mode slopes at the cell centres [1/m], shape (n_cells, n_modes)"""
    cell_particle_start: wp.array = None
    """first particle of each cell, shape (n_cells,)"""
    cell_particle_count: wp.array = None
    """number of particles of each cell, shape (n_cells,)"""
    plane_normal: wp.array = None
    """outward unit normals of the cell planes in the body frame, shape (n_planes,)"""
    plane_offset: wp.array = None
    """plane offsets [m], shape (n_planes,)"""

    # per particle
    particle_cell: wp.array = None
    """cell of each particle, shape (n_particles,)"""
    particle_radius: wp.array = None
    """particle radii [m], shape (n_particles,)"""
    particle_mass: wp.array = None
    """particle masses [kg], shape (n_particles,)"""
    particle_inv_inertia: wp.array = None
    """inverse moments of inertia 1/(2/5 m r^2) [1/(kg m^2)], shape (n_particles,)"""

    host: dict = field(default_factory=dict)
    """host copies of the inputs (NumPy), for the recorder and post-processing"""

    def state(self) -> "State":
        """A new state at rest (particles at the builder's initial positions)."""
        return State(self)

    def copy_state(self, state: "State") -> "State":
        """A new state holding ``state``'s particles, modes and step (ledger and scratch zeroed), to run
        several solvers from one settled state."""
        out = State(self)
        for name in ("particle_q", "particle_qd", "particle_w", "modal_q", "modal_qd", "step"):
            getattr(out, name).assign(getattr(state, name))
        out.sync_stage()
        return out


class State:
    """Everything that changes during a run, with the RK4 stage buffers and per-stage scratch."""

    def __init__(self, model: Model):
        d = model.device
        h = model.host
        n, nc, nm = model.n_particles, model.n_cells, model.n_modes
        vz = lambda: wp.zeros(max(n, 1), dtype=wp.vec3d, device=d)  # noqa: E731

        def vec(a):
            return wp.array(np.asarray(a, dtype=np.float64).reshape(-1, 3) if n else np.zeros((1, 3)),
                            dtype=wp.vec3d, device=d)

        self.step = wp.zeros(1, dtype=wp.int64, device=d)
        """step counter; time = step * dt [s]"""
        self.particle_q = vec(h["particle_q"])
        """particle positions relative to the rest position of their cell centre [m], (n_particles,)"""
        self.particle_qd = vz()
        """particle velocities [m/s], (n_particles,)"""
        self.particle_w = vz()
        """particle angular velocities [rad/s], (n_particles,)"""
        self.stage_q, self.stage_qd, self.stage_w = vz(), vz(), vz()
        self.acc_q, self.acc_qd, self.acc_w = vz(), vz(), vz()
        self.particle_f = vz()
        """contact force on each particle [N]"""
        self.particle_t = vz()
        """contact torque on each particle [N m]"""
        self.particle_reaction = wp.zeros((max(n, 1), 5), dtype=wp.float64, device=d)
        self.modal_q = wp.zeros((model.n_cases, nm), dtype=wp.float64, device=d)
        """modal coordinates [m], (n_cases, n_modes)"""
        self.modal_qd = wp.zeros((model.n_cases, nm), dtype=wp.float64, device=d)
        """modal velocities [m/s], (n_cases, n_modes)"""
        self.stage_mq = wp.zeros((model.n_cases, nm), dtype=wp.float64, device=d)
        self.stage_mqd = wp.zeros((model.n_cases, nm), dtype=wp.float64, device=d)
        self.modal_acc = wp.zeros((model.n_cases, nm, 2), dtype=wp.float64, device=d)
        self.mode_power = wp.zeros((model.n_cases, nm, 3), dtype=wp.float64, device=d)
        self.cell_kin = wp.zeros((max(nc, 1), 4), dtype=wp.float64, device=d)
        """cell heave [m], rotation [rad], and rates, (n_cells, 4)"""
        self.cell_load = wp.zeros((max(nc, 1), 7), dtype=wp.float64, device=d)
        """cell reactions and powers, (n_cells, 7), see kernels.modal.reduce_cell_loads"""
        self.energy = wp.zeros((model.n_cases, len(ENERGY_NAMES)), dtype=wp.float64, device=d)
        """energy ledger integrals [J] (and the drive and cell impulses [N s]), (n_cases, 8), columns ENERGY_NAMES"""
        self.energy_acc = wp.zeros((model.n_cases, len(ENERGY_NAMES)), dtype=wp.float64, device=d)
        self.sync_stage()

    def sync_stage(self):
        """Copy the state into the stage buffers (after the host changed the state)."""
        for src, dst in ((self.particle_q, self.stage_q), (self.particle_qd, self.stage_qd),
                         (self.particle_w, self.stage_w), (self.modal_q, self.stage_mq),
                         (self.modal_qd, self.stage_mqd)):
            wp.copy(dst, src)
