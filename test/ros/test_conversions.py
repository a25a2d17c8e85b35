"""Tests of the message conversions (real ROS 2 message types, no node needed)."""

import math

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
from formation_planner_ros.core import load_scenario, plan
from formation_planner_ros.core.model import DETECTION, Pose2D, STRIKE, Threat
from formation_planner_ros.core.result import (
    Diagnostics, DronePlan, FAIL_NO_DIRECTION, Plan, STATUS_FAILED, STATUS_OK, Trajectory)
from formation_planner_ros.ros.conversions import (
    diagnostic_values, drone_plan_to_path, MessageError, ns_to_time, path_start_ns,
    path_to_arrays, plan_to_diagnostic_status, plan_to_paths, pose2d_to_pose_stamped,
    pose_to_pose2d, time_to_ns)
from formation_planner_ros.ros.threat_markers import (
    apply_marker_array, marker_ids, threat_to_marker, threats_to_marker_array)
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from visualization_msgs.msg import Marker, MarkerArray

FRAME = 'map'
SCENARIO1 = 'config/scenarios/paper_scenario1.yaml'


def _marker(ns=STRIKE, marker_id=1, x=100.0, y=200.0, diameter=60.0, action=Marker.ADD,
            frame=FRAME, marker_type=Marker.CYLINDER, scale_y=None):
    m = Marker()
    m.header.frame_id = frame
    m.ns = ns
    m.id = marker_id
    m.type = marker_type
    m.action = action
    m.pose.position.x = x
    m.pose.position.y = y
    m.pose.orientation.w = 1.0
    m.scale.x = diameter
    m.scale.y = diameter if scale_y is None else scale_y
    m.scale.z = 10.0
    return m


def _array(*markers):
    return MarkerArray(markers=list(markers))


def _straight_plan(start=(0.0, 0.0), goal=(100.0, 0.0), duration=10.0, drone='uav1'):
    knots_t = np.array([0.0, duration / 2.0, duration])
    knots_xy = np.array([start, np.add(start, goal) / 2.0, goal], dtype=float)
    spline = CubicSpline(knots_t, knots_xy, axis=0, bc_type='natural')
    traj = Trajectory(knots_t, knots_xy, spline)
    length = float(np.hypot(*np.subtract(goal, start)))
    return DronePlan(id=drone, waypoints=knots_xy, trajectory=traj, length_m=length,
                     exposure_m=0.0, cost=length)


# ------------------------------------------------------------------------ threats

def test_full_set_round_trip_gives_the_same_threats():
    threats = [Threat('T1', STRIKE, (429.32, 1316.68), 122.62),
               Threat('T2', STRIKE, (948.22, 781.19), 121.13),
               Threat('radar', DETECTION, (500.0, 500.0), 80.0)]
    msg = threats_to_marker_array(threats, FRAME)
    assert msg.markers[0].action == Marker.DELETEALL
    assert [m.action for m in msg.markers[1:]] == [Marker.ADD] * 3
    old = {'strike/99': Threat('strike/99', STRIKE, (0.0, 0.0), 5.0)}
    result, rejected = apply_marker_array(old, msg, FRAME)
    assert rejected == []
    assert sorted(result) == ['detection/0', 'strike/1', 'strike/2']
    by_center = {t.center: t for t in result.values()}
    for threat in threats:
        got = by_center[threat.center]
        assert got.kind == threat.kind
        assert got.radius == pytest.approx(threat.radius)


def test_add_moves_delete_removes_deleteall_clears():
    threats, rejected = apply_marker_array({}, _array(_marker(marker_id=1),
                                                      _marker(marker_id=2, x=5.0)), FRAME)
    assert sorted(threats) == ['strike/1', 'strike/2'] and not rejected
    moved, _ = apply_marker_array(threats, _array(_marker(marker_id=1, x=900.0)), FRAME)
    assert moved['strike/1'].center == (900.0, 200.0)
    assert threats['strike/1'].center == (100.0, 200.0), 'the input dict must not change'
    deleted, _ = apply_marker_array(moved, _array(_marker(marker_id=2, action=Marker.DELETE)),
                                    FRAME)
    assert sorted(deleted) == ['strike/1']
    clear = Marker()
    clear.action = Marker.DELETEALL
    cleared, _ = apply_marker_array(deleted, _array(clear, _marker(ns=DETECTION, marker_id=1)),
                                    FRAME)
    assert sorted(cleared) == ['detection/1']


