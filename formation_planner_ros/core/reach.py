"""
What a drone can still reach: the proof that a strike zone is unavoidable.

A drone at ``p`` with velocity ``v`` and acceleration at most ``a_max`` is,
``tau`` seconds later, somewhere in the disc of radius ``a_max tau^2 / 2``
around ``p + v tau`` (exactly the reachable set of a double integrator); if
for some ``tau`` that disc lies inside the union of the strike zones, no
flight from there keeps out of all of them. The proof is sufficient, not
necessary: entries it cannot prove may still have been unavoidable.

The closed-loop evaluation judges zone entries with it; the replanner's
urgent reflex uses it to tell a drone that no flight can keep out of a
zone (it crosses on the soonest way out) from one that may still evade.
"""

import math
from typing import Optional, Sequence, Tuple, Union

from formation_planner_ros.core.model import Threat
import numpy as np

#: The instants [s] ahead at which the reachable disc is checked.
PROOF_TAUS_S = np.linspace(0.0, 30.0, 601)


def disc_covered(centre: np.ndarray, radius: float, circles: np.ndarray,
                 tol: float = 1e-6) -> bool:
    """
    Return True when the disc ``centre`` [m], ``radius`` [m] lies inside the union of ``circles``.

    ``circles`` are ``(k, 3)`` rows ``x, y, r`` [m] (open discs, each shrunk
    by ``tol`` [m]). Exact by the perimeter-coverage theorem (Huang and Tseng,
    2005): a region is covered if and only if its boundary is covered and
    every circle's perimeter inside it is covered by the other circles.
    """
    circles = np.asarray(circles, dtype=float).reshape(-1, 3)
    xy, r = circles[:, :2], circles[:, 2] - tol
    gap = np.hypot(xy[:, 0] - centre[0], xy[:, 1] - centre[1])
    if np.any(gap + radius < r):
        return True
    if radius <= tol:
        return False
    near = gap < radius + r
    xy, r = xy[near], r[near]
    if not len(r) or not _perimeter_covered(centre, radius, xy, r, ()):
        return False
    for i in range(len(r)):
        others = np.arange(len(r)) != i
        outside = _arc_inside(xy[i], r[i], centre, radius + tol)
        rest = () if outside is None else ((outside[0] + math.pi, math.pi - outside[1]),)
        if not _perimeter_covered(xy[i], r[i], xy[others], r[others], rest):
            return False
    return True


def _arc_inside(o: np.ndarray, s: float, z: np.ndarray, r: float
                ) -> Optional[Tuple[float, float]]:
    """Return the arc ``(mid, half-width)`` [rad] of circle ``o, s`` inside disc ``z, r``."""
    d = float(math.hypot(z[0] - o[0], z[1] - o[1]))
    if d + s < r:
        return 0.0, math.pi
    if d >= s + r or d + r <= s:
        return None
    cos_alpha = (s * s + d * d - r * r) / (2.0 * s * d)
    return math.atan2(z[1] - o[1], z[0] - o[0]), math.acos(min(max(cos_alpha, -1.0), 1.0))


def _perimeter_covered(o: np.ndarray, s: float, xy: np.ndarray, r: np.ndarray,
                       extra: Sequence[Tuple[float, float]]) -> bool:
    """
    Return True when the arcs of circle ``o, s`` inside the discs (and ``extra``) cover it.

    Open arcs cover a circle if and only if there is one and every arc's end
    points lie strictly inside another arc (an uncovered stretch begins at an
    end point).
    """
    arcs = [a for a in (_arc_inside(o, s, z, rz) for z, rz in zip(xy, r)) if a is not None]
    arcs += [a for a in extra if a[1] > 0.0]
    if not arcs:
        return False
    mid, half = np.array(arcs).T
    if np.any(half >= math.pi):
        return True
    ends = np.concatenate([mid - half, mid + half])
    off = np.abs(np.remainder(ends[:, None] - mid[None, :] + math.pi, 2.0 * math.pi) - math.pi)
    return bool(np.all(np.any(off < half[None, :] - 1e-9, axis=1)))


def proven_unavoidable(xy: np.ndarray, velocity: np.ndarray,
                       zones: Union[Threat, Sequence[Threat]], max_accel: float) -> bool:
    """
    Return True when no flight from ``xy`` [m], ``velocity`` [m/s] keeps out of every zone.

    ``zones`` are the strike zones known (one or several); ``max_accel``
    [m/s^2] bounds the drone's acceleration.
    """
    zones = [zones] if isinstance(zones, Threat) else list(zones)
    circles = np.array([[z.center[0], z.center[1], z.radius] for z in zones], dtype=float)
    if not len(circles):
        return False
    centres = xy[None, :] + PROOF_TAUS_S[:, None] * velocity[None, :]
    reach = 0.5 * max_accel * PROOF_TAUS_S ** 2
    gap = np.hypot(centres[:, None, 0] - circles[None, :, 0],
                   centres[:, None, 1] - circles[None, :, 1])
    if np.any(gap + reach[:, None] < circles[None, :, 2] - 1e-6):
        return True             # one zone holds the whole disc (all taus at once)
    # a covered disc has its centre in a zone and no more area than all of them
    hopeful = (gap < circles[None, :, 2]).any(axis=1) & \
        (reach * reach <= float(np.sum(circles[:, 2] ** 2)))
    return any(disc_covered(centres[k], reach[k], circles) for k in np.flatnonzero(hopeful))
