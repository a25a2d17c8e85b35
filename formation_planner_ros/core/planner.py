"""
Public entry point of the planning core: :func:`plan`.

Stages, each timed in ``plan.diagnostics.stage_times_s``:

1. ``route`` (guided mode): the shortest safe route of every drone on the
   tangent visibility graph of the strike zones (:mod:`.route`).
2. ``nodes``: the paper's node iteration with one PIQP solve per node
   (:mod:`.path_nodes`), for two variants when detection zones exist: crossing
   them, and avoiding them as if they were strike zones. Per drone the
   cheaper safe variant by ``f_i = eta L_i + (1 - eta) L_equ`` is kept.
3. ``trajectory``: cubic curves through the nodes, checked on the flown
   curve against strike zones, bounds and ``L_max`` and repaired
   (:mod:`.trajectory`).
4. ``separation``: time coordination until every pair keeps ``d_min``
   (:mod:`.timing`).

A failure at any stage is a plan with ``status == 'failed'`` and a reason;
a random stage that failed is retried with fresh random steps up to
``PlannerConfig.attempts`` times. :func:`plan` never raises on bad input or
internal errors: those become failed plans too, so a caller in a control
loop always gets an answer.
"""

from dataclasses import dataclass
import math
from time import perf_counter
from typing import Callable, cast, Dict, List, Mapping, Optional, Sequence, Tuple

from formation_planner_ros.core import geometry
from formation_planner_ros.core.curves import Curve
from formation_planner_ros.core.escape import way_out
from formation_planner_ros.core.flights import (
    drone_plans, FlightFailure, Flights, FlightStart, fly)
from formation_planner_ros.core.model import (
    COORDINATE_LIMIT_M, METHOD_GUIDED, METHODS, Pose2D, Scenario)
from formation_planner_ros.core.path_nodes import DroneTask, plan_nodes
from formation_planner_ros.core.placement import placement_problems
from formation_planner_ros.core.qp import DeviationQP
from formation_planner_ros.core.result import (
    CUT_SHORT, Diagnostics, DronePlan, FAIL_INPUT, FAIL_INTERNAL, FAIL_NO_DIRECTION, FAIL_NO_ROUTE,
    FAIL_PATH_LENGTH, FAIL_TIMEOUT, Plan, STATUS_FAILED, STATUS_OK)
from formation_planner_ros.core.speed_profile import is_flying, Limits
import numpy as np

#: Route berth: margin + this x max(margin, d_min) [-]; the first attempt close to
#: the zones (short paths), the later ones wide (see :func:`route_berth_m`).
ROUTE_BERTH_FACTORS = (0.5, 2.0)
ROUTE_NARROW_FACTOR = 1.5           # fallback berth (x margin) where that one is blocked [-]
ESCAPE_CLEARANCE_FACTOR = 2.0       # a way out ends this x safety margin outside the zone
MAX_THREATS = 500                   # larger threat sets are refused
MAX_ROUTE_CIRCLES = 120             # beyond this the route graph (cubic cost) is skipped


class PlanningFailure(Exception):
    """A stage could not produce a safe result (carries code and reason)."""

    def __init__(self, code: str, reason: str, retry: bool = True) -> None:
        """Store the failure ``code`` and human-readable ``reason``."""
        super().__init__(reason)
        self.code = code
        self.reason = reason
        self.retry = retry


@dataclass
class _Start:
    """
    A drone's state at the start of this plan ([m], [rad]).

    A drone that starts inside strike zones (``escape_from`` their indices)
    first flies straight out: the node planner starts at ``node_xy`` with
    ``node_heading``, ``escape_m`` [m] further on. A braked turn passes its
    ``corner`` [m] on the least radius ``corner_radius_m`` [m] on the way.
    """

    xy: np.ndarray
    heading: Optional[float]
    goal: np.ndarray
    speed: float = 0.0
    node_xy: Optional[np.ndarray] = None
    node_heading: Optional[float] = None
    escape_from: Tuple[int, ...] = ()
    escape_m: float = 0.0
    caught: Tuple[int, ...] = ()
    stop_first: bool = False
    corner: Optional[np.ndarray] = None
    corner_radius_m: float = 0.0


