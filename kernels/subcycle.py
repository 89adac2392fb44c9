"""The subcycled coupling (an option; per-stage RK4 in :mod:`.modal` is the reference).

The beam is advanced once per coupling interval of ``n_sub`` particle steps, and the whole interval is one
launch of ``subcycle_particles``, one thread block per cell (a graph node costs ~5 µs on an H100, a tenth of
an interval):

1. the cell predictor: each block's cell heave and tilt over the coming interval as the Taylor polynomial of
   the modal state at its start, ``w(tau) = w + w_d tau + w_dd tau^2 / 2`` (and the same for theta), with the
   modal accelerations from the modal equations under the latest cell loads;
2. ``n_sub`` RK4 steps of all particles of the cell against that motion; the block writes the cell's interval
   integrals of its reactions and dissipated powers;
3. the close: the block that finishes a case's interval last makes the exact (first-order-hold) update of
   every mode of the case over the interval, under the drive and the interval-mean cell loads, and adds the
   interval's ledger terms; the launch's last block advances the step counter.

Inside the interval nothing but the cell's own block is touched, so the interval costs one launch of
latency-bound work rather than a chain of launches per stage or per interval. In ``subcycle_particles`` the
cell's particle state lives in shared memory. Every ``list_steps`` steps, groups of ``lanes`` threads (one group per
particle, in one warp) find each particle's candidates within a skin (cell mates and planes closer than
``skin``) by warp ballots. Two layouts of the contact work (``layout``):

* "items": the candidates become the cell's contact items, every pair of cell mates once, then every
  particle-plane candidate (from the next warp boundary). At every RK stage each thread evaluates whole items (a
  warp runs one contact law), then each particle's group sums its items in candidate order (a lane takes every
  ``lanes``-th, one warp butterfly adds the lanes) and its lanes advance it (position, velocity and spin a lane
  each); one barrier after each of the two phases.
* "owner": the candidates stay each particle's list (one pass, one barrier). At every RK stage each particle's
  group evaluates its own list (a pair from both sides; the kinematics per kind of contact, then one law for
  both), one butterfly sums it (its first level trades halves, so that the force ends in the group's lower lanes
  and the torque in its upper ones, three values a level), and its lanes advance the particle (position, velocity
  and spin a lane each, each in a lane that holds what it needs): one phase, one barrier. The cell's heave and
  tilt at each stage come from a small table of the block, made one step ahead by four threads.

A particle faster than ``skin / (4 list_steps dt)`` raises a flag, so that no contact can be missed silently,
and a rebuild whose candidates overflow the room for them (``ITEM_CAPACITY`` items of a cell, or a particle's
list) raises another. On the CPU the kernel runs one lane per block: the same code, the same contacts, summed in
the order of the per-stage kernel; with ``wp.config.enable_cpu_blocks`` it runs the CUDA block algorithm on
cooperative CPU fibers (the tests do).
"""

import warp as wp

from . import contact, contact_f32
from .excitation import catmull_rom
from .modal import rk4_next_c, rk4_weight

wp.set_module_options({"enable_backward": False, "max_unroll": 0})

#: columns of a cell's interval integrals: int F_z dt [N s], int M_x dt [N m s], dissipated normal and
#: friction energy [J], elastic energy at the interval end [J], int F_z w_d dt [J], int M_x theta_d dt [J]
INTERVAL_COLUMNS = 7
_interval_vec = wp.types.vector(length=INTERVAL_COLUMNS, dtype=wp.float64)
#: most particles per cell that the shared-memory kernel holds
MAX_CELL_PARTICLES = 48
#: most contact items per cell: pairs of cell mates within the skin (each pair once) and particle-plane
#: candidates within the skin
ITEM_CAPACITY = 352
#: most threads per block (the kernel's launch bound)
MAX_BLOCK = 512
#: doubles of shared state per particle: two buffers of the stage q, qd, w (0-8 and 9-17, read and written
#: alternately by the RK stages), base q, qd, w (18-26), RK4 sums (27-35), radius [m], mass [kg], inverse
#: inertia [1/(kg m^2)], inverse mass [1/kg] (36-39), one pad (an odd stride keeps the doubles of a warp's
#: 16 particles in distinct shared-memory banks)
STRIDE = 41
#: doubles of shared result per contact item: force on its first particle, torque on it, torque on the
#: second particle of a pair
ITEM_STRIDE = 9
_STRIDE = wp.constant(STRIDE)
_ITEM_STRIDE = wp.constant(ITEM_STRIDE)
_ITEM_CAP = wp.constant(ITEM_CAPACITY)
#: candidates a particle may have (cell mates plus planes): the item code's radix
MAX_CANDIDATES = 128
_CODE = wp.constant(MAX_CANDIDATES)
#: shared ints: item codes (particle * MAX_CANDIDATES + candidate: pairs with the lower index first, then planes),
#: then per particle its incoming pair items (those where it is the second particle), then per particle its
#: packed counts (own pairs + 2048 incoming pairs + 2048^2 planes), its packed first own and incoming
#: entries (own + 2048 incoming), its first plane item
_IN_BASE = wp.constant(ITEM_CAPACITY)
_NP_BASE = wp.constant(2 * ITEM_CAPACITY)
_OFF_BASE = wp.constant(2 * ITEM_CAPACITY + MAX_CELL_PARTICLES)
_OFFW_BASE = wp.constant(2 * ITEM_CAPACITY + 2 * MAX_CELL_PARTICLES)
#: the owner layout's per-particle candidate lists (particle p's at p * lcap, lcap = 800 // count, at most 128)
#: take the shared ints of the item layout's codes, incoming pairs, counts and offsets; their counts follow
LIST_INTS = 2 * ITEM_CAPACITY + 2 * MAX_CELL_PARTICLES
_LIST_INTS = wp.constant(LIST_INTS)
_LIST_COUNT = wp.constant(2 * ITEM_CAPACITY + 2 * MAX_CELL_PARTICLES)
_TWO_FIFTHS = wp.constant(wp.float64(0.4))
_P1 = wp.constant(2048)
_P2 = wp.constant(2048 * 2048)

_SYNC = """
#if defined(__CUDA_ARCH__)
__syncthreads();
#elif WP_TILE_BLOCK_DIM > 1
WP_TILE_SYNC();
#endif
"""


_SYNC_OR = """
#if defined(__CUDA_ARCH__)
return __syncthreads_or(pred);
#elif WP_TILE_BLOCK_DIM > 1
static int xch[WP_TILE_BLOCK_DIM];
int t = wp_cpu_get_thread_idx();
xch[t] = pred;
WP_TILE_SYNC();
int r = 0;
for (int k = 0; k < WP_TILE_BLOCK_DIM; ++k) r |= xch[k];
WP_TILE_SYNC();
return r != 0 ? 1 : 0;
#else
return pred != 0 ? 1 : 0;
#endif
"""


@wp.func_native(_SYNC_OR)
def _block_sync_or(pred: wp.int32) -> wp.int32:
    """A block barrier (:func:`block_sync`) that returns 1 in every thread where any thread of the block passed a
    nonzero ``pred``, else 0 (CUDA ``__syncthreads_or``); every thread of the block must take part."""
    ...


@wp.func_native(_SYNC)
def block_sync():
    """Barrier of the thread block (CUDA, or CPU blocks of cooperative fibers with
    ``wp.config.enable_cpu_blocks``; a no-op on a one-lane CPU block)."""
    ...


_FENCE = """
#if defined(__CUDA_ARCH__)
__threadfence();
#endif
"""


@wp.func_native(_FENCE)
def _fence():
    """Memory fence of the device (CUDA ``__threadfence``: this thread's global writes before it are seen by every
    block before its writes after it; a no-op on the CPU, whose launches run one block at a time). A lighter
    ``fence.acq_rel.gpu`` was timed on an H200 on 2026-12-20 with no gain (benchmarks/RESULTS.md) and not kept."""
    ...


_LOAD_L2 = """
#if defined(__CUDA_ARCH__)
return __ldcg(wp::address(a, i, j));
#else
return wp::index(a, i, j);
#endif
"""


@wp.func_native(_LOAD_L2)
def _load_l2(a: wp.array2d[wp.float64], i: wp.int32, j: wp.int32) -> wp.float64:
    """``a[i, j]`` read at the device's coherence point (CUDA ``__ldcg``: from L2, past this SM's L1), for the values
    other blocks of the launch wrote before their fence and count (the close's and the sample's reads, after the
    closer's own fence). Independent loads, in flight together: the float64 ``atomic_add(a, i, j, 0)`` these reads
    replace is a generic atomic whose shared-memory check branches on each result, so ptxas issued them one round
    trip after another (19 in a 13-mode close; benchmarks/RESULTS.md, 2026-12-24 night)."""
    ...


def _shared_buffer(ctype: str, size: int) -> str:
    """Native body of an accessor of a block's static shared buffer of ``size`` elements of ``ctype`` (CUDA
    shared memory; a static buffer on the CPU, whose launches run one block at a time)."""
    return f"""
#if defined(__CUDA_ARCH__)
__shared__ {ctype} buf[{size}];
#else
static {ctype} buf[{size}];
#endif
if (write) buf[idx] = val;
return buf[idx];
"""


_SHARED_F64 = _shared_buffer("double", MAX_CELL_PARTICLES * STRIDE)


@wp.func_native(_SHARED_F64)
def _shared_f64(idx: wp.int32, val: wp.float64, write: wp.int32) -> wp.float64:
    """The block's shared particle state (CUDA shared memory; a static buffer on the CPU, whose launches
    run one block at a time): element ``idx``, set to ``val`` first when ``write``. No barrier."""
    ...


_SHARED_ITEM = _shared_buffer("double", ITEM_CAPACITY * ITEM_STRIDE)


@wp.func_native(_SHARED_ITEM)
def _shared_item(idx: wp.int32, val: wp.float64, write: wp.int32) -> wp.float64:
    """The block's shared contact-item results of the item layout (as :func:`_shared_f64`, its own buffer, so
    that the owner layout, which never calls it, holds no room for them: 25 kB less shared memory a block)."""
    ...


_SHARED_I32 = _shared_buffer("int", 2 * ITEM_CAPACITY + 3 * MAX_CELL_PARTICLES)


@wp.func_native(_SHARED_I32)
def _shared_i32(idx: wp.int32, val: wp.int32, write: wp.int32) -> wp.int32:
    """The block's shared contact lists (as :func:`_shared_f64`)."""
    ...


# On CPU blocks of cooperative fibers (``wp.config.enable_cpu_blocks``, used by the tests to run the
# CUDA algorithm on the CPU) the warp intrinsics are emulated through a block-wide exchange buffer
# between two barriers, so there every lane of the block must take part, as it does in this kernel.
_GROUP_BALLOT = """
#if defined(__CUDA_ARCH__)
unsigned int b = __ballot_sync(0xffffffffu, pred != 0);
unsigned int shift = (threadIdx.x & 31u) & ~((unsigned int)lanes - 1u);
unsigned int m = lanes >= 32 ? 0xffffffffu : ((1u << lanes) - 1u);
return (int)((b >> shift) & m);
#elif WP_TILE_BLOCK_DIM > 1
static int xch[WP_TILE_BLOCK_DIM];
int t = wp_cpu_get_thread_idx();
xch[t] = pred != 0 ? 1 : 0;
WP_TILE_SYNC();
int base = t & ~(lanes - 1);
int b = 0;
for (int k = 0; k < lanes; ++k) b |= xch[base + k] << k;
WP_TILE_SYNC();
return b;
#else
return pred != 0 ? 1 : 0;
#endif
"""


@wp.func_native(_GROUP_BALLOT)
def _group_ballot(pred: wp.int32, lanes: wp.int32) -> wp.int32:
    """Bit ``k`` set where lane ``k`` of this thread's group of ``lanes`` (aligned in its warp) has
    ``pred``; all 32 lanes of the warp must take part."""
    ...


_vec6d = wp.types.vector(length=6, dtype=wp.float64)

_GROUP_SUM = """
wp::vec_t<6, wp::float64> r = v;
#if defined(__CUDA_ARCH__)
#pragma unroll
for (int o = lanes >> 1; o > 0; o >>= 1) {
#pragma unroll
    for (int k = 0; k < 6; ++k) r[k] += __shfl_xor_sync(0xffffffffu, r[k], o);
}
#elif WP_TILE_BLOCK_DIM > 1
static double xch[6 * WP_TILE_BLOCK_DIM];
int t = wp_cpu_get_thread_idx();
for (int k = 0; k < 6; ++k) xch[6 * t + k] = r[k];
WP_TILE_SYNC();
int base = t & ~(lanes - 1);
for (int k = 0; k < 6; ++k) {
    double a = 0.0;
    for (int l = 0; l < lanes; ++l) a += xch[6 * (base + l) + k];
    r[k] = a;
}
WP_TILE_SYNC();
#endif
return r;
"""


@wp.func_native(_GROUP_SUM)
def _group_sum(v: _vec6d, lanes: wp.int32) -> _vec6d:
    """Sum of ``v`` over this thread's group of ``lanes`` threads (aligned in its warp; a butterfly of the 6
    components together), the same to the bit in every lane of the group (each level of the xor butterfly adds the
    same two values in both lanes of a pair, and addition commutes); all 32 lanes of the warp must take part."""
    ...


