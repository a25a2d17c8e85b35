"""Guided mode (issue 5): escapes traps of the greedy node iteration, reports no-route."""

import dataclasses

from formation_planner_ros.core import (
    Bounds, Drone, load_scenario, plan, PlannerConfig, Pose2D, Scenario, STRIKE, Threat)
from formation_planner_ros.core.result import FAIL_NO_ROUTE
from formation_planner_ros.safety.audit import audit_plan
import numpy as np
import pytest

SCENARIOS = 'config/scenarios/'


def u_trap(method: str, attempts: int = 3) -> Scenario:
    """Return a U of overlapping strike zones opening towards a drone flying east."""
    wall = [(1100.0, y) for y in np.arange(600.0, 1401.0, 140.0)]
    arms = [(x, y) for x in (820.0, 960.0) for y in (600.0, 1400.0)]
    threats = tuple(Threat(f'u{k}', STRIKE, c, 100.0) for k, c in enumerate(wall + arms))
    drones = (Drone('uav1', (200.0, 1000.0), (1800.0, 1000.0), heading_rad=0.0),
              Drone('uav2', (200.0, 1060.0), (1800.0, 1060.0), heading_rad=0.0))
    return Scenario(name='u-trap', drones=drones, threats=threats, horizon_s=150.0,
                    min_separation_m=10.0, max_turn_rad=np.pi / 3,
                    bounds=Bounds(0.0, 0.0, 2000.0, 2000.0), max_path_length_m=4500.0,
                    planner=PlannerConfig(method=method, attempts=attempts))


def test_default_method_is_guided():
    """A user who does not choose gets the guided planner."""
    assert PlannerConfig().method == 'guided'


def test_u_trap_defeats_the_paper_method():
    """The greedy reference line to the goal leads into the U: the paper's method fails."""
    results = [plan(u_trap('paper'), seed=seed) for seed in range(10)]
    assert not any(r.ok for r in results)
    assert all('no feasible direction' in r.failure or 'node limit' in r.failure
               for r in results)


@pytest.mark.parametrize('seed', range(5))
def test_u_trap_guided_goes_around_and_passes_the_audit(seed):
    """Guided mode plans around the U and every constraint holds on the flown curve."""
    scenario = u_trap('guided')
    result = plan(scenario, seed=seed)
    assert result.ok, result.failure
    assert audit_plan(result, scenario) == []
    for drone in result.drones:
        _, xy = drone.trajectory.sample(0.1)
        # it went round an end of the U, not through it
        assert np.max(np.abs(xy[:, 1] - 1000.0)) > 400.0
        assert drone.optimality_gap < 0.03


def test_boxed_in_goal_is_reported_as_no_route():
    """A goal inside a closed ring of strike zones: 'no route exists', not a planner failure."""
    scenario = load_scenario(SCENARIOS + 'failing_enclosed_goal.yaml')
    result = plan(scenario, seed=0)
    assert not result.ok
    assert result.failure_code == FAIL_NO_ROUTE
    assert 'uav1' in result.failure and 'no route exists' in result.failure
    assert result.drones == ()


def test_boxed_in_start_is_reported_as_no_route():
    """A drone enclosed by strike zones has no route out either."""
    ring = [(1000.0 + 250.0 * np.cos(a), 1000.0 + 250.0 * np.sin(a))
            for a in np.linspace(0.0, 2.0 * np.pi, 9)[:-1]]
    threats = tuple(Threat(f'r{k}', STRIKE, c, 150.0) for k, c in enumerate(ring))
    drone = Drone('uav7', (1000.0, 1000.0), (1800.0, 1800.0))
    scenario = Scenario(name='boxed-start', drones=(drone,), threats=threats,
                        bounds=Bounds(0.0, 0.0, 2000.0, 2000.0))
    result = plan(scenario, seed=0)
    assert result.failure_code == FAIL_NO_ROUTE
    assert 'uav7' in result.failure


