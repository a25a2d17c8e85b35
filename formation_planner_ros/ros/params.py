"""
Parameters of the replanner node: the table, validation, settings, scenario.

Pure helpers (no node state). :data:`PARAMETERS` is the one table of every
parameter (name, default, type, range, unit, description, read-only): the
node's declarations and descriptors (:func:`declare_replanner_parameters`),
the range checks of :func:`settings_from_values` and the documentation
(:func:`parameter_table_markdown`) all come from it.
:func:`settings_from_values` checks a full set of values and returns
:class:`ReplannerSettings` (one field per row of the table) or raises
:class:`ParameterError` naming every problem; :func:`scenario_from_settings`
turns settings plus the current threats, starts and goals into a core
:class:`~formation_planner_ros.core.model.Scenario`.
"""

import array
from dataclasses import dataclass
import math
import re
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

from formation_planner_ros.core.model import (
    ACCEL_LIMIT_MPS2, Bounds, Drone, MAX_ACCEL_MPS2, MAX_FLIGHT_S, MAX_SPEED_MPS, METHOD_GUIDED,
    METHODS, PlannerConfig, RELAX_ARRIVAL, RELAXATIONS, Scenario, SPEED_LIMIT_MPS, Threat)
from formation_planner_ros.core.placement import placement_problems
from formation_planner_ros.core.planner import MAX_THREATS
from formation_planner_ros.ros.conversions import COORDINATE_LIMIT_M
from formation_planner_ros.ros.parameter_table import (
    declare_parameter_table, markdown_table, ParameterSpec, Type)
from rclpy.node import Node
from rclpy.parameter import Parameter

Point = Tuple[float, float]

MISSION_FIRST_MOTION, MISSION_FIRST_PLAN, MISSION_SERVICE = 'first_motion', 'first_plan', \
    'service'
MISSION_CLOCKS = (MISSION_FIRST_MOTION, MISSION_FIRST_PLAN, MISSION_SERVICE)
POSE_INPUT_POSE, POSE_INPUT_ODOMETRY = 'pose', 'odometry'
POSE_INPUTS = (POSE_INPUT_POSE, POSE_INPUT_ODOMETRY)

_NAME_RE = re.compile(r'[A-Za-z][A-Za-z0-9_]*')
_TOPIC_RE = re.compile(r'/?[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*')
_BIG = 1.0e7
#: Array parameter values: rclpy gives ``array.array`` for number arrays.
_ARRAY_TYPES = (list, tuple, array.array)


class ParameterError(ValueError):
    """Invalid replanner parameters; the message names each bad parameter and why."""


