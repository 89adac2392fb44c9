"""The progress line's speed and ETA: the current phase's rate, not the run's mean."""

import io
import re

import pytest

from warpdamp.progress import INTERVAL_ENV, PHASE_RATE_AFTER_S, Progress, default_interval


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _read(line: str):
    rate = float(re.findall(r"([0-9.e+]+) wall-s/sim-s", line)[-1])
    h, m, s = (int(x) for x in re.findall(r"ETA (\d+):(\d\d):(\d\d)", line)[-1])
    return rate, 3600 * h + 60 * m + s


def test_the_eta_of_a_record_is_its_own_rate_after_a_slower_settle():
    """A 0.5 s settle at 900 wall s per simulated s, then a 10 s record at 400: once the record has run for a few
    seconds, the line reads 400 and the record's remaining time at 400 (the run's mean would read ~600 and
    overstate the ETA by half); before that, the mean."""
    clock, out = _Clock(), io.StringIO()
    bar = Progress(10.5, stream=out, min_interval_s=0.0, clock=clock)
    for k in range(1, 11):  # the settle, in tenths
        clock.t = 900.0 * 0.05 * k
        bar.update(0.05 * k, phase="settle")
    assert _read(bar.line)[0] == 900
    clock.t += 0.5 * PHASE_RATE_AFTER_S  # the record's first update: too soon for its own rate
    bar.update(0.5 + 0.5 * PHASE_RATE_AFTER_S / 400.0, phase="record")
    start = (clock.t, 0.5 + 0.5 * PHASE_RATE_AFTER_S / 400.0)
    assert _read(bar.line)[0] > 800  # the mean so far
    for k in range(1, 6):
        clock.t = start[0] + 400.0 * 0.5 * k
        bar.update(start[1] + 0.5 * k, phase="record")
    rate, eta = _read(bar.line)
    assert rate == 400
    remaining = 10.5 - (start[1] + 2.5)
    assert abs(eta - 400.0 * remaining) <= 1
    mean = clock.t / (start[1] + 2.5)
    assert mean > 1.2 * rate  # what the line read before: the mean over the settle and the record


def test_a_resumed_records_rate_counts_from_where_it_went_on():
    """A bar that starts at a checkpoint (``start_s``) reads the rate of what it ran, not of the simulated time
    before it: 1 s of record in 100 wall s reads 100 wall s per simulated s, not 100 / 9."""
    clock, out = _Clock(), io.StringIO()
    bar = Progress(20.0, stream=out, min_interval_s=0.0, clock=clock, start_s=8.0)
    clock.t = 0.5 * PHASE_RATE_AFTER_S  # too soon for the phase's own rate: the bar's mean
    bar.update(8.0 + clock.t / 100.0, phase="record")
    rate, eta = _read(bar.line)
    assert rate == 100 and abs(eta - 100.0 * (12.0 - clock.t / 100.0)) <= 1


def test_the_progress_interval_comes_from_the_environment(monkeypatch):
    """WARPDAMP_PROGRESS_INTERVAL sets the wall seconds between two lines (the clock here steps 0.1 s an update);
    unset it is 0.5 s, and a value that is no number of seconds >= 0 is warned about and not taken."""
    def lines(interval_env):
        if interval_env is None:
            monkeypatch.delenv(INTERVAL_ENV, raising=False)
        else:
            monkeypatch.setenv(INTERVAL_ENV, interval_env)
        ticks = iter(0.1 * k for k in range(100))
        out = io.StringIO()
        bar = Progress(10.0, stream=out, clock=lambda: next(ticks))
        for k in range(20):
            bar.update(0.1 * k, "record")
        return out.getvalue().count("\r")

    assert lines(None) == 4  # at 0.1 s (the first), then every 0.5 s: 0.6, 1.1, 1.6
    assert lines("0") == 20
    assert lines("0.25") == 7
    for bad in ("fast", "-1", "inf"):
        monkeypatch.setenv(INTERVAL_ENV, bad)
        with pytest.warns(UserWarning, match="not a number of seconds"):
            assert default_interval() == 0.5
