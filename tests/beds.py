"""A settled bed for the solver tests: a model built from a config dict, its particles settled in cells at rest
by the per-stage solver and put in static equilibrium with the beam."""

import warpdamp
from warpdamp.api import build, settle, static_equilibrium
from warpdamp.solver import SolverRK4


def settled_bed(config: dict, device: str = "cpu", settle_s: float = 0.002):
    """(model, state) of ``config`` on ``device`` after a ``settle_s`` settle."""
    model, _, _ = build(warpdamp.load_config(config), device)
    st = model.state()
    ref = SolverRK4(model)
    settle(model, st, ref, settle_s)
    static_equilibrium(model, st, ref)
    return model, st
