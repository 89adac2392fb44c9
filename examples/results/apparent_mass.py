"""The particle bed's apparent mass M(f) = F/a over a beam record, in the bands of the beam's modes.

    python examples/results/apparent_mass.py RESULT.h5 [--case K]

F is the total vertical force the particles put on the cells (``/cells/force_z`` [N]); a is the 1Z
acceleration (the tip, where the cells are), the record's interval-mean acceleration. Both are cut to
5 kHz, and M = S_aF / S_aa is estimated by Welch (Hann, 4 s blocks, 50 % overlap) after the first 1 s. The
imaginary part is the dissipative part. In units of the particle mass m_p, it prints the mean of Re and
Im over each band. It also prints the damping ratio that Im M adds to a mode of modal mass m_k and shape
psi at the cells, dzeta = psi^2 Im(M) / (2 m_k) (from the modal equation with the bed as a complex mass at
the tip; the updated modes' masses are not all 1 kg). The band means are read as if the force, the acceleration and the shape all sat at 1Z.

It also prints the RMS of the 1Z acceleration [g] in a few frequency bands, after the first 1 s: what
shakes the bed. In the paper's case most of it lies above 1 kHz, in modes the test's table does not list.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

BANDS = ((40.0, 50.0), (235.0, 248.0), (565.0, 585.0), (820.0, 850.0))
RMS_BANDS = ((0.0, 100.0), (100.0, 1000.0), (1000.0, 5500.0))  # [Hz]
G = 9.80665  # [m/s^2]


def _tip_acceleration(f, case: int) -> tuple[float, np.ndarray]:
    """The record's sample rate [Hz] and the 1Z interval-mean acceleration [m/s^2] of an open result."""
    fs = float(f["record"].attrs["sample_rate"])
    return fs, np.diff(f["record/sensor_velocity"][case, 0]) * fs


def acceleration_bands(path, case: int = 0, bands=RMS_BANDS) -> tuple[float, list[float]]:
    """RMS of the 1Z acceleration [m/s^2] after the first 1 s: over the whole record, and in each band
    ``(lo, hi)`` [Hz] (from a Welch PSD of 1 s Hann blocks, 1 Hz lines; a band takes the lines lo <= f < hi)."""
    import h5py
    from scipy.signal import welch

    with h5py.File(path, "r") as f:
        fs, acc = _tip_acceleration(f, case)
    skip, n = int(fs), int(fs)
    if len(acc) - skip < n:
        raise ValueError(f"{path}: a record of {len(acc) / fs:.3g} s; the acceleration bands need 2 s at least "
                         "(1 s dropped, one 1 s block)")
    fr, s = welch(acc[skip:], fs, nperseg=n)
    df = fr[1] - fr[0]
    return float(np.std(acc[skip:])), [float(np.sqrt(np.sum(s[(fr >= lo) & (fr < hi)]) * df)) for lo, hi in bands]


def apparent_mass(path, case: int = 0, bands=BANDS) -> tuple[float, list[dict]]:
    """(particle mass m_p [kg], one row per band: ``lo``, ``hi`` [Hz], ``re``, ``im`` (band means of M [kg]),
    ``f_mode`` [Hz], ``m_k`` [kg] and ``psi`` (the mode nearest the band's centre) and ``dzeta`` [-])."""
    import h5py
    from scipy.signal import csd, resample_poly, welch

    with h5py.File(path, "r") as f:
        fs, acc = _tip_acceleration(f, case)
        force = f["cells/force_z"][case][1:]  # the sample at t = 0 has no interval before it
        mp = float(np.sum(f["particles/mass"][()][f["cells/case"][()][f["particles/cell"][()]] == case]))
        psi = f["modal/psi_sensors"][0]  # 1Z, in the model's units (modal masses /modal/mass)
        m_modal = f["modal/mass"][()]
        f_modes = f["modal/omega"][()] / (2 * np.pi)
    down = int(round(fs / 5000.0))
    a5, f5 = resample_poly(acc, 1, down), resample_poly(force, 1, down)
    fs5, skip = fs / down, int(fs / down)
    n = int(4 * fs5)
    if len(a5) - skip < n:  # 1 s dropped, then one 4 s block at least
        raise ValueError(f"{path}: a record of {len(acc) / fs:.3g} s; the apparent mass needs 5 s at least "
                         "(1 s dropped, one 4 s block)")
    fr, s_aa = welch(a5[skip:], fs5, nperseg=n, noverlap=n // 2)
    _, s_af = csd(a5[skip:], f5[skip:], fs5, nperseg=n, noverlap=n // 2)
    m = s_af / s_aa
    rows = []
    for lo, hi in bands:
        i = (fr > lo) & (fr < hi)
        k = int(np.argmin(np.abs(f_modes - 0.5 * (lo + hi))))
        im = float(np.mean(m[i].imag))
        rows.append({"lo": lo, "hi": hi, "re": float(np.mean(m[i].real)), "im": im, "f_mode": float(f_modes[k]),
                     "m_k": float(m_modal[k]), "psi": float(psi[k]), "dzeta": psi[k] ** 2 * im / (2 * m_modal[k])})
    return mp, rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("result")
    ap.add_argument("--case", type=int, default=0)
    args = ap.parse_args(argv)
    mp, rows = apparent_mass(args.result, args.case)
    print(f"{args.result}, case {args.case}: particle mass m_p = {mp:.4g} kg")
    print(f"{'band [Hz]':>14} {'Re M / m_p':>11} {'Im M / m_p':>11} {'mode f [Hz]':>12} {'m_k [kg]':>9} "
          f"{'psi(1Z)':>8} {'dzeta':>9}")
    for r in rows:
        print(f"{r['lo']:6.0f}-{r['hi']:<7.0f} {r['re'] / mp:11.3f} {r['im'] / mp:11.3f} {r['f_mode']:12.1f} "
              f"{r['m_k']:9.4f} {r['psi']:8.3f} {r['dzeta']:9.2e}")
    total, rms = acceleration_bands(args.result, args.case)
    print(f"1Z acceleration RMS: {total / G:.3g} g; " + ", ".join(
        f"{lo:.0f}-{hi:.0f} Hz {a / G:.3g} g" for (lo, hi), a in zip(RMS_BANDS, rms)))
    return 0


if __name__ == "__main__":
    try:
        raise SystemExit(main())
    except (OSError, KeyError, ValueError) as exc:
        print(f"apparent_mass: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
