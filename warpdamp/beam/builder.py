"""The ``[beam]`` section of a config file -> a :class:`~warpdamp.modal.ModalModel`."""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..modal import EulerBernoulliCantilever, ModalModel

#: Defaults of the ``[beam]`` section: the paper's Table 1 beam [SI units].
BEAM_DEFAULTS = {
    "model": "euler_bernoulli",  # "euler_bernoulli" (analytic)
    "length": 0.85,  # [m]
    "width": 0.08,  # [m]
    "face_thickness": 0.0005,  # [m]
    "core_thickness": 0.0254,  # [m]
    "face_density": 2800.0,  # [kg/m^3]
    "face_youngs_modulus": 72e9,  # [Pa]
    "core_density": 32.0,  # [kg/m^3]
    "n_modes": 4,  # [-]
    "zeta": 0.01,  # [-], scalar or one per mode
}


def validate_beam_section(section: dict) -> dict:
    """Check the keys and values of ``[beam]``; return it merged over :data:`BEAM_DEFAULTS`."""
    unknown = sorted(set(section) - set(BEAM_DEFAULTS))
    if unknown:
        raise ConfigError(f"beam.{unknown[0]}", f"unknown key (known: {', '.join(sorted(BEAM_DEFAULTS))})")
    out = dict(BEAM_DEFAULTS)
    out.update(section)
    for key in ("length", "width", "face_thickness", "core_thickness", "face_density", "face_youngs_modulus"):
        if not float(out[key]) > 0:
            raise ConfigError(f"beam.{key}", f"must be > 0, got {out[key]!r}")
    if out["model"] not in ("euler_bernoulli",):
        raise ConfigError("beam.model", f"unknown beam model {out['model']!r}")
    return out


def sandwich_section_properties(b: dict) -> tuple[float, float]:
    """Bending stiffness EI [N m^2] (faces only, membrane faces about the mid-plane) and mass per
    length rhoA [kg/m] of a symmetric sandwich section."""
    tf, tc, w = float(b["face_thickness"]), float(b["core_thickness"]), float(b["width"])
    d = tc + tf  # distance between face centroids [m]
    EI = float(b["face_youngs_modulus"]) * (w * tf**3 / 6.0 + w * tf * d**2 / 2.0)
    rhoA = w * (2.0 * tf * float(b["face_density"]) + tc * float(b["core_density"]))
    return EI, rhoA


def build_modal_model(section: dict) -> ModalModel:
    """Modal model of the beam described by a validated ``[beam]`` section."""
    b = validate_beam_section(section)
    EI, rhoA = sandwich_section_properties(b)
    n = int(b["n_modes"])
    zeta = np.broadcast_to(np.asarray(b["zeta"], dtype=np.float64), (n,))
    return EulerBernoulliCantilever(EI, rhoA, float(b["length"]), n_modes=n, zeta=zeta)
