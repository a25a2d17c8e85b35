"""
Independent audit of a plan against its scenario.

This module checks the *flown* trajectories of a plan, densely sampled,
against every constraint of the scenario. It deliberately uses none of the
planner's own modules (geometry, trajectory, verify, ...): only the value
types of :mod:`formation_planner_ros.core.model` and
:mod:`formation_planner_ros.core.result`, and numpy. Tests and benchmarks
count a plan as *verified* only when :func:`audit_plan` returns no
violation; ``plan.ok`` alone is never trusted.

Checks, per drone (samples every ``dt`` = 0.1 s of the trajectory, as
``Trajectory.sample`` gives them, taken from the dynamics check's samples
when those hold those times; or the samples of a plan JSON):

- every number finite; time stamps start at 0, strictly increase, and no
  step exceeds ``dt`` [s];
- the first sample is the drone's start (or its replan pose) and the last
  its goal, to ``tol_m`` [m], reached by the horizon ``T``; the callable
  trajectory agrees at both ends (a drone the plan names as held, its goal
  given up, ends at rest instead) and starts with its replan pose's
  velocity (its speed along its heading);
- the plan gives up only what the scenario's ``planner.relax`` allows;
- every sample, and the straight line from it to the next, strictly
  outside every strike zone (distance > radius; the flown curve keeps
  within ``a_max dt^2 / 8`` of that line, 6 mm at 5 m/s^2; a zone that no
  box of ``ZONE_WINDOW`` samples, and the next one, reaches cannot hold one,
  exact in floating point too: the box's distance is taken in a form that
  grows with its coordinates, against the radius with a margin of the
  rounding);
- every sample inside the bounds (when the scenario has bounds);
- the sampled length <= ``L_max`` (when the scenario has one), and the
  plan's reported ``length_m`` equal to it within 1 % + 1 m;
- speed <= ``max_speed_mps``, acceleration <= ``max_accel_mps2`` (and no
  slower than ``min_speed_mps`` once flying), see :mod:`.dynamics`;

and for every pair of drones, at every time stamp of any drone and on the
straight lines between two stamps (each drone's positions linear between
its samples: their closest approach there), the distance >= ``d_min`` (a
drone that arrived holds its goal). A pair whose bounding boxes of the
positions are ``d_min`` apart in every window of ``SEPARATION_WINDOW`` time
stamps (and the next one) cannot come closer at any of them and is not
measured sample by sample (a lower bound, exact in floating point too: the
boxes are made of the positions themselves).
"""

from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

from formation_planner_ros.core.model import (
    Pose2D, RELAX_ARRIVAL, RELAX_BOUNDS, RELAX_GOAL, RELAX_LENGTH, Scenario, STRIKE)
from formation_planner_ros.core.result import Plan
from formation_planner_ros.safety.dynamics import (
    check_dynamics, check_sampled_speed, dynamic_samples, Kinematics, VELOCITY_TOL_MPS)
import numpy as np

AUDIT_DT_S = 0.1
TOL_M = 1e-6
LENGTH_REL_TOL = 0.01
_TIME_TOL_S = 1e-9
#: Time stamps per window of the separation check's bounding boxes.
SEPARATION_WINDOW = 16
#: Samples per window of the strike-zone check's bounding boxes.
ZONE_WINDOW = 32
#: A window's box reaches a zone when its distance is at most the radius times this.
ZONE_REACH_MARGIN = 1.0 + 1e-15
#: A trajectory may start this far [m/s] from the drone's velocity (rounding).
START_VELOCITY_TOL_MPS = 1e-3
#: Trajectories that arrive later than this [s] are not sampled (a violation): 23 days,
#: more than any flight across the coordinate limit (1e7 m) takes at 25 m/s.
MAX_ARRIVAL_S = 2e6