_GROUP_SPLIT_SUM = """
wp::vec_t<6, wp::float64> r = v;
#if defined(__CUDA_ARCH__)
if (lanes > 1) {
    const int h = lanes >> 1;
    const bool upper = ((threadIdx.x & 31u) & (unsigned int)h) != 0u;
    // the first level trades halves: the lower lanes keep the force, the upper the torque (named values, not an
    // indexed array, which would live on the stack)
    double m0 = upper ? r[3] : r[0], m1 = upper ? r[4] : r[1], m2 = upper ? r[5] : r[2];
    const double g0 = upper ? r[0] : r[3], g1 = upper ? r[1] : r[4], g2 = upper ? r[2] : r[5];
    m0 += __shfl_xor_sync(0xffffffffu, g0, h);
    m1 += __shfl_xor_sync(0xffffffffu, g1, h);
    m2 += __shfl_xor_sync(0xffffffffu, g2, h);
#pragma unroll
    for (int o = h >> 1; o > 0; o >>= 1) {
        m0 += __shfl_xor_sync(0xffffffffu, m0, o);
        m1 += __shfl_xor_sync(0xffffffffu, m1, o);
        m2 += __shfl_xor_sync(0xffffffffu, m2, o);
    }
    r[0] = m0; r[1] = m1; r[2] = m2; r[3] = m0; r[4] = m1; r[5] = m2;
}
#elif WP_TILE_BLOCK_DIM > 1
static double xch[6 * WP_TILE_BLOCK_DIM];
int t = wp_cpu_get_thread_idx();
for (int k = 0; k < 6; ++k) xch[6 * t + k] = r[k];
WP_TILE_SYNC();
int base = t & ~(lanes - 1);
bool upper = lanes > 1 && ((t & (lanes >> 1)) != 0);
for (int k = 0; k < 6; ++k) {
    double a = 0.0;
    for (int l = 0; l < lanes; ++l) a += xch[6 * (base + l) + k];
    // the half a lane does not hold reads NaN here, so that a kernel that used it fails its tests
    r[k] = (lanes > 1 && ((k < 3) == upper)) ? NAN : a;
}
WP_TILE_SYNC();
#endif
return r;
"""


@wp.func_native(_GROUP_SPLIT_SUM)
def _group_split_sum(v: _vec6d, lanes: wp.int32) -> _vec6d:
    """The force (components 0-2) and torque (3-5) of ``v`` summed over this thread's group of ``lanes`` threads,
    the force in the group's lower half of lanes and the torque in its upper half (``lanes`` > 1; one lane holds
    both): the butterfly's first level trades halves, so that each later level moves three values, not six. The
    other half of a lane's result repeats the half it holds (NaN on the CPU's fibers, so that a kernel that read it
    fails its tests). All 32 lanes of the warp must take part."""
    ...


@wp.func
def _advance_parts(p: wp.int32, sub: wp.int32, ln: wp.int32, rd: wp.int32, wr: wp.int32, s: wp.int32,
                   f: wp.vec3d, tq: wp.vec3d, b: wp.float64, h6: wp.float64, dt: wp.float64, gravity: wp.vec3d,
                   v_lim: wp.float64, flag_out: wp.array[wp.int32]):
    """The RK4 stage of particle ``p``'s position, velocity and spin (:func:`_advance`) by the lanes of its group
    that hold what each part needs after :func:`_group_split_sum`: the position (no force) and the velocity (the
    force) in lanes 0 and 1 of the lower half (both in lane 0 with two lanes), the spin (the torque) in the first
    lane of the upper half; one lane advances all three."""
    j0 = wp.int32(0)
    j1 = wp.int32(3)
    if ln > 1:
        h = ln / 2
        j1 = j0  # no part
        if sub == 0:
            j1 = wp.int32(1)
            if h == 1:
                j1 = wp.int32(2)
        elif sub == 1 and h > 1:
            j0 = wp.int32(1)
            j1 = wp.int32(2)
        elif sub == h:
            j0 = wp.int32(2)
            j1 = wp.int32(3)
    for j in range(j0, j1):
        _advance(p * _STRIDE, rd, wr, s, j, f, tq, b, h6, dt, gravity, v_lim, flag_out)


_POPC_BELOW = """
unsigned int m = (unsigned int)bits;
if (n < 32) m &= (1u << n) - 1u;
#if defined(__CUDA_ARCH__)
return __popc(m);
#else
return __builtin_popcount(m);
#endif
"""


@wp.func_native(_POPC_BELOW)
def _popc_below(bits: wp.int32, n: wp.int32) -> wp.int32:
    """Number of set bits of ``bits`` below bit ``n``."""
    ...


_CLOCK = """
#if defined(__CUDA_ARCH__)
return (long long)clock64();
#else
return 0;
#endif
"""


@wp.func_native(_CLOCK)
def _clock() -> wp.int64:
    """The SM's cycle counter on CUDA (0 on the CPU): for the phase clocks of profiling builds."""
    ...


_GLOBALTIMER = """
#if defined(__CUDA_ARCH__)
unsigned long long t;
asm volatile("mov.u64 %0, %%globaltimer;" : "=l"(t));
return (long long)t;
#else
return 0;
#endif
"""


@wp.func_native(_GLOBALTIMER)
def _globaltimer() -> wp.int64:
    """The device's global nanosecond timer on CUDA (0 on the CPU): for the phase clocks' gap between launches."""
    ...


_GLOBALTIMER_AFTER = r"""
#if defined(__CUDA_ARCH__)
unsigned long long t;
asm volatile("{\n .reg .pred p;\n setp.nan.f64 p, %1, %1;\n @p mov.u64 %0, 0;\n @!p mov.u64 %0, %%globaltimer;\n}"
             : "=l"(t) : "d"(x));
return (long long)t;
#else
return 0;
#endif
"""


@wp.func_native(_GLOBALTIMER_AFTER)
def _globaltimer_after(x: wp.float64) -> wp.int64:
    """:func:`_globaltimer` once ``x`` is in this thread's registers (the timer's read is predicated on a test of
    ``x``, so it waits for the loads and arithmetic that make ``x``; 0 where ``x`` is NaN): a phase-clocks stamp
    that does not run ahead of the work it times."""
    ...


#: columns of the phase clocks (``phase_clocks`` builds), summed over a cell block's launches: cycles of thread 0 of
#: the block from its entry to the interval's predictor done ("start": the cell's index, its case's constants, the
#: predictor's loads and block reduction), to the loaded cell, in contact-list rebuilds, in the item evaluations of
#: the stages, in the particle sums and advances of the stages, in the write-back, reduction and the case's counter,
#: in the close (the case's sample row and modal update, by the block that finished its case last, then every
#: block's fence and count of the launch's finished blocks), and in all; then "gap [ns]", nanoseconds of the
#: device's global timer from the block's exit in one launch to its entry in the next (the wait for the launch's
#: other blocks, the launch's end, the next launch's start). The owner layout's stages are one phase, counted as
#: "stage items"; its "stage sums" stay 0. On the CPU every column stays 0.
CLOCK_PHASES = ("start", "load", "list rebuilds", "stage items", "stage sums", "write-back", "close", "total",
                "gap [ns]")
#: launches of a cell block whose global-timer entry, arrival and exit the phase clocks keep (a ring: the last ones)
TIMELINE_LAUNCHES = 64
#: global-timer values a launch of the timeline keeps per block: its entry, its exit, its arrival at the case's
#: counter (its particle work and integrals done), its passing of the counter (the fence, the count and the barrier
#: after it), and, in the block that closes its case, the ends of the close's sums (:func:`_close_sums`) and of its
#: modes' update (:func:`_close_modes`; the ledger, the launch's count and the exit follow), then the close's sums in
#: parts: thread 0 past its fence, with the drive's values, with its own cell row's values, with the block's
#: first reduction (the ledger's cell terms; each stamp waits for its values:
#: :func:`_globaltimer_after`); 0 where a block has none
TIMELINE_STRIDE = 10
#: the phase clocks' columns: those of ``CLOCK_PHASES``, then the global timer at the block's last exit [ns] (the
#: gap's bookkeeping), the block's launch count, and the timeline: the global timer values of ``TIMELINE_STRIDE`` of
#: its launch ``n`` [ns] from column ``TIMELINE_COLUMN + TIMELINE_STRIDE * (n % TIMELINE_LAUNCHES)`` (each launch's
#: spread over its blocks, its boundary to the next, its close: ``bench_paper.py --phase-clocks``). On the CPU the
#: launch count counts, every other column stays 0.
LAUNCH_COUNT_COLUMN = len(CLOCK_PHASES) + 1
TIMELINE_COLUMN = LAUNCH_COUNT_COLUMN + 1
CLOCK_COLUMNS = TIMELINE_COLUMN + TIMELINE_STRIDE * TIMELINE_LAUNCHES


@wp.func
def _sh_vec(idx: wp.int32):
    return wp.vec3d(_shared_f64(idx, wp.float64(0.0), 0), _shared_f64(idx + 1, wp.float64(0.0), 0),
                    _shared_f64(idx + 2, wp.float64(0.0), 0))


@wp.func
def _sh_set_vec(idx: wp.int32, v: wp.vec3d):
    _shared_f64(idx, v[0], 1)
    _shared_f64(idx + 1, v[1], 1)
    _shared_f64(idx + 2, v[2], 1)


#: doubles of the cell-motion table: two steps (alternating) of 4 RK stages of (w, w_d, theta_d, cos theta,
#: sin theta)
KIN_ROW = 5
_KIN_ROW = wp.constant(KIN_ROW)
_SHARED_KIN = _shared_buffer("double", 2 * 4 * KIN_ROW)


@wp.func_native(_SHARED_KIN)
def _shared_kin(idx: wp.int32, val: wp.float64, write: wp.int32) -> wp.float64:
    """The block's table of the cell's motion at the RK stages of this step and the next (as :func:`_shared_f64`,
    its own buffer; see :func:`_put_cell_motion`)."""
    ...


@wp.func
def _put_cell_motion(step: wp.int32, s: wp.int32, dt: wp.float64, cw: wp.float64, cwd: wp.float64,
                     cwdd: wp.float64, cth: wp.float64, cthd: wp.float64, cthdd: wp.float64, cth_c: wp.float64,
                     cth_s: wp.float64):
    """The cell's heave ``w`` [m], heave rate [m/s], tilt rate [rad/s] and the cos and sin of its tilt at RK stage
    ``s`` of step ``step`` of the interval (the predictor's Taylor polynomials at ``tau = (step + c_s) dt``) into row
    ``(step % 2, s)`` of the block's table: made by one thread a stage, one step ahead, instead of by every thread at
    every stage."""
    half = wp.float64(0.5)
    tau = (wp.float64(step) + stage_c(s)) * dt
    # the cell's rotation (an FP64 cos and sin cost about as much as a contact; the angle sum costs a few
    # multiply-adds)
    cs, sn = _tilt(cth_c, cth_s, cth, (cthd + half * cthdd * tau) * tau)
    base = ((step % 2) * 4 + s) * _KIN_ROW
    _shared_kin(base, cw + (cwd + half * cwdd * tau) * tau, 1)
    _shared_kin(base + 1, cwd + cwdd * tau, 1)
    _shared_kin(base + 2, cthd + cthdd * tau, 1)
    _shared_kin(base + 3, cs, 1)
    _shared_kin(base + 4, sn, 1)


@wp.func
def _cell_motion(step: wp.int32, s: wp.int32):
    """Row ``(step % 2, s)`` of the block's table of the cell's motion (:func:`_put_cell_motion`): ``(w, w_d,
    theta_d, cos theta, sin theta)``."""
    base = ((step % 2) * 4 + s) * _KIN_ROW
    zero = wp.float64(0.0)
    return (_shared_kin(base, zero, 0), _shared_kin(base + 1, zero, 0), _shared_kin(base + 2, zero, 0),
            _shared_kin(base + 3, zero, 0), _shared_kin(base + 4, zero, 0))


@wp.func
def _item_vec(idx: wp.int32):
    return wp.vec3d(_shared_item(idx, wp.float64(0.0), 0), _shared_item(idx + 1, wp.float64(0.0), 0),
                    _shared_item(idx + 2, wp.float64(0.0), 0))


@wp.func
def _item_set_vec(idx: wp.int32, v: wp.vec3d):
    _shared_item(idx, v[0], 1)
    _shared_item(idx + 1, v[1], 1)
    _shared_item(idx + 2, v[2], 1)


@wp.func
def _sh(idx: wp.int32):
    return _shared_f64(idx, wp.float64(0.0), 0)


@wp.func
def _is(x: wp.int32, v: wp.int32):
    if x == v:
        return wp.int32(1)
    return wp.int32(0)


