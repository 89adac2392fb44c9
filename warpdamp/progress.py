"""A progress bar on stderr: simulated time, phase, speed (simulated s per wall s) and ETA.

The speed and the ETA are the current phase's (from its first update on; the run's mean until the phase has run
for ``PHASE_RATE_AFTER_S``): a bed's settle and its record run at different rates (the 60 % bed on the CPU: ~900
and ~400 wall s per simulated s), so a run's mean would mislead the ETA of a long record by the settle's share."""

from __future__ import annotations

import os
import sys
import time
import warnings

#: wall seconds of a phase after which its own rate gives the speed and the ETA
PHASE_RATE_AFTER_S = 2.0
#: environment variable: the wall seconds between two progress lines (default 0.5)
INTERVAL_ENV = "WARPDAMP_PROGRESS_INTERVAL"


def default_interval() -> float:
    """The wall seconds between two progress lines: ``WARPDAMP_PROGRESS_INTERVAL`` where set to a number >= 0,
    else 0.5 (a value that is not such a number is warned about and not taken)."""
    text = os.environ.get(INTERVAL_ENV, "").strip()
    if not text:
        return 0.5
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not value >= 0.0 or value == float("inf"):
        warnings.warn(f"{INTERVAL_ENV}={text!r} is not a number of seconds >= 0; progress every 0.5 s",
                      stacklevel=2)
        return 0.5
    return value


class Progress:
    def __init__(self, total_s: float, enabled: bool = True, stream=None, min_interval_s: float | None = None,
                 clock=time.perf_counter, start_s: float = 0.0):
        self.total = float(total_s)
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.clock = clock
        self.t0 = clock()
        self._last = -1e9
        self.min_interval = default_interval() if min_interval_s is None else float(min_interval_s)
        self.line = ""
        self._phase = None
        self.start = float(start_s)  # simulated s at which this bar's run began (a resumed record: its checkpoint)
        self._phase_start = (self.t0, self.start)  # (wall, simulated s) of the phase's first update

    def update(self, sim_s: float, phase: str = ""):
        now = self.clock()
        if phase != self._phase:
            self._phase, self._phase_start = phase, (now, sim_s)
        if not self.enabled or (now - self._last < self.min_interval and sim_s < self.total):
            return
        self._last = now
        wall = now - self.t0
        frac = min(max(sim_s / self.total, 0.0), 1.0) if self.total > 0 else 1.0
        speed = (sim_s - self.start) / wall if wall > 0 else 0.0
        phase_wall, phase_sim = now - self._phase_start[0], sim_s - self._phase_start[1]
        if phase_wall >= PHASE_RATE_AFTER_S and phase_sim > 0:
            speed = phase_sim / phase_wall
        eta = (self.total - sim_s) / speed if speed > 0 else float("inf")
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        self.line = (f"\r[{bar}] {phase:>6} t = {sim_s:.4f}/{self.total:.4f} s  "
                     f"{speed:.3g} sim-s/s  {1 / speed if speed else float('inf'):.3g} wall-s/sim-s  "
                     f"ETA {_fmt(eta)}")
        self.stream.write(self.line)
        self.stream.flush()

    def close(self):
        if self.enabled and self.line:
            self.stream.write("\n")
            self.stream.flush()


def _fmt(s: float) -> str:
    if s == float("inf"):
        return "--"
    s = int(round(s))
    return f"{s // 3600:d}:{s % 3600 // 60:02d}:{s % 60:02d}"