@dataclass(frozen=True)
class SampledPath:
    """
    One drone's trajectory as samples: times ``t`` [s], positions ``xy`` [m].

    ``ends_xy`` holds the positions the callable trajectory gives at
    ``t = 0`` and at arrival (``None`` when there is no callable, e.g. a
    plan read from JSON).
    """

    drone_id: str
    t: np.ndarray
    xy: np.ndarray
    ends_xy: Optional[np.ndarray] = None
    reported_length_m: Optional[float] = None
    curve: Optional[Any] = None
    kinematics: Optional[Kinematics] = None


def audit_plan(plan: Union[Plan, Mapping], scenario: Scenario,
               poses: Optional[Mapping[str, Pose2D]] = None,
               dt: float = AUDIT_DT_S, tol_m: float = TOL_M,
               horizon_s: Optional[float] = None) -> List[str]:
    """
    Return every constraint violation of ``plan`` (empty list = pass).

    ``plan`` is a :class:`Plan` (its trajectories are sampled every ``dt``
    [s]) or a plan JSON dict (its samples are used as written). ``poses``
    are the replan poses the plan started from (default: the drones'
    starts) and ``horizon_s`` the time it had to reach the goals [s]
    (default: the scenario's ``T``). A plan that is not ``ok`` is itself a
    violation. What the plan says it gave up (``plan.relaxed``: the arrival
    by ``T``, ``L_max``, the bounds; the goal of the drones it names as
    ``held``) is not checked, when the scenario's ``planner.relax`` lets it
    give that up (anything else it claims is a violation); strike zones,
    ``d_min`` and the dynamic limits always are.
    """
    horizon = scenario.horizon_s if horizon_s is None else float(horizon_s)
    if not isinstance(plan, (Plan, Mapping)):
        return [f'the plan is a {type(plan).__name__}, not a Plan or a plan JSON object']
    relaxed, malformed = _names(plan, 'relaxed')
    # a plan that gave up the goal names the drones that hold short of it
    held_ids, malformed_held = _names(plan, 'held')
    status, failure, paths, unreadable = _paths_of(plan, dt)
    if status != 'ok':
        return ['plan status is %r: %s' % (status, failure)]
    violations = malformed + malformed_held + unreadable + _check_drone_set(paths, scenario)
    violations += _check_given_up(relaxed, held_ids, scenario)
    # only what it may give up is given up
    relaxed &= set(scenario.planner.relax) | {RELAX_GOAL}
    by_id = {p.drone_id: p for p in paths}
    starts = _start_points(scenario, poses)
    sound = []
    for drone in scenario.drones:
        path = by_id.get(drone.id)
        if path is None:
            continue
        problems = _check_numbers_and_time(path, dt)
        violations.extend(problems)
        if problems:
            continue
        sound.append(path)
        held = RELAX_GOAL in relaxed and path.drone_id in held_ids
        violations.extend(_check_ends(path, starts[drone.id], None if held else drone.goal,
                                      tol_m))
        violations.extend(_check_start_velocity(path, (poses or {}).get(drone.id)))
        if held:
            violations.extend(_check_holds(path, scenario.max_accel_mps2))
        if RELAX_ARRIVAL not in relaxed and not held:
            violations.extend(_check_arrival(path, horizon))
        violations.extend(_check_strike_zones(path, scenario))
        if RELAX_BOUNDS not in relaxed:
            violations.extend(_check_bounds(path, scenario))
        length = sampled_length_m(path.xy)
        if RELAX_LENGTH not in relaxed:
            violations.extend(_check_length(path, length, scenario))
        violations.extend(_check_reported_length(path, length))
        if path.curve is not None:
            violations.extend(check_dynamics(path.drone_id, path.curve, scenario.max_speed_mps,
                                             scenario.max_accel_mps2, scenario.min_speed_mps,
                                             path.kinematics))
        else:
            violations.extend(check_sampled_speed(path.drone_id, path.t, path.xy,
                                                  scenario.max_speed_mps))
    violations.extend(_check_separation(sound, scenario.min_separation_m))
    return violations


def sampled_length_m(xy: np.ndarray) -> float:
    """Return the length [m] of the polyline through the samples ``xy``."""
    if len(xy) < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))