_P = ParameterSpec
#: Every replanner parameter, in the order of :class:`ReplannerSettings`.
PARAMETERS: Tuple[ParameterSpec, ...] = (
    _P('drones', ['uav1', 'uav2', 'uav3', 'uav4'], Type.STRING_ARRAY,
       'Names of the drones; topics are <drone>/pose (or <drone>/odom), <drone>/goal, '
       '<drone>/planned_path, relative to the node namespace (-r __ns:=/alpha gives '
       '/alpha/uav1/pose).',
       read_only=True),
    _P('starts', None, Type.DOUBLE_ARRAY,
       "Start positions x, y per drone, used until each drone's first pose arrives; "
       'empty = wait for the poses.', 'm'),
    _P('goals', None, Type.DOUBLE_ARRAY,
       'Goal positions x, y per drone; empty = wait for <drone>/goal. A <drone>/goal '
       "message overrides its drone's entry.", 'm'),
    _P('frame_id', 'map', Type.STRING, 'Planning frame of every topic.', read_only=True),
    _P('horizon_s', 150.0, Type.DOUBLE,
       'Mission time T to reach the goals, counted from the mission start (mission_clock); '
       'a target: when the dynamic limits need longer, the drones arrive later and the plan '
       'says so (unless strict_horizon).', 's', 0.0, MAX_FLIGHT_S, low_open=True),
    _P('min_horizon_s', 10.0, Type.DOUBLE, 'Shortest horizon of a replan late in the mission.',
       's', 0.0, MAX_FLIGHT_S, low_open=True),
    _P('min_separation_m', 10.0, Type.DOUBLE, 'Minimum distance d_min between any two drones.',
       'm', 0.0, _BIG, low_open=True),
    _P('max_turn_rad', math.pi / 3.0, Type.DOUBLE,
       'Heading change allowed per path node theta_r.', 'rad', 0.0, math.pi, low_open=True),
    _P('max_path_length_m', 0.0, Type.DOUBLE,
       'Longest allowed path L_max per drone; 0 = no limit.', 'm', 0.0, _BIG),
    _P('eta', 1.0, Type.DOUBLE, 'Weight of length against detection exposure in the cost.',
       '', 0.0, 1.0),
    _P('seed', 0, Type.INTEGER, "Seed of the planner's random step lengths.", '',
       0, 2 ** 31 - 1),
    _P('path_dt', 0.5, Type.DOUBLE, 'Time between the poses of a published path.', 's',
       0.0, 60.0, low_open=True),
    _P('bounds', None, Type.DOUBLE_ARRAY,
       'Flight area xmin, ymin, xmax, ymax; empty = unbounded.', 'm'),
    _P('method', METHOD_GUIDED, Type.STRING, f'Planning method, one of {", ".join(METHODS)}.'),
    _P('safety_margin_m', 5.0, Type.DOUBLE,
       'Inflation of every threat radius while choosing directions.', 'm', 0.0, _BIG),
    _P('initial_threats_wait_s', 2.0, Type.DOUBLE,
       'How long the first plan waits for the threat set (the latched threats message) '
       'after the start (steady time).', 's', 0.0, 60.0),
    _P('replan_period_s', 0.1, Type.DOUBLE,
       'Shortest time between two replans (node clock, simulated with use_sim_time): a '
       'threat set or goal is planned at once when the last replan is this old, other '
       'events within a period coalesce into one replan, handed over as the period ends '
       '(the timer ticks only while a replan waits).', 's', 0.001, 60.0, read_only=True),
    _P('max_threats', 200, Type.INTEGER,
       'Largest threat set accepted from threats (at most what the planner accepts): a '
       'MarkerArray that would exceed it is rejected whole (the threat set is kept).', '',
       1, MAX_THREATS),
    _P('plan_timeout_s', 2.0, Type.DOUBLE,
       "Planning time budget of one replan (the core's time_budget_s): past it the replan "
       'fails with timeout and the last safe plan stays.', 's', 0.001, 60.0),
    _P('watchdog_timeout_s', 5.0, Type.DOUBLE,
       'A replan still running after this long (steady time) is declared hung: reported, '
       'abandoned (its result is never published) and planning goes on in a new worker. '
       'Must exceed plan_timeout_s.', 's', 0.01, 600.0),
    _P('pose_timeout_s', 2.0, Type.DOUBLE,
       'A drone whose last pose is older than this (steady time) is reported stale and '
       'planned from that last pose; 0 = never stale.', 's', 0.0, 3600.0),
    _P('retry_period_s', 1.0, Type.DOUBLE,
       'After a planner fault (exception, hang, refused plan) or a timeout, and while the '
       'last plan holds drones short of their goals, the same state is planned again this '
       'much later (steady time).', 's', 0.01, 3600.0),
    _P('max_speed_mps', MAX_SPEED_MPS, Type.DOUBLE,
       'Top speed of the drones: every published path keeps it.', 'm/s', 0.0, SPEED_LIMIT_MPS,
       low_open=True),
    _P('max_accel_mps2', MAX_ACCEL_MPS2, Type.DOUBLE,
       'Largest acceleration of the drones, turns included: every published path keeps it.',
       'm/s^2', 0.0, ACCEL_LIMIT_MPS2, low_open=True),
    _P('min_speed_mps', 0.0, Type.DOUBLE,
       'Least flying speed (fixed-wing drones); 0 for drones that hover.', 'm/s', 0.0, 1000.0),
    _P('strict_horizon', False, Type.BOOL,
       'True: a horizon too short at max_speed_mps is a planning failure instead of a late '
       'arrival.'),
    _P('relax', list(RELAXATIONS), Type.STRING_ARRAY,
       'What a replan may give up, in this order, when the full plan fails: '
       f'{", ".join(RELAXATIONS)} (strike zones and d_min never).'),
    _P('handover_latency_s', 0.3, Type.DOUBLE,
       'Least time (wall clock) from the start of a replan to the handover instant it '
       'plans from; 1.5 x the slowest of the recent replans when longer (the urgent reflex '
       'before the full replan hands over about 0.1 s after it starts, earlier if it can; '
       'the ladder after a failed full replan hands over later, never before the full one '
       'would have: a reflex about 0.2 s after it starts, then the quick ladder 0.15 s after '
       'it starts, or by its own recent latencies when it has to start again; '
       'docs/CLOSED_LOOP.md). With '
       'simulated time it is scaled by how fast the node clock runs.', 's', 0.0, 60.0),
    _P('tracking_tolerance_m', 10.0, Type.DOUBLE,
       'A drone farther than this from its committed path is replanned from its measured '
       'pose instead of from the path.', 'm', 0.0, _BIG, low_open=True),
    _P('mission_clock', MISSION_FIRST_MOTION, Type.STRING,
       f'What starts the mission clock that horizon_s counts from: one of '
       f'{", ".join(MISSION_CLOCKS)} (first_motion: a pose moves; service: ~/start).'),
    _P('pose_input', POSE_INPUT_POSE, Type.STRING,
       f'Pose input per drone, one of {", ".join(POSE_INPUTS)}: <drone>/pose '
       '(geometry_msgs/PoseStamped, speed estimated from successive poses) or <drone>/odom '
       '(nav_msgs/Odometry, speed from its twist).', read_only=True),
    _P('altitude_m', 0.0, Type.DOUBLE,
       'Flight altitude z of every pose of the published paths (REP 103: z up in frame_id), '
       'unless altitudes_m is given; planning itself is planar.', 'm',
       -COORDINATE_LIMIT_M, COORDINATE_LIMIT_M),
    _P('altitudes_m', None, Type.DOUBLE_ARRAY,
       'Flight altitude z per drone, in the order of drones; empty = altitude_m for all.',
       'm'),
    _P('other_paths', None, Type.STRING_ARRAY,
       'Path topics of the drones of other formations, each the namespace of the formation, '
       'the drone and planned_path (for example /bravo/uav1/planned_path; relative names '
       'resolve in the node namespace): '
       'their published paths are moving obstacles this formation keeps min_separation_m '
       'from, when it yields to their formation (see priority). Empty = none.',
       read_only=True),
    _P('priority', 0, Type.INTEGER,
       'Rank of this formation among formations that deconflict: lower number = higher '
       'priority. Published latched on formation_priority (std_msgs/Int32, in the node '
       'namespace). A formation yields to (plans around) another whose priority is higher, '
       'or equal with a namespace that sorts first, or not known.', '', 0, 2 ** 31 - 1),
    _P('autostart', True, Type.BOOL,
       'Configure and activate the lifecycle node at start; false: it waits, unconfigured, '
       'for the lifecycle services (~/change_state).', read_only=True),
)

