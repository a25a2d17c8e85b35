"""Time coordination: re-time drones until every pair keeps ``d_min``.

The paths stay as planned; what changes is when each drone flies them. A
drone's knot times follow ``t(u) = T (u + lam u (1 - u))``
(:func:`formation_planner_ros.core.trajectory.knot_times`). While a pair is
too close, the planner tries, for the two drones of the worst pair (the
later-listed one first), the warps ``lam`` in a fixed order and keeps the one
that most reduces the total shortfall of all pairs; each candidate curve is
refitted and re-checked against every constraint of its own. The search is
deterministic and bounded; when no warp helps, it fails with the pair and
the time of the conflict.
"""

from dataclasses import dataclass
import math
from typing import Callable, List, Optional, Sequence

from formation_planner_ros.core.result import Trajectory
from formation_planner_ros.core.trajectory import SmoothResult
from formation_planner_ros.core.verify import check_separation, SeparationCheck


@dataclass
class TimingOutcome:
    """Result of :func:`coordinate`: the final curves and their separation check."""

    ok: bool
    results: List[SmoothResult]
    separation: SeparationCheck
    iterations: int
    lams: List[float]
    reason: str = ''


def warp_candidates(max_speed_ratio: float, steps: int = 5) -> List[float]:
    """Return the time warps ``lam`` to try, smallest first, alternating signs.

    ``|lam| <= 1 - 1/max_speed_ratio`` keeps every speed within the ratio.
    """
    limit = max(0.0, min(0.9, 1.0 - 1.0 / max_speed_ratio))
    out = []
    for k in range(1, steps + 1):
        lam = limit * k / steps
        out.extend((lam, -lam))
    return out


def coordinate(results: Sequence[SmoothResult], names: Sequence[str], d_min: float,
               dt: float, refit: Callable[[int, float], SmoothResult],
               max_speed_ratio: float, max_iterations: int = 12) -> TimingOutcome:
    """Re-time drones until ``d_ij(t) >= d_min`` for all pairs, or fail with a reason.

    ``results`` are the checked curves at ``lam = 0``; ``refit(i, lam)``
    returns drone ``i``'s curve re-timed with ``lam`` (checked against its own
    constraints).
    """
    results = list(results)
    lams = [0.0] * len(results)

    def separation(res: Sequence[SmoothResult]) -> SeparationCheck:
        return check_separation([r.trajectory for r in res], d_min, dt,
                                [r.check.max_speed_mps for r in res])

    current = separation(results)
    candidates = warp_candidates(max_speed_ratio)
    iteration = 0
    while not current.ok and iteration < max_iterations:
        iteration += 1
        i, j, _ = current.worst
        best: Optional[tuple] = None
        for drone in (j, i):
            for lam in candidates:
                if lam == lams[drone]:
                    continue
                cand = refit(drone, lam)
                if cand.trajectory is None:
                    continue
                trial = list(results)
                trial[drone] = cand
                sep = separation(trial)
                if sep.violation < current.violation - 1e-9 and (
                        best is None or sep.violation < best[0].violation):
                    best = (sep, drone, lam, cand)
                if sep.ok:
                    break
            if best is not None and best[0].ok:
                break
        if best is None:
            break
        current, drone, lam, cand = best
        results[drone] = cand
        lams[drone] = lam
    if current.ok:
        return TimingOutcome(True, results, current, iteration, lams)
    i, j, t = current.worst
    reason = (f'{names[i]} and {names[j]}: closer than d_min={d_min:g} m at t={t:.1f} s '
              f'after {iteration} re-timing rounds')
    return TimingOutcome(False, results, current, iteration, lams, reason)


def trajectories(results: Sequence[SmoothResult]) -> List[Trajectory]:
    """Return the trajectories of checked results."""
    return [r.trajectory for r in results]


def speed_limit_ok(lam: float, max_speed_ratio: float) -> bool:
    """Return True when warp ``lam`` keeps speeds within ``max_speed_ratio`` of nominal."""
    return abs(lam) <= 1.0 - 1.0 / max_speed_ratio + 1e-12 and not math.isnan(lam)
