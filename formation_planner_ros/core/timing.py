"""
Time coordination: re-time drones until every pair keeps ``d_min``.

The knots stay where the node planner put them; what changes is when each
drone passes them. A drone's knot times follow ``t(u) = alpha T (u + lam u
(1 - u))`` (:func:`formation_planner_ros.core.trajectory.knot_times`): a
speed profile ``lam`` that keeps the arrival at ``T``, or an early arrival
``alpha < 1`` after which the drone holds its goal (no drone arrives after
``T``). While pairs are too close, the planner tries, for the two drones
with the largest total shortfall over their pairs, the warps in a fixed
order, smallest first: the first warp that clears every pair wins,
otherwise the one that most reduces the total shortfall. A re-timed cubic
bends slightly differently, so the winner is refitted and re-checked
against every constraint of its own. The search is deterministic and
bounded; when no warp helps it fails with the pair and the time of the
conflict.
"""

from dataclasses import dataclass
from typing import Callable, List, Optional, Sequence, Tuple

from formation_planner_ros.core.result import sample_times, Trajectory
from formation_planner_ros.core.trajectory import SmoothResult
import numpy as np

Warp = Tuple[float, float]      # (lam, alpha) of knot_times
NO_WARP: Warp = (0.0, 1.0)


WARP_FRACTIONS = (0.05, 0.1, 0.2, 0.4, 0.7, 1.0)   # of the largest warp, tried in order
EARLY_ARRIVALS = (0.97, 0.94, 0.9)                 # arrival at alpha T, tried after the warps
DRONES_PER_ROUND = 2                               # most-involved drones re-timed per round
MIN_SHIFT_S = 0.25                                 # a useful warp moves the conflict this much [s]


@dataclass
class TimingOutcome:
    """
    Result of :func:`coordinate`: the final curves and their separation.

    ``min_separation_m`` is the closest approach [m] of any pair over the
    samples; ``reason`` says which pair failed when not ``ok``.
    """

    ok: bool
    results: List[SmoothResult]
    min_separation_m: float
    iterations: int
    lams: List[Warp]
    reason: str = ''


def warp_candidates(max_speed_ratio: float) -> List[Warp]:
    """
    Return the time warps ``(lam, alpha)`` to try, in order.

    First the speed profiles ``lam`` (smallest first, alternating signs; at
    mid-path a warp shifts the drone by ``T lam / 4`` [s]), then early
    arrivals ``alpha < 1``, which shift the end of the flight, where a warp
    cannot. Every candidate keeps the speed within ``max_speed_ratio`` of
    nominal.
    """
    limit = max(0.0, min(0.9, 1.0 - 1.0 / max_speed_ratio))
    out = []
    for fraction in WARP_FRACTIONS:
        lam = limit * fraction
        out.extend(((lam, 1.0), (-lam, 1.0)))
    for alpha in EARLY_ARRIVALS:
        for lam in (0.0, 0.1 * limit, -0.1 * limit):
            if 1.0 / (alpha * (1.0 - abs(lam))) <= max_speed_ratio:
                out.append((lam, alpha))
    return out


