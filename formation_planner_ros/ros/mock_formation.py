"""
Mock formation: simulated drones that fly the planned paths.

Each drone is the paper's kinematic unicycle (``x' = V cos theta``,
``y' = V sin theta``, ``theta' = u`` with ``|u| <= max_turn_rate_rad_s``).
It follows its latest ``<drone>/planned_path`` by the time stamps of the
poses: the commanded velocity is the path's own velocity over the next step
(exact feed-forward) plus a correction of the position error, and the
heading turns towards it at most at the turn-rate limit. Before a path
arrives a drone hovers; after the last pose it holds the goal. The node
publishes ``<drone>/pose`` at ``rate_hz``, at the flight altitude
(``altitude_m``, ``altitudes_m``: ``z`` up, REP 103). Topic names are
relative: in a namespace (``-r __ns:=/alpha``) the drones are
``/alpha/<drone>/...``; ``/clock`` is global.

With ``time_scale`` other than 1 the node owns simulated time: every step
advances the simulation by ``time_scale / rate_hz`` seconds, and it
publishes ``/clock`` so that the other nodes, run with ``use_sim_time``,
share that time. Only one node may own time: several formations in one
simulation run one ``mock_formation`` each, one of them owning time and the
others with ``use_sim_time`` and ``follow_clock``: those step on every
``/clock`` message of the owner (its time), so that every formation's poses
carry the same stamps.
"""

from dataclasses import dataclass
import math
from typing import Dict, List, Optional, Sequence, Tuple

from builtin_interfaces.msg import Time as TimeMsg
from formation_planner_ros.core.geometry import wrap_angle
from formation_planner_ros.core.model import COORDINATE_LIMIT_M, Pose2D
from formation_planner_ros.ros.conversions import (
    check_frame, EmptyPathError, MessageError, ns_to_time, path_bytes_to_arrays,
    pose2d_to_pose_stamped, time_to_ns)
from formation_planner_ros.ros.node_support import (
    docstring_summary, Endpoint, NodeHelp, NodeInputError, optional_list, PUBLISHES, run_node,
    SUBSCRIBES)
from formation_planner_ros.ros.parameter_table import (
    declare_parameter_table, ParameterSpec, Type)
from formation_planner_ros.ros.qos import CLOCK_QOS, CLOCK_SUB_QOS, PATH_QOS, POSE_QOS
from formation_planner_ros.ros.qos_watch import publisher_events, QosWatch, subscription_events
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg

NODE_NAME = 'mock_formation'

_P = ParameterSpec
#: Every parameter of the node (see :mod:`formation_planner_ros.ros.parameter_table`).
PARAMETERS = (
    _P('drones', ['uav1', 'uav2', 'uav3', 'uav4'], Type.STRING_ARRAY,
       'Names of the simulated drones; topics are <drone>/pose and <drone>/planned_path '
       '(relative: in the node namespace).', read_only=True),
    _P('starts', [150.0, 100.0, 250.0, 100.0, 100.0, 150.0, 100.0, 250.0], Type.DOUBLE_ARRAY,
       'Start positions x1, y1, x2, y2, ..., one pair per drone.', 'm', read_only=True),
    _P('headings_rad', [0.0], Type.DOUBLE_ARRAY,
       'Initial headings (ENU, from +x), one per drone; one value applies to all.', 'rad',
       read_only=True),
    _P('frame_id', 'map', Type.STRING, 'Frame of the published poses.', read_only=True),
    _P('rate_hz', 20.0, Type.DOUBLE,
       'Simulation steps and pose messages per second of wall time.', 'Hz', 1.0, 200.0,
       read_only=True),
    _P('time_scale', 1.0, Type.DOUBLE,
       'Simulated seconds per wall second; other than 1 the node publishes /clock.', '',
       0.1, 100.0, read_only=True),
    _P('publish_clock', False, Type.BOOL,
       'Own simulated time and publish /clock even when time_scale is 1.', read_only=True),
    _P('follow_clock', False, Type.BOOL,
       'Follow simulated time owned by another node (needs use_sim_time): step on every '
       '/clock message, stamped with its time, instead of on the own timer; for a second '
       'formation in a simulation whose time another mock_formation owns.', read_only=True),
    _P('altitude_m', 0.0, Type.DOUBLE,
       'Flight altitude z of every drone (REP 103, up), unless altitudes_m is given.', 'm',
       -COORDINATE_LIMIT_M, COORDINATE_LIMIT_M, read_only=True),
    _P('altitudes_m', None, Type.DOUBLE_ARRAY,
       'Flight altitude z per drone; empty = altitude_m for all.', 'm', read_only=True),
    _P('max_turn_rate_rad_s', 0.8, Type.DOUBLE, 'Turn-rate limit of the unicycle.', 'rad/s',
       0.01, 10.0),
    _P('max_speed_mps', 60.0, Type.DOUBLE, 'Speed limit of the unicycle.', 'm/s', 0.1, 500.0),
    _P('correction_time_s', 1.0, Type.DOUBLE,
       'Time constant of the position-error correction.', 's', 0.01, 100.0),
    _P('wait_for_subscribers', 0, Type.INTEGER,
       'Start the simulation only once every <drone>/pose has this many subscribers.', '',
       0, 100, read_only=True),
    _P('wait_for_clock_nodes', 0, Type.INTEGER,
       'Owning time: start it only once this many nodes subscribe to /clock (the nodes of '
       'every formation that run with use_sim_time), so that none misses its start.', '',
       0, 100, read_only=True),
)


