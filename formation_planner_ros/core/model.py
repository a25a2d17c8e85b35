"""
Value types of the planning core: drones, threats, bounds, scenarios.

All lengths are in metres [m], angles in radians [rad] (ENU, REP 103:
counter-clockwise from +x), times in seconds [s].
"""

from dataclasses import dataclass, field
from typing import Optional, Tuple

import numpy as np

STRIKE = 'strike'
DETECTION = 'detection'
THREAT_KINDS = (STRIKE, DETECTION)

METHOD_GUIDED = 'guided'
METHOD_PAPER = 'paper'
METHODS = (METHOD_GUIDED, METHOD_PAPER)

#: Coordinates farther from the origin are refused as corrupt input [m].
COORDINATE_LIMIT_M = 1.0e7
#: Top speeds [m/s] and accelerations [m/s^2] above these are refused as corrupt input.
SPEED_LIMIT_MPS = 1000.0
ACCEL_LIMIT_MPS2 = 1000.0
#: No flight is planned that takes longer than this [s] (11.6 days; the audit samples
#: flights up to twice as long).
MAX_FLIGHT_S = 1.0e6

#: What a plan may give up when it cannot keep everything, in the default order
#: (strike zones and ``d_min`` are never given up): the arrival by ``T``, the
#: formation's common arrival, ``L_max``, the area bounds.
RELAX_ARRIVAL = 'arrival'
RELAX_TIMING = 'formation_timing'
RELAX_LENGTH = 'path_length'
RELAX_BOUNDS = 'bounds'
RELAXATIONS = (RELAX_ARRIVAL, RELAX_TIMING, RELAX_LENGTH, RELAX_BOUNDS)
#: The replanner's last resort in flight, never configured: the goal itself (the
#: drones whose flight enters a known strike zone brake to a stop and hold).
RELAX_GOAL = 'goal'

#: Default dynamic limits, for drones like the paper's (about 15 m/s cruise).
MAX_SPEED_MPS = 25.0
MAX_ACCEL_MPS2 = 5.0

Point = Tuple[float, float]


@dataclass(frozen=True)
class Drone:
    """
    One drone of the formation.

    ``heading_rad`` is the initial heading [rad]; ``None`` means "pointing at
    the goal" (no turn constraint at the first node).
    """

    id: str  # noqa: A003
    start: Point
    goal: Point
    heading_rad: Optional[float] = None


@dataclass(frozen=True)
class Threat:
    """
    A circular pop-up threat.

    ``kind`` is ``'strike'`` (must never be entered) or ``'detection'``
    (may be crossed, the length inside it is the exposure).
    ``appear_s`` is the pop-up time [s] used by the threat publisher,
    ``disappear_s`` the time it goes away [s] (``None``: it stays).
    """

    id: str  # noqa: A003
    kind: str
    center: Point
    radius: float
    appear_s: float = 0.0
    disappear_s: Optional[float] = None


@dataclass(frozen=True)
class Bounds:
    """Axis-aligned rectangular flight area [m]."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float

    def contains(self, point: Point, margin: float = 0.0) -> bool:
        """Return True when ``point`` lies inside, ``margin`` [m] from the edges."""
        x, y = point
        return (self.x_min + margin <= x <= self.x_max - margin
                and self.y_min + margin <= y <= self.y_max - margin)

    def contains_all(self, xy: np.ndarray, margin: float = 0.0) -> bool:
        """Return True when every point of ``xy`` (n, 2) [m] lies inside (see :meth:`contains`)."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        return bool(np.all((xy[:, 0] >= self.x_min + margin) & (xy[:, 0] <= self.x_max - margin)
                           & (xy[:, 1] >= self.y_min + margin)
                           & (xy[:, 1] <= self.y_max - margin)))