class PairTable:
    """
    Closest approach of every drone pair on common sample times, updated per drone.

    The required distance of a pair is ``d_min`` plus the relative motion
    within half a sample, so a pair that passes here keeps ``d_min`` between
    the samples as well.
    """

    def __init__(self, trajectories: Sequence[Trajectory], d_min: float, dt: float) -> None:
        """Sample every trajectory on the common times [s] and tabulate all pairs."""
        self.d_min = d_min
        self.dt = dt
        end = max(traj.arrival_s for traj in trajectories)
        self.t = sample_times(end, dt)
        n = len(trajectories)
        self.xy = np.stack([traj(self.t) for traj in trajectories])
        self.v_max = np.array([_max_speed(traj, self.t) for traj in trajectories])
        self.pair_min = np.full((n, n), np.inf)
        self.pair_t = np.zeros((n, n))
        for k in range(n):
            self._update_row(k)

    def _row(self, k: int, xy_k: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Return closest distances [m] and their times [s] of positions ``xy_k`` to all drones."""
        diff = self.xy - xy_k
        dist = np.sqrt(np.einsum('ijk,ijk->ij', diff, diff))
        dist[k] = np.inf
        arg = np.argmin(dist, axis=1)
        return dist[np.arange(len(dist)), arg], self.t[arg]

    def _update_row(self, k: int) -> None:
        """Recompute the closest approach of drone ``k`` to every other drone."""
        best, when = self._row(k, self.xy[k])
        self.pair_min[k, :] = best
        self.pair_min[:, k] = best
        self.pair_t[k, :] = when
        self.pair_t[:, k] = when

    def trial(self, k: int, traj: Trajectory) -> float:
        """Return the summed shortfall [m] if drone ``k`` flew ``traj`` (nothing is copied)."""
        best, _ = self._row(k, traj(self.t))
        pair_min = self.pair_min.copy()
        pair_min[k, :] = best
        pair_min[:, k] = best
        v_max = self.v_max.copy()
        v_max[k] = _max_speed(traj, self.t)
        return float(_shortfall(pair_min, v_max, self.d_min, self.dt).sum())

    def shortfall(self) -> np.ndarray:
        """Return how far [m] each pair's closest approach falls short (0 when fine)."""
        return _shortfall(self.pair_min, self.v_max, self.d_min, self.dt)

    def violation(self) -> float:
        """Return the summed shortfall of all pairs [m]."""
        return float(self.shortfall().sum())

    def involved(self) -> List[int]:
        """Return the drones of too-close pairs, most total shortfall first."""
        short = self.shortfall()
        per_drone = short.sum(axis=0) + short.sum(axis=1)
        order = np.argsort(-per_drone, kind='stable')
        return [int(k) for k in order if per_drone[k] > 0.0]

    def conflict_time(self, k: int) -> float:
        """Return the time [s] of drone ``k``'s worst shortfall with another drone."""
        short = self.shortfall()
        row = short[k, :] + short[:, k]
        return float(self.pair_t[k, int(np.argmax(row))])

    def worst(self) -> Tuple[int, int, float]:
        """Return the pair ``(i, j)`` with the largest shortfall and its time [s]."""
        short = self.shortfall()
        i, j = np.unravel_index(int(np.argmax(short)), short.shape)
        return int(i), int(j), float(self.pair_t[i, j])

    def min_separation(self) -> float:
        """Return the closest approach [m] of any pair."""
        return float(self.pair_min.min()) if len(self.pair_min) > 1 else float('inf')

    def replaced(self, k: int, traj: Trajectory) -> 'PairTable':
        """Return a copy with drone ``k`` flying ``traj`` instead."""
        other = PairTable.__new__(PairTable)
        other.d_min, other.dt, other.t = self.d_min, self.dt, self.t
        other.xy = self.xy.copy()
        other.xy[k] = traj(self.t)
        other.v_max = self.v_max.copy()
        other.v_max[k] = _max_speed(traj, self.t)
        other.pair_min = self.pair_min.copy()
        other.pair_t = self.pair_t.copy()
        other._update_row(k)
        return other


def _useful(candidates: Sequence[Warp], current: Warp, t_conflict: float,
            horizon_s: float) -> List[Warp]:
    """Return the candidates, those that move the drone at its conflict first (smallest first)."""
    moves = [(abs(time_shift(w, current, t_conflict, horizon_s)), k, w)
             for k, w in enumerate(candidates) if w != current]
    useful = sorted(m for m in moves if m[0] >= MIN_SHIFT_S)
    rest = [m for m in moves if m[0] < MIN_SHIFT_S]     # in their fixed order
    return [w for _, _, w in useful + rest]


def _shortfall(pair_min: np.ndarray, v_max: np.ndarray, d_min: float, dt: float) -> np.ndarray:
    """Return per pair (upper triangle) how far [m] the closest approach falls short."""
    required = d_min + 0.5 * dt * (v_max[:, None] + v_max[None, :])
    short = np.maximum(0.0, required + 1e-6 - pair_min)
    np.fill_diagonal(short, 0.0)
    return np.triu(short)


def _max_speed(traj: Trajectory, t: np.ndarray) -> float:
    """Return the peak speed [m/s] of ``traj`` over the sample times ``t`` [s]."""
    v = traj.velocity(t)
    return float(np.sqrt(np.einsum('ij,ij->i', v, v)).max())


def time_shift(warp: Warp, current: Warp, t_conflict: float, horizon_s: float) -> float:
    """
    Return how much later [s] a drone passes its conflict point with ``warp``.

    The conflict point is where the drone is at ``t_conflict`` [s] flying
    ``current``; negative values mean earlier.
    """
    u = np.linspace(0.0, 1.0, 201)
    lam, alpha = current
    t_now = alpha * horizon_s * (u + lam * u * (1.0 - u))
    u0 = float(np.interp(min(t_conflict, t_now[-1]), t_now, u))
    lam, alpha = warp
    return alpha * horizon_s * (u0 + lam * u0 * (1.0 - u0)) - t_conflict


def coordinate(results: Sequence[SmoothResult], names: Sequence[str], d_min: float,
               dt: float, fit: Callable[[int, Warp], Trajectory],
               refit: Callable[[int, Warp], SmoothResult], max_speed_ratio: float,
               horizon_s: float, max_iterations: Optional[int] = None) -> TimingOutcome:
    """
    Re-time drones until ``d_ij(t) >= d_min`` for all pairs, or fail with a reason.

    ``results`` are the checked curves without warp; ``fit(i, warp)``
    returns drone ``i``'s curve re-timed with ``warp = (lam, alpha)``
    (unchecked, cheap) and ``refit(i, warp)`` the same curve checked and
    repaired against the drone's own constraints. For each drone the warps
    that move it at its worst conflict by at least ``MIN_SHIFT_S`` come
    first, smallest move first; the first warp that clears every pair wins,
    otherwise the one that reduces the total shortfall most. Only the winner
    pays for the full check.
    """
    results = list(results)
    lams = [NO_WARP] * len(results)
    if max_iterations is None:
        max_iterations = max(12, 2 * len(results))
    if len(results) < 2:
        return TimingOutcome(True, results, float('inf'), 0, lams)
    table = PairTable([r.trajectory for r in results], d_min, dt)
    current = table.violation()
    candidates = warp_candidates(max_speed_ratio)
    iteration = 0
    while current > 0.0 and iteration < max_iterations:
        iteration += 1
        accepted = None
        ranked = []
        trials = [(d, lam) for d in table.involved()[:DRONES_PER_ROUND]
                  for lam in _useful(candidates, lams[d], table.conflict_time(d), horizon_s)]
        for drone, lam in trials:
            violation = table.trial(drone, fit(drone, lam))
            if violation <= 0.0:
                checked = refit(drone, lam)
                if checked.trajectory is not None:
                    accepted = (drone, lam, checked)
                    break
            elif violation < current - 1e-9:
                ranked.append((violation, drone, lam))
        for _, drone, lam in ([] if accepted else sorted(ranked)):
            checked = refit(drone, lam)
            if checked.trajectory is not None:
                accepted = (drone, lam, checked)
                break
        if accepted is None:
            break
        drone, lam, checked = accepted
        results[drone] = checked
        lams[drone] = lam
        table = table.replaced(drone, checked.trajectory)
        current = table.violation()
    if current <= 0.0:
        return TimingOutcome(True, results, table.min_separation(), iteration, lams)
    i, j, t = table.worst()
    reason = (f'{names[i]} and {names[j]}: closer than d_min={d_min:g} m at t={t:.1f} s '
              f'after {iteration} re-timing rounds')
    return TimingOutcome(False, results, table.min_separation(), iteration, lams, reason)
