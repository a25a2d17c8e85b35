"""
ROS-free planning core of formation_planner_ros (numpy, scipy, piqp).

The one call most users need is :func:`plan`::

    from formation_planner_ros.core import load_scenario, plan
    result = plan(load_scenario('config/scenarios/paper_scenario1.yaml'), seed=1)
    if result.ok:
        xy = result.drones[0].trajectory(42.0)   # position at t = 42 s [m]
"""

from formation_planner_ros.core.model import (  # noqa: F401
    Bounds, DETECTION, Drone, METHOD_GUIDED, METHOD_PAPER, PlannerConfig, Pose2D,
    Scenario, STRIKE, Threat)
from formation_planner_ros.core.planner import plan  # noqa: F401
from formation_planner_ros.core.result import (  # noqa: F401
    Diagnostics, DronePlan, Plan, STATUS_FAILED, STATUS_OK, Trajectory)
from formation_planner_ros.core.route import Route, shortest_route, TangentGraph  # noqa: F401
from formation_planner_ros.core.scenario import (  # noqa: F401
    load_scenario, scenario_from_dict, ScenarioError)
