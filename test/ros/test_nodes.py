"""
Tests of mock_formation, threat_publisher and path_echo with real rclpy.

Every node is spun in-process with one rclpy Context per test, over real
DDS limited to localhost (see ``test/conftest.py``). Messages the nodes
should send are collected by a plain test node; every wait has a deadline.
"""

import io
import math
import threading

from builtin_interfaces.msg import Time as TimeMsg
from formation_planner_ros.core.model import STRIKE, Threat
from formation_planner_ros.evaluation.ros_harness import (
    call_service, Collector, spin_until, wait_for_discovery, wait_for_service)
from formation_planner_ros.ros.conversions import MessageError, time_to_ns, yaw_from_quaternion
from formation_planner_ros.ros.mock_formation import (
    MockFormation, step_unicycle, timed_path_from_cdr, TimedPath, UnicycleState)
from formation_planner_ros.ros.node_support import NodeInputError, shutting_down
from formation_planner_ros.ros.other_formations import OtherFormations
from formation_planner_ros.ros.path_echo import PathEcho, summarize_path
from formation_planner_ros.ros.qos import PATH_QOS, THREATS_QOS
from formation_planner_ros.ros.threat_markers import apply_marker_array, threats_to_marker_array
from formation_planner_ros.ros.threat_publisher import (
    brief_threats, load_threat_schedule, ScheduledThreat, ThreatPublisher)
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np
import pytest
import rclpy
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray


POSE_SUB_QOS = QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
DEMO_SCENARIO = 'config/scenarios/demo_popup.yaml'


def _stamp(seconds: float) -> TimeMsg:
    ns = int(round(seconds * 1e9))
    return TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _path(t: np.ndarray, xy: np.ndarray, frame_id: str = 'map') -> Path:
    """Return a nav_msgs/Path through ``xy`` [m] with pose stamps ``t`` [s]."""
    msg = Path()
    msg.header.frame_id = frame_id
    msg.header.stamp = _stamp(float(t[0]))
    for ti, (x, y) in zip(t, xy):
        pose = PoseStamped()
        pose.header.frame_id = frame_id
        pose.header.stamp = _stamp(float(ti))
        pose.pose.position.x = float(x)
        pose.pose.position.y = float(y)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


def _arc(speed: float, radius: float, duration: float, dt: float, t0: float = 0.0):
    """Return times [s] and points [m] of a left arc from (0, 0) heading +x."""
    t = np.arange(0.0, duration + 1e-9, dt)
    angle = speed * t / radius
    xy = np.column_stack([radius * np.sin(angle), radius * (1.0 - np.cos(angle))])
    return t + t0, xy


def _executor(context, *nodes):
    executor = SingleThreadedExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    return executor


def _destroy(*nodes):
    for node in nodes:
        node.destroy_node()


def _yaw(msg: PoseStamped) -> float:
    q = msg.pose.orientation
    return yaw_from_quaternion(q.x, q.y, q.z, q.w)


# ----------------------------------------------------------- unicycle (no ROS)


def test_unicycle_flies_a_timed_arc_within_centimetres():
    t, xy = _arc(speed=15.0, radius=120.0, duration=30.0, dt=0.5)
    path = TimedPath(t, xy)
    state = UnicycleState(0.0, 0.0, 0.0)
    dt = 0.2
    worst = 0.0
    for k in range(int(30.0 / dt)):
        state = step_unicycle(state, path, xy[0], k * dt, dt, max_turn_rate=0.8,
                              max_speed=60.0, correction_time_s=1.0)
        reference = path.position((k + 1) * dt)
        worst = max(worst, math.hypot(state.x - reference[0], state.y - reference[1]))
    assert worst < 0.05
    assert math.hypot(state.x - xy[-1, 0], state.y - xy[-1, 1]) < 0.05