def min_pairwise_distance_m(paths: Sequence[SampledPath]) -> float:
    """Return the least distance [m] between any two drones at any common time stamp."""
    if len(paths) < 2:
        return float('inf')
    times = np.unique(np.concatenate([p.t for p in paths]))
    pos = np.stack([_position_at(p, times) for p in paths])
    best = float('inf')
    for i in range(len(paths)):
        d = np.linalg.norm(pos[i + 1:] - pos[i], axis=2)
        if d.size:
            best = min(best, float(d.min()))
    return best


def _names(plan: Union[Plan, Mapping], key: str) -> Tuple[set, List[str]]:
    """Return the names a plan lists under ``key`` (relaxed, held), and what is malformed."""
    value = getattr(plan, key) if isinstance(plan, Plan) else plan.get(key) or ()
    if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        return set(value), []
    return set(), [f'plan {key!r} is {value!r}, not a list of names']


def _paths_of(plan, dt: float) -> Tuple[str, Optional[str], List[SampledPath], List[str]]:
    """
    Return ``(status, failure, sampled paths, violations)`` of a Plan or a plan JSON dict.

    The violations name the drones whose trajectories cannot be sampled or
    read (they have no sampled path).
    """
    if isinstance(plan, Plan):
        paths, unreadable = [], []
        for d in plan.drones:
            try:
                paths.append(_sampled_curve(d, dt))
            except (ValueError, TypeError, IndexError) as err:
                unreadable.append(f'{d.id}: its trajectory cannot be sampled: {err}')
        return plan.status, plan.failure, paths, unreadable
    drones = plan.get('drones')
    if not isinstance(drones, list):
        return plan.get('status'), plan.get('failure'), [], [
            f'plan "drones" is {drones!r}, not a list']
    paths, unreadable = [], []
    for i, d in enumerate(drones):
        try:
            paths.append(_sampled_json(d))
        except (ValueError, TypeError, OverflowError) as err:
            name = d.get('id') if isinstance(d, Mapping) else f'drones[{i}]'
            unreadable.append(f'{name}: malformed trajectory: {err}')
    return plan.get('status'), plan.get('failure'), paths, unreadable


def _sampled_curve(d, dt: float) -> SampledPath:
    """Return a DronePlan's trajectory sampled; ValueError when it cannot be."""
    curve = d.trajectory
    arrival = float(curve.arrival_s)
    if not 0.0 <= arrival <= MAX_ARRIVAL_S:
        raise ValueError(f'arrives at t = {arrival!r} s (0 to {MAX_ARRIVAL_S:g} s audited)')
    kinematics = dynamic_samples(curve)
    if not all(np.shape(a) == (len(kinematics[0]), 2) for a in kinematics[1:]):
        raise ValueError('its kinematics are not one (x, y) per sample time')
    t = _sample_times(arrival, dt)
    xy = _positions(curve, kinematics, t)
    ends = kinematics[1][[0, -1]]
    xy[0], xy[-1] = curve.start_xy, curve.end_xy
    return SampledPath(d.id, t, xy, ends, d.length_m, curve, kinematics)


def _sampled_json(d) -> SampledPath:
    """Return the samples of a plan JSON drone; ValueError or TypeError when malformed."""
    if not isinstance(d, Mapping):
        raise ValueError(f'{d!r} is not a drone object')
    traj = d.get('trajectory', {})
    if not isinstance(traj, Mapping):
        raise ValueError(f'"trajectory" is {traj!r}, not an object')
    t, x, y = (np.asarray(traj.get(k, []), dtype=float) for k in ('t', 'x', 'y'))
    if not t.ndim == x.ndim == y.ndim == 1:
        raise ValueError('"t", "x" and "y" must be lists of numbers')
    xy = np.column_stack([x, y]) if len(x) == len(y) else np.zeros((0, 2))
    if len(xy) != len(t):
        xy = np.full((len(t), 2), np.nan)
    length = d.get('length_m')
    return SampledPath(str(d.get('id')), t, xy,
                       reported_length_m=None if length is None else float(length))


