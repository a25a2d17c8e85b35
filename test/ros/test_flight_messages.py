"""Tests of the Paths the replanner publishes: every drone's flight, sampled together."""

from formation_planner_ros.core.curves import (
    sample_times, Spliced, Straight, travel_directions)
from formation_planner_ros.core.planner import plan
from formation_planner_ros.evaluation.scenarios import formation_scenario
from formation_planner_ros.ros.flight_messages import flights_to_path_bytes
from formation_planner_ros.ros.path_wire import (
    decode_path, direction_quaternions, encode_path)
from nav_msgs.msg import Path
import numpy as np
import pytest
from rclpy.serialization import deserialize_message

NOW_NS = 1_700_000_000_123_456_789


def _one_flight(curve, from_s: float, dt: float, altitude: float) -> bytes:
    """Return the Path bytes of one flight, sampled on its own (the reference)."""
    end = curve.arrival_s
    t = from_s + sample_times(end - from_s, dt) if end > from_s else np.array([end])
    xy = np.asarray(curve(t), dtype=float)
    xy[-1] = curve.end_xy
    stamps = NOW_NS + np.round((t - from_s) * 1e9).astype(np.int64)
    xyz = np.column_stack([xy, np.full(len(xy), altitude)])
    direction = travel_directions(curve, t, xy)
    if end <= from_s:               # ended: it faces the way it arrived, its last dt told
        t_end = np.array([max(end - dt, 0.0), end])
        direction = travel_directions(curve, t_end, curve(t_end))[1:]
    return encode_path('map', int(stamps[0]), stamps, xyz, direction_quaternions(direction))


@pytest.fixture(scope='module')
def flights():
    """Return the flights of a 16-drone plan, some spliced onto another plan's."""
    plans = [plan(formation_scenario(16, 8, seed), seed=seed) for seed in (0, 1)]
    assert all(p.ok for p in plans)
    first, second = ([d.trajectory for d in p.drones] for p in plans)
    flights = {f'uav{k}': c for k, c in enumerate(first[:8])}
    flights.update({f'uav{8 + k}': Spliced(a, b, 20.0)
                    for k, (a, b) in enumerate(zip(first[8:], second[8:]))})
    return flights


@pytest.mark.parametrize('from_s', [-3.0, 0.0, 41.7, 1e4])
def test_all_flights_together_are_the_paths_of_each_flight_alone(flights, from_s):
    altitudes = {d: 10.0 + k for k, d in enumerate(flights)}
    paths = flights_to_path_bytes(flights, NOW_NS, from_s, 'map', 0.5, altitudes)
    assert list(paths) == list(flights)
    for d, data in paths.items():
        assert data == _one_flight(flights[d], from_s, 0.5, altitudes[d])
        path = decode_path(data)
        end = flights[d].arrival_s
        first = NOW_NS if end > from_s else NOW_NS + round((end - from_s) * 1e9)
        assert path.stamp_ns == path.pose_stamp_ns[0] == first
        assert np.array_equal(path.xyz[-1, :2], flights[d].end_xy)
        assert np.all(path.xyz[:, 2] == altitudes[d])
        message = deserialize_message(data, Path)        # rclpy reads the same
        assert len(message.poses) == len(path.pose_stamp_ns)


def test_an_ended_or_waiting_flight_faces_the_way_it_flies():
    """Not east (yaw 0): the one pose of an arrived drone, the poses before a first move."""
    north = Straight(np.zeros(2), np.array([0.0, 10.0]), 10.0)
    waits = Spliced(Straight(np.zeros(2), np.zeros(2), 5.0), north, 5.0)
    for from_s, curve, poses in ((15.0, north, 1), (0.0, waits, 31)):
        path = decode_path(flights_to_path_bytes({'d': curve}, NOW_NS, from_s, 'map', 0.5)['d'])
        assert len(path.pose_stamp_ns) == poses
        x, y, z, w = path.quat_xyzw.T
        np.testing.assert_allclose(np.degrees(2.0 * np.arctan2(z, w)), 90.0, atol=1e-9)


def test_no_flights_are_no_paths():
    assert flights_to_path_bytes({}, NOW_NS, 0.0, 'map', 0.5) == {}


def test_a_bad_sample_period_is_named(flights):
    with pytest.raises(ValueError, match='path_dt'):
        flights_to_path_bytes(flights, NOW_NS, 0.0, 'map', 0.0)
