"""Every example config validates, builds its model (filling included) and states the paper's numbers."""

from pathlib import Path

import numpy as np
import pytest

import warpdamp
from warpdamp.api import build

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.toml"))


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_builds(path):
    # the beam update is checked elsewhere; here the cheap analytic beam keeps the build fast
    cfg = warpdamp.load_config(path, overrides={"beam": {"update": None}, "run": {"device": "cpu"}})
    if list(cfg["sweep"]) == ["run.seed"]:  # an ensemble: two of its seeds build as all do, in a fraction of the time
        cfg = warpdamp.load_config(path, overrides={"beam": {"update": None}, "run": {"device": "cpu"},
                                                    "sweep": {"run.seed": cfg["sweep"]["run.seed"][:2]}})
    model, modal, infos = build(cfg, "cpu")
    assert model.n_cases == max(1, len(next(iter(cfg["sweep"].values()), [None])))
    if path.stem == "study_mass_ratio":
        ratios = [i.get("mass_ratio", 0.0) for i in infos]
        # the paper: 12 acrylic balls of 1 mm in each of 80 cells give a mass ratio of 0.019, then x2, x4, x8
        np.testing.assert_allclose(ratios, [0.0, 0.019, 0.038, 0.076, 0.152], rtol=0.03, atol=1e-12)
    if path.stem == "study_constant_mass":
        masses = [i["total_particle_mass"] for i in infos]
        np.testing.assert_allclose(masses, masses[0], rtol=1e-12)
