"""Beam models that produce :class:`warpdamp.modal.ModalModel` data (paper Sections 2, 3.2-3.3).

- :mod:`.builder`: the ``[beam]`` config section -> model (defaults: the paper's Table 1 beam)
- :mod:`.sandwich`: Timoshenko FE modes of the sandwich cantilever
- :mod:`.tables`: mode tables from CSV and UFF 55/15
- :mod:`.update`: updating to test data (Eqs. 25-26), naive or processing-aware
- :mod:`.frf`: the analytic modal FRF (Eq. 24)
"""

from .builder import BEAM_DEFAULTS, UPDATE_DEFAULTS, build_modal_model, validate_beam_section

__all__ = ["BEAM_DEFAULTS", "UPDATE_DEFAULTS", "build_modal_model", "validate_beam_section"]
