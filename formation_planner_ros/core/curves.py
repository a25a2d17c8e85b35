"""
Flown curves: where a drone is, how fast and how hard it turns, at every time.

Every curve starts at ``t = 0`` and ends at ``arrival_s``; before the start it
is at its first point, after the arrival it holds its last point (velocity
and acceleration zero). All curves answer the same questions:

- ``curve(t)`` positions [m], ``curve.velocity(t)`` [m/s],
  ``curve.acceleration(t)`` [m/s^2], for arrays of times [s];
- ``curve.sample(dt)`` the samples every ``dt`` [s], ending exactly at the
  arrival (first and last sample bit for bit the start and the goal);
- ``curve.breakpoints_t`` the times [s] where the curve's pieces meet (the
  acceleration may jump there).

:class:`Trajectory` is a cubic spline in time (as hand-made curves and plans
read back are); :class:`TimedPath` is what the planner builds: a fixed
geometric curve ``G(p)`` with a speed profile ``p(t)`` along it (piecewise
constant ``p''``), so that re-timing never moves the geometry;
:class:`Spliced` flies one curve up to a time and another after it (a
replan's handover); :class:`Shifted` is a curve seen from a later start
(the rest of a committed plan, as a moving obstacle).
"""

from dataclasses import dataclass, field
import functools
from typing import Any, List, Optional, Sequence, Tuple

from formation_planner_ros.core.line_arc import LineArcPath
import numpy as np
from scipy.interpolate import PPoly


#: Speeds below this are standing still when orienting poses [m/s].
STILL_SPEED_MPS = 1e-9


def sample_times(end_s: float, dt: float) -> np.ndarray:
    """Return times ``0, dt, 2 dt, ...`` up to ``end_s`` [s], ending exactly at it."""
    n = int(np.floor(end_s / dt + 1e-9))
    t = np.arange(n + 1) * dt
    if end_s - t[-1] > 1e-9:
        t = np.append(t, end_s)
    else:
        t[-1] = end_s
    return t