def plan(scenario: Scenario, seed: int = 0,
         poses: Optional[Mapping[str, Pose2D]] = None,
         horizon_s: Optional[float] = None,
         time_budget_s: Optional[float] = None,
         fixed: Sequence[Tuple[str, Curve]] = (),
         leads: Optional[Mapping[str, object]] = None,
         cancelled: Optional[Callable[[], bool]] = None) -> Plan:
    """
    Plan safe trajectories for every drone of ``scenario``; return the plan.

    ``poses`` optionally gives drones' current states (position [m],
    heading [rad], speed [m/s]) for a replan mid-flight: a drone with
    heading and speed starts with exactly that velocity (drones not named
    start at their ``start``, at rest); ``horizon_s`` [s] overrides the
    scenario's ``T``. ``fixed`` are named curves that other drones fly from
    now on (kept plans, other formations): every planned drone keeps
    ``d_min`` from them. ``leads`` names drones that first turn onto a given
    heading [rad] (an evasive turn), brake to a stop (:data:`.escape.STOP`)
    or take the lead-in with the least length inside zones (``None``); the
    zones a lead-in cannot avoid are crossed by the shortest way and named
    in the plan (``DronePlan.unavoidable``) and its warnings.
    ``time_budget_s`` [s] bounds the planning time: past it, the planner
    stops at the next stage and fails with ``timeout`` (stages are short,
    so it overruns by a stage at most). Once ``cancelled()`` returns True
    (newer input makes the plan moot), the planner stops before its next
    stage, drone route, node or round of time coordination and fails with
    ``timeout``. The same scenario, seed and poses always give the same
    plan.
    """
    t0 = perf_counter()
    deadline = None if time_budget_s is None else t0 + float(time_budget_s)
    diag = Diagnostics()
    method = scenario.planner.method
    try:
        starts = _starts(scenario, poses)
        horizon = scenario.horizon_s if horizon_s is None else float(horizon_s)
        _check_inputs(scenario, starts, horizon)
        if len(scenario.strike_zones) + len(scenario.detection_zones) > MAX_THREATS:
            raise PlanningFailure(FAIL_INPUT, f'{len(scenario.threats)} threats: more than the '
                                  f'{MAX_THREATS} the planner accepts', retry=False)
        warnings = tuple(_escapes(scenario, starts, leads or {}))
        if method == METHOD_GUIDED and len(scenario.threats) > MAX_ROUTE_CIRCLES:
            warnings += (f'{len(scenario.threats)} threats: more than {MAX_ROUTE_CIRCLES}, the '
                         f'guided mode aims at the goals without a global route',)
        failure = None
        for attempt in range(max(1, scenario.planner.attempts)):
            diag.node_attempts = attempt + 1
            try:
                drones, flights = _plan_once(scenario, starts, horizon, seed, attempt, diag,
                                             deadline, fixed, cancelled)
            except PlanningFailure as exc:
                failure = exc
                if not exc.retry:
                    break
                continue
            diag.stage_times_s['total'] = perf_counter() - t0
            return Plan(scenario=scenario.name, status=STATUS_OK, seed=seed,
                        planning_time_s=perf_counter() - t0, drones=tuple(drones),
                        method=method, diagnostics=diag,
                        warnings=warnings + tuple(flights.warnings),
                        relaxed=tuple(flights.relaxed))
        assert failure is not None  # the loop ran and every attempt failed
        code, reason = failure.code, failure.reason
    except PlanningFailure as exc:
        code, reason = exc.code, exc.reason
    except Exception as exc:  # noqa: B902 - the planner answers, it does not crash its caller
        code, reason = FAIL_INTERNAL, f'internal error: {type(exc).__name__}: {exc}'
    diag.stage_times_s['total'] = perf_counter() - t0
    return Plan(scenario=scenario.name, status=STATUS_FAILED, seed=seed,
                planning_time_s=perf_counter() - t0, failure=reason, failure_code=code,
                method=method, diagnostics=diag)


def _starts(scenario: Scenario, poses: Optional[Mapping[str, Pose2D]]) -> List[_Start]:
    """Return every drone's start state, from ``poses`` where given."""
    poses = poses or {}
    known = {d.id for d in scenario.drones}
    unknown = sorted(set(poses) - known)
    if unknown:
        raise PlanningFailure(FAIL_INPUT, f'pose given for unknown drone {unknown[0]!r}',
                              retry=False)
    out = []
    for d in scenario.drones:
        pose = poses.get(d.id)
        speed = 0.0
        if pose is None:
            xy, heading = d.start, d.heading_rad
        else:
            xy, heading = (pose.x, pose.y), pose.heading_rad
            speed = float(pose.speed_mps or 0.0)
            speed = speed if is_flying(heading, speed) else 0.0
        start = _Start(np.array(xy, dtype=float), heading, np.array(d.goal, dtype=float),
                       speed)
        start.node_xy, start.node_heading = start.xy, start.heading
        out.append(start)
    return out


