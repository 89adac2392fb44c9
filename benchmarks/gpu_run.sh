#!/usr/bin/env bash
# Everything the GPU machine does, in one call (device call 2 of the staging in README "Running on the GPU"):
# unpack Warp, install warpdamp, run the test suite on cuda:0, the device agreement checks and the
# benchmarks; results under $OUT.  Usage: bash benchmarks/gpu_run.sh [quick|full]
set -u
mode=${1:-full}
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
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee "$OUT/gpu.txt"
python3 -c "import warp; print('warp', warp.__version__)" | tee -a "$OUT/gpu.txt"
cd /tmp
B="$repo/benchmarks/bench_paper.py"
python3 "$B" --device cuda:0 --balls 28 --sim-time 0.005 --json "$OUT/bench.jsonl" 2>&1 | grep -v '^Module' | tee -a "$OUT/bench.txt"
python3 "$B" --device cuda:0 --balls 28 --sim-time 0.002 --no-cuda-graph --json "$OUT/bench.jsonl" 2>&1 | grep -v '^Module' | tee -a "$OUT/bench.txt"
python3 "$B" --device cuda:0 --balls 28 --cases 16 --sim-time 0.005 --json "$OUT/bench.jsonl" 2>&1 | grep -v '^Module' | tee -a "$OUT/bench.txt"
[ "$mode" = quick ] && exit 0
python3 "$repo/benchmarks/check_devices.py" --json "$OUT/check_devices.json" 2>&1 | grep -v '^Module' | tee "$OUT/check_devices.txt"
python3 -m pytest -q -p no:cacheprovider --rootdir "$repo" -c "$repo/pyproject.toml" --device cuda:0 \
  "$repo/tests/test_beam_solver.py" "$repo/tests/test_ledger.py" $(ls "$repo"/tests/test_contact*.py "$repo"/tests/test_kernels_bruteforce.py 2>/dev/null) \
  2>&1 | tail -15 | tee "$OUT/pytest_cuda.txt"