def test_unicycle_never_turns_faster_than_the_limit_and_recovers():
    # The path leaves backwards: the drone must turn around at 0.5 rad/s at most.
    t = np.array([0.0, 60.0])
    xy = np.array([[0.0, 0.0], [-600.0, 0.0]])
    path = TimedPath(t, xy)
    state = UnicycleState(0.0, 0.0, 0.0)
    dt = 0.1
    headings = [state.heading_rad]
    for k in range(int(120.0 / dt)):
        state = step_unicycle(state, path, xy[0], k * dt, dt, max_turn_rate=0.5,
                              max_speed=30.0, correction_time_s=1.0)
        headings.append(state.heading_rad)
    turns = np.abs(np.angle(np.exp(1j * np.diff(headings))))
    assert turns.max() <= 0.5 * dt + 1e-9
    assert math.hypot(state.x + 600.0, state.y) < 0.5


def test_unicycle_hovers_without_path_and_holds_the_goal_after_the_end():
    hover = step_unicycle(UnicycleState(5.0, 6.0, 1.0), None, np.array([5.0, 6.0]), 0.0, 0.2,
                          0.8, 60.0, 1.0)
    assert (hover.x, hover.y, hover.heading_rad, hover.speed_mps) == (5.0, 6.0, 1.0, 0.0)
    path = TimedPath(np.array([0.0, 10.0]), np.array([[0.0, 0.0], [100.0, 0.0]]))
    state = UnicycleState(100.0, 0.0, 0.0)
    for k in range(20):
        state = step_unicycle(state, path, np.zeros(2), 10.0 + 0.2 * k, 0.2, 0.8, 60.0, 1.0)
    assert (state.x, state.y, state.speed_mps) == (100.0, 0.0, 0.0)


# ------------------------------------------------------------ mock_formation


def _mock(context, **overrides):
    values = {'drones': ['uav1', 'uav2'], 'starts': [0.0, 0.0, 0.0, 50.0],
              'headings_rad': [0.0, 0.5], 'time_scale': 10.0, 'rate_hz': 50.0}
    values.update(overrides)
    return MockFormation(context=context, parameter_overrides=[
        Parameter(name, value=value) for name, value in values.items()])


def test_mock_hovers_at_its_starts_and_publishes_sim_clock(ros_context):
    mock = _mock(ros_context)
    probe = Node('probe', context=ros_context)
    poses = Collector(probe, PoseStamped, '/uav2/pose', POSE_SUB_QOS)
    clock = Collector(probe, ClockMsg, '/clock', QoSProfile(depth=100))
    executor = _executor(ros_context, mock, probe)
    try:
        assert spin_until(executor, lambda: len(poses) >= 20 and len(clock) >= 20, 20.0)
        for msg in poses.messages:
            assert (msg.pose.position.x, msg.pose.position.y) == (0.0, 50.0)
            assert _yaw(msg) == pytest.approx(0.5)
            assert msg.header.frame_id == 'map'
        clock_ns = [time_to_ns(m.clock) for m in clock.messages]
        assert all(b - a == 200_000_000 for a, b in zip(clock_ns, clock_ns[1:]))
        # every pose is stamped with a simulated time the clock announced
        announced = set(clock_ns)
        assert all(time_to_ns(m.header.stamp) in announced for m in poses.messages
                   if time_to_ns(m.header.stamp) <= clock_ns[-1])
    finally:
        _destroy(mock, probe)


def test_mock_follows_a_timed_path_by_its_stamps_and_holds_the_goal(ros_context):
    mock = _mock(ros_context, max_turn_rate_rad_s=0.8)
    probe = Node('probe', context=ros_context)
    poses = Collector(probe, PoseStamped, '/uav1/pose', POSE_SUB_QOS)
    publisher = probe.create_publisher(Path, '/uav1/planned_path', PATH_QOS)
    executor = _executor(ros_context, mock, probe)
    try:
        assert wait_for_discovery(probe, '/uav1/planned_path', n_subs=1, executor=executor)
        t, xy = _arc(speed=15.0, radius=150.0, duration=20.0, dt=0.5, t0=2.0)
        path = TimedPath(t, xy)
        publisher.publish(_path(t, xy))
        end_ns = int(25.0 * 1e9)
        assert spin_until(executor, lambda: poses.last is not None and time_to_ns(
            poses.last.header.stamp) > end_ns, 30.0)
        errors = []
        for msg in poses.messages:
            ref = path.position(time_to_ns(msg.header.stamp) * 1e-9)
            errors.append(math.hypot(msg.pose.position.x - ref[0], msg.pose.position.y - ref[1]))
        assert max(errors) < 0.5, f'tracking error up to {max(errors):.2f} m'
        yaws = np.array([_yaw(m) for m in poses.messages])
        assert np.abs(np.angle(np.exp(1j * np.diff(yaws)))).max() <= 0.8 * 0.2 + 1e-6
        last = poses.last.pose.position
        assert math.hypot(last.x - xy[-1, 0], last.y - xy[-1, 1]) < 0.05
        moved = [m for m in poses.messages if time_to_ns(m.header.stamp) < 2.0e9]
        assert all(m.pose.position.x == 0.0 and m.pose.position.y == 0.0 for m in moved)
    finally:
        _destroy(mock, probe)


