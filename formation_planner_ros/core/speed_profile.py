"""
Speed profiles along a line-arc path within the drones' dynamic limits.

A drone flies its path ``G(p)`` (:mod:`.line_arc`, ``p`` the arc length [m])
with speed ``v = p'``. Its acceleration has two parts: ``p''`` along the path
and ``v^2 kappa`` across it (``kappa`` = 1/R on arcs, 0 on lines). With the
share ``LATERAL_SHARE`` of ``max_accel_mps2`` for turning and the rest for
speeding up and braking on arcs (``a_lat^2 + a_tan^2 = max_accel^2``), and
all of it for speeding up and braking on lines, a profile that keeps
``v <= max_speed``, ``v^2 <= a_lat R`` on every arc and ``|p''| <= a_tan``
on arcs (``max_accel`` on lines) keeps ``|a| <= max_accel`` exactly.

The profile is tabulated as ``u = v^2`` on a grid of ``p`` (piece boundaries
and at most ``GRID_SPACING_M`` apart), linear in ``p`` between grid points
(constant ``p''``). The fastest profile is found with one forward and one
backward pass (``u`` may rise and fall by at most ``2 p''_max`` per metre:
in terms of the *reach* ``R(p)``, the integral of ``2 p''_max``, by at most
the difference of reach), each a cumulative minimum. A slower profile is the minimum of the fastest
one and *caps* that themselves obey the rise and fall limit: a cruise speed
(with a ramp down from the start speed) and slow-down windows (with ramps in
and out). The minimum of such profiles again obeys every limit, so
re-timing a drone (time coordination) costs a few array operations and never
moves its path.
"""

from dataclasses import dataclass, field
import math
from typing import Optional, Sequence, Tuple

from formation_planner_ros.core.curves import TimedPath
from formation_planner_ros.core.line_arc import LineArcPath
from formation_planner_ros.core.model import Scenario
import numpy as np

LATERAL_SHARE = 0.8          # of max_accel_mps2 available for turning [-]
GRID_SPACING_M = 10.0        # largest distance between profile grid points [m]
MAX_GRID_POINTS = 2000       # grid points of a very long path, besides piece boundaries
_U_TOL = 1e-6                # tolerance on v^2 [m^2/s^2]
KINK_RAD = 1e-6              # a heading jump between pieces above this is a kink [rad]
CRUISE_ITERATIONS = 40       # most steps of the cruise speed search
CRUISE_TOL_S = 0.01          # the cruise search stops this close to the wished arrival [s]
AT_REST_MPS = 0.01           # below this speed a drone is at rest and turns on the spot [m/s]


def is_flying(heading: Optional[float], speed_mps: float) -> bool:
    """
    Return whether a drone with ``heading`` [rad] and ``speed_mps`` [m/s] must turn in arcs.

    Below :data:`AT_REST_MPS` the least turn radius is under a micrometre:
    such a drone is at rest (pose-estimate noise), and its heading is free.
    """
    return heading is not None and speed_mps >= AT_REST_MPS


class ProfileError(ValueError):
    """A path this drone cannot fly within its limits (the reason says why)."""


@dataclass(frozen=True)
class Limits:
    """The dynamic limits of a drone: [m/s], [m/s^2]."""

    max_speed_mps: float
    max_accel_mps2: float
    min_speed_mps: float = 0.0

    @property
    def lateral_mps2(self) -> float:
        """Return the acceleration available for turning [m/s^2]."""
        return LATERAL_SHARE * self.max_accel_mps2

    @property
    def tangential_mps2(self) -> float:
        """Return the acceleration available along the path [m/s^2]."""
        return math.sqrt(1.0 - LATERAL_SHARE ** 2) * self.max_accel_mps2

    def turn_radius_m(self, speed_mps: float) -> float:
        """Return the least turn radius [m] at ``speed_mps`` [m/s]."""
        return speed_mps * speed_mps / self.lateral_mps2

    @staticmethod
    def of(scenario: Scenario) -> 'Limits':
        """Return the limits of ``scenario``."""
        return Limits(scenario.max_speed_mps, scenario.max_accel_mps2, scenario.min_speed_mps)


