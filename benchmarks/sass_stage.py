"""Static SASS of the subcycled kernel's owner stage, without a GPU: builds the kernel for sm_90 with NVRTC
(``wp.compile_aot_module``), disassembles it with ``cuobjdump``, and prints the instructions between the two block
barriers around the stage's group sum (the ``SHFL.BFLY`` butterfly), by opcode, with the build's registers, stack
frame and local loads/stores.

    python benchmarks/sass_stage.py [--threads 224] [--min-blocks 1] [--lanes 8] [--precision float64]
        [--layout owner] [--latency CLASS=N ...] [--out DIR] [--cuobjdump PATH]

``cuobjdump`` is looked up on PATH, then in the ``nvidia-cuda-cuobjdump`` wheel (``pip install
nvidia-cuda-cuobjdump nvidia-cuda-nvdisasm``). A static count is not a timing: it says how many instructions a
stage issues per warp (less the branches not taken), which RESULTS.md reads against the measured stage. The two
chain estimates take the stage as one straight line (both sides of every branch, each loop body once) at assumed
latencies per class of instruction: the longest chain of dependent results (unlimited issue), and the cycles of one
warp that issues in order and waits for each instruction's sources.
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


#: assumed latencies [cycles] of a dependent result on sm_90, by class (a static estimate, not a measurement: the
#: chain it gives is read against the measured stage, and ``--latency CLASS=N`` redoes it with other figures)
LATENCY = {"fp64": 8, "mufu": 16, "lds": 30, "shfl": 30, "global": 400, "other": 5}
_NO_DEST = ("ST", "STS", "STG", "STL", "RED", "BAR", "BRA", "BRX", "BSSY", "BSYNC", "CALL", "RET", "EXIT", "NOP",
            "WARPSYNC", "YIELD", "BPT", "CCTL", "MEMBAR", "ERRBAR")
_REG = re.compile(r"\b(U?R\d+|U?P\d+)\b")


def latency_class(opcode: str) -> str:
    """The class of ``LATENCY`` an opcode (with modifiers) belongs to."""
    base = opcode.split(".")[0]
    if base in ("DFMA", "DADD", "DMUL", "DSETP", "DMNMX") or (base in ("F2F", "I2F", "F2I") and "F64" in opcode):
        return "fp64"
    if base == "MUFU":
        return "mufu"
    if base in ("LDS", "STS", "ATOMS"):
        return "lds"
    if base == "SHFL":
        return "shfl"
    if base in ("LDG", "STG", "LDL", "STL", "ATOMG", "ATOM", "RED", "LD", "ST"):
        return "global"
    return "other"


def _operands(text: str) -> tuple[str, list[str], list[str]]:
    """(opcode, destination registers, source registers) of one instruction, at 32-bit granularity: a 64-bit
    operand (a ``D`` opcode's, a ``.64`` access's, an ``F64`` conversion's side, ``.WIDE``'s result and addend)
    names its register and the next. The guard predicate is a source; ``RZ``, ``PT`` and constants name none."""
    guard = re.match(r"^@!?(U?P\d+)\s+", text)
    srcs_extra = [guard.group(1)] if guard else []
    text = re.sub(r"^@!?U?P\w+\s+", "", text)
    opcode, _, rest = text.partition(" ")
    ops = [o.strip() for o in rest.split(",")] if rest.strip() else []
    base = opcode.split(".")[0]
    wide_all = base in ("DFMA", "DADD", "DMUL", "DSETP", "DMNMX")
    wide_mem = ".64" in opcode

    def regs(operand: str, wide: bool) -> list[str]:
        out = []
        for r in _REG.findall(operand.replace(".reuse", "")):
            out.append(r)
            if wide and r[0] != "P" and not r.startswith("UP"):
                pre = "UR" if r.startswith("UR") else "R"
                out.append(f"{pre}{int(r[len(pre):]) + 1}")
        return out

    if base in _NO_DEST:
        n_dst = 0
    elif base.endswith("SETP") or base == "VOTE":
        n_dst = sum(1 for o in ops[:2] if re.fullmatch(r"U?P(\d+|T)", o))
    elif base == "SHFL" or (ops and re.fullmatch(r"U?P(\d+|T)", ops[0])):
        n_dst = 2
    else:
        n_dst = 1
        if len(ops) > 1 and re.fullmatch(r"U?P\d+", ops[1]) and base not in ("SEL", "FSEL", "PLOP3"):
            n_dst = 2  # a carry or predicate out
    dst, src = [], list(srcs_extra)
    for k, o in enumerate(ops):
        in_mem = o.startswith("[")
        if k < n_dst:
            wide = wide_all or (wide_mem and not in_mem) or ".WIDE" in opcode or (
                base in ("F2F", "I2F") and opcode.split(".")[1:2] == ["F64"])
            dst += regs(o, wide)
        else:
            last = k == len(ops) - 1
            wide = (wide_all or (wide_mem and not in_mem and base not in ("LDS", "LDG", "LDL"))
                    or (".WIDE" in opcode and last)
                    or (base in ("F2F", "F2I") and opcode.endswith("F64")))
            src += regs(o, wide)
    return opcode, dst, src


def dependency_chain(instructions: list[str], latency: dict | None = None) -> tuple[int, collections.Counter]:
    """The longest chain of dependent results through ``instructions`` taken as one straight line (both sides of
    every branch, every loop body once; memory dependencies not followed; unlimited issue): its cycles at
    ``latency`` (default ``LATENCY``) and the instructions on it by latency class. A static bound on what one warp
    of the stage waits for, to read against the measured stage."""
    lat = dict(LATENCY if latency is None else latency)
    ready: dict[str, tuple[int, int]] = {}  # register -> (cycle its value is ready, instruction that wrote it)
    done: list[tuple[int, int]] = []  # per instruction: (finish cycle, the instruction it waited on, or -1)
    classes = []
    for i, t in enumerate(instructions):
        opcode, dst, src = _operands(t)
        cls = latency_class(opcode)
        classes.append(cls)
        start, prev = 0, -1
        for r in src:
            if r in ready and ready[r][0] > start:
                start, prev = ready[r]
        base = opcode.split(".")[0]
        cost = 0 if base in _NO_DEST and cls == "other" else lat[cls]
        done.append((start + cost, prev))
        for r in dst:
            ready[r] = (start + cost, i)
    if not done:
        return 0, collections.Counter()
    end = max(range(len(done)), key=lambda k: done[k][0])
    path = collections.Counter()
    k = end
    while k >= 0:
        path[classes[k]] += 1
        k = done[k][1]
    return done[end][0], path


def in_order_cycles(instructions: list[str], latency: dict | None = None, fp64_interval: int = 2) -> int:
    """Cycles one warp alone takes through ``instructions`` as one straight line when it issues in order (one
    instruction a cycle, at most one FP64 instruction every ``fp64_interval`` cycles: 16 FP64 lanes a scheduler),
    each waiting for its sources (``latency``, default ``LATENCY``; memory dependencies not followed): the stage's
    time where a scheduler has nothing else to issue while the warp waits. The dataflow bound of
    :func:`dependency_chain` assumes every independent instruction may issue at once; this one does not."""
    lat = dict(LATENCY if latency is None else latency)
    ready: dict[str, int] = {}
    t = 0
    fp64_free = 0
    end = 0
    for text in instructions:
        opcode, dst, src = _operands(text)
        cls = latency_class(opcode)
        start = max([t] + [ready.get(r, 0) for r in src])
        if cls == "fp64":
            start = max(start, fp64_free)
            fp64_free = start + fp64_interval
        base = opcode.split(".")[0]
        cost = 0 if base in _NO_DEST and cls == "other" else lat[cls]
        for r in dst:
            ready[r] = start + cost
        end = max(end, start + cost)
        t = start + 1
    return end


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
    ap.add_argument("--latency", action="append", default=[], metavar="CLASS=N",
                    help="a latency class's cycles for the chain estimates (classes: " + ", ".join(LATENCY) + ")")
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
    lat = dict(LATENCY)
    for item in args.latency:
        name, _, value = item.partition("=")
        if name not in lat or not value.isdigit():
            raise SystemExit(f"error: --latency takes CLASS=N with CLASS one of {', '.join(lat)}, got {item!r}")
        lat[name] = int(value)
    cycles, path = dependency_chain(stage, lat)
    print(f"the stage as one straight line, at latencies {lat} (assumed, cycles): its longest dependent chain "
          f"{cycles} ({' '.join(f'{k}:{v}' for k, v in path.most_common())}); one warp issuing in order "
          f"{in_order_cycles(stage, lat)}")
    print(f"SASS: {os.path.join(out, 'k.sass')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
