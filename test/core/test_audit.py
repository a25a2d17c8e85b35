"""
Tests of the independent audit on hand-made trajectories.

Every check of :func:`formation_planner_ros.safety.audit.audit_plan` is shown
to pass a good plan and to fail a plan built to violate exactly that check.
"""

from dataclasses import replace
import math
from typing import Tuple

from formation_planner_ros.core.curves import Curve, Spliced, Straight
from formation_planner_ros.core.model import (
    Bounds, DETECTION, Drone, Pose2D, Scenario, STRIKE, Threat)
from formation_planner_ros.core.result import DronePlan, Plan, Trajectory
from formation_planner_ros.safety.audit import (
    _check_separation, audit_plan, min_pairwise_distance_m, sampled_length_m, SampledPath)
from formation_planner_ros.safety.gate import safety_gate
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

A_START, A_GOAL = (100.0, 100.0), (900.0, 100.0)
B_START, B_GOAL = (100.0, 200.0), (900.0, 200.0)


def make_scenario(**changes) -> Scenario:
    """Return a two-drone scenario: one strike zone above, one detection zone across."""
    base = Scenario(
        name='audit-test',
        drones=(Drone('a', A_START, A_GOAL), Drone('b', B_START, B_GOAL)),
        threats=(Threat('s1', STRIKE, (500.0, 600.0), 100.0),
                 Threat('d1', DETECTION, (500.0, 150.0), 120.0)),
        min_separation_m=10.0,
        bounds=Bounds(0.0, 0.0, 1000.0, 1000.0),
        max_path_length_m=1000.0,
        horizon_s=100.0)
    return replace(base, **changes)


def make_trajectory(points, arrival_s=100.0) -> Trajectory:
    """Return a cubic spline through ``points`` at evenly spaced times up to ``arrival_s``."""
    xy = np.asarray(points, dtype=float)
    t = np.linspace(0.0, arrival_s, len(xy))
    return Trajectory(knots_t=t, knots_xy=xy, spline=CubicSpline(t, xy))


def make_plan(traj_a, traj_b, *more, status='ok') -> Plan:
    """Return an ok plan of drones a and b (then c, ...) flying ``traj_a``, ``traj_b``..."""
    drones = tuple(
        DronePlan(id=name, waypoints=traj.knots_xy, trajectory=traj,
                  length_m=sampled_length_m(traj.sample(0.1)[1]), exposure_m=0.0, cost=0.0)
        for name, traj in zip('abcdefgh', (traj_a, traj_b) + more))
    return Plan(scenario='audit-test', status=status, seed=0, planning_time_s=0.0,
                drones=drones)


def straight(start, goal, arrival_s=100.0) -> Trajectory:
    """Return a straight constant-speed trajectory from ``start`` to ``goal``."""
    return make_trajectory([start, np.add(start, goal) / 2.0, goal], arrival_s)


def good_plan() -> Plan:
    """Return the plan that satisfies every constraint of :func:`make_scenario`."""
    return make_plan(straight(A_START, A_GOAL), straight(B_START, B_GOAL))


def plan_json(plan: Plan, dt=0.1) -> dict:
    """Return ``plan`` in the plan JSON layout of the CLI."""
    drones = []
    for d in plan.drones:
        t, xy = d.trajectory.sample(dt)
        drones.append({'id': d.id, 'waypoints': d.waypoints.tolist(),
                       'trajectory': {'t': t.tolist(), 'x': xy[:, 0].tolist(),
                                      'y': xy[:, 1].tolist()},
                       'length_m': d.length_m, 'exposure_m': d.exposure_m})
    return {'scenario': plan.scenario, 'status': plan.status, 'failure': plan.failure,
            'seed': plan.seed, 'planning_time_s': plan.planning_time_s, 'drones': drones,
            'relaxed': list(plan.relaxed), 'held': list(plan.held)}