PARAMETER_NAMES = tuple(spec.name for spec in PARAMETERS)
#: Number parameters that are not floats in the settings.
_NOT_FLOAT = ('seed', 'max_threats', 'max_path_length_m', 'priority')
_NUMBERS = tuple(spec for spec in PARAMETERS if spec.value_type in (Type.DOUBLE, Type.INTEGER))


def declare_replanner_parameters(node: Node) -> None:
    """Declare every replanner parameter on ``node`` (defaults, descriptors with ranges)."""
    declare_parameter_table(node, PARAMETERS)


def parameter_table_markdown() -> str:
    """Return the replanner's parameters as a Markdown table (name, default, unit, range)."""
    return markdown_table(PARAMETERS)


@dataclass(frozen=True)
class ReplannerSettings:
    """Validated replanner parameters, one field per row of :data:`PARAMETERS`."""

    drones: Tuple[str, ...]
    starts: Optional[Tuple[Point, ...]]        # [m]; None = wait for the poses
    goals: Optional[Tuple[Point, ...]]         # [m]; None = wait for the goal topics
    frame_id: str
    horizon_s: float
    min_horizon_s: float
    min_separation_m: float
    max_turn_rad: float
    max_path_length_m: Optional[float]         # [m]; None = no limit
    eta: float
    seed: int
    path_dt: float
    bounds: Optional[Bounds]
    method: str
    safety_margin_m: float
    initial_threats_wait_s: float
    replan_period_s: float
    max_threats: int
    plan_timeout_s: float
    watchdog_timeout_s: float
    pose_timeout_s: float
    retry_period_s: float
    max_speed_mps: float = MAX_SPEED_MPS
    max_accel_mps2: float = MAX_ACCEL_MPS2
    min_speed_mps: float = 0.0
    strict_horizon: bool = False
    relax: Tuple[str, ...] = RELAXATIONS
    handover_latency_s: float = 0.3
    tracking_tolerance_m: float = 10.0
    mission_clock: str = MISSION_FIRST_MOTION
    pose_input: str = POSE_INPUT_POSE
    altitude_m: float = 0.0
    altitudes_m: Optional[Tuple[float, ...]] = None   # [m]; None = altitude_m for all
    other_paths: Tuple[str, ...] = ()
    priority: int = 0
    autostart: bool = True

    def start_of(self, drone: str) -> Optional[Point]:
        """Return the start parameter of ``drone`` [m], ``None`` when not given."""
        return None if self.starts is None else self.starts[self.drones.index(drone)]

    def goal_of(self, drone: str) -> Optional[Point]:
        """Return the goal parameter of ``drone`` [m], ``None`` when not given."""
        return None if self.goals is None else self.goals[self.drones.index(drone)]

    def altitude_of(self, drone: str) -> float:
        """Return the flight altitude [m] of ``drone`` (z of its path poses)."""
        if self.altitudes_m is None:
            return self.altitude_m
        return self.altitudes_m[self.drones.index(drone)]