@wp.func
def _candidate(p: wp.int32, k: wp.int32, count: wp.int32, n_cand: wp.int32, skin: wp.float64, w0: wp.float64,
               cs0: wp.float64, sn0: wp.float64, plane_normal: wp.array[wp.vec3d], plane_offset: wp.array[wp.float64]):
    """Whether candidate ``k`` of particle ``p`` of the cell (cell mates ``0 .. count - 1``, then the
    planes) is within the skin: 1 a cell mate above ``p``, 3 one below, 2 a plane, 0 neither (or no such
    candidate). The test is symmetric: ``k`` is within the skin of ``p`` exactly when ``p`` is of ``k``."""
    if p >= count or k >= n_cand or k == p:
        return wp.int32(0)
    pi = _sh_vec(p * _STRIDE)
    ri = _sh(p * _STRIDE + 36)
    if k < count:
        d = _sh_vec(k * _STRIDE) - pi
        reach = ri + _sh(k * _STRIDE + 36) + skin
        if wp.dot(d, d) < reach * reach:
            if k > p:
                return wp.int32(1)
            return wp.int32(3)
        return wp.int32(0)
    kp = k - count
    nrm = plane_normal[kp]
    rel = pi - wp.vec3d(wp.float64(0.0), wp.float64(0.0), w0)
    # the plane's normal in inertial axes: rotate the body normal by theta
    n_in = wp.vec3d(nrm[0], cs0 * nrm[1] - sn0 * nrm[2], sn0 * nrm[1] + cs0 * nrm[2])
    gap = plane_offset[kp] - wp.dot(n_in, rel)
    if gap < ri + skin:
        return wp.int32(2)
    return wp.int32(0)


@wp.func
def _kind_ballots(kind: wp.int32, lanes: wp.int32):
    """Ballots of the thread's group over candidate kinds (see :func:`_candidate`): mates above, mates
    below, planes (all 32 lanes of the warp must take part)."""
    return (_group_ballot(_is(kind, 1), lanes), _group_ballot(_is(kind, 3), lanes),
            _group_ballot(_is(kind, 2), lanes))


# 1/2!, 1/3!, ... 1/7! as float64 constants (a quotient of literals inside a kernel is evaluated in float32)
_F2, _F3, _F4, _F5, _F6, _F7 = (wp.constant(wp.float64(1.0 / f)) for f in (2.0, 6.0, 24.0, 120.0, 720.0, 5040.0))


@wp.func
def _tilt(cs0: wp.float64, sn0: wp.float64, th0: wp.float64, d: wp.float64):
    """cos and sin of the cell tilt ``th0 + d`` from those of ``th0`` (``cs0``, ``sn0``): by the angle sum with
    the Taylor series of ``d`` to ``d^7``, within round-off for ``|d| < 0.01`` (the next terms are below
    3e-21; a coupling interval moves the tilt by ~1e-4 rad), else directly."""
    if wp.abs(d) >= wp.float64(0.01):
        return wp.cos(th0 + d), wp.sin(th0 + d)
    # cos d = 1 - e and sin d, with e and sin d to full relative precision; the small corrections are added last
    d2 = d * d
    e = d2 * (_F2 - d2 * (_F4 - d2 * _F6))
    sd = d * (wp.float64(1.0) - d2 * (_F3 - d2 * (_F5 - d2 * _F7)))
    return cs0 - (cs0 * e + sn0 * sd), sn0 + (cs0 * sd - sn0 * e)


@wp.func
def _group_sum_ft(f: wp.vec3d, tq: wp.vec3d, lanes: wp.int32):
    """The force and torque summed over this thread's group (:func:`_group_sum`; unchanged for one lane)."""
    if lanes == 1:
        return f, tq
    ft = _group_sum(_vec6d(f[0], f[1], f[2], tq[0], tq[1], tq[2]), lanes)
    return wp.vec3d(ft[0], ft[1], ft[2]), wp.vec3d(ft[3], ft[4], ft[5])


@wp.func
def _group_split_ft(f: wp.vec3d, tq: wp.vec3d, lanes: wp.int32):
    """The force and torque summed over this thread's group, the force valid in the group's lower half of lanes and
    the torque in its upper half (:func:`_group_split_sum`; both, unchanged, for one lane)."""
    if lanes == 1:
        return f, tq
    ft = _group_split_sum(_vec6d(f[0], f[1], f[2], tq[0], tq[1], tq[2]), lanes)
    return wp.vec3d(ft[0], ft[1], ft[2]), wp.vec3d(ft[3], ft[4], ft[5])


@wp.func
def _wall_terms(i_fz: wp.float64, i_mx: wp.float64, i_pz: wp.float64, i_pm: wp.float64, bh: wp.float64,
                fz: wp.float64, mx: wp.float64, wd: wp.float64, thd: wp.float64):
    """A plane contact's weighted terms added to the interval integrals of the cell's reaction force and moment
    and of their powers on the cell (``INTERVAL_COLUMNS`` 0, 1, 5, 6)."""
    return i_fz + bh * fz, i_mx + bh * mx, i_pz + bh * fz * wd, i_pm + bh * mx * thd


@wp.func
def _energy_add(last: wp.bool, i_u: wp.float64, hw: wp.float64, fe: wp.float64, delta: wp.float64):
    """The interval's contact elastic energy ``i_u`` with this contact's share added at the interval's last stage
    (``last``), else unchanged; each from its own branch (no select)."""
    if last:
        return i_u + (_TWO_FIFTHS * hw) * fe * delta
    return i_u


@wp.func
def _reaction_add(wall: wp.bool, i_fz: wp.float64, i_mx: wp.float64, i_pz: wp.float64, i_pm: wp.float64,
                  bh: wp.float64, fc: wp.vec3d, arm: wp.vec3d, wd: wp.float64, thd: wp.float64):
    """The cell's reaction integrals with a plane contact's terms added (``wall``: the reaction ``-fc`` at the contact
    point ``arm`` from the cell centre), unchanged for a pair; each from its own branch."""
    if wall:
        fz = -fc[2]
        mx = -(arm[1] * fc[2] - arm[2] * fc[1])
        return _wall_terms(i_fz, i_mx, i_pz, i_pm, bh, fz, mx, wd, thd)
    return i_fz, i_mx, i_pz, i_pm


@wp.func
def _add_contact(touch: wp.int32, wall: wp.bool, last: wp.bool, nrm: wp.vec3d, delta: wp.float64, v_rel: wp.vec3d,
                 kn: wp.float64, eta: wp.float64, mu: wp.float64, m_eff: wp.float64, rate: wp.float64,
                 arm_i: wp.float64, arm: wp.vec3d, hw: wp.float64, bh: wp.float64, wd: wp.float64, thd: wp.float64,
                 f: wp.vec3d, tq: wp.vec3d, i_pn: wp.float64, i_pf: wp.float64, i_u: wp.float64, i_fz: wp.float64,
                 i_mx: wp.float64, i_pz: wp.float64, i_pm: wp.float64):
    """A candidate's contact (the kinematics and law constants of :func:`_kinematics`) added to the particle's force
    ``f`` and torque ``tq`` and to the interval integrals (``INTERVAL_COLUMNS``; stage weight ``bh``, energy share
    ``hw``): ``(f, tq, i_pn, i_pf, i_u, i_fz, i_mx, i_pz, i_pm, fc)`` with ``fc`` the contact force on the particle.
    An open candidate returns them unchanged (``fc`` zero) from its own branch, so that the sums meet without a
    select per value."""
    if touch == 0:
        zero = wp.float64(0.0)
        return f, tq, i_pn, i_pf, i_u, i_fz, i_mx, i_pz, i_pm, wp.vec3d(zero, zero, zero)
    fc, fe, fn, f_fr, v_t, dd = contact.contact_law(nrm, delta, v_rel, kn, eta, mu, m_eff, rate)
    r_fz, r_mx, r_pz, r_pm = _reaction_add(wall, i_fz, i_mx, i_pz, i_pm, bh, fc, arm, wd, thd)
    return (f + fc, tq + wp.cross(arm_i * nrm, fc), i_pn + bh * (hw * (fn - fe) * dd),
            i_pf + bh * (-hw * wp.dot(f_fr, v_t)), _energy_add(last, i_u, hw, fe, delta), r_fz, r_mx, r_pz, r_pm, fc)


@wp.func
def _add_contact32(touch: wp.int32, wall: wp.bool, last: wp.bool, nrm: wp.vec3f, delta: wp.float32, v_rel: wp.vec3f,
                   kn: wp.float32, eta: wp.float32, me: wp.float32, mu: wp.float32, rate: wp.float32, arm_i: wp.float32,
                   arm: wp.vec3d, hw: wp.float64, bh: wp.float64, wd: wp.float64, thd: wp.float64, f: wp.vec3d,
                   tq: wp.vec3d, i_pn: wp.float64, i_pf: wp.float64, i_u: wp.float64, i_fz: wp.float64,
                   i_mx: wp.float64, i_pz: wp.float64, i_pm: wp.float64):
    """:func:`_add_contact` with the float32 law of :func:`.contact_f32.contact_terms` (the kinematics of
    :func:`_kinematics32`; the sums in float64)."""
    if touch == 0:
        zero = wp.float64(0.0)
        return f, tq, i_pn, i_pf, i_u, i_fz, i_mx, i_pz, i_pm, wp.vec3d(zero, zero, zero)
    fc, tc, pn, pf, ue = contact_f32.contact_terms(nrm, delta, v_rel, kn, eta, me, mu, rate, arm_i)
    r_fz, r_mx, r_pz, r_pm = _reaction_add(wall, i_fz, i_mx, i_pz, i_pm, bh, fc, arm, wd, thd)
    i_e = i_u
    if last:
        i_e = i_u + (_TWO_FIFTHS * hw) * ue
    return f + fc, tq + tc, i_pn + bh * (hw * pn), i_pf + bh * (-hw * pf), i_e, r_fz, r_mx, r_pz, r_pm, fc


@wp.func
def _no_integrals():
    """The interval integrals of a cell (``INTERVAL_COLUMNS``: F_z, M_x, normal and friction dissipation, contact
    energy, the powers of F_z and M_x on the cell) before any contact adds to them."""
    zero = wp.float64(0.0)
    return zero, zero, zero, zero, zero, zero, zero


@wp.func
def _kinematics(k: wp.int32, count: wp.int32, rd: wp.int32, pi: wp.vec3d, vi: wp.vec3d, wi: wp.vec3d, ri: wp.float64,
                mi: wp.float64, plane_normal: wp.array[wp.vec3d], plane_offset: wp.array[wp.float64], w: wp.float64,
                cs: wp.float64, sn: wp.float64, wd: wp.float64, thd: wp.float64, kpp: wp.float64, a_pp: wp.float64,
                mu_pp: wp.float64, kpw: wp.float64, a_pw: wp.float64, mu_pw: wp.float64, hw_pair: wp.float64,
                uniform: wp.int32, kn_c: wp.float64, eta_c: wp.float64, me_c: wp.float64, kn_wc: wp.float64,
                eta_wc: wp.float64):
    """The kinematics of candidate ``k`` of a particle (state ``pi, vi, wi``, radius ``ri``, mass ``mi``; cell mates
    ``0 .. count - 1`` from shared state buffer ``rd``, then the planes) and the constants of its contact law, for the
    one law of both kinds: ``(touch, normal, overlap, v_rel, kn, eta, m_eff, arm_i, arm_j, arm, mu, share)``,
    ``arm`` the contact point from the cell centre (planes), ``share`` the particle's share of the contact's energy
    (``hw_pair`` for a cell mate, 1 for a plane). In a ``uniform`` cell (all its particles of one radius and mass) the
    law's constants are the cell's (``kn_c``, ``eta_c``, ``me_c`` of a pair, ``kn_wc``, ``eta_wc`` of a plane: the
    same values that the particle's own radius and mass give, made once a launch). Each kind returns from its own
    branch, so that the two kinds' values meet without a select per value."""
    if k < count:
        bk = k * _STRIDE
        rj = _sh(bk + 36)
        touch, nrm, delta, v_rel, arm_i, arm_j = contact.pair_kinematics(
            pi, vi, wi, ri, _sh_vec(bk + rd), _sh_vec(bk + rd + 3), _sh_vec(bk + rd + 6), rj)
        zero = wp.float64(0.0)
        no_arm = wp.vec3d(zero, zero, zero)
        if uniform != 0:
            return touch, nrm, delta, v_rel, kn_c, eta_c, me_c, arm_i, arm_j, no_arm, mu_pp, hw_pair
        ka, kb, m_eff = contact.pair_factors(ri, rj, mi, _sh(bk + 37))
        kn, eta = contact.law_constants(kpp, ka, kb, a_pp, m_eff)
        return touch, nrm, delta, v_rel, kn, eta, m_eff, arm_i, arm_j, no_arm, mu_pp, hw_pair
    kp = k - count
    touch, nrm, delta, v_rel, arm, arm_i = contact.wall_geometry(pi, vi, wi, ri, plane_normal[kp], plane_offset[kp], w,
                                                                cs, sn, wd, thd)
    if uniform != 0:
        return touch, nrm, delta, v_rel, kn_wc, eta_wc, mi, arm_i, wp.float64(0.0), arm, mu_pw, wp.float64(1.0)
    kn, eta = contact.law_constants(kpw, ri, ri, a_pw, mi)
    return touch, nrm, delta, v_rel, kn, eta, mi, arm_i, wp.float64(0.0), arm, mu_pw, wp.float64(1.0)


