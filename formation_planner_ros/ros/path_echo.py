"""
Path echo: prints the planned paths the way a person wants to read them.

For each drone (parameter ``drones``, or every ``<drone>/planned_path``
topic it discovers in its namespace) it prints the number of poses, the
length [m], the duration [s], start and end, and the smallest clearance [m]
to the threats seen on ``threats``. ``--raw`` prints the messages in full,
``--once`` exits after the first complete set of paths (once the threat set
of a ``threats`` publisher arrived too, or :data:`THREATS_WAIT_S` passed without it),
``--timeout S`` gives up (exit code 1) when no complete set came within S
seconds of wall time.

    path_echo --once --ros-args -p drones:="['uav1', 'uav2']"
    path_echo --once --ros-args -r __ns:=/alpha -r threats:=/threats

Topic names are relative: in a namespace (``-r __ns:=/alpha``) the node
reads ``/alpha/<drone>/planned_path`` and ``/alpha/threats``.
"""

import argparse
from dataclasses import dataclass
import math
import sys
import time
from typing import Dict, List, Optional, Sequence, Tuple, Union

from formation_planner_ros.core.model import STRIKE, Threat
from formation_planner_ros.ros.conversions import (
    check_frame, MessageError, path_bytes_to_arrays, path_start_ns, path_to_arrays)
from formation_planner_ros.ros.node_support import (
    answer_help, docstring_summary, Endpoint, EXIT_BAD_INPUT, EXIT_OK, NodeHelp, NodeInputError,
    Option, optional_list, run_node, SUBSCRIBES)
from formation_planner_ros.ros.parameter_table import (
    declare_parameter_table, ParameterSpec, Type)
from formation_planner_ros.ros.qos import PATH_QOS, THREATS_SUB_QOS
from formation_planner_ros.ros.threat_markers import apply_marker_array
from nav_msgs.msg import Path
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rclpy.utilities import remove_ros_args
from visualization_msgs.msg import MarkerArray

NODE_NAME = 'path_echo'
PATH_TOPIC_SUFFIX = '/planned_path'
PATH_TYPE = 'nav_msgs/msg/Path'
EXIT_TIMEOUT = 1
#: In discovery mode, a set of paths is complete only when no new path
#: topic appeared for this long [s] (wall time).
DISCOVERY_SETTLE_S = 1.0
#: With ``--once``, how long a complete set of paths waits for a threats
#: publisher to be discovered at all [s] (wall time): discovery of one topic
#: can lag another's by more than a second on a loaded machine.
THREATS_DISCOVERY_S = 3.0
#: With ``--once``, how long a complete set of paths waits for the (latched)
#: threat set when a /threats publisher exists but its message has not
#: arrived yet [s] (wall time): the two topics are delivered independently.
THREATS_WAIT_S = 5.0

#: Every parameter of the node (see :mod:`formation_planner_ros.ros.parameter_table`).
PARAMETERS = (
    ParameterSpec('drones', None, Type.STRING_ARRAY,
                  'Drones whose paths are echoed; unset = every <drone>/planned_path found '
                  'in the node namespace.',
                  read_only=True),
    ParameterSpec('frame_id', 'map', Type.STRING,
                  'Planning frame: threats in other frames are ignored.', read_only=True),
)

#: path_echo's own command-line options: (flag, metavar or None for a switch, help).
OPTIONS: Tuple[Tuple[str, Optional[str], str], ...] = (
    ('--once', None, 'exit after the first complete set of paths (and the threat set)'),
    ('--raw', None, 'print the messages in full'),
    ('--timeout', 'S', 'give up after S seconds of wall time (exit code 1)'),
)

#: What ``path_echo --help`` prints (see :class:`~.node_support.NodeHelp`).
HELP = NodeHelp(
    prog=NODE_NAME, summary=docstring_summary(__doc__), parameters=PARAMETERS,
    endpoints=(
        Endpoint(SUBSCRIBES, '<drone>/planned_path', 'nav_msgs/msg/Path',
                 'the paths summarised (drones unset: every such topic discovered in the '
                 'node namespace)'),
        Endpoint(SUBSCRIBES, 'threats', 'visualization_msgs/msg/MarkerArray',
                 'the threats the clearances are measured to (latched)'),
    ),
    options=tuple(Option(flag if metavar is None else f'{flag} {metavar}', text)
                  for flag, metavar, text in OPTIONS),
    notes=('Exit code 0, 1 on --timeout, 2 on bad input. Names without a leading / resolve '
           'under the node namespace (--ros-args -r __ns:=/alpha -r threats:=/threats).',
           'Example: path_echo --once --ros-args -p "drones:=[uav1, uav2]"'))


