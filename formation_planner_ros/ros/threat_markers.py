"""
The threat topic's markers and the planning core's threats.

Pure functions: no node, no I/O. Threat topic contract (``threats``,
``visualization_msgs/MarkerArray``): one CYLINDER marker per threat, ``ns``
``'strike'`` or ``'detection'``, ``id`` unique within its ``ns``,
``pose.position`` the centre, ``scale.x`` = ``scale.y`` the diameter,
``header.frame_id`` the planning frame. ADD adds or moves a threat, DELETE
removes it, DELETEALL clears all. Inside the node a threat is named
``f'{ns}/{id}'``. An invalid ADD marker is skipped (with its reason) and a
threat it would have replaced keeps its last valid state; an array with any
rejected marker applies none of its DELETE or DELETEALL actions; an array of
more threats than the node accepts is rejected whole (:class:`MessageError`).
Coordinates and radii beyond :data:`COORDINATE_LIMIT_M` are refused as
corrupt.
"""

from dataclasses import dataclass
import difflib
import re
from typing import Dict, Iterable, List, Optional, Tuple, Union

from builtin_interfaces.msg import Time
from formation_planner_ros.core.model import (
    COORDINATE_LIMIT_M, DETECTION, STRIKE, Threat, THREAT_KINDS)
from formation_planner_ros.ros.conversions import all_finite, check_frame, checked_xy, MessageError
from formation_planner_ros.ros.marker_wire import WireMarker, WireMarkerArray
from visualization_msgs.msg import Marker, MarkerArray

#: Largest accepted difference between ``scale.x`` and ``scale.y`` [m].
SCALE_TOLERANCE_M = 1e-3
#: Height of the cylinders drawn for threats [m] (display only).
MARKER_HEIGHT_M = 20.0
_INT32_MAX = 2 ** 31 - 1

_COLORS = {
    STRIKE: (0.9, 0.1, 0.1, 0.5),
    DETECTION: (1.0, 0.8, 0.0, 0.3),
}


@dataclass(frozen=True)
class RejectedMarker:
    """A marker that was not applied, and why."""

    ns: str
    marker_id: int
    reason: str

    def __str__(self) -> str:
        """Return ``'ns/id: reason'``."""
        return f'marker {self.ns!r}/{self.marker_id}: {self.reason}'


def threat_id(ns: str, marker_id: int) -> str:
    """Return the node's name of the threat drawn by marker ``ns``/``marker_id``."""
    return f'{ns}/{marker_id}'


def _unknown_ns(ns: str) -> str:
    """Return the message for an unknown marker namespace, with a did-you-mean."""
    close = difflib.get_close_matches(ns, THREAT_KINDS, n=1, cutoff=0.5)
    hint = f"; did you mean '{close[0]}'?" if close else ''
    return f'unknown ns {ns!r}{hint} (expected one of {THREAT_KINDS})'


def marker_to_threat(marker: Union[Marker, WireMarker], frame_id: str) -> Threat:
    """
    Return the threat an ADD marker describes (a Marker or the replanner's reading of one).

    Raises :class:`MessageError` naming the problem when the marker is not a
    valid threat in the planning frame ``frame_id``.
    """
    if marker.ns not in THREAT_KINDS:
        raise MessageError(_unknown_ns(marker.ns))
    if marker.type != Marker.CYLINDER:
        raise MessageError(f'type {marker.type} is not CYLINDER ({Marker.CYLINDER})')
    check_frame(marker.header.frame_id, frame_id)
    x, y = checked_xy(marker.pose.position, 'centre')
    sx, sy = marker.scale.x, marker.scale.y
    if not all_finite(sx, sy):
        raise MessageError(f'diameter scale.x={sx}, scale.y={sy} is not finite')
    if sx <= 0.0:
        raise MessageError(f'diameter scale.x={sx} must be > 0 m')
    if sx > 2.0 * COORDINATE_LIMIT_M:
        raise MessageError(f'diameter scale.x={sx} is beyond {2.0 * COORDINATE_LIMIT_M:g} m')
    if abs(sx - sy) > SCALE_TOLERANCE_M:
        raise MessageError(f'scale.x={sx} and scale.y={sy} differ: a threat is a circle')
    return Threat(id=threat_id(marker.ns, marker.id), kind=marker.ns,
                  center=(x, y), radius=0.5 * float(sx))