@dataclass(frozen=True, eq=False)
class SpeedPlan:
    """
    The fastest profile of one path from one start speed, ready to be re-timed.

    ``u_max`` is ``v^2`` [m^2/s^2] of the fastest profile on the grid ``p``
    [m]; ``reach`` the cumulative largest change of ``v^2`` [m^2/s^2] along
    the grid (``v^2`` changes by at most the reach between two points).
    """

    path: LineArcPath
    limits: Limits
    p: np.ndarray
    u_max: np.ndarray
    reach: np.ndarray
    v_start: float
    v_end: float
    stop_index: Optional[int] = None
    _dp: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Tabulate the grid intervals [m]."""
        object.__setattr__(self, '_dp', np.diff(self.p))

    @property
    def fastest_s(self) -> float:
        """Return the shortest possible flight time [s] of this path."""
        return _duration(self._dp, self.u_max)

    def cruise_cap(self, cruise_mps: float) -> np.ndarray:
        """Return the ``v^2`` cap of a cruise speed [m/s], ramping down from the start speed."""
        c2 = max(cruise_mps, self.limits.min_speed_mps) ** 2
        return np.maximum(c2, self.v_start ** 2 - self.reach)

    def window_cap(self, p_from: float, p_to: float, speed_mps: float) -> np.ndarray:
        """Return the ``v^2`` cap of a slow-down to ``speed_mps`` [m/s] on ``[p_from, p_to]``."""
        w2 = max(speed_mps, self.limits.min_speed_mps) ** 2
        # the window grows to grid points, so that it holds between them too
        k0 = max(int(np.searchsorted(self.p, p_from, side='right')) - 1, 0)
        k1 = min(int(np.searchsorted(self.p, p_to, side='left')), len(self.p) - 1)
        p_from, p_to = self.p[k0], self.p[k1]
        r_from, r_to = self.reach[k0], self.reach[k1]
        cap = w2 + np.maximum(np.maximum(r_from - self.reach, self.reach - r_to), 0.0)
        return np.maximum(cap, self.v_start ** 2 - self.reach)

    def profile(self, caps: Sequence[np.ndarray] = ()) -> np.ndarray:
        """Return ``v^2`` on the grid: the fastest profile under every cap."""
        u = self.u_max
        for cap in caps:
            u = np.minimum(u, cap)
        return u

    def duration(self, caps: Sequence[np.ndarray] = ()) -> float:
        """Return the flight time [s] under ``caps``."""
        return _duration(self._dp, self.profile(caps))

    def timed(self, caps: Sequence[np.ndarray] = (), delay_s: float = 0.0,
              pause_s: float = 0.0) -> TimedPath:
        """
        Return the flown curve under ``caps``.

        The drone waits ``delay_s`` [s] before it starts (only from rest) and
        ``pause_s`` [s] where it stops on its way (``stop_index``).
        """
        u = self.profile(caps)
        v = np.sqrt(np.maximum(u, 0.0))
        t = np.concatenate([[0.0], np.cumsum(_interval_times(self._dp, u))])
        p = self.p
        if pause_s > 0.0:
            if self.stop_index is None:
                raise ValueError('this drone does not stop on its way: it cannot pause')
            p, t, v = _hold(p, t, v, self.stop_index, pause_s)
        if delay_s > 0.0:
            if self.v_start > 0.0:
                raise ValueError('only a drone at rest can wait before it starts')
            p, t, v = _hold(p, t, v, 0, delay_s)
        return TimedPath(self.path, self.path.nodes, p, t, v)

    def cruise_for(self, arrival_s: float, caps: Sequence[np.ndarray] = ()) -> float:
        """
        Return the cruise speed [m/s] that arrives at ``arrival_s`` [s] (under ``caps``).

        The flight time falls as the cruise speed rises; when even the fastest
        profile is slower, the top speed is returned (the drone arrives late).
        """
        top = self.limits.max_speed_mps
        fast = self.duration([*caps])
        if fast >= arrival_s:
            return top
        low = max(self.limits.min_speed_mps, 1e-3)
        slow = self.duration([*caps, self.cruise_cap(low)])
        if slow <= arrival_s:
            return low
        # Newton on the flight time: where the cruise binds (length L_c), the time falls
        # by L_c / c^2 per m/s; safeguarded by the bracket [low, top]
        base = self.profile(caps)
        speed = min(max(self.path.total_length / arrival_s, low), top)
        for _ in range(CRUISE_ITERATIONS):
            cap = self.cruise_cap(speed)
            u = np.minimum(base, cap)
            error = _duration(self._dp, u) - arrival_s
            if -CRUISE_TOL_S <= error <= 0.0:
                return speed
            if error > 0.0:
                low = speed
            else:
                top = speed
            binding = float(np.sum(self._dp[(cap[:-1] < base[:-1]) | (cap[1:] < base[1:])]))
            # aim half a tolerance early: Newton on this convex time converges from below
            step = (error + 0.5 * CRUISE_TOL_S) * speed * speed / binding if binding > 0.0 \
                else 0.0
            guess = speed + step
            speed = guess if low < guess < top else 0.5 * (low + top)
            if top - low < 1e-9:
                break
        return top


def _hold(p: np.ndarray, t: np.ndarray, v: np.ndarray, k: int,
          seconds: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the grid with a wait of ``seconds`` [s] at grid point ``k`` (where ``v`` is 0)."""
    later = t.copy()
    later[k:] += seconds
    return (np.insert(p, k, p[k]), np.insert(later, k, t[k]), np.insert(v, k, 0.0))


