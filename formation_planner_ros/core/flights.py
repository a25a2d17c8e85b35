"""
The flight stage of the planner: node polylines to checked, timed, coordinated flights.

For every drone: round the polyline's corners into a flyable path and repair
it until it keeps clear of the strike zones, the bounds and ``L_max``
(:mod:`.trajectory`); find its fastest speed profile within the dynamic
limits from its current speed (:mod:`.speed_profile`); then time all drones
together (:mod:`.timing`): each cruises to arrive at the common arrival
time, and re-timing keeps ``d_min`` between every pair and from the fixed
moving obstacles (drones whose plans are kept, other formations).

The common arrival time is the horizon ``T``. When a drone cannot reach its
goal by ``T`` within ``max_speed_mps``, the formation arrives later, all
together, and the plan says so (``'arrival'`` in ``relaxed``); without
``'arrival'`` in ``PlannerConfig.relax`` that is the failure ``horizon``.
Time coordination first keeps every arrival within ``FORMATION_SPREAD`` of
the common arrival; if that fails and ``'formation_timing'`` may be given
up, drones may arrive earlier.
"""

from dataclasses import dataclass, field
from typing import Callable, List, Mapping, Optional, Sequence, Tuple

from formation_planner_ros.core.curves import Curve
from formation_planner_ros.core.line_arc import MIN_RADIUS_M
from formation_planner_ros.core.model import MAX_FLIGHT_S, RELAX_ARRIVAL, RELAX_TIMING, Scenario
from formation_planner_ros.core.result import (
    CUT_SHORT, DronePlan, FAIL_HORIZON, FAIL_PATH_LENGTH, FAIL_SEPARATION, FAIL_TIMEOUT,
    FAIL_TRAJECTORY)
from formation_planner_ros.core.self_check import exposure_length
from formation_planner_ros.core.speed_profile import (
    fastest, is_flying, Limits, ProfileError, SpeedPlan)
from formation_planner_ros.core.timing import coordinate, cruising
from formation_planner_ros.core.trajectory import build_path, START_RADIUS_FACTOR
import numpy as np

TRAJECTORY_CLEARANCE_FACTOR = 0.4   # the flown path keeps this x safety margin from strike zones
FORMATION_SPREAD = 0.1              # arrivals within this share of the common arrival [-]
LATE_FACTORS = (1.1, 1.3)           # later arrivals tried when 'arrival' may be given up [-]
#: Sample step of the pair checks [s]: exact closest approach per interval, plus the
#: a_max dt^2 / 4 [m] two drones can deviate from moving linearly over it.
PAIR_DT_S = 0.5
MIN_CRUISE_MPS = 1.0                # corner radii are sized for at least this speed [m/s]
LEAD_CLEARANCE_M = 0.5              # clearance of a path with a lead-in (stop, way out) [m]
START_CLEARANCE_SHARE = 0.9         # of its clearance a drone close to a zone keeps [-]


class FlightFailure(Exception):
    """A drone cannot be given a safe flight (carries the failure code and the reason)."""

    def __init__(self, code: str, reason: str) -> None:
        """Store the failure ``code`` and human-readable ``reason``."""
        super().__init__(reason)
        self.code = code
        self.reason = reason


@dataclass
class FlightStart:
    """
    Where and how a drone flies off: position [m], heading [rad], speed [m/s].

    ``first_radius_m`` [m] is the radius of its first corner when a lead-in
    fixes it (a braked turn); ``stop_first`` turns that corner on the spot
    after a stop.
    """

    xy: np.ndarray
    heading: Optional[float]
    speed: float
    escape_from: Tuple[int, ...] = ()
    stop_first: bool = False
    lead: bool = False
    first_radius_m: Optional[float] = None


@dataclass
class Flights:
    """The result of :func:`fly`: curves per drone, what was given up, stage counters."""

    curves: List[Curve]
    paths_m: List[float]
    relaxed: List[str] = field(default_factory=list)
    warnings: List[str] = field(default_factory=list)
    repairs: int = 0
    retiming_iterations: int = 0
    min_separation_m: float = float('inf')
    min_strike_clearance_m: float = float('inf')
    arrival_s: float = 0.0


