"""``contact.restitution_model = "exact"``: the simulated rebound gives the requested restitution."""

import numpy as np
import pytest

from warpdamp.builder import ContactParameters, ModelBuilder, RigMotion
from warpdamp.geometry import rectangle_cell
from warpdamp.solver import SolverRK4, set_particle_state


@pytest.mark.parametrize("e", [0.9, 0.5])
def test_exact_model_rebounds_at_the_requested_restitution(device, e):
    r = 1.25e-3
    m = 1180.0 * 4.0 / 3.0 * np.pi * r**3
    b = ModelBuilder(rectangle_cell(0.1, 0.1, 0.1), 1)
    pos = np.array([[-r - 1e-5, 0, 0], [r + 1e-5, 0, 0]])
    b.add_rig_case(RigMotion(), [[0, 0]], [(pos, [r, r], [m, m])],
                   ContactParameters(restitution_pp=e, friction_pp=0.0, restitution_model="exact"))
    model = b.finalize(device, dt=1e-7, gravity=(0, 0, 0))
    st = model.state()
    set_particle_state(st, qd=[[0.1, 0, 0], [-0.1, 0, 0]])
    SolverRK4(model).step(st, 3000)  # 0.3 ms: the impact (~40 us) and a clear separation
    v = st.particle_qd.numpy()
    assert st.particle_q.numpy()[1, 0] - st.particle_q.numpy()[0, 0] > 2 * r  # separated
    assert v[1, 0] / 0.1 == pytest.approx(e, rel=2e-3)
