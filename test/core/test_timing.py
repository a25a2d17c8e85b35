"""
Unit tests of the time coordination (formation_planner_ros.core.timing).

Two drones on crossing straight lines that would meet at the crossing at the
same time must be re-timed; the test samples the result itself every 0.01 s
against ``d_min``. An impossible case (goals closer than ``d_min``) must fail
with both drones named.
"""

import math

from formation_planner_ros.core.timing import (
    coordinate, NO_WARP, PairTable, time_shift, warp_candidates)
from formation_planner_ros.core.trajectory import knot_times, retime, smooth_path
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

SETTINGS = settings(derandomize=True, deadline=None, max_examples=60, database=None)
HORIZON = 150.0
DT = 0.1
NO_CIRCLES = np.zeros((0, 3))


def plan_pair(paths, d_min, max_speed_ratio=2.0, names=('uav1', 'uav2')):
    """Smooth ``paths`` at lam = 0 and run the time coordination on them."""
    paths = [np.asarray(p, dtype=float) for p in paths]
    results = [smooth_path(p, HORIZON, None, NO_CIRCLES, None, None, DT) for p in paths]
    assert all(r.trajectory is not None for r in results)

    def fit(i, warp):
        return retime(results[i].trajectory, HORIZON, None, *warp)

    def refit(i, warp):
        return smooth_path(paths[i], HORIZON, None, NO_CIRCLES, None, None, DT, warp[0],
                           alpha=warp[1])

    return results, coordinate(results, list(names), d_min, DT, fit, refit, max_speed_ratio,
                               HORIZON)


def closest_approach(trajectories, dt=0.01):
    """Return the smallest pairwise distance [m] sampled every ``dt`` [s] to the last arrival."""
    end = max(t.arrival_s for t in trajectories)
    t = np.append(np.arange(0.0, end, dt), end)
    xy = [traj(t) for traj in trajectories]
    best = math.inf
    for i in range(len(xy)):
        for j in range(i + 1, len(xy)):
            best = min(best, float(np.hypot(*(xy[i] - xy[j]).T).min()))
    return best


CROSSING = ([[0.0, 500.0], [1000.0, 500.0]], [[500.0, 0.0], [500.0, 1000.0]])


def test_crossing_drones_are_retimed_apart():
    """Crossing lines met at the same time: one drone is re-timed and d_min holds."""
    d_min = 10.0
    before, outcome = plan_pair(CROSSING, d_min)
    assert closest_approach([r.trajectory for r in before]) < 1.0     # they would collide
    assert outcome.ok, outcome.reason
    assert sum(warp != NO_WARP for warp in outcome.lams) == 1
    trajs = [r.trajectory for r in outcome.results]
    assert closest_approach(trajs) >= d_min
    assert outcome.min_separation_m >= d_min
    for traj, path in zip(trajs, CROSSING):           # same paths and ends, never late
        np.testing.assert_allclose(traj(0.0), path[0], atol=1e-9)
        np.testing.assert_allclose(traj(traj.arrival_s), path[1], atol=1e-6)
        assert 0.9 * HORIZON - 1e-9 <= traj.arrival_s <= HORIZON + 1e-9
        _, xy = traj.sample(0.5)
        u = np.subtract(path[1], path[0]) / 1000.0
        w = xy - path[0]
        off_line = np.abs(u[0] * w[:, 1] - u[1] * w[:, 0])
        assert off_line.max() < 1e-6                  # still on its straight line


@pytest.mark.parametrize('d_min', [5.0, 20.0, 40.0])
def test_crossing_with_several_d_min(d_min):
    """Larger d_min needs a larger warp; the dense check holds for each."""
    _, outcome = plan_pair(CROSSING, d_min)
    assert outcome.ok, outcome.reason
    assert closest_approach([r.trajectory for r in outcome.results]) >= d_min


def test_three_drones_through_one_point():
    """Three lines through one crossing at the same time: all pairs are separated."""
    paths = ([[0.0, 500.0], [1000.0, 500.0]], [[500.0, 0.0], [500.0, 1000.0]],
             [[100.0, 100.0], [900.0, 900.0]])
    results = [smooth_path(np.array(p), HORIZON, None, NO_CIRCLES, None, None, DT)
               for p in paths]

    def fit(i, warp):
        return retime(results[i].trajectory, HORIZON, None, *warp)

    def refit(i, warp):
        return smooth_path(np.array(paths[i]), HORIZON, None, NO_CIRCLES, None, None, DT,
                           warp[0], alpha=warp[1])

    outcome = coordinate(results, ['a', 'b', 'c'], 10.0, DT, fit, refit, 2.0, HORIZON)
    assert outcome.ok, outcome.reason
    assert closest_approach([r.trajectory for r in outcome.results]) >= 10.0