def only(violations, fragment):
    """Assert ``violations`` holds exactly one message, containing ``fragment``."""
    assert len(violations) == 1, violations
    assert fragment in violations[0], violations


def test_good_plan_passes_and_crosses_the_detection_zone():
    """A plan meeting every constraint passes, though it flies through a detection zone."""
    scenario = make_scenario()
    plan = good_plan()
    assert audit_plan(plan, scenario) == []
    assert audit_plan(plan_json(plan), scenario) == []
    t, xy = plan.drones[0].trajectory.sample(0.1)
    assert np.min(np.linalg.norm(xy - [500.0, 150.0], axis=1)) < 120.0


def test_failed_plan_is_a_violation():
    """A plan that says failed is never verified."""
    plan = replace(good_plan(), status='failed', failure='uav1: node limit', drones=())
    only(audit_plan(plan, make_scenario()), 'node limit')


def test_wrong_start_fails():
    """Starting 1 mm from the start is caught."""
    bad = straight((100.0, 100.001), A_GOAL)
    only(audit_plan(make_plan(bad, straight(B_START, B_GOAL)), make_scenario()),
         'a: starts')


def test_wrong_goal_fails():
    """Ending 1 mm from the goal is caught."""
    bad = straight(A_START, (900.001, 100.0))
    only(audit_plan(make_plan(bad, straight(B_START, B_GOAL)), make_scenario()),
         'a: ends')


def test_replan_pose_is_the_expected_start():
    """A replan from a pose must start at that pose, not at the scenario start."""
    pose = (300.0, 120.0)
    plan = make_plan(straight(pose, A_GOAL), straight(B_START, B_GOAL))
    scenario = make_scenario()
    vx, vy = plan.drones[0].trajectory.velocity(np.array([0.0]))[0]
    flying = Pose2D(*pose, math.atan2(vy, vx), math.hypot(vx, vy))
    assert audit_plan(plan, scenario, poses={'a': flying}) == []
    only(audit_plan(plan, scenario), 'a: starts')
    # and with the pose's velocity: one at rest cannot start at speed, nor one flying across
    only(audit_plan(plan, scenario, poses={'a': Pose2D(*pose)}),
         "a: starts with a velocity 6 m/s off the drone's (0.000 m/s at heading 0.000 rad)")
    across = replace(flying, heading_rad=flying.heading_rad + 0.5 * math.pi)
    only(audit_plan(plan, scenario, poses={'a': across}), 'a: starts with a velocity 8.49 m/s')


def test_arriving_after_the_horizon_fails():
    """A drone that reaches its goal after T (here 100 s) is caught; a replan's T is given."""
    late = straight(A_START, A_GOAL, arrival_s=120.0)
    plan = make_plan(late, straight(B_START, B_GOAL))
    only(audit_plan(plan, make_scenario()), 'a: arrives at t = 120.000 s, after T = 100.000 s')
    assert audit_plan(plan, make_scenario(), horizon_s=120.0) == []
    assert audit_plan(good_plan(), make_scenario(), horizon_s=99.0) != []


def test_callable_disagreeing_with_its_knots_fails():
    """A spline that does not pass through its own first knot is caught."""
    t = np.array([0.0, 50.0, 100.0])
    knots = np.array([A_START, (500.0, 100.0), A_GOAL])
    shifted = knots + [[0.0, 3.0], [0.0, 0.0], [0.0, 0.0]]
    bad = Trajectory(knots_t=t, knots_xy=knots, spline=CubicSpline(t, shifted))
    only(audit_plan(make_plan(bad, straight(B_START, B_GOAL)), make_scenario()),
         'callable')


def test_entering_a_strike_zone_fails():
    """A curve through a strike zone is caught with the zone's name."""
    bad = make_trajectory([A_START, (300.0, 300.0), (500.0, 520.0), (700.0, 300.0), A_GOAL])
    low = Drone('b', (100.0, 20.0), (900.0, 20.0))
    scenario = make_scenario(max_path_length_m=None, drones=(Drone('a', A_START, A_GOAL), low))
    only(audit_plan(make_plan(bad, straight(low.start, low.goal)), scenario),
         'strike zone s1')