def _sample_times(end_s: float, dt: float) -> np.ndarray:
    """
    Return the audit's sample times ``0, dt, 2 dt, ...`` [s], ending exactly at ``end_s``.

    The times of ``Trajectory.sample``, written out here: the audit uses
    none of the planner's modules.
    """
    n = int(np.floor(end_s / dt + 1e-9))
    t = np.arange(n + 1) * dt
    if end_s - t[-1] > 1e-9:
        return np.append(t, end_s)
    t[-1] = end_s
    return t


def _positions(curve, kinematics: Kinematics, t: np.ndarray) -> np.ndarray:
    """
    Return ``curve``'s positions [m] at ``t`` [s], from ``kinematics`` when it has them all.

    The 0.1 s grid is part of the dynamics check's 0.05 s one, bit for bit:
    one evaluation of the curve serves both.
    """
    t_k, xy_k = kinematics[0], kinematics[1]
    k = np.minimum(np.searchsorted(t_k, t), len(t_k) - 1)
    if np.array_equal(t_k[k], t):
        return xy_k[k]
    return np.array(curve(t), dtype=float)


def _start_points(scenario: Scenario,
                  poses: Optional[Mapping[str, Pose2D]]) -> Dict[str, np.ndarray]:
    """Return each drone's expected first position [m] (replan pose or start)."""
    starts = {}
    for d in scenario.drones:
        if poses and d.id in poses:
            starts[d.id] = np.array([poses[d.id].x, poses[d.id].y], dtype=float)
        else:
            starts[d.id] = np.asarray(d.start, dtype=float)
    return starts


def _check_drone_set(paths: Sequence[SampledPath], scenario: Scenario) -> List[str]:
    """Return violations for missing, unknown or duplicated drones."""
    ids = [p.drone_id for p in paths]
    wanted = [d.id for d in scenario.drones]
    out = ['%s: no trajectory in the plan' % i for i in wanted if i not in ids]
    out += ['%s: trajectory of a drone the scenario does not have' % i
            for i in ids if i not in wanted]
    out += ['%s: %d trajectories' % (i, ids.count(i)) for i in set(ids) if ids.count(i) > 1]
    return out


def _check_given_up(relaxed: set, held_ids: set, scenario: Scenario) -> List[str]:
    """
    Return violations for what a plan gave up that the scenario does not let it give up.

    A plan may give up what ``planner.relax`` allows, and the goal of the
    drones it names as held (a replan's drones that stop short and hold),
    which must be drones of the scenario; nothing else.
    """
    allowed = set(scenario.planner.relax) | {RELAX_GOAL}
    may = ', '.join(scenario.planner.relax) or 'nothing'
    out = [f'plan gave up {item!r}, which the scenario does not allow (planner.relax: {may})'
           for item in sorted(relaxed - allowed)]
    ids = {d.id for d in scenario.drones}
    out += [f'plan names {name!r} as held, a drone the scenario does not have'
            for name in sorted(held_ids - ids)]
    return out


def _check_start_velocity(path: SampledPath, pose: Optional[Pose2D]) -> List[str]:
    """
    Return a violation when a trajectory does not start with the drone's velocity.

    That of its replan ``pose`` (speed along its heading; no speed: at rest),
    to ``START_VELOCITY_TOL_MPS``; not checked without a pose (a fresh plan),
    for a pose with a speed but no heading, nor for samples alone (a plan JSON).
    """
    if pose is None or path.kinematics is None or not len(path.kinematics[2]):
        return []
    speed = pose.speed_mps or 0.0
    if speed and pose.heading_rad is None:
        return []
    heading = pose.heading_rad or 0.0
    expected = speed * np.array([np.cos(heading), np.sin(heading)])
    jump = float(np.hypot(*(path.kinematics[2][0] - expected)))
    if not jump <= START_VELOCITY_TOL_MPS:
        return [f"{path.drone_id}: starts with a velocity {jump:.3g} m/s off the drone's "
                f'({speed:.3f} m/s at heading {heading:.3f} rad)']
    return []


