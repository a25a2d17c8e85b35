"""
The flight figures of a bag against a flight whose answers are known by hand.

Messages are built with rclpy and serialised (no DDS), written with
:class:`BagRecorder` (MCAP and sqlite3), read with :func:`read_flight`:
flown length, arrival, distance between drones, strike clearance against
the threats in force at each time (negative inside), plans, ERROR statuses;
Odometry instead of PoseStamped, zero stamps, foreign types, and the
recorder's refusals.
"""

import math

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from formation_planner_ros.core.model import DETECTION, Pose2D, STRIKE, Threat
from formation_planner_ros.ros.conversions import pose2d_to_pose_stamped, quaternion_from_yaw
from formation_planner_ros.ros.threat_markers import threats_to_marker_array
from formation_planner_ros.tools.bag import (
    arrival_time_s, BagError, BagRecorder, clock_message_ns, flight_summary, margin_series,
    ODOM_TYPE, PATH_TYPE, POSE_TYPE, read_flight, summarize_flight, THREATS_TYPE)
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock as ClockMsg

NS = 1_000_000_000


def _stamp(seconds: float) -> TimeMsg:
    ns = int(round(seconds * NS))
    return TimeMsg(sec=ns // NS, nanosec=ns % NS)


def _odom(x: float, y: float, yaw: float, t: float) -> Odometry:
    msg = Odometry()
    msg.header.frame_id = 'map'
    msg.header.stamp = _stamp(t)
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    q = msg.pose.pose.orientation
    q.x, q.y, q.z, q.w = quaternion_from_yaw(yaw)
    return msg


def _path(xy, t0: float) -> Path:
    msg = Path()
    msg.header.frame_id = 'map'
    msg.header.stamp = _stamp(t0)
    for k, (x, y) in enumerate(xy):
        pose = PoseStamped()
        pose.header.stamp = _stamp(t0 + k)
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


TOPICS = {'/threats': THREATS_TYPE, '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
          '/uav1/pose': POSE_TYPE, '/uav1/planned_path': PATH_TYPE, '/uav2/odom': ODOM_TYPE,
          '/uav2/planned_path': PATH_TYPE, '/clock': 'rosgraph_msgs/msg/Clock'}


def write_known_flight(path, storage: str = 'mcap') -> None:
    """
    Write the hand-checked flight.

    uav1 flies y = 0 from x = 0 to 100 (10 m/s, stamps 10..20 s) and hovers
    to 25 s; uav2 flies y = 30 alongside it (odometry). A strike zone
    (50, -20) r 10 is known from 12 s, then from 18 s one at (100, 5) r 8
    that uav1 ends inside (clearance 5 - 8 = -3 m), plus a detection zone.
    uav1's first pose has a zero stamp (its bag time, 10 s, is used).
    """
    with BagRecorder(path, TOPICS, storage=storage) as bag:
        bag.write('/threats', 12 * NS, serialize_message(threats_to_marker_array(
            [Threat('A', STRIKE, (50.0, -20.0), 10.0)], 'map', _stamp(12.0))))
        bag.write('/threats', 18 * NS, serialize_message(threats_to_marker_array(
            [Threat('B', STRIKE, (100.0, 5.0), 8.0),
             Threat('D', DETECTION, (50.0, 30.0), 5.0)], 'map', _stamp(18.0))))
        for k in range(16):
            t = 10.0 + k
            x = min(10.0 * k, 100.0)
            pose = pose2d_to_pose_stamped(Pose2D(x, 0.0, 0.0), 'map',
                                          None if k == 0 else _stamp(t))
            bag.write('/uav1/pose', int(t * NS), serialize_message(pose))
            bag.write('/uav2/odom', int(t * NS), serialize_message(_odom(x, 30.0, 0.5, t)))
            bag.write('/clock', int(t * NS), serialize_message(ClockMsg(clock=_stamp(t))))
        bag.write('/uav1/planned_path', 10 * NS, serialize_message(_path([(0, 0), (100, 0)], 10)))
        bag.write('/uav1/planned_path', 18 * NS,
                  serialize_message(_path([(80, 0), (100, 0), (110, 0)], 18)))
        bag.write('/uav2/planned_path', 10 * NS,
                  serialize_message(_path([(0, 30), (100, 30)], 10)))
        for t, level, message in ((14.0, DiagnosticStatus.ERROR, 'planning failed: uav2 stuck'),
                                  (15.0, DiagnosticStatus.ERROR, 'planning failed: timeout'),
                                  (16.0, DiagnosticStatus.OK, 'planned uav1, uav2')):
            msg = DiagnosticArray()
            msg.header.stamp = _stamp(t)
            msg.status = [DiagnosticStatus(level=level, name='replanner: plan', message=message,
                                           hardware_id='replanner')]
            bag.write('/diagnostics', int(t * NS), serialize_message(msg))


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_the_figures_of_a_known_flight(tmp_path, storage):
    write_known_flight(tmp_path / 'bag', storage)
    flight = read_flight(tmp_path / 'bag')
    assert flight.drones == ('uav1', 'uav2')
    assert flight.poses['uav2'].topic == '/uav2/odom'
    np.testing.assert_allclose(flight.poses['uav1'].t, 10.0 + np.arange(16))
    np.testing.assert_allclose(flight.poses['uav2'].yaw, 0.5)
    assert flight.t0_s == 10.0
    uav1, uav2 = summarize_flight(flight)
    assert (uav1.poses, uav2.poses) == (16, 16)
    assert uav1.flown_length_m == pytest.approx(100.0)
    assert uav1.arrival_s == pytest.approx(10.0) and uav2.arrival_s == pytest.approx(10.0)
    assert uav1.min_distance_m == pytest.approx(30.0) == uav2.min_distance_m
    assert uav1.min_strike_clearance_m == pytest.approx(-3.0)
    assert uav2.min_strike_clearance_m == pytest.approx(17.0)
    assert (uav1.plans, uav2.plans) == (2, 1)
    assert (uav1.error_statuses, uav2.error_statuses) == (0, 1)
    text = flight_summary(flight)
    assert 'least strike clearance -3.0 m' in text
    assert '2 threat sets, 3 threats seen' in text and '3 statuses, 2 ERROR' in text
    assert '15.0 s of /clock' in text
    t, pair, clearance = margin_series(flight)
    np.testing.assert_allclose(t, np.arange(16))
    np.testing.assert_allclose(pair, 30.0)
    assert np.all(np.isinf(clearance[:2]))          # no strike zone known before 12 s
    assert clearance[5] == pytest.approx(10.0)        # (50, 0) against (50, -20) r 10
    assert clearance[-1] == pytest.approx(-3.0)       # inside (100, 5) r 8
    assert flight.plans['uav1'][1].xy.tolist() == [[80, 0], [100, 0], [110, 0]]
    assert flight.plans['uav1'][1].t.tolist() == [0.0, 1.0, 2.0]


def test_arrival_needs_to_stay_near_the_end(tmp_path):
    write_known_flight(tmp_path / 'bag')
    track = read_flight(tmp_path / 'bag').poses['uav1']
    track.xy[12] = (100.0, 5.0)      # leaves the end again at 22 s, back at 23 s
    assert arrival_time_s(track) == pytest.approx(23.0)
    assert arrival_time_s(track, tolerance_m=6.0) == pytest.approx(20.0)


def test_drones_can_be_chosen_and_foreign_types_are_skipped_with_a_warning(tmp_path):
    topics = {'/uav1/pose': 'geometry_msgs/msg/PoseWithCovarianceStamped',
              '/uav1/planned_path': PATH_TYPE, '/threats': 'std_msgs/msg/String'}
    with BagRecorder(tmp_path / 'bag', topics) as bag:
        bag.write('/uav1/planned_path', NS, serialize_message(_path([(0, 0), (3, 4)], 1)))
    flight = read_flight(tmp_path / 'bag', drones=['uav1'])
    assert len(flight.poses['uav1']) == 0 and len(flight.plans['uav1']) == 1
    assert any('/uav1/pose' in w and 'PoseWithCovarianceStamped' in w for w in flight.warnings)
    assert any('/threats' in w for w in flight.warnings)
    assert 'uav1: 0 poses' in flight_summary(flight)
    with pytest.raises(BagError, match='uav7'):
        read_flight(tmp_path / 'bag', drones=['uav7'])


def test_bad_paths_are_refused_with_one_line(tmp_path):
    with pytest.raises(BagError, match='no such bag directory'):
        read_flight(tmp_path / 'missing')
    (tmp_path / 'x.mcap').write_bytes(b'')
    with pytest.raises(BagError, match='is a file, not a rosbag2 directory .give the folder'):
        read_flight(tmp_path / 'x.mcap')
    broken = tmp_path / 'broken'
    broken.mkdir()
    (broken / 'metadata.yaml').write_text('rosbag2_bagfile_information: {version: 9}\n')
    with pytest.raises(BagError, match='cannot read the bag') as info:
        read_flight(broken)
    assert '\n' not in str(info.value)
    (broken / 'metadata.yaml').write_text('rosbag2_bagfile_information: [1, 2\n')   # not YAML
    with pytest.raises(BagError, match='cannot read the bag') as info:
        read_flight(broken)
    assert '\n' not in str(info.value), 'one line, as replay promises'


def test_messages_that_cannot_be_read_are_skipped_and_counted(tmp_path):
    """A garbage Path, a pose stamped sec = -1 and one at nan: the rest of the bag is read."""
    path = tmp_path / 'bag'
    with BagRecorder(path, TOPICS) as bag:
        for k in range(10):
            pose = pose2d_to_pose_stamped(Pose2D(10.0 * k, 0.0, 0.0), 'map', _stamp(10.0 + k))
            if k == 3:
                pose.header.stamp = TimeMsg(sec=-1, nanosec=0)
            if k == 5:
                pose.pose.position.x = math.nan
            bag.write('/uav1/pose', int((10 + k) * NS), serialize_message(pose))
        bag.write('/uav1/planned_path', 10 * NS, serialize_message(_path([(0, 0), (90, 0)], 10)))
        bag.write('/uav1/planned_path', 12 * NS, b'\x00\x01\x00\x00\xff\xff\xff\xff')
    flight = read_flight(path)
    assert len(flight.poses['uav1'].t) == 8 and len(flight.plans['uav1']) == 1
    plans, poses = sorted(flight.warnings)
    assert plans.startswith('/uav1/planned_path: 1 message(s) that cannot be read skipped '
                            '(the first at t = 12.000 s: ')
    assert poses == ('/uav1/pose: 2 message(s) that cannot be read skipped (the first at '
                     't = 13.000 s: stamp sec=-1, nanosec=0 is not a time)')


def test_a_namespaced_flight_is_read_with_the_threats_of_its_namespace(tmp_path):
    """alpha/uav1 flies through a zone published on /alpha/threats (no /threats)."""
    path = tmp_path / 'bag'
    with BagRecorder(path, {'/alpha/uav1/pose': POSE_TYPE, '/alpha/threats': THREATS_TYPE}) \
            as bag:
        bag.write('/alpha/threats', 10 * NS, serialize_message(threats_to_marker_array(
            [Threat('A', STRIKE, (50.0, 0.0), 10.0)], 'map', _stamp(10.0))))
        for k in range(10):
            pose = pose2d_to_pose_stamped(Pose2D(10.0 * k, 0.0, 0.0), 'map', _stamp(10.0 + k))
            bag.write('/alpha/uav1/pose', int((10 + k) * NS), serialize_message(pose))
    flight = read_flight(path, ['alpha/uav1'])
    assert len(flight.threat_sets) == 1 and flight.threats_seen()[0].center == (50.0, 0.0)


def test_the_recorder_never_overwrites_by_surprise(tmp_path):
    write_known_flight(tmp_path / 'bag')
    with pytest.raises(BagError, match='exists already'):
        BagRecorder(tmp_path / 'bag', TOPICS)
    with BagRecorder(tmp_path / 'bag', {'/uav1/pose': POSE_TYPE}, overwrite=True) as bag:
        with pytest.raises(BagError, match='not registered'):
            bag.write('/threats', 0, b'')
        with pytest.raises(BagError, match='negative'):
            bag.write('/uav1/pose', -1, b'')
    assert read_flight(tmp_path / 'bag').topics == {'/uav1/pose': (POSE_TYPE, 0)}
    bag.write('/uav1/pose', 5, serialize_message(PoseStamped()))   # after close: dropped
    assert bag.dropped == 1
    precious = tmp_path / 'precious'
    precious.mkdir()
    (precious / 'notes.txt').write_text('keep me')
    with pytest.raises(BagError, match='not a rosbag2 directory: not removed'):
        BagRecorder(precious, TOPICS, overwrite=True)
    assert (precious / 'notes.txt').read_text() == 'keep me'
    # a bag's metadata beside other files does not make the folder a bag to remove
    (precious / 'metadata.yaml').write_text('rosbag2_bagfile_information: {version: 9}\n')
    (precious / 'older_runs').mkdir()
    with pytest.raises(BagError, match='not a rosbag2 directory: not removed'):
        BagRecorder(precious, TOPICS, overwrite=True)
    assert (precious / 'notes.txt').read_text() == 'keep me'
    with pytest.raises(BagError, match='cannot register'):
        BagRecorder(tmp_path / 'typo', {'/x': 'nav_msgs/msg/Pathh'})
    assert not (tmp_path / 'typo').exists()


def test_clock_message_time_is_read_from_the_cdr_bytes():
    raw = serialize_message(ClockMsg(clock=_stamp(12.25)))
    assert clock_message_ns(raw) == int(12.25 * NS)
    assert clock_message_ns(b'\x00\x01') == 0
    assert math.isclose(clock_message_ns(serialize_message(ClockMsg(clock=_stamp(0.0)))), 0)


def test_replay_refuses_an_unwritable_picture_before_reading(tmp_path, capsys):
    from formation_planner_ros.tools import replay

    write_known_flight(tmp_path / 'bag')
    for target, reason in ((tmp_path / 'nowhere' / 'f.png', 'no folder'),
                           (tmp_path / 'f.xyz', "unknown format 'xyz'")):
        assert replay.main([str(tmp_path / 'bag'), '--plot', str(target)]) == 2
        captured = capsys.readouterr()
        assert captured.out == ''
        assert len(captured.err.strip().splitlines()) == 1 and reason in captured.err
    assert replay.main([str(tmp_path / 'bag'), '--drones', 'uav1,,uav2']) == 2
    assert 'distinct comma-separated' in capsys.readouterr().err


def test_register_adds_replay_to_the_formation_planner_parser(tmp_path, capsys):
    """What ``tools/cli.py`` does with a plugin's ``register`` (wired in by the lead)."""
    from formation_planner_ros.tools import cli, replay

    write_known_flight(tmp_path / 'bag')
    parser = cli._Parser(prog='formation-planner')
    subparsers = parser.add_subparsers(dest='command', parser_class=cli._Parser)
    replay.register(subparsers)
    args = parser.parse_args(['replay', str(tmp_path / 'bag'), '--drones', 'uav1'])
    assert args.func(args) == replay.EXIT_OK
    assert capsys.readouterr().out.count('\nuav1:') == 1
    with pytest.raises(cli._ArgumentError, match='distinct comma-separated'):
        parser.parse_args(['replay', str(tmp_path / 'bag'), '--drones', ','])


def test_a_bag_without_drone_topics_is_bad_input(tmp_path):
    with BagRecorder(tmp_path / 'bag', {'/threats': THREATS_TYPE}) as bag:
        bag.write('/threats', NS, serialize_message(threats_to_marker_array([], 'map')))
    with pytest.raises(BagError, match=r'no /<drone>/pose.*the bag has: /threats\)'):
        read_flight(tmp_path / 'bag')