def _escapes(scenario: Scenario, starts: Sequence[_Start],
             leads: Mapping[str, object]) -> List[str]:
    """
    Give drones their lead-in: the way out of a zone they are caught in, or a given turn.

    A drone inside strike zones leaves by the way out it is soonest outside
    on (at rest: the shortest straight one; flying: turning from its heading,
    see :mod:`.escape`). A drone with a ``leads`` heading [rad] first turns
    onto it (an evasive turn of the replanner), crossing the zones it cannot
    avoid. Returns the warnings; raises the failure when a caught drone has
    no way out inside the area.
    """
    strike = geometry.circles_array(scenario.strike_zones)
    limits = Limits.of(scenario)
    clearance = ESCAPE_CLEARANCE_FACTOR * scenario.planner.safety_margin_m
    warnings = []
    for d, s in zip(scenario.drones, starts):
        inside = (np.nonzero(np.hypot(*(strike[:, :2] - s.xy).T) < strike[:, 2])[0]
                  if len(strike) else np.zeros(0, dtype=int))
        if d.id not in leads and not len(inside):
            continue
        lead = way_out(s.xy, s.heading, s.speed, strike, clearance, scenario.bounds, limits,
                       leads.get(d.id))
        names = ', '.join(scenario.strike_zones[k].id for k in inside)
        if lead is None:
            raise PlanningFailure(FAIL_NO_DIRECTION, f'{d.id}: inside strike zone {names} and '
                                  f'no way out stays in the area', retry=False)
        s.node_xy, s.node_heading, s.escape_m = lead.via, lead.heading, lead.length_m
        s.escape_from = lead.crosses
        s.caught = tuple(int(k) for k in inside)
        s.stop_first = lead.heading is None and s.speed > 0.0
        s.corner, s.corner_radius_m = lead.corner, lead.corner_radius_m
        if s.speed <= 0.0:
            s.heading = s.node_heading
        crossed = ', '.join(scenario.strike_zones[k].id for k in lead.crosses)
        if len(inside):
            warnings.append(f'{d.id}: started inside strike zone {names}; leaves it first by '
                            f'the soonest way out ({lead.inside_m:.1f} m inside)')
        elif lead.crosses:
            warnings.append(f'{d.id}: its lead-in at {s.speed:.1f} m/s cannot keep out of '
                            f'strike zone {crossed} (it popped up too close); crosses it on '
                            f'the shortest way through ({lead.inside_m:.1f} m inside)')
    return warnings


def _check_inputs(scenario: Scenario, starts: Sequence[_Start], horizon: float) -> None:
    """Raise :class:`PlanningFailure` for inputs no plan can satisfy."""
    def fail(reason: str) -> None:
        raise PlanningFailure(FAIL_INPUT, reason, retry=False)

    if not scenario.drones:
        fail('the scenario has no drones')
    if scenario.planner.method not in METHODS:
        fail(f'unknown planner method {scenario.planner.method!r} (one of {METHODS})')
    if not (math.isfinite(horizon) and horizon > 0.0):
        fail(f'horizon must be a finite time > 0 s, got {horizon}')
    for t in scenario.threats:
        if not all(math.isfinite(v) for v in (*t.center, t.radius)) or t.radius <= 0.0:
            fail(f'threat {t.id}: centre and radius must be finite, radius > 0')
        if max(abs(t.center[0]), abs(t.center[1]), t.radius) > COORDINATE_LIMIT_M:
            fail(f'threat {t.id}: farther than {COORDINATE_LIMIT_M:g} m from the origin')
    for d, s in zip(scenario.drones, starts):
        if s.heading is not None and not math.isfinite(s.heading):
            fail(f'{d.id}: heading {s.heading} is not finite')
    problems = placement_problems([d.id for d in scenario.drones], [s.xy for s in starts],
                                  [s.goal for s in starts], scenario.min_separation_m,
                                  scenario.bounds, scenario.threats, starts_in_zones=True)
    if problems:
        fail(str(problems[0]))


