"""
Unit tests of the per-node QP (formation_planner_ros.core.qp).

PIQP's answer is compared with the closed form (the objective is separable, so
the minimiser is 0 clipped into ``[a_i, b_i]`` whatever the weights), both on
the setup path (new size or weights) and on the update path (same size and
weights, new bounds). Bad data must come back as ``ok=False`` with a reason.
"""

import math

from formation_planner_ros.core.qp import (
    block_diagonal_g, box_projection, DeviationQP, QPResult, stacked_bounds)
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

SETTINGS = settings(derandomize=True, deadline=None, max_examples=60, database=None)


def random_instance(rng, n, kind):
    """
    Return bounds ``(a, b)`` in [-1, 1] of ``n`` drones.

    ``kind`` 'contain' makes every interval contain 0, 'exclude' makes none
    contain it (half above, half below), 'mixed' draws both.
    """
    a = np.empty(n)
    b = np.empty(n)
    for i in range(n):
        k = kind if kind != 'mixed' else rng.choice(['contain', 'exclude'])
        if k == 'contain':
            a[i], b[i] = -rng.uniform(0.0, 1.0), rng.uniform(0.0, 1.0)
        else:
            lo, hi = np.sort(rng.uniform(0.01, 1.0, 2))
            if rng.random() < 0.5:
                a[i], b[i] = lo, hi
            else:
                a[i], b[i] = -hi, -lo
    return a, b


def assert_solution(result, a, b):
    """Check an ok result: inside the bounds and equal to the closed form to 1e-4."""
    assert isinstance(result, QPResult)
    assert result.ok, result.reason
    assert result.status == 'solved'
    assert result.eps.shape == a.shape
    assert np.all(result.eps >= a) and np.all(result.eps <= b)
    np.testing.assert_allclose(result.eps, box_projection(a, b), atol=1e-4)


def test_piqp_matches_box_projection_on_random_instances():
    """250 random instances, n = 1..8, random weights, 0 inside or outside the intervals."""
    rng = np.random.default_rng(20240601)
    qp = DeviationQP()
    kinds = ('contain', 'exclude', 'mixed')
    for k in range(250):
        n = int(rng.integers(1, 9))
        a, b = random_instance(rng, n, kinds[k % 3])
        weights = rng.uniform(0.05, 20.0, n)
        assert_solution(qp.solve(a, b, weights), a, b)
    assert qp.solves == 250


def test_box_projection_closed_form():
    """The closed form: 0 when inside, else the nearer end."""
    a = np.array([-0.5, 0.2, -0.9, 0.0])
    b = np.array([0.5, 0.7, -0.3, 0.0])
    np.testing.assert_array_equal(box_projection(a, b), [0.0, 0.2, -0.3, 0.0])


def test_update_path_reuses_the_solver_and_stays_correct():
    """Same size and weights: PIQP is updated (not set up again) and every answer is right."""
    rng = np.random.default_rng(7)
    qp = DeviationQP()
    weights = np.array([1.0, 3.0, 0.5, 2.0])
    a, b = random_instance(rng, 4, 'exclude')
    assert_solution(qp.solve(a, b, weights), a, b)
    solver = qp._solver
    previous = None
    for k in range(40):
        a, b = random_instance(rng, 4, ('contain', 'exclude', 'mixed')[k % 3])
        result = qp.solve(a, b, weights)
        assert_solution(result, a, b)
        assert qp._solver is solver          # the update path, not a new setup
        if previous is not None and not np.allclose(box_projection(a, b), previous):
            assert not np.allclose(result.eps, previous)   # not a stale answer
        previous = result.eps.copy()


def test_setup_path_on_size_or_weight_change():
    """Changing n or the weights sets PIQP up again, and the answers stay right."""
    rng = np.random.default_rng(11)
    qp = DeviationQP()
    sizes = [3, 3, 5, 1, 5, 8, 3, 2, 2]
    solvers = []
    for k, n in enumerate(sizes):
        a, b = random_instance(rng, n, 'exclude')
        assert_solution(qp.solve(a, b), a, b)
        solvers.append(qp._solver)
    for k in range(1, len(sizes)):
        assert (solvers[k] is solvers[k - 1]) == (sizes[k] == sizes[k - 1])
    a, b = random_instance(rng, 2, 'exclude')
    assert_solution(qp.solve(a, b, np.array([1.0, 5.0])), a, b)
    assert qp._solver is not solvers[-1]


def test_degenerate_interval_is_its_point():
    """An interval with a == b fixes the variable."""
    qp = DeviationQP()
    a = np.array([0.3, -0.2, 0.0])
    result = qp.solve(a, a.copy())
    assert result.ok
    np.testing.assert_allclose(result.eps, a, atol=1e-9)


