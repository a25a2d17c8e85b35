"""
The dynamic limits: every ok plan flies within max_speed_mps and max_accel_mps2.

The horizon is a target, the limits are physics: a horizon too short at the
top speed makes the formation arrive late (and the plan says so) unless the
horizon is strict. The independent audit refuses hand-made plans that break
the limits, including one whose velocities disagree with its positions.
"""

import dataclasses
import math
import pathlib

from formation_planner_ros.core import load_scenario, plan, Pose2D
from formation_planner_ros.core.model import RELAX_ARRIVAL, RELAXATIONS
from formation_planner_ros.core.result import DronePlan, Plan, Trajectory
from formation_planner_ros.safety import audit_plan
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

SCENARIOS = pathlib.Path(__file__).resolve().parents[2] / 'config' / 'scenarios'
SCENARIO_1 = load_scenario(SCENARIOS / 'paper_scenario1.yaml')


def dense_peaks(curve, dt=0.005):
    """Return the peak speed [m/s] and acceleration [m/s^2] sampled every ``dt`` [s]."""
    t = np.append(np.arange(0.0, curve.arrival_s, dt), curve.arrival_s)
    return (float(np.hypot(*curve.velocity(t).T).max()),
            float(np.hypot(*curve.acceleration(t).T).max()))


def test_the_paper_scenario_flies_within_the_default_limits():
    result = plan(SCENARIO_1, seed=1)
    assert result.ok, result.failure
    assert audit_plan(result, SCENARIO_1) == []
    for d in result.drones:
        v, a = dense_peaks(d.trajectory)
        assert v <= SCENARIO_1.max_speed_mps + 1e-9 and a <= SCENARIO_1.max_accel_mps2 + 1e-6


def test_a_horizon_too_short_at_top_speed_arrives_late_and_says_so():
    result = plan(SCENARIO_1, seed=0, horizon_s=20.0)
    assert result.ok, result.failure
    assert RELAX_ARRIVAL in result.relaxed
    assert any('after the horizon 20.0 s' in w for w in result.warnings), result.warnings
    arrivals = [d.trajectory.arrival_s for d in result.drones]
    assert min(arrivals) > 20.0 * 4                      # ~2300 m at <= 25 m/s
    for d in result.drones:
        v, a = dense_peaks(d.trajectory)
        assert v <= 25.0 + 1e-9 and a <= 5.0 + 1e-6
    assert audit_plan(result, SCENARIO_1, horizon_s=20.0) == []


def test_a_strict_horizon_is_a_clear_failure():
    strict = dataclasses.replace(SCENARIO_1, planner=dataclasses.replace(
        SCENARIO_1.planner, relax=tuple(r for r in RELAXATIONS if r != RELAX_ARRIVAL)))
    result = plan(strict, horizon_s=20.0)
    assert not result.ok and result.failure_code == 'horizon'
    assert 'max_speed_mps=25' in result.failure and 'strict horizon' in result.failure


@pytest.mark.parametrize('speed, heading', [(15.0, 0.8), (22.0, -0.5), (4.0, 2.5)])
def test_a_replan_starts_with_the_drones_velocity(speed, heading):
    poses = {'uav1': Pose2D(500.0, 400.0, heading, speed)}
    result = plan(SCENARIO_1, seed=2, poses=poses, horizon_s=120.0)
    assert result.ok, result.failure
    v0 = result.drone('uav1').trajectory.velocity(np.array([0.0]))[0]
    np.testing.assert_allclose(v0, speed * np.array([math.cos(heading), math.sin(heading)]),
                               atol=1e-9)
    assert audit_plan(result, SCENARIO_1, poses=poses, horizon_s=120.0) == []


def test_a_fixed_wing_keeps_its_least_speed():
    wing = dataclasses.replace(SCENARIO_1, min_speed_mps=10.0, max_speed_mps=30.0)
    poses = {d.id: Pose2D(*d.start, math.atan2(d.goal[1] - d.start[1], d.goal[0] - d.start[0]),
                          12.0) for d in wing.drones}
    result = plan(wing, seed=0, poses=poses)
    assert result.ok, result.failure
    assert audit_plan(result, wing, poses=poses) == []
    for d in result.drones:
        t = np.linspace(0.0, d.trajectory.arrival_s, 20001)
        assert np.hypot(*d.trajectory.velocity(t).T).min() >= 10.0 - 1e-6


def _one_drone_plan(scenario, t, xy):
    traj = Trajectory(t, xy, CubicSpline(t, xy, bc_type='natural'))
    _, samples = traj.sample(0.1)
    length = float(np.hypot(*np.diff(samples, axis=0).T).sum())
    drones = tuple(DronePlan(d.id, xy, traj if d.id == 'uav1' else None, length, 0.0, length)
                   for d in scenario.drones[:1])
    return Plan(scenario.name, 'ok', 0, 0.0, drones=drones)


def test_the_audit_refuses_a_hand_made_plan_that_is_too_fast_or_turns_too_hard():
    one = dataclasses.replace(SCENARIO_1, drones=SCENARIO_1.drones[:1])
    start, goal = np.array(one.drones[0].start), np.array(one.drones[0].goal)
    fast = _one_drone_plan(one, np.array([0.0, 40.0, 80.0]),
                           np.array([start, 0.5 * (start + goal), goal]))   # ~29 m/s
    assert any('faster than max_speed_mps 25' in v for v in audit_plan(fast, one))
    theta = np.linspace(0.0, 2.0 * math.pi, 17)     # a loop of radius 20 m in 10 s: ~8 m/s^2
    loop = start + 20.0 * np.column_stack([np.cos(theta) - 1.0, np.sin(theta)])
    hard = _one_drone_plan(one, np.append(np.linspace(0.0, 10.0, 17), 220.0),
                           np.vstack([loop, goal]))
    assert any('more than max_accel_mps2 5' in v for v in audit_plan(hard, one))


def test_the_audit_refuses_a_curve_whose_velocities_lie():
    result = plan(dataclasses.replace(SCENARIO_1, drones=SCENARIO_1.drones[:1]), seed=0)
    honest = result.drones[0].trajectory

    t = np.linspace(-1.0, honest.arrival_s + 1.0, 777)
    separate = (honest(t), honest.velocity(t), honest.acceleration(t))
    for got, want in zip(honest.kinematics(t), separate):
        np.testing.assert_allclose(got, want, atol=1e-9)   # one lookup, the same answers

    class Liar(type(honest)):

        def kinematics(self, t):      # what the audit asks: position, velocity, acceleration
            xy, velocity, accel = super().kinematics(t)
            return xy, 0.5 * velocity, accel

    # twice as fast as it says: its reported speeds keep the limit, its motion does not
    fast = Liar(honest.geometry, honest.knots_xy, honest.grid_p, 0.5 * honest.grid_t,
                2.0 * honest.grid_v)
    one = dataclasses.replace(SCENARIO_1, drones=SCENARIO_1.drones[:1])
    violations = audit_plan(dataclasses.replace(result, drones=(dataclasses.replace(
        result.drones[0], trajectory=fast),)), one)
    assert any('faster than its own velocities say' in v for v in violations), violations


def test_a_flight_of_weeks_is_not_planned():
    """At 1 mm/s the formation would need months: a failure saying so, no plan to sample."""
    crawl = dataclasses.replace(SCENARIO_1, max_speed_mps=1e-3, max_accel_mps2=1e-3)
    result = plan(crawl, seed=1)
    assert not result.ok and result.failure_code == 'horizon'
    assert 'more than the 1e+06 s a flight may take' in result.failure, result.failure
