"""
The paper's iterative node planner: one convex QP per node for all drones.

At node ``k`` every drone that has not finished looks along its reference
line (to its goal, or in guided mode to the furthest visible point of its
global route), draws a random step length ``l_i(k)``, and computes the set
of safe deviation angles ``delta``: the complement of the tangent cones of
every threat the step can reach and of the directions that would leave the
area, intersected with the turn window ``heading +- theta_r``. That set is a
union of intervals; one interval is chosen deliberately (below), its bounds
are sine-transformed into ``a_i <= eps_i <= b_i`` and the stacked QP of all
drones is solved with PIQP. Each drone then moves ``l_i(k)`` along
``reference + delta_i``. A drone finishes when the line to its goal is clear
and the heading change onto it is within ``theta_r``.

Choosing the interval: every interval is cut at ``+-pi/2`` so that the sine
is monotone on it (the pitfall of ``e = sin(delta)``); an interval behind the
drone (``|delta| > pi/2``) is transformed as ``eps = sin(delta -+ pi/2)`` so
that the QP still picks its end nearest to the reference. Among the
intervals the one whose best angle deviates least from the reference wins,
with a small penalty on the turn it needs from the current heading, which
keeps a drone on the side of a threat it already chose.
"""

from dataclasses import dataclass, field
import math
from time import perf_counter
from typing import Callable, List, Optional, Sequence, Tuple

from formation_planner_ros.core import geometry
from formation_planner_ros.core.model import Bounds
from formation_planner_ros.core.qp import DeviationQP
from formation_planner_ros.core.result import FAIL_NO_DIRECTION, FAIL_NODE_LIMIT, FAIL_QP
import numpy as np

HALF_PI = 0.5 * math.pi
TURN_PENALTY = 0.2      # weight of the turn from the current heading when choosing [-]
MIN_STEP_M = 5.0        # shortest step [m], so that steps near the goal do not vanish
GRAZE_TOL_M = 1e-6      # tolerance on the tangent (grazing) directions [m]
ON_ROUTE_M = 1e-6       # a route point this close [m] is where the drone is


@dataclass
class DroneTask:
    """Input of the node planner for one drone ([m], [rad])."""

    id: str  # noqa: A003
    start: np.ndarray
    goal: np.ndarray
    heading: Optional[float]
    rng: np.random.Generator
    guide: Optional[np.ndarray] = None   # route polyline (k, 2) of guided mode
    reroute: Optional[Callable[[np.ndarray], Optional[np.ndarray]]] = None
    carrot: int = 0                      # index of the last route point aimed at


@dataclass
class NodeOutcome:
    """
    Node polylines per drone; a drone that failed has ``None`` and a reason.

    ``failures[i]`` is ``(code, reason)`` for drone ``i`` or ``None``;
    ``cut`` tells an iteration its caller cut short (no polylines then).
    """

    paths: List[Optional[np.ndarray]] = field(default_factory=list)
    failures: List[Optional[Tuple[str, str]]] = field(default_factory=list)
    nodes: int = 0
    qp_solves: int = 0
    sector_time_s: float = 0.0
    qp_time_s: float = 0.0
    cut: bool = False


@dataclass
class _Step:
    """One drone's contribution to the QP of a node."""

    index: int
    reference: float
    length: float
    delta0: float
    lo: float
    hi: float


def choose_interval(feasible: geometry.AngleSet,
                    heading_dev: Optional[float]) -> Optional[Tuple[float, float, float]]:
    """
    Return ``(lo, hi, delta0)`` of the chosen interval of deviation angles [rad].

    ``feasible`` is the set of safe deviations, ``heading_dev`` the current
    heading relative to the reference (``None`` when free). ``delta0`` is the
    offset of the sine transform (0 in front, ``+-pi/2`` behind).
    """
    best = None
    for lo, hi in geometry.split_at(feasible, (-HALF_PI, HALF_PI)):
        if hi - lo < 1e-12 and not lo <= 0.0 <= hi:
            continue
        target = 0.0 if lo <= 0.0 <= hi else (lo if lo > 0.0 else hi)
        score = abs(target)
        if heading_dev is not None:
            score += TURN_PENALTY * abs(geometry.wrap_angle(target - heading_dev))
        if best is None or score < best[0]:
            if lo >= HALF_PI - 1e-12:
                delta0 = HALF_PI
            elif hi <= -HALF_PI + 1e-12:
                delta0 = -HALF_PI
            else:
                delta0 = 0.0
            best = (score, lo, hi, delta0)
    return None if best is None else best[1:]


