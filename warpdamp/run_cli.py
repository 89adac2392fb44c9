"""``warpdamp run CONFIG.toml -o result.h5`` and ``warpdamp resume result.h5``."""

from __future__ import annotations

import contextlib
import json
import signal


def register(sub):
    p = sub.add_parser("run", help="run a simulation from a TOML config and write an HDF5 result")
    p.add_argument("config", nargs="?", help="config file (TOML, SI units); omitted: the built-in defaults")
    p.add_argument("-o", "--output", default="result.h5", help="result file (HDF5) [result.h5]")
    p.add_argument("--device", help="Warp device (cpu, cuda:0), overriding run.device")
    p.add_argument("--duration", type=float, help="record length [s], overriding run.duration")
    p.add_argument("--cases", help="run only these cases of the [sweep], e.g. '0,2' (run.cases; one CPU process "
                   "per case uses more cores, and 'warpdamp merge' joins the results)")
    p.add_argument("--workers", type=int, default=1, help="on the CPU, run the sweep's cases in this many "
                   "processes (one core each, or --threads cores) and merge their results [1]")
    p.add_argument("--threads", type=int, help="on the CPU, threads the subcycled particle kernel (the settle, "
                   "and a subcycled record) splits the cells over, overriding run.cpu_threads (the same result, "
                   "bitwise)")
    p.add_argument("--no-cuda-graph", action="store_true", help="launch kernels eagerly on CUDA (no graph capture)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output file (refused otherwise)")
    p.set_defaults(func=_run)
    r = sub.add_parser("resume", help="go on with a stopped run's record from its last checkpoint, in the same file")
    r.add_argument("result", help="the stopped run's result file (HDF5), or the output of a stopped --workers run "
                   "(its parts, kept in .OUTPUT.parts/, go on and are merged into it)")
    r.add_argument("--device", help="Warp device (cpu, cuda:0) [the device the run was made on]")
    r.add_argument("--threads", type=int, help="on the CPU, threads of the subcycled particle kernel [the run's "
                   "run.cpu_threads] (the same result, bitwise)")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=_resume)


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """SIGTERM (a batch scheduler's time limit, ``kill``) stops the run as Ctrl-C does, so that the result
    file is closed with its status and the acquisition of what was recorded, instead of left half-written."""

    from .recorder import STOP

    def stop(signum, frame):
        STOP["signal"] = "SIGTERM"  # sticky: seen at the next step launch should this exception be lost
        raise KeyboardInterrupt("SIGTERM")

    try:
        previous = signal.signal(signal.SIGTERM, stop)
    except ValueError:  # not the main thread: leave the signal alone
        yield
        return
    STOP["signal"] = None
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
        STOP["signal"] = None


def _case_list(text: str) -> list[int]:
    from .errors import ConfigError

    try:
        return [int(k) for k in text.split(",")]
    except ValueError:
        raise ConfigError("--cases", f"must be case indices separated by commas, e.g. '0,2', got {text!r}") from None


def _run(args) -> int:
    from .api import run
    from .config import load_config

    overrides = {"run": {}}
    if args.duration:
        overrides["run"]["duration"] = args.duration
    if args.cases:
        overrides["run"]["cases"] = _case_list(args.cases)
    if args.no_cuda_graph:
        overrides["run"]["cuda_graph"] = False
    if args.threads is not None:
        overrides["run"]["cpu_threads"] = args.threads
    config = load_config(args.config, overrides=overrides)
    if args.workers != 1:
        return _run_workers(args, config)
    with _sigterm_as_interrupt():
        result = run(config, args.output, progress=not args.quiet, device=args.device, overwrite=args.overwrite)
    _print_summary(result.path, result.summary, args.quiet)
    return 0


def _resume(args) -> int:
    from pathlib import Path

    from .api import resume
    from .workers import resume_parts

    out = Path(args.result)
    if not out.exists() and out.with_name(f".{out.name}.parts").is_dir():  # a stopped --workers run: its parts
        with _sigterm_as_interrupt():
            resume_parts(out, _part_args(args.device, None, args.threads), progress=not args.quiet)
        _print_file_summary(out, args.quiet)
        return 0
    with _sigterm_as_interrupt():
        result = resume(args.result, progress=not args.quiet, device=args.device, threads=args.threads)
    _print_summary(result.path, result.summary, args.quiet)
    return 0


def _run_workers(args, config) -> int:
    from .api import case_indices
    from .recorder import check_output
    from .errors import ConfigError
    from .workers import run_parts

    device = args.device or config.data["run"]["device"]
    if args.workers < 1:
        raise ConfigError("--workers", f"must be at least 1, got {args.workers}")
    if device != "cpu":
        raise ConfigError("--workers", f"is for the CPU (Warp runs a CPU launch on one core); on {device} a "
                          "sweep runs as one batch: leave --workers out")
    check_output(args.output, args.overwrite)
    with _sigterm_as_interrupt():
        r = config.data["run"]
        out, _ = run_parts(args.config, _part_args(device, args.duration, args.threads), case_indices(config),
                           args.workers, args.output, part_s=r["settle_time"] + r["duration"], progress=not args.quiet)
    _print_file_summary(out, args.quiet)
    return 0


def _part_args(device, duration, threads) -> list[str]:
    """The options a part's process of a --workers run (or of its resume) takes over from the command line."""
    return (([f"--device={device}"] if device else []) + ([f"--duration={duration}"] if duration else [])
            + ([f"--threads={threads}"] if threads is not None else []))


def _print_file_summary(path, quiet: bool):
    """:func:`_print_summary` of a result file's stored summary (a merged sweep)."""
    import h5py

    with h5py.File(path, "r") as f:
        _print_summary(path, json.loads(f.attrs["summary_json"]), quiet)


def _print_summary(path, s: dict, quiet: bool):
    print(f"wrote {path}")
    print(f"  cases {len(s['cases'])}, cells {s['n_cells']}, particles {s['n_particles']}, modes {s['n_modes']}")
    print("  fill fraction " + ", ".join(f"{f:.3f}" for f in s["fill_fraction"]))
    if "parts" in s:  # merged from parts run side by side: each part's own wall
        walls = ", ".join(f"{p.get('record_wall_s', float('nan')):.1f}" for p in s["parts"])
        print(f"  record: {s.get('steps', '?')} steps in {len(s['parts'])} parts, record walls {walls} s")
    else:
        print(f"  record: {s['steps']} steps in {s['record_wall_s']:.1f} s wall "
              f"({s['wall_s_per_simulated_s']:.3g} wall-s per simulated s)")
    closure = [c for c in s.get("energy_closure", []) if c is not None]
    if closure:
        print(f"  energy ledger closes to {max(closure):.2g} of the work put in (worst case)")
    if quiet:
        print(json.dumps(s))