def test_mock_flies_its_path_until_a_new_one_starts_and_ignores_an_unusable_one(ros_context):
    """A path that starts ahead takes over at its first stamp; a bad one changes nothing."""
    mock = _mock(ros_context)
    probe = Node('probe', context=ros_context)
    poses = Collector(probe, PoseStamped, '/uav1/pose', POSE_SUB_QOS)
    publisher = probe.create_publisher(Path, '/uav1/planned_path', PATH_QOS)
    executor = _executor(ros_context, mock, probe)

    def past(seconds):
        return spin_until(executor, lambda: poses.last is not None and time_to_ns(
            poses.last.header.stamp) > seconds * 1e9, 30.0)

    try:
        assert wait_for_discovery(probe, '/uav1/planned_path', n_subs=1, executor=executor)
        t = np.arange(0.0, 40.01, 0.5)
        east = np.column_stack([10.0 * t, np.zeros(len(t))])        # x = 10 t
        publisher.publish(_path(t, east))
        assert past(10.0)
        later = t >= 15.0                       # the same flight, from 15 s on
        publisher.publish(_path(t[later], east[later]))
        publisher.publish(_path(t, east + 300.0, frame_id='odom'))       # another frame
        publisher.publish(_path(t[::-1], east))                            # back in time
        assert past(20.0)
        errors = [abs(m.pose.position.x - 10.0 * time_to_ns(m.header.stamp) * 1e-9)
                  + abs(m.pose.position.y) for m in poses.messages]
        assert max(errors) < 0.5, f'{max(errors):.2f} m off the stamps'
    finally:
        _destroy(mock, probe)


def test_mock_in_real_time_uses_the_node_clock_and_no_clock_topic(ros_context):
    mock = _mock(ros_context, time_scale=1.0, rate_hz=20.0)
    probe = Node('probe', context=ros_context)
    poses = Collector(probe, PoseStamped, '/uav1/pose', POSE_SUB_QOS)
    executor = _executor(ros_context, mock, probe)
    try:
        before = probe.get_clock().now().nanoseconds
        assert spin_until(executor, lambda: len(poses) >= 3, 20.0)
        after = probe.get_clock().now().nanoseconds
        assert probe.count_publishers('/clock') == 0
        assert all(before <= time_to_ns(m.header.stamp) <= after for m in poses.messages)
    finally:
        _destroy(mock, probe)


def test_mock_waits_for_its_pose_subscribers_before_time_starts(ros_context):
    mock = _mock(ros_context, wait_for_subscribers=2)
    probe = Node('probe', context=ros_context)
    first = {d: Collector(probe, PoseStamped, f'/{d}/pose', POSE_SUB_QOS)
             for d in ('uav1', 'uav2')}
    executor = _executor(ros_context, mock, probe)
    try:
        assert wait_for_discovery(probe, '/uav2/pose', n_pubs=1, n_subs=1, executor=executor)
        assert not spin_until(executor, lambda: len(first['uav1']) > 0, 1.0)
        assert mock.sim_time_s == 0.0
        second = Collector(probe, PoseStamped, '/uav1/pose', POSE_SUB_QOS)
        assert not spin_until(executor, lambda: len(first['uav1']) > 0, 1.0)
        Collector(probe, PoseStamped, '/uav2/pose', POSE_SUB_QOS)
        assert spin_until(executor, lambda: len(second) > 0 and len(first['uav1']) > 0, 10.0)
        assert time_to_ns(first['uav1'].messages[0].header.stamp) == 200_000_000
    finally:
        _destroy(mock, probe)


