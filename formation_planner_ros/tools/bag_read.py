"""
Reading a recorded flight back: any rosbag2 directory with the package's topics.

:func:`read_flight` reads MCAP or sqlite3 bags with ``rosbags`` (no rclpy)
into a :class:`Flight`: per drone its pose track (from ``/<drone>/pose`` or
``/<drone>/odom``), the paths it received, the threat set over time and the
``/diagnostics`` statuses. Arrays in seconds [s] of ROS time, metres [m],
radians [rad].
"""

from dataclasses import dataclass, field
import math
from pathlib import Path as FilePath
import re
from typing import Any, Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple

from formation_planner_ros.core.model import Threat, THREAT_KINDS
from formation_planner_ros.tools.bag_record import (
    BagError, CLOCK_TYPE, DIAGNOSTICS_TYPE, DRONE_TOPIC, jazzy_typestore, LEVEL_NAMES,
    MARKER_ADD, MARKER_CYLINDER, MARKER_DELETE, MARKER_DELETEALL, NS_PER_S, ODOM_TYPE,
    PATH_TYPE, POSE_TYPE, THREATS_TYPE)
import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag2 import ReaderError
from rosbags.serde import SerdeError

# ---------------------------------------------------------------------- values


@dataclass
class PoseTrack:
    """A drone's recorded poses: stamps ``t`` [s], positions ``xy`` [m] (n, 2), ``yaw`` [rad]."""

    topic: str
    t: np.ndarray
    xy: np.ndarray
    yaw: np.ndarray

    def __len__(self) -> int:
        """Return the number of poses."""
        return int(len(self.t))


class PlannedPath(NamedTuple):
    """
    One received plan of a drone.

    ``received_s`` the bag time of reception [s], ``stamp_ns`` the Path's
    header stamp [ns], ``t`` the poses' times from the first pose's stamp
    [s], ``xy`` the positions [m] (n, 2).
    """

    received_s: float
    stamp_ns: int
    t: np.ndarray
    xy: np.ndarray


@dataclass(frozen=True)
class ThreatSet:
    """The threats known from time ``t_s`` [s] on (after one ``/threats`` array)."""

    t_s: float
    threats: Tuple[Threat, ...]


@dataclass(frozen=True)
class StatusRecord:
    """One DiagnosticStatus: time [s], level (0 OK, 1 WARN, 2 ERROR, 3 STALE), texts."""

    t_s: float
    level: int
    name: str
    message: str
    hardware_id: str = ''

    @property
    def level_name(self) -> str:
        """Return ``'OK'``, ``'WARN'``, ``'ERROR'`` or ``'STALE'``."""
        return LEVEL_NAMES.get(self.level, str(self.level))


@dataclass
class Flight:
    """
    What a bag holds of a flight, as numpy arrays (times [s] of ROS time, lengths [m]).

    ``topics`` maps every topic of the bag to ``(type, message count)``;
    ``warnings`` lists what was skipped while reading (one line each).
    """

    path: str
    drones: Tuple[str, ...]
    poses: Dict[str, PoseTrack] = field(default_factory=dict)
    plans: Dict[str, List[PlannedPath]] = field(default_factory=dict)
    threat_sets: List[ThreatSet] = field(default_factory=list)
    statuses: List[StatusRecord] = field(default_factory=list)
    clock_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    frame_id: str = ''
    topics: Dict[str, Tuple[str, int]] = field(default_factory=dict)
    warnings: List[str] = field(default_factory=list)

    @property
    def t0_s(self) -> float:
        """Return the flight's time origin [s]: the first pose stamp (else the first message)."""
        firsts = [track.t[0] for track in self.poses.values() if len(track)]
        if not firsts:
            firsts = ([s.t_s for s in self.threat_sets[:1]] + [s.t_s for s in self.statuses[:1]]
                      + [p.received_s for plans in self.plans.values() for p in plans[:1]]
                      + list(self.clock_s[:1]))
        return float(min(firsts)) if firsts else 0.0

    def threats_at(self, t_s: float) -> Tuple[Threat, ...]:
        """Return the threats known at ``t_s`` [s]: the latest set from no later (none before)."""
        current: Tuple[Threat, ...] = ()
        for threat_set in self.threat_sets:
            if threat_set.t_s <= t_s:
                current = threat_set.threats
        return current

    def threats_seen(self) -> List[Threat]:
        """Return every distinct threat state seen (a moved threat once per position)."""
        seen: Dict[Tuple, Threat] = {}
        for threat_set in self.threat_sets:
            for threat in threat_set.threats:
                key = (threat.id, threat.center, threat.radius)
                seen.setdefault(key, threat)
        return list(seen.values())