def _check_holds(path: SampledPath, max_accel: float) -> List[str]:
    """
    Return a violation when a drone that holds short of its goal does not end at rest.

    Its curve's velocity at its last sample must be zero (``VELOCITY_TOL_MPS``);
    from samples alone (a plan JSON), the last step no longer than a stop at
    ``max_accel`` [m/s^2] covers in it.
    """
    if path.kinematics is not None:
        speed = float(np.hypot(*path.kinematics[2][-1]))
        if speed > VELOCITY_TOL_MPS:
            return [f'{path.drone_id}: holds short of its goal, but flies at {speed:.3f} m/s '
                    f'at its last sample (t = {path.t[-1]:.2f} s)']
        return []
    if len(path.t) < 2:
        return []
    step = float(np.hypot(*(path.xy[-1] - path.xy[-2])))
    step_dt = float(path.t[-1] - path.t[-2])
    if step > 0.5 * max_accel * step_dt * step_dt * (1.0 + 1e-6) + TOL_M:
        return [f'{path.drone_id}: holds short of its goal, but moves {step:.3f} m in its last '
                f'{step_dt:.3g} s (more than a stop at max_accel_mps2 covers)']
    return []


def _check_numbers_and_time(path: SampledPath, dt: float) -> List[str]:
    """Return violations of finiteness and of the time stamps' order and spacing."""
    name = path.drone_id
    if len(path.t) < 1 or path.xy.shape != (len(path.t), 2):
        return ['%s: no samples, or x/y/t of different lengths' % name]
    out = []
    if not (np.all(np.isfinite(path.t)) and np.all(np.isfinite(path.xy))):
        return ['%s: trajectory holds non-finite numbers' % name]
    if path.ends_xy is not None and not np.all(np.isfinite(path.ends_xy)):
        out.append('%s: trajectory callable gives non-finite positions' % name)
    if abs(path.t[0]) > _TIME_TOL_S:
        out.append('%s: first time stamp %.6g s, not 0' % (name, path.t[0]))
    steps = np.diff(path.t)
    if np.any(steps <= 0.0):
        k = int(np.argmax(steps <= 0.0))
        out.append('%s: time stamps not increasing at sample %d (t = %.6g s)'
                   % (name, k + 1, path.t[k + 1]))
    if np.any(steps > dt + _TIME_TOL_S):
        k = int(np.argmax(steps))
        out.append('%s: time step %.6g s > %.6g s at t = %.6g s'
                   % (name, steps[k], dt, path.t[k]))
    return out


def _check_ends(path: SampledPath, start: np.ndarray, goal, tol_m: float) -> List[str]:
    """Return violations of the start and goal (``None``: held short) positions."""
    name = path.drone_id
    out = []
    err0 = float(np.linalg.norm(path.xy[0] - start))
    err1 = 0.0 if goal is None else float(np.linalg.norm(path.xy[-1] - np.asarray(goal)))
    if err0 > tol_m:
        out.append('%s: starts %.6g m from its start (%.3f, %.3f)'
                   % (name, err0, start[0], start[1]))
    if err1 > tol_m:
        out.append('%s: ends %.6g m from its goal (%.3f, %.3f)'
                   % (name, err1, goal[0], goal[1]))
    if path.ends_xy is not None:
        c0 = float(np.linalg.norm(path.ends_xy[0] - path.xy[0]))
        c1 = float(np.linalg.norm(path.ends_xy[1] - path.xy[-1]))
        if c0 > tol_m or c1 > tol_m:
            out.append('%s: trajectory callable is %.6g m / %.6g m off its first/last '
                       'sample' % (name, c0, c1))
    return out


def _check_arrival(path: SampledPath, horizon_s: float) -> List[str]:
    """Return a violation when the drone reaches its goal after the horizon ``T`` [s]."""
    if path.t[-1] > horizon_s + _TIME_TOL_S * max(1.0, horizon_s):
        return ['%s: arrives at t = %.3f s, after T = %.3f s'
                % (path.drone_id, path.t[-1], horizon_s)]
    return []


