"""Agreement checks on a GPU machine: the same short config on the CPU, on CUDA with graphs and on CUDA
eagerly; prints the largest differences of the recorded sensor velocities and energy ledger.

    python benchmarks/check_devices.py --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile

import numpy as np


def record(device: str, graph: bool, path: str, coupling: str = "stage"):
    import h5py

    import warpdamp

    cfg = warpdamp.load_config({
        "cells": {"layout": "list", "positions": [0.80, 0.82, 0.84, 0.846]},
        "particles": {"per_cell": 18},
        "run": {"duration": 0.004, "settle_time": 0.002, "device": device, "cuda_graph": graph,
                "record_rate": 20000.0, "coupling": coupling},
    })
    warpdamp.run(cfg, path, progress=False, overwrite=True)  # its own scratch file
    with h5py.File(path) as f:
        return {"v": f["record/sensor_velocity"][...], **{k: f["energy"][k][...] for k in f["energy"]}}


def main(argv=None):
    p = argparse.ArgumentParser()
    p.add_argument("--json")
    a = p.parse_args(argv)
    tmp = tempfile.mkdtemp()
    runs = {name: record(dev, g, os.path.join(tmp, f"{name}.h5"), cp)
            for name, dev, g, cp in (("cpu", "cpu", False, "stage"), ("cuda_graph", "cuda:0", True, "stage"),
                                     ("cuda_eager", "cuda:0", False, "stage"),
                                     ("cpu_subcycle", "cpu", False, "subcycle"),
                                     ("cuda_subcycle", "cuda:0", True, "subcycle"))}
    out = {}
    for a_name, b_name in (("cuda_graph", "cuda_eager"), ("cuda_graph", "cpu"), ("cuda_subcycle", "cpu_subcycle"),
                           ("cuda_subcycle", "cuda_graph")):
        A, B = runs[a_name], runs[b_name]
        dv = float(np.max(np.abs(A["v"] - B["v"])) / np.max(np.abs(B["v"])))
        de = {k: float(np.max(np.abs(A[k] - B[k])) / max(np.max(np.abs(B[k])), 1e-300))
              for k in ("drive_work", "normal_damping", "friction", "particle_kinetic", "beam_kinetic")}
        out[f"{a_name}_vs_{b_name}"] = {"sensor_velocity_rel": dv, "energy_rel": de}
        print(f"{a_name} vs {b_name}: sensor velocity max rel diff {dv:.3g}; " +
              ", ".join(f"{k} {v:.3g}" for k, v in de.items()))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
