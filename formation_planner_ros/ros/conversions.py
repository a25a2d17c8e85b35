"""
Conversions between ROS 2 messages and the planning core's value types.

Pure functions: no node, no I/O. Units follow REP 103 (metres [m], radians
[rad], ENU, yaw counter-clockwise from +x); times are in seconds [s] or in
integer nanoseconds [ns] where they meet ``builtin_interfaces/Time``.

The threat markers of the ``threats`` topic are converted in
:mod:`formation_planner_ros.ros.threat_markers`.
"""

from dataclasses import dataclass
import math
from typing import Dict, Optional, Tuple

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from formation_planner_ros.core.curves import travel_headings
from formation_planner_ros.core.model import COORDINATE_LIMIT_M, Pose2D
from formation_planner_ros.core.result import DronePlan, Plan
from formation_planner_ros.ros.path_wire import decode_path_doubles
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np

_NS_PER_S = 1_000_000_000
#: Squared quaternion norm at and above which a pose is no suspect of the zero
#: quaternion check (norm < 1e-9) however its sum rounds: (1.41e-9)^2.
_SMALLEST_SQUARED_NORM = 2e-18
#: Up to this sum of every pose's x^2 + y^2 [m^2] each coordinate is within the limit,
#: rounding or not (the scalar check decides the others).
_COORDINATE_LIMIT_SQUARED = COORDINATE_LIMIT_M ** 2 * (1.0 - 1e-9)
#: Of a pose's seven doubles (x, y, z, qx, qy, qz, qw) squared: its x^2 + y^2 (row 0)
#: and its quaternion's squared norm (row 1).
_XY_AND_QUATERNION_ROWS = np.array([[1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                                    [0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0]])


class MessageError(ValueError):
    """A message that cannot be used; ``str(err)`` says what is wrong with it."""


class EmptyPathError(MessageError):
    """A path without poses (for a follower: hover)."""

    def __init__(self, message: str = 'path has no poses') -> None:
        """Say that the path has no poses."""
        super().__init__(message)


def all_finite(*values: float) -> bool:
    """Return True when every value is finite (not NaN, not infinite)."""
    return all(math.isfinite(v) for v in values)


# --------------------------------------------------------------------------- time


def time_to_ns(stamp: Time) -> int:
    """Return a ``builtin_interfaces/Time`` as integer nanoseconds [ns]."""
    return int(stamp.sec) * _NS_PER_S + int(stamp.nanosec)


def ns_to_time(nanoseconds: int) -> Time:
    """Return integer nanoseconds [ns] as a ``builtin_interfaces/Time``."""
    sec, nanosec = divmod(int(nanoseconds), _NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


# -------------------------------------------------------------------------- poses


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """
    Return the yaw [rad] (rotation about +z, REP 103) of a quaternion.

    Raises :class:`MessageError` when the quaternion is not finite or zero.
    """
    if not all_finite(x, y, z, w):
        raise MessageError(f'orientation ({x}, {y}, {z}, {w}) is not finite')
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if norm < 1e-9:
        raise MessageError('orientation is a zero quaternion')
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_from_yaw(yaw: float) -> Tuple[float, float, float, float]:
    """Return the quaternion ``(x, y, z, w)`` of a rotation by ``yaw`` [rad] about +z."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def check_frame(frame: str, frame_id: Optional[str]) -> None:
    """Raise :class:`MessageError` when ``frame`` is not the planning frame (``None``: any)."""
    if frame_id is not None and frame != frame_id:
        raise MessageError(f'frame {frame!r} is not the planning frame {frame_id!r}')


def checked_xy(point, what: str) -> Tuple[float, float]:
    """
    Return ``(x, y)`` [m] of a message point (``what`` names it in errors).

    Raises :class:`MessageError` for a non-finite point or one beyond
    :data:`COORDINATE_LIMIT_M`.
    """
    if not all_finite(point.x, point.y):
        raise MessageError(f'{what} ({point.x}, {point.y}) is not finite')
    if max(abs(point.x), abs(point.y)) > COORDINATE_LIMIT_M:
        raise MessageError(f'{what} ({point.x}, {point.y}) is beyond '
                           f'+-{COORDINATE_LIMIT_M:g} m')
    return float(point.x), float(point.y)


def planar_pose(pose) -> Pose2D:
    """Return the planar pose of a ``geometry_msgs/Pose`` (see :func:`pose_to_pose2d`)."""
    x, y = checked_xy(pose.position, 'position')
    q = pose.orientation
    return Pose2D(x=x, y=y, heading_rad=yaw_from_quaternion(q.x, q.y, q.z, q.w))


def pose_to_pose2d(msg: PoseStamped, frame_id: Optional[str] = None) -> Pose2D:
    """
    Return the planar pose (x, y [m], heading [rad]) of a PoseStamped.

    Raises :class:`MessageError` for a non-finite position or one beyond
    :data:`COORDINATE_LIMIT_M`, a NaN or zero quaternion, or (when
    ``frame_id`` is given) another frame (no tf: it is rejected, naming both).
    """
    check_frame(msg.header.frame_id, frame_id)
    return planar_pose(msg.pose)


def pose2d_to_pose_stamped(pose: Pose2D, frame_id: str,
                           stamp: Optional[Time] = None) -> PoseStamped:
    """Return a PoseStamped of a planar pose (no heading: identity orientation)."""
    msg = PoseStamped()
    msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    msg.pose.position.x = float(pose.x)
    msg.pose.position.y = float(pose.y)
    yaw = 0.0 if pose.heading_rad is None else float(pose.heading_rad)
    q = msg.pose.orientation
    q.x, q.y, q.z, q.w = quaternion_from_yaw(yaw)
    return msg


# -------------------------------------------------------------------------- paths


def drone_plan_to_path(drone_plan: DronePlan, frame_id: str, stamp: Time,
                       path_dt: float) -> Path:
    """
    Return a drone's trajectory as a nav_msgs/Path.

    Poses every ``path_dt`` [s] from ``t = 0`` to arrival (the last one at
    the goal exactly), each stamped ``stamp + t``, oriented along the
    direction of travel; ``header.stamp`` is ``stamp``.
    """
    if not (path_dt > 0.0 and math.isfinite(path_dt)):
        raise ValueError(f'path_dt must be a finite number > 0 s, got {path_dt}')
    t, xy = drone_plan.trajectory.sample(path_dt)
    yaw = travel_headings(drone_plan.trajectory, t, xy)
    start_ns = time_to_ns(stamp)
    path = Path()
    path.header.frame_id = frame_id
    path.header.stamp = stamp
    poses = []
    for ti, (x, y), heading in zip(t, xy, yaw):
        pose = PoseStamped()
        pose.header.frame_id = frame_id
        pose.header.stamp = ns_to_time(start_ns + int(round(float(ti) * _NS_PER_S)))
        pose.pose.position.x = float(x)
        pose.pose.position.y = float(y)
        q = pose.pose.orientation
        q.x, q.y, q.z, q.w = quaternion_from_yaw(float(heading))
        poses.append(pose)
    path.poses = poses
    return path


def plan_to_paths(plan: Plan, frame_id: str, stamp: Time, path_dt: float) -> Dict[str, Path]:
    """Return ``{drone id: Path}`` for every drone of a successful plan, all with ``stamp``."""
    return {d.id: drone_plan_to_path(d, frame_id, stamp, path_dt) for d in plan.drones}


def path_start_ns(msg: Path) -> int:
    """Return the stamp of a path's first pose [ns] (``t = 0`` of the trajectory)."""
    if not msg.poses:
        raise EmptyPathError()
    return time_to_ns(msg.poses[0].header.stamp)


def path_to_arrays(msg: Path) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return ``(t [s] from the first pose's stamp, xy [m] (n, 2), yaw [rad])`` of a Path.

    Raises :class:`MessageError` for an empty path, non-finite values, a
    position beyond :data:`COORDINATE_LIMIT_M`, a zero quaternion or stamps
    that go back in time.
    """
    start = path_start_ns(msg)
    n = len(msg.poses)
    t = np.empty(n)
    xy = np.empty((n, 2))
    yaw = np.empty(n)
    back = False        # a stamp before the one before it [ns] (in seconds, a 1 ns step
    last = start        # back is lost once the path is longer than about 2^23 s)
    for i, pose in enumerate(msg.poses):
        stamp = time_to_ns(pose.header.stamp)
        back = back or stamp < last
        last = stamp
        t[i] = (stamp - start) / _NS_PER_S
        xy[i] = checked_xy(pose.pose.position, f'pose {i}: position')
        q = pose.pose.orientation
        try:
            yaw[i] = yaw_from_quaternion(q.x, q.y, q.z, q.w)
        except MessageError as err:
            raise MessageError(f'pose {i}: {err}') from None
    if back:
        raise MessageError('pose stamps go back in time')
    return t, xy, yaw


def path_bytes_to_arrays(data, yaw: bool = True
                         ) -> Tuple[str, int, np.ndarray, np.ndarray, Optional[np.ndarray]]:
    """
    Return ``(frame_id, first pose stamp [ns], t [s], xy [m] (n, 2), yaw [rad])`` of a Path.

    ``data`` is the CDR of a ``nav_msgs/Path`` (a raw subscription's
    message): :func:`path_start_ns` and :func:`path_to_arrays` of it, read
    without a Python object per pose, with their checks and the wire
    reader's (:func:`~formation_planner_ros.ros.path_wire.decode_path_doubles`:
    complete bytes, stamps in range); the poses are copied out of the bytes
    once, ``xy`` is a view of that copy. With ``yaw`` False the headings are
    not computed (``None``; the orientations are checked all the same).
    Raises :class:`EmptyPathError` for a path without poses,
    :class:`MessageError` for anything else wrong (a position beyond
    :data:`COORDINATE_LIMIT_M` too, as :func:`path_to_arrays`).
    """
    try:
        frame_id, _, stamps, doubles, _ = decode_path_doubles(data)
    except ValueError as err:
        raise MessageError(str(err)) from None
    if len(stamps) == 0:
        raise EmptyPathError()
    poses = np.array(doubles, dtype=np.float64)       # one copy, in native byte order
    xy, q = poses[:, :2], poses[:, 3:]
    with np.errstate(over='ignore', under='ignore', invalid='ignore'):
        # per pose x^2 + y^2 and the quaternion's squared norm: if the positions' sum is
        # within the coordinate limit squared (then each is), the norms' sum finite and no
        # norm zero, every position and orientation is good (nan and inf survive the sums;
        # an overflow or an underflow, a z not finite, or many positions near the limit only
        # send a path the long way)
        squares = _XY_AND_QUATERNION_ROWS @ np.square(poses).T      # (2, n): rows summed fast
        sums = squares.sum(axis=1)
        if not (sums[0] <= _COORDINATE_LIMIT_SQUARED and math.isfinite(sums[1])
                and squares[1].min() >= _SMALLEST_SQUARED_NORM):
            _check_poses(xy, q)
        headings = None
        if yaw:
            x, y, z, w = (q / np.sqrt(np.einsum('ij,ij->i', q, q))[:, None]).T
            headings = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    start = int(stamps[0])
    if len(stamps) > 1 and (stamps[1:] < stamps[:-1]).any():     # in ns: exact
        raise MessageError('pose stamps go back in time')
    t = (stamps - start) / _NS_PER_S
    return frame_id, start, t, xy, headings


@dataclass(frozen=True)
class _Point:
    """A position as ``checked_xy`` reads one from a message [m]."""

    x: float
    y: float


def _check_poses(xy: np.ndarray, q: np.ndarray) -> None:
    """Raise the MessageError of the first bad pose (as path_to_arrays says it), if any."""
    with np.errstate(invalid='ignore'):
        bad_xy = ~(np.abs(xy) <= COORDINATE_LIMIT_M).all(axis=1)    # nan too
    # suspect: not finite, or a norm within a margin of the scalar check's 1e-9 (this
    # sum may round differently from its x*x + y*y + z*z + w*w)
    bad = (bad_xy | ~np.isfinite(q).all(axis=1)
           | ~(np.einsum('ij,ij->i', q, q) >= _SMALLEST_SQUARED_NORM))
    for i in np.flatnonzero(bad).tolist():    # the scalar check has the last word
        if bad_xy[i]:
            checked_xy(_Point(float(xy[i, 0]), float(xy[i, 1])), f'pose {i}: position')
        try:
            yaw_from_quaternion(*(float(v) for v in q[i]))
        except MessageError as err:
            raise MessageError(f'pose {i}: {err}') from None


# -------------------------------------------------------------------- diagnostics


def _kv(key: str, value) -> KeyValue:
    if isinstance(value, float):
        text = f'{value:.6g}'
    else:
        text = str(value)
    return KeyValue(key=key, value=text)


def plan_to_diagnostic_status(plan: Plan, name: str, hardware_id: str = '',
                              extra: Optional[Dict[str, object]] = None) -> DiagnosticStatus:
    """
    Return the DiagnosticStatus reporting one replan.

    Level OK for a plan that is safe to fly, WARN for a safe plan with
    warnings or that gave something up (``plan.relaxed``), ERROR for a plan
    in which a drone crosses a strike zone that popped up too close to keep
    out of (by the shortest way; the warnings say whether that is proven
    unavoidable: act on it) or in which drones hold
    short of their goals (``plan.held``: no safe plan reaches them), and
    (message = failure text) for a failed plan.
    Values: status, failure, failure_code, warnings, planning_time_s, nodes,
    min_separation_m, min_strike_clearance_m, exposure_m/<drone>,
    length_m/<drone>, plus ``extra``.
    """
    d = plan.diagnostics
    status = DiagnosticStatus()
    status.name = name
    status.hardware_id = hardware_id
    warnings = tuple(plan.warnings)
    crossing = [f'{dp.id} crosses {", ".join(dp.unavoidable)}' for dp in plan.drones
                if getattr(dp, 'unavoidable', ())]
    held = tuple(getattr(plan, 'held', ()))
    if plan.ok and held:
        status.level = DiagnosticStatus.ERROR
        status.message = (f'published a plan in which {", ".join(held)} stop short of their '
                          f'goals and hold: ' + '; '.join(warnings))
    elif plan.ok and crossing:
        status.level = DiagnosticStatus.ERROR
        status.message = (f'published a plan in which a drone crosses a strike zone: '
                          f'{"; ".join(crossing)}; ' + '; '.join(warnings))
    elif plan.ok and (warnings or plan.relaxed):
        status.level = DiagnosticStatus.WARN
        status.message = (f'planned {len(plan.drones)} drones in '
                          f'{plan.planning_time_s:.3f} s; ' + '; '.join(
                              warnings or [f'gave up {", ".join(plan.relaxed)}']))
    elif plan.ok:
        status.level = DiagnosticStatus.OK
        status.message = f'planned {len(plan.drones)} drones in {plan.planning_time_s:.3f} s'
    else:
        status.level = DiagnosticStatus.ERROR
        status.message = f'planning failed: {plan.failure}'
    values = [
        _kv('status', plan.status),
        _kv('failure', plan.failure or ''),
        _kv('failure_code', plan.failure_code or ''),
        _kv('method', plan.method),
        _kv('seed', plan.seed),
        _kv('planning_time_s', float(plan.planning_time_s)),
        _kv('nodes', d.nodes),
        _kv('min_separation_m', float(d.min_separation_m)),
        _kv('min_strike_clearance_m', float(d.min_strike_clearance_m)),
        _kv('warnings', '; '.join(warnings)),
        _kv('relaxed', ', '.join(plan.relaxed)),
        _kv('held', ', '.join(held)),
    ]
    for dp in plan.drones:
        values.append(_kv(f'exposure_m/{dp.id}', float(dp.exposure_m)))
        values.append(_kv(f'length_m/{dp.id}', float(dp.length_m)))
    for key, value in (extra or {}).items():
        values.append(_kv(key, value))
    status.values = values
    return status


def diagnostic_values(status: DiagnosticStatus) -> Dict[str, str]:
    """Return a DiagnosticStatus's key/values as a dict."""
    return {kv.key: kv.value for kv in status.values}