def test_a_strike_zone_entry_is_told_as_the_samples_one_by_one_say():
    """Depth, time and count inside each zone: those of every sample and line to the next."""
    rng = np.random.default_rng(5)
    for _ in range(20):
        points = [A_START, *rng.uniform(150.0, 850.0, (4, 2)), A_GOAL]
        curve = make_trajectory(points)
        zones = tuple(Threat(f's{k}', STRIKE, tuple(rng.uniform(200.0, 800.0, 2)),
                             float(rng.uniform(5.0, 120.0))) for k in range(6))
        scenario = make_scenario(threats=zones, bounds=None, max_path_length_m=None,
                                 drones=(Drone('a', A_START, A_GOAL),))
        result = make_plan(curve, curve)
        result = replace(result, drones=result.drones[:1])
        told = [v for v in audit_plan(result, scenario) if 'strike zone' in v]
        t, xy = curve.sample(0.1)
        want = []
        for zone in zones:
            # the least distance on the line from each sample to the next, one by one
            d, at = [], []
            for k in range(len(xy)):
                a, b = xy[k], xy[min(k + 1, len(xy) - 1)]
                step, rel = b - a, np.asarray(zone.center) - a
                share = min(max(float(rel @ step) / float(step @ step), 0.0), 1.0) \
                    if float(step @ step) > 0.0 else 0.0
                d.append(math.dist(a + share * step, zone.center))
                at.append(t[k] + share * (t[min(k + 1, len(t) - 1)] - t[k]))
            d = np.array(d)
            if (d <= zone.radius).any():
                k = int(np.argmin(d))
                want.append('a: enters strike zone %s at t = %.2f s (%.3f m inside, %d samples)'
                            % (zone.id, at[k], zone.radius - d[k], int((d <= zone.radius).sum())))
        assert told == want


def test_touching_a_strike_zone_counts_as_entering():
    """A sample exactly on the circle (distance == radius) is a violation."""
    scenario = make_scenario(
        threats=(Threat('s2', STRIKE, (500.0, 0.0), 100.0),))
    plan = good_plan()
    t, xy = plan.drones[0].trajectory.sample(0.1)
    assert np.min(np.linalg.norm(xy - [500.0, 0.0], axis=1)) == pytest.approx(100.0)
    only(audit_plan(plan, scenario), 'strike zone s2')


def test_spline_overshoot_between_knots_is_caught():
    """Knots all clear of a zone but the cubic between them bulges into it: caught."""
    low = Drone('b', (100.0, 20.0), (900.0, 20.0))
    scenario = make_scenario(threats=(Threat('s3', STRIKE, (500.0, 370.0), 100.0),),
                             drones=(Drone('a', A_START, A_GOAL), low),
                             max_path_length_m=None)
    points = [A_START, (300.0, 100.0), (400.0, 250.0), (600.0, 250.0), (700.0, 100.0),
              A_GOAL]
    bad = make_trajectory(points)
    knot_d = np.linalg.norm(bad.knots_xy - [500.0, 370.0], axis=1)
    assert np.all(knot_d > 150.0)
    only(audit_plan(make_plan(bad, straight(low.start, low.goal)), scenario),
         'strike zone s3')


def test_leaving_the_bounds_fails():
    """A curve dipping below y = 0 is caught."""
    bad = make_trajectory([A_START, (500.0, -10.0), A_GOAL])
    only(audit_plan(make_plan(bad, straight(B_START, B_GOAL)), make_scenario()),
         'leaves the bounds')


def test_no_bounds_means_no_bounds_check():
    """Without bounds in the scenario the same curve passes."""
    bad = make_trajectory([A_START, (500.0, -10.0), A_GOAL])
    scenario = make_scenario(bounds=None)
    assert audit_plan(make_plan(bad, straight(B_START, B_GOAL)), scenario) == []