def _numbers(name: str, values: Any, problems: List[str]) -> Optional[List[float]]:
    """Return an array parameter as a list of numbers; None (and a problem) if it is not."""
    if values is None:
        return []
    if not isinstance(values, _ARRAY_TYPES) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        problems.append(f'{name}={values!r} must be an array of numbers')
        return None
    return [float(v) for v in values]


def _points(name: str, values: Optional[Sequence[float]], n: int,
            problems: List[str]) -> Optional[Tuple[Point, ...]]:
    values = _numbers(name, values, problems)
    if not values:
        return None
    if len(values) != 2 * n:
        problems.append(f'{name} has {len(values)} numbers, expected 2 per drone '
                        f'(x, y for {n} drones = {2 * n}) or none')
        return None
    return tuple((float(values[2 * i]), float(values[2 * i + 1])) for i in range(n))


def _check_drones(values: Mapping[str, Any], problems: List[str]) -> Tuple[str, ...]:
    raw = values['drones'] or ()
    if not isinstance(raw, _ARRAY_TYPES) or not all(isinstance(d, str) for d in raw):
        problems.append(f'drones={raw!r} must be an array of names')
        return ()
    drones = tuple(raw)
    if not drones:
        problems.append('drones is empty: name at least one drone')
    for name in drones:
        if not _NAME_RE.fullmatch(name):
            problems.append(f'drone name {name!r} is not a valid topic name (letters, digits, '
                            '_; starts with a letter)')
    if len(set(drones)) != len(drones):
        problems.append(f'drones has duplicate names: {list(drones)}')
    return drones


