"""Tests of the flown curves: many of them sampled together as each alone."""

from formation_planner_ros.core.curves import (
    flights_directions, motions, sample_times, sample_times_many, Shifted, Spliced,
    STILL_SPEED_MPS, Straight, tail)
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

    def chain(k: int, splits) -> Spliced:
        """Return replans spliced onto the ones before (as handovers come)."""
        curve = first[k]
        for j, split in enumerate(splits):
            curve = Spliced(curve, (second + first)[k + j], split)
        return curve

    chains = [chain(0, [2.0, 2.5, 3.0, 3.5, 6.0, 40.0]), chain(1, [-1.0, 0.5, 1.0, 90.0]),
              chain(2, [5.0, 3.0, 8.0, 9.0]), chain(6, [4.0, 9.0, 1.0, 6.0, 2.0, 7.0]),
              chain(0, [-3.0, -2.0, -1.0]),                    # not increasing, before 0
              Spliced(chain(3, [1.0, 2.0, 3.0]), chain(4, [4.0, 5.0, 6.0]), 7.0),
              tail(chain(5, [1.0, 2.0, 3.0, 4.0, 30.0]), 2.5)]
    curves += chains
    rng = np.random.default_rng(3)
    times = [np.sort(rng.uniform(-5.0, c.arrival_s + 5.0, int(rng.integers(0, 400))))
             for c in curves]
    times[0] = np.array([0.0, first[0].arrival_s])          # the ends exactly
    times[-len(chains)] = np.concatenate([times[-len(chains)][::-1], [-1.0, 2.0, 2.5, 40.0]])
    times[-len(chains) + 4] = np.append(times[-len(chains) + 4], [-0.9, -0.5, -0.1])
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


def _directions_one_by_one(xy, velocity):
    """Return the directions of travel of one flight, sample by sample (the reference)."""
    known = []
    for i in range(len(xy)):
        v = velocity[i]
        if np.hypot(*v) < STILL_SPEED_MPS and len(xy) > 1:
            v = xy[i + 1] - xy[i] if i + 1 < len(xy) else xy[i] - xy[i - 1]
        known.append(v / np.hypot(*v) if np.hypot(*v) >= STILL_SPEED_MPS else None)
    # standing: the last motion's direction, before any the first's, (1, 0) without one
    last = next((d for d in known if d is not None), np.array([1.0, 0.0]))
    out = []
    for d in known:
        last = last if d is None else d
        out.append(last)
    return np.array(out).reshape(-1, 2)


def test_directions_of_travel_hold_the_last_motion_within_each_flight():
    rng = np.random.default_rng(2)
    flights = []
    for size in (1, 1, 2, 5, 9, 30, 1, 4):
        xy = np.cumsum(rng.normal(size=(size, 2)), axis=0)
        velocity = rng.normal(size=(size, 2))
        stand = rng.random(size) < 0.5
        velocity[stand] = 0.0
        hold = rng.random(size) < 0.4                   # no step either: a real standstill
        for i in np.flatnonzero(hold[1:]) + 1:
            xy[i] = xy[i - 1]
        flights.append((xy, velocity))
    flights.append((np.zeros((3, 2)), np.zeros((3, 2))))        # never moves: (1, 0)
    xy = np.concatenate([f[0] for f in flights])
    velocity = np.concatenate([f[1] for f in flights])
    together = flights_directions(xy, velocity, [len(f[0]) for f in flights])
    expected = np.concatenate([_directions_one_by_one(*f) for f in flights])
    assert np.allclose(together, expected, rtol=0.0, atol=1e-15)
    assert np.array_equal(together[-3:], [[1.0, 0.0]] * 3)


def test_many_sample_grids_together_are_each_grid_alone():
    ends = np.array([0.0, 1e-12, 0.1, 0.3, 1.0, 2.05, 7.0 / 3.0, 100.0])
    t, bounds = sample_times_many(ends, 0.1)
    assert len(bounds) == len(ends) + 1
    for end, lo, hi in zip(ends, bounds[:-1], bounds[1:]):
        assert np.array_equal(t[lo:hi], sample_times(end, 0.1))


def _bits(a: np.ndarray) -> np.ndarray:
    """Return the bytes of float array ``a``: equal bits, signs of zero and nans included."""
    return np.ascontiguousarray(a, dtype=float).view(np.uint64)


