"""
The safety gate: the independent audit of a plan about to be published.

A drone that starts inside a strike zone (a zone popped up over it) cannot
satisfy "never inside a strike zone": the plan records such zones per drone
(:attr:`~formation_planner_ros.core.result.DronePlan.caught_in`), they are
left out of the plain audit and checked as ways out instead: the caught
drone may be inside them only from its first sample until it first leaves,
and no drone enters them afterwards. The record itself is checked: a zone a
drone claims to start in must contain its start. A zone that popped up too
close to avoid at the drone's speed (``unavoidable``) is checked the same
way, except that the drone enters it within ``UNAVOIDABLE_ENTRY_S`` of the
start instead of starting inside: one crossing, then never again.

Drones of other formations that this formation yields to (``others``: each
one's stamped positions on the plan's clock, straight between stamps) are
checked too: every planned drone keeps ``d_min`` from each of them at every
sample time of either, and on the straight lines between (the closest
approach of two drones that both fly straight from one time to the next).
"""

import dataclasses
from typing import Dict, List, Mapping, Optional, Tuple

from formation_planner_ros.core.model import Pose2D, Scenario, STRIKE
from formation_planner_ros.core.result import Plan
from formation_planner_ros.safety.audit import AUDIT_DT_S, audit_plan, closest_on_chords
import numpy as np

#: Stamps [s] and positions [m] (n, 2) of a drone of another formation.
Samples = Tuple[np.ndarray, np.ndarray]
#: A zone a drone cannot avoid must be entered this soon after the start [s].
UNAVOIDABLE_ENTRY_S = 20.0


def safety_gate(plan: Plan, scenario: Scenario, poses: Optional[Mapping[str, Pose2D]],
                horizon_s: float,
                others: Optional[Mapping[str, Samples]] = None) -> Tuple[List[str], str]:
    """
    Return ``(violations, audit text)`` of the independent audit of an ok plan.

    ``poses`` are the replan poses the plan starts from (default: the
    scenario's starts) and ``horizon_s`` [s] the time it had to arrive.
    ``others`` maps a drone of another formation to its stamps [s] (on the
    plan's clock, 0 = the plan's start) and positions [m] (n, 2).
    The plan is safe to publish only when ``violations`` is empty.
    """
    violations, text = _gate(plan, scenario, poses, horizon_s)
    if others and plan.ok:
        violations += others_violations(plan, others, scenario.min_separation_m)
        if violations and text.startswith('passed'):
            text = 'failed'
    return violations, text


def others_violations(plan: Plan, others: Mapping[str, Samples], d_min: float) -> List[str]:
    """Return one violation per planned drone and other drone closer than ``d_min`` [m]."""
    out = []
    for drone_plan in plan.drones:
        t, xy = drone_plan.trajectory.sample(AUDIT_DT_S)
        for name in sorted(others):
            other_t, other_xy = (np.asarray(a, dtype=float) for a in others[name])
            if len(other_t) == 0:
                continue
            end = max(float(t[-1]), float(other_t[-1]))
            times = np.unique(np.concatenate([t, other_t[(other_t > 0.0) & (other_t <= end)]]))
            own = np.column_stack([np.interp(times, t, xy[:, 0]), np.interp(times, t, xy[:, 1])])
            theirs = np.column_stack([np.interp(times, other_t, other_xy[:, 0]),
                                      np.interp(times, other_t, other_xy[:, 1])])
            # at every stamp of either, and between two stamps, where both fly straight
            rel = theirs - own
            point = np.hypot(rel[:, 0], rel[:, 1])
            line, share = closest_on_chords(rel)     # one line fewer than the stamps
            k, m = int(np.argmin(point)), int(np.argmin(line)) if len(line) else 0
            gap, at = (line[m], times[m] + share[m] * (times[m + 1] - times[m])) \
                if len(line) and line[m] < point[k] else (point[k], times[k])
            if gap < d_min:
                out.append(f'{drone_plan.id}-{name} (other formation): {gap:.3f} m apart at '
                           f't = {at:.2f} s (< d_min {d_min:.3f} m)')
    return out


def _gate(plan: Plan, scenario: Scenario, poses: Optional[Mapping[str, Pose2D]],
          horizon_s: float) -> Tuple[List[str], str]:
    """Return ``(violations, audit text)`` of the plan's own audit (zones, d_min, limits)."""
    poses = poses or {}
    zones = {t.id: t for t in scenario.threats if t.kind == STRIKE}
    starts = {d.id: np.array((poses[d.id].x, poses[d.id].y) if d.id in poses else d.start,
                             dtype=float) for d in scenario.drones}
    violations: List[str] = []
    caught: Dict[str, str] = {}
    for drone_plan in plan.drones:
        for name in getattr(drone_plan, 'unavoidable', ()):
            if name in zones:
                caught[name] = drone_plan.id
            else:
                violations.append(f'{drone_plan.id} names an unknown strike zone {name}')
        for name in drone_plan.caught_in:
            zone = zones.get(name)
            start = starts.get(drone_plan.id)
            if zone is None or start is None or not (
                    np.hypot(*(start - zone.center)) < zone.radius):
                violations.append(f'{drone_plan.id} claims to start inside strike zone '
                                  f'{name}, but does not')
            else:
                caught[name] = drone_plan.id
    if not caught:
        violations += audit_plan(plan, scenario, poses=poses or None, horizon_s=horizon_s)
        return violations, 'passed' if not violations else 'failed'
    relaxed = dataclasses.replace(
        scenario, threats=tuple(t for t in scenario.threats if t.id not in caught))
    violations += audit_plan(plan, relaxed, poses=poses or None, horizon_s=horizon_s)
    for drone_plan in plan.drones:
        t, xy = drone_plan.trajectory.sample(AUDIT_DT_S)
        allowed = set(drone_plan.caught_in) | set(getattr(drone_plan, 'unavoidable', ()))
        for name in sorted(caught):
            zone = zones[name]
            inside = np.hypot(xy[:, 0] - zone.center[0], xy[:, 1] - zone.center[1]) < \
                zone.radius
            if not inside.any():
                continue
            first_in = int(np.argmax(inside))
            out_after = ~inside[first_in:]
            first_out = first_in + (int(np.argmax(out_after)) if out_after.any() else
                                    len(out_after))
            if name not in allowed:
                violations.append(f'{drone_plan.id} enters strike zone {name}')
            elif name in drone_plan.caught_in and first_in > 0:
                violations.append(f'{drone_plan.id} enters strike zone {name}')
            elif t[first_in] > UNAVOIDABLE_ENTRY_S:
                violations.append(f'{drone_plan.id} enters strike zone {name} at '
                                  f't = {t[first_in]:.1f} s, too late to be unavoidable')
            elif inside[first_out:].any():
                violations.append(f'{drone_plan.id} is inside strike zone {name} again '
                                  'after leaving it')
    return violations, (f'passed with the zones drones started in or could not avoid '
                        f'({", ".join(sorted(caught))}) checked as ways out')
