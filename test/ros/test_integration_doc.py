"""
``docs/INTEGRATION.md`` names only topics and types that exist.

Every ROS topic, service and message type in the doc's code blocks and
inline code spans must be
one of this package's (read from the graph of the real nodes: what they
publish, subscribe and serve) or in :data:`EXTERNAL_TOPICS` /
:data:`EXTERNAL_TYPES` (PX4 uXRCE-DDS and MAVROS names, checked against
their sources when written); and each external name listed must still occur
in the doc. Its Python blocks compile and its parameter YAML is valid
replanner input.
"""

import math
import os
import re
from typing import Dict, Iterator, List, Set, Tuple

from formation_planner_ros.core.curves import Straight
from formation_planner_ros.evaluation.ros_harness import spin_until
from formation_planner_ros.ros.flight_messages import flights_to_path_bytes
from formation_planner_ros.ros.mock_formation import MockFormation
from formation_planner_ros.ros.params import PARAMETERS, settings_from_values
from formation_planner_ros.ros.path_echo import PathEcho
from formation_planner_ros.ros.path_wire import decode_path
from formation_planner_ros.ros.replanner import Replanner
from formation_planner_ros.ros.threat_publisher import ThreatPublisher
import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
import yaml

DOC = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(
    __file__)))), 'docs', 'INTEGRATION.md')
#: Topics of other software the doc names ('*' stands for one name segment).
EXTERNAL_TOPICS = {
    '/fmu/out/vehicle_local_position',       # PX4 dds_topics.yaml (v1.14, v1.15)
    '/fmu/out/vehicle_local_position_v1',    # PX4 v1.16+: MESSAGE_VERSION = 1 suffix
    '/fmu/in/trajectory_setpoint',
    '/fmu/in/offboard_control_mode',
    '/px4_*/fmu/out/vehicle_local_position',  # PX4 multi-vehicle simulation namespaces
    '/mavros/local_position/pose',           # MAVROS local_position plugin
    '/mavros/local_position/odom',
    '/mavros/uas_*/local_position/odom',     # MAVROS multi_uas.launch namespaces
    '/mavros/setpoint_raw/local',            # MAVROS setpoint_raw plugin
}
#: Message types of other packages the doc names.
EXTERNAL_TYPES = {
    'px4_msgs/msg/VehicleLocalPosition',
    'px4_msgs/msg/TrajectorySetpoint',
    'px4_msgs/msg/OffboardControlMode',
    'mavros_msgs/msg/PositionTarget',
}
TIMEOUT_S = 20.0
_DRONE_SEGMENT = re.compile(r'^(uav\d+|<drone>|\{drone\}|\{d\}|\{self\.drone\})$')
_TYPE = re.compile(r'\b([a-z][a-z0-9_]*)/(msg|srv)/([A-Z][A-Za-z0-9]*)\b')
_IMPORT = re.compile(r'^from ([a-z][a-z0-9_]*)\.(msg|srv) import ([\w, ]+)$', re.M)
_QUOTED = re.compile(r"""f?(['"])([^'"\s]*/[^'"\s]*)\1""")
_CLI_NAME = re.compile(r'ros2 (?:topic (?:echo|pub|info|hz)|service call) (\S+)')
_REMAP = re.compile(r'-r (\S+?):=(\S+)')


_FENCED = re.compile(r'^```(\w*)\n(.*?)^```', re.M | re.S)


def _doc() -> str:
    with open(DOC, encoding='utf-8') as stream:
        return stream.read()


def _blocks() -> List[Tuple[str, str]]:
    """Return ``(language, text)`` of every fenced code block of the doc."""
    return _FENCED.findall(_doc())


def _inline_names() -> List[str]:
    """Return the inline code spans of the prose that are names with a slash."""
    prose = _FENCED.sub('', _doc())
    return [span for span in re.findall(r'`([^`\n]+)`', prose)
            if '/' in span and ' ' not in span]