def local_obstacles(pos: np.ndarray, obstacles: np.ndarray, hard: np.ndarray) -> Tuple[
        np.ndarray, Optional[int]]:
    """
    Return the obstacles as seen from ``pos`` and the index of a hard circle containing it.

    A drone inside an inflated circle but outside the real threat (a replan
    close to a threat) sees that circle shrunk to just below its distance, so
    it may still leave along the tangent.
    """
    if len(obstacles) == 0:
        return obstacles, None
    d = np.hypot(obstacles[:, 0] - pos[0], obstacles[:, 1] - pos[1])
    inside_hard = np.nonzero(d <= hard[:, 2])[0]
    if len(inside_hard):
        return obstacles, int(inside_hard[0])
    if np.any(d <= obstacles[:, 2]):
        obstacles = obstacles.copy()
        obstacles[:, 2] = np.minimum(obstacles[:, 2], d * (1.0 - 1e-9))
    return obstacles, None


def furthest_visible(pos: np.ndarray, guide: np.ndarray, obstacles: np.ndarray,
                     first: int = 0) -> Optional[int]:
    """
    Return the index of the furthest point of route ``guide`` visible from ``pos``.

    Only points from index ``first`` on count (progress along the route never
    goes back); ``None`` when none of them is visible.
    """
    ahead = guide[first:]
    if len(obstacles) == 0:
        return len(guide) - 1
    starts = np.broadcast_to(pos, ahead.shape)
    clear = geometry.segments_clearance(starts, ahead, obstacles) >= -GRAZE_TOL_M
    visible = np.nonzero(clear)[0]
    return first + int(visible[-1]) if len(visible) else None


def guided_target(task: DroneTask, pos: np.ndarray, obstacles: np.ndarray) -> np.ndarray:
    """
    Return the point [m] guided mode aims the reference line at.

    That is the furthest visible point of the drone's route, never one it
    has passed, and the next one while that lies within a step of
    ``MIN_STEP_M`` (a drone in the margin of a zone, on its route's arc
    round it, sees no point but those at its feet: the chord to the next
    one dips into the margin; aiming at them, it would creep round in steps
    of ``MIN_STEP_M``). When the drone has drifted
    off its route so that no point ahead is visible (the turn limit pushed
    it round), the route is planned again from where it is; without any
    route it aims at the goal.
    """
    assert task.guide is not None, 'guided mode: the task has a route'
    k = furthest_visible(pos, task.guide, obstacles, task.carrot)
    if k is None and task.reroute is not None:
        fresh = task.reroute(pos)
        if fresh is not None:
            task.guide, task.carrot = fresh, 0
            k = furthest_visible(pos, task.guide, obstacles, 0)
    if k is None:
        return task.goal
    while k + 1 < len(task.guide) and math.dist(task.guide[k], pos) < MIN_STEP_M:
        k += 1
    task.carrot = k
    return task.guide[k]


def feasible_deviations(p: np.ndarray, obstacles: np.ndarray, bounds: Optional[Bounds],
                        bounds_margin: float, length: float, reference: float,
                        heading_dev: Optional[float], theta_r: float) -> geometry.AngleSet:
    """
    Return the safe deviation angles [rad] of a step of ``length`` [m] from ``p``.

    That is the complement of the tangent cones of every circle the step can
    reach and of the directions leaving the area, cut by the turn window
    ``heading_dev +- theta_r`` (relative to ``reference``).
    """
    blocked, _ = geometry.blocked_sectors(p, obstacles, length, reference)
    if bounds is not None:
        blocked = geometry.union(
            blocked + geometry.bounds_sectors(p, bounds, length, bounds_margin, reference))
    feasible = geometry.complement(blocked)
    if heading_dev is not None:
        feasible = geometry.intersect(feasible, geometry.arc(heading_dev, theta_r))
    return feasible


