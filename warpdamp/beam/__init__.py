"""Beam models that produce :class:`warpdamp.modal.ModalModel` data (paper Sections 2, 3.2-3.3)."""

from .builder import BEAM_DEFAULTS, build_modal_model, validate_beam_section

__all__ = ["BEAM_DEFAULTS", "build_modal_model", "validate_beam_section"]