def test_same_id_in_both_namespaces_are_two_threats():
    threats, _ = apply_marker_array({}, _array(_marker(STRIKE, 3), _marker(DETECTION, 3)), FRAME)
    assert threats['strike/3'].kind == STRIKE and threats['detection/3'].kind == DETECTION


@pytest.mark.parametrize('bad, words', [
    ({'x': math.nan}, 'not finite'),
    ({'y': math.inf}, 'not finite'),
    ({'diameter': math.inf}, 'not finite'),
    ({'diameter': 0.0}, '> 0'),
    ({'diameter': -4.0}, '> 0'),
    ({'scale_y': 80.0}, 'differ'),
    ({'ns': 'missile'}, 'unknown ns'),
    ({'marker_type': Marker.SPHERE}, 'not CYLINDER'),
    ({'frame': 'odom'}, "frame 'odom'"),
    ({'frame': ''}, "frame ''"),
    ({'action': 7}, 'unknown action'),
])
def test_bad_marker_is_rejected_with_reason_and_others_apply(bad, words):
    good = _marker(marker_id=1)
    broken = _marker(marker_id=2, **bad)
    threats, rejected = apply_marker_array({}, _array(good, broken), FRAME)
    assert sorted(threats) == ['strike/1']
    assert len(rejected) == 1
    assert rejected[0].marker_id == 2
    assert words in rejected[0].reason
    assert words in str(rejected[0])


def test_duplicate_id_in_one_array_is_reported_and_last_wins():
    threats, rejected = apply_marker_array(
        {}, _array(_marker(marker_id=4, x=1.0), _marker(marker_id=4, x=2.0)), FRAME)
    assert threats['strike/4'].center == (2.0, 200.0)
    assert len(rejected) == 1 and 'duplicate' in rejected[0].reason


def test_marker_ids_keep_numbers_and_are_unique_per_namespace():
    threats = [Threat('t3', STRIKE, (0.0, 0.0), 1.0), Threat('strike/3', STRIKE, (1.0, 0.0), 1.0),
               Threat('x', STRIKE, (2.0, 0.0), 1.0), Threat('t3', DETECTION, (3.0, 0.0), 1.0)]
    ids = marker_ids(threats[:3])
    assert ids['strike/3'] == (STRIKE, 3)
    assert len(set(ids.values())) == 3
    assert marker_ids(threats[3:])['t3'] == (DETECTION, 3)


def test_threat_marker_is_an_rviz_cylinder():
    m = threat_to_marker(Threat('a', STRIKE, (1.0, 2.0), 3.0), 5, FRAME)
    assert (m.type, m.action, m.ns, m.id) == (Marker.CYLINDER, Marker.ADD, STRIKE, 5)
    assert (m.scale.x, m.scale.y) == (6.0, 6.0) and m.scale.z > 0.0
    assert m.color.a > 0.0 and m.pose.orientation.w == 1.0


# -------------------------------------------------------------------------- poses

@pytest.mark.parametrize('yaw', [0.0, 0.3, math.pi / 2, 3.0, -3.0, -0.7])
def test_pose_round_trip_keeps_position_and_yaw(yaw):
    msg = pose2d_to_pose_stamped(Pose2D(12.5, -3.0, yaw), FRAME)
    pose = pose_to_pose2d(msg, FRAME)
    assert (pose.x, pose.y) == (12.5, -3.0)
    assert math.isclose(math.remainder(pose.heading_rad - yaw, 2 * math.pi), 0.0,
                        abs_tol=1e-12)


def test_pose_yaw_of_unnormalised_quaternion():
    msg = PoseStamped()
    msg.header.frame_id = FRAME
    msg.pose.orientation.z = 2.0
    msg.pose.orientation.w = 2.0
    assert pose_to_pose2d(msg, FRAME).heading_rad == pytest.approx(math.pi / 2)


