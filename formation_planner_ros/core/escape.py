"""
Lead-ins: how a drone gets out of (or past) a strike zone that popped up too close.

A drone caught inside a zone (it popped up over it) must leave; a drone
flying at speed towards a zone that popped up a few tens of metres ahead may
not be able to avoid it at all. Either way the lead-in is a turn from the
drone's heading onto a heading ``psi`` on the tightest circle its speed
allows (none for a drone at rest), then straight on until it is clear of
every zone the lead-in entered (plus a clearance). The node planner starts
where the lead-in ends. Of the candidate headings the one that spends the
least length inside zones the drone is not in already wins (a way out
never runs into a second zone when it need not), then the least length
inside zones, then the shortest; a given heading (an evasive turn the
replanner chose) is taken as it is. A :class:`BrakeTurn` first brakes
straight ahead with all of ``max_accel_mps2`` to a share of its speed,
then turns onto its heading on the much tighter circle of that speed: the
drone brakes and turns, instead of turning wide at its full speed.
"""

import dataclasses
from dataclasses import dataclass
import math
from typing import List, Optional, Tuple

from formation_planner_ros.core import geometry
from formation_planner_ros.core.line_arc import (
    line_arc_path, LineArcPath, MIN_RADIUS_M, PathError)
from formation_planner_ros.core.memo import Memo
from formation_planner_ros.core.model import Bounds
from formation_planner_ros.core.speed_profile import is_flying, Limits
import numpy as np

DIRECTIONS = 36            # candidate headings of a way out
MIN_STRAIGHT_M = 20.0      # straight flight after the turn, at least [m]
SAMPLE_STEP_M = 0.5        # resolution of the length inside zones [m]
START_RADIUS_FACTOR = 1.02
BRAKE_FACTOR = 1.02        # a stop's straight is this much longer than the braking distance [-]
TURN_STRAIGHT_FACTOR = 0.6  # after a turn, fly straight at least this x its radius [-]
#: Speed shares a braked turn slows to [-]: the replanner's evasive turns, and a
#: way out when every turn at speed leaves the area.
BRAKE_SHARES = (0.5, 0.25, 0.1, 0.03)
#: The lead-in that brakes straight ahead to (almost) a stop, then turns any way.
STOP = 'stop'
MAX_BRAKE_TURN_RAD = math.radians(150.0)   # the largest turn of a braked corner [rad]
#: Lead-ins remembered: a replan's ladder asks for the same drone's way out
#: again with every attempt (priority, evasive turns, unavoidable) [-].
CACHE_SIZE = 512


@dataclass(frozen=True)
class BrakeTurn:
    """A lead-in: brake straight on to ``speed_share`` of the speed, then turn onto ``psi``."""

    psi: float
    speed_share: float


@dataclass(frozen=True)
class Lead:
    """
    A lead-in: where the node planner starts (``via`` [m], ``heading`` [rad]).

    ``length_m`` [m] is its length, ``crosses`` the indices of the strike
    zones it enters (or starts in), ``inside_m`` [m] its length inside them
    and ``entered_m`` [m] the part of it inside zones the drone was not in.
    """

    via: np.ndarray
    heading: Optional[float]
    length_m: float
    crosses: Tuple[int, ...]
    inside_m: float
    path: LineArcPath
    entered_m: float = 0.0
    corner: Optional[np.ndarray] = None
    corner_radius_m: float = 0.0


def _turn_end(xy: np.ndarray, heading: float, radius: float,
              psi: float) -> Tuple[np.ndarray, float]:
    """Return where a turn of ``radius`` [m] from ``heading`` onto ``psi`` [rad] ends."""
    turn = math.remainder(psi - heading, 2.0 * math.pi)
    if radius <= 0.0 or abs(turn) < 1e-9:
        return xy.copy(), heading
    sign = math.copysign(1.0, turn)
    normal = np.array([-math.sin(heading), math.cos(heading)])
    centre = xy + sign * radius * normal
    start_angle = math.atan2(xy[1] - centre[1], xy[0] - centre[0])
    end_angle = start_angle + turn
    return centre + radius * np.array([math.cos(end_angle), math.sin(end_angle)]), psi


def _clear_distance(point: np.ndarray, u: np.ndarray, circles: np.ndarray) -> float:
    """Return how far [m] along ``u`` from ``point`` until outside every circle it meets."""
    t = 0.0
    for _ in range(len(circles) + 1):
        w = point + t * u - circles[:, :2]
        d2 = np.einsum('ij,ij->i', w, w)
        containing = d2 < circles[:, 2] ** 2 - 1e-9
        if not containing.any():
            break
        b = w[containing] @ u
        s = -b + np.sqrt(np.maximum(b * b - d2[containing] + circles[containing, 2] ** 2, 0.0))
        t += float(s.max()) + 1e-6
    return t