@dataclass(frozen=True)
class PlannerConfig:
    """
    Settings of the planner, as opposed to the world it plans in.

    Attributes
    ----------
    method:
        ``'guided'`` (default: the paper's node iteration aimed at the next
        visible vertex of a global tangent-graph route) or ``'paper'`` (the
        paper's pure method: reference line straight to the goal).
    step_range:
        Random step length as fractions of the distance to the goal (the
        paper's ``[0.3, 0.5]``).
    max_nodes:
        Node cap per drone; reaching it is the failure ``node limit``.
    safety_margin_m:
        Inflation of every threat radius used while choosing node directions
        [m]; it leaves room for the cubic trajectory to round the corners.
    weights:
        Diagonal of the paper's ``E`` (one weight per drone); ``None`` is the
        identity.
    check_dt_s:
        Sampling step of the trajectory checks [s] (<= 0.1).
    max_speed_ratio:
        Time coordination may change a drone's speed on a segment by at most
        this factor over or under its nominal speed.
    attempts:
        How often the random stages are retried with fresh random steps
        before the plan fails (1 reproduces the paper's single run).
    relax:
        What the planner may give up, in this order, when the full plan
        fails (see ``RELAXATIONS``; leave one out to keep it strictly, e.g.
        without ``'arrival'`` a horizon too short at ``max_speed_mps`` is a
        failure instead of a late arrival). Strike zones and ``d_min`` are
        never given up.

    """

    method: str = METHOD_GUIDED
    step_range: Tuple[float, float] = (0.3, 0.5)
    max_nodes: int = 60
    safety_margin_m: float = 5.0
    weights: Optional[Tuple[float, ...]] = None
    check_dt_s: float = 0.1
    max_speed_ratio: float = 2.0
    attempts: int = 3
    relax: Tuple[str, ...] = RELAXATIONS


@dataclass(frozen=True)
class Scenario:
    """
    A planning problem: formation, threats and constraints.

    Attributes
    ----------
    horizon_s:
        ``T``, the time to reach the goals [s].
    min_separation_m:
        ``d_min`` between any two drones at any time [m].
    max_turn_rad:
        ``theta_r``, the heading change allowed per node [rad].
    max_path_length_m:
        ``L_max`` [m], ``None`` for no limit.
    eta:
        Weight of length against exposure in ``f_i = eta L_i + (1 - eta)
        L_equ`` (in [0, 1]).
    max_speed_mps, max_accel_mps2:
        The drones' dynamic limits [m/s], [m/s^2]: every flown trajectory
        keeps its speed and its acceleration (turns included) within them.
    min_speed_mps:
        Least flying speed [m/s] (fixed-wing drones; 0 for drones that can
        hover): the trajectory never flies slower, except a drone that starts
        from rest.

    """

    name: str
    drones: Tuple[Drone, ...]
    threats: Tuple[Threat, ...] = ()
    horizon_s: float = 150.0
    min_separation_m: float = 10.0
    max_turn_rad: float = 1.0471975511965976
    frame_id: str = 'map'
    bounds: Optional[Bounds] = None
    max_path_length_m: Optional[float] = None
    eta: float = 1.0
    max_speed_mps: float = MAX_SPEED_MPS
    max_accel_mps2: float = MAX_ACCEL_MPS2
    min_speed_mps: float = 0.0
    planner: PlannerConfig = field(default_factory=PlannerConfig)

    @property
    def strike_zones(self) -> Tuple[Threat, ...]:
        """Return the threats that must never be entered."""
        return tuple(t for t in self.threats if t.kind == STRIKE)

    @property
    def detection_zones(self) -> Tuple[Threat, ...]:
        """Return the threats that cost exposure when crossed."""
        return tuple(t for t in self.threats if t.kind == DETECTION)


@dataclass(frozen=True)
class Pose2D:
    """
    A drone's current planar state for a replan mid-flight ([m], [rad], [m/s]).

    ``heading_rad`` is the direction of flight (``None``: free, e.g. a
    drone on the ground); ``speed_mps`` the speed along it (``None``: at
    rest). A replan with both starts with exactly this velocity.
    """

    x: float
    y: float
    heading_rad: Optional[float] = None
    speed_mps: Optional[float] = None