def _speed_plan(scenario: Scenario, name: str, waypoints: np.ndarray, start: FlightStart,
                horizon: float, strike: np.ndarray, limits: Limits,
                max_length_m: Optional[float]) -> Tuple[SpeedPlan, float, int]:
    """Return a drone's fastest speed plan, its path's clearance [m] and the repairs."""
    seg = np.diff(waypoints, axis=0)
    polyline = float(np.hypot(seg[:, 0], seg[:, 1]).sum()) if len(seg) else 0.0
    cruise = min(max(polyline / horizon, MIN_CRUISE_MPS), limits.max_speed_mps)
    flying = is_flying(start.heading, start.speed)
    start_radius = START_RADIUS_FACTOR * limits.turn_radius_m(start.speed) if flying else 0.0
    clearance = TRAJECTORY_CLEARANCE_FACTOR * scenario.planner.safety_margin_m
    if start.lead:
        # a lead-in flies exact lines and arcs close to a zone it could not avoid
        clearance = min(clearance, LEAD_CLEARANCE_M)
    if len(strike) and not start.escape_from:
        # a drone already closer to a zone than the clearance keeps most of what it has
        here = float((np.hypot(*(strike[:, :2] - start.xy).T) - strike[:, 2]).min())
        if 0.0 < here < clearance:
            clearance = START_CLEARANCE_SHARE * here
    built = build_path(waypoints, start.heading if flying else None, start_radius,
                       limits.turn_radius_m(cruise), strike, scenario.bounds, max_length_m,
                       clearance, start.escape_from,
                       MIN_RADIUS_M if start.stop_first else start.first_radius_m)
    if built.path is None:
        code = FAIL_PATH_LENGTH if 'L_max' in built.reason else FAIL_TRAJECTORY
        raise FlightFailure(code, f'{name}: no safe path: {built.reason}')
    stop_at = None
    if start.stop_first:            # it brakes to a stop before its first corner
        arcs = np.nonzero(built.path.corner >= 1)[0]
        stop_at = float(built.path.p0[arcs[0]]) if len(arcs) else None
    try:
        plan = fastest(built.path, limits, start.speed, stop_at_m=stop_at)
    except ProfileError as err:
        raise FlightFailure(FAIL_TRAJECTORY, f'{name}: {err}') from None
    assert built.check is not None  # a built path comes with its check
    return plan, built.check.min_clearance_m, built.repairs


