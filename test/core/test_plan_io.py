"""Tests of the plan JSON writer on hand-made plans (independent of the planner)."""

import json
import math

from formation_planner_ros.core.plan_io import (
    plan_to_dict, plan_to_json, read_plan_json, write_plan_json)
from formation_planner_ros.core.result import (
    Diagnostics, DronePlan, FAIL_NO_DIRECTION, Plan, STATUS_FAILED, STATUS_OK, Trajectory)
import numpy as np
import pytest
from scipy.interpolate import CubicSpline


def straight_trajectory(start, goal, arrival_s):
    """Return a trajectory from ``start`` to ``goal`` [m] arriving at ``arrival_s`` [s]."""
    knots_t = np.array([0.0, arrival_s / 3.0, arrival_s])
    a, b = np.asarray(start, float), np.asarray(goal, float)
    knots_xy = np.array([a, a + (b - a) / 3.0, b])
    return Trajectory(knots_t, knots_xy, CubicSpline(knots_t, knots_xy))


def ok_plan():
    """Return a two-drone ok plan with awkward numbers (NaN diagnostics, odd arrival)."""
    drones = []
    for k, (start, goal, arrival) in enumerate([((0.1, 0.2), (1000.3, 700.7), 149.97),
                                                ((10.0, 0.0), (1010.0, 690.0), 150.0)]):
        traj = straight_trajectory(start, goal, arrival)
        drones.append(DronePlan(id=f'uav{k + 1}', waypoints=traj.knots_xy.copy(),
                                trajectory=traj, length_m=1216.0 + k, exposure_m=0.0,
                                cost=1216.0 + k, route_length_m=None if k else 1200.0))
    diag = Diagnostics(nodes=6, qp_solves=4, min_separation_m=10.5,
                       min_strike_clearance_m=float('nan'), stage_times_s={'nodes': 1e-4})
    return Plan(scenario='hand-made', status=STATUS_OK, seed=3, planning_time_s=0.0012,
                drones=tuple(drones), method='guided', diagnostics=diag)


def failed_plan():
    """Return a failed plan (no drones), as the planner reports one."""
    return Plan(scenario='hand-made', status=STATUS_FAILED, seed=0, planning_time_s=0.0005,
                failure='uav3: no feasible direction at node 7',
                failure_code=FAIL_NO_DIRECTION, method='paper')


def test_plan_dict_has_the_issue_keys():
    data = plan_to_dict(ok_plan())
    for key in ('scenario', 'status', 'failure', 'failure_code', 'seed', 'method',
                'planning_time_s', 'diagnostics', 'drones'):
        assert key in data
    assert (data['scenario'], data['status'], data['failure'], data['seed']) == (
        'hand-made', 'ok', None, 3)
    drone = data['drones'][0]
    for key in ('id', 'waypoints', 'trajectory', 'length_m', 'exposure_m',
                'route_length_m', 'optimality_gap'):
        assert key in drone
    assert set(drone['trajectory']) == {'t', 'x', 'y'}
    assert drone['optimality_gap'] == pytest.approx(1216.0 / 1200.0 - 1.0)
    assert data['drones'][1]['optimality_gap'] is None
    assert data['diagnostics']['nodes'] == 6
    assert data['diagnostics']['stage_times_s'] == {'nodes': 1e-4}


@pytest.mark.parametrize('dt', [0.1, 0.25, 1.0])
def test_samples_run_from_start_to_goal_every_dt(dt):
    plan = ok_plan()
    for drone, out in zip(plan.drones, plan_to_dict(plan, dt=dt)['drones']):
        t = np.array(out['trajectory']['t'])
        xy = np.column_stack([out['trajectory']['x'], out['trajectory']['y']])
        assert t[0] == 0.0 and t[-1] == drone.trajectory.arrival_s
        steps = np.diff(t)
        assert np.all(steps > 0) and np.all(steps <= dt + 1e-9)
        assert tuple(xy[0]) == tuple(drone.trajectory.knots_xy[0])  # exactly the start
        assert tuple(xy[-1]) == tuple(drone.trajectory.knots_xy[-1])  # exactly the goal
        np.testing.assert_allclose(xy, drone.trajectory(t), atol=1e-9)
        assert out['waypoints'] == drone.waypoints.tolist()


def test_json_is_strict_and_nan_is_null(tmp_path):
    path = tmp_path / 'plan.json'
    write_plan_json(ok_plan(), path)
    text = path.read_text()
    assert 'NaN' not in text and 'Infinity' not in text

    def refuse(constant):
        raise AssertionError(f'non-standard JSON constant {constant}')

    data = json.loads(text, parse_constant=refuse)
    assert data['diagnostics']['min_strike_clearance_m'] is None
    assert data['diagnostics']['min_separation_m'] == 10.5
    assert read_plan_json(path) == data


def test_failed_plan_keeps_the_reason():
    data = json.loads(plan_to_json(failed_plan()))
    assert data['status'] == 'failed'
    assert data['failure'] == 'uav3: no feasible direction at node 7'
    assert data['failure_code'] == 'no_direction'
    assert data['drones'] == []


@pytest.mark.parametrize('dt', [0.0, -0.1, float('nan'), math.inf, True, '0.1'])
def test_bad_dt_is_refused_with_a_message(dt):
    with pytest.raises(ValueError, match='^dt: must be'):
        plan_to_dict(ok_plan(), dt=dt)


def test_read_plan_json_refuses_other_json(tmp_path):
    path = tmp_path / 'other.json'
    path.write_text('[1, 2]')
    with pytest.raises(ValueError, match='not a plan JSON object'):
        read_plan_json(path)
    path.write_text('{"status": ')
    with pytest.raises(ValueError, match='not JSON'):
        read_plan_json(path)
    path.write_text('[' * 100000)
    with pytest.raises(ValueError, match='other.json: JSON nested too deeply'):
        read_plan_json(path)
    path.write_bytes(b'\xff\xfe\x00')
    with pytest.raises(ValueError, match='other.json: not UTF-8 text'):
        read_plan_json(path)