#: What ``mock_formation --help`` prints (see :class:`~.node_support.NodeHelp`).
HELP = NodeHelp(
    prog=NODE_NAME, summary=docstring_summary(__doc__), parameters=PARAMETERS,
    endpoints=(
        Endpoint(SUBSCRIBES, '<drone>/planned_path', 'nav_msgs/msg/Path',
                 'the path each drone follows by its pose stamps (latched)'),
        Endpoint(PUBLISHES, '<drone>/pose', 'geometry_msgs/msg/PoseStamped',
                 'the simulated pose at its altitude, rate_hz per second of wall time '
                 '(latched)'),
        Endpoint(PUBLISHES, '/clock', 'rosgraph_msgs/msg/Clock',
                 'simulated time, when time_scale is not 1 or publish_clock is true'),
        Endpoint(SUBSCRIBES, '/clock', 'rosgraph_msgs/msg/Clock',
                 'with follow_clock: one step per tick of the time owner'),
    ),
    notes=('<drone> is each name of the drones parameter. Before its first path a drone '
           'hovers at its start; after the last pose it holds the goal. A path whose first '
           'stamp is still ahead takes over then (the drone flies its current path until '
           'then); a path it cannot fly (another frame, stamps back in time) is ignored '
           'with a warning. Names without a '
           'leading / resolve under the node namespace (--ros-args -r __ns:=/alpha).',
           'Example: mock_formation --ros-args --params-file config/formation.yaml'))


@dataclass
class UnicycleState:
    """Planar state of one simulated drone: position [m], heading [rad], speed [m/s]."""

    x: float
    y: float
    heading_rad: float
    speed_mps: float = 0.0


@dataclass(frozen=True)
class TimedPath:
    """
    A path as times [s] (shape ``(n,)``, increasing) and positions [m] ``(n, 2)``.

    ``before`` is the path flown until its first stamp (``None``: its first
    pose is held before it).
    """

    t: np.ndarray
    xy: np.ndarray
    before: Optional['TimedPath'] = None

    def position(self, t: float) -> np.ndarray:
        """Return the position [m] at time ``t`` [s], held at the ends."""
        if self.before is not None and t < self.t[0]:
            return self.before.position(t)
        if self.t.size == 1 or t <= self.t[0]:
            return self.xy[0].copy()
        if t >= self.t[-1]:
            return self.xy[-1].copy()
        return np.array([np.interp(t, self.t, self.xy[:, 0]),
                         np.interp(t, self.t, self.xy[:, 1])])


