"""HDF5 result file: written as the run goes (chunks appended), so an interrupted run keeps its record.

Layout (every dataset has a ``units`` attribute; arrays are case-first, time-last):

- ``/`` attrs: ``warpdamp_version``, ``config_toml`` (the full config), ``config_source``, ``created``,
  ``device``, ``status`` ("running", "complete", or "interrupted: ...")
- ``/record/time`` [s] (n,); ``/record/modal_q`` [m] (n_cases, n_modes, n); ``/record/modal_qd`` [m/s];
  ``/record/sensor_displacement`` [m] and ``/record/sensor_velocity`` [m/s] (n_cases, n_sensors, n);
  ``/record/drive_impulse`` [N s] (n_cases, n)
- ``/energy/<name>`` [J] (n_cases, n): the ledger (drive_work, modal_damping, normal_damping, friction,
  cell_heave_work, cell_moment_work), beam_kinetic, beam_strain, particle_kinetic,
  particle_potential, contact_elastic; attr ``closure`` (per case: how far the ledger is from closing, a
  fraction of the work put in; ``warning_energy_case_<k>`` on ``/`` where over 1 %); ``/cells/force_z`` [N],
  ``/cells/moment_x`` [N m] (samples) and ``/cells/impulse_z`` [N s] (its time integral; increments / interval
  = exact interval means) (n_cases, n)
- ``/acquisition/time`` [s] (n_acq,), ``/acquisition/force`` [N] (n_cases, n_acq),
  ``/acquisition/acceleration`` [m/s^2] (n_cases, n_sensors, n_acq), attr ``sample_rate`` [Hz]
- ``/sensors/positions`` [m], ``/sensors/names``; ``/modal/*``; ``/particles/*``; ``/snapshots/<k>/*``
- ``/checkpoint/*`` while the record is not complete: the state after record row ``rows - 1`` (attrs ``rows``,
  ``step``, ``time``, ``record_wall_s``, ``solver``), from which :func:`warpdamp.api.resume` goes on
"""

from __future__ import annotations

import contextlib
import datetime
import json

import numpy as np

from ._version import __version__
from .errors import WarpdampError

_RECORD = {  # name: units
    "modal_q": "m", "modal_qd": "m/s", "sensor_displacement": "m", "sensor_velocity": "m/s",
    "drive_impulse": "N s",
}
ENERGY_UNITS = "J"


