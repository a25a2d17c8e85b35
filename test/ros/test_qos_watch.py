"""
Peers that cannot match the replanner's topics, told in a WARN once each (``ros/qos_watch.py``).

The replanner's endpoints carry none of rclpy's default event handlers (each
one a waitable of every wait set); a graph check tells what those would have
told: a publisher whose QoS cannot match a subscription, and an endpoint of
another message type on one of its topics.
"""

import time

from formation_planner_ros.evaluation.rig import Rig, TIMEOUT_S
from formation_planner_ros.evaluation.ros_harness import Collector, spin_for, spin_until
from formation_planner_ros.ros.mock_formation import MockFormation
from formation_planner_ros.ros.qos import PATH_QOS, THREATS_QOS, THREATS_SUB_QOS
from formation_planner_ros.ros.qos_watch import (
    mismatch, QosWatch, subscription_events, WATCH_PERIOD_S, WATCH_SLICES)
from nav_msgs.msg import Path
from rcl_interfaces.msg import Log
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

#: /rosout as rcl publishes it (reliable, transient local, deep): no log line is missed.
ROSOUT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
BEST_EFFORT = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


def _warnings(rosout: Collector):
    """Return the replanner's WARN lines on /rosout."""
    return [m.msg for m in rosout.messages if m.name == 'replanner' and m.level == Log.WARN]


def test_the_replanners_endpoints_have_no_rclpy_event_handlers(rig):
    node = rig.replanner
    own = [e for e in [*node.publishers, *node.subscriptions]
           if e.topic_name != '/parameter_events']       # rclpy's own publisher keeps them
    assert len(own) >= 14 and not [e.topic_name for e in own if e.event_handlers]
    assert len(list(node.waitables)) <= 2, list(node.waitables)


def test_the_mock_formations_endpoints_have_no_rclpy_event_handlers(ros_context):
    mock = MockFormation(context=ros_context,
                         parameter_overrides=[Parameter('time_scale', value=4.0)])
    try:
        own = [e for e in [*mock.publishers, *mock.subscriptions]
               if e.topic_name != '/parameter_events']
        assert len(own) >= 9 and '/clock' in [e.topic_name for e in own]
        assert not [e.topic_name for e in own if e.event_handlers]
    finally:
        mock.destroy_node()


def test_peers_that_cannot_match_a_topic_are_told_once_each(ros_context):
    rig = Rig(ros_context)
    # endpoints of another type need a DDS participant of their own (another process's)
    elsewhere = Context()
    rclpy.init(context=elsewhere)
    stranger = None
    try:
        rosout = Collector(rig.probe, Log, '/rosout', ROSOUT_QOS)
        # the replanner asks /threats reliable and transient local; this one offers neither
        rig.probe.create_publisher(MarkerArray, '/threats', BEST_EFFORT)
        stranger = Node('stranger', context=elsewhere)
        stranger.create_publisher(String, '/uav1/pose', 10)
        stranger.create_subscription(String, '/uav2/planned_path', lambda _: None, 10)
        assert spin_until(rig.executor, lambda: len(_warnings(rosout)) >= 3, TIMEOUT_S), \
            _warnings(rosout)
        spin_for(rig.executor, 2.5 * WATCH_PERIOD_S)     # more checks: nothing told again
        lines = sorted(_warnings(rosout))
        assert len(lines) == 3, lines
        threats, pose, path = lines
        assert threats == ('/threats: publisher of /probe has a QoS that cannot match (best '
                           'effort publisher and reliable subscription; volatile publisher and '
                           'transient local subscription): no message passes')
        assert pose == ('/uav1/pose: publisher of /stranger uses type std_msgs/msg/String, this '
                        'node subscribes geometry_msgs/msg/PoseStamped: no message passes')
        assert path == ('/uav2/planned_path: subscription of /stranger uses type '
                        'std_msgs/msg/String, this node publishes nav_msgs/msg/Path: no '
                        'message passes')
        # the replanner still plans from the good /threats publisher
        count = rig.publications()
        rig.publish_threats([])
        assert rig.replan().success
        rig.wait_paths(count + 1)
    finally:
        if stranger is not None:
            stranger.destroy_node()
        rclpy.try_shutdown(context=elsewhere)
        rig.destroy()


def test_a_busy_node_checks_its_peers_after_the_plan_or_a_period_at_most(ros_context):
    """While a plan runs the graph queries wait (they need the interpreter), a period at most."""
    node = Node('watched', context=ros_context)
    probe = Node('probe', context=ros_context)
    try:
        node.create_subscription(MarkerArray, '/threats', lambda _: None, THREATS_SUB_QOS,
                                 event_callbacks=subscription_events())
        probe.create_publisher(MarkerArray, '/threats', BEST_EFFORT)
        busy = [True]
        watch = QosWatch(node, busy=lambda: busy[0])
        deadline = time.monotonic() + TIMEOUT_S
        while not any(i.node_name == 'probe' for i in node.get_publishers_info_by_topic(
                '/threats')):
            assert time.monotonic() < deadline, 'the probe is not discovered'
            time.sleep(0.01)
        assert [watch.check() for _ in range(WATCH_SLICES)] == [[]] * WATCH_SLICES
        told = watch.check()            # still busy, but a period has passed
        assert len(told) == 1 and told[0].startswith('/threats: publisher of /probe has a '
                                                     'QoS that cannot match'), told
        idle = QosWatch(node, busy=lambda: False)
        assert idle.check() == told     # not busy: at once
        busy[0] = False
        assert [watch.check() for _ in range(2 * WATCH_SLICES)] == [[]] * (2 * WATCH_SLICES)
    finally:
        probe.destroy_node()
        node.destroy_node()


def type_name(msg_type) -> str:
    """Return the ROS name of a message class, e.g. ``'nav_msgs/msg/Path'``."""
    return f'{msg_type.__module__.split(".")[0]}/msg/{msg_type.__name__}'


class _Info:
    """The fields of a ``TopicEndpointInfo`` that :func:`mismatch` reads."""

    def __init__(self, msg_type, qos: QoSProfile, name: str = 'peer') -> None:
        self.node_name, self.node_namespace = name, '/alpha'
        self.topic_type, self.qos_profile = type_name(msg_type), qos


def test_mismatch_names_what_keeps_a_peer_away():
    # a subscription of this node: the peer publishes
    own = _Info(MarkerArray, THREATS_SUB_QOS, 'replanner')
    assert mismatch(False, own, _Info(MarkerArray, THREATS_QOS)) is None
    volatile = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    assert mismatch(False, own, _Info(MarkerArray, volatile)) == (
        'publisher of /alpha/peer has a QoS that cannot match (volatile publisher and '
        'transient local subscription): no message passes')
    assert mismatch(False, own, _Info(Path, THREATS_QOS)) == (
        'publisher of /alpha/peer uses type nav_msgs/msg/Path, this node subscribes '
        'visualization_msgs/msg/MarkerArray: no message passes')
    # a publisher of this node: the peer subscribes; a reliable latched one serves all
    own = _Info(Path, PATH_QOS, 'replanner')
    for qos in (BEST_EFFORT, PATH_QOS, QoSProfile(depth=5)):
        assert mismatch(True, own, _Info(Path, qos)) is None
    why = mismatch(True, _Info(Path, BEST_EFFORT, 'replanner'), _Info(Path, PATH_QOS))
    assert why.startswith('subscription of /alpha/peer ') and 'reliab' in why, why