@dataclass(frozen=True)
class Clearance:
    """The closest approach of a path to one threat: gap [m] (< 0 inside) and threat."""

    gap_m: float
    threat: Threat


@dataclass(frozen=True)
class PathSummary:
    """What a person wants to know about one drone's planned path."""

    drone: str
    poses: int
    length_m: float
    duration_s: float
    start: Tuple[float, float]
    end: Tuple[float, float]
    plan_stamp_s: float
    strike: Optional[Clearance]
    detection: Optional[Clearance]


def segment_distances(xy: np.ndarray, point: Sequence[float]) -> np.ndarray:
    """Return the distance [m] from ``point`` to each segment of the polyline ``xy``."""
    p = np.asarray(point, dtype=float)
    if len(xy) == 1:
        return np.array([float(np.hypot(*(xy[0] - p)))])
    a, b = xy[:-1], xy[1:]
    ab = b - a
    length2 = np.einsum('ij,ij->i', ab, ab)
    u = np.where(length2 > 0.0, np.einsum('ij,ij->i', p - a, ab) / np.where(
        length2 > 0.0, length2, 1.0), 0.0)
    closest = a + np.clip(u, 0.0, 1.0)[:, None] * ab
    return np.hypot(*(closest - p).T)


def closest_threat(xy: np.ndarray, threats: Sequence[Threat]) -> Optional[Clearance]:
    """Return the smallest clearance [m] of the polyline ``xy`` to ``threats`` (or None)."""
    best = None
    for threat in threats:
        gap = float(segment_distances(xy, threat.center).min()) - threat.radius
        if best is None or gap < best.gap_m:
            best = Clearance(gap, threat)
    return best


def summarize_path(drone: str, msg: Union[Path, bytes], threats: Sequence[Threat],
                   frame_id: Optional[str] = None) -> PathSummary:
    """
    Return the summary of ``msg`` (a Path or its CDR); raises MessageError if unusable.

    A path in another frame than ``frame_id`` (when given: the threats') is unusable.
    """
    if isinstance(msg, Path):
        frame, start_ns, (t, xy, _) = msg.header.frame_id, path_start_ns(msg), \
            path_to_arrays(msg)
    else:
        frame, start_ns, t, xy, _ = path_bytes_to_arrays(msg, yaw=False)
    check_frame(frame, frame_id)
    length = float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) > 1 else 0.0
    return PathSummary(
        drone=drone, poses=len(xy), length_m=length, duration_s=float(t[-1] - t[0]),
        start=(float(xy[0, 0]), float(xy[0, 1])), end=(float(xy[-1, 0]), float(xy[-1, 1])),
        plan_stamp_s=start_ns * 1e-9,
        strike=closest_threat(xy, [th for th in threats if th.kind == STRIKE]),
        detection=closest_threat(xy, [th for th in threats if th.kind != STRIKE]))


def format_path_summary(summary: PathSummary) -> str:
    """Return one readable line for a path summary."""
    def clearance(label: str, value: Optional[Clearance]) -> str:
        if value is None:
            return f'{label} clearance n/a (none seen)'
        inside = '  INSIDE!' if value.gap_m < 0.0 and label == 'strike' else ''
        return f'{label} clearance {value.gap_m:.1f} m ({value.threat.id}){inside}'
    return (f'{summary.drone}: {summary.poses} poses, {summary.length_m:.1f} m, '
            f'{summary.duration_s:.1f} s, ({summary.start[0]:.1f}, {summary.start[1]:.1f}) -> '
            f'({summary.end[0]:.1f}, {summary.end[1]:.1f}), t0 {summary.plan_stamp_s:.2f} s, '
            + clearance('strike', summary.strike) + ', '
            + clearance('detection', summary.detection))