def _check_bounds(values: Mapping[str, Any], problems: List[str]) -> Optional[Bounds]:
    raw = _numbers('bounds', values['bounds'], problems)
    if not raw:
        return None
    if len(raw) != 4 or not all(math.isfinite(v) and abs(v) <= COORDINATE_LIMIT_M
                                for v in raw):
        problems.append(f'bounds={raw} must be 4 finite numbers xmin, ymin, xmax, ymax '
                        f'within +-{COORDINATE_LIMIT_M:g} m, or empty')
        return None
    if not (raw[0] < raw[2] and raw[1] < raw[3]):
        problems.append(f'bounds={raw} must have xmin < xmax and ymin < ymax')
        return None
    return Bounds(*(float(v) for v in raw))


def _cross_check(checked: Mapping[str, float], starts: Optional[Tuple[Point, ...]],
                 goals: Optional[Tuple[Point, ...]], drones: Sequence[str],
                 bounds: Optional[Bounds], problems: List[str]) -> None:
    """Append the problems between parameters: horizons, watchdog, starts and goals."""
    if checked['min_horizon_s'] > checked['horizon_s']:
        problems.append(f"min_horizon_s={checked['min_horizon_s']} must be <= "
                        f"horizon_s={checked['horizon_s']}")
    if not checked['watchdog_timeout_s'] > checked['plan_timeout_s']:
        problems.append(f"watchdog_timeout_s={checked['watchdog_timeout_s']} must be > "
                        f"plan_timeout_s={checked['plan_timeout_s']}")
    n = len(drones)
    problems.extend(f'{p.what}s: {p}' for p in placement_problems(
        drones, starts or [None] * n, goals or [None] * n, checked['min_separation_m'], bounds))


def settings_from_values(values: Mapping[str, Any]) -> ReplannerSettings:
    """
    Return validated settings from ``{parameter name: value}`` (all parameters).

    Raises :class:`ParameterError` listing every problem, for example
    ``'goals has 6 numbers, expected 2 per drone ...'``.
    """
    problems: List[str] = []
    missing = [name for name in PARAMETER_NAMES if name not in values]
    if missing:
        raise ParameterError(f'missing parameters: {", ".join(missing)}')
    drones = _check_drones(values, problems)
    starts = _points('starts', values['starts'], len(drones), problems)
    goals = _points('goals', values['goals'], len(drones), problems)
    frame_id = values['frame_id']
    if not isinstance(frame_id, str) or not frame_id:
        problems.append('frame_id must be a non-empty string')
    checked = {}
    for spec in _NUMBERS:
        problem = spec.problem(values[spec.name])
        if problem:
            problems.append(problem)
        checked[spec.name] = values[spec.name] if problem is None else math.nan
    method = values['method']
    if not isinstance(method, str) or method not in METHODS:
        problems.append(f'method={method!r} is unknown (expected one of {", ".join(METHODS)})')
    bounds = _check_bounds(values, problems)
    _cross_check(checked, starts, goals, drones, bounds, problems)
    choices = {name: _choice(values, name, allowed, problems) for name, allowed in
               (('mission_clock', MISSION_CLOCKS), ('pose_input', POSE_INPUTS))}
    relax = _relax(values['relax'], problems)
    flags = {name: values[name] for name in ('strict_horizon', 'autostart')}
    for name, flag in flags.items():
        if not isinstance(flag, bool):
            problems.append(f'{name}={flag!r} must be true or false')
    altitudes = _altitudes(values['altitudes_m'], len(drones), problems)
    other_paths = _topics('other_paths', values['other_paths'], problems)
    if not checked['min_speed_mps'] < checked['max_speed_mps']:
        problems.append(f"min_speed_mps={checked['min_speed_mps']} must be below "
                        f"max_speed_mps={checked['max_speed_mps']}")
    if problems:
        raise ParameterError('; '.join(problems))
    return ReplannerSettings(
        drones=drones, starts=starts, goals=goals, frame_id=frame_id, bounds=bounds,
        method=method, **{name: float(value) for name, value in checked.items()
                          if name not in _NOT_FLOAT},
        max_path_length_m=checked['max_path_length_m'] or None,
        seed=int(checked['seed']), max_threats=int(checked['max_threats']),
        priority=int(checked['priority']), relax=relax, altitudes_m=altitudes,
        other_paths=other_paths, **{name: bool(flag) for name, flag in flags.items()},
        **choices)