def sample_times_many(ends_s, dt: float) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return :func:`sample_times` of every end in ``ends_s`` [s], end to end, and their bounds.

    The samples of end ``i`` are ``t[bounds[i]:bounds[i + 1]]``, bit for bit
    ``sample_times(ends_s[i], dt)``: the times of many flights in a few
    numpy operations instead of a few per flight.
    """
    ends = np.asarray(ends_s, dtype=float).reshape(-1)
    n = np.floor(ends / dt + 1e-9).astype(np.intp)
    sizes = n + 1 + (ends - n * dt > 1e-9)
    bounds = np.concatenate([[0], np.cumsum(sizes)]).astype(np.intp)
    t = (np.arange(bounds[-1]) - np.repeat(bounds[:-1], sizes)) * dt
    t[bounds[1:] - 1] = ends
    return t, bounds


class Curve:
    """The interface every flown curve offers (see the module docstring)."""

    @property
    def arrival_s(self) -> float:
        """Return the arrival time [s] (after it the curve holds its end point)."""
        raise NotImplementedError

    @property
    def breakpoints_t(self) -> np.ndarray:
        """Return the times [s] where the curve's pieces meet, from 0 to arrival."""
        raise NotImplementedError

    @property
    def start_xy(self) -> np.ndarray:
        """Return the first point [m]."""
        raise NotImplementedError

    @property
    def end_xy(self) -> np.ndarray:
        """Return the last point [m]."""
        raise NotImplementedError

    def __call__(self, t) -> np.ndarray:
        """Return positions [m] at times ``t`` [s], shape ``t.shape + (2,)``."""
        raise NotImplementedError

    def velocity(self, t) -> np.ndarray:
        """Return velocities [m/s] at times ``t`` [s] (zero outside the curve)."""
        raise NotImplementedError

    def acceleration(self, t) -> np.ndarray:
        """Return accelerations [m/s^2] at times ``t`` [s] (zero outside the curve)."""
        raise NotImplementedError

    def kinematics(self, t) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(positions [m], velocities [m/s], accelerations [m/s^2])`` at ``t`` [s]."""
        return self(t), self.velocity(t), self.acceleration(t)

    def sample(self, dt: float) -> Tuple[np.ndarray, np.ndarray]:
        """Return ``(t, xy)`` every ``dt`` [s] from 0 to arrival, ends exact."""
        t = sample_times(self.arrival_s, dt)
        xy = self(t)
        xy[0] = self.start_xy
        xy[-1] = self.end_xy
        return t, xy


def _outside(t: np.ndarray, end: float) -> np.ndarray:
    return (t < 0.0) | (t > end)


class KnotCurve(Curve):
    """A curve through the knots ``knots_xy`` [m]: it starts at the first, ends at the last."""

    knots_xy: np.ndarray

    @property
    def start_xy(self) -> np.ndarray:
        """Return the first knot [m]."""
        return np.asarray(self.knots_xy[0], dtype=float)

    @property
    def end_xy(self) -> np.ndarray:
        """Return the last knot [m]."""
        return np.asarray(self.knots_xy[-1], dtype=float)


@dataclass(frozen=True, eq=False)
class Trajectory(KnotCurve):
    """
    A drone's flown curve ``(x(t), y(t))`` as a cubic spline in time.

    ``knots_t`` [s] and ``knots_xy`` [m] are the interpolated knots; the curve
    starts at ``t = 0`` and reaches its last knot at ``arrival_s``.
    """

    knots_t: np.ndarray
    knots_xy: np.ndarray
    spline: PPoly

    @property
    def arrival_s(self) -> float:
        """Return the arrival time at the goal [s]."""
        return float(self.knots_t[-1])

    @property
    def breakpoints_t(self) -> np.ndarray:
        """Return the knot times [s]."""
        return np.asarray(self.knots_t, dtype=float)

    def __call__(self, t) -> np.ndarray:
        """Return positions [m] at ``t`` [s], clamped to ``[0, arrival_s]``."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.arrival_s)
        return self.spline(t)

    def _derivative(self, t, order: int) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        value = self.spline(np.clip(t, 0.0, self.arrival_s), order)
        return np.where(_outside(t, self.arrival_s)[..., None], 0.0, value)

    def velocity(self, t) -> np.ndarray:
        """Return velocities [m/s] at ``t`` [s] (zero outside the curve)."""
        return self._derivative(t, 1)

    def acceleration(self, t) -> np.ndarray:
        """Return accelerations [m/s^2] at ``t`` [s] (zero outside the curve)."""
        return self._derivative(t, 2)