def _plan_once(scenario: Scenario, starts: Sequence[_Start], horizon: float, seed: int,
               attempt: int, diag: Diagnostics, deadline: Optional[float],
               fixed: Sequence[Tuple[str, Curve]],
               cancelled: Optional[Callable[[], bool]]) -> Tuple[List[DronePlan], Flights]:
    """Run all stages once with the random stream of ``attempt``; return the drone plans."""
    def on_time(stage: str) -> None:
        if deadline is not None and perf_counter() > deadline:
            raise PlanningFailure(FAIL_TIMEOUT, f'planning time budget exceeded before the '
                                  f'{stage} stage (attempt {attempt + 1})', retry=False)
        if cancelled is not None and cancelled():
            raise PlanningFailure(FAIL_TIMEOUT, f'{CUT_SHORT} before the {stage} stage '
                                  f'(attempt {attempt + 1})', retry=False)

    cfg = scenario.planner
    margin = cfg.safety_margin_m
    stage = diag.stage_times_s
    strike = geometry.circles_array(scenario.strike_zones)
    detection = geometry.circles_array(scenario.detection_zones)
    variants = [('cross', strike)]
    if len(detection):
        variants.append(('avoid', np.vstack([strike, detection])))
    weights = None if cfg.weights is None else np.asarray(cfg.weights, dtype=float)
    qp = DeviationQP()
    n = len(starts)
    best: List[Optional[Tuple[float, np.ndarray, float]]] = [None] * n
    first_failure: List[Optional[Tuple[str, str]]] = [None] * n
    routes: Dict[int, float] = {}
    for v, (variant, hard) in enumerate(variants):
        guides: List[Optional[Tuple[np.ndarray, float, Callable]]] = [None] * n
        on_time('route')
        if cfg.method == METHOD_GUIDED and len(hard) <= MAX_ROUTE_CIRCLES:
            t_route = perf_counter()
            guides = _routes(scenario, hard, starts, margin, variant == 'cross', attempt,
                             cancelled)
            stage['route'] = stage.get('route', 0.0) + perf_counter() - t_route
            for i, g in enumerate(guides):
                if variant == 'cross' and g is not None:
                    routes[i] = g[1]
        tasks = []
        for i, (d, s) in enumerate(zip(scenario.drones, starts)):
            rng = np.random.default_rng(np.random.SeedSequence([seed, attempt, i, v]))
            g = guides[i]
            guide, reroute = (None, None) if g is None else (g[0], g[2])
            assert s.node_xy is not None  # _starts sets it
            tasks.append(DroneTask(d.id, s.node_xy, s.goal, s.node_heading, rng, guide, reroute))
        on_time('nodes')
        t_nodes = perf_counter()
        outcome = plan_nodes(tasks, _inflate(hard, margin), hard, scenario.bounds, margin,
                             scenario.max_turn_rad, cfg.step_range, cfg.max_nodes, qp, weights,
                             cancelled=cancelled)
        stage['nodes'] = stage.get('nodes', 0.0) + perf_counter() - t_nodes
        stage['sectors'] = stage.get('sectors', 0.0) + outcome.sector_time_s
        stage['qp'] = stage.get('qp', 0.0) + outcome.qp_time_s
        if outcome.cut:
            raise PlanningFailure(FAIL_TIMEOUT, f'{CUT_SHORT} in the nodes stage '
                                  f'(attempt {attempt + 1})', retry=False)
        diag.nodes += outcome.nodes
        diag.qp_solves += outcome.qp_solves
        for i, path in enumerate(outcome.paths):
            if path is None:
                if first_failure[i] is None:
                    first_failure[i] = outcome.failures[i]
                continue
            length = geometry.polyline_length(path)
            exposure = geometry.length_inside(path, detection)
            if scenario.max_path_length_m is not None and length > scenario.max_path_length_m:
                if first_failure[i] is None:
                    first_failure[i] = (FAIL_PATH_LENGTH,
                                        f'{scenario.drones[i].id}: node path {length:.0f} m '
                                        f'exceeds L_max {scenario.max_path_length_m:g} m')
                continue
            cost = scenario.eta * length + (1.0 - scenario.eta) * exposure
            old = best[i]
            if old is None or cost < old[0] - 1e-9:
                best[i] = (cost, path, exposure)
    for i in range(n):
        if best[i] is None:
            failed = first_failure[i]
            assert failed is not None  # a drone without a path has its failure
            code, reason = failed
            raise PlanningFailure(code, reason)
    paths = [b[1] if s.escape_m <= 0.0 else
             np.vstack([s.xy] + ([s.corner] if s.corner is not None else []) + [b[1]])
             for b, s in zip(cast(List[Tuple[float, np.ndarray, float]], best), starts)]
    on_time('trajectory')
    names = [d.id for d in scenario.drones]
    t_fly = perf_counter()
    try:
        flights = fly(scenario, names, paths, [
            FlightStart(s.xy, s.heading, s.speed, s.escape_from, s.stop_first, s.escape_m > 0.0,
                        s.corner_radius_m if s.corner is not None else None)
            for s in starts],
            horizon, strike, fixed, cancelled)
    except FlightFailure as exc:
        raise PlanningFailure(exc.code, exc.reason, retry=exc.code != FAIL_TIMEOUT) from None
    finally:
        stage['flights'] = stage.get('flights', 0.0) + perf_counter() - t_fly
    diag.trajectory_repairs += flights.repairs
    diag.retiming_iterations += flights.retiming_iterations
    diag.min_separation_m = flights.min_separation_m
    diag.min_strike_clearance_m = flights.min_strike_clearance_m
    zone_ids = [z.id for z in scenario.strike_zones]
    drones = drone_plans(scenario, names, flights, paths, detection, routes,
                         [s.escape_m for s in starts],
                         [tuple(zone_ids[k] for k in s.caught) for s in starts],
                         [tuple(zone_ids[k] for k in s.escape_from if k not in s.caught)
                          for s in starts])
    return drones, flights


