"""
Plan JSON: a planning result as strict JSON for other tools.

The format (keys kept stable; NaN and infinity are written as ``null``)::

    {"scenario", "status": "ok"|"failed", "failure", "failure_code", "seed",
     "method", "planning_time_s", "dt_s", "warnings", "relaxed", "held",
     "diagnostics": {"nodes", "qp_solves", ..., "stage_times_s": {...}},
     "drones": [{"id", "waypoints": [[x, y], ...],
                 "trajectory": {"t": [...], "x": [...], "y": [...]},
                 "arrival_s", "length_m", "exposure_m", "cost",
                 "route_length_m", "optimality_gap", "crosses_detection",
                 "caught_in"}]}

Trajectories are sampled every ``dt`` [s] from ``t = 0`` to the arrival; the
first sample is the start and the last the goal, exactly. Lengths [m],
times [s].
"""

import dataclasses
import json
import math
from typing import Any, Dict

from formation_planner_ros.core.result import DronePlan, Plan
import numpy as np

PLAN_FORMAT = 'formation_planner_ros/plan/1'


def _clean(value: Any) -> Any:
    """Return ``value`` as plain JSON data: floats finite or None, arrays as lists."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        number = float(value)
        return number if math.isfinite(number) else None
    return value


def _check_dt(dt: float) -> float:
    """Return ``dt`` [s] as a float; raise ValueError unless it is finite and > 0."""
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating)):
        raise ValueError(f'dt: must be a number of seconds, got {dt!r}')
    if not math.isfinite(dt) or dt <= 0.0:
        raise ValueError(f'dt: must be a finite number of seconds > 0, got {dt!r}')
    return float(dt)


def drone_plan_to_dict(drone: DronePlan, dt: float = 0.1) -> Dict[str, Any]:
    """Return one drone's plan as a mapping, its trajectory sampled every ``dt`` [s]."""
    t, xy = drone.trajectory.sample(_check_dt(dt))
    return _clean({
        'id': drone.id,
        'waypoints': np.asarray(drone.waypoints, dtype=float),
        'trajectory': {'t': t, 'x': xy[:, 0], 'y': xy[:, 1]},
        'arrival_s': drone.trajectory.arrival_s,
        'length_m': drone.length_m,
        'exposure_m': drone.exposure_m,
        'cost': drone.cost,
        'route_length_m': drone.route_length_m,
        'optimality_gap': drone.optimality_gap,
        'crosses_detection': drone.crosses_detection,
        'caught_in': list(drone.caught_in),
    })


def plan_to_dict(plan: Plan, dt: float = 0.1) -> Dict[str, Any]:
    """
    Return ``plan`` as a JSON-ready mapping, trajectories sampled every ``dt`` [s].

    Raises ValueError when ``dt`` is not a finite number > 0.
    """
    dt = _check_dt(dt)
    return _clean({
        'format': PLAN_FORMAT,
        'scenario': plan.scenario,
        'status': plan.status,
        'failure': plan.failure,
        'failure_code': plan.failure_code,
        'seed': plan.seed,
        'method': plan.method,
        'planning_time_s': plan.planning_time_s,
        'dt_s': dt,
        'diagnostics': dataclasses.asdict(plan.diagnostics),
        'warnings': list(plan.warnings),
        'relaxed': list(plan.relaxed),
        'held': list(plan.held),
        'drones': [drone_plan_to_dict(d, dt) for d in plan.drones],
    })


def plan_to_json(plan: Plan, dt: float = 0.1) -> str:
    """Return ``plan`` as strict JSON text (no NaN), trajectories sampled every ``dt`` [s]."""
    return json.dumps(plan_to_dict(plan, dt), allow_nan=False)


def write_plan_json(plan: Plan, path, dt: float = 0.1) -> None:
    """Write ``plan`` as a strict JSON file at ``path``, trajectories sampled every ``dt`` [s]."""
    text = plan_to_json(plan, dt)
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(text)
        stream.write('\n')


#: A plan JSON file longer than this is refused unread [characters].
MAX_PLAN_JSON_CHARS = 512 * 1024 * 1024


def read_plan_json(path) -> Dict[str, Any]:
    """
    Return the mapping stored in the plan JSON file at ``path``.

    Raises ValueError naming the file when it is not a plan JSON object.
    """
    with open(path, encoding='utf-8') as stream:
        try:
            text = stream.read(MAX_PLAN_JSON_CHARS + 1)
        except UnicodeDecodeError as exc:
            raise ValueError(f'{path}: not UTF-8 text ({exc.reason} at byte {exc.start})'
                             ) from None
    if len(text) > MAX_PLAN_JSON_CHARS:
        raise ValueError(f'{path}: longer than {MAX_PLAN_JSON_CHARS} characters')
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f'{path}: not JSON: {exc}') from None
    except RecursionError:
        raise ValueError(f'{path}: JSON nested too deeply') from None
    if not isinstance(data, dict) or 'status' not in data or 'drones' not in data:
        raise ValueError(f'{path}: not a plan JSON object (no "status" and "drones")')
    return data