def test_mock_rejects_bad_parameters_with_a_clear_message(ros_context):
    with pytest.raises(NodeInputError, match='starts: need 4 numbers'):
        _mock(ros_context, starts=[0.0, 0.0, 1.0])
    with pytest.raises(NodeInputError, match='headings_rad: need 1 or 2'):
        _mock(ros_context, headings_rad=[0.0, 0.0, 0.0])
    with pytest.raises(InvalidParameterValueException, match='rate_hz'):
        _mock(ros_context, rate_hz=1000.0)
    mock = _mock(ros_context)
    try:
        result = mock.set_parameters([Parameter('max_turn_rate_rad_s', value=-1.0)])[0]
        assert not result.successful and 'max_turn_rate_rad_s' in result.reason
        assert mock.get_parameter('max_turn_rate_rad_s').value == 0.8
        result = mock.set_parameters([Parameter('time_scale', value=5.0)])[0]
        assert not result.successful and 'read-only' in result.reason
    finally:
        _destroy(mock)


# ---------------------------------------------------------- threat_publisher


class _SimClock:
    """A test node that publishes /clock, so use_sim_time nodes see the time it sets."""

    def __init__(self, context):
        self.node = Node('sim_clock', context=context)
        self._pub = self.node.create_publisher(ClockMsg, '/clock', QoSProfile(depth=1))

    def publish(self, seconds: float) -> None:
        self._pub.publish(ClockMsg(clock=_stamp(seconds)))


def _threat_publisher(context, **overrides):
    values = {'use_sim_time': True}
    values.update(overrides)
    return ThreatPublisher(context=context, parameter_overrides=[
        Parameter(name, value=value) for name, value in values.items()])


def _threat_set(msg: MarkerArray):
    threats, rejected = apply_marker_array({}, msg, 'map')
    assert not rejected
    return threats


