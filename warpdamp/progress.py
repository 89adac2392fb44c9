"""A progress bar on stderr: simulated time, phase, speed (simulated s per wall s) and ETA."""

from __future__ import annotations

import sys
import time


class Progress:
    def __init__(self, total_s: float, enabled: bool = True, stream=None, min_interval_s: float = 0.5):
        self.total = float(total_s)
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self._last = -1e9
        self.min_interval = min_interval_s
        self.line = ""

    def update(self, sim_s: float, phase: str = ""):
        now = time.perf_counter()
        if not self.enabled or (now - self._last < self.min_interval and sim_s < self.total):
            return
        self._last = now
        wall = now - self.t0
        frac = min(max(sim_s / self.total, 0.0), 1.0) if self.total > 0 else 1.0
        speed = sim_s / wall if wall > 0 else 0.0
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