def _lead(xy: np.ndarray, heading: Optional[float], radius: float, psi: float,
          strike: np.ndarray, clearance: float, bounds: Optional[Bounds],
          brake_m: float = 0.0, min_straight_m: float = MIN_STRAIGHT_M,
          start: Optional[np.ndarray] = None, corner_radius: float = 0.0) -> Optional[Lead]:
    """
    Return the lead-in onto ``psi`` [rad], ``None`` when it leaves the area.

    With ``start`` [m] the drone flies straight from ``start`` to the corner
    ``xy`` and turns there on ``corner_radius`` [m] (a braked turn).
    """
    end, _ = _turn_end(xy, heading, radius, psi) if heading is not None else (xy.copy(), psi)
    u = np.array([math.cos(psi), math.sin(psi)])
    grown = strike.copy()
    if len(grown):
        grown[:, 2] += clearance
    # room to turn into the node planner's first corner (or to stop before it)
    straight = max(min_straight_m, TURN_STRAIGHT_FACTOR * radius, brake_m)
    for _ in range(3):      # the turn itself may run into zones the straight must leave
        via = end + straight * u
        try:
            if start is None:
                path = line_arc_path(np.array([xy, via]), [0.0, 0.0],
                                     heading if radius > 0.0 else None, radius)
            else:
                path = line_arc_path(np.array([start, xy, via]), [0.0, corner_radius, 0.0])
        except PathError:
            return None
        p = np.append(np.arange(0.0, path.total_length, SAMPLE_STEP_M), path.total_length)
        pts = path(p)
        if not len(strike):
            break
        gap = geometry.points_clearance_each(pts, strike)
        hit = np.nonzero((gap < 0.0).any(axis=0))[0]
        needed = _clear_distance(via, u, grown[hit]) if len(hit) else 0.0
        if needed <= 1e-6:
            break
        straight += needed
    else:
        return None
    if bounds is not None and not path.inside(bounds):
        return None
    corner = None if start is None else xy.copy()
    if not len(strike):
        return Lead(via, psi, path.total_length, (), 0.0, path, 0.0, corner, corner_radius)
    inside = (gap < 0.0).any(axis=1)
    new = gap[0] >= 0.0                        # zones the drone is not in already
    entered = (gap[:, new] < 0.0).any(axis=1) if new.any() else np.zeros(len(p), dtype=bool)
    crosses = tuple(int(k) for k in np.nonzero((gap < 0.0).any(axis=0))[0])
    return Lead(via, psi, path.total_length, crosses, float(inside.sum() * SAMPLE_STEP_M),
                path, float(entered.sum() * SAMPLE_STEP_M), corner, corner_radius)


_LEADS = Memo(CACHE_SIZE)


def _read_only(lead: Optional[Lead]) -> Optional[Lead]:
    """Return ``lead`` with its arrays read-only (every caller of the memo shares them)."""
    if lead is not None:
        for value in (lead, lead.path):
            for f in dataclasses.fields(value):
                array = getattr(value, f.name)
                if isinstance(array, np.ndarray):
                    array.setflags(write=False)
    return lead


def way_out(xy: np.ndarray, heading: Optional[float], speed: float, strike: np.ndarray,
            clearance: float, bounds: Optional[Bounds], limits: Limits,
            psi=None) -> Optional[Lead]:
    """
    Return the lead-in of a drone at ``xy`` [m] with ``heading`` [rad] and ``speed`` [m/s].

    ``strike`` are the strike zones ``(k, 3)`` [m]; the lead-in ends
    ``clearance`` [m] outside every zone it entered and inside ``bounds``.
    With ``psi`` [rad] that heading is taken; with :data:`STOP` the drone
    brakes straight ahead and the node planner may then turn it any way;
    with a :class:`BrakeTurn` it brakes, then turns (:func:`brake_turn`);
    otherwise the best of :data:`DIRECTIONS` headings (and the radial ones
    out of the zones the drone is in). ``None`` when every lead-in leaves
    the area. The answer is remembered (:data:`CACHE_SIZE` of them): it is a
    function of the arguments alone, and its arrays are read-only.
    """
    xy = np.asarray(xy, dtype=float)
    strike = np.asarray(strike, dtype=float).reshape(-1, 3)
    key = (xy.tobytes(), heading, float(speed), strike.tobytes(), float(clearance), bounds,
           limits, psi)
    found, lead = _LEADS.get(key)
    if not found:
        lead = _read_only(_way_out(xy, heading, speed, strike, clearance, bounds, limits, psi))
        _LEADS.put(key, lead)
    return lead


