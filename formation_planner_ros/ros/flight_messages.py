"""
Messages of what the drones fly: timed Paths out, drone states (Odometry) in.

A drone's flight (a core :class:`~formation_planner_ros.core.curves.Curve`
on the node clock) becomes a ``nav_msgs/Path`` whose poses are stamped with
the time the drone should be there (REP 103 orientation along the direction
of travel, ``z`` the flight altitude), encoded straight to CDR bytes with
numpy (:mod:`.path_wire`): no Python object per pose. A drone stack's
``nav_msgs/Odometry`` becomes a planar state with speed, so that a replan
starts with the drone's velocity.
"""

import math
from typing import Dict, Mapping, Optional

from formation_planner_ros.core.curves import (
    Curve, flights_directions, motions_flat, sample_times_many)
from formation_planner_ros.core.model import Pose2D
from formation_planner_ros.ros.conversions import (
    all_finite, check_frame, MessageError, planar_pose)
from formation_planner_ros.ros.path_wire import direction_quaternions, encode_paths
from nav_msgs.msg import Odometry
import numpy as np

_NS_PER_S = 1_000_000_000
#: Below this speed an Odometry's direction of travel is its yaw [m/s].
HEADING_SPEED_MPS = 0.1


def flights_to_path_bytes(curves: Mapping[str, Curve], now_ns: int, from_s: float,
                          frame_id: str, dt: float,
                          altitudes_m: Optional[Mapping[str, float]] = None) -> Dict[str, bytes]:
    """
    Return the CDR bytes of every drone's ``nav_msgs/Path`` of its flight from ``from_s`` [s] on.

    ``curves`` maps drone ids to flights on one clock; ``from_s`` is the
    curve time of the node time ``now_ns`` [ns]: the pose at curve time ``t``
    is stamped ``now_ns + (t - from_s)``, the header with the first pose's
    stamp: ``now_ns`` exactly. Poses come every ``dt`` [s] and the last is
    the goal, bit for bit (a flight that ended before ``from_s`` is its one
    pose, the goal, stamped with the arrival, facing the way the drone
    arrived); a pose's orientation is the direction of travel
    (:func:`~formation_planner_ros.core.curves.flights_directions`, turned
    into a quaternion without trigonometry:
    :func:`~formation_planner_ros.ros.path_wire.direction_quaternions`), its
    ``z`` the drone's altitude in ``altitudes_m`` [m] (default 0). The
    sample times of all flights come from one grid
    (:func:`~formation_planner_ros.core.curves.sample_times_many`), the
    flights are sampled in one vectorised pass
    (:func:`~formation_planner_ros.core.curves.motions_flat`) and encoded in
    another (:func:`~formation_planner_ros.ros.path_wire.encode_paths`), so
    64 drones cost a few milliseconds, not one pass each.
    """
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f'path_dt must be a finite number > 0 s, got {dt}')
    names = list(curves)
    if not names:
        return {}
    arrival = np.array([curves[d].arrival_s for d in names])
    flying = arrival > from_s
    t, bounds = sample_times_many(np.where(flying, arrival - from_s, 0.0), dt)
    t += from_s
    t[bounds[:-1][~flying]] = arrival[~flying]      # an ended flight: its goal at its arrival
    sizes, ends = np.diff(bounds), bounds[1:]
    xy, velocity = motions_flat([curves[d] for d in names], t, bounds)
    xy[ends - 1] = [curves[d].end_xy for d in names]
    direction = flights_directions(xy, velocity, sizes)
    if not flying.all():
        # an ended flight's one pose faces the way it arrived: its last path_dt told
        ended = np.flatnonzero(~flying)
        t_end = np.column_stack([np.maximum(arrival[ended] - dt, 0.0), arrival[ended]])
        xy_end, v_end = motions_flat([curves[names[i]] for i in ended], t_end.reshape(-1),
                                     np.arange(len(ended) + 1) * 2)
        direction[ends[ended] - 1] = flights_directions(xy_end, v_end,
                                                        np.full(len(ended), 2))[1::2]
    stamps = now_ns + np.round((t - from_s) * _NS_PER_S).astype(np.int64)
    xyz = np.column_stack([xy, np.repeat([float((altitudes_m or {}).get(d, 0.0))
                                          for d in names], sizes)])
    paths = encode_paths(frame_id, [int(stamps[hi - n]) for n, hi in zip(sizes, ends)], stamps,
                         xyz, direction_quaternions(direction), sizes)
    return dict(zip(names, paths))


def odometry_to_pose2d(msg: Odometry, frame_id: Optional[str] = None) -> Pose2D:
    """
    Return the planar state (x, y [m], heading [rad], speed [m/s]) of an Odometry.

    The twist is in the child (body) frame, as nav_msgs/Odometry defines it:
    its planar magnitude is the speed, its direction (rotated by the yaw) the
    direction of travel. Raises
    :class:`~formation_planner_ros.ros.conversions.MessageError` like
    :func:`~formation_planner_ros.ros.conversions.pose_to_pose2d`, and for a
    twist that is not finite.
    """
    check_frame(msg.header.frame_id, frame_id)
    pose = planar_pose(msg.pose.pose)
    v = msg.twist.twist.linear
    if not all_finite(v.x, v.y):
        raise MessageError(f'twist ({v.x}, {v.y}) is not finite')
    speed = math.hypot(v.x, v.y)
    yaw = pose.heading_rad
    heading = yaw + math.atan2(v.y, v.x) if speed > HEADING_SPEED_MPS else yaw
    return Pose2D(pose.x, pose.y, math.remainder(heading, 2.0 * math.pi), speed)
