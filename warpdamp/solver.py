"""The coupled RK4 solver: particle kernels, then the host-orchestrated modal integrator, every stage.

Per RK stage s (time (step + c_s) dt):

1. ``eval_cell_kinematics``: heave and tilt of every cell from the modal stage state (or the rig);
2. ``eval_particle_forces``: contacts of every particle with its cell mates and its cell's planes;
3. ``particle_stage``: RK4 update of the particles;
4. ``reduce_cell_loads``: each cell's particle reactions (Eq. 3) and dissipated powers;
5. ``modal_stage``: modal loads from the cell forces and the drive, RK4 update of the modes;
6. ``energy_stage``: RK4 quadrature of the energy ledger.

No step allocates or copies to the host; a bare beam (no particles) launches only 5 and 6.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor, wait

import numpy as np
import warp as wp

from .kernels.contact import launch_particle_forces
from .kernels.integrate import particle_stage
from .kernels.modal import energy_stage, eval_cell_kinematics, modal_stage, reduce_cell_loads
from .kernels.record import SAMPLE_COLUMNS, record_sample
from .types import Model, State

#: RK4 stage times as fractions of dt
_C = (0.0, 0.5, 0.5, 1.0)


class SolverRK4:
    """Classic RK4 for the coupled beam-particle system, dt from the model.

    Args:
        model: the model
        use_graph: on CUDA, replay the steps between two recorder samples as one captured CUDA graph
            (no host work per stage); ignored on the CPU, which runs the recorded launches eagerly
    """

    #: lanes of the tile blocks of the reductions (per cell over modes or particles, per mode over
    #: cells, per case over cells and particles); the CPU runs them with one lane
    block_dim = 32

    def __init__(self, model: Model, use_graph: bool = True):
        self.model = model
        self._dt = wp.float64(model.dt)
        self._g = wp.vec3d(*model.gravity)
        self.use_graph = bool(use_graph) and model.device.is_cuda
        self._graphs = {}

    # -- one stage -----------------------------------------------------------------------------------
    def _kinematics(self, state: State, c: float, record_cmd: bool = False):
        m = self.model
        if m.n_cells == 0:
            return None
        return wp.launch_tiled(eval_cell_kinematics, dim=[m.n_cells],
                               inputs=[m.cell_case, m.cell_psi, m.cell_dpsi, m.case_kind, m.case_rig, m.rig_z,
                                       m.rig_theta, wp.float64(m.rig_rate), self._dt, wp.float64(c), state.step,
                                       state.stage_mq, state.stage_mqd],
                               outputs=[state.cell_kin], block_dim=self.block_dim, device=m.device,
                               record_cmd=record_cmd)

    def _reduce(self, state: State, record_cmd: bool = False):
        m = self.model
        if m.n_cells == 0:
            return None
        return wp.launch_tiled(reduce_cell_loads, dim=[m.n_cells],
                               inputs=[m.cell_particle_start, m.cell_particle_count, state.cell_kin,
                                       state.particle_reaction],
                               outputs=[state.cell_load], block_dim=self.block_dim, device=m.device,
                               record_cmd=record_cmd)

    def _stage(self, state: State, s: int, record_cmd: bool = False) -> list:
        """Launch (or, with ``record_cmd``, record and return without running) the kernels of stage ``s``."""
        m = self.model
        out = [self._kinematics(state, _C[s], record_cmd)]
        out.append(launch_particle_forces(m, state.cell_kin, state.stage_q, state.stage_qd, state.stage_w,
                                          state.particle_f, state.particle_t, state.particle_reaction, record_cmd))
        if m.n_particles:
            out.append(wp.launch(particle_stage, dim=m.n_particles,
                      inputs=[m.particle_mass, m.particle_inv_inertia, self._g, self._dt, s,
                              state.particle_f, state.particle_t],
                      outputs=[state.particle_q, state.particle_qd, state.particle_w, state.stage_q,
                               state.stage_qd, state.stage_w, state.acc_q, state.acc_qd, state.acc_w],
                      device=m.device, record_cmd=record_cmd))
        out.append(self._reduce(state, record_cmd))
        out.append(wp.launch_tiled(modal_stage, dim=[m.n_cases, m.n_modes],
                  inputs=[m.case_kind, m.case_cell_start, m.case_cell_count, m.cell_psi, m.cell_dpsi, m.modal_omega,
                          m.modal_zeta, m.modal_mass, m.drive_psi, m.drive_samples, wp.float64(m.drive_rate),
                          wp.float64(1.0 if m.moment_feedback else 0.0), self._dt, wp.float64(_C[s]), s,
                          state.step, state.cell_load],
                  outputs=[state.modal_q, state.modal_qd, state.stage_mq, state.stage_mqd, state.modal_acc,
                           state.mode_power], block_dim=self.block_dim, device=m.device, record_cmd=record_cmd))
        out.append(wp.launch_tiled(energy_stage, dim=[m.n_cases],
                                   inputs=[m.case_cell_start, m.case_cell_count, self._dt, s, state.cell_load,
                                           state.mode_power],
                                   outputs=[state.energy, state.energy_acc, state.step], block_dim=self.block_dim,
                                   device=m.device, record_cmd=record_cmd))
        return [cmd for cmd in out if cmd is not None]

    def _recorded_step(self, state: State):
        """The 4 stages' launches, recorded once per state (``record_cmd=True``, which ``wp.launch_tiled``
        passes on to ``wp.launch`` with the lane dimension appended) so that replaying a step costs no
        argument packing."""
        cached = getattr(state, "_recorded_step", None)
        if cached is not None and cached[0] is self:
            return cached[1]
        launches = []
        for s in range(4):
            launches.extend(self._stage(state, s, record_cmd=True))
        state._recorded_step = (self, launches)
        return launches

    def _graph(self, state: State, n_steps: int):
        """The CUDA graph of ``n_steps`` steps of ``state`` (captured on first use)."""
        key = (id(state), n_steps)
        if key not in self._graphs:
            launches = self._recorded_step(state)
            with wp.ScopedCapture(device=self.model.device) as capture:
                for _ in range(n_steps):
                    for cmd in launches:
                        cmd.launch()
            # the graph holds the state's arrays: the state is held with it, so that its id stays its own
            self._graphs[key] = (capture.graph, state)
        return self._graphs[key][0]

    def step(self, state: State, n_steps: int = 1):
        """Advance ``state`` in place by ``n_steps`` RK4 steps of ``model.dt``."""
        n_steps = int(n_steps)
        if self.use_graph and n_steps > 1:
            wp.capture_launch(self._graph(state, n_steps))
            return
        launches = self._recorded_step(state)
        for _ in range(n_steps):
            for cmd in launches:
                cmd.launch()

    def evaluate(self, state: State):
        """Cell kinematics and loads of the current state (for observables; the state is unchanged)."""
        m = self.model
        self._kinematics(state, 0.0)
        launch_particle_forces(m, state.cell_kin, state.stage_q, state.stage_qd, state.stage_w,
                               state.particle_f, state.particle_t, state.particle_reaction)
        self._reduce(state)

    def sample(self, state: State, buf: "RecordBuffer", row: int):
        """Evaluate the loads of ``state`` and write its sample into row ``row`` of ``buf`` (one tile block per
        case)."""
        m = self.model
        self.evaluate(state)
        wp.launch_tiled(record_sample, dim=[m.n_cases],
                        inputs=[m.case_cell_start, m.case_cell_count, m.cell_particle_start, m.cell_particle_count,
                                m.particle_mass, m.particle_inv_inertia, self._g, int(row), state.particle_q,
                                state.particle_qd, state.particle_w, state.modal_q, state.modal_qd, state.energy,
                                state.cell_load],
                        outputs=[buf.q, buf.qd, buf.case], block_dim=buf.block_dim, device=m.device)


class RecordBuffer:
    """Device buffers for ``capacity`` recorder samples of every case."""

    #: lanes of the sample kernel's block on CUDA
    block_dim = 256

    def __init__(self, model: Model, capacity: int):
        d = model.device
        self.capacity = int(capacity)
        self.q = wp.zeros((self.capacity, model.n_cases, model.n_modes), dtype=wp.float64, device=d)
        self.qd = wp.zeros((self.capacity, model.n_cases, model.n_modes), dtype=wp.float64, device=d)
        self.case = wp.zeros((self.capacity, model.n_cases, SAMPLE_COLUMNS), dtype=wp.float64, device=d)

    def sample(self, solver, state: State, row: int):
        """Write the sample of ``state`` into row ``row`` (the solver's ``sample``)."""
        solver.sample(state, self, row)

    def numpy(self, n: int):
        """The first ``n`` rows as NumPy: q, qd (n, n_cases, n_modes), case (n, n_cases, SAMPLE_COLUMNS)."""
        return self.q.numpy()[:n], self.qd.numpy()[:n], self.case.numpy()[:n]

    def start_copy(self, n: int, flag=None):
        """Queue the host copy of the first ``n`` rows (and of a solver's ``flag`` array, if given) behind the work
        already launched, without waiting for it: on CUDA into pinned host arrays, then an event; the host reads
        them with :meth:`finish` while the device runs what is launched after. Elsewhere :meth:`finish` copies."""
        self._pending = (int(n), flag)
        if not self.q.device.is_cuda:
            return
        if not hasattr(self, "_host"):
            self._host = tuple(wp.empty(a.shape, dtype=a.dtype, device="cpu", pinned=True)
                               for a in (self.q, self.qd, self.case))
            self._flag_host = None
        if flag is not None and (self._flag_host is None or self._flag_host.shape != flag.shape):
            self._flag_host = wp.empty(flag.shape, dtype=flag.dtype, device="cpu", pinned=True)
        # on the device's stream, which runs the block's launches (or graph) in order before the copies
        stream = self.q.device.stream
        for host, dev in zip(self._host, (self.q, self.qd, self.case)):
            wp.copy(host, dev, count=int(n) * int(np.prod(dev.shape[1:])), stream=stream)
        if flag is not None:
            wp.copy(self._flag_host, flag, stream=stream)
        self._event = stream.record_event()

    def finish(self):
        """The rows (and flag values) queued by :meth:`start_copy`, once copied: (q, qd, case) as :meth:`numpy`
        gives them, and the flag's values (None without a flag)."""
        n, flag = self._pending
        if not self.q.device.is_cuda:
            return self.numpy(n), (None if flag is None else flag.numpy().copy())
        wp.synchronize_event(self._event)
        rows = tuple(h.numpy()[:n].copy() for h in self._host)
        return rows, (None if flag is None else self._flag_host.numpy().copy())


def particle_state_numpy(state: State, n_particles: int):
    """Host copies of particle positions [m], velocities [m/s], angular velocities [rad/s]."""
    return (state.particle_q.numpy()[:n_particles], state.particle_qd.numpy()[:n_particles],
            state.particle_w.numpy()[:n_particles])


def set_particle_state(state: State, q=None, qd=None, w=None):
    """Overwrite particle state from the host (outside the step loop) and resync the stage buffers."""
    for arr, val in ((state.particle_q, q), (state.particle_qd, qd), (state.particle_w, w)):
        if val is not None and len(val):
            wp.copy(arr, wp.array(np.asarray(val, dtype=np.float64).reshape(-1, 3), dtype=wp.vec3d, device=arr.device))
    state.sync_stage()


def foh_propagator(omega, zeta, interval: float, at=None) -> np.ndarray:
    """Exact first-order-hold discretisation of q'' + 2 zeta omega q' + omega^2 q = u(t) over ``interval``
    [s] with u linear between its end values: ``x1 = Phi x0 + Gamma_0 u0 + Gamma_1 u1``, x = (q, q').
    Returns (..., 8): Phi row-major (4), Gamma_0 (2), Gamma_1 (2). With ``at`` (fractions of the interval), the
    same from the interval's start to each of those times, u still linear over the whole interval: (..., len(at),
    8)."""
    from scipy.linalg import expm

    om = np.asarray(omega, dtype=np.float64)
    ze = np.broadcast_to(np.asarray(zeta, dtype=np.float64), om.shape)
    fractions = [1.0] if at is None else [float(x) for x in at]
    out = np.zeros(om.shape + (len(fractions), 8))
    h = float(interval)
    for idx in np.ndindex(om.shape):
        M = np.zeros((4, 4))
        M[0, 1] = 1.0
        M[1, 0] = -om[idx] ** 2
        M[1, 1] = -2.0 * ze[idx] * om[idx]
        M[1, 2] = 1.0
        M[2, 3] = 1.0 / h
        for j, x in enumerate(fractions):
            E = expm(M * (h * x))
            phi, ga, gb = E[:2, :2], E[:2, 2], E[:2, 3]
            out[idx + (j,)] = np.concatenate([phi.ravel(), ga - gb, gb])
    return out[..., 0, :] if at is None else out


def ledger_quadrature(omega, zeta, interval: float) -> np.ndarray:
    """What the subcycled close needs for its ledger's drive work and modal damping over an interval: the
    propagators of :func:`foh_propagator` to the 3 Gauss-Legendre nodes, each followed by its node (a fraction of
    the interval) and weight: (..., 3, 10)."""
    from .linear import GAUSS3

    prop = foh_propagator(omega, zeta, interval, at=[x for x, _ in GAUSS3])
    nodes = np.broadcast_to(np.array([[x, w] for x, w in GAUSS3]), prop.shape[:-1] + (2,))
    return np.concatenate([prop, nodes], axis=-1)


def default_lanes(n_cells: int, n_cases: int, max_count: int, layout: str, sm_count: int) -> int:
    """The subcycled solver's default threads per particle for ``n_cells`` cells of up to ``max_count`` particles
    in ``n_cases`` cases on a device of ``sm_count`` SMs (0: the CPU, one). 8 for up to 160 cells; else 4 in the
    item layout; in the owner layout 2 while its blocks and the cases' close blocks fit one wave at the
    default launch bound (5 blocks of 64 threads per SM for 28 particles), else 1: a warp a cell, twice the blocks
    per SM (16 cases of the paper's 80 cells: one wave of 1296 blocks on an H200's 132 SMs, 20 % faster than
    two waves at 2 lanes; benchmarks/RESULTS.md)."""
    if sm_count <= 0:
        return 1
    if n_cells <= 160:
        return 8
    if layout == "items":
        return 4
    if n_cells + n_cases <= sm_count * _resident_blocks(_block_threads(max_count, 2), layout):
        return 2
    return 1


def _block_dim(max_count: int, lanes: int) -> int:
    """The subcycled kernel's block size for cells of up to ``max_count`` particles at ``lanes`` threads each:
    whole warps."""
    return -(-max(max_count, 1) * lanes // 32) * 32


def _block_threads(max_count: int, lanes: int) -> int:
    """The subcycled kernel's launch bound in threads for cells of up to ``max_count`` particles at ``lanes``
    threads each (the block size rounded up to a power of two)."""
    dim = _block_dim(max_count, lanes)
    return next(b for b in (32, 64, 128, 256, 512) if b >= dim)


def _resident_blocks(threads: int, layout: str) -> int:
    """Blocks of ``threads`` per SM that the subcycled kernel's default launch bound keeps resident where the cells
    do not fit one block per SM: 320 threads in the owner layout (168 registers each), 512 in the item layout."""
    return max(1, (512 if layout == "items" else 320) // threads)


class SolverSubcycle:
    """Subcycled coupling (an option; :class:`SolverRK4` is the reference): the beam is advanced exactly
    once every ``n_sub`` particle steps under the interval-mean cell loads, and the particles take
    ``n_sub`` RK4 steps inside one launch against the cells' Taylor-predicted motion
    (:mod:`warpdamp.kernels.subcycle`); the same launch updates the modes and the ledger, so an interval is
    one launch (and a recorder sample :meth:`sample` one more, or none in :func:`record_block`). Beam cases
    only.

    Args:
        model: the model (all cases of kind beam)
        n_sub: particle steps per coupling interval
        lanes: threads per particle on CUDA, a power of two up to 32, which test its contact candidates at a
            list rebuild and set the block size, ``lanes`` threads per particle (default: :func:`default_lanes`,
            8 for one or two cases of the paper's 80 cells, 2 or 1 for batches; measured on an H200, see
            benchmarks/RESULTS.md); 1 on the CPU
        use_graph: on CUDA, replay the intervals between recorder samples as one CUDA graph
        skin: contact-list skin [m] (default: a tenth of the smallest particle radius, a fifth in the item
            layout); a particle faster than ``skin / (4 list_steps dt)`` makes :meth:`check` raise
        list_steps: steps between contact-list rebuilds (default: ``min(n_sub, 5)``, ``min(n_sub, 10)`` in the
            item layout; lists are also rebuilt at every interval start): either way 6.25 m/s for the paper's
            balls at 10 steps per interval
        min_blocks: on CUDA, thread blocks to keep resident per SM (the kernel's launch bound; more blocks
            means fewer registers per thread). Default: 1 while the cells fit one wave of blocks, else as
            320 // (block size) in the owner layout (10 blocks of 32 threads at 1 lane, 5 of 64 at 2: the best
            16-case packings measured on an H200; the compiler holds either launch bound to 168 registers per
            thread, with spills, see benchmarks/RESULTS.md) and 512 // (block size) in the item layout (128
            registers).
        contact_precision: "float64" (default) or "float32" for the contact law (overlaps, gaps and
            relative velocities stay float64; benchmarks/RESULTS.md gives the measured agreement)
        phase_clocks: profiling build of the particle kernel that sums each cell's cycles per phase into
            ``clock`` (CUDA; ``benchmarks/profile_subcycle.py``)
        law: profiling only: another contact law for the particle kernel (see
            :func:`warpdamp.kernels.subcycle.subcycle_particles_kernel`)
        layout: the particle kernel's contact layout, "items" (each pair of cell mates evaluated once, then
            summed per particle) or "owner" (each particle's lanes evaluate its own candidates, pairs from both
            sides, and advance it: one barrier per stage); the same physics either way, bitwise on the CPU.
            Default: "owner" (on the CPU one lane: no item pass, 22 % faster; on an H200 9 % faster for one
            case and 2.1x for 16, benchmarks/RESULTS.md)
        threads: on the CPU, the cells' particle work of a launch split over this many threads (contiguous ranges
            of cells with about the same number of particles, each range run by its own copy of the kernel), and
            the interval's close, which needs every cell's integrals, run after them; bitwise the one-thread
            run. Default 1. CUDA runs every cell at once and takes 1 only.
    """

    #: the model's arrays a particle launch reads (a CPU launch's packed arguments are found again by their ids)
    _MODEL_ARRAYS = ("particle_radius", "particle_mass", "particle_inv_inertia", "cell_case", "cell_particle_start",
                     "cell_particle_count", "plane_normal", "plane_offset", "case_contact", "case_cell_start",
                     "cell_psi", "cell_dpsi", "modal_omega", "modal_zeta", "modal_mass", "drive_psi", "drive_samples")

    def __init__(self, model: Model, n_sub: int = 10, lanes: int | None = None, use_graph: bool = True,
                 skin: float | None = None, min_blocks: int | None = None, contact_precision: str = "float64",
                 list_steps: int | None = None, phase_clocks: bool = False, law=None, layout: str | None = None,
                 threads: int | None = None):
        from .kernels.subcycle import (
            CLOCK_COLUMNS,
            INTERVAL_COLUMNS,
            MAX_BLOCK,
            MAX_CANDIDATES,
            MAX_CELL_PARTICLES,
            MAX_MODES,
            subcycle_particles_kernel,
        )

        if np.any(model.host["case_kind"] != 0):
            raise ValueError("subcycled coupling needs beam cases (rig cases use the per-stage solver)")
        self.model = model
        self.n_sub = int(n_sub)
        if self.n_sub < 1:
            raise ValueError("subcycle steps must be >= 1")
        counts = model.host["cell_particle_count"]
        max_count = int(counts.max()) if len(counts) else 0
        n_planes = int(model.host["shape"].n_planes)
        if max_count > MAX_CELL_PARTICLES or max_count + n_planes > MAX_CANDIDATES:
            raise ValueError(f"subcycled coupling holds at most {MAX_CELL_PARTICLES} particles per cell (and "
                             f"{MAX_CANDIDATES} cell mates and planes per particle); this model has {max_count} in "
                             "a cell and needs the per-stage coupling (run.coupling = \"stage\")")
        if model.n_modes > MAX_MODES:
            raise ValueError(f"subcycled coupling holds at most {MAX_MODES} modes; this model has {model.n_modes} "
                             "and needs the per-stage coupling (run.coupling = \"stage\")")
        cuda = model.device.is_cuda
        # thread blocks: CUDA, or (for tests of the CUDA algorithm) CPU blocks of cooperative fibers
        blocks = cuda or (bool(wp.config.enable_cpu_blocks) and lanes is not None)
        if layout is None:
            layout = "owner"
        if lanes is None:
            lanes = default_lanes(model.n_cells, model.n_cases, max_count, layout,
                                  model.device.sm_count if cuda else 0)
        lanes = int(lanes) if blocks else 1
        if lanes < 1 or lanes > 32 or lanes & (lanes - 1):
            raise ValueError(f"lanes must be a power of two from 1 to 32, got {lanes}")
        # groups of `lanes` threads, one per particle, filling whole warps, at most MAX_BLOCK threads
        while lanes > 1 and _block_dim(max_count, lanes) > MAX_BLOCK:
            lanes //= 2
        self.lanes = lanes
        self.block_dim = _block_dim(max_count, lanes) if blocks else 1
        self.max_threads = _block_threads(max_count, lanes) if blocks else 32
        if min_blocks is None:
            sms = model.device.sm_count if cuda else 0
            min_blocks = 1 if model.n_cells <= sms or not cuda else _resident_blocks(self.max_threads, layout)
        self.min_blocks = int(min_blocks)
        # one-thread blocks (the CPU) evaluate each pair once in the owner layout with the float64 law
        self.serial = layout == "owner" and self.block_dim == 1 and contact_precision == "float64" and law is None
        self._kernel = subcycle_particles_kernel(self.max_threads, self.min_blocks, contact_precision, phase_clocks,
                                                 law, lanes=self.lanes, layout=layout, serial=self.serial)
        self.layout = layout
        self.contact_precision = contact_precision
        radius = model.host.get("particle_radius")
        r_min = float(np.min(radius)) if radius is not None and len(radius) else 1.0e-3
        # the item layout rebuilds its lists in three passes and evaluates one item per thread whatever the skin:
        # half as many rebuilds at twice the skin (the same speed limit); the owner layout's lanes walk their
        # lists, which a larger skin lengthens
        items = layout == "items"
        self.skin = float(skin) if skin is not None else (0.2 if items else 0.1) * r_min
        self.list_steps = int(list_steps) if list_steps is not None else min(self.n_sub, 10 if items else 5)
        if self.list_steps < 1:
            raise ValueError("list_steps must be >= 1")
        self.use_graph = bool(use_graph) and cuda
        self._reference = SolverRK4(model, use_graph=False)
        d = model.device
        # each cell's interval integrals, then its impulse on every mode (the close reads them in one wave), indexed
        # [cell, column] and stored column by column (a transposed view), so that the close's threads, a cell each,
        # read consecutive doubles (a warp's load one or two L2 lines, not 32 rows)
        self.cell_int = wp.zeros((INTERVAL_COLUMNS + model.n_modes, max(model.n_cells, 1)), dtype=wp.float64,
                                 device=d).transpose()
        # the interval's close: blocks done per case, then (batches of several cases) blocks done in the launch,
        # each reset by its last
        self.close_count = wp.zeros(model.n_cases + 1, dtype=wp.int32, device=d)
        # a recorder sample's cell terms (F_z, M_x, kinetic, potential, elastic), and the record arrays of a
        # launch that samples nothing
        self.cell_sample = wp.zeros((5, max(model.n_cells, 1)), dtype=wp.float64, device=d).transpose()  # (as cell_int)
        self._no_record = tuple(wp.zeros((1, 1, 1), dtype=wp.float64, device=d) for _ in range(3))
        self.modal_qdd = wp.zeros((model.n_cases, model.n_modes), dtype=wp.float64, device=d)
        # [0] particle stages too fast for the contact lists, [1] list rebuilds over the item capacity (items
        # layout) or particle lists over their room (owner layout)
        self.flag = wp.zeros(2, dtype=wp.int32, device=d)
        # the cycles per phase of each cell's particle launches, summed (profiling builds, ``phase_clocks``)
        self.clock = wp.zeros((max(model.n_cells, 1) if phase_clocks else 1, CLOCK_COLUMNS), dtype=wp.int64, device=d)
        h = model.host
        prop = foh_propagator(h["modal_omega"], h["modal_zeta"], self.n_sub * model.dt)
        self.propagator = wp.array(prop, dtype=wp.float64, device=d)
        self.quadrature = wp.array(ledger_quadrature(h["modal_omega"], h["modal_zeta"], self.n_sub * model.dt),
                                   dtype=wp.float64, device=d)
        self._dt = wp.float64(model.dt)
        self._g = wp.vec3d(*model.gravity)
        self._graphs = {}
        # the states the cell predictor holds, by id (each held, so that no later state can take its id)
        self._ready = {}
        self._phase_clocks = bool(phase_clocks)
        self._launches = {}  # the CPU's packed launches, by kernel, cells, flags and arrays
        self._split_cells(threads, cuda, contact_precision, phase_clocks, law)

    def _split_cells(self, threads, cuda: bool, contact_precision: str, phase_clocks: bool, law):
        """The cell ranges of ``threads`` (see the class), their kernel copies and their own counters."""
        from .kernels.subcycle import subcycle_particles_kernel

        threads = 1 if threads is None else threads
        if int(threads) != threads or threads < 1:
            raise ValueError(f"threads must be a whole number >= 1, got {threads!r}")
        threads = int(threads)
        if threads > 1 and (cuda or self.block_dim != 1):
            raise ValueError("threads splits the cells over CPU threads; a CUDA launch (or a CPU launch of "
                             "cooperative thread blocks) runs every cell at once: leave it at 1 there")
        m = self.model
        counts = np.asarray(m.host["cell_particle_count"], dtype=np.int64)
        threads = min(threads, max(m.n_cells, 1))
        # contiguous ranges of cells with about the same number of particles each
        edges = np.searchsorted(np.cumsum(counts), np.arange(1, threads) * counts.sum() / threads, side="right")
        bounds = np.unique(np.concatenate([[0], edges, [m.n_cells]]))
        self.cell_ranges = [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
        self.threads = len(self.cell_ranges) if threads > 1 and m.n_particles else 1
        if self.threads == 1:
            return
        d = m.device
        self._thread_kernels = [self._kernel] + [
            subcycle_particles_kernel(self.max_threads, self.min_blocks, contact_precision, phase_clocks, law,
                                      lanes=self.lanes, layout=self.layout, serial=self.serial, thread_slot=k)
            for k in range(1, self.threads)]
        n_cases = m.n_cases
        # each range's own counters: a sampling launch's cell blocks count their arrivals (never a closer: the
        # counts they are compared with are -1), and its speed flags, added to ``flag`` after the launch
        self._never = wp.full(n_cases, -1, dtype=wp.int32, device=d)
        self._thread_counts = [wp.zeros(n_cases + 1, dtype=wp.int32, device=d) for _ in range(self.threads)]
        self._thread_flags = [wp.zeros(2, dtype=wp.int32, device=d) for _ in range(self.threads)]
        # the close after them: every case's cells counted as arrived, so that its case block closes it
        arrived = np.zeros(n_cases + 1, dtype=np.int32)
        arrived[:n_cases] = m.host["case_cell_count"]
        self._arrived = wp.array(arrived, dtype=wp.int32, device=d)
        # each range's rows of the per-cell outputs (views made once, so that its packed launches are found again)
        self._range_views = [(self.cell_int[a:b], self.cell_sample[a:b],
                              self.clock[a:b] if phase_clocks else self.clock) for a, b in self.cell_ranges]
        self._pool = ThreadPoolExecutor(max_workers=self.threads - 1, thread_name_prefix="warpdamp-cells")
        self._copies_loaded = False

    def check(self):
        """Raise if a particle moved too fast for the contact lists, or the contact candidates overflowed the
        kernel's room for them (a cell's items, or a particle's list), since the solver was made."""
        self.check_flags(self.flag.numpy())

    def check_flags(self, flags):
        """:meth:`check` on a host copy of ``flag`` (see :meth:`RecordBuffer.start_copy`)."""
        from .kernels.subcycle import ITEM_CAPACITY, LIST_INTS, MAX_CANDIDATES

        n, over = (int(x) for x in np.asarray(flags)[:2])
        if over:
            room = (f"{over} contact-list rebuilds found more than {ITEM_CAPACITY} contact candidates in a cell"
                    if self.layout == "items" else
                    f"{over} particle lists at rebuilds held more contact candidates than their room "
                    f"({LIST_INTS} // particles of the cell, at most {MAX_CANDIDATES})")
            raise RuntimeError(f"subcycled coupling: {room}, so contacts were dropped and the record after "
                               "that point is not valid; use the per-stage coupling (run.coupling = \"stage\")")
        if n:
            raise RuntimeError(f"subcycled coupling: {n} particle stages faster than skin / (4 list_steps dt) = "
                               f"{self.skin / (4 * self.list_steps * self.model.dt):.3g} m/s, so a contact may "
                               "have been missed; raise run.contact_skin (now "
                               f"{self.skin:.3g} m) or lower run.list_steps (now {self.list_steps}), or use the "
                               "per-stage coupling (run.coupling = \"stage\")")

    def evaluate(self, state: State):
        """Cell kinematics and loads of the current state (see :meth:`SolverRK4.evaluate`). With thread
        blocks (CUDA), once the cell predictor holds this state (after :meth:`initialize` or an interval),
        the particle kernel evaluates the contact items of the state in one launch and writes the cells'
        reaction force, moment and contact elastic energy (``cell_load`` columns 0, 1, 4, which
        :meth:`initialize` reads); otherwise the per-stage reference evaluation, which on the one-thread
        CPU block costs no more than the kernel's list rebuild (``benchmarks/profile_subcycle.py``)."""
        wp.copy(state.stage_mq, state.modal_q)
        wp.copy(state.stage_mqd, state.modal_qd)
        if not (self.block_dim > 1 and id(state) in self._ready and self.model.n_particles):
            self._reference.evaluate(state)
            return
        self._reference._kinematics(state, 0.0)
        self._particles(state, 1, eval_only=True, out=state.cell_load)

    def sample(self, state: State, buf: RecordBuffer, row: int):
        """Write the sample of ``state`` into row ``row`` of ``buf`` (the columns of ``record_sample``): once the
        cell predictor holds this state, one eval-only launch of the particle kernel, whose last block of each
        case writes the case's row (the sample costs one graph node); otherwise the per-stage sample."""
        if id(state) not in self._ready:
            wp.copy(state.stage_mq, state.modal_q)
            wp.copy(state.stage_mqd, state.modal_qd)
            self._reference.sample(state, buf, row)
            return
        self._particles(state, 1, eval_only=True, sample=(buf, int(row)))

    def initialize(self, state: State):
        """Modal accelerations at the current state, from which the particle kernel's cells predict their motion
        (call after the host set the state)."""
        m = self.model
        h = m.host
        self.evaluate(state)
        load = np.zeros((m.n_cases, m.n_modes))
        if m.n_cells:
            cl = state.cell_load.numpy()[: m.n_cells]
            psi = h["cell_psi"] * cl[:, :1] + (h["cell_dpsi"] * cl[:, 1:2] if m.moment_feedback else 0.0)
            np.add.at(load, h["cell_case"], psi)
        t = float(state.step.numpy()[0]) * m.dt
        from .drive import interpolate_catmull_rom

        f = np.array([float(interpolate_catmull_rom(s, m.drive_rate, np.array([t]))[0])
                      for s in m.drive_samples.numpy()])
        q, qd = state.modal_q.numpy(), state.modal_qd.numpy()
        om, ze, ms = h["modal_omega"], h["modal_zeta"], h["modal_mass"]
        qdd = (h["drive_psi"] * f[:, None] + load) / ms - 2 * ze * om * qd - om**2 * q
        self.modal_qdd.assign(qdd)
        # load the particle kernel for its block size outside any graph capture: zero steps leave the
        # state as it is
        self._particles(state, 0)
        self._ready[id(state)] = state

    def _particles(self, state: State, n_sub: int, eval_only: bool = False, out=None, close: bool = False,
                   at_rest: bool = False, sample=None):
        """One launch of the particle kernel: ``n_sub`` steps against the cells' predicted motion (held at rest
        with ``at_rest``), or the eval-only launch; with ``close`` the whole interval (its modal update and
        ledger too, and the step counter), with ``sample = (buf, row)`` (eval-only) a recorder sample; these two
        run without particles as well. With ``threads`` > 1 the cell blocks run as one launch per cell range,
        concurrently, then the case blocks close the interval and write the sample in a launch of their own."""
        m = self.model
        rec = (sample[0].q, sample[0].qd, sample[0].case) if sample is not None else self._no_record
        if not (m.n_particles or close or sample is not None):
            return
        whole = close or sample is not None
        flags = (int(n_sub), int(eval_only), int(at_rest), int(close), -1 if sample is None else sample[1])
        cell_int = self.cell_int if out is None else out
        if self.threads == 1:
            self._launch(self._kernel, state, (0, m.n_cells), m.n_cases if whole else 0, flags, cell_int,
                         self.close_count, m.case_cell_count, self.flag, self.clock, self.cell_sample, rec)
            return
        # the cell blocks, one range per thread (their sample evaluations too, but no close), then the case blocks
        part = (flags[0], flags[1], flags[2], 0, flags[4])

        def cells(k: int):
            a, b = self.cell_ranges[k]
            if part[4] >= 0:
                self._thread_counts[k].zero_()
            ci, cs, ck = self._range_views[k] if out is None else (cell_int[a:b], *self._range_views[k][1:])
            self._launch(self._thread_kernels[k], state, (a, b), 0, part, ci, self._thread_counts[k], self._never,
                         self._thread_flags[k], ck, cs, self._no_record)

        if not self._copies_loaded:  # compiled (once) and loaded here, one after another, not in the threads
            for kernel in self._thread_kernels:
                kernel.module.load(m.device, self.block_dim)
            self._copies_loaded = True
        jobs = [self._pool.submit(cells, k) for k in range(1, self.threads)]
        try:
            cells(0)
        finally:  # a stop (Ctrl-C, SIGTERM) waits for the other threads' cells: no thread writes after it
            wait(jobs)
        for job in jobs:
            job.result()
        for f in self._thread_flags:
            hit = f.numpy()
            if hit.any():
                self.flag.assign(self.flag.numpy() + hit)
                f.zero_()
        if whole:
            wp.copy(self.close_count, self._arrived)
            self._launch(self._kernel, state, (0, 0), m.n_cases, flags, cell_int, self.close_count,
                         m.case_cell_count, self.flag, self.clock, self.cell_sample, rec)

    def _launch(self, kernel, state: State, cells: tuple, n_case_blocks: int, flags: tuple, cell_int, close_count,
                arrivals, flag, clock, cell_sample, rec):
        """The particle kernel's launch over the cell blocks ``cells = (first, end)`` (views of the per-cell
        arrays from ``first``) and ``n_case_blocks`` case blocks after them; ``flags`` = (steps, eval_only, at_rest,
        close, sample row); ``arrivals``: the per-case counts a block's arrival is compared with."""
        m = self.model
        a, b = cells
        n_sub, eval_only, at_rest, close, row = flags

        cpu = not m.device.is_cuda
        if cpu:  # a CPU launch replays its packed arguments (packing ~50 of them costs ~0.1 ms a launch)
            held = (state.modal_q, state.modal_qd, state.energy, state.step, state.particle_q, state.particle_qd,
                    state.particle_w, state.stage_q, state.stage_qd, state.stage_w, cell_int, close_count, arrivals,
                    flag, clock, cell_sample, *rec, *(getattr(m, n) for n in self._MODEL_ARRAYS))
            key = (id(kernel), a, b, n_case_blocks, n_sub, eval_only, at_rest, close, row >= 0, m.friction_rate,
                   m.drive_rate, m.moment_feedback, *map(id, held))
            cmd = self._launches.get(key)
            if cmd is not None:
                if row >= 0:
                    cmd[0].set_param_by_name("sample_row", row)
                cmd[0].launch()
                return

        def view(x):  # the range's rows of a per-cell array (the whole array for every cell, or for none)
            return x if b == a or (a == 0 and b == m.n_cells) else x[a:b]

        cmd = wp.launch(kernel, dim=(b - a + n_case_blocks, self.block_dim),
                        inputs=[m.particle_radius, m.particle_mass, m.particle_inv_inertia, view(m.cell_case),
                                view(m.cell_particle_start), view(m.cell_particle_count), m.plane_normal,
                                m.plane_offset, m.case_contact, wp.float64(m.friction_rate), self._g, self._dt, n_sub,
                                self.lanes, wp.float64(self.skin), self.list_steps, eval_only, at_rest, close, row,
                                int(b - a), m.case_cell_start, arrivals, view(m.cell_psi), view(m.cell_dpsi),
                                m.modal_omega, m.modal_zeta, m.modal_mass, m.drive_psi, m.drive_samples,
                                wp.float64(m.drive_rate), wp.float64(1.0 if m.moment_feedback else 0.0),
                                self.propagator, self.quadrature],
                        outputs=[state.modal_q, state.modal_qd, self.modal_qdd, state.energy, state.step, close_count,
                                 state.particle_q, state.particle_qd, state.particle_w, state.stage_q, state.stage_qd,
                                 state.stage_w, cell_int, flag, clock, cell_sample, *rec],
                        block_dim=self.block_dim, device=m.device, record_cmd=cpu)
        if cpu:
            self._launches[key] = (cmd, held)  # held: no array of the key can give its id to another
            cmd.launch()

    def checkpoint_arrays(self, state: State) -> dict:
        """What the solver carries from one interval to the next besides ``state``, for a record's checkpoint:
        name -> (array, units). The cell predictor's modal accelerations, which the interval's close leaves (or
        :meth:`initialize` makes, here, where the predictor does not hold ``state`` yet, as the next interval
        would)."""
        if id(state) not in self._ready:
            self.initialize(state)
        return {"modal_qdd": (self.modal_qdd, "m/s^2")}

    def restore(self, state: State, arrays: dict):
        """Go on from a checkpoint: ``state`` holds its state, ``arrays`` the host copies of
        :meth:`checkpoint_arrays` (name -> NumPy array); the cell predictor then holds ``state``."""
        self.modal_qdd.assign(np.asarray(arrays["modal_qdd"], dtype=np.float64))
        self._particles(state, 0)  # loads the kernel outside any graph capture, as initialize does
        self._ready[id(state)] = state

    def advance_particles_at_rest(self, state: State, n_steps: int):
        """``n_steps`` RK4 steps of the particles in cells held at rest (no beam update): the settle.
        The next :meth:`step` re-initializes the cell predictor from the modal state."""
        self._ready.pop(id(state), None)
        self._particles(state, n_steps, at_rest=True)

    def _interval(self, state: State, sample=None):
        """One coupling interval: one launch of the particle kernel, which also closes it, and with ``sample =
        (buf, row)`` first writes the recorder sample of the state it starts from into that row."""
        self._particles(state, self.n_sub, close=True, sample=sample)

    def step(self, state: State, n_steps: int = 1):
        """Advance by ``n_steps`` particle steps (a multiple of ``n_sub``)."""
        n_steps = int(n_steps)
        if n_steps % self.n_sub:
            raise ValueError(f"subcycled solver: {n_steps} steps is not a multiple of {self.n_sub}")
        if id(state) not in self._ready:
            self.initialize(state)
        n_int = n_steps // self.n_sub
        if self.use_graph and n_int > 1:
            key = (id(state), n_int)
            if key not in self._graphs:
                with wp.ScopedCapture(device=self.model.device) as capture:
                    for _ in range(n_int):
                        self._interval(state)
                self._graphs[key] = (capture.graph, state)
            wp.capture_launch(self._graphs[key][0])
            return
        for _ in range(n_int):
            self._interval(state)


def record_block(solver, state: State, buf: RecordBuffer, n_rows: int, every: int):
    """Advance ``state`` by ``n_rows * every`` steps, sampling it into rows ``0 .. n_rows - 1`` of ``buf``
    after every ``every`` steps. On CUDA with graphs the whole block (steps and samples) is one captured
    CUDA graph, replayed without host work; elsewhere the launches run eagerly. With the subcycled solver a
    row's sample is taken by the launch of the next interval (from the state it starts from: the same
    evaluation as a sample launch's), the last row's by a sample launch. The kernels must have been loaded
    (one eager step and sample) before the first capture."""
    n_rows, every = int(n_rows), int(every)
    if n_rows < 1:
        return
    sub = isinstance(solver, SolverSubcycle)
    if sub:
        if every % solver.n_sub:
            raise ValueError(f"subcycled solver: {every} steps per sample is not a multiple of {solver.n_sub}")
        if id(state) not in solver._ready:
            solver.initialize(state)

    def launch_all():
        if sub:  # each row's sample rides on the next interval's launch; the last row's is a launch of its own
            for r in range(n_rows):
                for k in range(every // solver.n_sub):
                    solver._interval(state, sample=(buf, r - 1) if r and not k else None)
            solver.sample(state, buf, n_rows - 1)
            return
        launches = solver._recorded_step(state)
        for r in range(n_rows):
            for _ in range(every):
                for cmd in launches:
                    cmd.launch()
            buf.sample(solver, state, r)

    if not solver.use_graph:
        launch_all()
        return
    key = ("record", id(state), id(buf), n_rows, every)
    if key not in solver._graphs:
        with wp.ScopedCapture(device=solver.model.device) as capture:
            launch_all()
        solver._graphs[key] = (capture.graph, state, buf)  # held with the graph that holds their arrays
    wp.capture_launch(solver._graphs[key][0])