def test_too_long_fails():
    """A detour longer than L_max is caught; the same detour passes a looser limit."""
    bad = make_trajectory([A_START, (500.0, 420.0), A_GOAL])
    plan = make_plan(bad, straight((100.0, 50.0), (900.0, 50.0)))
    scenario = make_scenario(drones=(Drone('a', A_START, A_GOAL),
                                     Drone('b', (100.0, 50.0), (900.0, 50.0))))
    only(audit_plan(plan, scenario), 'L_max')
    assert audit_plan(plan, replace(scenario, max_path_length_m=1200.0)) == []


def test_misreported_length_fails():
    """A plan whose length_m is not the length of its own trajectory is caught."""
    plan = good_plan()
    wrong = replace(plan.drones[1], length_m=plan.drones[1].length_m * 0.9)
    only(audit_plan(replace(plan, drones=(plan.drones[0], wrong)), make_scenario()),
         'b: reported length')
    data = plan_json(plan)
    data['drones'][0]['length_m'] = 700.0
    only(audit_plan(data, make_scenario()), 'a: reported length')


def test_drones_too_close_fail():
    """Two drones flying 5 m apart violate d_min = 10 m."""
    near = straight((100.0, 105.0), (900.0, 105.0))
    scenario = make_scenario(drones=(Drone('a', A_START, A_GOAL),
                                     Drone('b', (100.0, 105.0), (900.0, 105.0))))
    only(audit_plan(make_plan(straight(A_START, A_GOAL), near), scenario), 'a-b')


def test_the_pair_too_close_is_named_among_three():
    """Of three drones only a and c come closer than d_min: the violation names them."""
    far = ((100.0, 300.0), (900.0, 300.0))
    near = ((100.0, 104.0), (900.0, 104.0))
    scenario = make_scenario(drones=(Drone('a', A_START, A_GOAL), Drone('b', *far),
                                     Drone('c', *near)))
    only(audit_plan(make_plan(straight(A_START, A_GOAL), straight(*far), straight(*near)),
                    scenario), 'a-c: 4.000 m apart')


def test_arrived_drone_holds_its_goal():
    """A drone that arrived early is an obstacle at its goal for the others."""
    a = straight(A_START, (500.0, 100.0), arrival_s=50.0)
    b = straight((100.0, 300.0), (500.0, 104.0), arrival_s=100.0)
    scenario = make_scenario(drones=(Drone('a', A_START, (500.0, 100.0)),
                                     Drone('b', (100.0, 300.0), (500.0, 104.0))))
    only(audit_plan(make_plan(a, b), scenario), 'a-b')
    paths = [SampledPath(d.id, *d.trajectory.sample(0.1)) for d in make_plan(a, b).drones]
    assert min_pairwise_distance_m(paths) == pytest.approx(4.0)


def test_non_finite_trajectory_fails():
    """A spline with a NaN coefficient is caught."""
    traj = straight(A_START, A_GOAL)
    traj.spline.c[0, 1, 0] = np.nan
    violations = audit_plan(make_plan(traj, straight(B_START, B_GOAL)), make_scenario())
    only(violations, 'non-finite')


def test_json_times_not_increasing_fail():
    """Plan JSON with a repeated time stamp is caught."""
    data = plan_json(good_plan())
    t = data['drones'][0]['trajectory']['t']
    t[5] = t[4]
    violations = audit_plan(data, make_scenario())
    assert violations and all(v.startswith('a: ') for v in violations), violations
    assert any('not increasing' in v for v in violations), violations


def test_json_time_step_over_dt_fails():
    """Plan JSON sampled every 0.2 s is coarser than the 0.1 s the audit requires."""
    data = plan_json(good_plan(), dt=0.2)
    violations = audit_plan(data, make_scenario())
    assert len(violations) == 2 and all('time step' in v for v in violations), violations


