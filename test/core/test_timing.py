"""
Unit tests of the time coordination (formation_planner_ros.core.timing).

Drones on crossing straight lines that would meet at the same time must be
re-timed along their unchanged paths; the test samples the result itself
every 0.01 s against ``d_min``. An impossible case (goals closer than
``d_min``) must fail with both drones named.
"""

import math

from formation_planner_ros.core.curves import Straight
from formation_planner_ros.core.line_arc import line_arc_path
from formation_planner_ros.core.speed_profile import fastest, Limits
from formation_planner_ros.core.timing import coordinate, cruising, PairTable
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

HORIZON = 100.0
DT = 0.1
LIMITS = Limits(25.0, 5.0)
CROSSING = ([[0.0, 500.0], [1000.0, 500.0]], [[500.0, 0.0], [500.0, 1000.0]])


def plans(paths, v0=0.0):
    """Return the fastest speed plans of straight ``paths`` [m]."""
    return [fastest(line_arc_path(np.asarray(p, dtype=float), [0.0] * len(p)), LIMITS, v0)
            for p in paths]


def run(paths, d_min, names=None, fixed=(), at_rest=None, v0=0.0, cancelled=None):
    """Cruise every path to arrive at HORIZON and coordinate them."""
    speed_plans = plans(paths, v0)
    names = names or [f'uav{i + 1}' for i in range(len(paths))]
    at_rest = [v0 == 0.0] * len(paths) if at_rest is None else at_rest
    timings = [cruising(p, HORIZON) for p in speed_plans]
    before = [t.curve() for t in timings]
    outcome = coordinate(timings, names, d_min, DT, HORIZON, LIMITS.max_accel_mps2,
                         [c for _, c in fixed], [n for n, _ in fixed], at_rest,
                         earliest_s=0.9 * HORIZON, cancelled=cancelled)
    return before, outcome


def closest_approach(curves, dt=0.01):
    """Return the smallest pairwise distance [m] sampled every ``dt`` [s]."""
    end = max(c.arrival_s for c in curves)
    t = np.append(np.arange(0.0, end, dt), end)
    xy = [c(t) for c in curves]
    best = math.inf
    for i in range(len(xy)):
        for j in range(i + 1, len(xy)):
            best = min(best, float(np.hypot(*(xy[i] - xy[j]).T).min()))
    return best


@pytest.mark.parametrize('v0', [0.0, 10.0])
@pytest.mark.parametrize('d_min', [5.0, 10.0, 40.0])
def test_crossing_drones_are_retimed_apart_on_their_own_paths(d_min, v0):
    before, outcome = run(CROSSING, d_min, v0=v0)
    assert closest_approach(before) < 1.0                      # they would collide
    assert outcome.ok, outcome.reason
    assert len(outcome.retimed) >= 1
    assert closest_approach(outcome.curves) >= d_min
    for curve, path in zip(outcome.curves, CROSSING):         # same lines, same ends, in time
        t = np.linspace(0.0, curve.arrival_s, 2001)
        xy = curve(t)
        u = np.subtract(path[1], path[0]) / 1000.0
        w = xy - path[0]
        assert np.abs(u[0] * w[:, 1] - u[1] * w[:, 0]).max() < 1e-6
        np.testing.assert_allclose(xy[-1], path[1], atol=1e-6)
        assert 0.9 * HORIZON - 1e-6 <= curve.arrival_s <= HORIZON + 1e-6
        assert np.hypot(*curve.velocity(t).T).max() <= LIMITS.max_speed_mps + 1e-9
        assert np.hypot(*curve.acceleration(t).T).max() <= LIMITS.max_accel_mps2 + 1e-6


def test_three_drones_through_one_point():
    paths = CROSSING + ([[100.0, 100.0], [900.0, 900.0]],)
    _, outcome = run(paths, 10.0)
    assert outcome.ok, outcome.reason
    assert closest_approach(outcome.curves) >= 10.0


def test_a_coordination_cut_short_stops_before_its_next_round():
    paths = CROSSING + ([[100.0, 100.0], [900.0, 900.0]],)
    _, whole = run(paths, 10.0)
    checks = []
    _, cut = run(paths, 10.0, cancelled=lambda: checks.append(1) or len(checks) > 1)
    assert whole.ok and whole.iterations > 1
    assert cut.cut and not cut.ok and cut.iterations == 1 and len(checks) == 2
    assert not whole.cut