@wp.func
def _kinematics32(k: wp.int32, count: wp.int32, rd: wp.int32, pi: wp.vec3d, vi: wp.vec3d, wi: wp.vec3f,
                  ri: wp.float64, ri32: wp.float32, mi32: wp.float32, plane_normal: wp.array[wp.vec3d],
                  plane_offset: wp.array[wp.float64], w: wp.float64, cs: wp.float64, sn: wp.float64, wd: wp.float64,
                  thd: wp.float64, kpp: wp.float32, a_pp: wp.float32, mu_pp: wp.float32, kn_w: wp.float32,
                  eta_w: wp.float32, mu_pw: wp.float32, hw_pair: wp.float64, uniform: wp.int32, kn_c: wp.float32,
                  eta_c: wp.float32, me_c: wp.float32):
    """:func:`_kinematics` for the float32 law (:func:`.contact_f32.pair_kinematics`,
    :func:`.contact_f32.wall_kinematics`; the particle's spin ``wi``, radius ``ri32`` and mass ``mi32`` in float32):
    the law's constants in float32, a pair's from :func:`.contact_f32.pair_constants` (in a ``uniform`` cell the
    cell's ``kn_c``, ``eta_c``, ``me_c``), a plane's ``kn_w``, ``eta_w`` of the particle: ``(touch, normal, overlap,
    v_rel, kn, eta, m_eff, mu, arm_i, arm, share)``."""
    if k < count:
        bk = k * _STRIDE
        rj = _sh(bk + 36)
        touch, nrm, delta, v_rel, arm_i, arm_j = contact_f32.pair_kinematics(
            pi, vi, wi, ri, _sh_vec(bk + rd), _sh_vec(bk + rd + 3), _sh_vec(bk + rd + 6), rj)
        zero = wp.float64(0.0)
        if uniform != 0:
            return touch, nrm, delta, v_rel, kn_c, eta_c, me_c, mu_pp, arm_i, wp.vec3d(zero, zero, zero), hw_pair
        kn, eta, me = contact_f32.pair_constants(kpp, a_pp, ri32, wp.float32(rj), mi32, wp.float32(_sh(bk + 37)))
        return touch, nrm, delta, v_rel, kn, eta, me, mu_pp, arm_i, wp.vec3d(zero, zero, zero), hw_pair
    kp = k - count
    touch, nrm, delta, v_rel, arm, arm_i = contact_f32.wall_kinematics(pi, vi, wi, ri, plane_normal[kp],
                                                                      plane_offset[kp], w, cs, sn, wd, thd)
    return touch, nrm, delta, v_rel, kn_w, eta_w, mi32, mu_pw, arm_i, arm, wp.float64(1.0)


@wp.func
def _rate(bp: wp.int32, rd: wp.int32, j: wp.int32, f: wp.vec3d, tq: wp.vec3d, gravity: wp.vec3d):
    """The rate of part ``j`` of the particle state at ``bp`` at this stage (state buffer ``rd``): the velocity
    (``j`` 0), the acceleration under the contact force ``f`` [N] and gravity (1), the angular acceleration under the
    contact torque ``tq`` [N m] (2); each from its own branch."""
    if j == 0:
        return _sh_vec(bp + rd + 3)
    if j == 1:
        return f * _sh(bp + 39) + gravity
    return tq * _sh(bp + 38)


@wp.func
def _advance(bp: wp.int32, rd: wp.int32, wr: wp.int32, s: wp.int32, j: wp.int32, f: wp.vec3d, tq: wp.vec3d,
             b: wp.float64, h6: wp.float64, dt: wp.float64, gravity: wp.vec3d, v_lim: wp.float64,
             flag_out: wp.array[wp.int32]):
    """RK4 stage ``s`` (weight ``b``) of part ``j`` (0 position, 1 velocity, 2 angular velocity) of the particle whose
    shared state starts at ``bp``, under the contact force ``f`` [N] and torque ``tq`` [N m]: the part's next stage
    value into buffer ``wr`` (and, at the last stage, its new base value, its RK4 sum cleared). The three parts read
    and write disjoint shared values, so that a particle's lanes advance them at once. Part 1 adds 1 to
    ``flag_out[0]`` if the velocity written is above ``v_lim`` [m/s] (the contact lists' speed guard)."""
    off = 3 * j
    d = _rate(bp, rd, j, f, tq, gravity)
    a = _sh_vec(bp + 27 + off) + b * d
    v = d
    if s < 3:
        cn = rk4_next_c(s) * dt
        v = _sh_vec(bp + 18 + off) + cn * d
        _sh_set_vec(bp + wr + off, v)
        _sh_set_vec(bp + 27 + off, a)
    else:
        zero = wp.float64(0.0)
        v = _sh_vec(bp + 18 + off) + h6 * a
        _sh_set_vec(bp + wr + off, v)
        _sh_set_vec(bp + 18 + off, v)
        _sh_set_vec(bp + 27 + off, wp.vec3d(zero, zero, zero))
    if j == 1:
        if wp.dot(v, v) > v_lim * v_lim:
            wp.atomic_add(flag_out, 0, 1)


@wp.func
def stage_c(s: wp.int32):
    """RK4 stage times as fractions of dt: (0, 1/2, 1/2, 1)."""
    if s == 0:
        return wp.float64(0.0)
    if s == 3:
        return wp.float64(1.0)
    return wp.float64(0.5)


_BLOCK_TOTAL0 = f"""
auto t = wp::tile<wp::vec_t<{INTERVAL_COLUMNS}, wp::float64>>(part);
auto total = wp::tile_sum(t);
#if WP_TILE_BLOCK_DIM > 32
return total.data[0];
#else
return wp::tile_extract(total, 0);
#endif
"""


@wp.func_native(_BLOCK_TOTAL0)
def _block_total0(part: _interval_vec) -> _interval_vec:
    """The block's sum of every thread's ``part`` (``wp.tile_sum``, the same reduction as :func:`_block_total`, to
    the bit), valid in thread 0 alone: in a block of several warps the reduction leaves its total in thread 0's
    register, which this returns without the tile element read's two block barriers. A build of one-warp blocks (the
    batch's) reads the element as :func:`_block_total` does: there the barriers are what lets the compiler treat the
    next reduction's shuffles as converged (without them the batch build grew by ~30 %, WARPSYNC slow paths). Every
    thread of the block must take part."""
    ...


@wp.func
def _block_total(part: _interval_vec):
    """The block's sum of every thread's ``part`` (``wp.tile_sum``), read by every thread of the block: the read of a
    register tile's element is itself a block barrier (CUDA ``__syncthreads``, twice), so it must not stand in code
    that only some threads run (a read by thread 0 alone relied on the compiler to hoist the barriers out of the
    branch)."""
    return wp.tile_sum(wp.tile(part, preserve_type=True))[0]


@wp.func
def _cell_predictor(
    c: wp.int32,
    case: wp.int32,
    local: wp.int32,
    moving: wp.int32,
    cell_psi: wp.array2d[wp.float64],
    cell_dpsi: wp.array2d[wp.float64],
    modal_q: wp.array2d[wp.float64],
    modal_qd: wp.array2d[wp.float64],
    modal_qdd: wp.array2d[wp.float64],
):
    """Cell ``c``'s heave and tilt and their first two rates from the modal state of its case, by the block's
    threads over the modes and one block reduction (the 13 modes of the paper's beam in one round of loads):
    ``(w, w_d, w_dd, theta, theta_d, theta_dd)`` [m, m/s, m/s^2, rad, rad/s, rad/s^2], in every thread; all zero
    where ``moving`` is 0 (the same for every thread of the block: a cell held at rest, or a case block), returned
    from their own branch so that the stages hold no select of them."""
    if moving == 0:
        zero = wp.float64(0.0)
        return zero, zero, zero, zero, zero, zero
    part = _interval_vec()  # the kernel's reduction vector (a 6-vector would take its own tile scratch)
    for m in range(local, modal_q.shape[1], wp.block_dim()):
        q = modal_q[case, m]
        qd = modal_qd[case, m]
        qdd = modal_qdd[case, m]
        sp = cell_psi[c, m]
        sl = cell_dpsi[c, m]
        part = part + _interval_vec(sp * q, sp * qd, sp * qdd, sl * q, sl * qd, sl * qdd, wp.float64(0.0))
    r = _block_total(part)
    return r[0], r[1], r[2], r[3], r[4], r[5]


#: modes a block reduction of the interval's close sums (the length of ``_interval_vec``, whose tile scratch the
#: kernel's own reduction sizes: a longer vector would take 1.4 kB more shared memory at 512 threads)
_CLOSE_MODES = INTERVAL_COLUMNS


@wp.func
def _mode_load(c: wp.int32, m: wp.int32, cell_psi: wp.array2d[wp.float64], cell_dpsi: wp.array2d[wp.float64],
               moment_feedback: wp.float64, i0: wp.float64, i1: wp.float64):
    """Cell ``c``'s interval impulse on mode ``m`` [N s] (zero past the last mode)."""
    if m >= cell_psi.shape[1]:
        return wp.float64(0.0)
    return cell_psi[c, m] * i0 + moment_feedback * cell_dpsi[c, m] * i1


@wp.func
def _mode_loads(c: wp.int32, m0: wp.int32, cell_psi: wp.array2d[wp.float64], cell_dpsi: wp.array2d[wp.float64],
                moment_feedback: wp.float64, i0: wp.float64, i1: wp.float64):
    """Cell ``c``'s interval impulses on modes ``m0 .. m0 + 6`` (:func:`_mode_load`) as the close's reduction vector,
    without a loop, so that their loads go out together."""
    return _interval_vec(_mode_load(c, m0, cell_psi, cell_dpsi, moment_feedback, i0, i1),
                         _mode_load(c, m0 + 1, cell_psi, cell_dpsi, moment_feedback, i0, i1),
                         _mode_load(c, m0 + 2, cell_psi, cell_dpsi, moment_feedback, i0, i1),
                         _mode_load(c, m0 + 3, cell_psi, cell_dpsi, moment_feedback, i0, i1),
                         _mode_load(c, m0 + 4, cell_psi, cell_dpsi, moment_feedback, i0, i1),
                         _mode_load(c, m0 + 5, cell_psi, cell_dpsi, moment_feedback, i0, i1),
                         _mode_load(c, m0 + 6, cell_psi, cell_dpsi, moment_feedback, i0, i1))


@wp.func
def _store_row(a: wp.array2d[wp.float64], row: wp.int32, col: wp.int32, r: _interval_vec, n: wp.int32):
    """The first ``n`` components of ``r`` into ``a[row, col ...]`` (each component by name, as
    :func:`_store_sums`)."""
    if n > 0:
        a[row, col] = r[0]
    if n > 1:
        a[row, col + 1] = r[1]
    if n > 2:
        a[row, col + 2] = r[2]
    if n > 3:
        a[row, col + 3] = r[3]
    if n > 4:
        a[row, col + 4] = r[4]
    if n > 5:
        a[row, col + 5] = r[5]
    if n > 6:
        a[row, col + 6] = r[6]


@wp.func
def _cell_mode(cell_int: wp.array2d[wp.float64], c: wp.int32, m: wp.int32, n_modes: wp.int32):
    """Cell ``c``'s interval impulse on mode ``m`` [N s] as its block wrote it (:func:`_mode_load`, beside its
    integrals), read from L2 (:func:`_load_l2`; zero past the last mode)."""
    if m >= n_modes:
        return wp.float64(0.0)
    return _load_l2(cell_int, c, INTERVAL_COLUMNS + m)


@wp.func
def _cell_modes(cell_int: wp.array2d[wp.float64], c: wp.int32, m0: wp.int32, n_modes: wp.int32):
    """Cell ``c``'s interval impulses on modes ``m0 .. m0 + 6`` (:func:`_cell_mode`), as the close's reduction
    vector."""
    return _interval_vec(_cell_mode(cell_int, c, m0, n_modes), _cell_mode(cell_int, c, m0 + 1, n_modes),
                         _cell_mode(cell_int, c, m0 + 2, n_modes), _cell_mode(cell_int, c, m0 + 3, n_modes),
                         _cell_mode(cell_int, c, m0 + 4, n_modes), _cell_mode(cell_int, c, m0 + 5, n_modes),
                         _cell_mode(cell_int, c, m0 + 6, n_modes))


@wp.func
def _store_sums(base: wp.int32, r: _interval_vec, n: wp.int32):
    """The first ``n`` components of ``r`` into the shared particle buffer from ``base`` (each component by name:
    an indexed vector would live on the stack)."""
    if n > 0:
        _shared_f64(base, r[0], 1)
    if n > 1:
        _shared_f64(base + 1, r[1], 1)
    if n > 2:
        _shared_f64(base + 2, r[2], 1)
    if n > 3:
        _shared_f64(base + 3, r[3], 1)
    if n > 4:
        _shared_f64(base + 4, r[4], 1)
    if n > 5:
        _shared_f64(base + 5, r[5], 1)
    if n > 6:
        _shared_f64(base + 6, r[6], 1)


#: the shared particle buffer's double that hands the step counter to the closer's threads (:func:`_close_handover`)
_STEP_SLOT = wp.constant(MAX_CELL_PARTICLES * STRIDE - 1)


@wp.func
def _close_handover(closer: wp.int32, c0: wp.int32, n_c: wp.int32, n0: wp.int64):
    """Thread 0's count result and the close's first reads to the block's threads, for after the barrier that follows
    it: whether the block closes its case (shared int 0), the case's first cell and cell count (ints 1, 2), the step
    counter at the launch's start (the particle buffer's last double, exact to 2^53 steps)."""
    _shared_i32(0, closer, 1)
    _shared_i32(1, c0, 1)
    _shared_i32(2, n_c, 1)
    _shared_f64(_STEP_SLOT, wp.float64(n0), 1)