def step_unicycle(state: UnicycleState, path: Optional[TimedPath], hold: np.ndarray,
                  t: float, dt: float, max_turn_rate: float, max_speed: float,
                  correction_time_s: float) -> UnicycleState:
    """
    Return the state after one step of ``dt`` [s] from time ``t`` [s].

    The reference is ``path`` (or the hold point ``hold`` [m] without one).
    The commanded velocity [m/s] is the reference's displacement over the
    step divided by ``dt`` (feed-forward) plus the position error divided by
    ``correction_time_s``; the heading turns towards it by at most
    ``max_turn_rate * dt`` [rad] and the drone advances by the part of the
    commanded displacement along its new heading, at most ``max_speed * dt``.
    On the reference, the drone lands exactly on the next reference point.
    """
    position = np.array([state.x, state.y])
    if path is None:
        now_ref, next_ref = hold, hold
    else:
        now_ref, next_ref = path.position(t), path.position(t + dt)
    feed_forward = (next_ref - now_ref) / dt
    error = now_ref - position
    command = feed_forward + error / max(correction_time_s, dt)
    wanted = command * dt
    if float(np.hypot(*wanted)) < 1e-9:
        return UnicycleState(state.x, state.y, state.heading_rad, 0.0)
    wanted_heading = math.atan2(wanted[1], wanted[0])
    max_turn = max_turn_rate * dt
    turn = min(max(wrap_angle(wanted_heading - state.heading_rad), -max_turn), max_turn)
    heading = wrap_angle(state.heading_rad + turn)
    direction = np.array([math.cos(heading), math.sin(heading)])
    advance = min(max(float(wanted @ direction), 0.0), max_speed * dt)
    new = position + advance * direction
    return UnicycleState(float(new[0]), float(new[1]), heading, advance / dt)


def timed_path_from_cdr(data, frame_id: Optional[str] = None
                        ) -> Tuple[Optional[TimedPath], str]:
    """
    Return a path's absolute stamps [s] and positions [m] from its CDR bytes.

    ``(None, reason)`` for a path that cannot be flown (in another frame
    than ``frame_id``, when given); ``(None, '')`` for an empty one (a hover
    command). Of poses with the same stamp the last one stands (as
    :class:`~formation_planner_ros.core.stamped_polyline.StampedPolyline`
    reads them).
    """
    try:
        frame, start_ns, t, xy, _ = path_bytes_to_arrays(data, yaw=False)
        check_frame(frame, frame_id)
    except EmptyPathError:
        return None, ''
    except MessageError as err:
        return None, str(err)
    last = np.append(t[1:] != t[:-1], True)
    return TimedPath(start_ns * 1e-9 + t[last], xy[last]), ''


def time_msg(seconds: float) -> TimeMsg:
    """Return ``seconds`` [s] as a builtin_interfaces/Time."""
    return ns_to_time(int(round(seconds * 1e9)))


def pose_msg(state: UnicycleState, stamp: TimeMsg, frame_id: str,
             altitude_m: float = 0.0) -> PoseStamped:
    """Return the drone's pose at ``altitude_m`` [m] as a PoseStamped, yaw-only quaternion."""
    msg = pose2d_to_pose_stamped(Pose2D(state.x, state.y, state.heading_rad), frame_id, stamp)
    msg.pose.position.z = float(altitude_m)
    return msg


