"""Lattice feasibility: cached vectorised answers equal the checker's, one query at a time."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.lattice import window_half_widths
from tests.conftest import hill_world


def test_table1_window_rounds_up():
    # L_y/(2 lambda2) = 0.37 and L_z/(2 lambda3) = 1.87 with Table 1: rounded up to 1 and 2
    assert window_half_widths(np.array([1000.0, 1000.0, 200.0]), 1.0, 22.0, 22.0) == (1, 2)
    assert window_half_widths(np.array([1000.0, 1000.0, 200.0]), 2.0, 22.0, 22.0) == (1, 4)
    assert window_half_widths(np.array([1000.0, 1000.0, 200.0]), 1.0, 0.0, 0.0) == (0, 0)


def test_paper_lattice_indices_match_eq1(hills):
    lattice = hills.lattice(100.0)
    assert lattice.shape == (11, 9, 9)
    np.testing.assert_allclose(lattice.positions([1, 4, 7]), [1000.0, 4000.0, 1400.0])
    assert lattice.is_node(hills.start) and not lattice.is_node(hills.start + 1.0)


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 1000), radius=st.sampled_from([50.0, 120.0]))
def test_node_and_edge_feasibility_match_direct_checks(seed, radius):
    world = hill_world(seed)
    lattice = world.lattice(radius)
    checker = world.checker(radius)
    nodes = lattice.all_positions().reshape(-1, 3)
    direct = np.array([checker.point_free(p) for p in nodes]).reshape(lattice.shape)
    assert (lattice.node_free == direct).all()
    edges = lattice.forward_edge_free(1, 2)
    nx, ny, nz = lattice.shape
    rng = np.random.default_rng(seed)
    for _ in range(150):
        i, j, k = rng.integers(0, nx - 1), rng.integers(0, ny), rng.integers(0, nz)
        dj, dk = rng.integers(-1, 2), rng.integers(-2, 3)
        tgt = np.array([i + 1, j + dj, k + dk])
        if not (0 <= tgt[1] < ny and 0 <= tgt[2] < nz):
            assert not edges[i, j, k, dj + 1, dk + 2]
            continue
        a, b = lattice.positions([i, j, k]), lattice.positions(tgt)
        want = (
            direct[i, j, k]
            and direct[tuple(tgt)]
            and checker.validate_path(np.array([a, b]), 25.0)[0]
        )
        assert edges[i, j, k, dj + 1, dk + 2] == want


def test_forward_edges_cached(hills):
    lattice = hills.lattice(100.0)
    assert lattice.forward_edge_free(1, 2) is lattice.forward_edge_free(1, 2)
    assert "forward_edges_1_2_s" in lattice.prepare_stats