def _way_out(xy: np.ndarray, heading: Optional[float], speed: float, strike: np.ndarray,
             clearance: float, bounds: Optional[Bounds], limits: Limits,
             psi=None) -> Optional[Lead]:
    """Return the lead-in :func:`way_out` describes (computed)."""
    flying = is_flying(heading, speed)
    radius = START_RADIUS_FACTOR * limits.turn_radius_m(speed) if flying else 0.0
    brake = BRAKE_FACTOR * speed * speed / (2.0 * limits.max_accel_mps2)
    if psi == STOP:
        if not flying or heading is None:
            return None
        lead = _lead(xy, heading, 0.0, heading, strike, clearance, bounds, brake + 0.3, 1.0)
        return None if lead is None else dataclasses.replace(lead, heading=None)
    if isinstance(psi, BrakeTurn):
        return brake_turn(xy, heading, speed, psi, strike, clearance, bounds, limits)
    if psi is not None:
        return _lead(xy, heading if flying else None, radius, psi, strike, clearance, bounds)
    headings: List[float] = list(np.linspace(-math.pi, math.pi, DIRECTIONS, endpoint=False))
    if len(strike):
        offsets = xy - strike[:, :2]
        inside = np.hypot(offsets[:, 0], offsets[:, 1]) < strike[:, 2]
        headings += [math.atan2(o[1], o[0]) for o in offsets[inside]]
    if flying and heading is not None:
        headings.append(heading)
    best = None
    for candidate in headings:
        lead = _lead(xy, heading if flying else None, radius, candidate, strike, clearance,
                     bounds)
        if lead is not None and (best is None or (lead.entered_m, lead.inside_m, lead.length_m)
                                 < (best.entered_m, best.inside_m, best.length_m)):
            best = lead
    if best is None and flying:
        # every turn at speed leaves the area (a drone near its edge): brake, then turn
        for k in BRAKE_SHARES:
            for candidate in headings:
                lead = brake_turn(xy, heading, speed, BrakeTurn(candidate, k), strike,
                                  clearance, bounds, limits)
                if lead is not None and (best is None or (
                        lead.entered_m, lead.inside_m, lead.length_m)
                        < (best.entered_m, best.inside_m, best.length_m)):
                    best = lead
    return best


def brake_turn(xy: np.ndarray, heading: Optional[float], speed: float, turn: BrakeTurn,
               strike: np.ndarray, clearance: float, bounds: Optional[Bounds],
               limits: Limits) -> Optional[Lead]:
    """
    Return the lead-in that brakes to ``turn.speed_share`` of ``speed`` [m/s], then turns.

    The drone flies straight on while it brakes with ``max_accel_mps2`` from
    ``v`` to ``k v`` (``BRAKE_FACTOR (v^2 - k^2 v^2) / (2 a_max)`` [m]), then
    turns onto ``turn.psi`` [rad] on a corner of the least radius at ``k v``
    (the speed profile slows it to that speed in time). ``None`` for a drone
    at rest, a turn over :data:`MAX_BRAKE_TURN_RAD`, or a lead-in that
    leaves the area.
    """
    if not is_flying(heading, speed) or heading is None:
        return None
    delta = abs(math.remainder(turn.psi - heading, 2.0 * math.pi))
    if delta > MAX_BRAKE_TURN_RAD:
        return None
    k = min(max(turn.speed_share, 0.0), 1.0)
    radius = max(START_RADIUS_FACTOR * limits.turn_radius_m(k * speed), MIN_RADIUS_M)
    brake = BRAKE_FACTOR * (1.0 - k * k) * speed * speed / (2.0 * limits.max_accel_mps2)
    reach = radius * math.tan(0.5 * delta)
    # the node path lends at most half of a segment to a corner: both keep twice the reach
    ahead = max(brake + reach, 2.0 * reach) + 1e-3
    corner = xy + ahead * np.array([math.cos(heading), math.sin(heading)])
    return _lead(corner, None, 0.0, turn.psi, strike, clearance, bounds,
                 max(2.0 * reach, reach + MIN_STRAIGHT_M, reach + TURN_STRAIGHT_FACTOR * radius),
                 start=xy, corner_radius=radius)