def _looks_like_topic(name: str) -> bool:
    return (re.fullmatch(r'~?/?[A-Za-z_<{][\w<>{}./~]*', name) is not None
            and '.' not in name.replace('{self.drone}', '') and '//' not in name)


def normalise(name: str) -> str:
    """Return a topic name resolved in the root namespace, drones as ``<drone>``."""
    if name.startswith('~/'):
        name = '/replanner/' + name[2:]
    elif not name.startswith('/'):
        name = '/' + name
    parts = ['<drone>' if _DRONE_SEGMENT.match(part) else re.sub(r'\{[^}]*\}', '*', part)
             for part in name.split('/')[1:]]
    return '/' + '/'.join(parts)


def names_in_doc() -> Tuple[Set[str], Set[str]]:
    """Return ``(topic and service names, message types)`` of the code blocks and spans."""
    topics: Set[str] = set()
    types: Set[str] = set()
    for language, text in _blocks():
        types.update('/'.join(m) for m in _TYPE.findall(text))
        for package, kind, names in _IMPORT.findall(text):
            types.update(f'{package}/{kind}/{n.strip()}' for n in names.split(','))
        found: List[str] = [m[1] for m in _QUOTED.findall(text)]
        found += _CLI_NAME.findall(text)
        for source, target in _REMAP.findall(text):
            if not source.startswith('__'):
                found += [source, target]
        topics.update(normalise(n) for n in found if _looks_like_topic(n))
    for span in _inline_names():
        short = re.fullmatch(r'([a-z][a-z0-9_]*)/([A-Z][A-Za-z0-9]*)', span)
        if _TYPE.fullmatch(span):
            types.add(span)
        elif short:   # nav_msgs/Odometry
            types.add(f'{short.group(1)}/msg/{short.group(2)}')
        elif _looks_like_topic(span):
            topics.add(normalise(span))
    types = {t for t in types if not t.startswith(('rclpy/', 'launch/'))}
    return topics, types


def _matches(pattern: str, topic: str) -> bool:
    """Return True when ``topic`` is ``pattern``, a ``*`` standing for one segment's rest."""
    return pattern == topic or re.fullmatch(
        re.escape(pattern).replace(r'\*', r'[^/]+'), topic) is not None


def _graph(node) -> Iterator[Tuple[str, List[str]]]:
    name, namespace = node.get_name(), node.get_namespace()
    for getter in (node.get_publisher_names_and_types_by_node,
                   node.get_subscriber_names_and_types_by_node,
                   node.get_service_names_and_types_by_node):
        yield from getter(name, namespace)


@pytest.fixture
def package_names(ros_context) -> Tuple[Set[str], Set[str]]:
    """Return the topic/service names (normalised) and types of the package's real nodes."""
    nodes = [Replanner(context=ros_context),
             Replanner(context=ros_context, node_name='replanner_odom',
                       parameter_overrides=[Parameter('pose_input', value='odometry')]),
             MockFormation(context=ros_context), ThreatPublisher(context=ros_context),
             PathEcho(context=ros_context)]
    executor = SingleThreadedExecutor(context=ros_context)
    try:
        for node in nodes:
            executor.add_node(node)
        found: Dict[str, Set[str]] = {}

        def complete() -> bool:
            found.clear()
            for node in nodes:
                for topic, types in _graph(node):
                    found.setdefault(topic.replace('/replanner_odom/', '/replanner/'),
                                     set()).update(types)
            return '/uav1/odom' in found and '/replanner/start' in found

        assert spin_until(executor, complete, TIMEOUT_S), sorted(found)
        return ({normalise(t) for t in found},
                {t for types in found.values() for t in types})
    finally:
        executor.shutdown(timeout_sec=2.0)
        for node in nodes:
            node.destroy_node()