def _interval_times(dp: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Return the time [s] of every grid interval (``dp`` [m] long) for ``v^2 = u`` linear."""
    v = np.sqrt(np.maximum(u, 0.0))
    return 2.0 * dp / np.maximum(v[:-1] + v[1:], 1e-12)


def _duration(dp: np.ndarray, u: np.ndarray) -> float:
    """Return the flight time [s] over grid intervals ``dp`` [m] for ``v^2 = u``."""
    return float(np.sum(_interval_times(dp, u)))


def profile_grid(path: LineArcPath, spacing_m: float = GRID_SPACING_M) -> np.ndarray:
    """
    Return the profile grid [m]: every piece boundary, points at most ``spacing_m`` apart.

    Very long paths get a coarser grid (at most ``MAX_GRID_POINTS`` between
    the boundaries); the profile stays within the limits on any grid.
    """
    spacing_m = max(spacing_m, path.total_length / MAX_GRID_POINTS)
    parts = [np.zeros(1)]
    for p0, length in zip(path.p0, path.length):
        n = max(1, int(math.ceil(length / spacing_m)))
        parts.append(p0 + length * np.arange(1, n + 1) / n)
    grid = np.concatenate(parts)
    grid[-1] = path.total_length
    return grid


def speed_limits(path: LineArcPath, p: np.ndarray, limits: Limits) -> np.ndarray:
    """Return the largest ``v^2`` [m^2/s^2] at every grid point (speed and turn limits)."""
    kappa = np.abs(path.curvature)
    piece_u = np.where(kappa > 1e-12, limits.lateral_mps2 / np.maximum(kappa, 1e-12), np.inf)
    piece_u = np.minimum(piece_u, limits.max_speed_mps ** 2)
    mid = 0.5 * (p[:-1] + p[1:])
    k = np.clip(np.searchsorted(path.p0, mid, side='right') - 1, 0, len(path.p0) - 1)
    interval_u = piece_u[k]
    node_u = np.empty(len(p))
    node_u[0] = interval_u[0]
    node_u[-1] = interval_u[-1]
    node_u[1:-1] = np.minimum(interval_u[:-1], interval_u[1:])
    # where the heading jumps (a corner with no room for its arc: a reversal) the drone
    # turns on the spot: at rest
    node_u[np.searchsorted(p, kinks(path))] = 0.0
    return node_u


def kinks(path: LineArcPath) -> np.ndarray:
    """Return the parameters [m] where ``path``'s heading jumps (by more than ``KINK_RAD``)."""
    if len(path.p0) < 2:
        return np.zeros(0)
    ends = path.heading0[:-1] + path.curvature[:-1] * path.length[:-1]
    jump = np.abs(np.remainder(path.heading0[1:] - ends + math.pi, 2.0 * math.pi) - math.pi)
    return path.p0[1:][jump > KINK_RAD]


def speed_reach(path: LineArcPath, p: np.ndarray, limits: Limits) -> np.ndarray:
    """Return the reach [m^2/s^2] on the grid: the integral of ``2 p''_max`` from the start."""
    mid = 0.5 * (p[:-1] + p[1:])
    turning = np.abs(path.curvature_at(mid)) > 1e-12
    along = np.where(turning, limits.tangential_mps2, limits.max_accel_mps2)
    return np.concatenate([[0.0], np.cumsum(2.0 * along * np.diff(p))])


def fastest(path: LineArcPath, limits: Limits, v_start: float = 0.0,
            v_end: Optional[float] = None, stop_at_m: Optional[float] = None) -> SpeedPlan:
    """
    Return the fastest profile of ``path`` from ``v_start`` to ``v_end`` [m/s].

    ``v_end`` defaults to the least flying speed (0: the drone stops at its
    goal); with ``stop_at_m`` [m] the drone comes to a stop there (and may
    wait, see :meth:`SpeedPlan.timed`). Raises :class:`ProfileError` when
    the drone cannot brake from
    ``v_start`` in time for a turn, or a turn is too tight for its least
    flying speed.
    """
    if v_end is None:
        v_end = limits.min_speed_mps
    u0, u1 = v_start * v_start, v_end * v_end
    p = profile_grid(path)
    x = speed_limits(path, p, limits)
    # an interval at rest at both ends (a short path from rest to rest, a turn on the
    # spot next to the start, the stop or the end) would take forever: split it
    rest = x <= 0.0
    rest[0] |= u0 <= 0.0
    rest[-1] |= u1 <= 0.0
    stop = _stop_index(p, stop_at_m, path.total_length)
    if stop is not None:
        rest[stop] = True
    still = np.flatnonzero(rest[:-1] & rest[1:])
    if len(still):
        p = np.insert(p, still + 1, 0.5 * (p[still] + p[still + 1]))
        x = speed_limits(path, p, limits)
    reach = speed_reach(path, p, limits)
    if u0 > x[0] + _U_TOL:
        raise ProfileError(f'start speed {v_start:.1f} m/s is above what the first piece '
                           f'allows ({math.sqrt(x[0]):.1f} m/s)')
    x[0] = u0
    stop = _stop_index(p, stop_at_m, path.total_length)      # on the grid as split
    if stop is not None:
        x[stop] = 0.0
    fwd = reach + np.minimum.accumulate(x - reach)
    if fwd[-1] < u1 - _U_TOL:
        raise ProfileError(f'cannot reach the end speed {v_end:.1f} m/s')
    fwd[-1] = min(fwd[-1], u1)
    bwd = -reach + np.minimum.accumulate((fwd + reach)[::-1])[::-1]
    if bwd[0] < u0 - _U_TOL:
        top = math.sqrt(max(bwd[0], 0.0))
        raise ProfileError(f'cannot brake from {v_start:.1f} m/s in time for a turn '
                           f'(at most {top:.1f} m/s at the start)')
    bwd[0] = u0
    floor = limits.min_speed_mps ** 2
    if floor > 0.0 and np.any(bwd[1:] < floor - _U_TOL):
        k = int(np.argmax(bwd[1:] < floor - _U_TOL)) + 1
        raise ProfileError(f'a turn at p={p[k]:.0f} m is too tight for the least speed '
                           f'{limits.min_speed_mps:g} m/s')
    if stop is not None:
        bwd[stop] = 0.0
    return SpeedPlan(path, limits, p, bwd, reach, float(v_start), float(v_end), stop)


def _stop_index(p: np.ndarray, stop_at_m: Optional[float], length_m: float) -> Optional[int]:
    """Return the interior grid index of a stop at ``stop_at_m`` [m] (None: no stop there)."""
    if stop_at_m is None or not 0.0 < stop_at_m < length_m:
        return None
    return int(np.clip(np.searchsorted(p, stop_at_m), 1, len(p) - 2))


def max_speed_and_accel(curve: TimedPath) -> Tuple[float, float]:
    """Return the exact peak speed [m/s] and acceleration [m/s^2] of a timed line-arc path."""
    v = curve.grid_v
    kappa_left = np.abs(curve.geometry.curvature_at(
        np.minimum(curve.grid_p[:-1] + 1e-9, curve.geometry.total_length)))
    along = np.abs(curve.grid_a)
    lateral = kappa_left * np.maximum(v[:-1], v[1:]) ** 2
    accel = np.sqrt(along ** 2 + lateral ** 2)
    return float(v.max()), float(accel.max()) if len(accel) else 0.0