def test_json_nan_fails():
    """Plan JSON with a NaN position is caught."""
    data = plan_json(good_plan())
    data['drones'][1]['trajectory']['x'][7] = float('nan')
    only(audit_plan(data, make_scenario()), 'b: trajectory holds non-finite')


def test_drone_already_at_its_goal_is_one_sample():
    """A drone that starts at its goal (a replan after it arrived) holds it: one sample."""
    data = plan_json(good_plan())
    data['drones'][0]['trajectory'] = {'t': [0.0], 'x': [A_GOAL[0]], 'y': [A_GOAL[1]]}
    data['drones'][0]['length_m'] = 0.0
    assert audit_plan(data, make_scenario(), poses={'a': Pose2D(*A_GOAL)}) == []
    data['drones'][0]['trajectory'] = {'t': [], 'x': [], 'y': []}
    only(audit_plan(data, make_scenario(), poses={'a': Pose2D(*A_GOAL)}), 'a: no samples')


def test_missing_and_unknown_drones_fail():
    """A plan must carry exactly the scenario's drones."""
    data = plan_json(good_plan())
    data['drones'][1]['id'] = 'zz'
    violations = audit_plan(data, make_scenario())
    assert any('b: no trajectory' in v for v in violations), violations
    assert any('zz: trajectory of a drone' in v for v in violations), violations


@settings(max_examples=80, deadline=None, derandomize=True, database=None)
@given(st.integers(2, 9), st.integers(0, 2 ** 31), st.integers(1, 120))
def test_the_separation_check_finds_what_every_sample_pair_finds(n, seed, samples):
    """
    The boxes only skip pairs that keep d_min: the messages are the brute force's.

    Which measures every pair at every time stamp and on every straight line
    between two stamps (the closest approach there), one by one.
    """
    rng = np.random.default_rng(seed)
    d_min = 10.0
    paths = []
    for k in range(n):
        m = int(rng.integers(1, samples + 1))
        t = np.arange(m) * 0.1
        start = rng.uniform(-60.0, 60.0, 2)
        xy = start + np.cumsum(rng.normal(0.0, 2.0, (m, 2)), axis=0)
        paths.append(SampledPath(f'uav{k}', t, xy))
    times = np.unique(np.concatenate([p.t for p in paths]))
    pos = [np.column_stack([np.interp(times, p.t, p.xy[:, 0]),
                            np.interp(times, p.t, p.xy[:, 1])]) for p in paths]
    expected = []
    for i in range(n):
        for j in range(i + 1, n):
            rel = pos[j] - pos[i]
            gaps = [(float(np.linalg.norm(r)), float(t)) for r, t in zip(rel, times)]
            for k in range(len(times) - 1):
                step = rel[k + 1] - rel[k]
                share = min(max(-float(rel[k] @ step) / float(step @ step), 0.0), 1.0) \
                    if float(step @ step) > 0.0 else 0.0
                gaps.append((float(np.linalg.norm(rel[k] + share * step)),
                             float(times[k] + share * (times[k + 1] - times[k]))))
            gap, at = min(gaps, key=lambda g: g[0])
            if gap < d_min:
                expected.append('%s-%s: %.3f m apart at t = %.2f s (< d_min %.3f m)'
                                % (paths[i].drone_id, paths[j].drone_id, gap, at, d_min))
    assert _check_separation(paths, d_min) == expected


# ------------------------------------------- what a review found the audit let through


def _one_drone(curve, zone_xy=(300.0, 5000.0), radius=10.0) -> Tuple[Plan, Scenario]:
    """Return a plan of drone a flying ``curve`` and its scenario (one strike zone)."""
    scenario = Scenario(name='audit-test', drones=(Drone('a', tuple(curve.start_xy),
                                                         tuple(curve.end_xy)),),
                        threats=(Threat('z', STRIKE, zone_xy, radius),), horizon_s=100.0)
    length = sampled_length_m(curve.sample(0.1)[1])
    drone = DronePlan(id='a', waypoints=np.zeros((2, 2)), trajectory=curve, length_m=length,
                      exposure_m=0.0, cost=0.0)
    return Plan(scenario='audit-test', status='ok', seed=0, planning_time_s=0.0,
                drones=(drone,)), scenario