@pytest.mark.parametrize('field, value, words', [
    ('w', 0.0, 'zero quaternion'),
    ('w', math.nan, 'not finite'),
    ('x_pos', math.nan, 'position'),
    ('frame', 'odom', 'planning frame'),
])
def test_bad_pose_is_rejected_with_reason(field, value, words):
    msg = PoseStamped()
    msg.header.frame_id = FRAME
    msg.pose.orientation.w = 1.0
    if field == 'w':
        msg.pose.orientation.w = value
    elif field == 'x_pos':
        msg.pose.position.x = value
    else:
        msg.header.frame_id = value
    with pytest.raises(MessageError, match=words):
        pose_to_pose2d(msg, FRAME)


# -------------------------------------------------------------------------- paths

def test_time_conversion_round_trip():
    assert time_to_ns(ns_to_time(12_345_678_901)) == 12_345_678_901
    assert ns_to_time(1_500_000_000) == Time(sec=1, nanosec=500_000_000)


def test_straight_path_is_sampled_stamped_and_oriented():
    stamp = Time(sec=100, nanosec=250_000_000)
    path = drone_plan_to_path(_straight_plan(duration=10.0), FRAME, stamp, 0.5)
    assert path.header.frame_id == FRAME and path.header.stamp == stamp
    assert len(path.poses) == 21
    for i, pose in enumerate(path.poses):
        assert time_to_ns(pose.header.stamp) == time_to_ns(stamp) + i * 500_000_000
        assert pose.header.frame_id == FRAME
        q = pose.pose.orientation
        assert abs(q.z) < 1e-9 and q.w == pytest.approx(1.0), 'heading +x'
    last = path.poses[-1].pose.position
    assert (last.x, last.y) == (100.0, 0.0)


def test_path_orientation_follows_the_direction_of_travel():
    knots_t = np.array([0.0, 5.0, 10.0])
    knots_xy = np.array([[0.0, 0.0], [50.0, 0.0], [50.0, 50.0]])
    traj = Trajectory(knots_t, knots_xy, CubicSpline(knots_t, knots_xy, axis=0))
    dp = DronePlan('uav1', knots_xy, traj, 100.0, 0.0, 100.0)
    path = drone_plan_to_path(dp, FRAME, Time(), 0.25)
    t, xy, yaw = path_to_arrays(path)
    v = traj.velocity(t)
    moving = np.hypot(v[:, 0], v[:, 1]) > 1e-6
    expected = np.arctan2(v[:, 1], v[:, 0])
    assert np.allclose(np.remainder(yaw - expected + np.pi, 2 * np.pi)[moving] - np.pi, 0.0,
                       atol=1e-9)


def test_path_to_arrays_round_trip():
    stamp = Time(sec=7, nanosec=0)
    dp = _straight_plan(goal=(30.0, 40.0), duration=5.0)
    path = drone_plan_to_path(dp, FRAME, stamp, 0.5)
    t, xy, yaw = path_to_arrays(path)
    ref_t, ref_xy = dp.trajectory.sample(0.5)
    assert np.allclose(t, ref_t, atol=1e-9)
    assert np.allclose(xy, ref_xy)
    assert np.allclose(yaw, math.atan2(40.0, 30.0))
    assert path_start_ns(path) == 7_000_000_000


def test_bad_paths_are_rejected():
    with pytest.raises(MessageError, match='no poses'):
        path_to_arrays(Path())
    path = drone_plan_to_path(_straight_plan(), FRAME, Time(sec=5), 1.0)
    path.poses[3].header.stamp = Time(sec=1)
    with pytest.raises(MessageError, match='back in time'):
        path_to_arrays(path)
    path = drone_plan_to_path(_straight_plan(), FRAME, Time(sec=5), 1.0)
    path.poses[2].pose.orientation.w = 0.0
    path.poses[2].pose.orientation.z = 0.0
    with pytest.raises(MessageError, match='pose 2: orientation is a zero quaternion'):
        path_to_arrays(path)


def test_bad_path_dt_is_refused():
    with pytest.raises(ValueError, match='path_dt'):
        drone_plan_to_path(_straight_plan(), FRAME, Time(), 0.0)