def test_a_path_evaluated_at_many_points_gives_each_point_s_own_frame_bit_for_bit(flights):
    from formation_planner_ros.core.line_arc import _LOOKUP_MIN_POINTS, line_arc_path
    # headings +-0.0, +-pi/2 and pi on the lines, turns both ways between them
    square = line_arc_path(np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0],
                                     [0.0, 100.0], [0.0, 0.0], [100.0, 0.0]]), [20.0] * 6)
    flipped = line_arc_path(np.array([[0.0, 0.0], [100.0, -0.0]]), [0.0, 0.0], -0.0)
    paths = [square, flipped] + [c.geometry for c in flights[0]]
    rng = np.random.default_rng(3)
    for path in paths:
        p = np.concatenate([rng.uniform(-5.0, path.total_length + 5.0, 3 * _LOOKUP_MIN_POINTS),
                            path.p0, [0.0, -0.0, path.total_length, np.nan]])
        xy, tangent, curvature = path.frame(p)
        for k in range(len(p)):
            alone = path.frame(p[k:k + 1])
            assert np.array_equal(_bits(xy[k:k + 1]), _bits(alone[0]))
            assert np.array_equal(_bits(tangent[k:k + 1]), _bits(alone[1]))
            assert np.array_equal(_bits(curvature[k:k + 1]), _bits(alone[2]))
        assert np.array_equal(_bits(path.frame(p[-1])[1]), _bits(tangent[-1]))


def test_spliced_flights_sampled_together_give_each_flight_s_own_numbers(flights):
    from formation_planner_ros.core.curves import _chains_flat, motions_flat
    first, second = flights

    def chain(k: int, splits) -> Spliced:
        """Return replans spliced onto the ones before (as handovers come)."""
        curve = first[k]
        for j, split in enumerate(splits):
            curve = Spliced(curve, (second + first)[k + j], split)
        return curve

    curves = [first[0], chain(1, [2.0, 2.5, 3.0]), chain(2, [-1.0, 0.5, 90.0]),
              Spliced(first[3], second[3], 12.3), Shifted(first[4], 3.0),
              tail(chain(5, [1.0, 2.0, 3.0, 4.0, 30.0]), 2.5),    # shifted first, 4 splices
              tail(chain(6, [1.0, 4.0]), 6.0)]                    # only the second left
    rng = np.random.default_rng(7)
    times = []
    for curve in curves:
        inner = curve
        while isinstance(inner, Spliced):
            inner = inner.first
        low = 0.0 if isinstance(inner, Shifted) else -5.0   # it holds its point before 0
        t = rng.uniform(low, curve.arrival_s + 5.0, int(rng.integers(1, 400)))
        times.append(np.sort(np.concatenate([[max(low, -1.0), 0.0, curve.arrival_s], t])))
    times[1] = np.sort(np.concatenate([times[1], [2.0, 2.5, 3.0, 3.0]]))  # on the splits
    times[2] = np.sort(np.concatenate([times[2], [-0.9, -0.5, -0.1]]))  # after a split < 0
    times[3] = np.zeros(0)                       # a flight without samples
    bounds = np.concatenate([[0], np.cumsum([len(t) for t in times])])
    t_all = np.concatenate(times)
    assert _chains_flat(curves, t_all, bounds) is not None        # the one pass
    xy, velocity = motions_flat(curves, t_all, bounds)
    for curve, t, lo, hi in zip(curves, times, bounds[:-1], bounds[1:]):
        alone_xy, alone_velocity, _ = curve.kinematics(t)
        assert np.array_equal(_bits(xy[lo:hi]), _bits(alone_xy))
        assert np.array_equal(_bits(velocity[lo:hi]), _bits(alone_velocity))
    # what the one pass does not take: unsorted times, a shifted curve before 0, splits
    # that do not increase (the way round gives each curve's numbers all the same)
    assert _chains_flat(curves[:2], t_all[::-1][:bounds[2]], bounds[:3]) is None
    zigzag = chain(0, [5.0, 3.0, 8.0, 9.0])
    t = np.linspace(-1.0, zigzag.arrival_s + 1.0, 501)
    assert _chains_flat([zigzag], t, np.array([0, len(t)])) is None
    xy, velocity = motions_flat([zigzag], t, np.array([0, len(t)]))
    assert np.array_equal(xy, zigzag.kinematics(t)[0])
    assert np.array_equal(velocity, zigzag.kinematics(t)[1])
    before = np.array([-1.0, 0.0, 1.0])
    assert _chains_flat([curves[4]], before, np.array([0, 3])) is None
    xy, velocity = motions_flat([curves[4]], before, np.array([0, 3]))
    assert np.array_equal(xy, curves[4].kinematics(before)[0])
