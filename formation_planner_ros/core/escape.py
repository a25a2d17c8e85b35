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
#: A lead-in is sampled at most this many times (every SAMPLE_STEP_M up to 10 km, more
#: coarsely beyond: a zone kilometres wide made one lead-in allocate gigabytes).
MAX_LEAD_SAMPLES = 20000
START_RADIUS_FACTOR = 1.02
BRAKE_FACTOR = 1.02        # a stop's straight is this much longer than the braking distance [-]
TURN_STRAIGHT_FACTOR = 0.6  # after a turn, fly straight at least this x its radius [-]
#: Speed shares a braked turn slows to [-]: the replanner's evasive turns, and a
#: way out when every turn at speed leaves the area.
BRAKE_SHARES = (0.5, 0.25, 0.1, 0.03)
#: The lead-in that brakes straight ahead to (almost) a stop, then turns any way.
STOP = 'stop'
MAX_BRAKE_TURN_RAD = math.radians(150.0)   # the largest turn of a braked corner [rad]
#: The screening of every heading's lead-in at once (:func:`_shortlist`) is sure of a
#: result when nothing lies within this of a threshold [m] (its rounding and that of the
#: line-arc path differ by far less) ...
SCREEN_MARGIN_M = 1e-6
#: ... and then finds the length of a lead-in to within this [m]. A lead-in longer
#: than SCREEN_MAX_M [m] is not screened: the screening samples every heading as far.
SCREEN_LENGTH_TOL_M = 1e-6
SCREEN_MAX_M = 5000.0
#: Samples x headings x zones within reach screened at once, at most (about 16 MB an
#: array); more are left to _lead, heading by heading [-].
SCREEN_MAX_VALUES = 2_000_000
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
        step = max(SAMPLE_STEP_M, path.total_length / MAX_LEAD_SAMPLES)
        p = np.append(np.arange(0.0, path.total_length, step), path.total_length)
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
    return Lead(via, psi, path.total_length, crosses, float(inside.sum() * step),
                path, float(entered.sum() * step), corner, corner_radius)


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
    # the lead-ins the screening cannot rule out, in the order of the headings
    for candidate in _shortlist(xy, heading if flying else None, radius, headings, strike,
                                clearance, bounds):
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


def _shortlist(xy: np.ndarray, heading: Optional[float], radius: float,
               headings: List[float], strike: np.ndarray, clearance: float,
               bounds: Optional[Bounds]) -> List[float]:
    """
    Return the headings [rad] whose lead-in may be the best one, in their order.

    :func:`_screen` measures every heading's lead-in at once. Where it is
    certain, its lengths inside zones are exactly those of :func:`_lead` and
    its length within :data:`SCREEN_LENGTH_TOL_M`: of those, only the best
    ones are kept (the same lengths inside zones, no longer than the
    shortest by twice the tolerance). Every heading it is not certain of is
    kept. The best lead-in among the kept headings is then the best of all.
    """
    keys, certain = _screen(xy, heading, radius, np.asarray(headings, dtype=float), strike,
                            clearance, bounds)
    sure = certain & np.isfinite(keys[:, 2])
    keep = ~certain
    if sure.any():
        best = min(tuple(k) for k in keys[sure])
        keep |= (sure & (keys[:, 0] == best[0]) & (keys[:, 1] == best[1])
                 & (keys[:, 2] <= best[2] + 2.0 * SCREEN_LENGTH_TOL_M))
    return [h for h, k in zip(headings, keep) if k]