def apply_marker_array(current: Dict[str, Threat], msg: Union[MarkerArray, WireMarkerArray],
                       frame_id: str, max_threats: Optional[int] = None
                       ) -> Tuple[Dict[str, Threat], List[RejectedMarker]]:
    """
    Return the threat set after ``msg``, and the markers that were not applied.

    ``msg`` is a MarkerArray or what
    :func:`~formation_planner_ros.ros.marker_wire.decode_marker_array` reads
    of one (the replanner's raw subscription). ``current`` maps threat
    names (``'ns/id'``) to threats and is not modified. Markers apply in
    order: DELETEALL clears, DELETE removes (a missing threat is no error),
    ADD adds or moves. An invalid marker is skipped with its reason and the
    valid ADDs still apply, but then the array's DELETEALL and DELETE
    markers are *not* applied (each is reported): an array with a typo must
    never remove threats, so the previous threats stay. When one array adds
    the same threat twice, the last marker wins and the earlier one is
    reported.

    Raises :class:`MessageError` (and applies nothing) when the array has
    more than ``2 * max_threats + 1`` markers or its result more than
    ``max_threats`` threats.
    """
    if max_threats is not None and len(msg.markers) > 2 * max_threats + 1:
        raise MessageError(f'MarkerArray of {len(msg.markers)} markers: more than the '
                           f'max_threats={max_threats} threats the node accepts; '
                           'rejected whole, threat set unchanged')
    made = [_threat_or_error(m, frame_id) for m in msg.markers]
    failsafe = any(_invalid(m, threat) for m, threat in zip(msg.markers, made))
    threats = dict(current)
    rejected: List[RejectedMarker] = []
    skipped: List[RejectedMarker] = []
    added_here: Dict[str, int] = {}
    for marker, threat in zip(msg.markers, made):
        if failsafe and marker.action in (Marker.DELETEALL, Marker.DELETE):
            what = 'DELETEALL' if marker.action == Marker.DELETEALL else 'DELETE'
            skipped.append(RejectedMarker(marker.ns, marker.id, f'{what} not applied: '
                                          'another marker of this array was rejected, so the '
                                          'previous threats stay'))
            continue
        if marker.action == Marker.DELETEALL:
            threats.clear()
            added_here.clear()
        elif marker.action == Marker.DELETE:
            if marker.ns not in THREAT_KINDS:
                rejected.append(RejectedMarker(marker.ns, marker.id,
                                               f'DELETE of an {_unknown_ns(marker.ns)}'))
                continue
            threats.pop(threat_id(marker.ns, marker.id), None)
            added_here.pop(threat_id(marker.ns, marker.id), None)
        elif isinstance(threat, MessageError):        # an ADD that is not a threat
            name = threat_id(marker.ns, marker.id)
            reason = str(threat)
            if name in current:
                threats[name] = current[name]
                reason += '; the threat keeps its last valid state'
            rejected.append(RejectedMarker(marker.ns, marker.id, reason))
        elif threat is not None:                        # an ADD
            if threat.id in added_here:
                rejected.append(RejectedMarker(
                    marker.ns, marker.id,
                    'duplicate id in one MarkerArray: the later marker is used'))
            added_here[threat.id] = marker.id
            threats[threat.id] = threat
        else:
            rejected.append(RejectedMarker(marker.ns, marker.id,
                                           f'unknown action {marker.action}'))
    if max_threats is not None and len(threats) > max_threats:
        raise MessageError(f'MarkerArray gives {len(threats)} threats: more than '
                           f'max_threats={max_threats}; rejected whole, threat set unchanged')
    return threats, rejected + skipped


