"""Damper-cell characterization on the shaker rig: effective mass and loss factor of the particle bed.

A rig case moves its cells with the prescribed heave ``w(t) = A sin(omega t)`` (``t = 0`` at the start of
the record, after settling) and records the total vertical force the particles exert on the cells,
``/cells/force_z`` [N] (negative = pushing down). The classic characterization of a particle damper
(e.g. Friend & Kinra; Yang, Tomlinson et al.) reduces this force to a complex *effective mass*: the
fundamental of the force the cell applies to its particles over the fundamental of the cell's
acceleration. A bed that moves rigidly with the cell (``Gamma = A omega^2 / g < 1``) gives the particle
mass and no loss; once the bed leaves the floor (``Gamma > 1``) the effective mass drops and its
imaginary part measures the energy the bed dissipates.

Everything here is a pure function over arrays, except :func:`characterize_result`, which reads a
result file and calls :func:`damper_characterization`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

STANDARD_GRAVITY = 9.80665  # [m/s^2]


@dataclass(frozen=True)
class RigCharacterization:
    """Effective mass and loss of a particle bed shaken at one amplitude and frequency."""

    gamma: float
    """dimensionless peak acceleration ``Gamma = A omega^2 / g`` [-]"""
    effective_mass: complex
    """complex effective mass ``M* = F_1 / a_1`` [kg] (``e^{i omega t}`` convention; ``Im M* <= 0`` dissipates)"""
    effective_mass_magnitude: float
    """``|M*|`` [kg]"""
    loss_factor: float
    """``eta = -Im(M*) / Re(M*)`` [-], positive for a dissipating bed (while ``Re M* > 0``)"""
    dissipated_power: float
    """mean power the cell feeds into the particles over the periods used [W] (= the bed's dissipation in
    steady state), from the force fundamental: ``1/2 Re(F_1 conj(v_1))``"""
    periods: int
    """number of whole excitation periods analysed, taken at the end of the record [-]"""
    mean_force: float
    """mean force the cell applies to the particles over those periods [N] (the bed's weight in steady state)"""
    force_fundamental: complex
    """complex amplitude ``F_1`` of the force the cell applies to the particles [N]"""
    acceleration_fundamental: complex
    """complex amplitude ``a_1`` of the cell acceleration [m/s^2] (``i A omega^2`` for ``w = A sin omega t``)"""
    window: tuple[float, float]
    """start and end time of the analysed window [s]"""


def steady_window(t: np.ndarray, frequency: float, periods: int | None = None) -> tuple[np.ndarray, int]:
    """Boolean mask of the samples in the last whole excitation periods of the record.

    Args:
        t: sample times [s], shape (n,), increasing
        frequency: excitation frequency f [Hz]
        periods: whole periods to use; None takes the last half of the record (at least one period)

    Returns:
        (mask of shape (n,), number of periods)
    """
    t = np.asarray(t, dtype=np.float64)
    T = 1.0 / float(frequency)
    span = t[-1] - t[0]
    available = int(np.floor(span / T + 1e-9))
    if available < 1:
        raise ValueError(f"the record ({span:g} s) is shorter than one period ({T:g} s) at {frequency:g} Hz")
    n = max(1, available // 2) if periods is None else int(periods)
    if not 1 <= n <= available:
        raise ValueError(f"periods must be in [1, {available}] for this record, got {periods!r}")
    t0 = t[-1] - n * T
    return t >= t0 - 1e-9 * T, n


def _fundamental(t: np.ndarray, x: np.ndarray, omega: float) -> complex:
    """Complex amplitude of ``x(t) ~ x_0 + Re(X_1 e^{i omega t})`` over a whole-period window (trapezoid rule)."""
    span = t[-1] - t[0]
    return complex(2.0 / span * np.trapezoid(x * np.exp(-1j * omega * t), t))


def damper_characterization(t, force_z, amplitude: float, frequency: float, gravity: float = STANDARD_GRAVITY,
                            periods: int | None = None) -> RigCharacterization:
    r"""Complex effective mass and loss factor of a particle bed from a rig record.

    The cell heaves as :math:`w = A \sin\omega t` (:math:`\omega = 2\pi f`), so its velocity and
    acceleration are

    .. math::

        \dot w = \mathrm{Re}(v_1 e^{i\omega t}),\quad v_1 = A\omega, \qquad
        \ddot w = -A\omega^2 \sin\omega t = \mathrm{Re}(a_1 e^{i\omega t}),\quad a_1 = i A\omega^2 .

    The force the cell applies to its particles is :math:`F(t) = -F_z(t)` (``force_z`` is the force the
    particles exert on the cell). Over :math:`N` whole periods :math:`T_N = N T` at the end of the record
    its mean :math:`\bar F` (the static weight, :math:`m g` in steady state) is dropped and its
    fundamental is

    .. math::

        F_1 = \frac{2}{T_N}\int_{T_N} F(t)\, e^{-i\omega t}\,dt ,

    (the acceleration fundamental :math:`a_1` is projected the same way on the same samples, so the
    quadrature error cancels). The effective mass and loss factor are

    .. math::

        M^* = \frac{F_1}{a_1}, \qquad \eta = -\frac{\mathrm{Im}\,M^*}{\mathrm{Re}\,M^*} .

    A bed moving rigidly with the cell has :math:`F = m(\ddot w + g)`, so :math:`M^* = m` and
    :math:`\eta = 0`. The mean power the cell feeds into the bed (its dissipation in steady state) is

    .. math::

        \bar P = \frac{1}{T_N}\int_{T_N} F\,\dot w\,dt = \tfrac12\,\mathrm{Re}(F_1 \overline{v_1})
               = -\tfrac12\,\omega^3 A^2\,\mathrm{Im}\,M^* ,

    positive for a dissipating bed (``Im M* < 0`` in this :math:`e^{i\omega t}` convention).

    Args:
        t: sample times [s], shape (n,), with ``t = 0`` the phase origin of the heave
        force_z: vertical force the particles exert on the cells [N], shape (n,) (negative = pushing down)
        amplitude: heave amplitude A [m]
        frequency: heave frequency f [Hz]
        gravity: gravitational acceleration g [m/s^2] (only for ``gamma``)
        periods: whole periods at the end of the record to analyse (None: the last half of the record)

    Returns:
        :class:`RigCharacterization`
    """
    t = np.asarray(t, dtype=np.float64)
    fz = np.asarray(force_z, dtype=np.float64)
    if t.ndim != 1 or fz.shape != t.shape:
        raise ValueError(f"t and force_z must both have shape (n,), got {t.shape} and {fz.shape}")
    if not amplitude > 0 or not frequency > 0:
        raise ValueError(f"amplitude and frequency must be > 0, got {amplitude!r} m and {frequency!r} Hz")
    omega = 2.0 * np.pi * float(frequency)
    mask, n = steady_window(t, frequency, periods)
    tw, force = t[mask], -fz[mask]
    accel = -amplitude * omega**2 * np.sin(omega * tw)
    f1 = _fundamental(tw, force, omega)
    a1 = _fundamental(tw, accel, omega)
    m = f1 / a1
    v1 = a1 / (1j * omega)
    return RigCharacterization(
        gamma=float(amplitude * omega**2 / gravity),
        effective_mass=complex(m),
        effective_mass_magnitude=float(abs(m)),
        loss_factor=float(-m.imag / m.real) if m.real != 0 else float("inf"),
        dissipated_power=float(0.5 * (f1 * np.conj(v1)).real),
        periods=n,
        mean_force=float(np.trapezoid(force, tw) / (tw[-1] - tw[0])),
        force_fundamental=complex(f1),
        acceleration_fundamental=complex(a1),
        window=(float(tw[0]), float(tw[-1])),
    )


def rig_parameters(path, case: int = 0) -> dict:
    """Heave amplitude [m], frequency [Hz] and gravity [m/s^2] of a rig case of a result file.

    The amplitude comes from the run summary (``summary_json``: ``cases[k]["rig_amplitude"]``, which
    resolves ``rig.acceleration``); the frequency and gravity from the stored config (``config_toml``,
    with the ``[sweep]`` applied to case ``k``).
    """
    import h5py

    from ..api import case_configs
    from ..config import stored_config

    with h5py.File(path, "r") as f:
        cfg = stored_config(f.attrs)
        summary = json.loads(f.attrs["summary_json"]) if "summary_json" in f.attrs else {}
    cases = case_configs(cfg)
    if not 0 <= case < len(cases):
        raise ValueError(f"case {case} is not in the result (it has {len(cases)} cases)")
    c = cases[case]
    if not c["rig"]["enabled"]:
        raise ValueError(f"case {case} of {path} is not a rig case (rig.enabled = false)")
    freq, g = float(c["rig"]["frequency"]), float(c["run"]["gravity"])
    info = summary.get("cases", [])
    if case < len(info) and "rig_amplitude" in info[case]:
        amp = float(info[case]["rig_amplitude"])
    elif c["rig"]["acceleration"] is not None:
        amp = float(c["rig"]["acceleration"]) * g / (2.0 * np.pi * freq) ** 2
    else:
        amp = float(c["rig"]["amplitude"])
    return {"amplitude": amp, "frequency": freq, "gravity": g}


def characterize_result(path, case: int = 0, periods: int | None = None) -> RigCharacterization:
    """:func:`damper_characterization` of case ``case`` of a rig result file (amplitude and frequency
    from :func:`rig_parameters`). The force is the exact mean over each record interval, from the
    recorded impulse ``/cells/impulse_z`` (placed at the interval mid-times), so that short impacts
    between two samples are not missed; files without it use the sampled ``/cells/force_z``."""
    import h5py

    p = rig_parameters(path, case)
    with h5py.File(path, "r") as f:
        t = f["record/time"][:]
        if "impulse_z" in f["cells"]:
            imp = f["cells/impulse_z"][case]
            fz = np.diff(imp) / np.diff(t)
            t = 0.5 * (t[1:] + t[:-1])
        else:
            fz = f["cells/force_z"][case]
    return damper_characterization(t, fz, p["amplitude"], p["frequency"], gravity=p["gravity"], periods=periods)