def test_already_separated_needs_no_retiming():
    """Parallel lines 100 m apart: ok at once, nobody re-timed."""
    paths = ([[0.0, 0.0], [1000.0, 0.0]], [[0.0, 100.0], [1000.0, 100.0]])
    _, outcome = plan_pair(paths, 10.0)
    assert outcome.ok and outcome.iterations == 0 and outcome.lams == [NO_WARP, NO_WARP]
    assert outcome.min_separation_m == pytest.approx(100.0, abs=1e-6)


def test_goals_closer_than_d_min_fail_with_both_names():
    """Goals 5 m apart with d_min = 10 m: no timing can help; the reason names both drones."""
    paths = ([[0.0, 0.0], [800.0, 300.0]], [[0.0, 200.0], [800.0, 305.0]])
    _, outcome = plan_pair(paths, 10.0, names=('alpha', 'bravo'))
    assert not outcome.ok
    assert 'alpha' in outcome.reason and 'bravo' in outcome.reason
    assert 'd_min' in outcome.reason


def test_pair_table_matches_brute_force():
    """The pair table's closest approach is the minimum over its own samples."""
    results, _ = plan_pair(CROSSING, 10.0)
    trajs = [r.trajectory for r in results]
    table = PairTable(trajs, 10.0, DT)
    t = np.append(np.arange(0.0, HORIZON, DT), HORIZON)
    brute = float(np.hypot(*(trajs[0](t) - trajs[1](t)).T).min())
    assert table.min_separation() == pytest.approx(brute, abs=1e-6)
    assert table.violation() > 0.0
    i, j, when = table.worst()
    assert (i, j) == (0, 1)
    assert when == pytest.approx(HORIZON / 2.0, abs=1.0)


@SETTINGS
@given(ratio=st.floats(1.0, 10.0))
def test_warp_candidates_within_the_speed_ratio(ratio):
    """Every warp keeps the speeds within the ratio; profiles smallest first, both signs."""
    warps = warp_candidates(ratio)
    profiles = [lam for lam, alpha in warps if alpha == 1.0]
    assert len(profiles) >= 2 and len(profiles) % 2 == 0
    mags = [abs(lam) for lam in profiles]
    assert mags == sorted(mags)
    assert all(a == -b for a, b in zip(profiles[0::2], profiles[1::2]))
    if ratio > 1.01:
        assert min(mags) > 0.0
    if ratio > 1.2:
        assert any(alpha < 1.0 for _, alpha in warps)     # early arrivals come last
    assert all(alpha <= 1.0 for _, alpha in warps)          # nobody arrives after T
    s = np.linspace(0.0, 1000.0, 201)
    for lam, alpha in warps:
        assert abs(lam) < 1.0
        t = knot_times(s, HORIZON, lam, alpha)
        assert np.all(np.diff(t) > 0.0)
        assert t[-1] <= HORIZON + 1e-9
        speed = np.diff(s) / np.diff(t) / (s[-1] / HORIZON)
        assert speed.max() <= ratio + 1e-9
        assert speed.min() >= 1.0 / ratio - 1e-9


def test_warp_candidates_without_speed_freedom_are_zero():
    """A speed ratio of 1 allows no warp at all."""
    assert all(warp == NO_WARP for warp in warp_candidates(1.0))


def test_time_shift_of_a_warp_at_the_conflict():
    """The shift is what the warp does to the time the drone passes its conflict point."""
    assert time_shift(NO_WARP, NO_WARP, 60.0, HORIZON) == pytest.approx(0.0, abs=1e-9)
    assert time_shift((0.0, 0.9), NO_WARP, 100.0, HORIZON) == pytest.approx(-10.0, abs=1e-6)
    # lam shifts by T lam u (1 - u): at mid-path T lam / 4
    assert time_shift((0.2, 1.0), NO_WARP, HORIZON / 2, HORIZON) == pytest.approx(
        HORIZON * 0.2 / 4, rel=1e-3)
    # relative to a drone already warped: undoing the warp moves it back
    assert time_shift(NO_WARP, (0.2, 1.0), HORIZON * 0.55, HORIZON) < 0.0