def _altitudes(raw: Any, n: int, problems: List[str]) -> Optional[Tuple[float, ...]]:
    """Return the per-drone altitudes [m], ``None`` when not given (and a problem if bad)."""
    values = _numbers('altitudes_m', raw, problems)
    if not values:
        return None
    if len(values) != n or not all(math.isfinite(v) and abs(v) <= COORDINATE_LIMIT_M
                                   for v in values):
        problems.append(f'altitudes_m={values} must be {n} finite numbers within '
                        f'+-{COORDINATE_LIMIT_M:g} m (one per drone), or empty')
        return None
    return tuple(values)


def _topics(name: str, raw: Any, problems: List[str]) -> Tuple[str, ...]:
    """Return an array of topic names; problems for anything else or a duplicate."""
    if raw is None:
        return ()
    if not isinstance(raw, _ARRAY_TYPES) or not all(isinstance(t, str) for t in raw):
        problems.append(f'{name}={raw!r} must be an array of topic names')
        return ()
    bad = [t for t in raw if not _TOPIC_RE.fullmatch(t)]
    if bad:
        problems.append(f'{name}: {bad} are not topic names (tokens of letters, digits and _, '
                        'each starting with a letter, separated by /)')
    if len(set(raw)) != len(raw):
        problems.append(f'{name} has duplicates: {list(raw)}')
    return tuple(raw)


def _choice(values: Mapping[str, Any], name: str, allowed: Sequence[str],
            problems: List[str]) -> str:
    value = values[name]
    if not isinstance(value, str) or value not in allowed:
        problems.append(f'{name}={value!r} is unknown (expected one of {", ".join(allowed)})')
        return allowed[0]
    return value


def _relax(raw: Any, problems: List[str]) -> Tuple[str, ...]:
    if raw is not None and not isinstance(raw, _ARRAY_TYPES):
        problems.append(f'relax={raw!r} must be an array of names')
        return RELAXATIONS
    items = list(raw or ())
    unknown = [r for r in items if r not in RELAXATIONS]
    if unknown or len(set(items)) != len(items):
        problems.append(f'relax={items!r} must name each of {", ".join(RELAXATIONS)} at most '
                        'once')
        return RELAXATIONS
    return tuple(items)


def values_with(current: Mapping[str, Any], parameters: Sequence[Parameter]) -> Dict[str, Any]:
    """Return ``current`` values updated by the parameters about to be set."""
    values = dict(current)
    for parameter in parameters:
        values[parameter.name] = parameter.value
    return values


def scenario_from_settings(settings: ReplannerSettings, starts: Mapping[str, Point],
                           goals: Mapping[str, Point], threats: Sequence[Threat],
                           name: str = 'replanner') -> Scenario:
    """
    Return the core scenario for the settings, per-drone starts/goals [m] and threats.

    ``starts`` and ``goals`` must name every drone of ``settings``; headings
    are left to the ``poses`` argument of the planner.
    """
    drones = tuple(Drone(id=d, start=tuple(starts[d]), goal=tuple(goals[d]))
                   for d in settings.drones)
    return Scenario(
        name=name, drones=drones, threats=tuple(threats),
        horizon_s=settings.horizon_s, min_separation_m=settings.min_separation_m,
        max_turn_rad=settings.max_turn_rad, frame_id=settings.frame_id,
        bounds=settings.bounds, max_path_length_m=settings.max_path_length_m,
        eta=settings.eta, max_speed_mps=settings.max_speed_mps,
        max_accel_mps2=settings.max_accel_mps2, min_speed_mps=settings.min_speed_mps,
        planner=PlannerConfig(method=settings.method, safety_margin_m=settings.safety_margin_m,
                              relax=tuple(r for r in settings.relax if not (
                                  settings.strict_horizon and r == RELAX_ARRIVAL))))