# ---------------------------------------------------------------------- reader


class _Unreadable(ValueError):
    """A message of the bag that cannot be taken as it is (it is skipped, and counted)."""


def _stamp_ns(header) -> int:
    """Return a header's stamp [ns] (0 when unset); _Unreadable for one that is no time."""
    sec, nanosec = int(header.stamp.sec), int(header.stamp.nanosec)
    if sec < 0 or not 0 <= nanosec < NS_PER_S:
        raise _Unreadable(f'stamp sec={sec}, nanosec={nanosec} is not a time')
    return sec * NS_PER_S + nanosec


def _yaw(q) -> float:
    """Return the yaw [rad] of a quaternion message (0 for a zero quaternion)."""
    norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    if not norm > 1e-9:
        return 0.0
    x, y, z, w = q.x / norm, q.y / norm, q.z / norm, q.w / norm
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _level(value) -> int:
    """Return a DiagnosticStatus level as an int (rclpy gives bytes, rosbags an int)."""
    if isinstance(value, (bytes, bytearray)):
        return int(value[0]) if value else 0
    return int(value)


def _natural_key(name: str):
    """Sort ``uav2`` before ``uav10``."""
    return [int(part) if part.isdigit() else part for part in re.split(r'(\d+)', name)]


def discover_drones(topics: Mapping[str, Any]) -> Tuple[str, ...]:
    """Return the drone names of ``/<drone>/pose|odom|planned_path`` topics, naturally sorted."""
    names = {m.group(1) for m in map(DRONE_TOPIC.match, topics) if m}
    return tuple(sorted(names, key=_natural_key))


def _one_line(err: Exception) -> str:
    """Return an error's text on one line (a YAML error spans several)."""
    return ' '.join(str(err).split())


def _apply_markers(current: Dict[str, Threat], msg, stamp_s: float,
                   warnings: List[str]) -> Dict[str, Threat]:
    """Return the threat set after one MarkerArray (the package's ``/threats`` contract)."""
    threats = dict(current)
    for marker in msg.markers:
        name = f'{marker.ns}/{marker.id}'
        if marker.action == MARKER_DELETEALL:
            threats.clear()
        elif marker.action == MARKER_DELETE:
            threats.pop(name, None)
        elif marker.action == MARKER_ADD:
            p, diameter = marker.pose.position, float(marker.scale.x)
            if (marker.ns not in THREAT_KINDS or marker.type != MARKER_CYLINDER
                    or not (diameter > 0.0 and math.isfinite(diameter))
                    or not (math.isfinite(p.x) and math.isfinite(p.y))):
                warnings.append(f'/threats at {stamp_s:.3f} s: marker {name} is not a threat '
                                f'(ns strike/detection, CYLINDER, scale.x > 0): skipped')
                continue
            threats[name] = Threat(id=name, kind=marker.ns, center=(float(p.x), float(p.y)),
                                   radius=0.5 * diameter)
    return threats


def _check_bag_path(path: FilePath) -> None:
    """Raise BagError naming the problem when ``path`` is not a rosbag2 directory."""
    if not path.exists():
        raise BagError(f'{path}: no such bag directory')
    if path.is_file():
        hint = (' (give the folder that holds it and its metadata.yaml)'
                if path.suffix in ('.mcap', '.db3') else '')
        raise BagError(f'{path}: is a file, not a rosbag2 directory{hint}')
    if not (path / 'metadata.yaml').is_file():
        raise BagError(f'{path}: not a rosbag2 directory (no metadata.yaml; a recording '
                       'that was not closed has none: `ros2 bag reindex` rebuilds it)')