def _threat_or_error(marker: Union[Marker, WireMarker],
                     frame_id: str) -> Union[Threat, MessageError, None]:
    """Return an ADD marker's threat, or the MessageError that refuses it; None for others."""
    if marker.action != Marker.ADD:
        return None
    try:
        return marker_to_threat(marker, frame_id)
    except MessageError as err:
        return err


def _invalid(marker: Union[Marker, WireMarker],
             threat: Union[Threat, MessageError, None]) -> bool:
    """Return True for a marker that :func:`apply_marker_array` rejects (``threat``: its own)."""
    if marker.action == Marker.DELETEALL:
        return False
    if marker.action == Marker.DELETE:
        return marker.ns not in THREAT_KINDS
    return not isinstance(threat, Threat)


def marker_ids(threats: Iterable[Threat]) -> Dict[str, Tuple[str, int]]:
    """
    Return ``{threat.id: (ns, marker id)}``, unique within each ``ns``.

    A threat named ``'ns/N'`` keeps ``N`` (these names are served first);
    otherwise the trailing number of its name is used (``'T3'`` -> 3), else
    the lowest free id. Collisions get the lowest free id, in the order given.
    """
    threats = list(threats)
    used: Dict[str, set] = {}
    result: Dict[str, Tuple[str, int]] = {}
    for exact in (True, False):
        for threat in threats:
            wanted = _wanted_marker_id(threat, exact)
            kind_used = used.setdefault(threat.kind, set())
            if threat.id not in result and wanted is not None and wanted not in kind_used:
                kind_used.add(wanted)
                result[threat.id] = (threat.kind, wanted)
    for threat in threats:
        if threat.id in result:
            continue
        kind_used = used[threat.kind]
        free = 0
        while free in kind_used:
            free += 1
        kind_used.add(free)
        result[threat.id] = (threat.kind, free)
    return result


def _wanted_marker_id(threat: Threat, exact: bool) -> Optional[int]:
    pattern = re.escape(threat.kind) + r'/(\d+)' if exact else r'\D*?(\d+)'
    match = re.fullmatch(pattern, threat.id)
    if match is None:
        return None
    value = int(match.group(1))
    return value if value <= _INT32_MAX else None


def threat_to_marker(threat: Threat, marker_id: int, frame_id: str,
                     stamp: Optional[Time] = None) -> Marker:
    """Return the ADD CYLINDER marker of ``threat`` (``text`` carries its name)."""
    marker = Marker()
    marker.header.frame_id = frame_id
    if stamp is not None:
        marker.header.stamp = stamp
    marker.ns = threat.kind
    marker.id = int(marker_id)
    marker.type = Marker.CYLINDER
    marker.action = Marker.ADD
    marker.pose.position.x = float(threat.center[0])
    marker.pose.position.y = float(threat.center[1])
    marker.pose.position.z = 0.0
    marker.pose.orientation.w = 1.0
    marker.scale.x = marker.scale.y = 2.0 * float(threat.radius)
    marker.scale.z = MARKER_HEIGHT_M
    r, g, b, a = _COLORS.get(threat.kind, (0.5, 0.5, 0.5, 0.5))
    marker.color.r, marker.color.g, marker.color.b, marker.color.a = r, g, b, a
    marker.text = threat.id
    return marker


def threats_to_marker_array(threats: Iterable[Threat], frame_id: str,
                            stamp: Optional[Time] = None) -> MarkerArray:
    """
    Return the full threat set as one MarkerArray: DELETEALL first, then one ADD each.

    Applying it with :func:`apply_marker_array` yields exactly ``threats``
    (named ``'ns/id'``, ids from :func:`marker_ids`), whatever came before:
    right for RViz and for late joiners of a transient-local topic.
    """
    threats = list(threats)
    ids = marker_ids(threats)
    clear = Marker()
    clear.header.frame_id = frame_id
    if stamp is not None:
        clear.header.stamp = stamp
    clear.action = Marker.DELETEALL
    markers = [clear]
    for threat in threats:
        _, marker_id = ids[threat.id]
        markers.append(threat_to_marker(threat, marker_id, frame_id, stamp))
    return MarkerArray(markers=markers)
