#!/usr/bin/env bash
# Everything the GPU machine does, in one call (device call 2 of the staging in README "Running on the GPU"):
# unpack Warp, install warpdamp, run the benchmarks, the device agreement checks and the test suite on
# cuda:0; results under $OUT.   Usage: bash benchmarks/gpu_run.sh [hybridmin|branches|batchbounds|columns|reduce|quick|cudaquick|handovermin|handover|l2close|nextlease|skinlist|ownerclocks|timeline|ensemble|seated|batch1|batchsizes|lanes|batchblocks|boundary|clockstest|laws|short|batchpair|recheck|prof|cputhreads|resume|f32sub|gl|paper40|clocks|clockcheck|ab|mini|tiny|micro|nano|first|ncu2|lean|batches|ownertrace|cudatests|trace|nsub|ncu|profile|main|bench|batch|stage|check|tests|quicktests|converge|all]... ("none": install only)
set -u
OUT=${OUT:-/tmp/out}
repo=$(pwd)
mkdir -p "$OUT" /tmp/w
if [ ! -d /tmp/w/warp ]; then
  cp .device/wb/part-b /tmp/w/ && cat /tmp/w/part-a /tmp/w/part-b | tar -xJ -C /tmp/w || exit 3
fi
rm -rf /tmp/wd
python3 -m pip install -q --no-deps --no-build-isolation --target /tmp/wd . || exit 4
if ls .device/wheels/*.whl >/dev/null 2>&1; then
  python3 -m pip install -q --no-deps --target /tmp/wd .device/wheels/*.whl
fi
export PYTHONPATH=/tmp/w:/tmp/wd
# baseline commits to time beside this one (target ab), each made here by
#   mkdir -p .device/base && git archive -o .device/base/NAME.tar COMMIT
# and carried with .device/wb
for tarball in .device/base/*.tar; do
  [ -f "$tarball" ] || continue
  name=$(basename "$tarball" .tar)
  rm -rf "/tmp/base_$name" "/tmp/wdb_$name" && mkdir -p "/tmp/base_$name" && tar -xf "$tarball" -C "/tmp/base_$name" \
    && python3 -m pip install -q --no-deps --no-build-isolation --target "/tmp/wdb_$name" "/tmp/base_$name" || exit 5
done
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee "$OUT/gpu.txt"
python3 -c "import warp; print('warp', warp.__version__)" | tee -a "$OUT/gpu.txt"
git -C "$repo" rev-parse --short HEAD 2>/dev/null | tee -a "$OUT/gpu.txt"
# the tree's own digest (the device's copy of .git may be older than its files: on 2026-12-24 it named the session's
# first commit); the same command in a checkout of a commit gives that commit's
(cd "$repo" && echo "tree digest (kernels/*.py warpdamp/*.py) $(cat $(ls kernels/*.py warpdamp/*.py | sort) | sha1sum | cut -c1-16)") \
  | tee -a "$OUT/gpu.txt"
(cd "$repo" && sha1sum kernels/*.py warpdamp/*.py) > "$OUT/tree_files.txt"  # each file's, to compare with a checkout's
cd /tmp
B="$repo/benchmarks/bench_paper.py"
bench() { timeout ${T:-120} python3 "$B" --device cuda:0 --json "$OUT/bench.jsonl" "$@" 2>&1 | grep -v -e '^Module' -e '^Warp' -e '^ *CUDA' -e '^ *Devices' -e '^ *"c' -e '^ *Kernel' -e '^ */root' | tee -a "$OUT/bench.txt"; }
# every baseline package of .device/base timed by this commit's bench_paper.py (its synchronization and options),
# one case for SIM seconds:  baselines SIM
baselines() {
  for tarball in "$repo"/.device/base/*.tar; do
    [ -f "$tarball" ] || continue
    name=$(basename "$tarball" .tar)
    echo "baseline $name:" | tee -a "$OUT/bench.txt"
    PYTHONPATH=/tmp/w:/tmp/wdb_$name T=120 bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time "$1" \
      --subcycle-steps 10 --variants 8:float64:1
  done
}
# every baseline package of .device/base, 16 cases at one lane (the batch default), 10 ms after a 20 ms settle and
# 10 ms of drive:  basebatch
basebatch() {
  for tarball in "$repo"/.device/base/*.tar; do
    [ -f "$tarball" ] || continue
    name=$(basename "$tarball" .tar)
    echo "baseline $name:" | tee -a "$OUT/bench.txt"
    PYTHONPATH=/tmp/w:/tmp/wdb_$name T=150 bench --balls 28 --settle 0.02 --pre-drive 0.01 --sim-time 0.01 \
      --subcycle-steps 10 --variants 1:float64:16:owner:10
  done
}
# this commit and the baselines of .device/base, one case each, alternating, two rounds:  alternate TIMEOUT SIM
alternate() {
  for i in 1 2; do
    T=$1 bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time "$2" --subcycle-steps 10 --variants 8:float64:1
    baselines "$2"
  done
}
# one case with the phase clocks (the launch timeline), 10 steps per beam update, after a 50 ms settle and 50 ms of
# drive:  timeline DEFAULT_TIMEOUT SIM   (T1 overrides the timeout)
timeline() {
  T=${T1:-$1} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time "$2" --subcycle-steps 10 --phase-clocks \
    --variants 8:float64:1:owner
}
# 16 cases after a 20 ms settle and 10 ms of drive, 10 ms timed, VARIANTS (default: one lane, the batch default)
#   cases16 [VARIANTS]
cases16() {
  T=150 bench --balls 28 --settle 0.02 --pre-drive 0.01 --sim-time 0.01 --subcycle-steps 10 \
    --variants "${1:-1:float64:16:owner:10}"
}
# the -k terms past the close and the riding sample that the close's kernel changes run: the phase clocks, the batches'
# close, the close's sums, the convergence and the 40-cell close
CLOSE_TERMS=" or phase_clocks or cases or close_sums or converges or warp_that_holds"
# the CUDA tests of the one-launch interval's close and the riding sample (and more with extra -k terms):
#   cudaclose SECONDS [FILES_AND_TERMS]
cudaclose() {
  timeout "$1" python3 -m pytest -q -p no:cacheprovider --rootdir "$repo" -c "$repo/pyproject.toml" --device cuda:0 \
    "$repo/tests/test_subcycle.py" ${3:-} -k "close_of_cases or riding${2:-}" 2>&1 | tail -6 | tee "$OUT/pytest_cuda_close.txt"
}
# the short targets' timing (micro, nano): VARIANTS on a bed after a 20 ms settle and 20 ms of drive, 20 ms timed
#   onecase VARIANTS
onecase() { bench --balls 28 --settle 0.02 --pre-drive 0.02 --sim-time 0.02 --subcycle-steps 10 --variants "$@"; }
# 16-case variants in one process, twice (alternating):  batch16 VARIANTS
batch16() {
  for i in 1 2; do
    bench --balls 28 --settle 0.02 --pre-drive 0.01 --sim-time 0.01 --subcycle-steps 10 --variants "$1"
  done
}
# the ad73888 baseline (before the one-launch interval and sample), one case, where staged
base_ad73888() {
  if [ -d /tmp/wdb_b_ad73888 ]; then
    echo "baseline b_ad73888:" | tee -a "$OUT/bench.txt"
    PYTHONPATH=/tmp/w:/tmp/wdb_b_ad73888 T=90 bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.02 \
      --subcycle-steps 10 --variants 8:float64:1
  fi
}
for what in "${@:-all}"; do
  case $what in
  quick)
    # the least that says where the current kernel stands: one case and a 16-case batch, float64 and float32,
    # timed on a settled bed stirred by 50 ms of drive as in a record; then one line as the 2026-12-14 figures
    # (1 ms settle, no pre-drive) for comparison with them
    T=${T1:-200} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.05 --subcycle-steps 10 \
      --variants 8:float64:1,4:float64:16,8:float32:1,4:float32:16,16:float64:1,4:float64:1,8:float64:16
    T=60 bench --balls 28 --sim-time 0.02 --subcycle-steps 10 --variants 8:float64:1 ;;
  esac
  case $what in
  skinlist)
    # one contact-list rebuild per coupling interval at twice the skin (the same speed limit, skin / (4 list_steps
    # dt) = 6.25 m/s for the paper's balls) against the default (a rebuild every 5 steps), alternating, one case and
    # 16 cases (~2 min)
    for i in 1 2; do
      onecase 8:float64:1:owner
      bench --balls 28 --settle 0.02 --pre-drive 0.02 --sim-time 0.02 --subcycle-steps 10 --skin 0.2 --list-steps 10 \
        --variants 8:float64:1:owner
    done
    bench --balls 28 --settle 0.02 --pre-drive 0.01 --sim-time 0.01 --subcycle-steps 10 --variants 2:float64:16:owner
    bench --balls 28 --settle 0.02 --pre-drive 0.01 --sim-time 0.01 --subcycle-steps 10 --skin 0.2 --list-steps 10 \
      --variants 2:float64:16:owner ;;
  esac
  case $what in
  ownerclocks)
    # the phase clocks of the owner layout alone (the default kernel), one case and a 16-case batch, on the driven
    # bed of a record: where a launch's ~21 us of fixed cost goes (the blocks' start, load, rebuilds, write-back and
    # close, and the gap from a block's exit to its next launch's entry: ~15.5 us lay outside the clocked phases on
    # 2026-12-23, before the start and the gap were clocked)
    T=${T1:-150} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.05 --subcycle-steps 10 --phase-clocks \
      --variants 8:float64:1:owner,2:float64:16:owner
    T=${T1:-150} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.05 --subcycle-steps 20 --phase-clocks \
      --variants 8:float64:1:owner ;;
  esac
  case $what in
  lanes)
    # one case in the owner layout at 8, 16 and 4 threads per particle, alternating (a settled bed's particle has ~5
    # candidates: one loop trip at 8 and 16 lanes, two at 4; 16 lanes: 448 threads, a register cap of 65536 / 448)
    for i in 1 2; do
      onecase 8:float64:1:owner,16:float64:1:owner,4:float64:1:owner
    done ;;
  esac
  case $what in
  timeline)
    # the phase clocks' timeline, one case at 10 and 20 steps: each launch's period, its boundary (its last block's
    # exit to the next launch's first entry), its blocks' entry spread and spans (mean and longest): does the ~18 us
    # an interval outside the blocks' mean work lie in the launch's end and start or in its slowest cell?
    timeline 150 0.05
    T=${T1:-150} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.05 --subcycle-steps 20 --phase-clocks \
      --variants 8:float64:1:owner ;;
  esac
  case $what in
  ensemble)
    # the 93 % case as 16 seeds of 5.1 s in one batch (examples/ensemble_28balls.toml), then its pooled H1
    # (warpdamp frf --ensemble: 16 averages of 4 s) beside paper40's one 40 s record (~2.5 min of stepping at the
    # 16-case rate of 2026-12-24)
    rm -f /tmp/ens.h5
    timeout ${T:-300} python3 -m warpdamp.cli run "$repo/examples/ensemble_28balls.toml" -o /tmp/ens.h5 --quiet \
      2>&1 | grep -v -e '^Module' -e '^Warp' -e '^{' | tail -8 | tee -a "$OUT/ensemble.txt"
    timeout 60 python3 -m warpdamp.cli frf /tmp/ens.h5 --ensemble --out "$OUT/ensemble" 2>&1 | tail -20 \
      | tee -a "$OUT/ensemble.txt" ;;
  esac
  case $what in
  seated)
    # the launch timeline of one case on a seated bed (0.1 N RMS: ~111 touching contacts in every cell, the busiest
    # 1.1x the mean, benchmarks/contact_activity.py) beside the paper's 10 N (~16 a cell, the busiest 3x): if a
    # cell's span is set by its warps' running the contact law, the seated bed's mean span comes up to the driven
    # bed's longest and the period stays (2026-12-24 evening: it did not; the timeline now also splits the critical
    # span into the slowest cell's lateness and the close its last block runs, which the phase clocks put at ~10-13
    # us an interval)
    for rms in 10 0.1; do
      T=${T1:-150} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.05 --subcycle-steps 10 --phase-clocks \
        --drive-rms $rms --variants 8:float64:1:owner
    done ;;
  esac
  case $what in
  cudaquick)
    # the CUDA tests of the close (the interval's close of cases, the riding sample, the phase clocks' ring) alone,
    # for a lease with little time left (~80 s)
    cudaclose ${T1:-90} " or phase_clocks" ;;
  esac
  case $what in
  reduce|columns)
    # the close's one-barrier reduction (2a2b69b, reduce) or the cells' integrals stored column by column (columns)
    # against .device/base, ~6 min: the CUDA tests of the close first, the timeline with the sums' parts, one case
    # alternating with the baselines, 16 cases against them
    cudaclose 150 "$CLOSE_TERMS"
    timeline 100 0.04
    alternate 100 0.04
    cases16
    basebatch ;;
  esac
  case $what in
  hybridmin)
    # the CUDA tests of the close and the batches (the 1-lane build), then 16 cases against .device/base (~3 min)
    cudaclose 120 " or cases or warp_that_holds"
    cases16
    basebatch ;;
  esac
  case $what in
  branches)
    # this commit's CUDA tests of the close, then one case alternating with the trees of .device/base and 16 cases
    # against them (columns without the timeline, ~5 min)
    cudaclose 150 "$CLOSE_TERMS"
    alternate 100 0.04
    cases16
    basebatch ;;
  esac
  case $what in
  handovermin)
    # the handover's CUDA tests first (the close, the riding sample, the batches' close, the ring), then its timeline
    # with the sums' parts and one case of each baseline of .device/base (~4 min)
    cudaclose 150 " or phase_clocks or cases or close_sums or converges"
    timeline 100 0.04
    baselines 0.04 ;;
  esac
  case $what in
  handover)
    # the close's handover and stamped sums (this commit) against .device/base (8a1c6d6: atomics; f1d9466: L2
    # loads), ~6 min: the timeline with the sums' parts, one case against both, 16 cases against 8a1c6d6's, then the
    # CUDA tests of the close, the ring, the mixed cells and the batches' close
    timeline 150 0.05
    T=120 bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.05 --subcycle-steps 10 --variants 8:float64:1
    baselines 0.05
    cases16
    basebatch
    cudaclose 240 " or phase_clocks or mixed_particles or converges or recorder or cases" ;;
  esac
  case $what in
  l2close)
    # the close's and the sample's reads from L2 (f1d9466) against the generic float64 atomics of .device/base
    # (8a1c6d6), ~6 min: the timeline with the close's parts, one case alternating, 16 cases at one lane (float64,
    # float32 law) and the baselines' 16 cases, then the CUDA tests of the close, the ring and the mixed cells
    timeline 150 0.05
    alternate 120 0.05
    cases16 1:float64:16:owner:10,1:float32:16:owner:10
    basebatch
    cudaclose 240 " or phase_clocks or mixed_particles or converges or recorder" ;;
  esac
  case $what in
  nextlease)
    # the lease after 2026-12-24 evening, in one call (~5 min): the close's parts on the launch timeline (its
    # one-wave reads, the load's barrier check), this commit against the baselines of .device/base (e9a1d08: the
    # close in three waves), one case, alternating, then the CUDA tests of the close, the phase clocks' ring and the
    # mixed cells
    timeline 150 0.05
    alternate 120 0.05
    cudaclose 240 " or phase_clocks or mixed_particles or converges or recorder" ;;
  esac
  case $what in
  batch1)
    # 16 cases at one lane a particle (a warp a cell: 1280 blocks of 32 threads, one wave at 10 blocks per SM, 168
    # registers and ~77 spill loads and stores) against 2 lanes at 5 blocks per SM (two waves), alternating (the
    # 8-block build, 216 registers and no spills, did not get to run inside T's 120 s on 2026-12-24)
    batch16 2:float64:16:owner:5,1:float64:16:owner:10 ;;
  esac
  case $what in
  batchbounds)
    # 16 cases at one lane: the launch bound of 10 blocks per SM (168 registers, 79 spill loads and stores, 1320
    # slots for 1296 blocks: one wave) against 8 (224 registers, 5; 9 blocks fit by registers, 1188 slots: a second
    # wave of 108 blocks), alternating (static SASS of 2026-12-25; the 8-block build never ran inside a timeout);
    # first this commit's CUDA tests of the close and the batches (543c76a's file has not run on CUDA; ~5 min in all)
    cudaclose 150 "$CLOSE_TERMS"
    T=150 batch16 1:float64:16:owner:10,1:float64:16:owner:8 ;;
  esac
  case $what in
  batchsizes)
    # one lane against two by batch size: one case (the 8-lane default), 16 cases at one lane (10 blocks per SM)
    # in float64 and with the float32 law, then 4, 8 and 32 cases at two lanes (5 blocks per SM) and one (10), one
    # process (~4 builds)
    T=${T1:-240} bench --balls 28 --settle 0.01 --pre-drive 0.005 --sim-time 0.01 --subcycle-steps 10 \
      --variants 8:float64:1:owner,1:float64:16:owner:10,1:float32:16:owner:10,2:float64:4:owner:5,1:float64:4:owner:10,2:float64:8:owner:5,1:float64:8:owner:10,2:float64:32:owner:5,1:float64:32:owner:10 ;;
  esac
  case $what in
  boundary)
    # what a launch costs beyond its steps: 2000 launches of the particle kernel with no steps (start, load,
    # write-back), then of a kernel that does nothing over the same blocks, each one CUDA graph, after the usual
    # one-case timing (2026-12-24: 9.18 us an empty launch, 1.11 a do-nothing one; the launch timeline puts the
    # boundary between two intervals at ~3.3 us)
    onecase 8:float64:1:owner --boundary 2000 ;;
  esac
  case $what in
  batchblocks)
    # 16 cases at 2 lanes with 5 (the default), 4 and 3 blocks per SM, alternating: the launch bound's register cap
    # (168 registers a thread at 5, with ~130 spill loads and stores; 222 and no spills at 4 and 3) against the blocks
    # resident (660, 528, 396 block slots on 132 SMs for 1280 blocks)
    batch16 2:float64:16:owner:5,2:float64:16:owner:4,2:float64:16:owner:3 ;;
  esac
  case $what in
  clockstest)
    # the CUDA branch of the phase clocks' test (the start and the gap columns read on a card)
    timeout 120 python3 -m pytest -q -p no:cacheprovider --rootdir "$repo" -c "$repo/pyproject.toml" --device cuda:0 \
      "$repo/tests/test_subcycle.py" -k phase_clocks 2>&1 | tail -6 | tee "$OUT/pytest_cuda_clocks.txt" ;;
  esac
  case $what in
  clocks)
    # the phase clocks of the particle kernel on the driven bed of a record (one case and a 16-case batch)
    T=${T1:-200} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.05 --subcycle-steps 10 --phase-clocks \
      --variants 8:float64:1:items,8:float64:1:owner,4:float64:16:items,4:float64:16:owner ;;
  esac
  case $what in
  ab)
    # this commit against the baselines of .device/base, alternating, on the driven bed of a record
    alternate 120 0.05 ;;
  esac
  case $what in
  mini)
    # the least that answers the two open questions in one process (~3 min): owner against items for one case,
    # then the one-wave one-lane batch against the item layout's batch
    # (then the interval's close on CUDA against its references, and the baselines of .device/base, one case each)
    T=${T1:-170} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.02 --subcycle-steps 10 \
      --variants 8:float64:1:owner,8:float64:1:items,1:float64:16:owner:10,4:float64:16:items
    timeout 150 python3 -m pytest -q -p no:cacheprovider --rootdir "$repo" -c "$repo/pyproject.toml" --device cuda:0 \
      "$repo/tests/test_subcycle.py" -k "close_of_cases or converges or recorder" 2>&1 | tail -6 | tee "$OUT/pytest_cuda_close.txt"
    baselines 0.02 ;;
  esac
  case $what in
  tiny)
    # mini for a short lease (~2.5 min): this commit's two layouts for one case, the interval's close on CUDA,
    # then the ad73888 baseline (before the one-launch interval and sample) alone
    T=${T1:-120} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.02 --subcycle-steps 10 \
      --variants 8:float64:1:owner,8:float64:1:items
    cudaclose 90
    base_ad73888 ;;
  esac
  case $what in
  micro)
    # the least for a lease of ~2 min: the interval's close and the riding sample on CUDA, then this commit's two
    # layouts for one case (a shorter settle and drive than the other targets: compare within the call only)
    cudaclose 70
    T=${T1:-80} onecase 8:float64:1:items,8:float64:1:owner ;;
  esac
  case $what in
  recheck)
    # after the ledger's sign fix (e9d508f) and the two-buffer record loop: a 1 s record of the paper's case
    # through warpdamp.run in both layouts (its closure, its wall against the bench's), the CUDA tests of the
    # ledger and of a run's block checks, then one case in both layouts and 16 cases with the defaults
    timeout 100 python3 -c "
import warpdamp
for layout in ('owner', 'items'):
    r = warpdamp.run({'particles': {'per_cell': 28}, 'run': {'device': 'cuda:0', 'duration': 1.0, 'coupling': 'subcycle',
                      'contact_layout': layout}}, '/tmp/recheck.h5', progress=False, overwrite=True)
    s = r.summary
    print('run 1 s', s['coupling'], 'closure', s['energy_closure'], 'record wall', round(s['record_wall_s'], 2),
          's, wall s per simulated s', round(s['wall_s_per_simulated_s'], 2), 'settle wall', round(s['settle_wall_s'], 2))
" 2>&1 | grep -v -e '^Module' -e '^Warp' -e '^ ' | tee -a "$OUT/bench.txt"
    timeout 100 python3 -m pytest -q -p no:cacheprovider --rootdir "$repo" -c "$repo/pyproject.toml" --device cuda:0 \
      "$repo/tests/test_ledger.py" "$repo/tests/test_config_run.py" -k "ledger or contact_list_failure or snapshot" 2>&1 \
      | tail -6 | tee "$OUT/pytest_cuda_recheck.txt"
    T=${T1:-60} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.02 --subcycle-steps 10 \
      --variants 8:float64:1:owner,8:float64:1:items
    T=${T1:-60} bench --balls 28 --cases 16 --coupling subcycle --settle 0.05 --pre-drive 0.02 --sim-time 0.005
    # one wave for 16 cases (1280 blocks of 64 threads in 132 SMs x 10), not yet measured; and 4 blocks per SM, whose
    # 8 warps leave 2 per scheduler's register file: 220 registers and no spills, against 168 and a 136 B frame at 5
    # (static, f35808f)
    T=${T1:-60} bench --balls 28 --settle 0.05 --pre-drive 0.02 --sim-time 0.005 --subcycle-steps 10 \
      --variants 2:float64:16:owner:10,2:float64:16:owner:4 ;;
  esac
  case $what in
  nano)
    # micro with the timing first, for a lease of ~2.5 min: both layouts for one case (each line with its
    # ledger closure), then the interval's close and the riding sample on CUDA
    T=${T1:-60} onecase 8:float64:1:owner,8:float64:1:items
    cudaclose 60 ;;
  esac
  case $what in
  first)
    # the first call after the untimed kernel changes (~4.5 min): the layouts and lane counts for one case in one
    # process, three 16-case packings, the interval's close and the riding sample on CUDA, the ad73888 baseline
    T=${T1:-200} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.02 --subcycle-steps 10 \
      --variants 8:float64:1:owner,8:float64:1:items,4:float64:1:items,4:float64:1:owner,16:float64:1:items
    cudaclose 150 " or ledger_closes" "$repo/tests/test_ledger.py"
    T=${T1:-150} bench --balls 28 --settle 0.05 --pre-drive 0.02 --sim-time 0.005 --subcycle-steps 10 \
      --variants 1:float64:16:owner:10,4:float64:16:items,2:float64:16:owner:5
    base_ad73888 ;;
  esac
  case $what in
  lean)
    # the least that compares the layouts: this tree's two layouts (one case, then a 16-case batch) in one process,
    # then each baseline of .device/base once, on the driven bed of a record
    T=${T1:-150} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.03 --subcycle-steps 10 \
      --variants 8:float64:1:owner,8:float64:1:items,8:float32:1:owner,4:float64:1:owner
    baselines 0.03
    T=${T1:-150} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.01 --subcycle-steps 10 \
      --variants 4:float64:16:owner,4:float64:16:items ;;
  esac
  case $what in
  batches)
    # 16-case batches of the owner layout packed by lanes and resident blocks (one lane and 10 blocks per SM: all
    # 1280 cells in one wave), then the one-lane kernel for one case
    T=${T1:-200} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.01 --subcycle-steps 10 \
      --variants 1:float64:16:owner:10,2:float64:16:owner:5,1:float64:16:owner:8,1:float32:16:owner:10
    T=${T1:-120} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.02 --subcycle-steps 10 \
      --variants 1:float64:1:owner:1,2:float64:1:owner:1 ;;
  esac
  case $what in
  cudatests)
    # the CUDA checks of the new law and the owner layout (subset of test_subcycle.py)
    timeout 240 python3 -m pytest -q -p no:cacheprovider --rootdir "$repo" -c "$repo/pyproject.toml" --device cuda:0 \
      "$repo/tests/test_subcycle.py" -k "owner_layout or miss_no_contact or converges or tilt or close_of_cases" 2>&1 | tail -15 \
      | tee "$OUT/pytest_cuda.txt" ;;
  esac
  case $what in
  trace)
    # the device time of every kernel of a record's timed part (PyTorch's CUPTI profiler), one case
    T=${T1:-200} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.02 --subcycle-steps 10 --variants 8:float64:1 \
      --trace "$OUT/trace.json"
    T=${T1:-200} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.02 --subcycle-steps 10 --variants 8:float64:1 \
      --record-rate 5000 --block-rows 100 --trace "$OUT/trace_5khz.json"
    T=${T1:-200} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.01 --subcycle-steps 10 --variants 4:float64:16 \
      --trace "$OUT/trace_16.json" ;;
  esac
  case $what in
  ownertrace)
    # the device time of every kernel of a record's timed part in the owner layout: one case, a one-lane 16-case batch
    T=${T1:-200} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.02 --subcycle-steps 10 \
      --variants 8:float64:1:owner --trace "$OUT/trace_owner.json"
    T=${T1:-200} bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time 0.01 --subcycle-steps 10 \
      --variants 1:float64:16:owner:10 --trace "$OUT/trace_owner_16.json" ;;
  esac
  case $what in
  clockcheck)
    # one case timed over 1 and 2 record blocks, without and with the kernel trace, the SM clock logged meanwhile
    nvidia-smi --query-gpu=timestamp,clocks.sm,power.draw,utilization.gpu,clocks_event_reasons.active --format=csv \
      -lms 100 > "$OUT/smi.csv" &
    smi=$!
    for run in "0.04 untraced" "0.02 untraced" "0.04 traced"; do
      read -r sim mode <<< "$run"
      echo "$mode, $sim s:" | tee -a "$OUT/bench.txt"
      extra=""; [ "$mode" = traced ] && extra="--trace $OUT/trace_$sim.json"
      T=60 bench --balls 28 --settle 0.05 --pre-drive 0.05 --sim-time $sim --subcycle-steps 10 --variants 8:float64:1 $extra
    done
    kill $smi
    awk -F, 'NR > 1 {print $2}' "$OUT/smi.csv" | sort | uniq -c | sort -rn | head -8 ;;
  esac
  case $what in
  main)
    # one call's worth, most valuable first; each item appends its results under $OUT as it ends
    T=${T1:-200} bench --balls 28 --sim-time 0.03 --subcycle-steps 10 --variants 8:float64:1,4:float64:16,8:float32:1,4:float32:16,16:float64:1,2:float64:16
    T=60 bench --balls 28 --sim-time 0.002
    timeout 150 python3 -m pytest -q -p no:cacheprovider --rootdir "$repo" -c "$repo/pyproject.toml" --device cuda:0 \
      "$repo/tests/test_subcycle.py" 2>&1 | tail -15 | tee "$OUT/pytest_cuda.txt"
    timeout 240 python3 "$repo/benchmarks/convergence.py" --device cuda:0 --duration ${CONV_S:-0.5} --block 0.25 \
      --steps 10 --seeds 8 --drop-h5 --out "$OUT/convergence" 2>&1 | grep -v -e '^Module' -e 'warning' | tail -12 | tee "$OUT/convergence.txt" ;;
  esac
  case $what in
  bench|all)
    for lanes in 8 16 4; do bench --balls 28 --sim-time 0.04 --coupling subcycle --subcycle-steps 10 --lanes $lanes; done
    bench --balls 28 --sim-time 0.04 --coupling subcycle --subcycle-steps 10 --lanes 8 --contact-precision float32 ;;
  esac
  case $what in
  batch|all)
    bench --balls 28 --cases 16 --sim-time 0.02 --coupling subcycle --subcycle-steps 10 --lanes 4
    bench --balls 28 --cases 16 --sim-time 0.02 --coupling subcycle --subcycle-steps 10 --lanes 8
    bench --balls 28 --cases 16 --sim-time 0.02 --coupling subcycle --subcycle-steps 10 --lanes 4 --contact-precision float32 ;;
  esac
  case $what in
  stage|all)
    bench --balls 28 --sim-time 0.002 ;;
  esac
  case $what in
  check|all)
    timeout 300 python3 "$repo/benchmarks/check_devices.py" --json "$OUT/check_devices.json" 2>&1 | grep -v '^Module' | tail -8 | tee "$OUT/check_devices.txt" ;;
  esac
  case $what in
  tests|all)
    timeout 400 python3 -m pytest -q -p no:cacheprovider --rootdir "$repo" -c "$repo/pyproject.toml" --device cuda:0 \
      "$repo/tests/test_subcycle.py" "$repo/tests/test_beam_solver.py" "$repo/tests/test_ledger.py" "$repo"/tests/test_contact*.py \
      "$repo/tests/test_kernels_bruteforce.py" 2>&1 | tail -15 | tee "$OUT/pytest_cuda.txt" ;;
  esac
  case $what in
  profile)
    # where the subcycled kernel's time goes (benchmarks/profile_subcycle.py), on a deposited and a stirred bed
    timeout ${T:-300} python3 "$repo/benchmarks/profile_subcycle.py" --device cuda:0 --balls 28 --json "$OUT/profile.jsonl" \
      2>&1 | grep -v -e '^Module' -e 'warning' | tee "$OUT/profile.txt" ;;
  esac
  case $what in
  quicktests)
    timeout 200 python3 -m pytest -q -p no:cacheprovider --rootdir "$repo" -c "$repo/pyproject.toml" --device cuda:0 \
      "$repo/tests/test_subcycle.py" 2>&1 | tail -15 | tee "$OUT/pytest_cuda.txt" ;;
  esac
  case $what in
  nsub)
    # the coupling interval's fixed cost: one case at 10, 20 and 40 particle steps per beam update
    # (40 steps with samples at 25 kHz: a sample's steps are a whole number of intervals; ~1.5 min)
    for n in 10 20 40; do
      rate=50000; [ $n -gt 20 ] && rate=25000
      T=60 bench --balls 28 --settle 0.05 --pre-drive 0.02 --sim-time 0.02 --subcycle-steps $n --record-rate $rate \
        --variants 8:float64:1:owner
    done ;;
  esac
  case $what in
  ncu|ncu2)
    # Nsight Compute on one particle-kernel launch of a driven bed in each layout (where installed): issue
    # slots, warp stalls, instruction mix (ncu2: this, smaller, after tiny, ~2 min)
    NCU=$(command -v ncu || ls /usr/local/cuda*/bin/ncu /opt/nvidia/nsight-compute/*/ncu 2>/dev/null | head -1)
    if [ "$what" = ncu2 ] && [ -n "$NCU" ]; then
      for lay in items owner; do
        timeout 110 "$NCU" --kernel-name regex:subcycle_particles --launch-skip 5600 --launch-count 1 \
          --section SpeedOfLight --section SchedulerStats --section WarpStateStats --section InstructionStats \
          --section LaunchStats --section Occupancy --section ComputeWorkloadAnalysis --section MemoryWorkloadAnalysis \
          -f -o "$OUT/ncu_$lay" python3 "$B" --device cuda:0 --balls 28 --settle 0.05 --pre-drive 0.01 \
          --sim-time 0.002 --subcycle-steps 10 --variants 8:float64:1:$lay > "$OUT/ncu_run_$lay.txt" 2>&1
        "$NCU" --import "$OUT/ncu_$lay.ncu-rep" --page details > "$OUT/ncu_details_$lay.txt" 2>&1
        grep -i -e "issue\|stall\|warp cycles\|eligible\|executed ipc\|duration\|registers\|achieved\|instructions" \
          "$OUT/ncu_details_$lay.txt" | head -40
      done
    elif [ "$what" = ncu2 ]; then
      echo "no ncu here"
    fi
  esac
  case $what in
  laws)
    # for a lease of ~3 min: the two contact laws of the owner layout, one case (8 lanes) and 16 cases (the batch
    # defaults: 2 lanes, 5 blocks per SM), one process each, on the bed of a record; then the float32 law's CUDA test
    T=${T1:-90} onecase 8:float64:1:owner,8:float32:1:owner
    T=${T1:-90} bench --balls 28 --settle 0.05 --pre-drive 0.02 --sim-time 0.005 --subcycle-steps 10 \
      --variants 2:float64:16:owner:5,2:float32:16:owner:5
    timeout 60 python3 -m pytest -q -p no:cacheprovider --rootdir "$repo" -c "$repo/pyproject.toml" --device cuda:0 \
      "$repo/tests/test_subcycle.py" -k float32_contact_law 2>&1 | tail -4 | tee "$OUT/pytest_cuda_f32.txt" ;;
  esac
  case $what in
  short)
    # for a lease of ~4 min: one case in the owner layout by this commit and by the staged b_22bd882 (before the
    # stage trims: the kinematics function, the predictor's zeros, the lanes' advance, _add_contact), each line with
    # its ledger closure (the fixed sign), then a 0.5 s warpdamp.run record
    # (the two-buffer loop on CUDA: its closure and wall), then the CUDA ledger tests
    T=${T1:-75} onecase 8:float64:1:owner,8:float32:1:owner
    if [ -d /tmp/wdb_b_22bd882 ]; then
      echo "baseline b_22bd882:" | tee -a "$OUT/bench.txt"
      PYTHONPATH=/tmp/w:/tmp/wdb_b_22bd882 T=60 onecase 8:float64:1:owner
    fi
    timeout 70 python3 -c "
import warpdamp
r = warpdamp.run({'particles': {'per_cell': 28}, 'run': {'device': 'cuda:0', 'duration': 0.5, 'settle_time': 0.05,
                  'coupling': 'subcycle'}}, '/tmp/short.h5', progress=False, overwrite=True)
s = r.summary
print('run 0.5 s', s['coupling'], 'closure', s['energy_closure'], 'record wall', round(s['record_wall_s'], 2),
      's, wall s per simulated s', round(s['wall_s_per_simulated_s'], 2))
" 2>&1 | grep -v -e '^Module' -e '^Warp' -e '^ ' | tee -a "$OUT/bench.txt"
    timeout 60 python3 -m pytest -q -p no:cacheprovider --rootdir "$repo" -c "$repo/pyproject.toml" --device cuda:0 \
      "$repo/tests/test_ledger.py" 2>&1 | tail -4 | tee "$OUT/pytest_cuda_ledger.txt"
    timeout 60 python3 -m pytest -q -p no:cacheprovider --rootdir "$repo" -c "$repo/pyproject.toml" --device cuda:0 \
      "$repo/tests/test_subcycle.py" -k float32_contact_law 2>&1 | tail -4 | tee "$OUT/pytest_cuda_f32.txt"
    # the float32 law on the card (approximate roots) against float64 and the round-off floor, subcycled
    timeout 90 python3 "$repo/benchmarks/precision.py" --device cuda:0 --coupling subcycle --per-cell 28 \
      --variants f64_perturbed f32_contact --json "$OUT/precision_cuda.json" 2>&1 | grep -v -e '^Module' -e '^Warp' \
      -e '^ ' | tee "$OUT/precision_cuda.txt" ;;
  esac
  case $what in
  batchpair)
    # for ~2 min after short: 16 cases by the defaults (2 lanes, 5 blocks per SM: 168 registers, a 136 B frame) and
    # with the float32 law, then 4 blocks per SM (220 registers, no spills; both laws) beside 10 (one wave)
    T=${T1:-60} bench --balls 28 --cases 16 --coupling subcycle --settle 0.05 --pre-drive 0.02 --sim-time 0.005
    T=${T1:-90} bench --balls 28 --settle 0.05 --pre-drive 0.02 --sim-time 0.005 --subcycle-steps 10 \
      --variants 2:float32:16:owner:5,2:float64:16:owner:4,2:float32:16:owner:4,2:float64:16:owner:10 ;;
  esac
  case $what in
  prof)
    # Nsight Compute on one particle launch of the timed part of a driven record (the bench's cuProfilerStart
    # window), owner layout: issue slots, warp stalls, and the stall samples per SASS line (~2 min)
    NCU=$(command -v ncu || ls /usr/local/cuda*/bin/ncu /opt/nvidia/nsight-compute/*/ncu 2>/dev/null | head -1)
    if [ -n "$NCU" ]; then
      timeout 200 "$NCU" --profile-from-start off --kernel-name regex:subcycle_particles --launch-skip 30 \
        --launch-count 1 --section SpeedOfLight --section SchedulerStats --section WarpStateStats \
        --section InstructionStats --section LaunchStats --section Occupancy --section ComputeWorkloadAnalysis \
        --section SourceCounters --import-source yes -f -o "$OUT/ncu_owner" python3 "$B" --device cuda:0 \
        --balls 28 --settle 0.05 --pre-drive 0.01 --sim-time 0.004 --subcycle-steps 10 \
        --variants 8:float64:1:owner --profiler-window > "$OUT/ncu_run_owner.txt" 2>&1
      "$NCU" --import "$OUT/ncu_owner.ncu-rep" --page details > "$OUT/ncu_details_owner.txt" 2>&1
      "$NCU" --import "$OUT/ncu_owner.ncu-rep" --page source --csv --print-source sass > "$OUT/ncu_sass_owner.csv" 2>&1
      grep -i -e "issue\|stall\|warp cycles\|eligible\|executed ipc\|duration\|registers\|achieved\|instructions" \
        "$OUT/ncu_details_owner.txt" | head -50
      tail -3 "$OUT/ncu_run_owner.txt"
    else
      echo "no ncu here"
    fi ;;
  esac
  case $what in
  ncu)
    # Nsight Compute on one particle-kernel launch of a driven bed (where installed): stall reasons and the
    # executed instructions per SASS line
    NCU=$(command -v ncu || ls /usr/local/cuda*/bin/ncu /opt/nvidia/nsight-compute/*/ncu 2>/dev/null | head -1)
    if [ -n "$NCU" ]; then
      timeout 300 "$NCU" --kernel-name regex:subcycle_particles --launch-skip 5600 --launch-count 1 --set full \
        --import-source yes -f -o "$OUT/ncu" python3 "$B" --device cuda:0 --balls 28 --settle 0.05 --pre-drive 0.01 \
        --sim-time 0.004 --subcycle-steps 10 --variants 8:float64:1 > "$OUT/ncu_run.txt" 2>&1
      "$NCU" --import "$OUT/ncu.ncu-rep" --page details > "$OUT/ncu_details.txt" 2>&1
      "$NCU" --import "$OUT/ncu.ncu-rep" --page source --csv --print-source sass > "$OUT/ncu_sass.csv" 2>&1
      head -c 20000 "$OUT/ncu_details.txt"
    else
      echo "no ncu here"
    fi ;;
  esac
  case $what in
  cputhreads)
    # the machine's CPU cores for one case of the subcycled coupling on CPU threads (run.cpu_threads), 28 balls
    # (the thread copies of the kernel compile once, serially: ~4 s each on the 2-core CPU)
    for t in 1 2 4 8 16; do
      T=150 bench --device cpu --balls 28 --settle 0.002 --pre-drive 0.002 --sim-time 0.002 --coupling subcycle \
        --subcycle-steps 10 --threads $t
    done ;;
  esac
  case $what in
  resume)
    # warpdamp resume on the card: its tests (a stopped run resumed, against the whole run's file; -s prints how far
    # the CUDA files are from bitwise), then the CPU/CUDA agreement of short records (~2 min)
    timeout 200 python3 -m pytest -q -s -p no:cacheprovider --rootdir "$repo" -c "$repo/pyproject.toml" \
      --device cuda:0 "$repo/tests/test_resume.py" 2>&1 | grep -v -e '^Module' -e '^Warp' | tail -12 \
      | tee "$OUT/pytest_cuda_resume.txt"
    timeout 150 python3 "$repo/benchmarks/check_devices.py" --json "$OUT/check_devices.json" 2>&1 \
      | grep -v -e '^Module' -e 'warning' | tail -6 | tee "$OUT/check_devices.txt" ;;
  esac
  case $what in
  f32sub)
    # the float32 law with 20 and 40 steps per beam update (one case and 16), and 16 cases at 4 and 8 lanes (~2 min)
    for n in 20 40; do
      rate=50000; [ $n -gt 20 ] && rate=25000
      T=90 bench --balls 28 --settle 0.05 --pre-drive 0.02 --sim-time 0.02 --subcycle-steps $n --record-rate $rate \
        --variants 8:float32:1:owner,2:float32:16:owner:5
    done
    T=90 bench --balls 28 --settle 0.05 --pre-drive 0.02 --sim-time 0.005 --subcycle-steps 10 \
      --variants 4:float64:16:owner:2,8:float64:16:owner:1 ;;
  esac
  case $what in
  gl)
    # the close's Gauss-Legendre ledger (b94cc75) on the card: the CUDA tests of the ledger, the interval's close and
    # the riding sample; then one case at 10, 20 and 40 particle steps per beam update and 16 cases at 10 (~2.5 min)
    timeout 150 python3 -m pytest -q -p no:cacheprovider --rootdir "$repo" -c "$repo/pyproject.toml" --device cuda:0 \
      "$repo/tests/test_ledger.py" "$repo/tests/test_subcycle.py" -k "ledger or close_of_cases or riding" 2>&1 \
      | tail -6 | tee "$OUT/pytest_cuda_gl.txt"
    for n in 10 20 40; do
      rate=50000; [ $n -gt 20 ] && rate=25000
      T=60 bench --balls 28 --settle 0.05 --pre-drive 0.02 --sim-time 0.02 --subcycle-steps $n --record-rate $rate \
        --variants 8:float64:1:owner
    done
    T=60 bench --balls 28 --settle 0.05 --pre-drive 0.02 --sim-time 0.005 --subcycle-steps 10 \
      --variants 2:float64:16:owner:5
    # this commit against the staged baselines of .device/base (if carried), one case, alternating
    if ls "$repo"/.device/base/*.tar >/dev/null 2>&1; then
      alternate 60 0.02
    fi ;;
  esac
  case $what in
  paper40)
    # the paper's test on the card: a 40 s random-vibration record of the 93 % case as examples/results/README.md
    # compares it with Table 4 (examples/results/cpu_28balls.toml: the beam updated to the bare-beam test, 28 balls
    # in each of 80 cells, 10 N RMS; DUR s of record after its DISCARD s (1 s), STEPS steps per beam update), then its
    # H1 FRFs (4 s Hann blocks, 50 % overlap) and mode table; the result file stays on the card, its acquisition,
    # FRF file, table and plot come back (~8 min)
    rm -f /tmp/paper40.h5
    timeout ${T:-560} python3 -c "
import warpdamp
over = {'run': {'device': '${DEV:-cuda:0}', 'duration': ${DISCARD:-1.0} + ${DUR:-40.0}, 'subcycle_steps': ${STEPS:-10}},
        'output': {'discard_time': ${DISCARD:-1.0}, 'snapshots': []}}
if '${SETTLE:-}':
    over['run']['settle_time'] = float('${SETTLE:-0}')
cfg = warpdamp.load_config('$repo/examples/results/cpu_28balls.toml', over)
r = warpdamp.run(cfg, '/tmp/paper40.h5', progress=False, overwrite=True)
s = r.summary
print('paper40', s['coupling'], 'closure', s['energy_closure'], 'record wall', round(s['record_wall_s'], 1),
      's, wall s per simulated s', round(s['wall_s_per_simulated_s'], 3), 'settle wall', round(s['settle_wall_s'], 1))
" 2>&1 | grep -v -e '^Module' -e '^Warp' -e '^ ' | tee -a "$OUT/paper40.txt"
    timeout 60 python3 -m warpdamp.cli frf /tmp/paper40.h5 --block 4 --out "$OUT/paper40_frf" 2>&1 | tail -30 \
      | tee -a "$OUT/paper40.txt"
    timeout 60 python3 "$repo/examples/paper_table4.py" /tmp/paper40.h5 --out "$OUT/paper40_table4" 2>&1 | tail -12 \
      | tee -a "$OUT/paper40.txt"
    timeout 30 python3 -c "
import h5py
with h5py.File('/tmp/paper40.h5') as f, h5py.File('$OUT/paper40_acq.h5', 'w') as g:
    f.copy('acquisition', g)
    for k, v in f.attrs.items():
        g.attrs[k] = v
" 2>&1 | tail -3 ;;
  esac
  case $what in
  converge)
    # the study of long records against the 1-step subcycled coupling (the per-stage reference batch takes ~380 s
    # per simulated second on an H100; REF=stage for it): SEEDS seeds from SEED0 at STEPS steps per beam update, all
    # recorded at 25 kHz (a whole number of 40-step intervals) and read in fixed bands, so that the JSON files of
    # several calls pool with convergence.py --combine
    timeout ${T:-580} python3 "$repo/benchmarks/convergence.py" --device cuda:0 --duration ${CONV_S:-3} --block 1 \
      --steps ${STEPS:-10} --seeds ${SEEDS:-8} --seed-start ${SEED0:-1} --reference ${REF:-subcycle1} --drop-h5 \
      --bands ${BANDS:-20:120,150:420,450:800} --record-rate ${RATE:-25000} --out "$OUT/convergence" 2>&1 \
      | grep -v -e '^Module' -e 'warning' | tail -30 | tee "$OUT/convergence.txt" ;;
  esac
done