def test_already_separated_needs_no_retiming():
    paths = ([[0.0, 0.0], [1000.0, 0.0]], [[0.0, 100.0], [1000.0, 100.0]])
    _, outcome = run(paths, 10.0)
    assert outcome.ok and outcome.iterations == 0 and outcome.retimed == []
    assert outcome.min_separation_m == pytest.approx(100.0, abs=1e-6)


def test_goals_closer_than_d_min_fail_with_both_names():
    paths = ([[0.0, 0.0], [800.0, 300.0]], [[0.0, 200.0], [800.0, 305.0]])
    _, outcome = run(paths, 10.0, names=['alpha', 'bravo'])
    assert not outcome.ok
    assert 'alpha' in outcome.reason and 'bravo' in outcome.reason and 'd_min' in outcome.reason


def test_a_drone_yields_to_a_fixed_moving_obstacle_which_keeps_its_timing():
    obstacle = cruising(plans([CROSSING[1]])[0], HORIZON).curve()
    _, outcome = run([CROSSING[0]], 10.0, fixed=[('other/uav9', obstacle)])
    assert outcome.ok, outcome.reason
    assert outcome.retimed == [0]
    assert closest_approach([outcome.curves[0], obstacle]) >= 10.0


def test_the_pair_table_is_the_exact_closest_approach_of_its_samples():
    before, _ = run(CROSSING, 10.0)
    table = PairTable(before, 2, 10.0, DT, LIMITS.max_accel_mps2, HORIZON)
    assert table.min_separation() == pytest.approx(closest_approach(before, 0.001), abs=0.05)
    assert table.violation() > 0.0
    (i, j, when), = table.worst_pairs()
    assert (i, j) == (0, 1) and when == pytest.approx(HORIZON / 2.0, abs=1.0)


def _brute_closest(a: np.ndarray, b: np.ndarray) -> float:
    """Return the least distance [m] of two drones moving linearly between common samples."""
    best = math.inf
    for k in range(len(a) - 1):
        r0, r1 = a[k] - b[k], a[k + 1] - b[k + 1]
        for s in np.linspace(0.0, 1.0, 201):
            best = min(best, math.hypot(*(r0 + s * (r1 - r0))))
        d = r1 - r0
        if d @ d > 0.0:
            s = min(max(-(r0 @ d) / (d @ d), 0.0), 1.0)
            best = min(best, math.hypot(*(r0 + s * d)))
    return best


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(st.integers(2, 6), st.integers(0, 2 ** 31), st.floats(0.2, 12.0))
def test_the_broad_phase_skips_only_pairs_that_cannot_come_close(n, seed, end_s):
    """Pairs far apart by their boxes hold a lower bound; the others and the minimum are exact."""
    rng = np.random.default_rng(seed)
    curves = [Straight(rng.uniform(-40.0, 40.0, 2), rng.uniform(-8.0, 8.0, 2),
                       float(rng.uniform(0.1, end_s))) for _ in range(n)]
    table = PairTable(curves, n, 10.0, 0.5, 5.0, end_s)
    exact = {}
    for i in range(n):
        for j in range(i + 1, n):
            exact[i, j] = _brute_closest(table.xy[i], table.xy[j])
            if table.exact[i, j]:
                assert table.pair_min[i, j] == pytest.approx(exact[i, j], abs=1e-6)
            else:
                assert table.required < table.pair_min[i, j] <= exact[i, j] + 1e-9
    assert table.min_separation() == pytest.approx(min(exact.values()), abs=1e-6)


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(st.integers(2, 6), st.integers(0, 2 ** 31), st.floats(0.2, 12.0))
def test_the_shortcuts_of_a_trial_find_what_the_trial_finds(n, seed, end_s):
    """A candidate's pair approach is the trial's, its row shortfall bounds the trial's change."""
    rng = np.random.default_rng(seed)

    def straight():
        return Straight(rng.uniform(-40.0, 40.0, 2), rng.uniform(-8.0, 8.0, 2),
                        float(rng.uniform(0.1, end_s)))

    table = PairTable([straight() for _ in range(n)], n, 10.0, 0.5, 5.0, end_s)
    before = table.violation()
    for k in range(n):
        candidate = straight()
        sampled = table.positions(candidate)
        after = table.trial(k, candidate, sampled)
        assert after == table.trial(k, candidate)
        for other in range(n):
            if other != k:
                assert table.pair_approach(*sampled, other) == table.last_row[other]
        # the trial changes the summed shortfall by what row k's pairs change
        new_row = sum(max(0.0, table.required - table.last_row[o]) for o in range(n) if o != k)
        assert after - before == pytest.approx(new_row - table.row_shortfall(k), abs=1e-9)
