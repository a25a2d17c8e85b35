"""
Reliability of the replanner node: bad input, impossible situations, bad parameters.

Everything goes through the running node over real rclpy and DDS: the probe
publishes the bad message (or sets the parameter, or the injected planner
misbehaves) and the test checks what a user sees: a WARN or ERROR status on
``/diagnostics`` that names the problem, no new path (or, where the input
is fine again, a new one), the last good state kept, and a node that still
answers ``~/replan``. Planner faults, restarts and stale poses:
``test_faults.py``.
"""

import dataclasses
import math
import os
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticStatus
from formation_planner_ros import core
from formation_planner_ros.core.model import Pose2D, STRIKE, Threat
from formation_planner_ros.core.result import Trajectory
from formation_planner_ros.core.scenario import scenario_from_dict
from formation_planner_ros.evaluation.rig import (
    FAR, GOALS, min_distance, ON_PATH, polyline_clearance, Rig, stamp, STARTS, TIMEOUT_S)
from formation_planner_ros.evaluation.ros_harness import params_file_args, spin_until
from formation_planner_ros.ros.conversions import (
    diagnostic_values, path_to_arrays, pose2d_to_pose_stamped)
from formation_planner_ros.ros.replanner import DIAG_INPUT, DIAG_PLAN
from formation_planner_ros.ros.threat_markers import threat_to_marker, threats_to_marker_array
from formation_planner_ros.safety import safety_gate
from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from scipy.interpolate import CubicSpline
from visualization_msgs.msg import Marker, MarkerArray


def _marker(threat=ON_PATH, **changes) -> Marker:
    marker = threat_to_marker(threat, int(threat.id.split('/')[1]), 'map')
    for name, value in changes.items():
        if name == 'x':
            marker.pose.position.x = value
        elif name == 'diameter':
            marker.scale.x = marker.scale.y = value
        elif name == 'frame':
            marker.header.frame_id = value
        else:
            setattr(marker, name, value)
    return marker


def _pose(x=500.0, y=500.0, frame='map', w=None) -> PoseStamped:
    msg = pose2d_to_pose_stamped(Pose2D(x, y, 0.5), 'map')
    msg.header.frame_id = frame
    if w is not None:
        msg.pose.orientation.z = 0.0
        msg.pose.orientation.w = w
    return msg


# --------------------------------------------------------------------- bad messages

@pytest.fixture(scope='class')
def shared_rig():
    """Yield one running replanner for every bad-message case (own context)."""
    context = Context()
    rclpy.init(context=context)
    try:
        with Rig(context) as rig:
            yield rig
    finally:
        rclpy.try_shutdown(context=context)


#: (case, category, what to publish, words the WARN must contain)
THREAT_CASES = [
    ('nan-centre', [_marker(x=math.nan)], 'centre (nan'),
    ('inf-size', [_marker(diameter=math.inf)], 'is not finite'),
    ('radius-not-positive', [_marker(diameter=0.0), _marker(FAR, diameter=-60.0)],
     'must be > 0 m'),
    ('unknown-ns', [_marker(ns='missile')], "unknown ns 'missile'"),
    ('unknown-type', [_marker(type=Marker.SPHERE)], 'not CYLINDER'),
    ('other-frame', [_marker(frame='odom')],
     "frame 'odom' is not the planning frame 'map'"),
    ('huge-array', 'huge', 'more than the max_threats=200'),
]


POSE_CASES = [
    ('pose', 'nan-position', _pose(x=math.nan), '/uav2/pose: position (nan'),
    ('pose', 'zero-quaternion', _pose(w=0.0), '/uav2/pose: orientation is a zero quaternion'),
    ('pose', 'nan-quaternion', _pose(w=math.nan), 'is not finite'),
    ('pose', 'other-frame', _pose(frame='odom'), "frame 'odom' is not the planning frame"),
    ('goal', 'nan-goal', _pose(y=math.inf), '/uav2/goal: position'),
    ('goal', 'other-frame-goal', _pose(frame='base_link'), "frame 'base_link'"),
]


