"""Static SASS of the subcycled kernel's owner stage, without a GPU: builds the kernel for sm_90 with NVRTC
(``wp.compile_aot_module``), disassembles it with ``cuobjdump``, and prints the instructions between the two block
barriers around the stage's group sum (the ``SHFL.BFLY`` butterfly), by opcode, with the build's registers, stack
frame and local loads/stores.

    python benchmarks/sass_stage.py [--threads 224] [--min-blocks 1] [--lanes 8] [--precision float64]
        [--out DIR] [--cuobjdump PATH]

``cuobjdump`` is looked up on PATH, then in the ``nvidia-cuda-cuobjdump`` wheel (``pip install
nvidia-cuda-cuobjdump nvidia-cuda-nvdisasm``). A static count is not a timing: it says how many instructions a
stage issues per warp (less the branches not taken), which RESULTS.md reads against the measured stage.
"""

from __future__ import annotations

import argparse
import collections
import glob
import os
import re
import shutil
import subprocess
import sys
import tempfile

_LINE = re.compile(r"\s*/\*([0-9a-f]{4,})\*/\s+(.*?)\s*;")


def find_cuobjdump(explicit: str | None = None) -> str:
    """The cuobjdump executable: ``explicit``, else on PATH, else in the nvidia-cuda-cuobjdump wheel."""
    if explicit:
        if not os.access(explicit, os.X_OK):
            raise SystemExit(f"error: {explicit} is not an executable cuobjdump")
        return explicit
    found = shutil.which("cuobjdump")
    if found:
        return found
    try:
        import nvidia
    except ImportError:
        nvidia = None
    for root in getattr(nvidia, "__path__", []):
        for cand in sorted(glob.glob(os.path.join(root, "*", "bin", "cuobjdump"))):
            if os.access(cand, os.X_OK):
                return cand
    raise SystemExit("error: cuobjdump not found: put it on PATH, pass --cuobjdump, or "
                     "pip install nvidia-cuda-cuobjdump nvidia-cuda-nvdisasm")


def stage_instructions(sass: str) -> list[str]:
    """The instructions (predicates kept) strictly between the block barriers around the first ``SHFL.BFLY``."""
    ins = [m.group(2) for m in map(_LINE.match, sass.splitlines()) if m]
    try:
        first = next(i for i, t in enumerate(ins) if "SHFL.BFLY" in t)
    except StopIteration:
        raise SystemExit("error: no SHFL.BFLY in the SASS: is this a build with more than one lane?") from None
    bars = [i for i, t in enumerate(ins) if "BAR.SYNC" in t]
    before = [b for b in bars if b < first]
    after = [b for b in bars if b > first]
    if not before or not after:
        raise SystemExit("error: the group sum is not between two block barriers")
    return ins[max(before) + 1:min(after)]


def opcode_counts(instructions: list[str]) -> collections.Counter:
    """Opcodes (without modifiers or predicate) of ``instructions``."""
    ops = collections.Counter()
    for t in instructions:
        t = re.sub(r"^@!?U?P\w+\s+", "", t)
        ops[t.split()[0].split(".")[0]] += 1
    return ops


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--threads", type=int, default=224, help="block threads (the launch bound), default 224")
    ap.add_argument("--min-blocks", type=int, default=1, help="resident blocks per SM of the launch bound")
    ap.add_argument("--lanes", type=int, default=8,
                    help="threads per particle, default 8 (1: no butterfly to find the stage by, the build's registers "
                    "only)")
    ap.add_argument("--precision", default="float64", choices=("float64", "float32"),
                    help="the contact law's precision (float32: kernels/contact_f32.py), default float64")
    ap.add_argument("--layout", default="owner", choices=("owner", "items"),
                    help="the contact layout, default owner (the stage count assumes it)")
    ap.add_argument("--out", default=None, help="folder for the build and k.sass (default: a temporary one)")
    ap.add_argument("--cuobjdump", default=None, help="path of cuobjdump")
    args = ap.parse_args(argv)
    if args.lanes < 1 or args.threads % args.lanes:
        raise SystemExit("error: --lanes must be 1 or more and divide --threads")
    tool = find_cuobjdump(args.cuobjdump)

    import warp as wp

    wp.config.quiet = True
    wp.init()
    from warpdamp.kernels import subcycle

    out = args.out or tempfile.mkdtemp(prefix="sass_stage_")
    shutil.rmtree(out, ignore_errors=True)
    kernel = subcycle.subcycle_particles_kernel(args.threads, args.min_blocks, args.precision, lanes=args.lanes,
                                                layout=args.layout)
    kernel.module.options["block_dim"] = args.threads
    wp.compile_aot_module(kernel.module, arch=90, module_dir=out, use_ptx=False)
    cubin = glob.glob(os.path.join(out, "*.cubin"))[0]
    env = dict(os.environ, PATH=os.path.dirname(tool) + os.pathsep + os.environ.get("PATH", ""))
    sass = subprocess.run([tool, "-sass", cubin], capture_output=True, text=True, env=env, check=True).stdout
    res = subprocess.run([tool, "-res-usage", cubin], capture_output=True, text=True, env=env, check=True).stdout
    with open(os.path.join(out, "k.sass"), "w") as fh:
        fh.write(sass)
    usage = re.search(r"REG:(\d+) STACK:(\d+) SHARED:(\d+)", res)
    local = sum(1 for m in map(_LINE.match, sass.splitlines()) if m and re.search(r"\b(LDL|STL)\b", m.group(2)))
    print(f"{args.layout} layout, {args.lanes} lanes, launch bound ({args.threads}, {args.min_blocks}), sm_90, "
          f"{args.precision} law")
    if usage:
        print(f"registers {usage.group(1)}, stack {usage.group(2)} B, static shared {usage.group(3)} B, "
              f"LDL/STL in the kernel {local}")
    if args.lanes == 1:
        print(f"SASS: {os.path.join(out, 'k.sass')}")
        return 0
    stage = stage_instructions(sass)
    ops = opcode_counts(stage)
    print(f"stage instructions {len(stage)} (static)")
    print("  " + " ".join(f"{k}:{v}" for k, v in ops.most_common()))
    print(f"SASS: {os.path.join(out, 'k.sass')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