@pytest.mark.parametrize('name', ['paper_scenario1', 'paper_scenario2'])
def test_guided_is_near_shortest_on_the_paper_scenarios(name):
    """Guided plans stay within 3 % of the shortest route and are not longer than paper's."""
    scenario = load_scenario(SCENARIOS + name + '.yaml')
    guided = dataclasses.replace(scenario, planner=dataclasses.replace(
        scenario.planner, method='guided'))
    paper = dataclasses.replace(scenario, planner=dataclasses.replace(
        scenario.planner, method='paper'))
    for seed in range(5):
        g = plan(guided, seed=seed)
        assert g.ok, g.failure
        gaps = [d.optimality_gap for d in g.drones]
        assert max(gaps) < 0.03, gaps
        p = plan(paper, seed=seed)
        if p.ok:
            assert sum(d.length_m for d in g.drones) <= 1.01 * sum(d.length_m for d in p.drones)


@pytest.mark.parametrize('seed', range(4))
def test_a_drone_stopped_in_the_margin_of_a_zone_follows_its_route_round_it(seed):
    """
    A drone at rest inside a zone's margin aims at its route's next point, not the goal.

    A braked stop left one there in a ROS mission: it sees no point of its
    route but its own position (the chord to the next dips into the margin).
    """
    margin = PlannerConfig().safety_margin_m
    center, radius = np.array([1227.84, 955.245]), 163.462
    start = center + (radius + margin - 0.2) * np.array([np.cos(-2.0737), np.sin(-2.0737)])
    threats = (Threat('zone', STRIKE, tuple(center), radius),
               Threat('west', STRIKE, (879.045, 881.767), 138.869),
               Threat('far_west', STRIKE, (779.548, 978.243), 91.544))
    scenario = Scenario(name='stopped-in-the-margin',
                        drones=(Drone('uav1', tuple(start), (1600.0, 1850.0)),),
                        threats=threats, horizon_s=150.0, min_separation_m=10.0,
                        max_turn_rad=np.pi / 3, bounds=Bounds(0.0, 0.0, 2000.0, 2000.0),
                        max_path_length_m=4500.0, planner=PlannerConfig(method='guided'))
    result = plan(scenario, seed=seed)
    assert result.ok, result.failure
    assert audit_plan(result, scenario) == []
    # the straight line is 1.14 km, round the zone 1.25 km; it used to wander 1.9-3.3 km
    assert result.drones[0].length_m < 1300.0
    assert result.drones[0].optimality_gap < 0.03


@pytest.mark.parametrize('seed', range(4))
def test_a_drone_flying_in_the_margin_of_a_zone_goes_round_it_in_steps_of_its_route(seed):
    """
    A drone flying just inside a zone's margin aims past the route points at its feet.

    A swerve left one 0.47 m outside a zone of radius 198 m, flying along
    its edge: the route planned from there starts with a point 0.25 m ahead
    and the next is hidden behind the margin. Aiming at the near point gave
    steps of 5 m and the node limit (60 nodes) before the drone was round.
    """
    zones = (Threat('pop2', STRIKE, (778.78, 423.625), 141.779),
             Threat('pop3', STRIKE, (929.226, 353.038), 198.192),
             Threat('pop1', STRIKE, (499.968, 424.227), 183.705))
    start = (755.052407279412, 257.4970658222946)
    scenario = Scenario(name='flying-in-the-margin',
                        drones=(Drone('uav1', start, (1550.0, 1900.0),
                                      heading_rad=-1.075152161256862),),
                        threats=zones, horizon_s=97.0, min_separation_m=10.0,
                        max_turn_rad=np.pi / 3, bounds=Bounds(0.0, 0.0, 2000.0, 2000.0),
                        max_path_length_m=4500.0, planner=PlannerConfig(attempts=1))
    result = plan(scenario, seed=seed, poses={'uav1': Pose2D(*start, -1.075152161256862,
                                                             6.594365040618504)})
    assert result.ok, result.failure
    assert audit_plan(result, scenario) == []
    assert result.drones[0].optimality_gap < 0.05