def fly(scenario: Scenario, names: Sequence[str], waypoints: Sequence[np.ndarray],
        starts: Sequence[FlightStart], horizon: float, strike: np.ndarray,
        fixed: Sequence[Tuple[str, Curve]] = (),
        cancelled: Optional[Callable[[], bool]] = None) -> Flights:
    """
    Return the timed flights of drones ``names`` along their node polylines.

    ``starts`` give each drone's state now; ``horizon`` [s] is the wished
    common arrival; ``strike`` the strike zones ``(k, 3)`` at their real
    radii [m]; ``fixed`` named curves other drones fly (kept plans, other
    formations) that every flight keeps ``d_min`` from. Raises
    :class:`FlightFailure` with the code and reason when no safe flight
    exists, or with ``timeout`` once ``cancelled()`` returns True (checked
    before every drone's path and at every round of time coordination).
    """
    limits = Limits.of(scenario)
    relax = scenario.planner.relax
    plans, clearances, repairs = [], [], 0
    for name, path, start in zip(names, waypoints, starts):
        if cancelled is not None and cancelled():
            raise FlightFailure(FAIL_TIMEOUT, f'{CUT_SHORT} in the flights stage')
        plan, clearance, fixes = _speed_plan(scenario, name, path, start, horizon, strike,
                                             limits, scenario.max_path_length_m)
        plans.append(plan)
        clearances.append(clearance)
        repairs += fixes
    out = Flights([], [p.path.total_length for p in plans], repairs=repairs)
    needed = max((p.fastest_s for p in plans), default=0.0)
    if needed > MAX_FLIGHT_S:
        slowest = names[int(np.argmax([p.fastest_s for p in plans]))]
        raise FlightFailure(FAIL_HORIZON, f'{slowest}: needs {needed:.3g} s at max_speed_mps='
                            f'{limits.max_speed_mps:g} m/s, more than the {MAX_FLIGHT_S:g} s a '
                            f'flight may take')
    arrival = horizon
    if needed > horizon + 1e-9:
        slowest = names[int(np.argmax([p.fastest_s for p in plans]))]
        if RELAX_ARRIVAL not in relax:
            raise FlightFailure(FAIL_HORIZON, f'{slowest}: needs {needed:.1f} s at '
                                f'max_speed_mps={limits.max_speed_mps:g} m/s, more than the '
                                f'horizon {horizon:.1f} s (strict horizon)')
        arrival = needed
        out.relaxed.append(RELAX_ARRIVAL)
        out.warnings.append(f'the formation arrives at {needed:.1f} s, after the horizon '
                            f'{horizon:.1f} s: {slowest} needs that long at max_speed_mps='
                            f'{limits.max_speed_mps:g} m/s')
    at_rest = [s.speed <= 0.0 for s in starts]
    fixed_curves = [c for _, c in fixed]
    fixed_names = [n for n, _ in fixed]
    outcome = None
    for earliest, latest in _timing_windows(arrival, relax):
        timings = [cruising(p, arrival) for p in plans]
        outcome = coordinate(timings, names, scenario.min_separation_m,
                             PAIR_DT_S, latest, limits.max_accel_mps2,
                             fixed_curves, fixed_names, at_rest, earliest_s=earliest,
                             cancelled=cancelled)
        if outcome.ok or outcome.cut:
            break
    assert outcome is not None  # _timing_windows gives at least one window
    if outcome.cut:
        raise FlightFailure(FAIL_TIMEOUT, f'{CUT_SHORT} during time coordination')
    if not outcome.ok:
        raise FlightFailure(FAIL_SEPARATION, outcome.reason)
    if earliest < (1.0 - FORMATION_SPREAD) * arrival - 1e-9:
        out.relaxed.append(RELAX_TIMING)
        out.warnings.append('drones arrive at different times: the common arrival was given '
                            'up to keep d_min')
    if latest > arrival + 1e-9:
        if RELAX_ARRIVAL not in out.relaxed:
            out.relaxed.append(RELAX_ARRIVAL)
        out.warnings.append(f'drones may arrive up to {latest:.1f} s, after the common arrival '
                            f'{arrival:.1f} s, to keep d_min')
    out.curves = outcome.curves
    out.retiming_iterations = outcome.iterations
    out.min_separation_m = outcome.min_separation_m
    out.min_strike_clearance_m = min(clearances, default=float('inf'))
    out.arrival_s = arrival
    return out


def _timing_windows(arrival: float, relax: Sequence[str]) -> List[Tuple[float, float]]:
    """Return the ``(earliest, latest)`` arrivals [s] time coordination tries, in order."""
    windows = [((1.0 - FORMATION_SPREAD) * arrival, arrival)]
    for item in relax:
        if item == RELAX_TIMING:
            windows.append((0.0, windows[-1][1]))
        elif item == RELAX_ARRIVAL:
            low = windows[-1][0]
            windows += [(low, factor * arrival) for factor in LATE_FACTORS]
    return windows


def drone_plans(scenario: Scenario, names: Sequence[str], flights: Flights,
                waypoints: Sequence[np.ndarray], detection: np.ndarray,
                routes: Mapping[int, float], escape_m: Sequence[float],
                caught_in: Sequence[Tuple[str, ...]],
                unavoidable: Sequence[Tuple[str, ...]]) -> List[DronePlan]:
    """Return the per-drone plans with length, exposure and cost."""
    out = []
    for i, (name, curve, path) in enumerate(zip(names, flights.curves, waypoints)):
        exposure = 0.0
        if len(detection):
            _, xy = curve.sample(max(scenario.planner.check_dt_s, curve.arrival_s / 50000.0))
            exposure = exposure_length(xy, detection)
        length = flights.paths_m[i]
        cost = scenario.eta * length + (1.0 - scenario.eta) * exposure
        out.append(DronePlan(id=name, waypoints=path, trajectory=curve, length_m=length,
                             exposure_m=exposure, cost=cost, route_length_m=routes.get(i),
                             crosses_detection=exposure > 0.0, escape_m=escape_m[i],
                             caught_in=tuple(caught_in[i]),
                             unavoidable=tuple(unavoidable[i])))
    return out
