"""
Recording a flight to a rosbag2 directory (MCAP), with the package's QoS.

:class:`BagRecorder` writes with the pure-Python ``rosbags`` library (no ROS
install needed); :func:`record_from_node` and :func:`create_recorder_node`
take the CDR bytes off live topics (rclpy, imported when called) and write
them as they are, stamped with the node clock (simulated time with
``use_sim_time``). The bag (``metadata.yaml`` version 9 plus one ``.mcap``
file) opens in ``ros2 bag play``, ``ros2 bag info`` and Foxglove. Topics of a
flight: ``/clock``, ``/threats``, ``/<drone>/pose`` (or ``/<drone>/odom``),
``/<drone>/planned_path``, ``/diagnostics`` (see
:mod:`formation_planner_ros.ros.qos`). Times [ns].
"""

import importlib
from pathlib import Path as FilePath
import re
import shutil
import struct
import threading
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

from rosbags.interfaces import (
    Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.typesys import get_typestore, Stores


#: Message types of the package's topics (ROS 2 names).
CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'
THREATS_TYPE = 'visualization_msgs/msg/MarkerArray'
POSE_TYPE = 'geometry_msgs/msg/PoseStamped'
ODOM_TYPE = 'nav_msgs/msg/Odometry'
PATH_TYPE = 'nav_msgs/msg/Path'
DIAGNOSTICS_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'
#: rosbag2 metadata version written (the format of ROS 2 Jazzy).
BAG_VERSION = 9
#: Queue depth of the recorder's subscriptions (messages per topic).
RECORD_DEPTH = 50
#: Distance to the last pose within which a drone counts as arrived [m].
ARRIVAL_TOLERANCE_M = 1.0
#: DiagnosticStatus levels.
LEVEL_NAMES = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
ERROR_LEVEL = 2

NS_PER_S = 1_000_000_000
MARKER_ADD, MARKER_DELETE, MARKER_DELETEALL, MARKER_CYLINDER = 0, 2, 3, 3
DRONE_TOPIC = re.compile(r'^/([^/]+)/(pose|odom|planned_path)$')
_STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}


class BagError(ValueError):
    """A bag that cannot be written or read; ``str(err)`` names the problem in one line."""


def jazzy_typestore():
    """Return the ROS 2 Jazzy typestore of ``rosbags`` (message definitions, CDR codecs)."""
    return get_typestore(Stores.ROS2_JAZZY)


# ---------------------------------------------------------------------- topics


def flight_topics(drones: Sequence[str]) -> Dict[str, str]:
    """
    Return ``{topic: type}`` of a flight of ``drones``: what the demo records.

    ``/clock``, ``/threats``, ``/diagnostics`` and, per drone,
    ``/<drone>/pose`` and ``/<drone>/planned_path``.
    """
    topics = {'/clock': CLOCK_TYPE, '/threats': THREATS_TYPE,
              '/diagnostics': DIAGNOSTICS_TYPE}
    for drone in drones:
        topics[f'/{drone}/pose'] = POSE_TYPE
        topics[f'/{drone}/planned_path'] = PATH_TYPE
    return topics


def _contract_profile(topic: str):
    """Return the publisher QoS profile of ``topic`` in the package's contract, or None."""
    from formation_planner_ros.ros import qos as contract

    fixed = {'/clock': contract.CLOCK_QOS, '/threats': contract.THREATS_QOS,
             '/diagnostics': contract.DIAGNOSTICS_QOS}
    if topic in fixed:
        return fixed[topic]
    suffixes = {'/pose': contract.POSE_QOS, '/planned_path': contract.PATH_QOS,
                '/goal': contract.GOAL_QOS}
    for suffix, profile in suffixes.items():
        if topic.endswith(suffix) and topic.count('/') == 2:
            return profile
    return None


