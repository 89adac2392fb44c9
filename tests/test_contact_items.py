"""The owner layout's candidate-loop trips per warp (benchmarks/contact_items.py), counted by hand."""

import numpy as np
import pytest

from paths import benchmark_module

ci = benchmark_module("contact_items")


def test_a_warp_loops_as_often_as_its_longest_group():
    """2 lanes, 64 threads: 32 groups, 16 per warp; particle p in group p. A warp's trips are the most of its
    particles' ceil(candidates / 2); a warp with no particle has none."""
    counts = np.zeros((2, 20), dtype=int)
    counts[0, :16] = 1  # warp 0: one trip each
    counts[0, 3] = 7  # ... but particle 3 needs 4
    counts[0, 16:] = 2  # warp 1 (particles 16-19): one trip
    counts[1, 17] = 3  # cell 1: warp 0 idle, warp 1 two trips
    got = ci.warp_trips(counts, 2, 64)
    assert got.tolist() == [[4, 1], [0, 2]]


def test_a_group_serving_two_particles_runs_their_loops_in_turn():
    """8 lanes, 32 threads: 4 groups in one warp; 6 particles, so groups 0 and 1 serve two each (p % 4)."""
    counts = np.array([[8, 3, 1, 1, 9, 8]])
    # group 0: particles 0 and 4 -> 1 + 2 trips; group 1: particles 1 and 5 -> 1 + 1
    assert ci.warp_trips(counts, 8, 32).tolist() == [[3]]


@pytest.mark.parametrize("lanes, threads", [(3, 96), (8, 100), (64, 64)])
def test_bad_layouts_are_refused(lanes, threads):
    with pytest.raises(ValueError, match="lanes must be a power of two"):
        ci.warp_trips(np.ones((1, 4), dtype=int), lanes, threads)


def test_pairs_once_count_each_pair_for_its_lower_particle(monkeypatch):
    """Three balls of radius 1 in a row, 2.05 apart (neighbours within a skin of 0.1 radii, the ends not), under one
    plane 1.05 above their centres' height: each particle's list holds its neighbours and the plane; counted once,
    a pair belongs to its lower particle only."""
    from types import SimpleNamespace

    q = np.array([[0.0, 0.0, 0.0], [2.05, 0.0, 0.0], [4.1, 0.0, 0.0]])
    host = {"shape": SimpleNamespace(normals=np.array([[0.0, 0.0, 1.0]]), offsets=np.array([1.05])),
            "particle_radius": np.ones(3), "cell_particle_start": [0], "cell_particle_count": [3]}
    monkeypatch.setattr(ci, "_settled_fill", lambda *a: (q, host))
    assert ci.candidates_per_particle(3, 0.0, [0.1])[0.1].tolist() == [2, 3, 2]
    assert ci.candidates_per_particle(3, 0.0, [0.1], once=True)[0.1].tolist() == [2, 2, 1]
    # within a skin of r/100 neither the pairs (0.05 apart) nor the plane (0.05 beyond contact) are candidates
    assert ci.candidates_per_particle(3, 0.0, [0.01], once=True)[0.01].tolist() == [0, 0, 0]