def test_no_drones_is_an_empty_solution():
    """No drones: nothing to solve, ok with an empty vector."""
    result = DeviationQP().solve(np.zeros(0), np.zeros(0))
    assert result.ok and result.eps.shape == (0,)


@pytest.mark.parametrize('a, b, weights, words', [
    ([0.5, 0.1], [0.6, 0.0], None, 'empty interval for drone 1'),
    ([float('nan'), 0.0], [0.5, 0.5], None, 'non-finite'),
    ([0.0, 0.0], [0.5, float('nan')], None, 'non-finite'),
    ([0.0, -math.inf], [0.5, 0.5], None, 'non-finite'),
    ([0.0, 0.0], [0.5, 0.5], [1.0, float('nan')], 'non-finite'),
    ([0.0, 0.0, 0.0], [0.5, 0.5], None, 'shape'),
    ([0.0, 0.0], [0.5, 0.5, 0.5], None, 'shape'),
    ([[0.0, 0.0], [0.0, 0.0]], [[0.5, 0.5], [0.5, 0.5]], None, 'shape'),
    ([0.0, 0.0], [0.5, 0.5], [1.0, 1.0, 1.0], 'shape'),
    ([0.0, 0.0], [0.5, 0.5], [1.0], 'shape'),
    ([0.0, 0.0], [0.5, 0.5], [1.0, 0.0], 'weights'),
    ([0.0, 0.0], [0.5, 0.5], [-1.0, 2.0], 'weights'),
])
def test_bad_data_is_a_failure_with_a_reason(a, b, weights, words):
    """Bad bounds or weights: ok=False with a reason; the solver still works afterwards."""
    qp = DeviationQP()
    good_a, good_b = np.array([0.1, -0.4]), np.array([0.3, -0.1])
    assert_solution(qp.solve(good_a, good_b), good_a, good_b)
    result = qp.solve(np.array(a), np.array(b), None if weights is None else np.array(weights))
    assert not result.ok
    assert result.eps is None
    assert words in result.reason
    assert_solution(qp.solve(good_a, good_b), good_a, good_b)


def test_empty_a_with_nonempty_b_is_a_shape_error():
    """An empty a with a one-entry b is a shape mismatch, not an empty success."""
    result = DeviationQP().solve(np.zeros(0), np.array([0.5]))
    assert not result.ok
    assert 'shape' in result.reason


def test_small_weights_give_the_same_minimiser():
    """Scaling E does not move the minimiser: E = 1e-6 I gives the closed form too."""
    a = np.array([0.3, -0.9, -0.5, 0.1])
    b = np.array([0.9, -0.2, 0.5, 0.2])
    assert_solution(DeviationQP().solve(a, b, np.full(4, 1e-6)), a, b)


def test_huge_weights_fail_cleanly_or_solve():
    """An absurd weight never crashes: a correct answer or ok=False with a reason."""
    a, b = np.array([0.3]), np.array([0.9])
    result = DeviationQP().solve(a, b, np.array([1e300]))
    if result.ok:
        assert_solution(result, a, b)
    else:
        assert result.eps is None and result.reason


@SETTINGS
@given(n=st.integers(1, 8), data=st.data())
def test_stacked_bounds_and_g_encode_the_box(n, data):
    """G eps <= h holds exactly when a <= eps <= b, elementwise."""
    unit = st.floats(-1.0, 1.0, allow_nan=False)
    pairs = data.draw(st.lists(st.tuples(unit, unit), min_size=n, max_size=n))
    a = np.array([min(p) for p in pairs])
    b = np.array([max(p) for p in pairs])
    g = block_diagonal_g(n)
    h = stacked_bounds(a, b)
    assert g.shape == (2 * n, n) and h.shape == (2 * n,)
    assert g.flags.f_contiguous
    np.testing.assert_array_equal(h[0::2], b)
    np.testing.assert_array_equal(h[1::2], -a)
    eps = np.array(data.draw(st.lists(st.floats(-1.5, 1.5, allow_nan=False), min_size=n,
                                      max_size=n)))
    for x in (eps, a, b, 0.5 * (a + b), a - 0.01, b + 0.01):
        assert bool(np.all(g @ x <= h)) == bool(np.all((a <= x) & (x <= b)))
        # and per drone: its two rows are its two bounds
        rows = (g @ x <= h).reshape(n, 2).all(axis=1)
        np.testing.assert_array_equal(rows, (a <= x) & (x <= b))