@wp.func
def _close_sums(
    case: wp.int32,
    local: wp.int32,
    n_sub: wp.int32,
    dt: wp.float64,
    n_modes: wp.int32,
    c0: wp.int32,
    n_c: wp.int32,
    n0: wp.int64,
    drive_samples: wp.array2d[wp.float64],
    drive_rate: wp.float64,
    cell_int: wp.array2d[wp.float64],
    energy: wp.array2d[wp.float64],
    stamp: wp.int32,
):
    """The first part of the close of case ``case``'s interval, by the block (all its threads) that finished the
    case's interval last; the three parts (this one, :func:`_close_modes`, :func:`_close_ledger`) make the exact
    (first-order-hold) update of every mode over the interval under the drive, linear between the interval ends,
    plus the interval-mean cell loads (``propagator[case, m] = (Phi (2x2, row major), Gamma_0 (2), Gamma_1 (2))`` of
    ``x = (q, q_d)``), the modal accelerations at the interval end (the next predictor's), and the interval's ledger
    terms added to ``energy[case]``. This part sums the cells' integrals and modal impulses (``cell_int``: the
    ``INTERVAL_COLUMNS``, then one column per mode), written by the launch's cell blocks and read from L2 (at the
    device's coherence point), into the block's shared particle buffer: the impulses on the ``n_modes`` modes and
    the ledger's cell terms, ending at a block barrier. The case's cells ``c0 .. c0 + n_c - 1`` and the step counter
    ``n0`` come from the closer's thread 0, read before its fence (:func:`_close_handover`), so that the first wave
    of loads waits on no round trip. It returns the drive [N] at the interval's ends and, where ``stamp`` (a
    phase-clocks build), thread 0's global timer once it holds the drive's values, its own cell row's and the
    block's first reduction (else 0)."""
    nb = wp.block_dim()
    zero = wp.float64(0.0)
    interval = wp.float64(n_sub) * dt
    # the drive at the interval's ends first: its loads overlap the reductions
    t0 = wp.float64(n0) * dt
    f0 = catmull_rom(drive_samples, case, t0, drive_rate)
    f1 = catmull_rom(drive_samples, case, t0 + interval, drive_rate)
    g_drive = wp.int64(0)
    g_loaded = wp.int64(0)
    g_reduced = wp.int64(0)
    if stamp != 0 and local == 0:
        g_drive = _globaltimer_after(f0 + f1)
    # the ledger's cell terms and the cells' impulses on the first 14 modes (each cell's, written by its block
    # beside its integrals) in one wave of reads, then a block reduction of 7 values each
    part = _interval_vec()
    part_a = _interval_vec()
    part_b = _interval_vec()
    for k in range(local, n_c, nb):
        c = c0 + k
        part = part + _interval_vec(_load_l2(cell_int, c, 2), _load_l2(cell_int, c, 3), _load_l2(cell_int, c, 5),
                                    _load_l2(cell_int, c, 6), _load_l2(cell_int, c, 0), zero, zero)
        part_a = part_a + _cell_modes(cell_int, c, 0, n_modes)
        part_b = part_b + _cell_modes(cell_int, c, _CLOSE_MODES, n_modes)
    if stamp != 0 and local == 0:
        g_loaded = _globaltimer_after(part[0] + part_a[0] + part_b[0])
    if local == 0:
        # the case's ledger as it stands, read with the cells' terms and before the modes' update stores anything
        # (a load after a store waits for the store's round trip: see _close_modes), into the shared buffer after
        # the sums for _close_ledger
        _store_sums(3 * n_modes + 5, _interval_vec(energy[case, 0], energy[case, 1], energy[case, 2], energy[case, 3],
                                                   energy[case, 4], energy[case, 5], energy[case, 6]), 7)
        _shared_f64(3 * n_modes + 12, energy[case, 7], 1)
    # (each total in thread 0, which alone uses them: _block_total0)
    r = _block_total0(part)
    if local == 0:
        _store_sums(n_modes, r, 5)
        if stamp != 0:
            g_reduced = _globaltimer_after(r[0])
    r_a = _block_total0(part_a)
    if local == 0:
        _store_sums(0, r_a, n_modes)
    if n_modes > _CLOSE_MODES:
        r_b = _block_total0(part_b)
        if local == 0:
            _store_sums(_CLOSE_MODES, r_b, n_modes - _CLOSE_MODES)
    # the modes past the first 14, 7 a block reduction
    for ch in range(2 * _CLOSE_MODES, n_modes, _CLOSE_MODES):
        part_m = _interval_vec()
        for k in range(local, n_c, nb):
            part_m = part_m + _cell_modes(cell_int, c0 + k, ch, n_modes)
        r_m = _block_total0(part_m)
        if local == 0:
            _store_sums(ch, r_m, n_modes - ch)
    block_sync()
    return f0, f1, g_drive, g_loaded, g_reduced


@wp.func
def _close_modes(
    case: wp.int32,
    local: wp.int32,
    n_sub: wp.int32,
    dt: wp.float64,
    f0: wp.float64,
    f1: wp.float64,
    modal_omega: wp.array2d[wp.float64],
    modal_zeta: wp.array2d[wp.float64],
    modal_mass: wp.array2d[wp.float64],
    drive_psi: wp.array2d[wp.float64],
    propagator: wp.array3d[wp.float64],
    quadrature: wp.array4d[wp.float64],
    modal_q: wp.array2d[wp.float64],
    modal_qd: wp.array2d[wp.float64],
    modal_qdd: wp.array2d[wp.float64],
):
    """The second part of the close (:func:`_close_sums`): every mode's update over the interval from the first
    part's sums (in the shared particle buffer) and the drive ``f0``, ``f1`` [N] at the interval's ends, its drive
    work and modal damping into the shared buffer; ends at a block barrier."""
    nb = wp.block_dim()
    n_modes = modal_q.shape[1]
    zero = wp.float64(0.0)
    interval = wp.float64(n_sub) * dt
    for m in range(local, n_modes, nb):
        load = _shared_f64(m, zero, 0) / interval  # interval-mean modal load of the cells [N]
        mass = modal_mass[case, m]
        om = modal_omega[case, m]
        two_zeta_om = wp.float64(2.0) * modal_zeta[case, m] * om
        u0 = (drive_psi[case, m] * f0 + load) / mass
        u1 = (drive_psi[case, m] * f1 + load) / mass
        q = modal_q[case, m]
        qd = modal_qd[case, m]
        qn = (propagator[case, m, 0] * q + propagator[case, m, 1] * qd + propagator[case, m, 4] * u0
              + propagator[case, m, 6] * u1)
        qdn = (propagator[case, m, 2] * q + propagator[case, m, 3] * qd + propagator[case, m, 5] * u0
               + propagator[case, m, 7] * u1)
        # the mode's drive work and modal damping over the interval [J]: 3-point Gauss-Legendre on the mode's exact
        # trajectory under the same hold (``quadrature[case, m, g]``: the propagator to node g, the node, its weight;
        # the trapezoid of the interval's ends erred by ~(omega T)^2 / 12 of a mode's terms, 1.2 % for a 6 kHz mode at
        # 10 steps: the ledger of a driven 93 % bed closed to 2.7e-3 with it, 1.5e-4 now; benchmarks/RESULTS.md).
        # Read before the mode's new state is stored: a load after a store to another array waits for the store's
        # round trip (the compiler cannot rule out that the arrays alias)
        dw = zero
        dm = zero
        for g in range(3):
            qdg = (quadrature[case, m, g, 2] * q + quadrature[case, m, g, 3] * qd + quadrature[case, m, g, 5] * u0
                   + quadrature[case, m, g, 7] * u1)
            fr = quadrature[case, m, g, 8]
            wg = quadrature[case, m, g, 9]
            dw = dw + wg * (f0 + (f1 - f0) * fr) * qdg
            dm = dm + wg * qdg * qdg
        modal_q[case, m] = qn
        modal_qd[case, m] = qdn
        modal_qdd[case, m] = u1 - two_zeta_om * qdn - om * om * qn
        _shared_f64(n_modes + 5 + 2 * m, interval * drive_psi[case, m] * dw, 1)
        _shared_f64(n_modes + 6 + 2 * m, interval * two_zeta_om * mass * dm, 1)
    block_sync()


@wp.func
def _close_ledger(case: wp.int32, local: wp.int32, n_sub: wp.int32, dt: wp.float64, f0: wp.float64, f1: wp.float64,
                  n_modes: wp.int32, energy: wp.array2d[wp.float64]):
    """The third part of the close (:func:`_close_sums`): the interval's ledger terms added to ``energy[case]``
    (thread 0)."""
    zero = wp.float64(0.0)
    interval = wp.float64(n_sub) * dt
    hh = wp.float64(0.5) * interval
    if local == 0:
        # the ledger's 8 terms as _close_sums read them
        e0 = _shared_f64(3 * n_modes + 5, zero, 0)
        e1 = _shared_f64(3 * n_modes + 6, zero, 0)
        e2 = _shared_f64(3 * n_modes + 7, zero, 0)
        e3 = _shared_f64(3 * n_modes + 8, zero, 0)
        e4 = _shared_f64(3 * n_modes + 9, zero, 0)
        e5 = _shared_f64(3 * n_modes + 10, zero, 0)
        e6 = _shared_f64(3 * n_modes + 11, zero, 0)
        e7 = _shared_f64(3 * n_modes + 12, zero, 0)
        dw = zero
        dm = zero
        for m in range(n_modes):
            dw = dw + _shared_f64(n_modes + 5 + 2 * m, zero, 0)
            dm = dm + _shared_f64(n_modes + 6 + 2 * m, zero, 0)
        energy[case, 0] = e0 + dw
        energy[case, 1] = e1 + dm
        energy[case, 2] = e2 + _shared_f64(n_modes, zero, 0)
        energy[case, 3] = e3 + _shared_f64(n_modes + 1, zero, 0)
        energy[case, 4] = e4 + _shared_f64(n_modes + 2, zero, 0)
        energy[case, 5] = e5 + _shared_f64(n_modes + 3, zero, 0)
        energy[case, 6] = e6 + hh * (f0 + f1)
        energy[case, 7] = e7 + _shared_f64(n_modes + 4, zero, 0)


@wp.func
def _sample_case(
    case: wp.int32,
    local: wp.int32,
    row: wp.int32,
    c0: wp.int32,
    n_c: wp.int32,
    cell_sample: wp.array2d[wp.float64],
    modal_q: wp.array2d[wp.float64],
    modal_qd: wp.array2d[wp.float64],
    energy: wp.array2d[wp.float64],
    rec_q: wp.array3d[wp.float64],
    rec_qd: wp.array3d[wp.float64],
    rec_case: wp.array3d[wp.float64],
):
    """Row ``row`` of case ``case``'s record, by the block that finished the case's sample launch last: its modal
    state and ledger, and the sums over its cells of ``cell_sample[c] = (F_z, M_x, kinetic, potential, elastic)``
    (read from L2, as :func:`_close_sums` reads the integrals; its cells ``c0 .. c0 + n_c - 1``), in the columns of
    ``record_sample``."""
    nb = wp.block_dim()
    zero = wp.float64(0.0)
    n_modes = modal_q.shape[1]
    # every read before any write (a load after a store waits for the store's round trip, see _close_modes): a
    # thread's first mode and ledger term, the cells' sample terms, then the record's writes
    q = zero
    qd = zero
    if local < n_modes:
        q = modal_q[case, local]
        qd = modal_qd[case, local]
    e = zero
    if local < 8:
        e = energy[case, local]
    part = _interval_vec()
    for k in range(local, n_c, nb):
        c = c0 + k
        part = part + _interval_vec(_load_l2(cell_sample, c, 2), _load_l2(cell_sample, c, 3),
                                    _load_l2(cell_sample, c, 4), _load_l2(cell_sample, c, 0),
                                    _load_l2(cell_sample, c, 1), zero, zero)
    if local < n_modes:
        rec_q[row, case, local] = q
        rec_qd[row, case, local] = qd
    if local < 8:
        rec_case[row, case, local] = e
    # the modes and ledger terms past the block's threads (a small block: the CPU's one thread)
    for m in range(local + nb, n_modes, nb):
        q_m = modal_q[case, m]  # both read before either is written (one round trip)
        qd_m = modal_qd[case, m]
        rec_q[row, case, m] = q_m
        rec_qd[row, case, m] = qd_m
    for k in range(local + nb, 8, nb):
        rec_case[row, case, k] = energy[case, k]
    r = _block_total0(part)
    if local == 0:
        rec_case[row, case, 8] = r[0]
        rec_case[row, case, 9] = r[1]
        rec_case[row, case, 10] = r[2]
        rec_case[row, case, 11] = r[3]
        rec_case[row, case, 12] = r[4]


#: modes the interval's close holds in the block's shared particle buffer (3 doubles a mode, 5 sums and the 8
#: ledger terms; its last double is the step counter's, ``_STEP_SLOT``)
MAX_MODES = (MAX_CELL_PARTICLES * STRIDE - 14) // 3


