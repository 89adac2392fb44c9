"""``benchmarks/contact_activity.py``'s counts against a made-up cell whose contacts are known by hand."""

import numpy as np

from paths import benchmark_module


def test_the_activity_counts_candidates_and_touching_contacts_as_the_kernels_list_test():
    """Two cells of three 1 mm balls above a floor (``-z <= 0``), skin 0.2 mm: A at height 0.9 mm and B 1.95 mm
    beside it (they overlap each other and the floor by 0.05 and 0.1 mm), C far from both and 3 mm up. A and B have
    two candidates each (each other, the floor), C none; 4 touching contacts (the pair from both sides, two on the
    floor). The second cell heaves by -0.15 mm: its floor's gap to A and B becomes 1.05 mm, within the skin but not
    touching: the same candidates, 2 touching contacts."""
    ca = benchmark_module("contact_activity")
    r = 1.0e-3
    cell = np.array([[0.0, 0.0, 0.9e-3], [1.95e-3, 0.0, 0.9e-3], [5.0e-3, 0.0, 3.0e-3]])
    q = np.concatenate([cell, cell])
    out = ca.cell_activity(q, np.full(6, r), np.array([0, 3]), np.array([3, 3]), np.array([[0.0, 0.0, -1.0]]),
                           np.array([0.0]), np.array([0.0, -0.15e-3]), np.zeros(2), 0.2e-3)
    assert out["most_candidates"].tolist() == [2, 2]
    assert np.allclose(out["mean_candidates"], 4.0 / 3.0)
    assert out["touching"].tolist() == [4, 2]