def test_threat_publisher_pops_threats_up_at_their_sim_times(ros_context):
    publisher = _threat_publisher(ros_context, threats=[100.0, 200.0, 30.0, 5.0,
                                                        400.0, 0.0, 50.0, 10.0],
                                  threat_kinds=['strike', 'detection'])
    clock = _SimClock(ros_context)
    probe = Node('probe', context=ros_context)
    threats = Collector(probe, MarkerArray, '/threats', QoSProfile(
        depth=10, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    executor = _executor(ros_context, publisher, clock.node, probe)
    try:
        assert wait_for_discovery(probe, '/clock', n_subs=1, executor=executor)
        assert wait_for_discovery(probe, '/threats', n_pubs=1, executor=executor)
        clock.publish(1.0)
        assert spin_until(executor, lambda: len(threats) >= 1, 10.0)
        assert _threat_set(threats.last) == {}
        clock.publish(6.0)
        assert spin_until(executor, lambda: len(threats) >= 2, 10.0)
        first = threats.last
        assert first.markers[0].action == Marker.DELETEALL
        assert _threat_set(first) == {'strike/1': Threat('strike/1', 'strike', (100.0, 200.0),
                                                         30.0)}
        assert first.markers[1].scale.x == 60.0
        clock.publish(12.0)
        assert spin_until(executor, lambda: len(threats) >= 3, 10.0)
        assert sorted(_threat_set(threats.last)) == ['detection/2', 'strike/1']
        assert [m.action for m in threats.last.markers] == [Marker.DELETEALL, Marker.ADD,
                                                            Marker.ADD]
    finally:
        _destroy(publisher, clock.node, probe)


def test_threat_publisher_reads_a_scenario_with_disappear_times(ros_context, tmp_path):
    scenario = tmp_path / 'popup.yaml'
    text = open(DEMO_SCENARIO, encoding='utf-8').read().replace(
        'radius: 106.24, appear_s: 10.0}', 'radius: 106.24, appear_s: 10.0, disappear_s: 20.0}')
    scenario.write_text(text, encoding='utf-8')
    schedule, frame = load_threat_schedule(str(scenario))
    assert frame == 'map' and len(schedule) == 8
    t8 = next(s for s in schedule if s.threat.id == 't8')
    assert (t8.appear_s, t8.disappear_s) == (10.0, 20.0)
    publisher = _threat_publisher(ros_context, scenario_file=str(scenario))
    assert [len(publisher.active_threats(t)) for t in (0.0, 10.0, 19.9, 20.0, 100.0)] == [
        2, 3, 3, 2, 7]
    _destroy(publisher)


def test_threat_publisher_reports_bad_scenarios_by_file_and_field(ros_context, tmp_path):
    with pytest.raises(NodeInputError, match='no such file'):
        _threat_publisher(ros_context, scenario_file=str(tmp_path / 'missing.yaml'))
    bad = tmp_path / 'bad.yaml'
    bad.write_text(open(DEMO_SCENARIO, encoding='utf-8').read().replace(
        'appear_s: 10.0}', 'appear_s: 10.0, disappear_s: 5.0}'), encoding='utf-8')
    with pytest.raises(NodeInputError, match=r'bad.yaml: threats\[2\].disappear_s: must be '
                                             r'later than appear_s'):
        _threat_publisher(ros_context, scenario_file=str(bad))
    bad.write_text(open(DEMO_SCENARIO, encoding='utf-8').read().replace(
        'radius: 106.24', 'radius: -1'), encoding='utf-8')
    with pytest.raises(NodeInputError, match='bad.yaml'):
        _threat_publisher(ros_context, scenario_file=str(bad))
    with pytest.raises(NodeInputError, match='4 numbers per threat'):
        _threat_publisher(ros_context, threats=[1.0, 2.0, 3.0])
    with pytest.raises(NodeInputError, match="unknown kind 'radar'"):
        _threat_publisher(ros_context, threats=[1.0, 2.0, 3.0, 0.0], threat_kinds=['radar'])
    # what the replanner would refuse (and then keep an ended threat for good) is not published
    with pytest.raises(NodeInputError, match='radius must be > 0 m and at most 1e'):
        _threat_publisher(ros_context, threats=[1.0, 2.0, 1e308, 0.0])
    with pytest.raises(NodeInputError, match='farther than 1e'):
        _threat_publisher(ros_context, threats=[2e7, 2.0, 3.0, 0.0])


def test_threats_briefer_than_the_check_period_are_named():
    """One that comes and goes between two looks at the schedule may never be published."""
    zone = Threat('t1', STRIKE, (0.0, 0.0), 10.0)
    schedule = [ScheduledThreat(zone, 1.0, 1.02), ScheduledThreat(zone, 1.0, 5.0),
                ScheduledThreat(zone, 2.0)]
    assert brief_threats(schedule, 0.1) == ['t1']
    assert brief_threats(schedule, 0.01) == []


def test_threat_publisher_clear_service_and_late_subscriber(ros_context):
    publisher = _threat_publisher(ros_context, use_sim_time=False,
                                  threats=[100.0, 200.0, 30.0, 0.0])
    probe = Node('probe', context=ros_context)
    client = probe.create_client(Trigger, '/threat_publisher/clear')
    executor = _executor(ros_context, publisher, probe)
    try:
        assert spin_until(executor, lambda: publisher.publications >= 1, 10.0)
        late = Collector(probe, MarkerArray, '/threats', THREATS_QOS)
        assert spin_until(executor, lambda: len(late) >= 1, 10.0)
        assert list(_threat_set(late.last)) == ['strike/1']
        assert wait_for_service(client, executor)
        response = call_service(client, Trigger.Request(), executor)
        assert response.success and response.message == 'cleared 1 threats'
        assert spin_until(executor, lambda: len(late) >= 2, 10.0)
        assert [m.action for m in late.last.markers] == [Marker.DELETEALL]
        later = Collector(probe, MarkerArray, '/threats', THREATS_QOS)
        assert spin_until(executor, lambda: len(later) >= 1, 10.0)
        assert _threat_set(later.last) == {}
    finally:
        _destroy(publisher, probe)


# ----------------------------------------------------------------- path_echo


def test_summarize_path_gives_length_duration_and_clearance():
    t = np.array([10.0, 12.0, 14.0])
    xy = np.array([[0.0, 0.0], [30.0, 40.0], [60.0, 80.0]])
    strike = Threat('strike/1', 'strike', (60.0, 0.0), 10.0)
    summary = summarize_path('uav1', _path(t, xy), [strike])
    assert (summary.poses, summary.length_m, summary.duration_s) == (3, 100.0, 4.0)
    assert summary.start == (0.0, 0.0) and summary.end == (60.0, 80.0)
    # distance from (60, 0) to the line y = 4/3 x is 48 m
    assert summary.strike.gap_m == pytest.approx(38.0)
    assert summary.detection is None
    # measured against the threats only in their frame
    with pytest.raises(MessageError, match="frame 'odom' is not the planning frame 'map'"):
        summarize_path('uav1', serialize_message(_path(t, xy, 'odom')), [strike], 'map')


def test_path_echo_prints_the_first_complete_set_once(ros_context):
    out = io.StringIO()
    echo = PathEcho(once=True, out=out, context=ros_context,
                    parameter_overrides=[Parameter('drones', value=['uav1', 'uav2'])])
    probe = Node('probe', context=ros_context)
    pubs = {d: probe.create_publisher(Path, f'/{d}/planned_path', PATH_QOS)
            for d in ('uav1', 'uav2')}
    threat_pub = probe.create_publisher(MarkerArray, '/threats', THREATS_QOS)
    executor = _executor(ros_context, echo, probe)
    try:
        threat_pub.publish(threats_to_marker_array(
            [Threat('t1', 'strike', (50.0, 20.0), 10.0)], 'map'))
        assert wait_for_discovery(probe, '/threats', n_subs=1, executor=executor)
        pubs['uav1'].publish(_path(np.array([0.0, 10.0]),
                                   np.array([[0.0, 0.0], [100.0, 0.0]])))
        assert not spin_until(executor, lambda: echo.finished, 1.0)
        assert out.getvalue() == ''
        pubs['uav2'].publish(_path(np.array([0.0, 5.0]),
                                   np.array([[0.0, 50.0], [0.0, 80.0]])))
        assert spin_until(executor, lambda: echo.finished, 10.0)
        lines = out.getvalue().splitlines()
        assert lines[0].startswith('uav1: 2 poses, 100.0 m, 10.0 s, (0.0, 0.0) -> (100.0, 0.0)')
        assert 'strike clearance 10.0 m (strike/1)' in lines[0]
        assert lines[1].startswith('uav2: 2 poses, 30.0 m, 5.0 s')
        assert len(lines) == 2
    finally:
        _destroy(echo, probe)


@pytest.mark.parametrize('threats_come', [True, False], ids=['late-threats', 'no-threats'])
def test_path_echo_once_waits_for_the_threat_set_of_a_publisher(ros_context, threats_come):
    out = io.StringIO()
    echo = PathEcho(once=True, out=out, context=ros_context, threats_wait_s=1.5,
                    parameter_overrides=[Parameter('drones', value=['uav1'])])
    probe = Node('probe', context=ros_context)
    pub = probe.create_publisher(Path, '/uav1/planned_path', PATH_QOS)
    threat_pub = probe.create_publisher(MarkerArray, '/threats', THREATS_QOS)
    executor = _executor(ros_context, echo, probe)
    try:
        assert wait_for_discovery(echo, '/threats', n_pubs=1, executor=executor)
        pub.publish(_path(np.array([0.0, 10.0]), np.array([[0.0, 0.0], [100.0, 0.0]])))
        assert spin_until(executor, echo.complete, 10.0)
        # the paths are there, the publisher's threat set is not: no line yet
        assert not spin_until(executor, lambda: echo.finished, 0.7)
        assert out.getvalue() == ''
        if threats_come:
            threat_pub.publish(threats_to_marker_array(
                [Threat('t1', 'strike', (50.0, 20.0), 10.0)], 'map'))
        assert spin_until(executor, lambda: echo.finished, 10.0)
        (line,) = out.getvalue().splitlines()
        words = 'strike clearance 10.0 m (strike/1)' if threats_come else (
            'strike clearance n/a (none seen)')
        assert words in line, line
    finally:
        _destroy(echo, probe)


def test_path_echo_discovers_path_topics_and_prints_raw(ros_context):
    out = io.StringIO()
    echo = PathEcho(raw=True, out=out, context=ros_context)
    probe = Node('probe', context=ros_context)
    pub = probe.create_publisher(Path, '/scout7/planned_path', PATH_QOS)
    executor = _executor(ros_context, echo, probe)
    try:
        pub.publish(_path(np.array([0.0, 2.0]), np.array([[1.0, 2.0], [3.0, 2.0]])))
        assert spin_until(executor, lambda: len(echo.summaries) >= 1, 10.0)
        assert echo.drones == ['scout7']
        text = out.getvalue()
        assert '/scout7/planned_path:' in text and 'position:' in text and 'x: 3.0' in text
        assert 'scout7: 2 poses, 2.0 m, 2.0 s' in text
    finally:
        _destroy(echo, probe)


def test_mock_formation_reads_the_path_bytes_it_subscribes_raw():
    """A path's CDR gives its absolute stamps and points; an unusable one says why."""
    t = np.array([2.0, 2.5, 3.0])
    xy = np.array([[0.0, 0.0], [5.0, 0.0], [10.0, 1.0]])
    path, reason = timed_path_from_cdr(serialize_message(_path(t, xy)))
    assert reason == ''
    np.testing.assert_allclose(path.t, t, atol=1e-9)
    np.testing.assert_array_equal(path.xy, xy)
    assert timed_path_from_cdr(serialize_message(Path())) == (None, '')   # hover
    back = _path(t[::-1], xy)
    path, reason = timed_path_from_cdr(serialize_message(back))
    assert path is None and reason == 'pose stamps go back in time'
    assert timed_path_from_cdr(b'garbage')[1].startswith('Path CDR')
    assert timed_path_from_cdr(serialize_message(_path(t, xy, 'odom')), 'map') == (
        None, "frame 'odom' is not the planning frame 'map'")
    # of poses with one stamp the last one stands, as other formations read them
    path, _ = timed_path_from_cdr(serialize_message(_path(
        np.array([0.0, 1.0, 1.0, 2.0]), np.array([[0.0, 0], [10, 0], [50, 0], [60, 0]]))))
    np.testing.assert_array_equal(path.t, [0.0, 1.0, 2.0])
    np.testing.assert_array_equal(path.xy[:, 0], [0.0, 50.0, 60.0])


def test_a_fault_while_the_context_shuts_down_in_another_thread_is_a_shutdown(ros_context):
    """The signal handler of rclpy shuts down in its own thread: a take meanwhile may fail."""
    assert not shutting_down(ros_context, grace_s=0.05), 'a running context is not shutting down'
    timer = threading.Timer(0.1, lambda: rclpy.shutdown(context=ros_context))
    timer.start()
    try:
        assert shutting_down(ros_context, grace_s=5.0)
    finally:
        timer.join()
    assert not rclpy.ok(context=ros_context)


def test_a_path_of_another_formation_on_another_clock_is_refused(ros_context):
    """Wall-clock stamps read on simulated time (none yet: 0 s): refused, naming the offset."""
    node = LifecycleNode('replanner', namespace='/alpha', context=ros_context,
                         parameter_overrides=[Parameter('use_sim_time', value=True)])
    rejected = []
    others = OtherFormations(node, ['/bravo/uav1/planned_path'], 0, 'map', threading.RLock(),
                             lambda: None, rejected.extend)
    probe = Node('bravo', context=ros_context)
    publisher = probe.create_publisher(Path, '/bravo/uav1/planned_path', PATH_QOS)
    executor = _executor(ros_context, node, probe)
    try:
        assert wait_for_discovery(probe, '/bravo/uav1/planned_path', n_subs=1,
                                  executor=executor)
        t = np.arange(0.0, 10.0, 0.5)
        east = np.column_stack([10.0 * t, np.zeros(len(t))])
        publisher.publish(_path(1.8e9 + t, east))          # wall clock
        assert spin_until(executor, lambda: len(rejected) >= 1, 10.0)
        assert "its stamps start +1.8e+09 s from this node's clock" in rejected[0], rejected
        publisher.publish(_path(t, east))                  # the same clock
        assert spin_until(executor, lambda: others.received >= 1, 10.0)
        assert len(rejected) == 1
    finally:
        _destroy(node, probe)