def _screen(xy: np.ndarray, heading: Optional[float], radius: float, psi: np.ndarray,
            strike: np.ndarray, clearance: float, bounds: Optional[Bounds]
            ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return what :func:`_lead` would find for every heading ``psi`` [rad], and where it is sure.

    The lead-ins are computed together in closed form (a turn on the circle
    of ``radius`` [m], then straight on, sampled every
    :data:`SAMPLE_STEP_M`), as :func:`_lead` does with a line-arc path:
    ``keys`` ``(c, 3)`` hold ``entered_m``, ``inside_m`` and ``length_m``
    [m] (``inf`` where there is no lead-in). ``certain`` marks the headings
    for which no sample, stop test or bounds test lies within
    :data:`SCREEN_MARGIN_M` of its threshold, no turn is within a
    milliradian of half a circle: there the rounding of the two computations
    cannot part them.
    """
    c = len(psi)
    u = np.stack([np.cos(psi), np.sin(psi)], axis=1)
    here = np.asarray(xy, dtype=float)
    certain = np.ones(c, dtype=bool)
    if not (np.isfinite(here).all() and math.isfinite(radius)
            and (heading is None or math.isfinite(heading))):
        return np.full((c, 3), math.inf), ~certain      # left to _lead
    if heading is not None and radius > 0.0:
        turn = np.remainder(psi - heading + math.pi, 2.0 * math.pi) - math.pi
        mag = np.abs(turn)
        certain &= (mag < math.pi - 1e-3) & ((mag < 1e-12) | (mag > 1e-6))
        turn = np.where(mag < 1e-9, 0.0, turn)
        side = np.where(turn >= 0.0, 1.0, -1.0)
        normal = np.array([-math.sin(heading), math.cos(heading)])
        centre = here[None] + (side * radius)[:, None] * normal[None]
        a0 = np.arctan2(here[1] - centre[:, 1], here[0] - centre[:, 0])
        end = centre + radius * np.stack([np.cos(a0 + turn), np.sin(a0 + turn)], axis=1)
        arc = radius * np.abs(turn)
    else:
        side = np.ones(c)
        centre = np.repeat(here[None], c, axis=0)
        a0 = np.zeros(c)
        end = np.repeat(here[None], c, axis=0)
        arc = np.zeros(c)
    straight = np.full(c, max(MIN_STRAIGHT_M, TURN_STRAIGHT_FACTOR * radius))
    keys = np.full((c, 3), math.inf)
    if len(strike):
        _screen_zones(here, u, end, centre, a0, side, arc, straight, radius, strike,
                      clearance, keys, certain)
    else:
        keys[:] = np.stack([np.zeros(c), np.zeros(c), arc + straight], axis=1)
    ok = np.isfinite(keys[:, 2])
    ok &= _screen_bounds(here, end, end + straight[:, None] * u, centre, a0, side, arc,
                         radius, bounds, certain)
    keys[~ok] = math.inf
    return keys, certain


def _screen_zones(here: np.ndarray, u: np.ndarray, end: np.ndarray, centre: np.ndarray,
                  a0: np.ndarray, side: np.ndarray, arc: np.ndarray, straight: np.ndarray,
                  radius: float, strike: np.ndarray, clearance: float, keys: np.ndarray,
                  certain: np.ndarray) -> None:
    """
    Fill in the lengths inside zones and the length [m] of :func:`_screen`'s lead-ins.

    The straights grow (``straight`` [m], in place) as :func:`_lead`'s do until
    they end ``clearance`` [m] outside every zone they entered; ``keys`` and
    ``certain`` are :func:`_screen`'s, filled in place.
    """
    c = len(u)
    grown = strike.copy()
    grown[:, 2] += clearance
    start_gap = geometry.points_clearance_each(here[None], strike)[0]
    centre_gap = np.nan_to_num(start_gap, nan=-math.inf)   # no sample is nearer a zone
    open_ = np.ones(c, dtype=bool)
    for _ in range(3):
        rows = np.nonzero(open_)[0]
        if not len(rows):
            break
        total = arc[rows] + straight[rows]
        long = ~(total <= SCREEN_MAX_M)     # (NaN too) left to _lead, which samples it alone
        if long.any():
            certain[rows[long]] = False
            open_[rows[long]] = False
            rows, total = rows[~long], total[~long]
            if not len(rows):
                break
        # a sample count the rounding may change differs by a sample at the end, which is
        # clear of every zone when the lead-in ends there (or inside one with its last)
        count = np.ceil(total / SAMPLE_STEP_M)
        # only zones within reach of a lead-in can hold one of its samples
        reach = np.nonzero(centre_gap <= total.max() + 1.0)[0]
        if len(rows) * (count.max() + 1.0) * max(len(reach), 1) > SCREEN_MAX_VALUES:
            certain[rows] = False       # too much to sample at once: left to _lead
            break
        j = np.arange(int(count.max()) + 1)
        p = np.where(j[None] < count[:, None], j[None] * SAMPLE_STEP_M, total[:, None])
        used = j[None] <= count[:, None]
        on_arc = p < arc[rows, None]
        along = p - arc[rows, None]             # on the straight
        x = end[rows, 0, None] + along * u[rows, 0, None]
        y = end[rows, 1, None] + along * u[rows, 1, None]
        if radius > 0.0:
            # the turn is on one of two circles: sample j of it is the same for every heading
            # that turns that way (the last sample, at the end, is on the straight)
            left = side[rows] > 0.0
            for turning, sign in ((left, 1.0), (~left, -1.0)):
                if not turning.any():
                    continue
                k = int(np.nonzero(turning)[0][0])
                angle = a0[rows[k]] + sign * j * SAMPLE_STEP_M / radius
                cx, cy = centre[rows[k]]
                mask = on_arc & turning[:, None]
                x = np.where(mask, (cx + radius * np.cos(angle))[None], x)
                y = np.where(mask, (cy + radius * np.sin(angle))[None], y)
        # zone by zone (z, c, n): the broadcast stays along the samples
        zones = strike[reach]
        dx = x[None] - zones[:, 0, None, None]
        dy = y[None] - zones[:, 1, None, None]
        gap = np.sqrt(dx * dx + dy * dy) - zones[:, 2, None, None]
        gap[:, :, 0] = start_gap[reach, None]   # where the drone is: the very numbers of _lead
        inside = (gap < 0.0) & used[None]
        near = (np.abs(gap[:, :, 1:]) <= SCREEN_MARGIN_M) & used[None, :, 1:]
        certain[rows] &= ~near.any(axis=(0, 2))
        hit = np.zeros((len(rows), len(strike)), dtype=bool)
        hit[:, reach] = inside.any(axis=2).T
        via = end[rows] + straight[rows, None] * u[rows]
        needed, sure = _screen_clear(via, u[rows], grown, hit)
        certain[rows] &= sure
        done = needed <= 1e-6
        into = inside[:, done]
        new = start_gap[reach] >= 0.0               # zones the drone is not in already
        keys[rows[done]] = np.stack([
            into[new].any(axis=0).sum(axis=1) * SAMPLE_STEP_M,
            into.any(axis=0).sum(axis=1) * SAMPLE_STEP_M,
            arc[rows[done]] + straight[rows[done]]], axis=1)
        open_[rows[done]] = False
        straight[rows[~done]] += needed[~done]


def _screen_clear(via: np.ndarray, u: np.ndarray, grown: np.ndarray, hit: np.ndarray
                  ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return :func:`_clear_distance` [m] of every ``via`` along ``u`` from its ``hit`` zones.

    And whether it is sure: no containment test within :data:`SCREEN_MARGIN_M`
    of the boundary, no result within it of :func:`_lead`'s stop test.
    """
    t = np.zeros(len(via))
    sure = np.ones(len(via), dtype=bool)
    r2 = grown[None, :, 2] ** 2 - 1e-9
    for _ in range(len(grown) + 1):
        w = via[:, None] + t[:, None, None] * u[:, None] - grown[None, :, :2]
        d2 = np.einsum('czk,czk->cz', w, w)
        sure &= ~(hit & (np.abs(d2 - r2) <= SCREEN_MARGIN_M * grown[None, :, 2])).any(axis=1)
        containing = hit & (d2 < r2)
        if not containing.any():
            break
        b = np.einsum('czk,ck->cz', w, u)
        s = -b + np.sqrt(np.maximum(b * b - d2 + grown[None, :, 2] ** 2, 0.0))
        step = np.where(containing, s, -np.inf).max(axis=1)
        t = np.where(containing.any(axis=1), t + step + 1e-6, t)
    sure &= (t == 0.0) | (t > 1e-6 + SCREEN_MARGIN_M)
    return t, sure


def _screen_bounds(here: np.ndarray, end: np.ndarray, via: np.ndarray, centre: np.ndarray,
                   a0: np.ndarray, side: np.ndarray, arc: np.ndarray, radius: float,
                   bounds: Optional[Bounds], certain: np.ndarray) -> np.ndarray:
    """
    Return which lead-ins (a turn to ``end``, then to ``via`` [m]) keep inside ``bounds``.

    As :meth:`~.line_arc.LineArcPath.inside` finds from the exact extent of
    the path; ``certain`` is cleared where the answer is within
    :data:`SCREEN_MARGIN_M` of changing.
    """
    if bounds is None:
        return np.ones(len(via), dtype=bool)
    lo = np.minimum(np.minimum(here[None], end), via)
    hi = np.maximum(np.maximum(here[None], end), via)
    if radius > 0.0:
        sweep = arc / radius
        for axis_angle in (0.0, 0.5 * math.pi, math.pi, -0.5 * math.pi):
            along = np.remainder((axis_angle - a0) * side, 2.0 * math.pi)
            reached = (along <= sweep) & (arc > 0.0)
            point = centre + radius * np.array([math.cos(axis_angle), math.sin(axis_angle)])
            # (an extreme point at either end of the arc is that end: in the box already)
            lo = np.where(reached[:, None], np.minimum(lo, point), lo)
            hi = np.where(reached[:, None], np.maximum(hi, point), hi)
    margin = np.minimum.reduce([lo[:, 0] - bounds.x_min, lo[:, 1] - bounds.y_min,
                                bounds.x_max - hi[:, 0], bounds.y_max - hi[:, 1]])
    certain &= np.abs(margin + 1e-9) > SCREEN_MARGIN_M
    return margin >= -1e-9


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
