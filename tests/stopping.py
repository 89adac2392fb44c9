"""Stopping a ``warpdamp`` command from outside, as a batch scheduler does: SIGTERM once its progress line
shows it far enough along."""

import os
import re
import signal
import subprocess
import sys


def run_and_terminate(args, progress: str, at: float, timeout: float = 120.0):
    """Run ``python -m warpdamp.cli ARGS``; once the last number ``progress`` (a regex with one group) reads on
    its stderr reaches ``at``, send SIGTERM. Returns (exit code, the rest of stderr)."""
    # a progress line every 5 ms: a short run on a fast machine would otherwise print its first record line at
    # its end (one line every 0.5 s), after which the signal stops nothing
    env = dict(os.environ, WARPDAMP_PROGRESS_INTERVAL="0.005")
    p = subprocess.Popen([sys.executable, "-m", "warpdamp.cli", *map(str, args)], stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True, env=env)
    try:
        seen, buf = 0.0, ""
        while seen < at:
            chunk = p.stderr.read(64)
            assert chunk, f"the run ended before it was stopped: {buf[-300:]}"
            buf += chunk
            found = re.findall(progress, buf)
            seen = float(found[-1]) if found else 0.0
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=timeout)
    finally:
        if p.poll() is None:
            p.kill()
    return p.returncode, err


def stop_appends_after(mp, rows: int):
    """With the pytest ``MonkeyPatch`` ``mp``: Ctrl-C (a ``KeyboardInterrupt``) at the first append of a run's
    result writer once its record holds more than ``rows`` samples."""
    from warpdamp.recorder import ResultWriter

    append = ResultWriter.append

    def interrupting_append(self, time, *args, **kwargs):
        if self.n > rows:
            raise KeyboardInterrupt
        return append(self, time, *args, **kwargs)

    mp.setattr(ResultWriter, "append", interrupting_append)
