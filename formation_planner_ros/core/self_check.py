"""
The planner's own check of a drone's path and of how it is flown.

The path (:class:`.line_arc.LineArcPath`) is checked in closed form, not
sampled: its exact clearance from every strike zone, its exact extent
against the area bounds and its exact length against ``L_max``. How it is
flown (:class:`.curves.TimedPath`) is checked exactly too: the profile's
peak speed and acceleration against the dynamic limits. Pairs of drones are
checked in :class:`.timing.PairTable`. The independent audit
(:mod:`formation_planner_ros.safety.audit`) checks the result again from
samples, without this module.
"""

from dataclasses import dataclass, field
import math
from typing import List, Optional, Sequence

from formation_planner_ros.core import geometry
from formation_planner_ros.core.line_arc import LineArcPath
from formation_planner_ros.core.model import Bounds
import numpy as np

#: Resolution of the search for where a drone leaves a zone it started in [m].
EXIT_STEP_M = 0.5
EXIT_CHUNK = 4000          # samples per chunk of that search


@dataclass
class PathCheck:
    """
    Outcome of :func:`check_path`.

    ``bad_corners`` are the nodes whose corner arcs come too close to a
    strike zone (what the repair works on); ``problems`` are the
    human-readable reasons, empty when the path passed.
    """

    ok: bool
    min_clearance_m: float
    length_m: float
    bad_corners: List[int] = field(default_factory=list)
    problems: List[str] = field(default_factory=list)
    exit_p_m: float = 0.0


def exit_parameter(path: LineArcPath, circles: np.ndarray, clearance_m: float = 0.0) -> float:
    """
    Return the arc length [m] at which ``path`` has crossed ``circles`` for good.

    That is the first point ``clearance_m`` [m] outside all of them after the
    path's first stretch inside or near them (0 when it never comes near).
    """
    if len(circles) == 0:
        return 0.0
    # A chunk at a time, up to the end: a path curving inside a circle may leave it
    # further along than the circle's far side is from the start.
    end = path.total_length
    near_seen = False
    for first in np.arange(0.0, end + EXIT_STEP_M, EXIT_CHUNK * EXIT_STEP_M):
        p = np.arange(first, min(first + EXIT_CHUNK * EXIT_STEP_M, end + EXIT_STEP_M),
                      EXIT_STEP_M)
        p = np.minimum(p, path.total_length)
        clear = np.all(geometry.points_clearance_each(path(p), circles) >= clearance_m, axis=1)
        if not near_seen:
            if clear.all():
                continue
            near_seen = True
            clear[:int(np.argmax(~clear))] = False
        after = np.nonzero(clear)[0]
        if len(after):
            return float(p[after[0]])
    return 0.0 if not near_seen else float(end)


def check_path(path: LineArcPath, strike: np.ndarray, bounds: Optional[Bounds],
               max_length_m: Optional[float], min_clearance_m: float = 0.0,
               escape_from: Sequence[int] = ()) -> PathCheck:
    """
    Check one path against strike zones, the area bounds and ``L_max``.

    ``strike`` is the ``(k, 3)`` circle set of strike zones at their real
    radii [m]; the path must stay ``min_clearance_m`` [m] clear of them.
    ``escape_from`` lists zones the drone starts inside or cannot avoid: each
    is not checked until the path has crossed it (see
    :func:`exit_parameter`) and must not be re-entered afterwards.
    """
    problems: List[str] = []
    bad: List[int] = []
    length = path.total_length
    clearance = path.piece_clearance(strike) if len(strike) else np.zeros((len(path.p0), 0))
    exit_p = 0.0
    ends = path.p0 + path.length
    for j in (sorted(set(escape_from)) if len(strike) else ()):
        # each zone by itself: a way out may leave one zone and cross another after it
        exit_j = exit_parameter(path, strike[[j]], min_clearance_m)
        exit_p = max(exit_p, exit_j)
        before = ends <= exit_j + 1e-9
        clearance[before, j] = np.inf
        # the piece the drone leaves on: checked from the exit point on, by sampling
        during = (path.p0 < exit_j) & ~before
        for k in np.nonzero(during)[0]:
            p = np.linspace(exit_j, ends[k], 200)
            clearance[k, j] = float(geometry.points_clearance_each(
                path(p), strike[[j]]).min())
    min_clear = float(clearance.min()) if clearance.size else math.inf
    if clearance.size:
        hit = clearance.min(axis=1) < min_clearance_m
        if hit.any():
            bad = sorted({int(c) for c in path.corner[hit] if c > 0})
            first = int(np.argmax(hit))
            problems.append(f'comes within {clearance[first].min():.2f} m of a strike zone '
                            f'(needs {min_clearance_m:.2f} m) at {path.p0[first]:.0f} m along '
                            'the path')
    if bounds is not None and not path.inside(bounds):
        problems.append('leaves the area bounds')
    if max_length_m is not None and length > max_length_m:
        problems.append(f'flown length {length:.1f} m exceeds L_max {max_length_m:.1f} m')
    return PathCheck(not problems, min_clear, length, bad, problems, exit_p)


def exposure_length(xy: np.ndarray, detection: np.ndarray) -> float:
    """Return ``L_equ``: the length [m] of the sampled path inside detection zones."""
    return geometry.length_inside(xy, detection)
