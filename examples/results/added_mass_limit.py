"""The added-mass limit of a run's beds: the beam's mode frequencies with each case's particle mass rigidly
attached at its cell centres, beside the bare beam's.

    python examples/results/added_mass_limit.py RESULT.h5 [RESULT.h5 ...]

A bed that moves with its cell adds its whole mass to every mode; one that is decoupled adds none. Where a
run's (or a paper's) mode lies between the bare frequency and this limit says how much of the bed the mode
carries. The limit solves K v = w^2 (M + sum_j m_j psi(y_j) psi(y_j)^T) v in the run's modal basis, with
m_j the particle mass of cell j.
"""

from __future__ import annotations

import json
import sys

import numpy as np


def rigid_frequencies(modal, y_cells, cell_mass) -> np.ndarray:
    """Mode frequencies [Hz] of ``modal`` with point masses ``cell_mass`` [kg] at stations ``y_cells`` [m]."""
    from scipy.linalg import eigh

    psi = np.atleast_2d(modal.shape(np.asarray(y_cells, dtype=np.float64)))  # (cells, modes)
    mass = np.diag(modal.mass) + psi.T @ (np.asarray(cell_mass, dtype=np.float64)[:, None] * psi)
    w2 = eigh(np.diag(modal.mass * modal.omega**2), mass, eigvals_only=True)
    return np.sqrt(w2) / (2.0 * np.pi)


def main(argv=None) -> int:
    import h5py

    from warpdamp.api import case_configs, cell_positions
    from warpdamp.beam import build_modal_model
    from warpdamp.config import stored_config

    paths = sys.argv[1:] if argv is None else argv
    if not paths:
        print("usage: python examples/results/added_mass_limit.py RESULT.h5 [RESULT.h5 ...]", file=sys.stderr)
        return 2
    for path in paths:
        try:
            fh = h5py.File(path, "r")
        except OSError as exc:
            raise OSError(f"{path}: not an HDF5 result ({exc})") from None
        with fh:
            if "summary_json" not in fh.attrs or "config_toml" not in fh.attrs:
                raise ValueError(f"{path}: not a warpdamp run result (no summary_json or config_toml attribute)")
            config = stored_config(fh.attrs)
            cases = json.loads(fh.attrs["summary_json"])["cases"]
        modal = build_modal_model(config.data["beam"])
        print(f"{path}: bare beam {' '.join(f'{f:.2f}' for f in modal.frequency_hz[:4])} Hz")
        for c, info in zip(case_configs(config), cases):
            if c["rig"]["enabled"]:
                print(f"  case {info['sweep_index']}: a rig case (no beam)")
                continue
            y = cell_positions(c)[:, 1]
            m_bed = float(info.get("total_particle_mass", 0.0))
            f = rigid_frequencies(modal, y, np.full(len(y), m_bed / len(y)))
            print(f"  case {info['sweep_index']}: bed {1e3 * m_bed:.2f} g rigidly attached: "
                  f"{' '.join(f'{x:.2f}' for x in f[:4])} Hz")
    return 0


if __name__ == "__main__":
    try:
        raise SystemExit(main())
    except (OSError, ValueError) as exc:
        print(f"added_mass_limit: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