def message_to_text(msg, indent: str = '') -> str:
    """Return a ROS message in full as YAML-like text."""
    if not hasattr(msg, 'get_fields_and_field_types'):
        return repr(msg)
    lines = []
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        if hasattr(value, 'get_fields_and_field_types'):
            lines.append(f'{indent}{name}:')
            lines.append(message_to_text(value, indent + '  '))
        elif isinstance(value, (list, tuple)) and value and hasattr(
                value[0], 'get_fields_and_field_types'):
            lines.append(f'{indent}{name}:')
            for item in value:
                text = message_to_text(item, indent + '    ')
                lines.append(f'{indent}  -' + text[len(indent) + 3:])
        else:
            lines.append(f'{indent}{name}: {value!r}' if isinstance(value, str)
                         else f'{indent}{name}: {list(value) if _is_sequence(value) else value}')
    return '\n'.join(lines)


def _is_sequence(value) -> bool:
    return hasattr(value, '__len__') and not isinstance(value, (str, bytes))


def _deserialized(data: bytes) -> Path:
    """Return the Path of CDR ``data``; raise MessageError when rclpy cannot read it."""
    try:
        return deserialize_message(data, Path)
    except Exception as err:  # noqa: B902 - whatever rclpy raises for unreadable bytes
        raise MessageError(f'cannot deserialize the path: {err}') from None


class PathEcho(Node):
    """Subscribes to the planned paths and ``threats`` and prints path summaries."""

    def __init__(self, raw: bool = False, once: bool = False, out=None,
                 threats_wait_s: float = THREATS_WAIT_S, **kwargs):
        """
        Declare the parameters, subscribe to ``threats`` and to the path topics.

        ``threats_wait_s`` [s]: see :data:`THREATS_WAIT_S`.
        """
        super().__init__(NODE_NAME, **kwargs)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        declare_parameter_table(self, PARAMETERS)
        self._raw = raw
        self._once = once
        self._out = out or sys.stdout
        self._frame_id = self.get_parameter('frame_id').value
        given = optional_list(self, 'drones')
        if any(not name for name in given):
            raise NodeInputError('parameter drones: names must not be empty')
        self._discover = not given
        self._threats: Dict[str, Threat] = {}
        self._threats_seen = False
        self._threats_wait_s = threats_wait_s
        self._complete_since: Optional[float] = None
        self._paths: Dict[str, bytes] = {}      # CDR bytes: no Python object per pose
        self._subscriptions_by_drone = {}
        self._last_new_topic = time.monotonic()
        self.summaries: List[PathSummary] = []
        self.finished = False
        self.timed_out = False
        # Relative names: a namespace (-r __ns:=/alpha) moves every topic of the node.
        self._threats_topic = self.resolve_topic_name('threats')
        self.create_subscription(MarkerArray, 'threats', self._on_threats, THREATS_SUB_QOS)
        for name in given:
            self._subscribe(name)
        if self._discover:
            self.create_timer(0.25, self.discover)
        self.create_timer(0.25, self._check_complete)

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        """Reject an empty planning frame."""
        for parameter in parameters:
            if parameter.name == 'frame_id' and not parameter.value:
                return SetParametersResult(successful=False, reason='frame_id must not be empty')
        return SetParametersResult(successful=True)

    @property
    def drones(self) -> List[str]:
        """Return the drones whose path topics are subscribed."""
        return list(self._subscriptions_by_drone)

    def discover(self) -> None:
        """Subscribe to every ``<drone>/planned_path`` (nav_msgs/Path) not yet seen."""
        prefix = self.get_namespace().rstrip('/') + '/'
        for topic, types in self.get_topic_names_and_types():
            if (not topic.startswith(prefix) or not topic.endswith(PATH_TOPIC_SUFFIX)
                    or PATH_TYPE not in types):
                continue
            drone = topic[len(prefix):-len(PATH_TOPIC_SUFFIX)]
            if drone and '/' not in drone and drone not in self._subscriptions_by_drone:
                self._subscribe(drone)

    def _subscribe(self, drone: str) -> None:
        """Subscribe to the planned path of ``drone``."""
        self._subscriptions_by_drone[drone] = self.create_subscription(
            Path, f'{drone}{PATH_TOPIC_SUFFIX}',
            lambda data, name=drone: self._on_path(name, data), PATH_QOS, raw=True)
        self._last_new_topic = time.monotonic()

    def _on_threats(self, msg: MarkerArray) -> None:
        """Apply a threat update; print rejected markers."""
        self._threats, rejected = apply_marker_array(self._threats, msg, self._frame_id)
        self._threats_seen = True
        for marker in rejected:
            self._print(f'threats: ignored {marker}')
        if self._raw:
            self._print(f'{self._threats_topic}:\n' + message_to_text(msg, '  '))

    def _on_path(self, drone: str, data: bytes) -> None:
        """Print a path's summary (or, with --once, keep it for the complete set)."""
        if self.finished:
            return
        self._paths[drone] = data
        if not self._once:
            self._report(drone, data)

    def _report(self, drone: str, data: bytes) -> None:
        """Print one path (CDR bytes): its summary, or in full with --raw."""
        try:
            if self._raw:
                topic = self.resolve_topic_name(f'{drone}{PATH_TOPIC_SUFFIX}')
                self._print(f'{topic}:\n' + message_to_text(_deserialized(data), '  '))
            summary = summarize_path(drone, data, list(self._threats.values()), self._frame_id)
        except MessageError as error:
            self._print(f'{drone}: unusable path: {error}')
            return
        self.summaries.append(summary)
        self._print(format_path_summary(summary))

    def complete(self) -> bool:
        """Return True once every subscribed drone has delivered a path."""
        if not self._subscriptions_by_drone:
            return False
        if self._discover and time.monotonic() - self._last_new_topic < DISCOVERY_SETTLE_S:
            return False
        return all(d in self._paths for d in self._subscriptions_by_drone)

    def missing(self) -> List[str]:
        """Return the subscribed drones that have not delivered a path yet."""
        return [d for d in self._subscriptions_by_drone if d not in self._paths]

    def threats_ready(self) -> bool:
        """
        Return True once the threat set can be used for the clearances.

        That is when a threats message arrived, when no threats publisher
        was discovered within :data:`THREATS_DISCOVERY_S` [s] (the path
        publishers may be discovered first), or when ``threats_wait_s`` [s]
        passed since this was first asked without a message (the publisher
        never sent one).
        """
        if self._threats_seen:
            return True
        now = time.monotonic()
        if self._complete_since is None:
            self._complete_since = now
        waited = now - self._complete_since
        if self.count_publishers(self._threats_topic) == 0:
            return waited >= min(THREATS_DISCOVERY_S, self._threats_wait_s)
        return waited >= self._threats_wait_s

    def _check_complete(self) -> None:
        """With --once, print the first complete set of paths (and threats) and finish."""
        if self._once and not self.finished and self.complete() and self.threats_ready():
            for drone in sorted(self._paths):
                self._report(drone, self._paths[drone])
            self.finished = True

    def _print(self, text: str) -> None:
        print(text, file=self._out, flush=True)


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    """Return the command-line options (ROS arguments removed)."""
    parser = argparse.ArgumentParser(
        prog='path_echo', description='Print summaries of <drone>/planned_path.')
    for flag, metavar, text in OPTIONS:
        if metavar is None:
            parser.add_argument(flag, action='store_true', help=text)
        else:
            parser.add_argument(flag, type=float, default=None, metavar=metavar, help=text)
    return parser.parse_args(list(remove_ros_args(list(argv)))[1:])