class MockFormation(Node):
    """Simulates the formation's drones and publishes their poses (and ``/clock``)."""

    def __init__(self, **kwargs):
        """Declare and check the parameters, create publishers, subscriptions and the timer."""
        super().__init__(NODE_NAME, **kwargs)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        declare_parameter_table(self, PARAMETERS)
        self._drones, starts, headings = self._read_formation()
        self._frame_id = self.get_parameter('frame_id').value
        rate_hz = self.get_parameter('rate_hz').value
        self._time_scale = self.get_parameter('time_scale').value
        self._owns_time = (self._time_scale != 1.0
                           or self.get_parameter('publish_clock').value)
        self._follows_clock = self._read_follow_clock()
        self._altitudes = self._read_altitudes()
        self._step_s = self._time_scale / rate_hz
        self._states = {name: UnicycleState(start[0], start[1], heading)
                        for name, start, heading in zip(self._drones, starts, headings)}
        self._holds = {name: np.array(start, dtype=float)
                       for name, start in zip(self._drones, starts)}
        self._paths: Dict[str, Optional[TimedPath]] = dict.fromkeys(self._drones)
        self._sim_time_s = 0.0
        self._last_wall_s: Optional[float] = None
        #: Pose messages published so far (all drones): what a harness compares the
        #: replanner's intake with.
        self.poses_published = 0
        self._wait_for = self.get_parameter('wait_for_subscribers').value
        self._wait_for_clock = (self.get_parameter('wait_for_clock_nodes').value
                                if self._owns_time else 0)
        # Relative names: a namespace (-r __ns:=/alpha) moves the formation; /clock is global.
        self._pose_pubs = {name: self.create_publisher(PoseStamped, f'{name}/pose', POSE_QOS,
                                                       event_callbacks=publisher_events())
                           for name in self._drones}
        for name in self._drones:
            self.create_subscription(   # raw: read without a Python object per pose
                Path, f'{name}/planned_path',
                lambda data, drone=name: self._on_path(drone, data), PATH_QOS, raw=True,
                event_callbacks=subscription_events())
        self._clock_pub = (self.create_publisher(ClockMsg, '/clock', CLOCK_QOS,
                                                 event_callbacks=publisher_events())
                           if self._owns_time else None)
        if self._follows_clock:
            self._timer = None
            self.create_subscription(ClockMsg, '/clock', self._on_clock, CLOCK_SUB_QOS,
                                     event_callbacks=subscription_events())
        else:
            self._timer = self.create_timer(1.0 / rate_hz, self.step,
                                            clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._qos_watch = QosWatch(self)    # peers that cannot match a topic, told once
        mode = (f'simulated time at {self._time_scale:g}x, publishing /clock'
                if self._owns_time else 'following /clock' if self._follows_clock
                else 'node clock time')
        self.get_logger().info(
            f'simulating {len(self._drones)} drones ({", ".join(self._drones)}) at '
            f'{rate_hz:g} Hz, {mode}')

    def _read_formation(self) -> Tuple[List[str], List[Tuple[float, float]], List[float]]:
        """Return drone names, start points [m] and headings [rad] from the parameters."""
        drones = list(self.get_parameter('drones').value)
        starts = list(self.get_parameter('starts').value)
        headings = list(self.get_parameter('headings_rad').value)
        if not drones or len(set(drones)) != len(drones) or not all(drones):
            raise NodeInputError(f'parameter drones: need distinct non-empty names, '
                                 f'got {drones}')
        if len(starts) != 2 * len(drones):
            raise NodeInputError(
                f'parameter starts: need {2 * len(drones)} numbers (x, y for each of '
                f'{len(drones)} drones), got {len(starts)}')
        if len(headings) == 1:
            headings = headings * len(drones)
        if len(headings) != len(drones):
            raise NodeInputError(
                f'parameter headings_rad: need 1 or {len(drones)} values, got {len(headings)}')
        values = [float(v) for v in starts + headings]
        if not all(math.isfinite(v) for v in values):
            raise NodeInputError('parameters starts and headings_rad must be finite numbers')
        pairs = [(float(starts[2 * i]), float(starts[2 * i + 1])) for i in range(len(drones))]
        return drones, pairs, [float(h) for h in headings]

    def _read_follow_clock(self) -> bool:
        """Return ``follow_clock``; raise NodeInputError when it cannot work."""
        follow = bool(self.get_parameter('follow_clock').value)
        if follow and self._owns_time:
            raise NodeInputError('parameter follow_clock: a node that owns time (time_scale '
                                 'other than 1, or publish_clock) cannot follow /clock')
        if follow and not self.get_parameter('use_sim_time').value:
            raise NodeInputError('parameter follow_clock needs use_sim_time: true')
        return follow

    def _read_altitudes(self) -> List[float]:
        """Return the altitude [m] of every drone; raise NodeInputError on a bad list."""
        values = [float(v) for v in optional_list(self, 'altitudes_m')]
        if not values:
            values = [float(self.get_parameter('altitude_m').value)] * len(self._drones)
        if len(values) != len(self._drones) or not all(
                math.isfinite(v) and abs(v) <= COORDINATE_LIMIT_M for v in values):
            raise NodeInputError(f'parameter altitudes_m: need {len(self._drones)} finite '
                                 f'numbers (one per drone) or none, got {values}')
        return values

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        """Reject parameter values that make no sense (the ranges are checked by rclpy)."""
        for parameter in parameters:
            if parameter.name in ('drones',) and not all(parameter.value or ['']):
                return SetParametersResult(successful=False,
                                           reason='drones: names must not be empty')
            if parameter.name == 'frame_id' and not parameter.value:
                return SetParametersResult(successful=False,
                                           reason='frame_id must not be empty')
        return SetParametersResult(successful=True)

    @property
    def drones(self) -> List[str]:
        """Return the names of the simulated drones."""
        return list(self._drones)

    @property
    def sim_time_s(self) -> float:
        """Return the current simulated time [s] (when the node owns time)."""
        return self._sim_time_s

    def state(self, drone: str) -> UnicycleState:
        """Return the current state of ``drone``."""
        return self._states[drone]

    def _on_path(self, drone: str, data: bytes) -> None:
        """
        Store the drone's latest path (CDR bytes); an empty path means hover.

        An unusable path is ignored (the drone flies on as before); one whose
        first stamp is still ahead is flown from then on, the current path
        until then.
        """
        path, reason = timed_path_from_cdr(data, self._frame_id)
        if reason:
            self.get_logger().warn(f'{drone}: unusable path ignored ({reason}); it flies on as '
                                   'before')
            return
        state = self._states[drone]
        self._holds[drone] = np.array([state.x, state.y])
        current = self._paths[drone]
        if path is not None and current is not None and path.t[0] > self._time_s():
            if current.before is not None and self._time_s() >= current.t[0]:
                current = TimedPath(current.t, current.xy)      # what it flew before is past
            path = TimedPath(path.t, path.xy, current)
        self._paths[drone] = path

    def _time_s(self) -> float:
        """Return the time [s] the drones were flown to last (before that, the node clock)."""
        if self._last_wall_s is not None:
            return self._last_wall_s
        return self._sim_time_s if self._owns_time else self.get_clock().now().nanoseconds * 1e-9

    def _now_s(self) -> float:
        """Return the time [s] of this step and advance it; node clock without owned time."""
        if self._owns_time:
            self._sim_time_s += self._step_s
            return self._sim_time_s
        return self.get_clock().now().nanoseconds * 1e-9

    def waiting(self) -> bool:
        """Return True while the simulation waits for the pose and clock subscribers it needs."""
        if self._wait_for and all(pub.get_subscription_count() >= self._wait_for
                                  for pub in self._pose_pubs.values()):
            self.get_logger().info(f'{self._wait_for} subscribers on every pose topic')
            self._wait_for = 0
        if self._wait_for_clock and len({(i.node_namespace, i.node_name) for i in
                                         self.get_subscriptions_info_by_topic('/clock')}) >= \
                self._wait_for_clock:
            self.get_logger().info(f'{self._wait_for_clock} nodes subscribe to /clock')
            self._wait_for_clock = 0
        return self._wait_for > 0 or self._wait_for_clock > 0

    def step(self) -> None:
        """Advance every drone by one step and publish the poses (and the clock)."""
        if self.waiting():
            return
        previous = self._sim_time_s if self._owns_time else self._last_wall_s
        now = self._now_s()
        self._last_wall_s = now
        dt = self._step_s if self._owns_time else (
            0.0 if previous is None else now - previous)
        if self._clock_pub is not None:
            self._clock_pub.publish(ClockMsg(clock=time_msg(now)))
        self._advance(now, dt)

    def _on_clock(self, msg: ClockMsg) -> None:
        """Step to the time of a /clock message of the time owner (``follow_clock``)."""
        now = time_to_ns(msg.clock) * 1e-9
        previous, self._last_wall_s = self._last_wall_s, now
        if self.waiting() or previous is None or now <= previous:
            return   # waiting, the first tick, or time did not advance: nothing to fly
        self._sim_time_s = now
        self._advance(now, now - previous)

    def _advance(self, now: float, dt: float) -> None:
        """Fly every drone from ``now - dt`` to ``now`` [s] and publish the poses."""
        max_rate = self.get_parameter('max_turn_rate_rad_s').value
        max_speed = self.get_parameter('max_speed_mps').value
        correction = self.get_parameter('correction_time_s').value
        if dt > 0.0:
            for name in self._drones:
                self._states[name] = step_unicycle(
                    self._states[name], self._paths[name], self._holds[name],
                    now - dt, dt, max_rate, max_speed, correction)
        stamp = time_msg(now)
        for name, altitude in zip(self._drones, self._altitudes):
            self._pose_pubs[name].publish(pose_msg(self._states[name], stamp, self._frame_id,
                                                   altitude))
        self.poses_published += len(self._drones)


def main(args: Optional[Sequence[str]] = None) -> int:
    """Run the mock formation until Ctrl-C; return the exit code."""
    return run_node(MockFormation, args, node_help=HELP)


if __name__ == '__main__':
    raise SystemExit(main())
