"""Value types of a planning result: plans, and the flown curves they carry."""

from dataclasses import dataclass, field
from typing import Dict, Optional, Tuple

from formation_planner_ros.core.curves import (  # noqa: F401 - re-exported value types
    Curve, sample_times, Shifted, Spliced, Straight, TimedPath, Trajectory)
import numpy as np

STATUS_OK = 'ok'
STATUS_FAILED = 'failed'

# Machine-readable failure codes carried next to the human-readable reason.
FAIL_NO_ROUTE = 'no_route'
FAIL_NO_DIRECTION = 'no_direction'
FAIL_NODE_LIMIT = 'node_limit'
FAIL_QP = 'qp'
FAIL_TRAJECTORY = 'trajectory'
FAIL_SEPARATION = 'separation'
FAIL_PATH_LENGTH = 'path_length'
FAIL_INPUT = 'input'
FAIL_INTERNAL = 'internal'
FAIL_TIMEOUT = 'timeout'
FAIL_HORIZON = 'horizon'

#: How a ``timeout`` failure of a plan cut short by its caller begins.
CUT_SHORT = 'cut short: newer input makes this plan moot'


@dataclass(frozen=True)
class DronePlan:
    """
    The plan of one drone.

    ``waypoints`` are the node polyline [m] from the current position to the
    goal, ``length_m`` the length of the flown trajectory [m] (``L_i``),
    ``exposure_m`` its length inside detection zones [m] (``L_equ``),
    ``route_length_m`` the length of the shortest safe route [m] used as a
    yardstick (``None`` when it was not computed), ``escape_m`` the length
    [m] of the straight way out of a strike zone the drone started inside
    (0 when it started outside) and ``caught_in`` the ids of the strike zones
    it started inside (it leaves them first, and only then is it checked
    against them); ``unavoidable`` the ids of the strike zones it could not
    avoid (they popped up too close for its speed): it crosses each once,
    by the shortest way, at the start of the plan.
    """

    id: str  # noqa: A003
    waypoints: np.ndarray
    trajectory: Curve
    length_m: float
    exposure_m: float
    cost: float
    route_length_m: Optional[float] = None
    crosses_detection: bool = False
    escape_m: float = 0.0
    caught_in: Tuple[str, ...] = ()
    unavoidable: Tuple[str, ...] = ()

    @property
    def optimality_gap(self) -> Optional[float]:
        """Return ``length_m / route_length_m - 1`` (``None`` without a route)."""
        if not self.route_length_m:
            return None
        return self.length_m / self.route_length_m - 1.0


@dataclass
class Diagnostics:
    """What the planner did: counts, margins and time per stage [s]."""

    nodes: int = 0
    qp_solves: int = 0
    node_attempts: int = 0
    trajectory_repairs: int = 0
    retiming_iterations: int = 0
    min_separation_m: float = float('nan')
    min_strike_clearance_m: float = float('nan')
    stage_times_s: Dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Plan:
    """
    The result of :func:`formation_planner_ros.core.plan`.

    When ``status`` is ``'failed'``, ``failure`` says why (for example
    ``"uav3: no feasible direction at node 7"``), ``failure_code`` is one of
    the ``FAIL_*`` codes and ``drones`` is empty: a failed plan never carries
    a trajectory. ``warnings`` report what a safe plan had to do that the
    caller should know about (a drone that started inside a strike zone and
    leaves it first by the shortest way out, a late arrival); ``relaxed``
    names what it gave up (``RELAX_*`` of :mod:`.model`: ``'arrival'`` by
    ``T``, ``'formation_timing'``, ``'path_length'``, ``'bounds'``; in
    flight, as a last resort, ``'goal'``: ``held`` names the drones that
    brake to a stop outside every strike zone and hold there).
    """

    scenario: str
    status: str
    seed: int
    planning_time_s: float
    drones: Tuple[DronePlan, ...] = ()
    failure: Optional[str] = None
    failure_code: Optional[str] = None
    method: str = ''
    diagnostics: Diagnostics = field(default_factory=Diagnostics)
    warnings: Tuple[str, ...] = ()
    relaxed: Tuple[str, ...] = ()
    held: Tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        """Return True when the plan is safe to fly."""
        return self.status == STATUS_OK

    def drone(self, drone_id: str) -> DronePlan:
        """Return the plan of the drone named ``drone_id``."""
        for d in self.drones:
            if d.id == drone_id:
                return d
        raise KeyError(drone_id)