def plan_nodes(tasks: Sequence[DroneTask], obstacles: np.ndarray, hard: np.ndarray,
               bounds: Optional[Bounds], bounds_margin: float, theta_r: float,
               step_range: Tuple[float, float], max_nodes: int, qp: DeviationQP,
               weights: Optional[np.ndarray] = None, shrink_steps: int = 6,
               cancelled: Optional[Callable[[], bool]] = None) -> NodeOutcome:
    """
    Run the node iteration for all drones at once; return their node polylines.

    ``obstacles`` are the circles ``[cx, cy, r]`` to avoid, already inflated by
    the safety margin, ``hard`` the same circles at their real radii.
    ``theta_r`` is the heading change allowed per node [rad], ``step_range``
    the random step length as fractions of the distance to the goal. In
    guided mode a drone that finds no safe direction for its random step
    halves the step up to ``shrink_steps`` times before giving up (near an
    edge or a threat a short step still lets it turn); the paper's method
    keeps its one random step. Once ``cancelled()`` returns True (checked
    before every node), it stops: ``cut``, no polylines.
    """
    n = len(tasks)
    pos = [np.asarray(t.start, dtype=float).copy() for t in tasks]
    heading = [t.heading for t in tasks]
    paths = [[p.copy()] for p in pos]
    done = [False] * n
    failures: List[Optional[Tuple[str, str]]] = [None] * n
    out = NodeOutcome()
    w_all = np.ones(n) if weights is None else np.asarray(weights, dtype=float)
    lo_frac, hi_frac = step_range

    for k in range(max_nodes):
        if cancelled is not None and cancelled():
            out.cut = True
            return out
        t_sec = perf_counter()
        steps: List[_Step] = []
        for i, task in enumerate(tasks):
            if done[i]:
                continue
            p, goal = pos[i], task.goal
            seen, inside = local_obstacles(p, obstacles, hard)
            if inside is not None:
                failures[i] = (FAIL_NO_DIRECTION, f'{task.id}: inside a threat at node {k}')
                done[i] = True
                continue
            to_goal = goal - p
            dist = math.hypot(to_goal[0], to_goal[1])
            phi_goal = math.atan2(to_goal[1], to_goal[0])
            head = heading[i]
            turn_ok = head is None or abs(
                geometry.wrap_angle(phi_goal - head)) <= theta_r + 1e-12
            if dist < 1e-9 or (turn_ok and geometry.segment_clearance(p, goal, seen)
                               >= -GRAZE_TOL_M):
                paths[i].append(goal.copy())
                done[i] = True
                continue
            target = goal
            length = max(task.rng.uniform(lo_frac, hi_frac) * dist, min(MIN_STEP_M, dist))
            if task.guide is not None:
                target = guided_target(task, p, seen)
                to_target = target - p
                reach = math.hypot(to_target[0], to_target[1])
                if reach > ON_ROUTE_M:
                    length = min(length, max(reach, MIN_STEP_M))
                else:
                    target = goal
            reference = math.atan2(target[1] - p[1], target[0] - p[0])
            heading_dev = None
            if head is not None:
                heading_dev = geometry.wrap_angle(head - reference)
            choice = None
            for _ in range(1 + (shrink_steps if task.guide is not None else 0)):
                choice = choose_interval(
                    feasible_deviations(p, seen, bounds, bounds_margin, length, reference,
                                        heading_dev, theta_r), heading_dev)
                if choice is not None or length <= MIN_STEP_M:
                    break
                length = max(0.5 * length, MIN_STEP_M)
            if choice is None:
                failures[i] = (FAIL_NO_DIRECTION, f'{task.id}: no feasible direction at node {k}')
                done[i] = True
                continue
            steps.append(_Step(i, reference, length, choice[2], choice[0], choice[1]))
        out.sector_time_s += perf_counter() - t_sec
        if not steps:
            break
        t_qp = perf_counter()
        a = np.array([math.sin(s.lo - s.delta0) for s in steps])
        b = np.array([math.sin(s.hi - s.delta0) for s in steps])
        result = qp.solve(a, b, w_all[[s.index for s in steps]])
        out.qp_solves += 1
        out.qp_time_s += perf_counter() - t_qp
        if not result.ok:
            for st in steps:
                failures[st.index] = (FAIL_QP, f'{tasks[st.index].id}: QP at node {k} failed: '
                                      f'{result.reason}')
                done[st.index] = True
            continue
        assert result.eps is not None  # a solved QP has its eps
        for s, eps in zip(steps, result.eps.tolist()):
            delta = min(max(s.delta0 + math.asin(eps), s.lo), s.hi)
            psi = s.reference + delta
            new = pos[s.index] + s.length * np.array([math.cos(psi), math.sin(psi)])
            pos[s.index] = new
            heading[s.index] = psi
            paths[s.index].append(new)
    for i, task in enumerate(tasks):
        if not done[i]:
            failures[i] = (FAIL_NODE_LIMIT, f'{task.id}: node limit ({max_nodes} nodes) reached')
    out.paths = [None if f else np.array(p) for p, f in zip(paths, failures)]
    out.failures = failures
    out.nodes = sum(len(p) for p in out.paths if p is not None)
    return out
