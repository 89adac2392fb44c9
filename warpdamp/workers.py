"""A sweep on a multi-core CPU: ``warpdamp run STUDY.toml --workers N``.

Warp's CPU backend runs a launch on one thread, so one batch uses one core. This runs the sweep's cases in
``N`` ``warpdamp run --cases`` processes, shows one progress line for all of them (their simulated time
together, with its ETA), and joins the parts with :func:`warpdamp.post.merge.merge_results` into the file the
batch would have written. Parts are written beside the output in ``.<output>.parts/``; they are removed once
merged, and kept (with the reason) when a part fails or the run is stopped (Ctrl-C or SIGTERM reach every part,
which then close their files with their acquisitions, as a single run does); ``warpdamp resume OUTPUT`` then goes
on with the parts that are not complete and merges them all (:func:`resume_parts`). A part that fails is reported
when it ends; the others run on to their end, so that their records are whole, and the run then exits with every
failure named.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

from .errors import WarpdampError

_PROGRESS = re.compile(r"t = ([0-9.]+)/")


class WorkersError(WarpdampError):
    """A part of a parallel sweep that failed or was stopped; its files are kept."""


def split_cases(cases: list[int], workers: int) -> list[list[int]]:
    """Cases dealt round-robin to at most ``workers`` parts (neighbouring cases, often alike in cost, apart)."""
    n = max(1, min(int(workers), len(cases)))
    return [cases[i::n] for i in range(n)]


def run_parts(config_arg: str | None, cli_args: list[str], cases: list[int], workers: int, output, part_s: float,
              progress: bool = True, stream=None) -> tuple[Path, list[Path]]:
    """Run ``cases`` in ``workers`` processes (``warpdamp run CONFIG CLI_ARGS --cases ...``), each ``part_s``
    simulated seconds (settle and record), then merge them into ``output``. Returns (output, the part files,
    which are removed once merged)."""
    stream = stream or sys.stderr
    output = Path(output)
    parts_dir = output.with_name(f".{output.name}.parts")
    if parts_dir.exists() and any(parts_dir.iterdir()):  # an earlier stopped run's parts: never overwritten
        raise WorkersError(f"{parts_dir} holds the parts of an earlier run of {output.name}; 'warpdamp resume "
                           f"{output}' goes on with them, or keep them elsewhere or remove them first")
    parts_dir.mkdir(parents=True, exist_ok=True)
    groups = split_cases(cases, workers)
    parts = [parts_dir / f"part_{i}.h5" for i in range(len(groups))]
    cmds = [[sys.executable, "-m", "warpdamp.cli", "run", *([config_arg] if config_arg else []), *cli_args,
             "--cases", ",".join(str(k) for k in group), "-o", str(part)] for group, part in zip(groups, parts)]
    _run_and_merge(cmds, groups, [0.0] * len(parts), parts_dir, output, part_s, progress, stream, merge=parts)
    return output, parts


def resume_parts(output, cli_args: list[str], progress: bool = True, stream=None) -> tuple[Path, list[Path]]:
    """Go on with a stopped ``--workers`` run of ``output`` (``warpdamp resume OUTPUT``): every part in
    ``.<output>.parts/`` that is not complete is resumed (``warpdamp resume PART CLI_ARGS``), one process each,
    then all are merged into ``output`` as the run would have merged them. Returns (output, the part files)."""
    import h5py

    from .config import stored_config

    stream = stream or sys.stderr
    output = Path(output)
    parts_dir = output.with_name(f".{output.name}.parts")
    parts = sorted(parts_dir.glob("part_*.h5"), key=lambda p: int(re.sub(r"\D", "", p.stem) or 0))
    if not parts:
        raise WorkersError(f"no such result file: {output}, and no parts of a stopped --workers run of it in "
                           f"{parts_dir}")
    todo, groups, done, part_s = [], [], [], 0.0
    for part in parts:
        try:
            with h5py.File(part, "r") as f:
                status = str(f.attrs.get("status", ""))
                run = stored_config(f.attrs).data["run"]
                ckpt = f.get("checkpoint")
                t = float(ckpt.attrs["time"]) if ckpt is not None and "time" in ckpt.attrs else 0.0
        except (OSError, KeyError) as exc:
            raise WorkersError(f"{part} is not a warpdamp result ({exc}); the parts are kept in {parts_dir}") from None
        part_s = run["settle_time"] + run["duration"]
        if status != "complete":
            todo.append(part)
            groups.append(list(run["cases"]))
            done.append(run["settle_time"] + t)
    # (none left to run where the stop came while they were merged)
    cmds = [[sys.executable, "-m", "warpdamp.cli", "resume", str(part), *cli_args] for part in todo]
    _run_and_merge(cmds, groups, done, parts_dir, output, part_s, progress, stream, merge=parts)
    return output, parts


def _run_and_merge(cmds, groups, done, parts_dir, output, part_s: float, progress: bool, stream, merge):
    """Run the parts' commands ``cmds`` (of the cases ``groups``) side by side (one progress line for them all,
    each part ``part_s`` simulated seconds, ``done`` of them already behind it), then merge the part files
    ``merge`` into ``output`` and remove ``parts_dir``; a part that fails or a stop keeps them all."""
    from .post.merge import merge_results
    from .progress import Progress

    state = [{"t": t, "tail": []} for t in done]
    bar = Progress(part_s * len(groups), enabled=progress, stream=stream, start_s=sum(done))
    n_cases = sum(len(g) for g in groups)
    phase = f"{len(groups)} parts, {n_cases} cases:"
    procs, readers = [], []
    for cmd, group, st in zip(cmds, groups, state):
        # a session of its own: a terminal's Ctrl-C reaches this process only, which stops each part once
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, bufsize=1,
                             start_new_session=True)
        readers.append(threading.Thread(target=_read, args=(p.stderr, st, stream, group), daemon=True))
        readers[-1].start()
        procs.append(p)
    told = set()  # the failed parts already reported, each when it ended
    try:
        while any(p.poll() is None for p in procs):
            for i, (g, p, st) in enumerate(zip(groups, procs, state)):
                if i not in told and p.poll() not in (None, 0):
                    told.add(i)
                    readers[i].join(timeout=5.0)  # its last lines, the error among them
                    st["t"] = part_s  # its share of the ETA is spent: the others' remain
                    running = sum(q.poll() is None for q in procs)
                    stream.write(f"\nwarpdamp: {_failure(g, p.returncode, st)}; {running} other part(s) go on, "
                                 "their records kept\n")
            bar.update(sum(st["t"] for st in state), phase=phase)
            time.sleep(0.5)
    except KeyboardInterrupt:
        for p in procs:
            if p.poll() is None:
                p.terminate()  # SIGTERM: each part closes its file with its acquisition
        for p in procs:
            p.wait()
        stream.write(f"\nwarpdamp: stopped; each part closed its file with what it recorded, kept in {parts_dir}"
                     f" (not merged: the records are incomplete; 'warpdamp resume {output}' goes on with them)\n")
        raise
    for r in readers:  # the parts' last lines
        r.join(timeout=10.0)
    bar.update(sum(st["t"] for st in state), phase=phase)
    bar.close()
    failed = [_failure(g, p.returncode, st) for g, p, st in zip(groups, procs, state) if p.returncode != 0]
    if failed:
        raise WorkersError(f"{'; '.join(failed)}; the parts are kept in {parts_dir}")
    merge_results(merge, output)
    shutil.rmtree(parts_dir, ignore_errors=True)


def _failure(group, rc, st) -> str:
    """A failed part named by its cases and its own error line (not a warning, nor Warp's banner lines), else
    by its last lines."""
    errors = [line for line in st["tail"] if line.startswith("warpdamp") and ": error: " in line]
    tail = errors[-1] if errors else " | ".join(st["tail"][-3:])
    return f"the part of cases {group} failed (exit {rc}): {tail or 'no message'}"


def _read(pipe, st, stream, group):
    """A part's stderr: its progress line (``\\r``-separated) into ``st``; warnings passed on, a case named by
    its index in the sweep (a part numbers its cases from 0)."""
    buf = ""
    for chunk in iter(lambda: pipe.read(256), ""):
        buf += chunk
        *lines, buf = re.split(r"[\r\n]", buf)
        for line in lines:
            m = _PROGRESS.search(line)
            if m:
                st["t"] = float(m.group(1))
            elif line.strip():
                st["tail"].append(line.strip())
                if line.startswith("warpdamp: warning"):
                    line = re.sub(r"^warpdamp: warning: case (\d+):",
                                  lambda m: f"warpdamp: warning: case {group[int(m.group(1))]}:"
                                  if int(m.group(1)) < len(group) else m.group(0), line)
                    stream.write(f"\n{line}\n")