def _window_boxes(xy: np.ndarray, windows: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return the low and high corners of the boxes of samples ``xy`` in ``windows``.

    ``windows`` are the first sample of each window along the last-but-one
    axis; a window's box also holds the next window's first sample, so that
    it holds every straight line between two samples of the window.
    """
    n = xy.shape[-2]
    nxt = np.minimum(np.append(windows[1:], n - 1), n - 1)
    lo = np.minimum(np.minimum.reduceat(xy, windows, axis=-2), xy[..., nxt, :])
    hi = np.maximum(np.maximum.reduceat(xy, windows, axis=-2), xy[..., nxt, :])
    return lo, hi


def closest_on_chords(rel: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return the least distance [m] on each line between two samples of ``rel``, and where.

    ``rel`` (..., n, 2) holds a relative position at n times, linear between
    them; returns the distance (..., n - 1) on each of the n - 1 lines and
    its share (0 to 1) along the line.
    """
    if rel.shape[-2] < 2:
        return np.zeros(rel.shape[:-2] + (0,)), np.zeros(rel.shape[:-2] + (0,))
    return _closest_on_lines(rel[..., :-1, :], np.diff(rel, axis=-2))


def _closest_on_lines(a: np.ndarray, step: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return the least distance [m] of the origin to the lines from ``a`` by ``step``, and where.

    ``a`` and ``step`` (..., 2) [m] broadcast against each other; the share
    (0 to 1) along each line is that of its closest point.
    """
    length2 = step[..., 0] * step[..., 0] + step[..., 1] * step[..., 1]
    with np.errstate(invalid='ignore', divide='ignore'):
        share = np.where(length2 > 0.0, -(a[..., 0] * step[..., 0] + a[..., 1] * step[..., 1])
                         / length2, 0.0)
    share = np.minimum(np.maximum(share, 0.0), 1.0)
    closest = a + share[..., None] * step
    return np.hypot(closest[..., 0], closest[..., 1]), share


def _check_strike_zones(path: SampledPath, scenario: Scenario) -> List[str]:
    """Return one violation per strike zone that a sample, or the line to the next, enters."""
    strike = [t for t in scenario.threats if t.kind == STRIKE]
    if not strike or not len(path.xy):
        return []
    centres = np.array([t.center for t in strike], dtype=float)
    radii = np.array([t.radius for t in strike], dtype=float)
    # broad phase: a zone no window's box of samples reaches holds none of its samples,
    # nor of the lines between them
    windows = np.arange(0, len(path.xy), ZONE_WINDOW)
    lo, hi = (b[:, None] for b in _window_boxes(path.xy, windows))  # (windows, 1, 2)
    gap = np.maximum(np.maximum(lo - centres, centres - hi), 0.0)   # (windows, zones, 2)
    # sqrt(x^2 + y^2) grows with x and y in floating point too (np.hypot need not); its
    # 1.5 ulp from the exact distance and np.hypot's 1 ulp are in the margin
    reach = np.sqrt(gap[..., 0] * gap[..., 0] + gap[..., 1] * gap[..., 1]) <= \
        radii * ZONE_REACH_MARGIN                             # (windows, zones)
    near = np.nonzero(reach.any(axis=0))[0]
    if not len(near):
        return []
    centres, radii = centres[near], radii[near]
    # only the samples of the windows that reach a zone can be inside one
    rows = np.flatnonzero(np.repeat(reach.any(axis=1), ZONE_WINDOW)[:len(path.xy)])
    # each of them and the line from it to the next sample: a fast drone may cross a small
    # zone between two samples (the curve keeps within a_max dt^2 / 8 of that line)
    following = np.minimum(rows + 1, len(path.xy) - 1)
    xy, t = path.xy[rows], path.t[rows]
    d, share = _closest_on_lines(xy[:, None, :] - centres,           # (those samples,
                                 (path.xy[following] - xy)[:, None, :])  # near zones)
    t = t[:, None] + share * (path.t[following] - t)[:, None]
    inside = d <= radii                                   # (those samples, near zones)
    if not inside.any():
        return []
    out = []
    for j in np.nonzero(inside.any(axis=0))[0]:
        k = int(np.argmin(d[:, j]))
        out.append('%s: enters strike zone %s at t = %.2f s (%.3f m inside, '
                   '%d samples)' % (path.drone_id, strike[near[j]].id, t[k, j],
                                    radii[j] - d[k, j], int(inside[:, j].sum())))
    return out


def _check_bounds(path: SampledPath, scenario: Scenario) -> List[str]:
    """Return a violation when a sample leaves the scenario's bounds."""
    b = scenario.bounds
    if b is None:
        return []
    x, y = path.xy[:, 0], path.xy[:, 1]
    over = np.maximum.reduce([b.x_min - x, x - b.x_max, b.y_min - y, y - b.y_max])
    if np.any(over > TOL_M):   # rounding of coordinates on the edge itself
        k = int(np.argmax(over))
        return ['%s: leaves the bounds by %.3f m at t = %.2f s (%.3f, %.3f)'
                % (path.drone_id, over[k], path.t[k], x[k], y[k])]
    return []


def _check_length(path: SampledPath, length: float, scenario: Scenario) -> List[str]:
    """Return a violation when the sampled ``length`` [m] exceeds ``L_max``."""
    limit = scenario.max_path_length_m
    if limit is None:
        return []
    if length > limit:
        return ['%s: sampled length %.3f m > L_max %.3f m' % (path.drone_id, length, limit)]
    return []


def _check_reported_length(path: SampledPath, length: float) -> List[str]:
    """Return a violation when the plan's ``length_m`` is not the sampled ``length`` (1 %)."""
    if path.reported_length_m is None:
        return []
    if not abs(path.reported_length_m - length) <= LENGTH_REL_TOL * length + 1.0:
        return ['%s: reported length %.3f m, but the sampled trajectory is %.3f m long'
                % (path.drone_id, path.reported_length_m, length)]
    return []


def _check_separation(paths: Sequence[SampledPath], d_min: float) -> List[str]:
    """Return one violation per pair of drones closer than ``d_min`` [m]."""
    if len(paths) < 2:
        return []
    times = np.unique(np.concatenate([p.t for p in paths]))
    pos = np.stack([_position_at(p, times) for p in paths])
    windows = np.arange(0, len(times), SEPARATION_WINDOW)
    lo, hi = _window_boxes(pos, windows)                    # (drones, windows, 2)
    out = []
    for i in range(len(paths) - 1):
        # drone i against every later one whose boxes come within d_min in a window
        apart = np.maximum(np.maximum(lo[i + 1:] - hi[i], lo[i] - hi[i + 1:]), 0.0)
        gap = np.sqrt(apart[..., 0] * apart[..., 0] + apart[..., 1] * apart[..., 1])
        near = np.flatnonzero((gap < d_min).any(axis=1))
        if not len(near):
            continue
        delta = pos[i + 1 + near] - pos[i]      # the distances as np.linalg.norm's
        d = np.sqrt(delta[..., 0] * delta[..., 0] + delta[..., 1] * delta[..., 1])
        # and between two time stamps, where both fly straight: the closest approach
        line, share = closest_on_chords(delta)
        for row in np.flatnonzero((d < d_min).any(axis=1) | (line < d_min).any(axis=1)):
            k = int(np.argmin(d[row]))
            m = int(np.argmin(line[row])) if line.shape[-1] else 0
            gap, at = (d[row, k], times[k]) if not line.shape[-1] or d[row, k] <= line[row, m] \
                else (line[row, m], times[m] + share[row, m] * (times[m + 1] - times[m]))
            out.append('%s-%s: %.3f m apart at t = %.2f s (< d_min %.3f m)'
                       % (paths[i].drone_id, paths[i + 1 + near[row]].drone_id, gap, at,
                          d_min))
    return out


def _position_at(path: SampledPath, times: np.ndarray) -> np.ndarray:
    """Return positions [m] at ``times`` [s]: samples, linear between, goal after arrival."""
    x = np.interp(times, path.t, path.xy[:, 0])
    y = np.interp(times, path.t, path.xy[:, 1])
    return np.column_stack([x, y])