@dataclass(frozen=True, eq=False)
class TimedPath(KnotCurve):
    """
    A geometric path ``G(p)`` flown with the speed profile ``p(t)``.

    ``geometry`` is a :class:`~formation_planner_ros.core.line_arc.LineArcPath`
    (``p`` its arc length [m]). The profile is given on ``grid_p``: at
    ``grid_t[k]`` [s] the drone is at ``p = grid_p[k]`` with speed
    ``p' = grid_v[k]`` [m/s], and between two grid points ``p''`` is
    constant (an interval of zero length is a wait: a drone on the ground
    that starts later).
    """

    geometry: Any
    knots_xy: np.ndarray
    grid_p: np.ndarray
    grid_t: np.ndarray
    grid_v: np.ndarray
    grid_a: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Tabulate ``p''`` [m/s^2] of every grid interval."""
        dp = np.diff(self.grid_p)
        dv2 = self.grid_v[1:] ** 2 - self.grid_v[:-1] ** 2
        accel = np.divide(dv2, 2.0 * dp, out=np.zeros_like(dp), where=dp > 0.0)
        object.__setattr__(self, 'grid_a', accel)

    @functools.cached_property
    def intervals_table(self) -> np.ndarray:
        """
        Return the (5, k - 1) table of the grid intervals, for :func:`motions`.

        Rows, per interval: start time [s], start speed [m/s], ``p''``
        [m/s^2], start and end ``p`` [m]; one column gathered per sample
        instead of five arrays. Built on first use (most curves are never
        sampled so).
        """
        return np.array([self.grid_t[:-1], self.grid_v[:-1], self.grid_a,
                         self.grid_p[:-1], self.grid_p[1:]])

    @property
    def arrival_s(self) -> float:
        """Return the arrival time at the end of the path [s]."""
        return float(self.grid_t[-1])

    @property
    def breakpoints_t(self) -> np.ndarray:
        """Return the profile's grid times [s]."""
        return self.grid_t

    def state_at(self, t) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(p [m], p' [m/s], p'' [m/s^2])`` at times ``t`` [s] (clamped)."""
        # np.minimum/np.maximum: np.clip costs a few microseconds more per call
        t = np.minimum(np.maximum(np.asarray(t, dtype=float), 0.0), self.arrival_s)
        k = np.minimum(np.maximum(np.searchsorted(self.grid_t, t, side='right') - 1, 0),
                       len(self.grid_t) - 2)
        tau = t - self.grid_t[k]
        v0 = self.grid_v[k]
        a = self.grid_a[k]
        p = np.minimum(self.grid_p[k] + v0 * tau + 0.5 * a * tau * tau, self.grid_p[k + 1])
        return p, v0 + a * tau, a

    def __call__(self, t) -> np.ndarray:
        """Return positions [m] at ``t`` [s], clamped to ``[0, arrival_s]``."""
        p, _, _ = self.state_at(t)
        return self.geometry(p)

    def velocity(self, t) -> np.ndarray:
        """Return velocities [m/s] at ``t`` [s] (zero outside the curve)."""
        t = np.asarray(t, dtype=float)
        p, v, _ = self.state_at(t)
        value = self.geometry.tangent(p) * v[..., None]
        return np.where(_outside(t, self.arrival_s)[..., None], 0.0, value)

    def acceleration(self, t) -> np.ndarray:
        """Return accelerations [m/s^2] at ``t`` [s] (zero outside the curve)."""
        return self.kinematics(t)[2]

    def kinematics(self, t) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return positions, velocities and accelerations at ``t`` [s] from one lookup."""
        t = np.asarray(t, dtype=float)
        p, v, a = self.state_at(t)
        xy, tangent, curvature = self.geometry.frame(p)
        normal = np.stack([-tangent[..., 1], tangent[..., 0]], axis=-1)
        velocity = tangent * v[..., None]
        lateral = curvature * v * v
        accel = tangent * a[..., None] + normal * lateral[..., None]
        outside = _outside(t, self.arrival_s)
        if outside.any():
            velocity = np.where(outside[..., None], 0.0, velocity)
            accel = np.where(outside[..., None], 0.0, accel)
        return xy, velocity, accel


@dataclass(frozen=True, eq=False)
class Spliced(Curve):
    """``first`` up to ``split_s`` [s], then ``second`` (its time 0 at ``split_s``)."""

    first: Curve
    second: Curve
    split_s: float

    @property
    def arrival_s(self) -> float:
        """Return the arrival of the second curve [s] on this curve's clock."""
        return self.split_s + self.second.arrival_s

    @property
    def breakpoints_t(self) -> np.ndarray:
        """Return both curves' breakpoints [s] on this curve's clock."""
        first = self.first.breakpoints_t
        return np.concatenate([first[first < self.split_s], [self.split_s],
                               self.split_s + self.second.breakpoints_t[1:]])

    @property
    def start_xy(self) -> np.ndarray:
        """Return the first curve's first point [m]."""
        return self.first.start_xy

    @property
    def end_xy(self) -> np.ndarray:
        """Return the second curve's last point [m]."""
        return self.second.end_xy

    def _parts(self, t) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``t`` [s] flattened and the masks of the times on each curve."""
        flat = np.asarray(t, dtype=float).reshape(-1)
        early = flat < self.split_s
        return flat, early, ~early

    def _pick(self, t, method: str) -> np.ndarray:
        # Each curve is asked only at its own times: a chain of splices
        # (replans faster than their handovers) costs one evaluation per time.
        shape = np.shape(t)
        flat, early, late = self._parts(t)
        out = np.zeros(flat.shape + (2,))
        if early.any():
            out[early] = getattr(self.first, method)(flat[early])
            if method != '__call__':
                out[early & (flat < 0.0)] = 0.0
        if late.any():
            out[late] = getattr(self.second, method)(flat[late] - self.split_s)
            if method != '__call__':
                out[late & (flat > self.arrival_s)] = 0.0
        return out.reshape(shape + (2,))

    def __call__(self, t) -> np.ndarray:
        """Return positions [m] at ``t`` [s]."""
        return self._pick(t, '__call__')

    def velocity(self, t) -> np.ndarray:
        """Return velocities [m/s] at ``t`` [s]."""
        return self._pick(t, 'velocity')

    def acceleration(self, t) -> np.ndarray:
        """Return accelerations [m/s^2] at ``t`` [s]."""
        return self._pick(t, 'acceleration')

    def kinematics(self, t) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return positions, velocities and accelerations at ``t`` [s], each curve asked once."""
        shape = np.shape(t)
        flat, early, late = self._parts(t)
        out = [np.zeros(flat.shape + (2,)) for _ in range(3)]
        for mask, curve, local, still in (
                (early, self.first, flat[early], flat[early] < 0.0),
                (late, self.second, flat[late] - self.split_s, flat[late] > self.arrival_s)):
            if not mask.any():
                continue
            for k, values in enumerate(curve.kinematics(local)):
                out[k][mask] = values
                if k:
                    out[k][np.flatnonzero(mask)[still]] = 0.0
        xy, velocity, accel = (a.reshape(shape + (2,)) for a in out)
        return xy, velocity, accel


@dataclass(frozen=True, eq=False)
class Shifted(Curve):
    """The part of ``curve`` from ``offset_s`` [s] on, with that instant as time 0."""

    curve: Curve
    offset_s: float

    @property
    def arrival_s(self) -> float:
        """Return the time left to the arrival [s] (0 when already arrived)."""
        return max(0.0, self.curve.arrival_s - self.offset_s)

    @property
    def breakpoints_t(self) -> np.ndarray:
        """Return the remaining breakpoints [s], from 0."""
        b = self.curve.breakpoints_t - self.offset_s
        return np.concatenate([[0.0], b[b > 0.0]])

    @property
    def start_xy(self) -> np.ndarray:
        """Return the position at the offset [m]."""
        return np.asarray(self.curve(self.offset_s), dtype=float)

    @property
    def end_xy(self) -> np.ndarray:
        """Return the last point [m]."""
        return self.curve.end_xy

    def __call__(self, t) -> np.ndarray:
        """Return positions [m] at ``t`` [s] after the offset."""
        return self.curve(np.maximum(np.asarray(t, dtype=float), 0.0) + self.offset_s)

    def velocity(self, t) -> np.ndarray:
        """Return velocities [m/s] at ``t`` [s] after the offset."""
        return self.curve.velocity(np.asarray(t, dtype=float) + self.offset_s)

    def acceleration(self, t) -> np.ndarray:
        """Return accelerations [m/s^2] at ``t`` [s] after the offset."""
        return self.curve.acceleration(np.asarray(t, dtype=float) + self.offset_s)

    def kinematics(self, t) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return positions, velocities and accelerations at ``t`` [s] after the offset."""
        t = np.asarray(t, dtype=float)
        xy, velocity, accel = self.curve.kinematics(t + self.offset_s)
        if np.any(t < 0.0):     # positions before the offset hold its point
            xy = self(t)
        return xy, velocity, accel


@dataclass(frozen=True, eq=False)
class Straight(Curve):
    """Flight in a straight line at constant velocity ``velocity`` [m/s] for ``duration_s`` [s]."""

    origin: np.ndarray
    velocity_mps: np.ndarray
    duration_s: float

    @property
    def arrival_s(self) -> float:
        """Return the end of the straight flight [s]."""
        return self.duration_s

    @property
    def breakpoints_t(self) -> np.ndarray:
        """Return its start and end [s]."""
        return np.array([0.0, self.duration_s])

    @property
    def start_xy(self) -> np.ndarray:
        """Return the first point [m]."""
        return np.asarray(self.origin, dtype=float)

    @property
    def end_xy(self) -> np.ndarray:
        """Return the last point [m]."""
        return np.asarray(self.origin + self.duration_s * self.velocity_mps, dtype=float)

    def __call__(self, t) -> np.ndarray:
        """Return positions [m] at ``t`` [s], clamped to the flight."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration_s)
        return self.origin + t[..., None] * self.velocity_mps

    def velocity(self, t) -> np.ndarray:
        """Return the velocity [m/s] on the flight, zero outside it."""
        t = np.asarray(t, dtype=float)
        v = np.broadcast_to(self.velocity_mps, t.shape + (2,))
        return np.where(_outside(t, self.duration_s)[..., None], 0.0, v)

    def acceleration(self, t) -> np.ndarray:
        """Return zeros [m/s^2]."""
        return np.zeros(np.asarray(t, dtype=float).shape + (2,))


@dataclass(frozen=True, eq=False)
class Accelerating(Straight):
    """
    Flight at the constant acceleration ``accel_mps2`` [m/s^2] for ``duration_s`` [s].

    It starts at ``origin`` [m] with ``velocity_mps`` [m/s]: an evasive
    manoeuvre that brakes and turns at once.
    """

    accel_mps2: np.ndarray = field(default_factory=lambda: np.zeros(2))

    @property
    def end_xy(self) -> np.ndarray:
        """Return the last point [m]."""
        return self(np.array([self.duration_s]))[0]

    def __call__(self, t) -> np.ndarray:
        """Return positions [m] at ``t`` [s], clamped to the flight."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration_s)[..., None]
        return self.origin + t * self.velocity_mps + 0.5 * t * t * self.accel_mps2

    def velocity(self, t) -> np.ndarray:
        """Return the velocity [m/s] on the flight, zero outside it."""
        t = np.asarray(t, dtype=float)
        v = self.velocity_mps + t[..., None] * self.accel_mps2
        return np.where(_outside(t, self.duration_s)[..., None], 0.0, v)

    def acceleration(self, t) -> np.ndarray:
        """Return the acceleration [m/s^2] on the flight, zero outside it."""
        t = np.asarray(t, dtype=float)
        a = np.broadcast_to(self.accel_mps2, t.shape + (2,))
        return np.where(_outside(t, self.duration_s)[..., None], 0.0, a)


def tail(curve: Curve, offset_s: float) -> Curve:
    """
    Return ``curve`` from ``offset_s`` [s] on, with that instant as time 0.

    The same as ``Shifted(curve, offset_s)``, but a splice already behind
    ``offset_s`` is dropped, so that a long chain of replans does not nest
    one level deeper with every handover.
    """
    if isinstance(curve, Shifted):
        return tail(curve.curve, curve.offset_s + offset_s)
    if isinstance(curve, Spliced):
        if offset_s >= curve.split_s:
            return tail(curve.second, offset_s - curve.split_s)
        return Spliced(tail(curve.first, offset_s), curve.second, curve.split_s - offset_s)
    return Shifted(curve, offset_s) if offset_s != 0.0 else curve


def travel_headings(curve: Curve, t: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """
    Return the direction of travel [rad] at samples ``t`` [s], ``xy`` [m] of ``curve``.

    The angle of :func:`travel_directions`: where the drone stands still
    the heading of its last motion is held (before any motion: the direction
    of its first move, else 0).
    """
    direction = travel_directions(curve, t, xy)
    return np.arctan2(direction[:, 1], direction[:, 0])


def travel_directions(curve: Curve, t: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Return the unit directions of travel (n, 2) at samples ``t`` [s], ``xy`` [m]."""
    xy = np.asarray(xy, dtype=float)
    return flights_directions(xy, np.asarray(curve.velocity(t), dtype=float),
                              np.array([len(xy)]))


def flights_directions(xy: np.ndarray, velocity: np.ndarray, sizes) -> np.ndarray:
    """
    Return :func:`travel_directions` (n, 2) of several flights' samples, end to end.

    ``xy`` [m] and ``velocity`` [m/s] hold the samples of every flight one
    after the other, ``sizes`` how many each has. A direction is the
    velocity over the speed; where a drone stands still its forward
    difference (at a flight's last sample the backward one) stands for its
    velocity, and where that is still too the direction of its last motion
    in the same flight is held (before any, that of its first; ``(1, 0)``
    in a flight that never moves). The standing samples, few, are handled
    alone.
    """
    sizes = np.asarray(sizes, dtype=np.intp)
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    still = np.flatnonzero(speed < STILL_SPEED_MPS)
    direction = np.empty_like(velocity)
    with np.errstate(invalid='ignore', divide='ignore'):
        np.divide(velocity, speed[:, None], out=direction)
    if not len(still):
        return direction
    ends = np.cumsum(sizes)
    flight = np.searchsorted(ends, still, side='right')
    first, last = ends[flight] - sizes[flight], ends[flight] - 1
    several = sizes[flight] > 1             # a standing sample with a neighbour in its flight
    moves = still[several]
    at = moves - (moves == last[several])
    step = xy[at + 1] - xy[at]
    length = np.hypot(step[:, 0], step[:, 1])
    moving = length >= STILL_SPEED_MPS
    direction[moves[moving]] = step[moving] / length[moving, None]
    known = np.ones(len(xy), dtype=bool)
    known[still] = False
    known[moves[moving]] = True
    if known.all():
        return direction
    # hold the direction of the last sample that moves, within the same flight; before
    # the first one, take that one's
    index = np.arange(len(xy))
    held = np.maximum.accumulate(np.where(known, index, -1))[still]
    coming = np.minimum.accumulate(np.where(known, index, len(xy))[::-1])[::-1][still]
    source = np.where(held >= first, held, np.where(coming <= last, coming, -1))
    direction[still] = np.where((source >= 0)[:, None], direction[np.maximum(source, 0)],
                                [1.0, 0.0])
    return direction


def motions(curves: Sequence[Curve], times: Sequence[np.ndarray]
            ) -> List[Tuple[np.ndarray, np.ndarray]]:
    """
    Return ``(positions [m], velocities [m/s])`` of each of ``curves`` at its ``times`` [s].

    The numbers are those of each curve's :meth:`Curve.kinematics`, bit for
    bit; every :class:`TimedPath` on a :class:`.line_arc.LineArcPath` (also
    inside :class:`Spliced` curves) is evaluated in one vectorised pass with
    the others, so that many drones cost little more than one.
    """
    out: List[Any] = []
    batch: List[Tuple[Any, np.ndarray, Any]] = []   # (TimedPath, its times, where to)
    for curve, t in zip(curves, times):
        flat = np.asarray(t, dtype=float).reshape(-1)
        if _batched(curve):
            out.append(len(batch))          # its values are a slice of the batch's
            batch.append((curve, flat, None))
            continue
        xy, velocity = np.zeros((len(flat), 2)), np.zeros((len(flat), 2))
        still = np.zeros(len(flat), dtype=bool)
        leaves: list = []
        _leaves(curve, flat, np.arange(len(flat)), still, leaves)
        for leaf, t_leaf, where in leaves:
            if _batched(leaf):
                batch.append((leaf, t_leaf, (where, xy, velocity)))
            else:
                xy[where], velocity[where], _ = leaf.kinematics(t_leaf)
        out.append((xy, velocity, still))
    xy_all, velocity_all, bounds = _timed_paths(batch)
    for (_, _, target), lo, hi in zip(batch, bounds[:-1], bounds[1:]):
        if target is not None:
            where, xy, velocity = target
            xy[where] = xy_all[lo:hi]
            velocity[where] = velocity_all[lo:hi]
    result = []
    for item in out:
        if isinstance(item, int):
            lo, hi = bounds[item], bounds[item + 1]
            result.append((xy_all[lo:hi], velocity_all[lo:hi]))
        else:
            xy, velocity, still = item
            velocity[still] = 0.0
            result.append((xy, velocity))
    return result


def motions_flat(curves: Sequence[Curve], t: np.ndarray, bounds: np.ndarray
                 ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return :func:`motions` with every curve's times and numbers end to end.

    Curve ``i`` is sampled at ``t[bounds[i]:bounds[i + 1]]`` [s] (``bounds``
    as :func:`sample_times_many` gives them); row ``r`` of the positions [m]
    and velocities [m/s] is sample ``r``. When every curve is a TimedPath on
    a line-arc path (a fresh plan), one pass without splitting the times.
    """
    t = np.asarray(t, dtype=float)
    if curves and all(_batched(c) for c in curves):
        return _timed_paths_flat(curves, t, bounds)
    flat = _chains_flat(curves, t, bounds)
    if flat is not None:
        return flat
    moved = motions(curves, [t[lo:hi] for lo, hi in zip(bounds[:-1], bounds[1:])])
    if not moved:
        return np.zeros((0, 2)), np.zeros((0, 2))
    return np.concatenate([m[0] for m in moved]), np.concatenate([m[1] for m in moved])


def _chains_flat(curves: Sequence[Curve], t: np.ndarray, bounds: np.ndarray
                 ) -> Optional[Tuple[np.ndarray, np.ndarray]]:
    """
    Return :func:`motions_flat` of replans spliced onto the ones before, in one pass; or None.

    When every curve is a TimedPath on a line-arc path, or a chain of
    splices (splits increasing, each second such a TimedPath, the first one
    too or one shifted, as :func:`tail` leaves it) asked at sorted times,
    each curve's times fall on its pieces in runs: every piece is evaluated
    on its run at its own clock, all pieces in one :func:`_timed_paths_flat`
    pass, and the velocities are zeroed where :meth:`Spliced.kinematics`
    holds the drone still. None for any other curve (then :func:`motions`).
    """
    bounds = np.asarray(bounds, dtype=np.intp)
    rising = t[1:] >= t[:-1]
    rising[bounds[1:-1][(bounds[1:-1] > 0) & (bounds[1:-1] < len(t))] - 1] = True
    if not rising.all():            # each curve's times sorted (nan is not)
        return None
    pieces: List[Any] = []          # the TimedPath of every run, in sample order
    ends = [0]                      # where each run ends (sample index)
    local = t.copy()                # every sample's time on its piece's clock [s]
    still = np.zeros(len(t), dtype=bool)
    for curve, lo, hi in zip(curves, bounds[:-1].tolist(), bounds[1:].tolist()):
        if lo == hi:
            continue
        if _batched(curve):
            pieces.append(curve)
            ends.append(hi)
            continue
        chain: List[Spliced] = []
        inner = curve
        while isinstance(inner, Spliced):
            chain.append(inner)
            inner = inner.first
        chain.reverse()                 # the innermost splice first
        first, shift = (inner.curve, inner.offset_s) if isinstance(inner, Shifted) else \
            (inner, None)
        splits = [c.split_s for c in chain]
        if not (_batched(first) and all(_batched(c.second) for c in chain)
                and all(b > a for a, b in zip(splits, splits[1:]))):
            return None
        # run k holds the times of chain[k - 1].second (run 0: those of the first curve)
        runs = [lo, *(lo + np.searchsorted(t[lo:hi], splits, side='left')).tolist(), hi]
        n = len(chain)
        for k in range(n + 1):
            a, b = runs[k], runs[k + 1]
            if a == b:
                continue
            run = t[a:b]
            if k == 0:
                if shift is not None:
                    if run[0] < 0.0:
                        return None     # a shifted curve holds its point before 0
                    local[a:b] = run + shift
                pieces.append(first)    # before 0 it stands still by its own rule
            else:
                splice = chain[k - 1]
                local[a:b] = run - splice.split_s
                pieces.append(splice.second)
                still[a:b] = (run > splice.arrival_s) | ((run < 0.0) & (k < n))
            ends.append(b)
    if not pieces:
        return None
    xy, velocity = _timed_paths_flat(pieces, local, np.array(ends, dtype=np.intp))
    velocity[still] = 0.0
    return xy, velocity


def _batched(curve: Curve) -> bool:
    """Return True for the curves :func:`motions` evaluates together."""
    return isinstance(curve, TimedPath) and isinstance(curve.geometry, LineArcPath)


def _leaves(curve: Curve, t: np.ndarray, where: np.ndarray, still: np.ndarray,
            leaves: list) -> None:
    """Collect the curves under the splices of ``curve`` with their own times (see motions)."""
    if not isinstance(curve, Spliced):
        leaves.append((curve, t, where))
        return
    early = t < curve.split_s
    if early.any():
        te, we = t[early], where[early]
        still[we[te < 0.0]] = True          # as Spliced.kinematics: no motion outside
        _leaves(curve.first, te, we, still, leaves)
    late = ~early
    if late.any():
        tl, wl = t[late], where[late]
        still[wl[tl > curve.arrival_s]] = True
        _leaves(curve.second, tl - curve.split_s, wl, still, leaves)


def _timed_paths(batch: list) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return positions, velocities and the bounds of each curve's rows, of TimedPaths together.

    What :meth:`TimedPath.kinematics` computes, in one pass over all points.
    """
    sizes = np.array([len(t) for _, t, _ in batch], dtype=np.intp)
    bounds = np.concatenate([[0], np.cumsum(sizes)]).astype(np.intp)
    if not batch:
        return np.zeros((0, 2)), np.zeros((0, 2)), bounds
    xy, velocity = _timed_paths_flat([c for c, _, _ in batch],
                                     np.concatenate([t for _, t, _ in batch]), bounds)
    return xy, velocity, bounds


def _timed_paths_flat(curves: Sequence[Any], t_raw: np.ndarray, bounds: np.ndarray
                      ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return positions [m] and velocities [m/s] of TimedPaths on LineArcPaths, all points at once.

    Curve ``i`` is sampled at ``t_raw[bounds[i]:bounds[i + 1]]`` [s]. The
    numbers are those of :meth:`TimedPath.kinematics`, bit for bit: the same
    operations, on every curve's rows of :attr:`TimedPath.intervals_table`
    and :attr:`~.line_arc.LineArcPath.pieces_table` gathered at once.
    """
    sizes = np.diff(bounds)
    arrival = np.repeat([c.arrival_s for c in curves], sizes)
    tc = np.minimum(np.maximum(t_raw, 0.0), arrival)
    # TimedPath.state_at
    k = np.empty(len(tc), dtype=np.intp)
    for c, lo, hi in zip(curves, bounds[:-1], bounds[1:]):
        k[lo:hi] = c.grid_t.searchsorted(tc[lo:hi], side='right')
    n_grid = np.array([len(c.grid_t) for c in curves], dtype=np.intp)
    k = np.minimum(np.maximum(k - 1, 0), np.repeat(n_grid - 2, sizes))
    k += np.repeat(np.concatenate([[0], np.cumsum(n_grid - 1)[:-1]]), sizes)
    t0, v0, a, p0, p1 = np.concatenate(
        [c.intervals_table for c in curves], axis=1).take(k, axis=1)
    tau = tc - t0
    p = np.minimum(p0 + v0 * tau + 0.5 * a * tau * tau, p1)
    v = v0 + a * tau
    # LineArcPath.frame
    geo = [c.geometry for c in curves]
    p = np.minimum(np.maximum(p, 0.0), np.repeat([g.total_length for g in geo], sizes))
    j = np.empty(len(p), dtype=np.intp)
    for g, lo, hi in zip(geo, bounds[:-1], bounds[1:]):
        j[lo:hi] = g.p0.searchsorted(p[lo:hi], side='right')
    n_piece = np.array([len(g.p0) for g in geo], dtype=np.intp)
    j = np.minimum(np.maximum(j - 1, 0), np.repeat(n_piece - 1, sizes))
    j += np.repeat(np.concatenate([[0], np.cumsum(n_piece)[:-1]]), sizes)
    piece_p0, kap, turning, safe, heading0, sin0, cos0, x0, y0 = np.concatenate(
        [g.pieces_table for g in geo], axis=1).take(j, axis=1)
    s = p - piece_p0
    turning = turning != 0.0
    h1 = heading0 + kap * s
    # where h1 is heading0 bit for bit, its sine and cosine are tabulated (as LineArcPath.frame)
    sin1, cos1 = sin0.copy(), cos0.copy()
    bends = np.flatnonzero((h1 != heading0) | (heading0 == 0.0))
    sin1[bends] = np.sin(h1[bends])
    cos1[bends] = np.cos(h1[bends])
    xy = np.empty((len(p), 2))
    xy[:, 0] = x0 + np.where(turning, (sin1 - sin0) / safe, s * cos0)
    xy[:, 1] = y0 + np.where(turning, (cos0 - cos1) / safe, s * sin0)
    velocity = np.empty((len(p), 2))
    np.multiply(cos1, v, out=velocity[:, 0])
    np.multiply(sin1, v, out=velocity[:, 1])
    velocity[(t_raw < 0.0) | (t_raw > arrival)] = 0.0
    return xy, velocity