def test_a_jump_between_the_two_sides_of_a_breakpoint_fails():
    """Two straight flights that do not meet: 200 m across a zone between 5.0 and 5.1 s."""
    split = 5.025
    first = Straight(np.array([0.0, 0.0]), np.array([20.0, 0.0]), 30.0)
    second = Straight(np.array([20.0 * split + 200.0, 0.0]), np.array([20.0, 0.0]), 14.975)
    result, scenario = _one_drone(Spliced(first, second, split), (200.5, 0.0), 99.0)
    violations = audit_plan(result, scenario)
    assert len(violations) == 2 and 'faster than its own velocities say' in violations[1]
    # and the line the jump draws across the zone, between two of the 0.1 s samples
    assert violations[0].startswith('a: enters strike zone z at t = 5.05 s (99.000 m inside')


class _Told(Curve):
    """A straight flight at 20 m/s along x that reports what it is told to (for the audit)."""

    def __init__(self, breaks, xy=None, velocity=None, acceleration=None) -> None:
        self.breaks = np.asarray(breaks, dtype=float)
        self.xy = xy or (lambda t: np.column_stack([20.0 * t, 0.0 * t]))
        self.v = velocity or (lambda t: np.tile([20.0, 0.0], (len(t), 1)))
        self.a = acceleration or (lambda t: np.zeros((len(t), 2)))

    arrival_s = 20.0

    @property
    def breakpoints_t(self) -> np.ndarray:
        return self.breaks

    @property
    def start_xy(self) -> np.ndarray:
        return self(np.array([0.0]))[0]

    @property
    def end_xy(self) -> np.ndarray:
        return self(np.array([20.0]))[0]

    def __call__(self, t) -> np.ndarray:
        return self.kinematics(t)[0]

    def kinematics(self, t):
        t = np.clip(np.asarray(t, dtype=float), 0.0, 20.0)
        return self.xy(t), self.v(t), self.a(t)


def test_breakpoints_closer_than_a_millisecond_do_not_hide_a_lie():
    """Flown at 23 m/s, told 20 m/s, breakpoints every 0.9 ms: its positions give it away."""
    told = _Told(np.arange(0.0, 20.0, 0.0009), xy=lambda t: np.column_stack([23.0 * t, 0 * t]))
    result, scenario = _one_drone(told)
    assert any('faster than its own velocities say' in v for v in audit_plan(result, scenario))


def test_a_position_that_is_not_finite_between_the_grid_samples_fails():
    def xy(t):
        out = np.column_stack([20.0 * t, 0.0 * t])
        out[np.isclose(t, 5.05)] = np.nan           # a 0.05 s sample, not on the 0.1 s grid
        return out

    result, scenario = _one_drone(_Told([0.0, 20.0], xy=xy))
    only(audit_plan(result, scenario), 'non-finite position at t = 5.05 s')


def test_a_turn_on_the_spot_told_as_no_acceleration_fails():
    """At 20 m/s a right angle in no time, accelerations told as zero: not in 5 m/s^2."""
    def xy(t):
        return np.column_stack([20.0 * np.minimum(t, 5.0), 20.0 * np.maximum(t - 5.0, 0.0)])

    def velocity(t):
        return np.where((t < 5.0)[:, None], [20.0, 0.0], [0.0, 20.0])

    result, scenario = _one_drone(_Told([0.0, 5.0, 20.0], xy=xy, velocity=velocity))
    only(audit_plan(result, scenario), 'its velocity changes by 28.3 m/s')