def recording_qos(topic: str):
    """
    Return the rclpy QoS profile the recorder subscribes to ``topic`` with.

    The reliability and durability of the package's contract
    (:mod:`formation_planner_ros.ros.qos`), so latched topics are received
    from a late start as well, with a deeper queue (:data:`RECORD_DEPTH`).
    ``/clock`` and topics outside the contract are subscribed best effort
    and volatile, which matches every publisher.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    profile = _contract_profile(topic)
    if profile is None or topic == '/clock':
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RECORD_DEPTH,
                          reliability=ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.VOLATILE)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(RECORD_DEPTH, profile.depth),
                      reliability=profile.reliability, durability=profile.durability)


def rosbags_qos(profile) -> Qos:
    """Return an rclpy ``QoSProfile`` as the ``rosbags`` Qos written to the bag metadata."""
    def duration(value) -> QosTime:
        sec, nsec = divmod(int(value.nanoseconds), NS_PER_S)
        return QosTime(sec=sec, nsec=nsec)

    def member(enum, policy):
        return enum.__members__.get(policy.name, enum.UNKNOWN)

    return Qos(history=member(QosHistory, profile.history), depth=int(profile.depth),
               reliability=member(QosReliability, profile.reliability),
               durability=member(QosDurability, profile.durability),
               deadline=duration(profile.deadline), lifespan=duration(profile.lifespan),
               liveliness=member(QosLiveliness, profile.liveliness),
               liveliness_lease_duration=duration(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def contract_offered_qos(topics: Mapping[str, str]) -> Dict[str, List[Qos]]:
    """
    Return the offered QoS profiles of ``topics`` to store in the bag metadata.

    The publisher profiles of the package's contract, so that ``ros2 bag
    play`` replays ``/threats``, the poses and the paths transient-local
    (latched) and the rest volatile; topics outside the contract get none
    (rosbag2's defaults). Needs rclpy.
    """
    offered: Dict[str, List[Qos]] = {}
    for topic in topics:
        profile = _contract_profile(topic)
        if profile is not None:
            offered[topic] = [rosbags_qos(profile)]
    return offered


# ---------------------------------------------------------------------- writer


def _looks_like_bag(path: FilePath) -> bool:
    """Return True when ``path`` is a directory holding only a rosbag2's files."""
    if not path.is_dir():
        return False
    entries = list(path.iterdir())
    # nothing else: a folder that also holds other files or folders is not removed
    return bool(entries) and all(
        p.is_file() and (p.name == 'metadata.yaml'
                         or p.name.endswith(('.mcap', '.db3', '.db3-shm', '.db3-wal')))
        for p in entries)


class BagRecorder:
    """
    Writes serialised messages to a new rosbag2 directory (MCAP storage by default).

    ``BagRecorder(path, topics)`` with ``topics`` ``{topic: type}`` (ROS 2
    type names such as ``'nav_msgs/msg/Path'``), then :meth:`write` for each
    message, then :meth:`close` (or use it as a context manager). Every
    topic is registered when the bag opens, so it appears in the metadata
    even without messages. ``offered_qos`` maps topics to the QoS profiles
    stored in the metadata (see :func:`contract_offered_qos`). ``overwrite``
    replaces an existing bag at ``path`` (only a directory that looks like a
    bag is removed). Thread-safe: nodes may write from several executor
    threads. A write after :meth:`close` is dropped and counted in
    :attr:`dropped` (a callback that raced the shutdown).
    """

    def __init__(self, path, topics: Mapping[str, str],
                 offered_qos: Optional[Mapping[str, Union[Qos, Sequence[Qos]]]] = None,
                 storage: str = 'mcap', overwrite: bool = False) -> None:
        """Create the bag directory ``path`` and register ``topics``; raise BagError."""
        if storage not in _STORAGES:
            raise BagError(f'storage {storage!r} is not one of {sorted(_STORAGES)}')
        if not topics:
            raise BagError('a bag needs at least one topic')
        self.path = FilePath(path)
        self.topics: Dict[str, str] = dict(topics)
        self.counts: Dict[str, int] = dict.fromkeys(self.topics, 0)
        self.dropped = 0
        self._lock = threading.Lock()
        if self.path.exists():
            if not overwrite:
                raise BagError(f'{self.path} exists already (a bag is never overwritten '
                               'unless overwrite=True)')
            if not _looks_like_bag(self.path):
                raise BagError(f'{self.path} exists and is not a rosbag2 directory: '
                               'not removed')
            shutil.rmtree(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        store = jazzy_typestore()
        try:
            self._writer = Writer(self.path, version=BAG_VERSION,
                                  storage_plugin=_STORAGES[storage])
            self._writer.set_custom_data('recorded_by', 'formation_planner_ros.tools.bag')
            self._writer.open()
        except (WriterError, OSError) as err:
            raise BagError(f'{self.path}: cannot create the bag: {err}') from None
        self._connections = {}
        try:
            for topic, msgtype in self.topics.items():
                profiles = (offered_qos or {}).get(topic, ())
                if isinstance(profiles, Qos):
                    profiles = [profiles]
                self._connections[topic] = self._writer.add_connection(
                    topic, msgtype, typestore=store, offered_qos_profiles=list(profiles))
        except Exception as err:  # unknown type name, bad topic: nothing half-written stays
            self._writer.close()
            shutil.rmtree(self.path, ignore_errors=True)
            raise BagError(f'{self.path}: cannot register the topics: {err}') from None
        self._open = True

    @property
    def is_open(self) -> bool:
        """Return True until :meth:`close`."""
        return self._open

    def write(self, topic: str, t_ns: int, cdr_bytes: Union[bytes, memoryview]) -> None:
        """
        Append one CDR-serialised message of ``topic`` received at ``t_ns`` [ns].

        Raises BagError for a topic that was not registered or a negative time.
        """
        connection = self._connections.get(topic)
        if connection is None:
            raise BagError(f'topic {topic!r} is not registered in the bag')
        t_ns = int(t_ns)
        if t_ns < 0:
            raise BagError(f'{topic}: negative timestamp {t_ns} ns')
        with self._lock:
            if not self._open:
                self.dropped += 1
                return
            self._writer.write(connection, t_ns, bytes(cdr_bytes))
            self.counts[topic] += 1

    def close(self) -> None:
        """Finish the bag (writes ``metadata.yaml``); later calls do nothing."""
        with self._lock:
            if self._open:
                self._open = False
                self._writer.close()

    def __enter__(self) -> 'BagRecorder':
        """Return the recorder itself."""
        return self

    def __exit__(self, *exc_info) -> None:
        """Close the bag, also when the block raised."""
        self.close()


# ------------------------------------------------------------------ from a node


def _message_class(msgtype: str):
    """Return the rclpy message class of a ROS 2 type name (``'pkg/msg/Name'``)."""
    package, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def clock_message_ns(cdr_bytes: bytes) -> int:
    """Return the time [ns] a serialised rosgraph_msgs/Clock carries (0 when unreadable)."""
    if len(cdr_bytes) < 12 or cdr_bytes[0] != 0 or cdr_bytes[1] not in (0, 1):
        return 0
    sec, nanosec = struct.unpack_from('<iI' if cdr_bytes[1] == 1 else '>iI', cdr_bytes, 4)
    return max(0, sec * NS_PER_S + nanosec)


class BagTap:
    """
    The raw subscriptions of one node that feed a :class:`BagRecorder`.

    Each message is written with the node clock's time of reception. With
    ``use_sim_time`` a message that arrives before the first ``/clock``
    (the node clock still reads 0, typically a latched topic) is held back
    and written with the first valid time (the first ``/clock`` message
    gives it), so the bag's timestamps never jump from 0 to the simulated
    time. :meth:`close` destroys the subscriptions and writes what is still
    held back (at 0 when no clock ever came).
    """

    def __init__(self, node, recorder: BagRecorder) -> None:
        """Attach to ``node``; subscriptions are added by :func:`record_from_node`."""
        self.node = node
        self.recorder = recorder
        self.subscriptions: List[Any] = []
        self._pending: List[Tuple[str, bytes]] = []
        self._lock = threading.Lock()
        self._closed = False

    @property
    def pending(self) -> int:
        """Return how many messages wait for the first valid clock time."""
        return len(self._pending)

    def on_message(self, topic: str, data: bytes) -> None:
        """Write one raw message of ``topic`` stamped with the node clock (a callback)."""
        now_ns = self.node.get_clock().now().nanoseconds
        if now_ns <= 0 and self.recorder.topics.get(topic) == CLOCK_TYPE:
            now_ns = clock_message_ns(data)  # the time the node's clock is about to take
        with self._lock:
            if now_ns <= 0:
                self._pending.append((topic, bytes(data)))
                return
            held, self._pending = self._pending, []
        for held_topic, held_data in held:
            self.recorder.write(held_topic, now_ns, held_data)
        self.recorder.write(topic, now_ns, data)

    def close(self) -> None:
        """Destroy the subscriptions and write held-back messages; later calls do nothing."""
        if self._closed:
            return
        self._closed = True
        for subscription in self.subscriptions:
            self.node.destroy_subscription(subscription)
        self.subscriptions.clear()
        with self._lock:
            held, self._pending = self._pending, []
        now_ns = max(0, self.node.get_clock().now().nanoseconds)
        for topic, data in held:
            self.recorder.write(topic, now_ns, data)


def record_from_node(node, recorder: BagRecorder, topics: Optional[Mapping[str, str]] = None,
                     qos_for_topic: Optional[Callable[[str], Any]] = None) -> BagTap:
    """
    Subscribe ``node`` to ``topics`` with ``raw=True`` and write every message to ``recorder``.

    ``topics`` defaults to the recorder's; the received CDR bytes are
    written as they are, stamped with the node clock (simulated time when
    the node has ``use_sim_time``). ``qos_for_topic(topic)`` gives each
    subscription's rclpy QoS profile (default :func:`recording_qos`: the
    package's contract). Returns the :class:`BagTap`; close it before the
    recorder. Needs rclpy; the node's executor must spin.
    """
    topics = dict(recorder.topics if topics is None else topics)
    qos_for_topic = qos_for_topic or recording_qos
    tap = BagTap(node, recorder)
    for topic, msgtype in topics.items():
        if topic not in recorder.topics:
            raise BagError(f'topic {topic!r} is not registered in the recorder')
        tap.subscriptions.append(node.create_subscription(
            _message_class(msgtype), topic,
            lambda data, name=topic: tap.on_message(name, data),
            qos_for_topic(topic), raw=True))
    return tap


def create_recorder_node(recorder: BagRecorder, *, context=None, use_sim_time: bool = True,
                         name: str = 'bag_recorder',
                         qos_for_topic: Optional[Callable[[str], Any]] = None):
    """
    Return ``(node, tap)``: a new rclpy node recording all of ``recorder``'s topics.

    With ``use_sim_time`` (default) the bag's timestamps are the simulated
    time of ``/clock``. Add the node to an executor; afterwards call
    ``tap.close()``, ``node.destroy_node()``, then ``recorder.close()``.
    """
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    node = Node(name, context=context, parameter_overrides=[
        Parameter('use_sim_time', Parameter.Type.BOOL, bool(use_sim_time))])
    return node, record_from_node(node, recorder, qos_for_topic=qos_for_topic)
