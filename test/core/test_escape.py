"""A drone that finds itself inside a strike zone leaves it first, by the shortest way out."""

import dataclasses

from formation_planner_ros.core import load_scenario, plan, Pose2D
from formation_planner_ros.core.result import FAIL_INPUT
import numpy as np
import pytest

SCENARIO = 'config/scenarios/paper_scenario1.yaml'


def _clearance(xy, scenario):
    """Return per sample the distance [m] to the nearest strike zone (< 0 inside)."""
    c = np.array([[*t.center, t.radius] for t in scenario.strike_zones])
    d = np.hypot(xy[:, None, 0] - c[None, :, 0], xy[:, None, 1] - c[None, :, 1]) - c[None, :, 2]
    return d.min(axis=1)


@pytest.mark.parametrize('pose, depth', [(Pose2D(900.0, 700.0, 0.8), 26.7),
                                         (Pose2D(960.0, 800.0, -2.0), 98.7)])
def test_escape_then_never_again(pose, depth):
    """The plan says so, leaves the zone straight out, and never enters any zone after."""
    scenario = load_scenario(SCENARIO)
    result = plan(scenario, seed=3, poses={'uav1': pose}, horizon_s=120.0)
    assert result.ok, result.failure
    assert any('uav1' in w and 't2' in w for w in result.warnings)
    drone = result.drone('uav1')
    t, xy = drone.trajectory.sample(0.1)
    assert np.allclose(xy[0], (pose.x, pose.y))
    clearance = _clearance(xy, scenario)
    assert clearance[0] < 0.0
    out = int(np.argmax(clearance > 0.0))
    assert out > 0 and np.all(clearance[out:] > 0.0)
    # shortest way out: the distance flown until outside is about the depth (radial exit)
    flown = np.hypot(*np.diff(xy[:out + 1], axis=0).T).sum()
    assert flown < depth + 15.0
    # no longer than the radial way out (10 m of clearance beyond the edge) allows
    assert depth + 9.0 < drone.escape_m < depth + 12.0
    # the other drones are untouched by the warning
    assert not any('uav2' in w for w in result.warnings)


def test_goal_inside_a_strike_zone_is_bad_input():
    """No plan can end inside a strike zone: a clear input failure, no trajectory."""
    scenario = load_scenario(SCENARIO)
    drones = list(scenario.drones)
    drones[1] = dataclasses.replace(drones[1], goal=(948.0, 781.0))
    result = plan(dataclasses.replace(scenario, drones=tuple(drones)))
    assert not result.ok
    assert result.failure_code == FAIL_INPUT
    assert 'uav2' in result.failure and 'goal' in result.failure and 't2' in result.failure
    assert result.drones == ()