def subcycle_particles_kernel(max_threads: int = MAX_BLOCK, min_blocks: int = 1, contact_precision: str = "float64",
                              phase_clocks: bool = False, law=None, lanes: int | None = None, layout: str = "items",
                              serial: bool = False, thread_slot: int = 0):
    """The kernel :func:`subcycle_particles` compiled for blocks of at most ``max_threads`` threads with
    at least ``min_blocks`` resident per SM (CUDA ``__launch_bounds__``: fewer registers per thread for
    more resident blocks) and the contact law in ``contact_precision`` ("float64", or "float32": the
    law of :mod:`.contact_f32`, overlaps and relative velocities still in float64); one compiled variant
    per choice, made on first use. ``phase_clocks`` builds a profiling variant that adds thread 0's cycles
    per phase of each launch to its ``clock_out`` (see ``CLOCK_COLUMNS``); the others leave it untouched.
    ``law``, for profiling only, replaces the contact law by another object with ``pair_contact`` and
    ``wall_contact_cs`` of the same signatures (``benchmarks/profile_subcycle.py`` times a law that does no
    contact arithmetic). ``lanes`` compiles the threads per particle in (the launch's ``lanes`` must then equal it:
    the group sums and the group indexing then have constant trip counts and shifts); None takes the launch's.
    ``layout`` "items" evaluates every pair of cell mates once as a contact item and sums the items per particle
    after a barrier; "owner" has each particle's group evaluate its own candidates (pairs from both sides) and
    advance the particle in the same phase: one barrier per stage and a one-pass list rebuild for twice the pair
    evaluations. ``serial`` (owner layout, one lane, this package's float64 law; one-thread blocks: the CPU)
    evaluates each pair once, from its lower particle, and keeps the reaction for the higher one, whose sum it
    joins in the same order; a launch must then have one thread per block. ``thread_slot`` > 0 makes another copy of the
    same kernel in a module of its own (CPU only: each copy holds its own static shared buffers, so that copies
    run concurrently on CPU threads, one slot per thread; see ``SolverSubcycle``'s ``threads``)."""
    if layout not in ("items", "owner"):
        raise ValueError(f"layout must be items or owner, got {layout!r}")
    if contact_precision not in ("float64", "float32"):
        raise ValueError(f"contact precision must be float64 or float32, got {contact_precision!r}")
    if lanes is not None and (int(lanes) < 1 or int(lanes) > 32 or int(lanes) & (int(lanes) - 1)):
        raise ValueError(f"lanes must be a power of two from 1 to 32, got {lanes!r}")
    key = (int(max_threads), int(min_blocks), str(contact_precision), bool(phase_clocks), id(law),
           0 if lanes is None else int(lanes), layout, bool(serial), int(thread_slot))
    owner = layout == "owner"
    clocks = bool(phase_clocks)
    fixed_lanes = key[5]
    if law is None:
        law = contact if contact_precision == "float64" else contact_f32
    # the owner layout evaluates both kinds of contact through one law where the law is this package's float64 or
    # float32 one (the lean float32 law: `_kinematics32`, `_add_contact32`); a profiling law takes a branch per kind
    unified = law is contact or law is contact_f32
    lean32 = law is contact_f32
    serial = bool(serial)
    if serial and (layout != "owner" or law is not contact or (lanes is not None and int(lanes) != 1)):
        raise ValueError("the serial kernel is the owner layout's with one lane and the float64 law")
    pair_contact = law.pair_contact
    wall_contact_cs = law.wall_contact_cs
    if key not in _VARIANTS:

        def subcycle_particles(
            # Model:
            particle_radius: wp.array[wp.float64],
            particle_mass: wp.array[wp.float64],
            particle_inv_inertia: wp.array[wp.float64],
            cell_case: wp.array[wp.int32],
            cell_particle_start: wp.array[wp.int32],
            cell_particle_count: wp.array[wp.int32],
            plane_normal: wp.array[wp.vec3d],
            plane_offset: wp.array[wp.float64],
            case_contact: wp.array2d[wp.float64],
            friction_rate: wp.float64,
            gravity: wp.vec3d,
            dt: wp.float64,
            n_sub: wp.int32,
            lanes: wp.int32,
            skin: wp.float64,
            list_steps: wp.int32,
            eval_only: wp.int32,
            at_rest: wp.int32,
            close: wp.int32,
            sample_row: wp.int32,
            n_cells: wp.int32,
            case_cell_start: wp.array[wp.int32],
            case_cell_count: wp.array[wp.int32],
            cell_psi: wp.array2d[wp.float64],
            cell_dpsi: wp.array2d[wp.float64],
            modal_omega: wp.array2d[wp.float64],
            modal_zeta: wp.array2d[wp.float64],
            modal_mass: wp.array2d[wp.float64],
            drive_psi: wp.array2d[wp.float64],
            drive_samples: wp.array2d[wp.float64],
            drive_rate: wp.float64,
            moment_feedback: wp.float64,
            propagator: wp.array3d[wp.float64],
            quadrature: wp.array4d[wp.float64],
            # State (in place):
            modal_q: wp.array2d[wp.float64],
            modal_qd: wp.array2d[wp.float64],
            modal_qdd: wp.array2d[wp.float64],
            energy: wp.array2d[wp.float64],
            step_count: wp.array[wp.int64],
            close_count: wp.array[wp.int32],
            particle_q: wp.array[wp.vec3d],
            particle_qd: wp.array[wp.vec3d],
            particle_w: wp.array[wp.vec3d],
            stage_q: wp.array[wp.vec3d],
            stage_qd: wp.array[wp.vec3d],
            stage_w: wp.array[wp.vec3d],
            # Out:
            cell_int_out: wp.array2d[wp.float64],
            flag_out: wp.array[wp.int32],
            clock_out: wp.array2d[wp.int64],
            cell_sample_out: wp.array2d[wp.float64],
            rec_q: wp.array3d[wp.float64],
            rec_qd: wp.array3d[wp.float64],
            rec_case: wp.array3d[wp.float64],
        ):
            """``n_sub`` RK4 steps of the particles of cell ``c`` (one block per cell, ``groups * lanes``
            threads: at a list rebuild particle ``p`` is served by group ``p % groups``, lane ``sub`` of a
            group testing every ``lanes``-th candidate; at a stage, in the item layout, thread ``local`` evaluates
            every ``block_dim``-th contact item, then the same groups sum their particles' items and advance them;
            in the owner layout the groups evaluate, sum and advance their particles at once).

            The cell moves by the Taylor polynomial of its heave and tilt from the modal state at the interval start
            (:func:`_cell_predictor`; held at rest with ``at_rest``). Writes ``cell_int_out[c]`` (see
            ``INTERVAL_COLUMNS``; then, where the array has the columns, the cell's impulse on each mode [N s]),
            adds 1 to
            ``flag_out[0]`` for every particle stage faster than ``skin / (4 list_steps dt)`` (the contact
            lists, rebuilt every ``list_steps`` steps, may then have missed a contact) and to ``flag_out[1]``
            for every rebuild with more than ``ITEM_CAPACITY`` items (item layout) or for every particle with more
            candidates than its list holds (owner layout; contacts then dropped). Particle state
            arrays are read at the start and written at the end. With ``eval_only`` (and ``n_sub`` 1) it
            advances nothing: it builds the lists of the current state and writes that state's cell reaction
            force [N], moment [N m] and contact elastic energy [J] into columns 0, 1 and 4 of
            ``cell_int_out`` (the layout of ``State.cell_load``), for the recorder.

            With ``close`` the launch also closes the interval: its grid is the ``n_cells`` cell blocks and one
            block per case after them (which moves no particle, so that a case without cells closes too), and
            the block that finishes a case's interval last (a counter per case in ``close_count``, reset by it)
            updates the case's modes, modal accelerations and ledger (:func:`_close_sums`); with one case that
            block, with several the last block of the launch, advances ``step_count`` by ``n_sub``. With
            ``sample_row`` >= 0 the launch first takes a recorder sample of the state it starts from (grid as for
            ``close``; with ``eval_only`` the sample alone): the evaluation of that state, whose loads and particle
            energies each cell block writes into ``cell_sample_out[c] = (F_z [N], M_x [N m], kinetic [J],
            gravitational potential [J], contact elastic [J])``, then the launch's steps (whose first list rebuild
            is the sample's); the last block of each case writes the case's row ``sample_row`` of ``rec_q``,
            ``rec_qd``, ``rec_case`` (the layout of ``record_sample``'s) before the case's modal update.
            """
            c, local = wp.tid()
            t_entry = wp.int64(0)
            g_entry = wp.int64(0)
            g_done = wp.int64(0)
            g_passed = wp.int64(0)
            g_sums = wp.int64(0)
            g_modes = wp.int64(0)
            g_fenced = wp.int64(0)
            g_drive = wp.int64(0)
            g_loaded = wp.int64(0)
            g_reduced = wp.int64(0)
            if wp.static(clocks):
                t_entry = _clock()
                g_entry = _globaltimer()
            if wp.static(thread_slot > 0):  # another CPU thread's copy: a module (and static buffers) of its own
                _thread_slot = wp.static(int(thread_slot))
            ln = lanes
            if wp.static(fixed_lanes > 0):
                ln = wp.static(max(fixed_lanes, 1))
            groups = wp.block_dim() / ln
            g = local / ln
            sub = local - g * ln
            n_steps = n_sub
            case = c - n_cells
            start = wp.int32(0)
            count = wp.int32(0)
            if c < n_cells:
                case = cell_case[c]
                start = cell_particle_start[c]
                count = cell_particle_count[c]
            else:  # a case block of the close: no particles
                n_steps = 0
            n_planes = plane_offset.shape[0]
            n_cand = count + n_planes
            p_end = ((count + groups - 1) / groups) * groups  # the same trip count for every lane of the block
            n_it = (n_cand + ln - 1) / ln
            # the owner layout's candidate lists: particle p's at p * lcap (the item region of the shared ints)
            lcap = wp.min(_LIST_INTS / wp.max(count, 1), _CODE)
            kpp = case_contact[case, 0]
            kpw = case_contact[case, 1]
            a_pp = case_contact[case, 2]
            a_pw = case_contact[case, 3]
            mu_pp = case_contact[case, 4]
            mu_pw = case_contact[case, 5]
            # the float32 law's constants (unused by the float64 law)
            kpp32 = wp.float32(kpp)
            kpw32 = wp.float32(kpw)
            a_pp32 = wp.float32(a_pp)
            a_pw32 = wp.float32(a_pw)
            mu_pp32 = wp.float32(mu_pp)
            mu_pw32 = wp.float32(mu_pw)
            rate32 = wp.float32(friction_rate)
            zero = wp.float64(0.0)
            moving = wp.int32(0)
            if at_rest == 0 and c < n_cells:
                moving = wp.int32(1)
            cw, cwd, cwdd, cth, cthd, cthdd = _cell_predictor(c, case, local, moving, cell_psi, cell_dpsi, modal_q,
                                                              modal_qd, modal_qdd)
            zv = wp.vec3d(zero, zero, zero)
            half = wp.float64(0.5)
            h6 = dt / wp.float64(6.0)
            v_lim = skin / (wp.float64(4.0) * wp.float64(list_steps) * dt)
            t_start = wp.int64(0)
            if wp.static(clocks):
                t_start = _clock()
            t_last = t_start
            ck0 = wp.int64(0)
            ck1 = wp.int64(0)
            ck2 = wp.int64(0)
            ck3 = wp.int64(0)
            ck4 = wp.int64(0)
            ck5 = wp.int64(0)
            # load the cell into shared memory, each particle's radius and mass checked against the first's (blocks
            # of threads)
            odd = wp.int32(0)
            for p in range(g, count, groups):
                if sub == 0:
                    i = start + p
                    if wp.static(not serial):
                        if particle_radius[i] != particle_radius[start] or particle_mass[i] != particle_mass[start]:
                            odd = wp.int32(1)
                    bp = p * _STRIDE
                    _sh_set_vec(bp, particle_q[i])
                    _sh_set_vec(bp + 3, particle_qd[i])
                    _sh_set_vec(bp + 6, particle_w[i])
                    _sh_set_vec(bp + 18, particle_q[i])
                    _sh_set_vec(bp + 21, particle_qd[i])
                    _sh_set_vec(bp + 24, particle_w[i])
                    _sh_set_vec(bp + 27, zv)
                    _sh_set_vec(bp + 30, zv)
                    _sh_set_vec(bp + 33, zv)
                    _shared_f64(bp + 36, particle_radius[i], 1)
                    _shared_f64(bp + 37, particle_mass[i], 1)
                    _shared_f64(bp + 38, particle_inv_inertia[i], 1)
                    _shared_f64(bp + 39, wp.float64(1.0) / particle_mass[i], 1)
            # the tilt at the interval start (its cos and sin at every stage follow by the angle sum)
            cth_c = wp.cos(cth)
            cth_s = wp.sin(cth)
            # the cell's motion at the stages of the first step
            for s_row in range(local, 4, wp.block_dim()):
                _put_cell_motion(0, s_row, dt, cw, cwd, cwdd, cth, cthd, cthdd, cth_c, cth_s)
            # a cell of particles of one radius and mass (bitwise) takes its contact laws' constants from here: the
            # values each contact's own radii and masses give (in blocks of threads the barrier after the load
            # tells every thread; the CPU's one-thread blocks read the shared state again, ~3 % faster there than the
            # loaders' check, benchmarks/RESULTS.md)
            uniform = wp.int32(1)
            if wp.static(serial):
                block_sync()
                for j in range(1, count):
                    if _sh(j * _STRIDE + 36) != _sh(36) or _sh(j * _STRIDE + 37) != _sh(37):
                        uniform = wp.int32(0)
            else:
                uniform = 1 - _block_sync_or(odd)
            r0 = _sh(36)
            m0 = _sh(37)
            if count == 0:
                uniform = wp.int32(0)
                r0 = wp.float64(1.0)
                m0 = wp.float64(1.0)
            ka_c, kb_c, me_c = contact.pair_factors(r0, r0, m0, m0)
            kn_c, eta_c = contact.law_constants(kpp, ka_c, kb_c, a_pp, me_c)
            kn_wc, eta_wc = contact.law_constants(kpw, r0, r0, a_pw, m0)
            # the same for the float32 law (unused by the float64 law)
            r032 = wp.float32(r0)
            m032 = wp.float32(m0)
            kn_c32, eta_c32, me_c32 = contact_f32.pair_constants(kpp32, a_pp32, r032, r032, m032, m032)
            kn_wc32, eta_wc32 = contact_f32.wall_constants(kpw32, a_pw32, r032, m032)
            if wp.static(clocks):
                t_now = _clock()
                ck0 = ck0 + (t_now - t_last)
                t_last = t_now
            i_fz, i_mx, i_pn, i_pf, i_u, i_pz, i_pm = _no_integrals()
            n_items = wp.int32(0)
            n_pairs = wp.int32(0)
            wall_base = wp.int32(0)
            # a recorder sample of the state the launch starts from: its evaluation first (an eval-only launch
            # is that evaluation alone)
            pre = wp.int32(0)
            if sample_row >= 0 and eval_only == 0 and c < n_cells:
                pre = wp.int32(1)
            for pass_i in range(n_steps + pre):
                step = wp.max(pass_i - pre, 0)
                ev = eval_only != 0 or pass_i < pre  # an evaluation of the state: no advance
                # contact items from the state at the start of every list_steps-th step: for every
                # particle its cell mates and planes within the skin, all pair items of the cell first
                # (particle-major, candidates ascending), then all wall items, so that warps evaluating
                # items mostly run one contact law (the sample's evaluation built those of step 0)
                if step % list_steps == 0 and (pre == 0 or pass_i != 1):
                    # the cell's heave and tilt at the step start: those of its first stage
                    w0, wd0, thd0, cs0, sn0 = _cell_motion(step, 0)
                    if wp.static(owner):
                        # each particle's cell mates and planes within the skin, in candidate order
                        for p in range(g, p_end, groups):
                            n_list = wp.int32(0)
                            for it in range(n_it):
                                k = it * ln + sub
                                kind = _candidate(p, k, count, n_cand, skin, w0, cs0, sn0, plane_normal, plane_offset)
                                bits = _group_ballot(wp.min(kind, 1), ln)
                                slot = n_list + _popc_below(bits, sub)
                                if kind != 0 and slot < lcap:
                                    _shared_i32(p * lcap + slot, k, 1)
                                n_list = n_list + _popc_below(bits, 32)
                            if p < count and sub == 0:
                                if n_list > lcap:
                                    wp.atomic_add(flag_out, 1, 1)
                                _shared_i32(_LIST_COUNT + p, wp.min(n_list, lcap), 1)
                        block_sync()
                    else:
                        # pass 1: each particle's numbers of own pairs (mates above it), incoming pairs (mates
                        # below it) and planes, packed
                        for p in range(g, p_end, groups):
                            n_pack = wp.int32(0)
                            for it in range(n_it):
                                k = it * ln + sub
                                kind = _candidate(p, k, count, n_cand, skin, w0, cs0, sn0, plane_normal, plane_offset)
                                bits_o, bits_i, bits_w = _kind_ballots(kind, ln)
                                n_pack = (n_pack + _popc_below(bits_o, 32) + _P1 * _popc_below(bits_i, 32)
                                          + _P2 * _popc_below(bits_w, 32))
                            if p < count and sub == 0:
                                _shared_i32(_NP_BASE + p, n_pack, 1)
                        block_sync()
                        # pass 2: first entries of each particle, and its candidates again, into place
                        total = wp.int32(0)
                        for j in range(count):
                            total = total + _shared_i32(_NP_BASE + j, 0, 0)
                        n_pairs = total % _P1
                        # the plane items start at a warp boundary, so that no warp runs both contact laws
                        wall_base = n_pairs
                        if wp.block_dim() > 1:
                            wall_base = ((n_pairs + 31) / 32) * 32
                        n_items = wall_base + total / _P2
                        if n_items > _ITEM_CAP:
                            if local == 0:
                                wp.atomic_add(flag_out, 1, 1)
                            n_items = _ITEM_CAP
                        for p in range(g, p_end, groups):
                            before = wp.int32(0)
                            if p < count:
                                for j in range(p):
                                    before = before + _shared_i32(_NP_BASE + j, 0, 0)
                            own0 = before % _P1
                            in0 = (before / _P1) % _P1
                            wall0 = wall_base + before / _P2
                            if p < count and sub == 0:
                                _shared_i32(_OFF_BASE + p, own0 + _P1 * in0, 1)
                                _shared_i32(_OFFW_BASE + p, wall0, 1)
                            run_o = wp.int32(0)
                            run_i = wp.int32(0)
                            run_w = wp.int32(0)
                            for it in range(n_it):
                                k = it * ln + sub
                                kind = _candidate(p, k, count, n_cand, skin, w0, cs0, sn0, plane_normal, plane_offset)
                                bits_o, bits_i, bits_w = _kind_ballots(kind, ln)
                                slot = _ITEM_CAP
                                base = 0
                                if kind == 1:
                                    slot = own0 + run_o + _popc_below(bits_o, sub)
                                elif kind == 3:
                                    slot = in0 + run_i + _popc_below(bits_i, sub)
                                    base = _IN_BASE
                                elif kind == 2:
                                    slot = wall0 + run_w + _popc_below(bits_w, sub)
                                if slot < _ITEM_CAP:
                                    _shared_i32(base + slot, p * _CODE + k, 1)
                                run_o = run_o + _popc_below(bits_o, 32)
                                run_i = run_i + _popc_below(bits_i, 32)
                                run_w = run_w + _popc_below(bits_w, 32)
                        block_sync()
                        # pass 3: each incoming entry (p, k < p) becomes the index of the item (k, p)
                        for e in range(local, wp.min(n_pairs, _ITEM_CAP), wp.block_dim()):
                            code = _shared_i32(_IN_BASE + e, 0, 0)
                            p = code / _CODE
                            k = code - p * _CODE
                            o = _shared_i32(_OFF_BASE + k, 0, 0) % _P1
                            o1 = wp.min(o + _shared_i32(_NP_BASE + k, 0, 0) % _P1, _ITEM_CAP)
                            found = wp.int32(-1)
                            for it in range(o, o1):
                                if _shared_i32(it, 0, 0) == k * _CODE + p:
                                    found = it
                            _shared_i32(_IN_BASE + e, found, 1)
                        block_sync()
                    if wp.static(clocks):
                        t_now = _clock()
                        ck1 = ck1 + (t_now - t_last)
                        t_last = t_now
                for s in range(4):
                    w, wd, thd, cs, sn = _cell_motion(step, s)
                    if s == 3:  # the next step's motion, into the other half of the table (read after a barrier)
                        for s_row in range(local, 4, wp.block_dim()):
                            _put_cell_motion(step + 1, s_row, dt, cw, cwd, cwdd, cth, cthd, cthdd, cth_c, cth_s)
                    b = rk4_weight(s)
                    bh = b * h6
                    last = s == 3 and step == n_sub - 1
                    if ev:  # the loads of the state itself, unweighted
                        bh = wp.float64(1.0)
                        last = True
                    # the stage reads one state buffer and its owners write the next stage into the other
                    rd = (s % 2) * 9
                    wr = 9 - rd
                    if wp.static(owner):
                        # each particle's group evaluates its candidates (lane sub every lanes-th; a pair from both
                        # sides, each side its half of the pair's powers and energy), sums them, and its lanes advance
                        # it
                        if wp.static(serial):
                            # one thread runs the block (the CPU): each pair once, from its lower particle, whose
                            # reaction waits in the item buffer for the higher one (the sums in the same order)
                            for p in range(count):
                                _item_set_vec(p * _ITEM_STRIDE, zv)
                                _item_set_vec(p * _ITEM_STRIDE + 3, zv)
                        for p in range(g, p_end, groups):
                            f = zv
                            tq = zv
                            if p < count:
                                if wp.static(serial):
                                    f = _item_vec(p * _ITEM_STRIDE)
                                    tq = _item_vec(p * _ITEM_STRIDE + 3)
                                bp = p * _STRIDE
                                pi = _sh_vec(bp + rd)
                                vi = _sh_vec(bp + rd + 3)
                                wi = _sh_vec(bp + rd + 6)
                                ri = _sh(bp + 36)
                                mi = _sh(bp + 37)
                                if wp.static(lean32):
                                    ri32 = wp.float32(ri)
                                    mi32 = wp.float32(mi)
                                    wi32 = contact_f32.to_f32(wi)
                                    kn_w = kn_wc32
                                    eta_w = eta_wc32
                                    if uniform == 0:
                                        kn_w, eta_w = contact_f32.wall_constants(kpw32, a_pw32, ri32, mi32)
                                for e in range(sub, _shared_i32(_LIST_COUNT + p, 0, 0), ln):
                                    k = _shared_i32(p * lcap + e, 0, 0)
                                    if wp.static(serial):
                                        if k < p:
                                            continue  # the lower particle's evaluation left its reaction
                                    if wp.static(lean32):
                                        # as below, with the float32 law
                                        kin = _kinematics32(k, count, rd, pi, vi, wi32, ri, ri32, mi32,
                                                            plane_normal, plane_offset, w, cs, sn, wd, thd, kpp32,
                                                            a_pp32, mu_pp32, kn_w, eta_w, mu_pw32, half, uniform,
                                                            kn_c32, eta_c32, me_c32)
                                        touch, nrm, delta, v_rel, kn, eta, me, mu, arm_i, arm, hw = kin
                                        f, tq, i_pn, i_pf, i_u, i_fz, i_mx, i_pz, i_pm, fc = _add_contact32(
                                            touch, k >= count, last, nrm, delta, v_rel, kn, eta, me, mu, rate32,
                                            arm_i, arm, hw, bh, wd, thd, f, tq, i_pn, i_pf, i_u, i_fz, i_mx, i_pz,
                                            i_pm)
                                    elif wp.static(unified):
                                        # a warp's lanes hold cell mates and planes alike: only the kinematics
                                        # of the contact branch, its law runs once for both kinds
                                        hw_pair = half
                                        if wp.static(serial):
                                            hw_pair = wp.float64(1.0)
                                        kin = _kinematics(k, count, rd, pi, vi, wi, ri, mi, plane_normal, plane_offset,
                                                          w, cs, sn, wd, thd, kpp, a_pp, mu_pp, kpw, a_pw, mu_pw,
                                                          hw_pair, uniform, kn_c, eta_c, me_c, kn_wc, eta_wc)
                                        touch, nrm, delta, v_rel, kn, eta, m_eff, arm_i, arm_j, arm, mu, hw = kin
                                        # the law where the candidate touches (a plane's reaction on the cell: -fc at
                                        # the contact point)
                                        f, tq, i_pn, i_pf, i_u, i_fz, i_mx, i_pz, i_pm, fc = _add_contact(
                                            touch, k >= count, last, nrm, delta, v_rel, kn, eta, mu, m_eff,
                                            friction_rate, arm_i, arm, hw, bh, wd, thd, f, tq, i_pn, i_pf, i_u, i_fz,
                                            i_mx, i_pz, i_pm)
                                        if wp.static(serial):
                                            if touch != 0 and k < count:
                                                ik = k * _ITEM_STRIDE
                                                _item_set_vec(ik, _item_vec(ik) - fc)
                                                _item_set_vec(ik + 3, _item_vec(ik + 3) + wp.cross(arm_j * nrm, fc))
                                    elif k < count:
                                        bk = k * _STRIDE
                                        fc, tc, tk, pn, pf, u = pair_contact(pi, vi, wi, ri, mi, _sh_vec(bk + rd),
                                                                                _sh_vec(bk + rd + 3),
                                                                                _sh_vec(bk + rd + 6), _sh(bk + 36),
                                                                                _sh(bk + 37), kpp, a_pp, mu_pp,
                                                                                friction_rate)
                                        f = f + fc
                                        tq = tq + tc
                                        i_pn = i_pn + bh * pn
                                        i_pf = i_pf + bh * pf
                                        if last:
                                            i_u = i_u + u
                                    else:
                                        kp = k - count
                                        fc, tc, fz, mx, pn, pf, u = wall_contact_cs(pi, vi, wi, ri, mi,
                                                                                    plane_normal[kp], plane_offset[kp],
                                                                                    w, cs, sn, wd, thd, kpw, a_pw,
                                                                                    mu_pw, friction_rate)
                                        f = f + fc
                                        tq = tq + tc
                                        i_fz, i_mx, i_pz, i_pm = _wall_terms(i_fz, i_mx, i_pz, i_pm, bh, fz, mx, wd,
                                                                             thd)
                                        i_pn = i_pn + bh * pn
                                        i_pf = i_pf + bh * pf
                                        if last:
                                            i_u = i_u + u
                            f, tq = _group_split_ft(f, tq, ln)
                            if p < count and not ev:
                                # the group's lanes advance the particle's position, velocity and spin at once
                                _advance_parts(p, sub, ln, rd, wr, s, f, tq, b, h6, dt, gravity, v_lim,
                                               flag_out)
                        block_sync()
                        if wp.static(clocks):
                            t_now = _clock()
                            ck2 = ck2 + (t_now - t_last)
                            t_last = t_now
                        if ev:
                            break
                    else:
                        # every thread evaluates whole contact items: a pair's force on its first particle and
                        # both particles' torques, or a plane's force and torque on its particle
                        for it in range(local, n_items, wp.block_dim()):
                            if it >= n_pairs and it < wall_base:
                                continue  # the padding before the plane items
                            code = _shared_i32(it, 0, 0)
                            p = code / _CODE
                            k = code - p * _CODE
                            bp = p * _STRIDE
                            pi = _sh_vec(bp + rd)
                            vi = _sh_vec(bp + rd + 3)
                            wi = _sh_vec(bp + rd + 6)
                            ri = _sh(bp + 36)
                            mi = _sh(bp + 37)
                            fc = zv
                            tc = zv
                            tk = zv
                            if k < count:
                                bk = k * _STRIDE
                                fc, tc, tk, pn, pf, u = pair_contact(pi, vi, wi, ri, mi, _sh_vec(bk + rd),
                                                                        _sh_vec(bk + rd + 3), _sh_vec(bk + rd + 6),
                                                                        _sh(bk + 36), _sh(bk + 37), kpp, a_pp, mu_pp,
                                                                        friction_rate)
                                # the pair's halves of both particles
                                i_pn = i_pn + bh * (pn + pn)
                                i_pf = i_pf + bh * (pf + pf)
                                if last:
                                    i_u = i_u + (u + u)
                            else:
                                kp = k - count
                                fc, tc, fz, mx, pn, pf, u = wall_contact_cs(pi, vi, wi, ri, mi, plane_normal[kp],
                                                                            plane_offset[kp], w, cs, sn, wd, thd, kpw,
                                                                            a_pw, mu_pw, friction_rate)
                                i_fz, i_mx, i_pz, i_pm = _wall_terms(i_fz, i_mx, i_pz, i_pm, bh, fz, mx, wd, thd)
                                i_pn = i_pn + bh * pn
                                i_pf = i_pf + bh * pf
                                if last:
                                    i_u = i_u + u
                            ib = it * _ITEM_STRIDE
                            _item_set_vec(ib, fc)
                            _item_set_vec(ib + 3, tc)
                            _item_set_vec(ib + 6, tk)
                        block_sync()
                        if wp.static(clocks):
                            t_now = _clock()
                            ck2 = ck2 + (t_now - t_last)
                            t_last = t_now
                        if ev:
                            break
                        # every particle's group sums its items in candidate order (mates below it, mates above
                        # it, planes; lane sub takes every lanes-th of them), then its lanes advance it into the other
                        # state buffer
                        for p in range(g, p_end, groups):
                            f = zv
                            tq = zv
                            if p < count:
                                npk = _shared_i32(_NP_BASE + p, 0, 0)
                                off = _shared_i32(_OFF_BASE + p, 0, 0)
                                n_in = (npk / _P1) % _P1
                                n_own = npk % _P1
                                e_in = off / _P1
                                e_own = off % _P1 - n_in
                                e_w = _shared_i32(_OFFW_BASE + p, 0, 0) - n_in - n_own
                                for j in range(sub, n_in + n_own + npk / _P2, ln):
                                    if j < n_in:
                                        if e_in + j < _ITEM_CAP:
                                            it = _shared_i32(_IN_BASE + e_in + j, 0, 0)
                                            if it >= 0:
                                                ib = it * _ITEM_STRIDE
                                                f = f - _item_vec(ib)
                                                tq = tq + _item_vec(ib + 6)
                                    else:
                                        e = e_own + j
                                        if j >= n_in + n_own:
                                            e = e_w + j
                                        if e < _ITEM_CAP:
                                            ib = e * _ITEM_STRIDE
                                            f = f + _item_vec(ib)
                                            tq = tq + _item_vec(ib + 3)
                            f, tq = _group_sum_ft(f, tq, ln)
                            if p >= count:
                                continue
                            # RK4 stage of the particle: its position, velocity and spin by the group's lanes at once
                            for j in range(sub, 3, ln):
                                _advance(p * _STRIDE, rd, wr, s, j, f, tq, b, h6, dt, gravity, v_lim, flag_out)
                        block_sync()
                        if wp.static(clocks):
                            t_now = _clock()
                            ck3 = ck3 + (t_now - t_last)
                            t_last = t_now
                if sample_row >= 0 and pass_i == 0:
                    # the sample's loads, just evaluated (its particle energies at the end); then the interval's
                    # integrals start from zero
                    r = _block_total0(_interval_vec(i_fz, i_mx, zero, zero, i_u, zero, zero))
                    if local == 0 and c < n_cells:
                        cell_sample_out[c, 0] = r[0]
                        cell_sample_out[c, 1] = r[1]
                        cell_sample_out[c, 4] = r[4]
                    i_fz, i_mx, i_pn, i_pf, i_u, i_pz, i_pm = _no_integrals()
            sampling = sample_row >= 0
            if sampling:
                # the sample's particle energies, of the state the launch started from (still in the state
                # arrays: the write-back follows)
                s_ke = zero
                s_pe = zero
                for p in range(g, count, groups):
                    if sub == 0:
                        i = start + p
                        s_v = particle_qd[i]
                        s_w = particle_w[i]
                        s_m = particle_mass[i]
                        s_ke = (s_ke + half * s_m * wp.dot(s_v, s_v)
                                + half * wp.dot(s_w, s_w) / particle_inv_inertia[i])
                        s_pe = s_pe - s_m * wp.dot(gravity, particle_q[i])
                r = _block_total0(_interval_vec(zero, zero, s_ke, s_pe, zero, zero, zero))
                if local == 0 and c < n_cells:
                    cell_sample_out[c, 2] = r[2]
                    cell_sample_out[c, 3] = r[3]
            # write the cell back
            for p in range(g, count, groups):
                if sub == 0 and eval_only == 0:
                    i = start + p
                    bp = p * _STRIDE
                    particle_q[i] = _sh_vec(bp + 18)
                    particle_qd[i] = _sh_vec(bp + 21)
                    particle_w[i] = _sh_vec(bp + 24)
                    stage_q[i] = _sh_vec(bp + 18)
                    stage_qd[i] = _sh_vec(bp + 21)
                    stage_w[i] = _sh_vec(bp + 24)
            # the cell's interval integrals: one block reduction of the threads' 7 partial sums
            part = _interval_vec(i_fz, i_mx, i_pn, i_pf, i_u, i_pz, i_pm)
            r = _block_total0(part)
            if local == 0 and c < n_cells:
                if eval_only != 0:  # the cell's reaction force, moment and contact elastic energy
                    if not sampling:
                        cell_int_out[c, 0] = r[0]
                        cell_int_out[c, 1] = r[1]
                        cell_int_out[c, 4] = r[4]
                else:
                    for j in range(INTERVAL_COLUMNS):
                        cell_int_out[c, j] = r[j]
                    # and its impulses on the modes, for the close (which then reads every cell's in one wave), 7
                    # modes a round of loads
                    n_cm = wp.min(modal_q.shape[1], cell_int_out.shape[1] - INTERVAL_COLUMNS)
                    for ch in range(0, n_cm, _CLOSE_MODES):
                        _store_row(cell_int_out, c, INTERVAL_COLUMNS + ch,
                                   _mode_loads(c, ch, cell_psi, cell_dpsi, moment_feedback, r[0], r[1]), n_cm - ch)
            if wp.static(clocks):
                g_done = _globaltimer()
            if close != 0 or sampling:
                # the last of the case's blocks (its cells and its case block) to get here closes its interval or
                # writes its sample
                if local == 0:
                    # the close's first reads, before the fence (whose L1 invalidation would make each an L2 round
                    # trip on the close's path) and overlapping it: the case's cells and the step counter (no block
                    # advances it before every block of the launch has counted)
                    c0_case = case_cell_start[case]
                    n_c_case = case_cell_count[case]
                    n0_case = step_count[0]
                    _fence()
                    closer = wp.int32(0)
                    if wp.atomic_add(close_count, case, 1) == n_c_case:
                        closer = wp.int32(1)
                        close_count[case] = 0
                    _close_handover(closer, c0_case, n_c_case, n0_case)
                block_sync()
                if wp.static(clocks):
                    g_passed = _globaltimer()
                    t_now = _clock()
                    ck4 = ck4 + (t_now - t_last)
                    t_last = t_now
                if _shared_i32(0, 0, 0) != 0:
                    _fence()
                    if wp.static(clocks):
                        g_fenced = _globaltimer()
                    c0_case = _shared_i32(1, 0, 0)
                    n_c_case = _shared_i32(2, 0, 0)
                    if sampling:  # the row of the state the launch started from, before the modal update
                        _sample_case(case, local, sample_row, c0_case, n_c_case, cell_sample_out, modal_q, modal_qd,
                                     energy, rec_q, rec_qd, rec_case)
                        block_sync()
                    if close != 0:
                        n0 = wp.int64(_shared_f64(_STEP_SLOT, zero, 0))
                        f0, f1, g_drive, g_loaded, g_reduced = _close_sums(
                            case, local, n_sub, dt, modal_q.shape[1], c0_case, n_c_case, n0, drive_samples,
                            drive_rate, cell_int_out, energy, wp.static(int(clocks)))
                        if wp.static(clocks):
                            g_sums = _globaltimer()
                        _close_modes(case, local, n_sub, dt, f0, f1, modal_omega, modal_zeta, modal_mass, drive_psi,
                                     propagator, quadrature, modal_q, modal_qd, modal_qdd)
                        if wp.static(clocks):
                            g_modes = _globaltimer()
                        _close_ledger(case, local, n_sub, dt, f0, f1, modal_q.shape[1], energy)
                        if local == 0 and close_count.shape[0] == 2:
                            # with one case its closer counted last, so every block has read the step counter
                            # (before its count): advanced here from the value handed over (no second load), without
                            # the launch's count of finished blocks (a fence and an atomic on the close's path)
                            step_count[0] = n0 + wp.int64(n_sub)
                n_cases = close_count.shape[0] - 1
                if local == 0 and close != 0 and n_cases > 1:
                    # several cases: the launch's last block advances the step counter, once every block has read
                    # it (each before its case's count), from the value its thread 0 read
                    _fence()
                    if wp.atomic_add(close_count, n_cases, 1) == n_cells + n_cases - 1:
                        step_count[0] = wp.int64(_shared_f64(_STEP_SLOT, zero, 0)) + wp.int64(n_sub)
                        close_count[n_cases] = 0
                if wp.static(clocks):
                    t_now = _clock()
                    ck5 = ck5 + (t_now - t_last)
                    t_last = t_now
            # the next launch reuses the shared buffers
            block_sync()
            if wp.static(clocks):
                t_now = _clock()
                ck4 = ck4 + (t_now - t_last)
                t_last = t_now
                if local == 0 and c < n_cells:  # the cell blocks' rows (a close's case blocks have none)
                    clock_out[c, 0] = clock_out[c, 0] + (t_start - t_entry)
                    clock_out[c, 1] = clock_out[c, 1] + ck0
                    clock_out[c, 2] = clock_out[c, 2] + ck1
                    clock_out[c, 3] = clock_out[c, 3] + ck2
                    clock_out[c, 4] = clock_out[c, 4] + ck3
                    clock_out[c, 5] = clock_out[c, 5] + ck4
                    clock_out[c, 6] = clock_out[c, 6] + ck5
                    clock_out[c, 7] = clock_out[c, 7] + (t_last - t_entry)
                    g_prev = clock_out[c, 9]
                    if g_prev > wp.int64(0):
                        clock_out[c, 8] = clock_out[c, 8] + (g_entry - g_prev)
                    g_exit = _globaltimer()
                    clock_out[c, 9] = g_exit
                    n_launch = clock_out[c, wp.static(LAUNCH_COUNT_COLUMN)]
                    slot = wp.static(TIMELINE_COLUMN) + wp.static(TIMELINE_STRIDE) * wp.int32(
                        n_launch % wp.int64(wp.static(TIMELINE_LAUNCHES)))
                    clock_out[c, slot] = g_entry
                    clock_out[c, slot + 1] = g_exit
                    clock_out[c, slot + 2] = g_done
                    clock_out[c, slot + 3] = g_passed
                    clock_out[c, slot + 4] = g_sums
                    clock_out[c, slot + 5] = g_modes
                    clock_out[c, slot + 6] = g_fenced
                    clock_out[c, slot + 7] = g_drive
                    clock_out[c, slot + 8] = g_loaded
                    clock_out[c, slot + 9] = g_reduced
                    clock_out[c, wp.static(LAUNCH_COUNT_COLUMN)] = n_launch + wp.int64(1)

        _VARIANTS[key] = wp.kernel(subcycle_particles, launch_bounds=key[:2], module="unique",
                                   module_options={"enable_backward": False, "max_unroll": 0})
        _LAWS.append(law)  # the key holds its id: keep it alive so that the id is not reused
    return _VARIANTS[key]


_VARIANTS = {}
_LAWS = []
