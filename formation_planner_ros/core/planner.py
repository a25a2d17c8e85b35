"""Public entry point of the planning core (being written)."""

from typing import Mapping, Optional

from formation_planner_ros.core.model import Pose2D, Scenario
from formation_planner_ros.core.result import Plan


def plan(scenario: Scenario, seed: int = 0,
         poses: Optional[Mapping[str, Pose2D]] = None,
         horizon_s: Optional[float] = None) -> Plan:
    """Plan safe trajectories for every drone of ``scenario``."""
    raise NotImplementedError('planner under construction')