def read_flight(path, drones: Optional[Sequence[str]] = None) -> Flight:
    """
    Return the :class:`Flight` recorded in the rosbag2 directory ``path`` (MCAP or sqlite3).

    ``drones`` defaults to every drone with a ``/<drone>/pose``, ``odom`` or
    ``planned_path`` topic (a drone in a namespace, ``/alpha/uav1/pose``, is
    read when named: ``drones=['alpha/uav1']``; its threats then come from
    ``/alpha/threats`` when the bag has no ``/threats``). Pose times are the
    header stamps (the bag's receive time where a stamp is zero);
    ``/<drone>/pose`` is used when the bag has it, else ``/<drone>/odom``.
    Messages are deserialised with the
    definitions stored in the bag (the ROS 2 Jazzy ones when it has none):
    no ROS install is needed. Raises :class:`BagError` for a missing path,
    a folder that is not a bag, a bag that cannot be read or one without
    any drone's topics.
    """
    path = FilePath(path)
    _check_bag_path(path)
    try:
        reader = AnyReader([path], default_typestore=jazzy_typestore())
        reader.open()
    except (AnyReaderError, OSError, KeyError, ValueError) as err:
        raise BagError(f'{path}: cannot read the bag: {_one_line(err)}') from None
    try:
        return _read(reader, str(path), drones)
    except (AnyReaderError, ReaderError, SerdeError) as err:
        raise BagError(f'{path}: cannot read the bag: {_one_line(err)}') from None
    finally:
        reader.close()


def _read(reader, path: str, drones: Optional[Sequence[str]]) -> Flight:
    """Read an open AnyReader into a Flight."""
    topics = {name: (info.msgtype or '?', int(info.msgcount))
              for name, info in reader.topics.items()}
    if drones is None:
        drones = discover_drones(topics)
        if not drones:
            shown = ', '.join(sorted(topics)[:6]) + (', ...' if len(topics) > 6 else '')
            raise BagError(f'{path}: no /<drone>/pose, /<drone>/odom or /<drone>/planned_path '
                           f'topic (the bag has: {shown or "no topics"})')
    flight = Flight(path=path, drones=tuple(drones), topics=topics)
    missing = [d for d in flight.drones
               if not any(f'/{d}/{kind}' in topics for kind in ('pose', 'odom', 'planned_path'))]
    if missing:
        raise BagError(f'{path}: no pose, odom or planned_path topic of drone(s) '
                       f'{", ".join(missing)}')
    pose_topics: Dict[str, Tuple[str, str]] = {}
    for drone in flight.drones:
        for topic, wanted in ((f'/{drone}/pose', POSE_TYPE), (f'/{drone}/odom', ODOM_TYPE)):
            msgtype = topics.get(topic, (None,))[0]
            if msgtype is None:
                continue
            if msgtype != wanted:
                flight.warnings.append(f'{topic}: type {msgtype} is not {wanted}: skipped')
                continue
            pose_topics[topic] = (drone, msgtype)
            break
    plan_topics = {}
    for drone in flight.drones:
        topic = f'/{drone}/planned_path'
        msgtype = topics.get(topic, (None,))[0]
        if msgtype == PATH_TYPE:
            plan_topics[topic] = drone
        elif msgtype is not None:
            flight.warnings.append(f'{topic}: type {msgtype} is not {PATH_TYPE}: skipped')
    # the threats: /threats, or those of the drones' namespace (/alpha/threats for alpha/uav1)
    spaces = sorted({d.rsplit('/', 1)[0] for d in flight.drones if '/' in d})
    threat_topic = '/threats' if '/threats' in topics or not spaces else next(
        (f'/{ns}/threats' for ns in spaces if f'/{ns}/threats' in topics), '/threats')
    wanted_types = {threat_topic: THREATS_TYPE, '/diagnostics': DIAGNOSTICS_TYPE,
                    '/clock': CLOCK_TYPE}
    for topic, msgtype in wanted_types.items():
        if topic in topics and topics[topic][0] != msgtype:
            flight.warnings.append(f'{topic}: type {topics[topic][0]} is not {msgtype}: '
                                   'skipped')
    connections = [c for c in reader.connections
                   if c.topic in pose_topics or c.topic in plan_topics
                   or wanted_types.get(c.topic) == c.msgtype]
    samples: Dict[str, List[Tuple[int, float, float, float]]] = {
        drone: [] for drone in flight.drones}
    plans: Dict[str, List[PlannedPath]] = {drone: [] for drone in flight.drones}
    threats: Dict[str, Threat] = {}
    clock: List[int] = []
    frames = set()
    skipped: Dict[str, List] = {}       # topic: [count, the first one's time and reason]
    for connection, t_ns, raw in reader.messages(connections=connections):
        topic = connection.topic
        try:
            _take(reader.deserialize(raw, connection.msgtype),
                  '/threats' if topic == threat_topic else topic, t_ns, pose_topics,
                  plan_topics, samples, plans, threats, clock, frames, flight)
        except (AnyReaderError, SerdeError, _Unreadable, ValueError, IndexError,
                AttributeError) as err:
            entry = skipped.setdefault(topic, [0, t_ns, str(err)])
            entry[0] += 1
    for topic, (count, t_ns, reason) in sorted(skipped.items()):
        flight.warnings.append(f'{topic}: {count} message(s) that cannot be read skipped (the '
                               f'first at t = {t_ns / NS_PER_S:.3f} s: {reason})')
    _finish(flight, samples, plans, clock, frames, pose_topics)
    return flight