def test_real_plan_of_scenario1_becomes_one_path_per_drone_ending_at_goals():
    scenario = load_scenario(SCENARIO1)
    result = plan(scenario, seed=1)
    assert result.ok, result.failure
    stamp = Time(sec=3)
    paths = plan_to_paths(result, FRAME, stamp, 0.5)
    assert sorted(paths) == sorted(d.id for d in scenario.drones)
    for drone in scenario.drones:
        path = paths[drone.id]
        assert path.header.stamp == stamp
        end = path.poses[-1].pose.position
        assert (end.x, end.y) == pytest.approx(drone.goal)
        t, xy, _ = path_to_arrays(path)
        assert np.allclose(xy, result.drone(drone.id).trajectory(t), atol=1e-9)


# -------------------------------------------------------------------- diagnostics

def test_diagnostics_of_ok_and_failed_plans():
    dp = _straight_plan()
    ok = Plan('s', STATUS_OK, 0, 0.25, drones=(dp,), method='guided',
              diagnostics=Diagnostics(nodes=7, min_separation_m=12.0,
                                      min_strike_clearance_m=4.5))
    status = plan_to_diagnostic_status(ok, 'replanner: plan', 'replanner', {'trigger': 'x'})
    values = diagnostic_values(status)
    assert status.level == DiagnosticStatus.OK
    assert values['nodes'] == '7' and values['min_strike_clearance_m'] == '4.5'
    assert values['planning_time_s'] == '0.25' and values['exposure_m/uav1'] == '0'
    assert values['trigger'] == 'x'
    failed = Plan('s', STATUS_FAILED, 0, 0.1, failure='uav3: no feasible direction at node 7',
                  failure_code=FAIL_NO_DIRECTION)
    status = plan_to_diagnostic_status(failed, 'replanner: plan')
    assert status.level == DiagnosticStatus.ERROR
    assert 'uav3: no feasible direction at node 7' in status.message
    assert diagnostic_values(status)['failure_code'] == FAIL_NO_DIRECTION


def test_diagnostics_of_a_safe_plan_with_warnings_is_warn():
    dp = _straight_plan()
    warned = Plan('s', STATUS_OK, 0, 0.2, drones=(dp,), method='guided',
                  warnings=('uav1 started inside strike zone t2: leaving it first',))
    status = plan_to_diagnostic_status(warned, 'replanner: plan')
    assert status.level == DiagnosticStatus.WARN
    assert 'uav1 started inside strike zone t2' in status.message
    assert 'uav1 started inside' in diagnostic_values(status)['warnings']


def test_diagnostics_of_a_plan_that_holds_short_of_a_goal_is_error():
    dp = _straight_plan()
    held = Plan('s', STATUS_OK, 0, 0.2, drones=(dp,), method='guided', relaxed=('goal',),
                held=(dp.id,), warnings=(f'{dp.id}: no safe plan reaches its goal; it brakes '
                                         'to a stop at (1.0, 2.0) outside every strike zone '
                                         'and holds there',))
    status = plan_to_diagnostic_status(held, 'replanner: plan')
    assert status.level == DiagnosticStatus.ERROR
    assert f'{dp.id} stop short of their goals' in status.message
    assert diagnostic_values(status)['held'] == dp.id


def test_an_array_with_a_rejected_marker_never_removes_threats():
    """The typo case: DELETEALL + one CYLINDER with ns 'threat' keeps the previous set."""
    old, _ = apply_marker_array({}, _array(_marker(marker_id=1), _marker(marker_id=2)), FRAME)
    clear = Marker()
    clear.header.frame_id = FRAME
    clear.action = Marker.DELETEALL
    typo = _marker(ns='threat', marker_id=3)
    new = _marker(marker_id=4, x=700.0)
    gone = _marker(marker_id=1, action=Marker.DELETE)
    threats, rejected = apply_marker_array(old, _array(clear, typo, new, gone), FRAME)
    assert sorted(threats) == ['strike/1', 'strike/2', 'strike/4']   # kept, kept, added
    reasons = [r.reason for r in rejected]
    assert any("unknown ns 'threat'; did you mean 'strike'?" in r for r in reasons), reasons
    assert any(r.startswith('DELETEALL not applied') for r in reasons), reasons
    assert any(r.startswith('DELETE not applied') for r in reasons), reasons
    # the same array without the typo applies in full
    threats, rejected = apply_marker_array(old, _array(clear, new), FRAME)
    assert sorted(threats) == ['strike/4'] and rejected == []
