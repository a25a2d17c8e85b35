"""
Time coordination: re-time drones along their fixed paths until every pair keeps ``d_min``.

The paths stay where the trajectory stage put them; what changes is how
fast each drone flies along its path (:class:`.speed_profile.SpeedPlan`: the
fastest profile under *caps*). Every drone first cruises at the speed that
brings it to its goal at the common arrival time. While a pair is too close,
the drone of the worst pair that may move (a drone of another formation, or
one whose plan is kept, is a fixed moving obstacle) tries, smallest change
first: a slow-down through a window before the conflict (it passes later,
and cruises faster elsewhere to keep its arrival when it can), a faster
cruise (it passes earlier and waits at its goal), and, for a drone still on
the ground, a later start. The first change that clears every pair wins,
otherwise the one that reduces the total shortfall most. Re-timing never
moves a path, so the paths' checks against zones and bounds still hold, and
every profile keeps the dynamic limits by construction.

Pairs are checked on common sample times ``dt`` [s], each interval by its
exact closest approach when both drones move linearly over it; a drone
deviates from that line by at most ``a_max dt^2 / 8`` [m], added to
``d_min``, so a pair that passes here keeps ``d_min`` on the continuous
curves. A broad phase keeps that work to the pairs that come close: the
samples are cut into windows of ``BOX_SAMPLES`` intervals, and two drones
whose boxes (the bounding boxes of their samples in a window) are farther
apart than the required distance in every window cannot come that close;
the gap of their boxes stands for their closest approach (a lower bound)
until the closest approach of all pairs is reported.
"""

from dataclasses import dataclass
from functools import partial
from typing import Callable, Iterator, List, Optional, Sequence, Tuple

from formation_planner_ros.core.curves import Curve, sample_times, TimedPath
from formation_planner_ros.core.speed_profile import SpeedPlan
import numpy as np

WINDOWS_M = (60.0, 150.0, 400.0, 1000.0)          # slow-down windows before a conflict [m]
SLOW_FACTORS = (0.85, 0.7, 0.5, 0.3)              # of the cruise speed in a window [-]
FAST_FACTORS = (1.05, 1.12, 1.25, 1.45)           # faster cruise [-]
START_DELAYS_S = (1.0, 2.0, 4.0, 8.0)             # later starts of a drone at rest [s]
DRONES_PER_ROUND = 2
MAX_PAIR_SAMPLES = 20000                          # sample times of the pair table, at most
BOX_SAMPLES = 4                                   # sample intervals per broad-phase box
SHORTFALL_TOL_M = 1e-6                            # far above the rounding of summed shortfalls [m]


#: A curve's positions [m] at the pair table's times, and their broad-phase boxes.
Sampled = Tuple[np.ndarray, Tuple[np.ndarray, np.ndarray]]


@dataclass
class Timing:
    """
    How one drone is timed along its path.

    It cruises at ``cruise_mps`` [m/s] (never faster than its limits allow),
    slows down through ``windows`` (``v^2`` caps of its speed plan), on the
    ground starts ``delay_s`` [s] later and, where it stops on its way (a
    drone that braked for a zone), waits ``pause_s`` [s].
    """

    plan: SpeedPlan
    cruise_mps: float
    windows: Tuple[np.ndarray, ...] = ()
    delay_s: float = 0.0
    changes: int = 0
    pause_s: float = 0.0

    def caps(self) -> List[np.ndarray]:
        """Return every ``v^2`` cap: the windows and the cruise."""
        return [*self.windows, self.plan.cruise_cap(self.cruise_mps)]

    def curve(self) -> TimedPath:
        """Return the flown curve."""
        return self.plan.timed(self.caps(), self.delay_s, self.pause_s)

    def duration_s(self) -> float:
        """Return the time [s] from now to the arrival."""
        return self.delay_s + self.pause_s + self.plan.duration(self.caps())