def test_a_sample_on_a_zone_edge_is_found_however_hypot_rounds_the_box():
    """np.hypot of this window's box corner is 1 ulp above the radius, its sample on it."""
    px, py, qy = 1388.5470344434907, 231.5806438923278, 231.58064389232777
    radius = float(np.hypot(px, py))

    def xy(t):        # down to (px, py) at 5 s, then along +x at y = qy
        return np.column_stack([np.where(t <= 5.0, px, px + (t - 5.0) ** 2),
                                np.where(t <= 5.0, py + (5.0 - t) ** 2, qy)])

    def velocity(t):
        return np.column_stack([np.where(t <= 5.0, 0.0, 2.0 * (t - 5.0)),
                                np.where(t <= 5.0, -2.0 * (5.0 - t), 0.0)])

    def acceleration(t):
        return np.column_stack([np.where(t <= 5.0, 0.0, 2.0), np.where(t <= 5.0, 2.0, 0.0)])

    curve = _Told([0.0, 5.0, 20.0], xy, velocity, acceleration)
    result, scenario = _one_drone(curve, (0.0, 0.0), radius)
    scenario = replace(scenario, max_speed_mps=60.0)
    assert np.hypot(*curve(np.array([5.0]))[0]) == radius      # on the edge: inside
    assert any('enters strike zone z at t = 5.00 s' in v for v in audit_plan(result, scenario))


#: Samples whose x is a number, not a list.
SCALAR_X = {'t': [0.0], 'x': 0.0, 'y': 0.0}


@pytest.mark.parametrize('broken', [
    lambda p: [],
    lambda p: {**p, 'drones': None},
    lambda p: {**p, 'drones': ['a', p['drones'][1]]},
    lambda p: {**p, 'drones': [{**p['drones'][0], 'trajectory': None}, p['drones'][1]]},
    lambda p: {**p, 'drones': [{**p['drones'][0], 'trajectory': SCALAR_X}, p['drones'][1]]},
    lambda p: {**p, 'drones': [{**p['drones'][0], 'length_m': 'long'}, p['drones'][1]]},
    lambda p: {**p, 'relaxed': 5},
    lambda p: {**p, 'held': 5},
    lambda p: {**p, 'drones': [{**p['drones'][0], 'length_m': 10 ** 400}, p['drones'][1]]},
])
def test_a_malformed_plan_json_is_a_violation_not_an_error(broken):
    violations = audit_plan(broken(plan_json(good_plan())), make_scenario())
    assert violations and all(isinstance(v, str) for v in violations)


@pytest.mark.parametrize('arrival_s', [-1.0, math.nan, math.inf, 1e15])
def test_a_trajectory_that_cannot_be_sampled_is_a_violation_not_an_error(arrival_s):
    told = _Told([0.0, 20.0])
    told.arrival_s = arrival_s
    result, scenario = _one_drone(_Told([0.0, 20.0]))
    result = replace(result, drones=(replace(result.drones[0], trajectory=told),))
    assert any('a: its trajectory cannot be sampled' in v for v in audit_plan(result, scenario))


def test_giving_up_what_the_scenario_does_not_allow_fails():
    """The plan's word that it gave the arrival up counts only where relax allows it."""
    late = replace(make_plan(straight(A_START, A_GOAL, 120.0), straight(B_START, B_GOAL)),
                   relaxed=('arrival',))
    assert audit_plan(late, make_scenario()) == []
    strict = make_scenario(planner=replace(make_scenario().planner, relax=()))
    violations = audit_plan(late, strict)
    assert "plan gave up 'arrival', which the scenario does not allow (planner.relax: " \
        'nothing)' in violations
    assert any(v.startswith('a: arrives at t = 120.000 s') for v in violations)
    nonsense = replace(good_plan(), relaxed=('no_such_thing',), held=('ghost',))
    assert sorted(audit_plan(nonsense, make_scenario())) == [
        "plan gave up 'no_such_thing', which the scenario does not allow (planner.relax: "
        f"{', '.join(make_scenario().planner.relax)})",
        "plan names 'ghost' as held, a drone the scenario does not have"]


