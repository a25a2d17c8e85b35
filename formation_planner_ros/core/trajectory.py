"""
Flyable paths through the node polylines, repaired until they pass the check.

A drone cannot fly a polyline's corners; here every interior node is rounded
by a circular arc (:mod:`.line_arc`) whose radius is what the drone needs to
turn there at its cruise speed (:attr:`.speed_profile.Limits.lateral_mps2`), or
what the segments leave room for. A drone already flying first turns from
its heading onto the first segment on a circle its current speed allows.
Arcs cut inside their corners; when a corner's arc comes too close to a
strike zone, that corner's radius is halved (the drone then slows down for
the tighter turn) until the path passes: the path converges to the node
polyline, which keeps the safety margin, so the repair terminates. A path
that still fails is never returned.
"""

from dataclasses import dataclass
from typing import Optional, Sequence

from formation_planner_ros.core.line_arc import (
    line_arc_path, LineArcPath, MIN_RADIUS_M, PathError)
from formation_planner_ros.core.model import Bounds
from formation_planner_ros.core.self_check import check_path, PathCheck
import numpy as np

RADIUS_MAX_M = 150.0     # largest corner radius [m]
MAX_REPAIRS = 12
START_RADIUS_FACTOR = 1.02   # the first turn is this much wider than the least one [-]


@dataclass(frozen=True)
class PathResult:
    """A checked path, or why none could be made."""

    path: Optional[LineArcPath]
    check: Optional[PathCheck]
    repairs: int
    reason: str = ''


def corner_radii(waypoints: np.ndarray, wished_m: float) -> np.ndarray:
    """Return the first corner radius [m] of every node (0 at start and goal)."""
    radii = np.full(len(waypoints), min(max(wished_m, MIN_RADIUS_M), RADIUS_MAX_M))
    radii[0] = radii[-1] = 0.0
    return radii


def build_path(waypoints: np.ndarray, start_heading: Optional[float], start_radius_m: float,
               wished_radius_m: float, strike: np.ndarray, bounds: Optional[Bounds],
               max_length_m: Optional[float], min_clearance_m: float = 0.0,
               escape_from: Sequence[int] = (),
               first_radius_m: Optional[float] = None) -> PathResult:
    """
    Round the corners of ``waypoints`` and repair the path until it passes the check.

    ``start_heading`` [rad] and ``start_radius_m`` [m] give the first turn
    of a drone already flying (``None``/0: it starts along the first
    segment); ``wished_radius_m`` [m] is the corner radius it can fly at
    cruise speed. ``strike`` holds the strike zones at their real radii
    ``(k, 3)`` [m]; the path keeps ``min_clearance_m`` [m] from them.
    ``escape_from`` names zones the drone starts inside (see
    :func:`.self_check.check_path`). ``first_radius_m`` [m] fixes the radius
    of the first interior node (``MIN_RADIUS_M``: turned on the spot by a
    drone that braked to a stop there; larger: a braked turn). The result
    carries the passing path, or ``None`` and the reason.
    """
    radii = corner_radii(np.asarray(waypoints, dtype=float), wished_radius_m)
    if first_radius_m is not None and len(radii) > 2:
        radii[1] = first_radius_m
    check = None
    for repair in range(MAX_REPAIRS + 1):
        try:
            path = line_arc_path(waypoints, radii, start_heading, start_radius_m)
        except PathError as err:
            return PathResult(None, None, repair, str(err))
        check = check_path(path, strike, bounds, max_length_m, min_clearance_m, escape_from)
        if check.ok:
            return PathResult(path, check, repair)
        corners = [c for c in check.bad_corners if radii[c] > MIN_RADIUS_M]
        if not corners:
            break
        radii[corners] = np.maximum(0.5 * radii[corners], MIN_RADIUS_M)
    reason = '; '.join(check.problems) if check else 'no path'
    if check is not None and check.bad_corners == [] and any(
            'strike zone' in p for p in check.problems) and start_radius_m > 0.0:
        reason += ' (the first turn from the current heading)'
    return PathResult(None, check, MAX_REPAIRS, reason)
