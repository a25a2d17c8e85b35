"""The closed-loop probe's measures on received paths and flown tracks (no ROS graph needed)."""

import dataclasses
import math

from formation_planner_ros.core.model import STRIKE, Threat
from formation_planner_ros.evaluation.closed_loop_ros import _Timed, entry_proven, Short
import numpy as np
import pytest

SPEED_MPS = 15.0
RADIUS_M = 57.0          # the least turn radius at 15 m/s in paper scenario 1
PATH_DT_S = 0.5


def arc(t0: float) -> _Timed:
    """Return poses every PATH_DT_S [s] from ``t0`` of a circle at SPEED_MPS."""
    t = t0 + PATH_DT_S * np.arange(40)
    w = SPEED_MPS / RADIUS_M
    return _Timed(t, RADIUS_M * np.column_stack([np.sin(w * t), 1.0 - np.cos(w * t)]))


def straight(jump_at_s: float, jump_mps: float) -> _Timed:
    """Return poses every PATH_DT_S [s] of a line at SPEED_MPS, ``jump_mps`` faster after."""
    t = PATH_DT_S * np.arange(40)
    xy = np.column_stack([SPEED_MPS * t, np.zeros_like(t)])
    after = np.maximum(t - jump_at_s, 0.0)
    xy[:, 0] += jump_mps * after
    return _Timed(t, xy)


def test_two_samplings_of_one_curve_agree_on_the_velocity_where_linear_ones_do_not():
    """A new path sampled at other instants than the old one is no jump at the handover."""
    old, new = arc(0.0), arc(0.25)
    now = 6.3
    spline = float(np.hypot(*(new.velocity(now) - old.velocity(now))))
    linear = float(np.hypot(*(new.linear_velocity(now) - old.linear_velocity(now))))
    assert spline < 0.05
    assert linear > 0.5       # the chord effect: about the acceleration x half a path_dt
    true = SPEED_MPS * np.array([math.cos(now * SPEED_MPS / RADIUS_M),
                                 math.sin(now * SPEED_MPS / RADIUS_M)])
    assert np.hypot(*(old.velocity(now) - true)) < 0.05


def test_the_acceleration_a_path_asks_for_bounds_the_curve_and_shows_a_velocity_jump():
    """Second divided differences never exceed the curve's acceleration; a kink exceeds it."""
    centripetal = SPEED_MPS ** 2 / RADIUS_M
    smooth = arc(0.0).max_accel_mps2()
    assert smooth <= centripetal + 1e-9
    assert smooth == pytest.approx(centripetal, rel=0.01)
    assert straight(math.inf, 0.0).max_accel_mps2() == pytest.approx(0.0, abs=1e-9)
    for at_s in (5.0, 5.1, 5.25, 5.4):
        # a jump dv between two poses asks for at least dv / (2 path_dt)
        assert straight(at_s, 1.0).max_accel_mps2() >= 1.0 / (2.0 * PATH_DT_S) - 1e-9


def test_a_path_with_a_repeated_stamp_is_read_with_its_last_pose():
    """Two poses on one stamp (allowed in a Path) neither break the spline nor divide by 0."""
    t = np.array([0.0, 0.5, 1.0, 1.0, 1.5, 2.0])
    xy = np.column_stack([SPEED_MPS * t, np.zeros(6)])
    path = _Timed(t, xy)
    assert list(path.t) == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert path.max_accel_mps2() == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(path.velocity(0.7), [SPEED_MPS, 0.0], atol=1e-9)


@pytest.mark.parametrize('edge_m, proven', [(3.0, True), (12.0, True), (40.0, False)])
def test_an_entry_is_proven_unavoidable_only_where_braking_could_not_keep_out(edge_m, proven):
    """A drone flying on into a large zone: within 0.3 s of it, or short of braking room."""
    t = np.arange(0.0, 20.0, 0.1)
    track = np.column_stack([t, SPEED_MPS * t, np.zeros_like(t)])     # on at 15 m/s
    appear_s, radius = 5.0, 300.0
    edge_x = SPEED_MPS * appear_s + edge_m
    zone = Threat('strike/0', STRIKE, (edge_x + radius, 0.0), radius, appear_s)
    entry_s = float(t[track[:, 1] > edge_x][0])
    # braking from 15 m/s at 5 m/s^2 takes 22.5 m: 12 m short 0.3 s on is 7.5 m short
    assert entry_proven(track, entry_s, zone, [zone], 5.0) is proven
    # a pop-up elsewhere 0.5 s before the entry is a replan it is judged from too: 3 m short
    later = Threat('strike/1', STRIKE, (0.0, 500.0), 30.0, entry_s - 0.5)
    assert entry_proven(track, entry_s, zone, [zone, later], 5.0)
    too_late = dataclasses.replace(later, appear_s=entry_s - 0.2)   # its replan: after it
    assert entry_proven(track, entry_s, zone, [zone, too_late], 5.0) is proven


@pytest.mark.parametrize('path_distance_m, path_end_s, says', [
    (1500.0, 120.0, 'ends 1500 m from the goal'),
    (0.5, 230.0, 'after the mission ended'),
    (0.5, 150.0, 'did not follow it')])
def test_a_drone_short_of_its_goal_is_told_apart_by_its_last_path(path_distance_m, path_end_s,
                                                                  says):
    short = Short('uav3', 7, end_s=210.0, distance_m=1500.0, path_end_s=path_end_s,
                  path_distance_m=path_distance_m, paths=9, path_received_s=61.0)
    assert says in short.reason()