def test_a_drone_that_holds_short_of_its_goal_ends_at_rest():
    """Held (its goal given up): it stops where it ends, as a plan and as samples."""
    short = (500.0, 100.0)
    t = np.array([0.0, 50.0])
    stops = Trajectory(knots_t=t, knots_xy=np.array([A_START, short]),
                       spline=CubicSpline(t, np.array([A_START, short]), bc_type='clamped'))
    flies_on = straight(A_START, short, 50.0)
    for curve, at_rest in ((stops, True), (flies_on, False)):
        held = replace(make_plan(curve, straight(B_START, B_GOAL)), relaxed=('goal',),
                       held=('a',))
        for plan in (held, plan_json(held)):
            violations = audit_plan(plan, make_scenario())
            if at_rest:
                assert violations == []
            else:
                assert len(violations) == 1 and violations[0].startswith(
                    'a: holds short of its goal, but ')


# ------------------------------------------- between the samples (a later review)


def _straights(*flights, d_min=2.0, threats=()) -> Tuple[Plan, Scenario]:
    """Return a plan of drones a, b, ... flying ``Straight`` flights and its scenario."""
    drones = tuple(Drone(name, tuple(c.start_xy), tuple(c.end_xy))
                   for name, c in zip('abcdefgh', flights))
    scenario = Scenario(name='audit-test', drones=drones, threats=threats,
                        min_separation_m=d_min, horizon_s=100.0)
    plans = tuple(DronePlan(id=d.id, waypoints=np.zeros((2, 2)), trajectory=c,
                            length_m=sampled_length_m(c.sample(0.1)[1]), exposure_m=0.0,
                            cost=0.0) for d, c in zip(drones, flights))
    return Plan(scenario='audit-test', status='ok', seed=0, planning_time_s=0.0,
                drones=plans), scenario


def test_two_drones_meeting_between_two_samples_fail():
    """Head-on at 25 m/s each, they meet at 20.05 s: 2.5 m from each other at 20.0 and 20.1 s."""
    a = Straight(np.zeros(2), np.array([25.0, 0.0]), 40.0)
    b = Straight(np.array([2.0 * 25.0 * 20.05, 0.0]), np.array([-25.0, 0.0]), 40.0)
    plan, scenario = _straights(a, b)
    assert audit_plan(plan, scenario) == ['a-b: 0.000 m apart at t = 20.05 s (< d_min 2.000 m)']
    wide = Straight(np.array([2.0 * 25.0 * 20.05, 2.5]), np.array([-25.0, 0.0]), 40.0)
    assert audit_plan(*_straights(a, wide)) == []                    # 2.5 m apart, always


def test_a_fast_drone_through_a_small_zone_between_two_samples_fails():
    """At 25 m/s it is 2.5 m from one sample to the next: a zone of 1.2 m between them."""
    a = Straight(np.zeros(2), np.array([25.0, 0.0]), 40.0)
    zone = Threat('z', STRIKE, (25.0 * 20.05, 0.0), 1.2)
    plan, scenario = _straights(a, threats=(zone,))
    assert audit_plan(plan, scenario) == [
        'a: enters strike zone z at t = 20.05 s (1.200 m inside, 1 samples)']


def test_a_drone_of_another_formation_passing_between_its_stamps_fails():
    """It flies through the point where ours hovers, between its stamps 1 s apart."""
    own = Straight(np.zeros(2), np.array([10.0, 0.0]), 10.0)
    plan, scenario = _straights(own, d_min=10.0)
    stamps = np.arange(0.0, 41.0, 1.0)
    other = np.column_stack([87.5 + 25.0 * (stamps - 20.0), np.zeros_like(stamps)])
    violations, _ = safety_gate(plan, scenario, None, 100.0, others={'b/uav9': (stamps, other)})
    assert violations == ['a-b/uav9 (other formation): 0.000 m apart at t = 20.50 s '
                          '(< d_min 10.000 m)']