class ResultWriter:
    """Appends recorder chunks to an HDF5 file."""

    def __init__(self, path, config, device: str, n_cases: int, n_modes: int, n_sensors: int):
        import h5py

        self.path = str(path)
        self.f = h5py.File(self.path, "w")
        a = self.f.attrs
        a["warpdamp_version"] = __version__
        a["config_toml"] = config.to_toml()
        a["config_source"] = config.source
        a["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
        a["device"] = str(device)
        a["status"] = "running"
        self.n = 0
        shapes = {"modal_q": (n_cases, n_modes), "modal_qd": (n_cases, n_modes),
                  "sensor_displacement": (n_cases, n_sensors), "sensor_velocity": (n_cases, n_sensors),
                  "drive_impulse": (n_cases,)}
        rec = self.f.create_group("record")
        self._ds = {"time": self._extendable(rec, "time", (), "s")}
        for name, units in _RECORD.items():
            self._ds[name] = self._extendable(rec, name, shapes[name], units)
        self.f.create_group("energy")
        self.f.create_group("cells")
        self._n_cases = n_cases

    @classmethod
    def reopen(cls, path, rows: int) -> "ResultWriter":
        """A result file opened to go on with its record (``warpdamp resume``): every record, ``/energy`` and
        ``/cells`` time series cut back to its first ``rows`` samples, the next append writing after them."""
        import h5py

        self = cls.__new__(cls)
        self.path = str(path)
        self.f = h5py.File(self.path, "r+")
        self._ds = {}
        for group in ("record", "energy", "cells"):
            for name, ds in self.f.get(group, {}).items():
                if isinstance(ds, h5py.Dataset) and ds.maxshape and ds.maxshape[-1] is None:
                    self._ds[name if group == "record" else f"{group}/{name}"] = ds
        for ds in self._ds.values():
            ds.resize(int(rows), axis=ds.ndim - 1)
        self.n = int(rows)
        self._n_cases = int(self.f["record/drive_impulse"].shape[0])
        self.f.flush()
        return self

    @staticmethod
    def _extendable(group, name, lead, units):
        # uncompressed: gzip (level 1) saved 5 % of a record's size and made each 1024-sample block's append
        # 5x slower (1 case 55 -> 10 ms, 16 cases 640 -> 40 ms on this CPU), host time that a GPU run waits on
        ds = group.create_dataset(name, shape=lead + (0,), maxshape=lead + (None,), dtype="f8",
                                  chunks=lead + (4096,) if lead else (4096,))
        ds.attrs["units"] = units
        return ds

    def static(self, group: str, name: str, data, units: str = "", **attrs):
        """A dataset written once (model data, positions, summaries)."""
        g = self.f.require_group(group)
        if name in g:
            del g[name]
        ds = g.create_dataset(name, data=data)
        ds.attrs["units"] = units
        for k, v in attrs.items():
            ds.attrs[k] = v
        return ds

    def append(self, time, columns: dict, energy: dict, cells: dict):
        """Append ``len(time)`` samples: ``columns[name]`` (lead..., n), ``energy``/``cells`` (n_cases, n)."""
        n_new = len(time)
        if n_new == 0:
            return
        for group, items, units in (("energy", energy, ENERGY_UNITS), ("cells", cells, None)):
            for name, values in items.items():
                key = f"{group}/{name}"
                if key not in self._ds:
                    u = units or {"force_z": "N", "moment_x": "N m", "impulse_z": "N s"}.get(name, "")
                    self._ds[key] = self._extendable(self.f[group], name, (self._n_cases,), u)
                columns[key] = values
        columns["time"] = np.asarray(time)
        for key, values in columns.items():
            ds = self._ds[key]
            ds.resize(self.n + n_new, axis=ds.ndim - 1)
            ds[..., self.n:self.n + n_new] = values
        self.n += n_new
        self.f.flush()

    def read_record(self, name: str) -> np.ndarray:
        return self._ds[name][...]

    def close(self, status: str = "complete", summary: dict | None = None):
        """Close the file with its ``status`` and ``summary``; a complete one keeps no ``/checkpoint`` (there is
        nothing to resume: a stop even after the record's last block, say in the acquisition, leaves it)."""
        if status == "complete" and "checkpoint" in self.f:
            del self.f["checkpoint"]
        if summary is not None:
            self.f.attrs["summary_json"] = json.dumps(summary)
        self.f.attrs["status"] = status
        self.f.close()


def check_output(output, overwrite: bool = False):
    """Refuse, before any work, an output that cannot be written: a folder that does not exist, a folder in
    its place, or (unless ``overwrite``) an existing file, whose record would be lost."""
    from pathlib import Path

    if not isinstance(output, (str, Path)):
        raise WarpdampError(f"the output must be a file path, got {type(output).__name__} {output!r:.40}")
    out = Path(output)
    if out.is_dir():
        raise WarpdampError(f"cannot write {out}: it is a folder")
    if not out.parent.is_dir():
        raise WarpdampError(f"cannot write {out}: its folder {out.parent} does not exist")
    if out.exists() and not overwrite:
        raise WarpdampError(f"{out} exists ({_describe_result(out)}); write elsewhere (-o) or replace it "
                            "with --overwrite (overwrite=True)")


def _describe_result(path) -> str:
    """What an existing output holds, in a few words (for the refusal to replace it)."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            a = f.attrs
            t = f["record/time"] if "record" in f and "time" in f["record"] else None
            rec = f", {float(t[-1]):.4g} s recorded" if t is not None and len(t) else ""
            return f"a warpdamp result, {a.get('status', '?')}{rec}, created {a.get('created', '?')}"
    except Exception:  # noqa: BLE001 - any other file
        return "not a warpdamp result"


#: a stop asked for by a signal (``"SIGTERM"``), sticky until the command that set it ends: the SIGTERM handler of
#: the CLI raises ``KeyboardInterrupt`` where Python code runs, and marks it here too, so that a stop whose exception
#: a library's C code cleared (a pending error dropped between two calls) is still seen at the next step launch of
#: the settle or the record (:func:`raise_if_stopped`)
STOP = {"signal": None}


def raise_if_stopped():
    """Raise ``KeyboardInterrupt`` for a stop already asked for by a signal (see ``STOP``)."""
    if STOP["signal"] is not None:
        raise KeyboardInterrupt(STOP["signal"])


@contextlib.contextmanager
def stops_deferred(what: str = "closing the result file with what was recorded; stopping once it is closed"):
    """Ctrl-C and SIGTERM held off while the result file is closed (or a checkpoint written): each is answered
    with the line ``what`` on stderr and acted on (raised) once the block is done. Outside the main thread signals
    are left alone."""
    import signal
    import sys

    held = []

    def hold(signum, frame):
        held.append(signum)
        print(f"\nwarpdamp: {what}", file=sys.stderr)

    try:
        previous = {sig: signal.signal(sig, hold) for sig in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)
    if held:
        raise KeyboardInterrupt("SIGTERM" if signal.SIGTERM in held else "")