@dataclass
class TimingOutcome:
    """
    Result of :func:`coordinate`: the timed curves and their separation.

    ``min_separation_m`` is the closest approach [m] of any checked pair;
    ``reason`` names the pair and the time of the conflict when not ``ok``;
    ``cut`` tells a coordination its caller cut short (its separation is nan).
    """

    ok: bool
    curves: List[Curve]
    min_separation_m: float
    iterations: int
    retimed: List[int]
    reason: str = ''
    cut: bool = False


class PairTable:
    """
    Closest approach of every pair of curves on common sample times, per drone row.

    Rows ``0..n-1`` are the curves being timed; further rows are fixed
    moving obstacles (their pairs among themselves are not checked). A pair
    whose broad-phase boxes never come within the required distance holds
    the gap of the boxes instead of its closest approach (a lower bound;
    ``exact`` is False for it).
    """

    def __init__(self, curves: Sequence[Curve], n_moving: int, d_min: float, dt: float,
                 accel_mps2: float, end_s: float) -> None:
        """Sample every curve on ``0, dt, ... end_s`` [s] and tabulate all pairs."""
        self.d_min = d_min
        self.n_moving = n_moving
        dt = max(dt, end_s / MAX_PAIR_SAMPLES)       # very long flights: fewer samples
        self.dt = dt
        self.required = d_min + 0.25 * accel_mps2 * dt * dt + 1e-6
        self.t = sample_times(end_s, dt)
        self.xy = np.stack([c(self.t) for c in curves])
        last = len(self.t) - 1
        self._box_from = np.arange(0, max(last, 1), BOX_SAMPLES)
        self._box_to = np.minimum(self._box_from + BOX_SAMPLES, last)
        self.lo, self.hi = self._boxes(self.xy)
        n = len(curves)
        self.pair_min = np.full((n, n), np.inf)
        self.pair_t = np.zeros((n, n))
        self.exact = np.zeros((n, n), dtype=bool)
        self._short = np.zeros((n, n))      # shortfall [m] of every checked pair, both ways
        for k in range(min(n_moving, n)):
            self._update_row(k)

    def _boxes(self, xy: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Return the low and high corners [m] of the windows' boxes of samples ``xy``."""
        lo = np.minimum(np.minimum.reduceat(xy, self._box_from, axis=-2),
                        xy[..., self._box_to, :])
        hi = np.maximum(np.maximum.reduceat(xy, self._box_from, axis=-2),
                        xy[..., self._box_to, :])
        return lo, hi

    def _closest(self, rows: np.ndarray, xy_k: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Return the exact closest approach [m] of ``xy_k`` to ``rows`` and its time [s]."""
        r = self.xy[rows] - xy_k[None]
        dr = np.diff(r, axis=1)
        r0 = r[:, :-1]
        denom = np.einsum('ijk,ijk->ij', dr, dr)
        s = np.minimum(np.maximum(
            -np.einsum('ijk,ijk->ij', r0, dr) / np.maximum(denom, 1e-300), 0.0), 1.0)
        closest = r0 + s[..., None] * dr
        dist = np.sqrt(np.einsum('ijk,ijk->ij', closest, closest))
        arg = np.argmin(dist, axis=1)
        at = np.arange(len(rows))
        return dist[at, arg], self.t[arg] + s[at, arg] * self.dt

    def _row(self, k: int, xy_k: np.ndarray, boxes: Optional[Tuple[np.ndarray, np.ndarray]] = None
             ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        Return the closest approach [m] of positions ``xy_k`` to every row, its time [s].

        And which of them are exact: the others are the gap of the boxes.
        ``boxes`` are those of ``xy_k`` when known.
        """
        lo_k, hi_k = self._boxes(xy_k) if boxes is None else boxes
        apart = np.maximum(np.maximum(self.lo - hi_k, lo_k - self.hi), 0.0)
        best = np.sqrt(np.einsum('ijk,ijk->ij', apart, apart)).min(axis=1)
        best[k] = np.inf
        when = np.zeros(len(best))
        near = best <= self.required
        if near.any():
            rows = np.nonzero(near)[0]
            best[rows], when[rows] = self._closest(rows, xy_k)
        return best, when, near

    def pair_approach(self, xy_k: np.ndarray, boxes: Tuple[np.ndarray, np.ndarray],
                      other: int) -> float:
        """
        Return what :meth:`trial` would find for row ``other`` [m], positions ``xy_k`` given.

        The closest approach, or the gap of the boxes when that is above the
        required distance; ``boxes`` are those of ``xy_k`` (:meth:`positions`).
        """
        lo_k, hi_k = boxes
        rows = np.array([other])
        apart = np.maximum(np.maximum(self.lo[rows] - hi_k, lo_k - self.hi[rows]), 0.0)
        gap = float(np.sqrt(np.einsum('ijk,ijk->ij', apart, apart)).min(axis=1)[0])
        if gap > self.required:
            return gap
        return float(self._closest(rows, xy_k)[0][0])

    def row_shortfall(self, k: int) -> float:
        """Return the summed shortfall [m] of the pairs of row ``k`` as they are."""
        return float(self._short[k].sum())

    def positions(self, curve: Curve) -> Sampled:
        """Return ``curve``'s positions [m] at the table's times and their boxes."""
        xy = curve(self.t)
        return xy, self._boxes(xy)

    def _update_row(self, k: int) -> None:
        best, when, exact = self._row(k, self.xy[k])
        short = self._short_row(k, best)
        self._short[k, :] = short
        self._short[:, k] = short
        self.exact[k, :] = exact
        self.exact[:, k] = exact
        self.pair_min[k, :] = best
        self.pair_min[:, k] = best
        self.pair_t[k, :] = when
        self.pair_t[:, k] = when

    def _short_row(self, k: int, best: np.ndarray) -> np.ndarray:
        """Return how far [m] moving row ``k``'s closest approaches ``best`` fall short."""
        short = np.maximum(0.0, self.required - best)
        short[k] = 0.0
        return short

    def shortfall(self) -> np.ndarray:
        """Return how far [m] each pair's closest approach falls short (upper triangle)."""
        return np.triu(self._short)

    def violation(self) -> float:
        """Return the summed shortfall of all checked pairs [m]."""
        return float(self.shortfall().sum())

    def trial(self, k: int, curve: Curve, sampled: Optional[Sampled] = None) -> float:
        """
        Return the summed shortfall [m] if row ``k`` flew ``curve`` instead.

        ``sampled`` is its :meth:`positions` when known. :attr:`last_row`
        keeps that row's closest approaches [m] to every row.
        """
        xy_k, boxes = self.positions(curve) if sampled is None else sampled
        best, _, _ = self._row(k, xy_k, boxes)
        self.last_row = best
        short = self._short.copy()
        row = self._short_row(k, best)
        short[k, :] = row
        short[:, k] = row
        return float(np.triu(short).sum())

    def replace(self, k: int, curve: Curve) -> None:
        """Let row ``k`` fly ``curve`` from now on."""
        self.xy[k] = curve(self.t)
        self.lo[k], self.hi[k] = self._boxes(self.xy[k])
        self._update_row(k)

    def worst_pairs(self) -> List[Tuple[int, int, float]]:
        """Return the too-close pairs ``(i, j, time [s])``, worst first."""
        short = self.shortfall()
        order = np.argsort(-short, axis=None)
        out = []
        for flat in order:
            i, j = np.unravel_index(int(flat), short.shape)
            if short[i, j] <= 0.0:
                break
            out.append((int(i), int(j), float(self.pair_t[i, j])))
        return out

    def min_separation(self) -> float:
        """
        Return the closest approach [m] of any checked pair.

        Pairs known by their boxes' gap only are measured exactly, nearest
        box first, while that gap is below the closest approach found.
        """
        n = len(self.pair_min)
        if n < 2 or self.n_moving == 0:
            return float('inf')
        checked = np.triu(np.ones((n, n), dtype=bool), 1)
        checked[self.n_moving:, self.n_moving:] = False
        exact = checked & self.exact
        best = float(self.pair_min[exact].min()) if exact.any() else float('inf')
        bounds = checked & ~self.exact
        for flat in np.argsort(np.where(bounds, self.pair_min, np.inf), axis=None):
            i, j = np.unravel_index(int(flat), bounds.shape)
            if not bounds[i, j] or self.pair_min[i, j] >= best:
                break
            dist, _ = self._closest(np.array([j]), self.xy[i])
            best = min(best, float(dist[0]))
        return best


def _in_time(option: Timing, latest_s: float) -> Timing:
    """Return ``option``, cruising faster where it would otherwise arrive after ``latest_s``."""
    if option.duration_s() > latest_s:
        option.cruise_mps = option.plan.cruise_for(
            latest_s - option.delay_s - option.pause_s, list(option.windows))
    return option


def _candidates(timing: Timing, t_conflict: float, latest_s: float, earliest_s: float,
                at_rest: bool) -> Iterator[Timing]:
    """
    Yield re-timings of one drone around its conflict at ``t_conflict`` [s], smallest first.

    A slow-down or a wait may arrive after ``latest_s``: the caller makes it
    cruise faster elsewhere (:func:`_in_time`) when it is worth it.
    """
    plan = timing.plan
    p_c = float(timing.curve().state_at(np.array([t_conflict]))[0][0])
    cruise = timing.cruise_mps
    made: List[Tuple[float, int, Callable[[], Optional[Timing]]]] = []

    def slow(width: float, factor: float) -> Optional[Timing]:
        window = plan.window_cap(max(0.0, p_c - width), p_c + 0.25 * width, factor * cruise)
        return Timing(plan, cruise, timing.windows + (window,), timing.delay_s,
                      pause_s=timing.pause_s)

    def fast(factor: float) -> Optional[Timing]:
        speed = min(cruise * factor, plan.limits.max_speed_mps)
        option = Timing(plan, speed, timing.windows, timing.delay_s, pause_s=timing.pause_s)
        return option if speed > cruise * 1.001 and option.duration_s() >= earliest_s else None

    def wait(seconds: float, on_the_ground: bool) -> Optional[Timing]:
        delay, pause = timing.delay_s, timing.pause_s
        if on_the_ground:
            delay += seconds
        else:
            pause += seconds
        return Timing(plan, cruise, timing.windows, delay, pause_s=pause)

    for width in WINDOWS_M:
        for factor in SLOW_FACTORS:
            made.append((width * (1.0 / factor - 1.0), len(made),
                         partial(slow, width, factor)))
    for factor in FAST_FACTORS:
        made.append((0.5 * plan.path.total_length * (1.0 - 1.0 / factor), len(made),
                     partial(fast, factor)))
    for seconds in START_DELAYS_S:
        if plan.stop_index is not None:
            made.append((seconds * cruise, len(made), partial(wait, seconds, False)))
        if at_rest:
            made.append((seconds * cruise, len(made), partial(wait, seconds, True)))
    made.sort(key=lambda item: (item[0], item[1]))
    for _, _, make in made:
        option = make()
        if option is not None:
            option.changes = timing.changes + 1
            yield option


def cruising(plan: SpeedPlan, arrival_s: float, delay_s: float = 0.0) -> Timing:
    """Return the timing that cruises to arrive at ``arrival_s`` [s] (or as soon as it can)."""
    return Timing(plan, plan.cruise_for(arrival_s - delay_s), delay_s=delay_s)


def coordinate(timings: Sequence[Timing], names: Sequence[str], d_min: float, dt: float,
               latest_s: float, accel_mps2: float, fixed: Sequence[Curve] = (),
               fixed_names: Sequence[str] = (), at_rest: Sequence[bool] = (),
               earliest_s: float = 0.0, max_rounds: Optional[int] = None,
               cancelled: Optional[Callable[[], bool]] = None) -> TimingOutcome:
    """
    Re-time ``timings`` until every pair keeps ``d_min`` [m], or fail with a reason.

    ``fixed`` curves are moving obstacles that keep their timing; no drone
    arrives after ``latest_s`` [s] because of a re-timing (a drone whose
    fastest profile is later stays as it is) or flies faster to arrive
    before ``earliest_s`` [s]; ``at_rest[i]`` lets drone ``i`` start later.
    Once ``cancelled()`` returns True (checked before every round), it
    stops: not ``ok``, ``cut``.
    """
    timings = list(timings)
    n = len(timings)
    at_rest = list(at_rest) or [False] * n
    if max_rounds is None:
        max_rounds = max(12, 3 * n)
    curves: List[Curve] = [t.curve() for t in timings]
    if n + len(fixed) < 2 or n == 0:
        return TimingOutcome(True, curves, float('inf'), 0, [])
    end = max([latest_s] + [c.arrival_s for c in curves] + [c.arrival_s for c in fixed])
    table = PairTable(curves + list(fixed), n, d_min, dt, accel_mps2, end + dt)
    current = table.violation()
    labels = list(names) + list(fixed_names)
    rounds = 0
    while current > 0.0 and rounds < max_rounds:
        if cancelled is not None and cancelled():
            return TimingOutcome(False, curves, float('nan'), rounds,
                                 [k for k in range(n) if timings[k].changes],
                                 f'cut short after {rounds} re-timing rounds', cut=True)
        rounds += 1
        accepted = None
        ranked: List[Tuple[float, int, int, Timing, TimedPath]] = []
        unranked: List[Tuple[int, Timing, TimedPath, Sampled]] = []
        tried = set()
        for i, j, t_c in table.worst_pairs()[:DRONES_PER_ROUND]:
            for k in (j, i):
                if k >= n or k in tried:
                    continue
                tried.add(k)
                other = i if k == j else j
                row_short = table.row_shortfall(k)
                for option in _candidates(timings[k], t_c, latest_s, earliest_s, at_rest[k]):
                    curve = option.curve()
                    sampled = table.positions(curve)
                    if option.duration_s() > latest_s:
                        # too late as it is: worth cruising faster elsewhere only if it
                        # helps, which it cannot when its pair alone falls shorter than
                        # its whole row does now
                        if table.required - table.pair_approach(*sampled, other) > \
                                row_short + SHORTFALL_TOL_M:
                            continue
                        if table.trial(k, curve, sampled) >= current - 1e-9:
                            continue
                        option = _in_time(option, latest_s)
                        curve = option.curve()
                        sampled = table.positions(curve)
                    if curve.arrival_s > end:
                        continue
                    if table.pair_approach(*sampled, other) < table.required:
                        # its pair stays too close: a candidate only when nothing clears
                        # a pair this round (its whole row is measured then)
                        unranked.append((k, option, curve, sampled))
                        continue
                    violation = table.trial(k, curve, sampled)
                    if violation <= 0.0 or violation < current - 1e-9:
                        # it clears the pair it was tried for, and helps
                        accepted = (k, option, curve)
                        break
                if accepted:
                    break
            if accepted:
                break
        if accepted is None:
            for k, option, curve, sampled in unranked:
                violation = table.trial(k, curve, sampled)
                if violation < current - 1e-9:
                    ranked.append((violation, k, len(ranked), option, curve))
        if accepted is None and ranked:
            ranked.sort(key=lambda item: (item[0], item[2]))
            _, k, _, option, curve = ranked[0]
            accepted = (k, option, curve)
        if accepted is None:
            break
        k, option, curve = accepted
        timings[k] = option
        curves[k] = curve
        table.replace(k, curve)
        current = table.violation()
    retimed = [k for k in range(n) if timings[k].changes]
    if current <= 0.0:
        return TimingOutcome(True, curves, table.min_separation(), rounds, retimed)
    i, j, t = table.worst_pairs()[0]
    reason = (f'{labels[i]} and {labels[j]}: closer than d_min={d_min:g} m at t={t:.1f} s '
              f'after {rounds} re-timing rounds')
    return TimingOutcome(False, curves, table.min_separation(), rounds, retimed, reason)