def test_every_topic_and_type_in_the_doc_exists(package_names):
    ours_topics, ours_types = package_names
    topics, types = names_in_doc()
    assert {'/<drone>/odom', '/<drone>/planned_path', '/replanner/start',
            '/fmu/out/vehicle_local_position'} <= topics, 'the parser finds the names'
    unknown = {t for t in topics - ours_topics
               if not any(_matches(e, t) for e in EXTERNAL_TOPICS)}
    assert not unknown, f'topics neither of the package nor listed: {unknown}'
    assert not types - ours_types - EXTERNAL_TYPES, types - ours_types - EXTERNAL_TYPES
    assert {'nav_msgs/msg/Odometry', 'nav_msgs/msg/Path', 'std_srvs/srv/Trigger'} <= types
    stale = {e for e in EXTERNAL_TOPICS if not any(_matches(e, t) for t in topics)}
    assert not stale, f'listed but not in the doc: {stale}'
    assert EXTERNAL_TYPES <= types, f'listed but not in the doc: {EXTERNAL_TYPES - types}'


def test_the_python_blocks_compile_and_the_yaml_is_valid_replanner_input():
    blocks = _blocks()
    python = [text for language, text in blocks if language == 'python']
    assert len(python) >= 3
    for text in python:
        compile(text, DOC, 'exec')
    sections = [yaml.safe_load(text) for language, text in blocks if language == 'yaml']
    assert sections
    for section in sections:
        values = section['/**/replanner']['ros__parameters']
        defaults = {spec.name: spec.default for spec in PARAMETERS}
        assert set(values) <= set(defaults)
        settings_from_values({**defaults, **values})


def _doc_function(name: str):
    """Return the function ``name`` of the doc's Python blocks, compiled on its own."""
    for language, text in _blocks():
        match = re.search(rf'^def {name}\(.*?(?=^\S)', text + '\nEND', re.M | re.S)
        if language == 'python' and match:
            namespace: Dict[str, object] = {}
            exec(compile('import bisect\n' + match.group(0), DOC, 'exec'), namespace)
            return namespace[name]
    raise AssertionError(f'no function {name} in the doc')


def test_the_doc_follower_flies_the_stamps_and_holds_an_arrived_drones_one_pose():
    """Its reference: the Path's poses at their stamps, straight between; one pose is held."""
    reference = _doc_function('reference')
    north = Straight(np.zeros(2), np.array([0.0, 10.0]), 10.0)
    for from_s, poses in ((0.0, 21), (15.0, 1)):     # flying, then after its arrival
        data = flights_to_path_bytes({'d': north}, 100 * 10 ** 9, from_s, 'map', 0.5)['d']
        path = decode_path(data)
        times = (path.pose_stamp_ns * 1e-9 - 100.0 + from_s).tolist()     # on the curve's clock
        points = path.xyz[:, :2].tolist()
        x, y, z, w = path.quat_xyzw.T
        yaws = (2.0 * np.arctan2(z, w)).tolist()
        assert len(times) == poses
        for now in (-1.0, 0.0, 3.3, 9.99, 10.0, 30.0):
            xr, yr, vx, vy, yaw = reference(times, points, yaws, now)
            flying = poses > 1 and 0.0 <= now <= 10.0
            at = north(np.array([min(max(now, 0.0), 10.0) if poses > 1 else 10.0]))[0]
            np.testing.assert_allclose((xr, yr), at, atol=1e-9)
            np.testing.assert_allclose((vx, vy), (0.0, 10.0) if flying else (0.0, 0.0),
                                       atol=1e-9)
            assert yaw == pytest.approx(math.pi / 2)


def test_the_name_parser():
    assert normalise("f'{self.drone}/odom'"[2:-1]) == '/<drone>/odom'
    assert normalise('/mavros/uas_{i}/local_position/odom') == \
        '/mavros/uas_*/local_position/odom'
    assert normalise('~/start') == '/replanner/start'
    assert normalise('uav2/planned_path') == '/<drone>/planned_path'