def _inflate(circles: np.ndarray, margin: float) -> np.ndarray:
    """Return ``circles`` with radii grown by ``margin`` [m]."""
    out = circles.copy()
    out[:, 2] += margin
    return out


def route_berth_m(scenario: Scenario, attempt: int = 0) -> float:
    """
    Return the berth [m] the guided routes of ``attempt`` (0 = the first) keep from the zones.

    The safety margin plus room for the formation: close to the zones at the
    first attempt, wide at the later ones (where a route with that berth is
    blocked, a narrower one is used).
    """
    margin = scenario.planner.safety_margin_m
    factor = ROUTE_BERTH_FACTORS[min(attempt, len(ROUTE_BERTH_FACTORS) - 1)]
    return margin + factor * max(margin, scenario.min_separation_m)


def _routes(scenario: Scenario, hard: np.ndarray, starts: Sequence[_Start], margin: float,
            required: bool, attempt: int = 0,
            cancelled: Optional[Callable[[], bool]] = None
            ) -> List[Optional[Tuple[np.ndarray, float, Callable]]]:
    """
    Return each drone's route polyline, its length and a re-router, or ``None``.

    The route keeps a berth of the safety margin plus room for the
    formation: close to the zones at the first attempt (short paths), wide
    at the later ones (it avoids gaps the drones could only thread in single
    file, where a first attempt failed); where no such route exists a route
    with a narrow berth is used. The re-router plans the drone's route again
    from another point. Raises the ``no_route`` failure when ``required``
    and a drone has none, ``timeout`` once ``cancelled()`` returns True
    (checked before every drone's route).
    """
    from formation_planner_ros.core.route import shared_graph, TangentGraph
    berths = (route_berth_m(scenario, attempt), ROUTE_NARROW_FACTOR * margin)

    def graph(berth: float) -> TangentGraph:
        return shared_graph(_inflate(hard, berth), scenario.bounds,
                            hard_radii=hard[:, 2] + 1e-6)

    def route_between(start: np.ndarray, goal: np.ndarray):
        for berth in berths:
            route = graph(berth).shortest_route(start, goal)
            if route is not None:
                return route
        return None

    def rerouter(goal: np.ndarray) -> Callable:
        def reroute(pos: np.ndarray) -> Optional[np.ndarray]:
            route = route_between(pos, goal)
            return None if route is None else route.points
        return reroute

    out: List[Optional[Tuple[np.ndarray, float, Callable]]] = []
    for d, s in zip(scenario.drones, starts):
        if cancelled is not None and cancelled():
            raise PlanningFailure(FAIL_TIMEOUT, f'{CUT_SHORT} in the route stage (attempt '
                                  f'{attempt + 1})', retry=False)
        assert s.node_xy is not None  # _starts sets it
        route = route_between(s.node_xy, s.goal)
        if route is None:
            if required:
                raise PlanningFailure(
                    FAIL_NO_ROUTE, f'{d.id}: no route exists from ({s.node_xy[0]:.1f}, '
                    f'{s.node_xy[1]:.1f}) to its goal ({s.goal[0]:.1f}, {s.goal[1]:.1f}) around '
                    f'the strike zones', retry=False)
            out.append(None)
        else:
            out.append((route.points, route.length_m, rerouter(s.goal)))
    return out
