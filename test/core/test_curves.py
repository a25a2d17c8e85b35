"""Tests of the flown curves: many of them sampled together as each alone."""

from formation_planner_ros.core.curves import motions, Shifted, Spliced, Straight
from formation_planner_ros.core.planner import plan
from formation_planner_ros.evaluation.scenarios import formation_scenario
import numpy as np
import pytest


@pytest.fixture(scope='module')
def flights():
    """Return the flights of two 8-drone plans (TimedPaths on line-arc paths)."""
    out = []
    for seed in (0, 1):
        result = plan(formation_scenario(8, 8, seed), seed=seed)
        assert result.ok, result.failure
        out.append([d.trajectory for d in result.drones])
    return out


def test_many_curves_together_give_each_curve_s_own_numbers_bit_for_bit(flights):
    first, second = flights
    hover = Straight(np.array([5.0, 7.0]), np.zeros(2), 20.0)
    curves = (first
              + [Spliced(a, b, 12.3) for a, b in zip(first, second)]
              + [Spliced(Spliced(a, hover, 5.0), b, 25.0) for a, b in zip(first, second)]
              + [Shifted(a, 3.0) for a in first]
              + [hover, Spliced(hover, first[0], 4.0)])
    rng = np.random.default_rng(3)
    times = [np.sort(rng.uniform(-5.0, c.arrival_s + 5.0, int(rng.integers(0, 400))))
             for c in curves]
    times[0] = np.array([0.0, first[0].arrival_s])          # the ends exactly
    together = motions(curves, times)
    assert len(together) == len(curves)
    for curve, t, (xy, velocity) in zip(curves, times, together):
        alone_xy, alone_velocity, _ = curve.kinematics(t)
        assert np.array_equal(xy, alone_xy)
        assert np.array_equal(velocity, alone_velocity)


def test_no_curves_and_no_times_are_nothing(flights):
    assert motions([], []) == []
    (xy, velocity), = motions([flights[0][0]], [np.zeros(0)])
    assert xy.shape == velocity.shape == (0, 2)