def _take(msg, topic: str, t_ns: int, pose_topics, plan_topics, samples, plans, threats,
          clock, frames, flight: Flight) -> None:
    """Add one deserialised message of ``topic`` to what is read; _Unreadable if it cannot be."""
    if topic in pose_topics:
        drone, msgtype = pose_topics[topic]
        pose = msg.pose.pose if msgtype == ODOM_TYPE else msg.pose
        stamp = _stamp_ns(msg.header) or t_ns
        x, y = float(pose.position.x), float(pose.position.y)
        if not (math.isfinite(x) and math.isfinite(y)):
            raise _Unreadable(f'position ({x}, {y}) is not finite')
        frames.add(msg.header.frame_id)
        samples[drone].append((stamp, x, y, _yaw(pose.orientation)))
    elif topic in plan_topics:
        plans[plan_topics[topic]].append(_planned_path(msg, t_ns))
    elif topic == '/threats':
        stamp = (_stamp_ns(msg.markers[0].header) if msg.markers else 0) or t_ns
        current = _apply_markers(threats, msg, stamp / NS_PER_S, flight.warnings)
        threats.clear()
        threats.update(current)
        flight.threat_sets.append(ThreatSet(stamp / NS_PER_S, tuple(threats.values())))
    elif topic == '/diagnostics':
        stamp = (_stamp_ns(msg.header) or t_ns) / NS_PER_S
        for status in msg.status:
            flight.statuses.append(StatusRecord(
                stamp, _level(status.level), str(status.name), str(status.message),
                str(status.hardware_id)))
    elif topic == '/clock':
        clock.append(int(msg.clock.sec) * NS_PER_S + int(msg.clock.nanosec))


def _finish(flight: Flight, samples, plans, clock, frames, pose_topics) -> None:
    """Put the messages read into ``flight``: its pose tracks, plans, clock and frame."""
    for drone in flight.drones:
        rows = sorted(samples[drone])
        topic = next((t for t, (d, _) in pose_topics.items() if d == drone), '')
        if rows:
            stamps, xs, ys, yaws = zip(*rows)
            flight.poses[drone] = PoseTrack(
                topic, np.array(stamps, dtype=np.int64) / NS_PER_S,
                np.column_stack([xs, ys]).astype(float), np.array(yaws, dtype=float))
        else:
            flight.poses[drone] = PoseTrack(topic, np.zeros(0), np.zeros((0, 2)), np.zeros(0))
        flight.plans[drone] = plans[drone]
    flight.clock_s = np.array(clock, dtype=np.int64) / NS_PER_S
    frames.discard('')
    flight.frame_id = sorted(frames)[0] if frames else ''
    if len(frames) > 1:
        flight.warnings.append(f'poses in several frames {sorted(frames)}: drawn as one')


def _planned_path(msg, t_ns: int) -> PlannedPath:
    """Return a deserialised nav_msgs/Path as a PlannedPath received at ``t_ns`` [ns]."""
    poses = msg.poses
    if not poses:
        return PlannedPath(t_ns / NS_PER_S, _stamp_ns(msg.header), np.zeros(0),
                           np.zeros((0, 2)))
    stamps = np.array([_stamp_ns(p.header) for p in poses], dtype=np.int64)
    xy = np.array([(p.pose.position.x, p.pose.position.y) for p in poses], dtype=float)
    return PlannedPath(t_ns / NS_PER_S, _stamp_ns(msg.header),
                       (stamps - stamps[0]) / NS_PER_S, xy)