class TestBadMessages:
    """Bad messages published to one running replanner (torn down after the class)."""

    @pytest.mark.parametrize('case, markers, words', THREAT_CASES,
                             ids=[c[0] for c in THREAT_CASES])
    def test_bad_threat_message_is_reported_and_the_state_kept(self, shared_rig, case,
                                                               markers, words):
        rig = shared_rig
        published = rig.settle()
        before = rig.replanner.threats
        mark = rig.mark()
        if markers == 'huge':
            threats = [Threat(f'strike/{k}', STRIKE, (10.0 * (k % 100), 10.0 * (k // 100)), 2.0)
                       for k in range(10_000)]
            rig.threat_pub.publish(threats_to_marker_array(threats, 'map'))
            # the node stays responsive: a service call right after it is answered
            response = rig.replan(timeout_s=10.0)
            assert response.success, response.message
            published += 1
        else:
            clear = Marker(action=Marker.DELETEALL)
            # a full set in which a known threat's marker is corrupt: it keeps its state
            kept = [threat_to_marker(t, int(t.id.split('/')[1]), 'map') for t in before.values()]
            rig.threat_pub.publish(MarkerArray(markers=[clear] + kept + markers))
        status = rig.wait_status(f'{DIAG_INPUT} threats', mark, lambda s: words in s.message)
        assert status.level == DiagnosticStatus.WARN, status
        rig.spin(0.3)
        assert rig.replanner.threats == before, 'a bad marker changed the threat set'
        assert rig.publications() == published, 'a bad message caused a replan'
        # a later good message still works
        good = {**before, FAR.id: dataclasses.replace(FAR, radius=FAR.radius + len(case))}
        rig.publish_threats(list(good.values()))
        rig.wait_paths(published + 1)
        assert rig.replanner.threats == good

    def test_a_corrupt_marker_of_a_known_threat_keeps_that_threat(self, shared_rig):
        rig = shared_rig
        count = rig.settle()
        rig.publish_threats([ON_PATH, FAR])
        assert spin_until(rig.executor, lambda: ON_PATH.id in rig.replanner.threats, TIMEOUT_S)
        published = rig.wait_paths(count + 1)
        mark = rig.mark()
        # the full set again, but ON_PATH's marker has a NaN centre
        rig.threat_pub.publish(MarkerArray(markers=[
            Marker(action=Marker.DELETEALL), _marker(x=math.nan), _marker(FAR)]))
        status = rig.wait_status(f'{DIAG_INPUT} threats', mark,
                                 lambda s: 'keeps its last valid state' in s.message)
        assert status.level == DiagnosticStatus.WARN
        rig.spin(0.3)
        assert rig.replanner.threats == {ON_PATH.id: ON_PATH, FAR.id: FAR}
        for drone, path in published.items():
            assert min_distance(path, ON_PATH.center) >= ON_PATH.radius, drone

    def test_a_typo_in_a_full_set_keeps_the_previous_threats_and_applies_the_valid_adds(
            self, shared_rig):
        rig = shared_rig
        rig.publish_threats([ON_PATH, FAR])
        assert spin_until(rig.executor, lambda: rig.replanner.threats == {
            ON_PATH.id: ON_PATH, FAR.id: FAR}, TIMEOUT_S)
        count = rig.settle()
        mark = rig.mark()
        # a full set (DELETEALL first) in which one zone has ns 'threat' (for 'strike')
        # and a new zone on the formation's way is valid
        typo = Threat('strike/6', STRIKE, (1900.0, 1000.0), 40.0)
        new = Threat('strike/5', STRIKE, (1165.0, 1325.0), 60.0)
        rig.threat_pub.publish(MarkerArray(markers=[
            Marker(action=Marker.DELETEALL), _marker(typo, ns='threat'), _marker(ON_PATH),
            _marker(new)]))
        status = rig.wait_status(f'{DIAG_INPUT} threats', mark,
                                 lambda s: 'DELETEALL not applied' in s.message)
        assert status.level == DiagnosticStatus.WARN
        assert "unknown ns 'threat'; did you mean 'strike'?" in status.message, status.message
        # the previous threats stay (FAR was not in the array) and the valid ADD applies
        expected = {ON_PATH.id: ON_PATH, FAR.id: FAR, new.id: new}
        assert spin_until(rig.executor, lambda: rig.replanner.threats == expected, TIMEOUT_S)
        rig.wait_paths(count + 1)
        rig.settle()
        plan = rig.wait_status(DIAG_PLAN, mark, lambda s: diagnostic_values(s)['threats'] == '3')
        assert plan.level != DiagnosticStatus.ERROR, plan.message
        paths = {d: c.last for d, c in rig.paths.items()}
        for drone, path in paths.items():
            _, xy, _ = path_to_arrays(path)
            for zone in expected.values():
                assert polyline_clearance(xy, zone.center, zone.radius) >= 0.0, (drone, zone)
        assert min(polyline_clearance(path_to_arrays(p)[1], new.center, new.radius)
                   for p in paths.values()) < 100.0, 'the new zone is on the way'

    def test_duplicate_ids_are_reported_and_the_later_marker_is_used(self, shared_rig):
        rig = shared_rig
        before = rig.replanner.threats
        mark = rig.mark()
        first = Threat('strike/77', STRIKE, (1900.0, 400.0), 20.0)
        later = Threat('strike/77', STRIKE, (1900.0, 500.0), 20.0)
        rig.threat_pub.publish(MarkerArray(markers=[_marker(first), _marker(later)]))
        status = rig.wait_status(f'{DIAG_INPUT} threats', mark,
                                 lambda s: "'strike'/77: duplicate id" in s.message)
        assert status.level == DiagnosticStatus.WARN
        assert spin_until(rig.executor,
                          lambda: rig.replanner.threats == {**before, later.id: later}, TIMEOUT_S)

    @pytest.mark.parametrize('topic, case, msg, words', POSE_CASES,
                             ids=[c[1] for c in POSE_CASES])
    def test_bad_pose_or_goal_is_reported_and_the_last_one_kept(self, shared_rig, topic, case,
                                                                msg, words):
        rig = shared_rig
        good = (300.0 + len(case), 320.0) if topic == 'pose' else (1650.0, 1700.0 + len(case))
        pubs = rig.pose_pubs if topic == 'pose' else rig.goal_pubs
        state = (lambda: rig.replanner.poses.get('uav2')) if topic == 'pose' else (
            lambda: rig.replanner.goals.get('uav2'))
        count = rig.settle()
        pubs['uav2'].publish(_pose(*good))

        def arrived():
            value = state()
            return value is not None and (
                value[1] == good[1] if topic == 'goal' else value.x == good[0])

        assert spin_until(rig.executor, arrived, TIMEOUT_S)
        before = state()
        # a new goal replans once; a pose of a drone with a start does not
        rig.wait_paths(count + (topic == 'goal'))
        count = rig.settle()
        published = {d: c.last for d, c in rig.paths.items()}
        mark = rig.mark()
        pubs['uav2'].publish(msg)
        category = 'poses' if topic == 'pose' else 'goals'
        status = rig.wait_status(f'{DIAG_INPUT} {category}', mark, lambda s: words in s.message)
        assert status.level == DiagnosticStatus.WARN
        rig.spin(0.3)
        assert state() == before
        assert rig.publications() == count
        assert {d: stamp(p) for d, p in published.items()} == {
            d: stamp(c.last) for d, c in rig.paths.items()}

    def test_an_unexpected_error_in_a_callback_is_reported_not_raised(self, shared_rig):
        rig = shared_rig
        mark = rig.mark()
        guarded = rig.replanner._guarded('threats', lambda msg: 1 / 0)
        assert guarded(MarkerArray()) is None   # an escaping exception would end spin()
        status = rig.wait_status(f'{DIAG_INPUT} threats', mark,
                                 lambda s: 'ZeroDivisionError' in s.message)
        assert status.level == DiagnosticStatus.WARN
        assert rig.replan().success

    def test_poses_of_an_unknown_drone_reach_no_subscription_and_change_nothing(self,
                                                                                shared_rig):
        rig = shared_rig
        topics: set = set()

        def subscribed() -> bool:      # the graph cache answers once it has seen the node
            topics.update(name for name, _ in
                          rig.replanner.get_subscriber_names_and_types_by_node('replanner', '/'))
            return '/uav1/pose' in topics
        assert spin_until(rig.executor, subscribed, TIMEOUT_S), topics
        assert '/uav1/goal' in topics
        assert not any(t.startswith('/uav9') for t in topics), topics
        pub = rig.probe.create_publisher(PoseStamped, '/uav9/pose', 10)
        count = rig.settle()     # a replan of the previous test may still be in flight
        poses = rig.replanner.poses
        for _ in range(5):
            pub.publish(_pose())
            rig.spin(0.05)
        assert rig.probe.count_subscribers('/uav9/pose') == 0
        assert rig.replanner.poses == poses and rig.publications() == count
        rig.probe.destroy_publisher(pub)


# -------------------------------------------------------------- impossible situations

def test_goal_inside_a_strike_zone_is_an_error_and_the_last_plan_stays(rig):
    rig.publish_threats([FAR])
    first = rig.wait_paths(2)
    mark = rig.mark()
    rig.publish_goal('uav3', FAR.center[0] + 5.0, FAR.center[1])
    status = rig.wait_status(DIAG_PLAN, mark, lambda s: s.level == DiagnosticStatus.ERROR)
    values = diagnostic_values(status)
    assert 'uav3: goal (' in status.message and "'strike/900'" in status.message
    assert values['failure_code'] == 'input' and values['last_plan_kept'] == 'True'
    rig.expect_plan_kept(first, 2)
    rig.publish_goal('uav3', *GOALS['uav3'])
    rig.wait_paths(3)


def test_goal_beyond_the_path_length_limit_is_an_error(rig):
    first = rig.wait_paths(1)
    mark = rig.mark()
    (result,) = rig.set_parameters(Parameter('max_path_length_m', value=1000.0))
    assert result.successful, result.reason
    status = rig.wait_status(DIAG_PLAN, mark, lambda s: s.level == DiagnosticStatus.ERROR)
    assert diagnostic_values(status)['failure_code'] == 'path_length', status.message
    rig.expect_plan_kept(first, 1)


def test_drones_closer_than_d_min_at_replan_time_is_an_error(rig):
    first = rig.wait_paths(1)
    for drone, (x, y) in STARTS.items():
        rig.publish_pose(drone, x + 200.0, y + 200.0)
    rig.publish_pose('uav2', 350.0 + 3.0, 300.0)   # 3 m from uav1 at (350, 300)
    assert spin_until(rig.executor, lambda: len(rig.replanner.poses) == 4
                      and rig.replanner.poses['uav2'].x == 353.0, TIMEOUT_S)
    mark = rig.mark()
    response = rig.replan()
    assert not response.success
    assert 'closer than min_separation_m (d_min)' in response.message, response.message
    status = rig.wait_status(DIAG_PLAN, mark)
    assert status.level == DiagnosticStatus.ERROR and 'uav1 and uav2' in status.message
    rig.expect_plan_kept(first, 1)


def test_the_gate_refuses_a_way_out_that_goes_back_in_or_through_another_zone():
    start_zone = Threat('a', STRIKE, (100.0, 100.0), 40.0)
    scenario = scenario_from_dict({
        'name': 'gate', 'horizon_s': 100.0, 'min_separation_m': 10.0,
        'max_turn_rad': 1.0, 'drones': [{'id': 'd', 'start': [0.0, 0.0],
                                         'goal': [1000.0, 1000.0]}]}, 'gate')
    poses = {'d': Pose2D(110.0, 100.0, 0.0)}
    caught = dataclasses.replace(scenario, threats=(start_zone,))
    plan = core.plan(caught, poses=poses)
    assert plan.ok and plan.warnings
    assert safety_gate(plan, caught, poses, 100.0)[0] == []
    # a zone on the way (the planner did not know it): refused
    other = Threat('b', STRIKE, (550.0, 550.0), 60.0)
    violations, _ = safety_gate(plan, dataclasses.replace(caught, threats=(start_zone, other)),
                                poses, 100.0)
    assert any('strike zone b' in v for v in violations), violations
    # a way out that goes back into the start zone (from rest, as the pose says, and within
    # the speed and acceleration limits, so that only the re-entry is wrong): refused
    t = np.array([0.0, 20.0, 40.0, 60.0, 150.0])
    xy = np.array([[110.0, 100.0], [200.0, 100.0], [100.0, 110.0], [100.0, 300.0],
                   [1000.0, 1000.0]])
    trajectory = Trajectory(t, xy, CubicSpline(t, xy, bc_type=((1, np.zeros(2)), 'not-a-knot')))
    _, samples = trajectory.sample(0.1)
    length = float(np.sum(np.hypot(*np.diff(samples, axis=0).T)))
    back = dataclasses.replace(plan, drones=(dataclasses.replace(
        plan.drones[0], trajectory=trajectory, waypoints=xy, length_m=length),))
    violations, _ = safety_gate(back, caught, poses, 200.0)
    assert violations == ['d is inside strike zone a again after leaving it'], violations


# ----------------------------------------------------------------------- parameters

def test_bad_parameter_sets_are_rejected_with_the_reason(rig):
    cases = [
        ([Parameter('goals', value=[1600.0, 1850.0] * 2 + [1550.0, 1900.0, 1450.0, 1900.0])],
         'goals: uav1 and uav2: goals 0.00 m apart, closer than min_separation_m (d_min) 10 m'),
        ([Parameter('goals', value=[2600.0, 1850.0, 1600.0, 1750.0, 1550.0, 1900.0,
                                    1450.0, 1900.0])], 'goals: uav1: goal (2600, 1850) is '
         'outside the bounds'),
        ([Parameter('watchdog_timeout_s', value=1.0)],
         'watchdog_timeout_s=1.0 must be > plan_timeout_s=2.0'),
        ([Parameter('min_horizon_s', value=200.0)], 'min_horizon_s=200.0 must be <= horizon_s'),
        ([Parameter('max_threats', value=0)], 'max_threats'),
        ([Parameter('max_threats', value=501)], 'max_threats'),
        ([Parameter('plan_timeout_s', value=-1.0)], 'plan_timeout_s'),
        ([Parameter('pose_timeout_s', value=math.nan)], 'pose_timeout_s'),
    ]
    for params, words in cases:
        results = rig.set_parameters(*params)
        assert not results[0].successful, params
        assert words in results[0].reason, results[0].reason
    assert rig.replanner.settings.max_threats == 200
    # a good value takes effect: max_threats=3 rejects a 4-threat set whole
    (result,) = rig.set_parameters(Parameter('max_threats', value=3))
    assert result.successful, result.reason
    mark = rig.mark()
    rig.publish_threats([dataclasses.replace(FAR, id=f'strike/{k}', center=(1900.0, 100.0 * k))
                         for k in range(1, 5)])
    status = rig.wait_status(f'{DIAG_INPUT} threats', mark)
    assert 'gives 4 threats: more than max_threats=3' in status.message
    assert rig.replanner.threats == {}


def _replanner_exit(*args):
    script = os.path.join(os.path.dirname(sys.executable), 'replanner')
    if not os.access(script, os.X_OK):
        pytest.skip('console script replanner is not installed')
    return subprocess.Popen([script, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL, text=True, env=dict(os.environ))


@pytest.mark.slow
def test_bad_start_parameters_end_the_console_script_with_2_and_the_reason():
    params = ['--ros-args', '--params-file', params_file_args()[2]]
    cases = [
        (params + ['-p', 'watchdog_timeout_s:=1.0'],
         'watchdog_timeout_s=1.0 must be > plan_timeout_s=2.0'),
        (params + ['-p', 'max_threats:=0'], 'max_threats'),
        (params + ['-p', 'starts:=[1.0, 2.0]'], 'starts has 2 numbers'),
        (['--ros-args', '--params-file', '/nonexistent/p.yaml'], 'cannot start ROS'),
    ]
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    procs = [(_replanner_exit(*args), words) for args, words in cases]
    try:
        for proc, words in procs:
            _, err = proc.communicate(timeout=60)
            assert proc.returncode == 2, err
            assert words in err and 'Traceback' not in err, err
    finally:
        for proc, _ in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)