def main(args: Optional[Sequence[str]] = None) -> int:
    """Run path_echo; return the exit code (1 on --timeout, 2 on bad input)."""
    argv = list(sys.argv if args is None else args)
    code = answer_help(argv, HELP)
    if code is not None:
        return code
    options = parse_args(argv)
    if options.timeout is not None and not (options.timeout > 0 and math.isfinite(
            options.timeout)):
        print(f'error: --timeout must be a number of seconds > 0, got {options.timeout}',
              file=sys.stderr)
        return EXIT_BAD_INPUT
    started = time.monotonic()

    def make_node():
        node = PathEcho(raw=options.raw, once=options.once)
        if options.timeout is not None:
            node.create_timer(0.2, lambda: _check_timeout(node, started, options.timeout))
        return node

    def after_spin(node) -> int:
        return EXIT_TIMEOUT if node.timed_out else EXIT_OK

    return run_node(make_node, argv, after_spin)


def _check_timeout(node: PathEcho, started: float, timeout_s: float) -> None:
    """Finish ``node`` with a message when ``timeout_s`` [s] of wall time passed."""
    if not node.finished and time.monotonic() - started > timeout_s:
        missing = node.missing() or (['the threat set'] if node.complete() else ['any drone'])
        print(f'path_echo: no complete set of paths within {timeout_s:g} s (missing: '
              f'{", ".join(missing)})', file=sys.stderr, flush=True)
        node.timed_out = True
        node.finished = True


if __name__ == '__main__':
    raise SystemExit(main())
