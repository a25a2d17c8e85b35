"""
Replanning in flight: a safe answer to every pop-up, handed over without a jump.

The drones fly a *committed* plan (curves on the mission clock). A replan
starts at a *handover* instant a little in the future (the planning and
transport latency): every drone's state there (position, heading, speed) is
read off its committed curve, the new plan starts from exactly that state,
and the drone flies the committed curve up to the handover and the new plan
after it (:class:`~.curves.Spliced`): no jump in position or velocity.

When the full replan fails, the replanner degrades in this order, cheapest
first, and says which step gave the plan (``Replan.step``):

1. ``full``: every drone replanned (the planner itself tries fresh random
   steps, ``PlannerConfig.attempts``).
2. ``partial``: only the drones whose committed flight the change touches
   (it enters a strike zone or the goal moved); the others keep their
   committed curves and are moving obstacles the replanned drones keep
   ``d_min`` from.
3. ``priority``: the touched drones one at a time, each against the kept
   drones and those already replanned.
4. ``evasive``: a touched drone that still has no plan first turns hard
   (onto headings away from the zone, tightest first), brakes to a stop, or
   brakes and turns on the tighter circle of a lower speed
   (:class:`~.escape.BrakeTurn`), then is planned; the lead-ins that keep
   out of every zone are tried first. Last, it *swerves*: it brakes and
   turns at once, with a constant acceleration of ``SWERVE_SHARE`` x
   ``max_accel_mps2`` against its flight (:class:`~.curves.Accelerating`),
   until it flies across its old direction, and is planned from there; or,
   after it, brakes straight to a stop and is planned from rest (turning on
   the spot where the turn at its speed would run into a zone).
5. What ``PlannerConfig.relax`` allows to give up, in its order: the
   arrival by ``T`` and the formation's common arrival (already inside each
   step), then ``path_length`` (``L_max``) and ``bounds``, each retried from
   step 2.
6. ``unavoidable``: a drone for which no evasion tried keeps out of a zone
   crosses it on the lead-in that spends the least length inside; the plan
   names the zone (``DronePlan.unavoidable``) and says so in its warnings,
   and whether the crossing is proven unavoidable (:func:`_proof_noted`).

7. ``hold``: a drone whose committed flight enters a known strike zone and
   that still has no plan at all (no route to its goal outside the zones,
   its goal inside one, no feasible direction) brakes to a stop outside
   every zone (straight, or after a swerve; one inside a zone that cannot
   stop outside it leaves by the soonest way out first) and holds there,
   short of its goal (``RELAX_GOAL``, ``Plan.held``), in the last step 2-6
   pass; the others are planned as before. A hovering drone is replanned
   again at the next change (the node also retries every
   ``retry_period_s`` while one holds). Inputs the planner refuses (a goal
   inside a zone, say) end the replan after step 1 only when no drone's
   committed flight enters a zone.

Steps 2-7 cost more time than the full replan. When the caller says how
late they may hand over (``ladder_handover``, a :class:`LadderSlot`), they
plan from that later instant, so that a drone still flies the committed
curve when the plan arrives and no jump is left for it to see. (A drone
that flies into a zone meanwhile would have flown there anyway: it has
nothing else to fly until the new plan arrives. Planning it from an earlier
state would only make it jump back.) Every second of that delay flies a
drone closer to the new zone, so the caller is asked for up to three
phases, each with its handover and the wall time to meet it:

- the *reflex* (:data:`LADDER_REFLEX`, about a millisecond a drone): every
  drone whose committed flight enters a strike zone brakes to a stop
  outside every zone and holds (step 7's stop), the others keep their
  flights; one too close to stop that no flight keeps out crosses where it
  is shortest and stops beyond it, and only one that may still evade (or
  finds no such crossing) is planned. It answers only when no other drone
  needs a new plan; the caller publishes it and replans at
  once from it (the held drones are then short of their goals: they are
  planned by step 2 on, and the reflex does not answer again, as no
  committed flight enters a zone any more);
- the *quick* ladder (:data:`LADDER_QUICK`): steps 2-7 from a near
  handover (most ladders end with a partial, priority or evasive plan
  within a few tens of milliseconds);
- only when the quick one ran out of time, the ladder *again*
  (:data:`LADDER_AGAIN`) from a later handover with the rest of the
  replan's budget.

Before all of it, when a drone outside every strike zone flies into one
within :data:`URGENT_S` of flight (a zone popped up close ahead), the
caller is asked for an *urgent* reflex (:data:`LADDER_URGENT`): the reflex
without any planning, before the full replan, from a handover that may be
earlier than ``handover_s`` (it takes milliseconds, the full replan tens of
them: at 15 m/s each 0.1 s is 1.5 m of braking room). A drone too close to
stop crosses on the lead-in with the least length inside (a braked turn or
the way out) and stops beyond it only when no flight
from its state keeps out (:func:`~.reach.proven_unavoidable`); one inside a
zone whose flight leaves it keeps that flight for now. It answers only when
a drone outside every zone stops outside them and could not from
``LadderSlot.fallback_s`` on (when the reflex after a failed full replan
would hand over; else the full replan's time costs nothing), and within
its budget; the caller publishes it and replans at once from it, as after
the reflex. When it does not answer, the full replan gets
``LadderSlot.full_budget_s`` of wall time, so that the reflex after it comes
by ``fallback_s`` even when planning is slow (a loaded machine): a full
replan cut short by it has failed, and the ladder goes on with the reflex.

A phase cut short by time gives no plan, never a graver one (a drone
crossing a zone it had no time to find a way around): its answer is used
only when no attempt in it was skipped or ran out of time and it ended
within its budget (on time for its handover). Only the last
phase answers with what it found in the replan's budget, as the ladder did
before (better than the committed flight into the zone).

Strike zones (but for step 6) and ``d_min`` are never given up. The result
is never less safe than the committed plan: when every step fails, the
replan fails with the reason and the caller keeps what it has.
"""

import dataclasses
from dataclasses import dataclass
import itertools
import math
from time import perf_counter
from typing import Any, Callable, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple

from formation_planner_ros.core import geometry
from formation_planner_ros.core.curves import (
    Accelerating, Curve, motions_flat, sample_times, sample_times_many, Shifted, Spliced,
    Straight, tail)
from formation_planner_ros.core.escape import BRAKE_SHARES, BrakeTurn, STOP, way_out
from formation_planner_ros.core.model import (
    Pose2D, RELAX_ARRIVAL, RELAX_BOUNDS, RELAX_GOAL, RELAX_LENGTH, Scenario, STRIKE, Threat)
from formation_planner_ros.core.planner import ESCAPE_CLEARANCE_FACTOR, plan
from formation_planner_ros.core.reach import proven_unavoidable
from formation_planner_ros.core.result import (
    CUT_SHORT, DronePlan, FAIL_INPUT, FAIL_NO_ROUTE, FAIL_PATH_LENGTH, FAIL_TIMEOUT, Plan,
    STATUS_FAILED, STATUS_OK)
from formation_planner_ros.core.speed_profile import fastest, is_flying, Limits, ProfileError
import numpy as np

STEP_FULL, STEP_PARTIAL, STEP_PRIORITY = 'full', 'partial', 'priority'
STEP_EVASIVE, STEP_UNAVOIDABLE = 'evasive', 'unavoidable'
STEP_HOLD = 'hold'
_GRAVITY = (STEP_PRIORITY, STEP_EVASIVE, STEP_UNAVOIDABLE, STEP_HOLD)
#: Evasive turns tried, relative to the heading away from the zone [rad].
EVASIVE_TURNS = tuple(math.radians(a) for a in (0.0, 20.0, 40.0, 60.0, 90.0, 120.0))
#: Evasive lead-ins that cross a zone tried for the least time inside, at most.
CROSSING_TRIES = 4
#: Drones that must cross a zone tried as the first to plan, at most (each a pass
#: over all the drones to replan).
FIRST_CROSSERS = 3
#: Lead-ins that keep out of every zone planned from, at most: in 30 close core missions
#: every evasive plan came from one of the first 6 (of up to 52); the drones that found
#: none tried them all (53 attempts, 0.33 s).
CLEAN_TRIES = 12
#: Directions of a swerve's acceleration, relative to the heading [rad] (both sides).
SWERVE_ANGLES = tuple(math.radians(a) for a in np.arange(90.0, 180.1, 2.5))
SWERVE_SHARE = 0.999        # of max_accel_mps2 a swerve brakes and turns with [-]
#: A swerve keeps this far out of every strike zone [m]: it is sampled every 0.05 s,
#: between which it leaves its chord by at most a_max dt^2 / 8 (1.6 mm at 5 m/s^2)
#: and a chord of at most 1.25 m (at 25 m/s) dips into a zone's circle of 40 m or
#: more by at most 4.9 mm. The safety gate checks the flown curve besides.
SWERVE_CLEARANCE_M = 0.01
SWERVE_REFINE = 3            # directions the grid is refined round when none is clear
SWERVE_TRIES = 4             # swerves planned from, most clearance first
SWERVE_ON_S = 5.0            # ... with this long straight on after it kept clear too [s]
SWERVE_DT_S = 0.05           # a swerve is checked at samples this far apart [s]
#: Sampling of a committed flight when checking it against a new threat set [s].
CHECK_DT_S = 0.1
#: Sampling of the check whether a new threat set touches a committed flight [s].
TOUCH_DT_S = 0.02
#: :func:`touched` checks the samples of a flight against the zones in windows this long.
TOUCH_WINDOW = 64
#: The braked turns a drone that cannot keep out of a zone may cross it by in the urgent
#: reflex: off the heading [rad], after braking to these shares of its speed [-].
THROUGH_TURNS = tuple(math.radians(a) for a in (120.0, 150.0))
THROUGH_SHARES = (0.25, 0.03)
#: A committed flight that enters a strike zone within this much flight [s] of the
#: handover asks for the reflex before the full replan (about 5 s of braking room at
#: cruise speed and 5 m/s^2, plus the time a full replan and its ladder take).
URGENT_S = 5.0


@dataclass(frozen=True)
class Committed:
    """
    What the drones fly now: a curve per drone, its time 0 at ``start_s`` [s].

    ``crosses`` names, per drone, the strike zones its flight was planned to
    cross (unavoidable, or caught inside: :attr:`Replan.crosses`).
    """

    curves: Mapping[str, Curve]
    start_s: float
    crosses: Mapping[str, Tuple[str, ...]] = dataclasses.field(default_factory=dict)

    def state(self, drone: str, at_s: float) -> Pose2D:
        """Return the drone's state at mission time ``at_s`` [s] on its curve."""
        xy, v, _ = self.curves[drone].kinematics(np.array([at_s - self.start_s]))
        return _pose(xy[0], v[0])

    def upcoming(self, drones: Sequence[str],
                 at_s: float) -> Dict[str, Tuple[np.ndarray, np.ndarray]]:
        """
        Return positions [m] and velocities [m/s] of each of ``drones`` over the next URGENT_S.

        Every CHECK_DT_S [s] from ``at_s`` [s] on (the first row: the state
        at ``at_s``, as :meth:`state` gives it), each flight's own numbers,
        all flights in one pass; drones without a curve are left out.
        """
        names = [d for d in drones if d in self.curves]
        t = np.arange(0.0, URGENT_S + CHECK_DT_S, CHECK_DT_S) + (at_s - self.start_s)
        bounds = np.arange(len(names) + 1) * len(t)
        xy, velocity = motions_flat([self.curves[d] for d in names], np.tile(t, len(names)),
                                    bounds)
        return {d: (xy[lo:hi], velocity[lo:hi])
                for d, lo, hi in zip(names, bounds[:-1], bounds[1:])}

    def rest(self, drone: str, at_s: float) -> Curve:
        """Return the drone's committed flight from ``at_s`` [s] on, as its time 0."""
        return Shifted(self.curves[drone], at_s - self.start_s)

    def rebase(self, at_s: float) -> 'Committed':
        """Return the same flights from ``at_s`` [s] on (what is behind is dropped)."""
        return Committed({d: tail(c, at_s - self.start_s) for d, c in self.curves.items()},
                         at_s, self.crosses)

    def short_of(self, goals: Mapping[str, Tuple[float, float]],
                 tolerance_m: float = 1.0) -> List[str]:
        """Return the drones whose flight ends farther than ``tolerance_m`` [m] from its goal."""
        return sorted(d for d, c in self.curves.items()
                      if d in goals and math.dist(c.end_xy, goals[d]) > tolerance_m)

    def drift_m(self, drone: str, at_s: float, pose: Pose2D) -> float:
        """Return how far [m] ``pose`` is from where the drone should be at ``at_s`` [s]."""
        xy = self.curves[drone](np.array([at_s - self.start_s]))[0]
        return float(math.hypot(pose.x - xy[0], pose.y - xy[1]))


def _pose(xy: np.ndarray, v: np.ndarray) -> Pose2D:
    """Return the state at position ``xy`` [m] flying at velocity ``v`` [m/s]."""
    speed = float(math.hypot(v[0], v[1]))
    heading = math.atan2(v[1], v[0]) if speed > 1e-9 else None
    return Pose2D(float(xy[0]), float(xy[1]), heading, speed if heading is not None else None)


@dataclass(frozen=True)
class Replan:
    """
    A replan's outcome.

    ``plan`` starts at ``handover_s`` [s] (mission time); ``flown`` is, per
    drone, what it flies from ``start_s`` [s] on: the committed prefix to the
    handover spliced to the new plan (kept drones: their committed curve).
    ``step`` names the ladder step that gave the plan, ``tried`` every step
    tried, ``kept`` the drones that keep their committed flight;
    ``states`` are the drones' states at the handover and ``horizon_s`` [s]
    the time to the goals the plan had from there; ``crosses`` the strike
    zones each drone's flight crosses as planned (it was caught inside, or
    named them unavoidable; a kept drone: its committed flight's), for
    :class:`Committed`; ``ladder`` the phase that
    gave the plan (:data:`LADDER_URGENT`, :data:`LADDER_REFLEX`,
    :data:`LADDER_QUICK`, :data:`LADDER_AGAIN`; ``None``: no ladder, or the
    caller gave no ``ladder_handover``). ``full_cut_s`` [s] (wall time) is
    set when the full replan ran past the time the urgent reflex left it
    (``LadderSlot.full_budget_s``): how long after the replan's start it was
    cut short or ended late. It needed more than it was given, so a caller
    that derives that time from recent latencies should count a longer one.
    """

    plan: Plan
    handover_s: float
    start_s: float
    flown: Dict[str, Curve]
    step: str
    tried: Tuple[str, ...]
    kept: Tuple[str, ...] = ()
    replanned: Tuple[str, ...] = ()
    states: Mapping[str, Pose2D] = dataclasses.field(default_factory=dict)
    horizon_s: Optional[float] = None
    ladder: Optional[str] = None
    crosses: Mapping[str, Tuple[str, ...]] = dataclasses.field(default_factory=dict)
    full_cut_s: Optional[float] = None

    @property
    def ok(self) -> bool:
        """Return True when there is a new safe plan to fly."""
        return self.plan.ok


@dataclass(frozen=True)
class LadderSlot:
    """
    When the replan ladder hands over (``handover_s`` [s]), its time to the goals from there.

    ``horizon_s`` [s] (``None``: the scenario's); ``budget_s`` [s] is the
    wall time the ladder may plan to be on time for the handover (``None``:
    the rest of the replan's budget). ``fallback_s`` [s] (the urgent reflex
    only) is when the reflex after a failed full replan would hand over: a
    drone that can still stop outside the zones from there does not need
    the urgent one. ``full_budget_s`` [s] (the urgent reflex only) is the
    wall time the full replan may then take for that to hold: a full replan
    still running then is cut short, and the ladder (the reflex first)
    answers (``None``: the rest of the replan's budget).
    """

    handover_s: float
    horizon_s: Optional[float]
    budget_s: Optional[float] = None
    fallback_s: Optional[float] = None
    full_budget_s: Optional[float] = None


#: The ladder phases a ``ladder_handover`` callback is asked for (see the module docstring).
LADDER_REFLEX, LADDER_QUICK, LADDER_AGAIN = 'reflex', 'quick', 'again'
#: The reflex asked for before the full replan, when a drone flies into a zone soon.
LADDER_URGENT = 'urgent'


class _Moot(Exception):
    """The caller cut the replan short: unwinds whatever step plans, up to :func:`replan`."""


def ahead(pose: Pose2D, seconds: float) -> Pose2D:
    """Return where a drone flying straight on at its speed is ``seconds`` [s] later."""
    if pose.heading_rad is None or not pose.speed_mps:
        return pose
    step = pose.speed_mps * seconds
    return Pose2D(pose.x + step * math.cos(pose.heading_rad),
                  pose.y + step * math.sin(pose.heading_rad), pose.heading_rad, pose.speed_mps)


def _from_measured(curve: Curve, state: Pose2D, handover_s: float,
                   measured_s: Optional[float], start_s: float) -> Curve:
    """
    Return a plan from a measured state on the clock of ``start_s`` [s].

    Before the handover the drone flies straight on at its measured velocity
    from where it was measured (at ``measured_s``), so the published path
    has no gap and no jump in velocity at the handover.
    """
    back = 0.0 if measured_s is None else max(0.0, handover_s - measured_s)
    flown: Curve = curve
    if back > 0.0 and state.heading_rad is not None and state.speed_mps:
        v = state.speed_mps * np.array([math.cos(state.heading_rad),
                                        math.sin(state.heading_rad)])
        prefix = Straight(np.array([state.x, state.y]) - back * v, v, back)
        flown = Spliced(prefix, curve, back)
        return Shifted(flown, start_s - (handover_s - back))
    return Shifted(flown, start_s - handover_s) if start_s != handover_s else flown


def measured_states(committed: Optional[Committed], poses: Mapping[str, Pose2D], now_s: float,
                    latency_s: float, tolerance_m: float) -> Dict[str, Pose2D]:
    """
    Return the drones to replan from their measured poses, at the handover ``latency_s`` ahead.

    A drone that flies its committed curve (within ``tolerance_m`` [m] of where
    it should be at ``now_s`` [s]) is replanned from that curve instead, so
    its new path continues the old one exactly; a drone without a committed
    curve, or off it, from its measured pose, flown straight on to the
    handover.
    """
    out = {}
    for drone, pose in poses.items():
        if (committed is None or drone not in committed.curves
                or committed.drift_m(drone, now_s, pose) > tolerance_m):
            out[drone] = ahead(pose, latency_s)
    return out


def touched(scenario: Scenario, committed: Committed, at_s: float) -> List[str]:
    """Return the drones whose committed flight from ``at_s`` [s] the scenario refuses."""
    circles = geometry.circles_array(scenario.strike_zones)
    out = []
    for d in scenario.drones:
        if d.id not in committed.curves:
            out.append(d.id)
            continue
        rest = committed.rest(d.id, at_s)
        if _off_goal(rest, d.goal) or _near_zone(rest, circles) or _too_long(scenario, rest):
            out.append(d.id)
    return out


def _too_long(world: Scenario, flight: Curve) -> bool:
    """Return True when ``flight`` is longer than the scenario's ``L_max`` (sampled)."""
    if world.max_path_length_m is None:
        return False
    _, xy = flight.sample(CHECK_DT_S)
    return float(np.hypot(*np.diff(xy, axis=0).T).sum()) > world.max_path_length_m


def _off_goal(flight: Curve, goal) -> bool:
    """Return True when ``flight`` ends elsewhere than at ``goal`` [m] (short, or it moved)."""
    return bool(np.hypot(*(flight.end_xy - np.asarray(goal))) > 1e-6)


def _near_zone(flight: Curve, circles: np.ndarray) -> bool:
    """Return True when ``flight`` comes within a sample step of one of ``circles``."""
    if not len(circles):
        return False
    # flight.sample(TOUCH_DT_S) and flight.velocity at its times, from one lookup
    t = sample_times(flight.arrival_s, TOUCH_DT_S)
    xy, velocity, _ = flight.kinematics(t)
    xy[0], xy[-1] = flight.start_xy, flight.end_xy
    speed = np.hypot(*velocity.T)
    slack = 0.5 * TOUCH_DT_S * (float(speed.max()) if len(speed) else 0.0) + 1e-6
    return _comes_within(xy, circles, slack)


def _comes_within(xy: np.ndarray, circles: np.ndarray, slack: float) -> bool:
    """
    Return True when a point of ``xy`` [m] lies within ``radius + slack`` [m] of a circle.

    ``circles`` is ``(k, 3)`` ``[cx, cy, radius]``. Exactly ``hypot(x - cx,
    y - cy) < radius + slack`` for some point and circle, computed only for
    the windows of :data:`TOUCH_WINDOW` points whose bounding box comes within
    a metre more of the circle along both axes: a point of another window is
    farther than that along one axis, so farther in all.
    """
    starts = np.arange(0, len(xy), TOUCH_WINDOW)
    lo = np.minimum.reduceat(xy, starts)                 # (w, 2) per window
    hi = np.maximum.reduceat(xy, starts)
    reach = circles[:, 2] + slack                        # (k,)
    centre = circles[:, :2]
    gap = np.maximum(np.maximum(lo[:, None, :] - centre[None], centre[None] - hi[:, None, :]),
                     0.0)                                # (w, k, 2)
    near = np.all(gap < reach[None, :, None] + 1.0, axis=2)
    for w, k in zip(*np.nonzero(near)):
        part = xy[starts[w]:starts[w] + TOUCH_WINDOW]
        if np.any(np.hypot(part[:, 0] - centre[k, 0], part[:, 1] - centre[k, 1]) < reach[k]):
            return True
    return False


def _arrive_late(kept: Mapping[str, Curve], horizon_s: Optional[float]) -> List[str]:
    """Return the kept flights that arrive after ``horizon_s`` [s] (the audit's tolerance)."""
    if horizon_s is None:
        return []
    limit = horizon_s + 1e-9 * max(1.0, horizon_s)
    return [d for d, curve in kept.items() if curve.arrival_s > limit]


def _sub(scenario: Scenario, names: Sequence[str]) -> Scenario:
    return dataclasses.replace(scenario, drones=tuple(d for d in scenario.drones
                                                      if d.id in names))


def _merge(scenario: Scenario, parts: Sequence[Plan], kept: Mapping[str, Curve],
           started: float, horizon_s: Optional[float] = None) -> Plan:
    """
    Return one ok plan of every drone: the replanned ones and the kept ones.

    A kept flight that arrives after ``horizon_s`` [s] (an earlier replan
    gave the arrival by ``T`` up, or the horizon shrank) gives it up in this
    plan too where ``relax`` allows it, and says so; one that ends short of
    its goal (a drone that holds there) gives the goal up.
    """
    by_id = {d.id: d for p in parts for d in p.drones}
    drones = []
    short: List[str] = []
    for d in scenario.drones:
        if d.id in by_id:
            drones.append(by_id[d.id])
        else:
            curve = kept[d.id]
            _, xy = curve.sample(CHECK_DT_S)
            length = float(np.hypot(*np.diff(xy, axis=0).T).sum())
            drones.append(DronePlan(d.id, xy[[0, -1]], curve, length, 0.0, length))
            if _off_goal(curve, d.goal):
                short.append(d.id)
    first = parts[0]
    warnings = tuple(w for p in parts for w in p.warnings) + tuple(
        f'{d}: keeps its flight, which ends at ({kept[d].end_xy[0]:.1f}, '
        f'{kept[d].end_xy[1]:.1f}), not at its goal' for d in short)
    relaxed = tuple(dict.fromkeys([r for p in parts for r in p.relaxed]
                                  + ([RELAX_GOAL] if short else [])))
    late = _arrive_late(kept, horizon_s) if RELAX_ARRIVAL in scenario.planner.relax else []
    if late:
        relaxed = tuple(dict.fromkeys(relaxed + (RELAX_ARRIVAL,)))
        warnings += tuple(f'{d}: keeps its flight, which arrives {kept[d].arrival_s:.1f} s '
                          f'from now, after the {horizon_s:.1f} s left: gave up the arrival'
                          for d in late)
    held = tuple(d for p in parts for d in p.held) + tuple(short)
    return dataclasses.replace(first, drones=tuple(drones), warnings=warnings, relaxed=relaxed,
                               held=held, planning_time_s=perf_counter() - started)


def _away_headings(scenario: Scenario, state: Pose2D) -> List[float]:
    """Return evasive headings [rad]: away from the nearest zone ahead, tightest turn first."""
    heading = state.heading_rad or 0.0
    zones = [t for t in scenario.threats if t.kind == STRIKE]
    side = 1.0
    if zones:
        rel = np.array([np.subtract(z.center, (state.x, state.y)) for z in zones])
        dist = np.hypot(rel[:, 0], rel[:, 1]) - np.array([z.radius for z in zones])
        k = int(np.argmin(dist))
        bearing = math.atan2(rel[k, 1], rel[k, 0])
        side = -1.0 if math.remainder(bearing - heading, 2.0 * math.pi) > 0.0 else 1.0
    out = []
    for turn in EVASIVE_TURNS:
        out.append(heading + side * turn)
        if turn > 0.0:
            out.append(heading - side * turn)
    return out


def _zone_distance(world: Scenario, state: Optional[Pose2D]) -> float:
    """Return how far [m] a drone is from the nearest strike zone's edge (nearest first)."""
    zones = [t for t in world.threats if t.kind == STRIKE]
    if state is None or not zones:
        return math.inf
    return min(math.dist((state.x, state.y), z.center) - z.radius for z in zones)


def _inside_m(world: Scenario, curve: Curve) -> float:
    """Return the length [m] of a flight inside strike zones (sampled)."""
    _, xy = curve.sample(CHECK_DT_S)
    inside = np.zeros(len(xy), dtype=bool)
    for z in world.threats:
        if z.kind == STRIKE:
            inside |= np.hypot(xy[:, 0] - z.center[0], xy[:, 1] - z.center[1]) < z.radius
    step = np.hypot(*np.diff(xy, axis=0).T)
    return float(step[inside[1:] | inside[:-1]].sum())


def _evasive_leads(world: Scenario, state: Pose2D) -> List[object]:
    """
    Return the evasive lead-ins of a flying drone, those that keep out of every zone first.

    The candidates are the turns away from the zone (:func:`_away_headings`),
    a stop, and braked turns onto the turned headings; the ones whose
    lead-in enters no zone keep their order, the rest follow by the length
    they enter: at most :data:`CLEAN_TRIES` and :data:`CROSSING_TRIES` of them.
    """
    turns = _away_headings(world, state)
    candidates: List[object] = list(turns) + [STOP]
    candidates += [BrakeTurn(psi, k) for k in BRAKE_SHARES for psi in turns[1:]]
    strike = geometry.circles_array(world.strike_zones)
    clearance = ESCAPE_CLEARANCE_FACTOR * world.planner.safety_margin_m
    xy = np.array([state.x, state.y])
    clean: List[object] = []
    crossing: List[Tuple[float, int, object]] = []
    for n, psi in enumerate(candidates):
        lead = way_out(xy, state.heading_rad, state.speed_mps or 0.0, strike, clearance,
                       world.bounds, Limits.of(world), psi)
        if lead is None:
            continue
        if lead.entered_m <= 0.0:
            clean.append(psi)
        else:
            crossing.append((lead.entered_m, n, psi))
    return clean[:CLEAN_TRIES] + [psi for _, _, psi in sorted(crossing)[:CROSSING_TRIES]]


def _swerves(world: Scenario, state: Pose2D, fixed: Sequence[Tuple[str, Curve]] = ()
             ) -> List[Accelerating]:
    """
    Return the swerves of a flying drone that keep out of every zone, most clearance first.

    A swerve accelerates with ``SWERVE_SHARE`` x ``max_accel_mps2`` in a fixed
    direction (:data:`SWERVE_ANGLES` off the heading, against the flight)
    until its velocity is square to that direction: its slowest point. It
    counts as clear when it and :data:`SWERVE_ON_S` of straight flight after
    it keep :data:`SWERVE_CLEARANCE_M` from every zone, inside the area, and
    the swerve keeps ``d_min`` from the ``fixed`` drones. When no direction
    of the grid is clear, the grid is refined (:data:`SWERVE_REFINE`) round
    the directions that came closest: a zone that popped up just ahead may
    leave a way past of a few centimetres. Those whose straight flight on
    keeps ``d_min`` from the ``fixed`` drones come first.
    """
    heading, speed = state.heading_rad or 0.0, state.speed_mps or 0.0
    v = speed * np.array([math.cos(heading), math.sin(heading)])
    accel = SWERVE_SHARE * world.max_accel_mps2
    strike = geometry.circles_array(world.strike_zones)
    on_t = np.linspace(0.0, SWERVE_ON_S, 50)

    def measure(directions: Sequence[Tuple[float, float]]) -> List[Optional[tuple]]:
        """
        Return ``(clearance [m], swerve, t, xy, flight on)`` of each ``(angle, side)``.

        ``None`` for a direction without a swerve (too short, too slow at its
        end). The swerves are sampled every :data:`SWERVE_DT_S` and checked in
        one pass: the numbers of ``Accelerating.sample`` and ``velocity``, bit
        for bit.
        """
        out: List[Optional[tuple]] = [None] * len(directions)
        made = []       # (index, swerve, its end velocity)
        for i, (angle, side) in enumerate(directions):
            u = np.array([math.cos(heading + side * angle), math.sin(heading + side * angle)])
            duration = -float(v @ u) / accel
            if duration <= 1e-3 or (side < 0.0 and angle >= math.pi - 1e-9):
                continue
            swerve = Accelerating(np.array([state.x, state.y]), v, duration, accel * u)
            end_v = v + duration * swerve.accel_mps2
            if float(np.hypot(*end_v)) < world.min_speed_mps:
                continue
            made.append((i, swerve, end_v))
        if not made:
            return out
        durations = np.array([s.duration_s for _, s, _ in made])
        times, bounds = sample_times_many(durations, SWERVE_DT_S)
        sizes = np.diff(bounds)
        t_all = np.clip(times, 0.0, np.repeat(durations, sizes))[:, None]
        a_all = np.repeat([s.accel_mps2 for _, s, _ in made], sizes, axis=0)
        origin = np.array([state.x, state.y])
        xy_all = origin + t_all * v + 0.5 * t_all * t_all * a_all
        xy_all[bounds[:-1]] = origin
        # and the planner needs room to fly on from where each ends
        on_all = xy_all[bounds[1:] - 1][:, None, :] + on_t[None, :, None] * np.array(
            [e for _, _, e in made])[:, None, :]
        if len(strike):
            gaps = np.minimum(
                np.minimum.reduceat(geometry.points_clearance_each(xy_all, strike).min(axis=1),
                                    bounds[:-1]),
                geometry.points_clearance_each(on_all.reshape(-1, 2), strike).min(
                    axis=1).reshape(len(made), -1).min(axis=1))
        else:
            gaps = np.full(len(made), math.inf)
        for (i, swerve, _), lo, hi, on, gap in zip(made, bounds[:-1], bounds[1:], on_all, gaps):
            out[i] = (float(gap), swerve, times[lo:hi], xy_all[lo:hi], on)
        return out

    grid = [(angle, side) for angle in SWERVE_ANGLES for side in (1.0, -1.0)]
    measured = [(m, a, sd) for (a, sd), m in zip(grid, measure(grid)) if m is not None]
    if measured and max(m[0] for m, _, _ in measured) <= SWERVE_CLEARANCE_M:
        closest = sorted(measured, key=lambda m: -m[0][0])[:SWERVE_REFINE]
        step = SWERVE_ANGLES[1] - SWERVE_ANGLES[0]
        finer = [(float(a), side) for _, angle, side in closest
                 for a in angle + np.linspace(-step, step, 21)]
        clamped = [(min(max(a, SWERVE_ANGLES[0]), math.pi), side) for a, side in finer]
        for (a, side), m in zip(finer, measure(clamped)):
            if m is not None:
                measured.append((m, a, side))
    clear = sorted((m for m, _, _ in measured if m[0] > SWERVE_CLEARANCE_M),
                   key=lambda m: -m[0])
    first: List[Accelerating] = []     # their flight on keeps d_min from the fixed drones
    later: List[Accelerating] = []
    for _, swerve, t, xy, on in clear:     # the drones are checked only as far as needed
        if world.bounds is not None and not (world.bounds.contains_all(xy)
                                             and world.bounds.contains_all(on)):
            continue
        if _near_fixed(fixed, t, xy, world.min_separation_m):
            continue
        close_on = _near_fixed(fixed, swerve.duration_s + on_t, on, world.min_separation_m)
        (later if close_on else first).append(swerve)
        if len(first) >= SWERVE_TRIES:
            break
    return (first + later)[:SWERVE_TRIES]


def _near_fixed(fixed: Sequence[Tuple[str, Curve]], t: np.ndarray, xy: np.ndarray,
                d_min: float) -> bool:
    """Return True when ``xy`` [m] at ``t`` [s] comes within ``d_min`` [m] of a fixed curve."""
    return any(np.hypot(*(curve(t) - xy).T).min() < d_min for _, curve in fixed)


def _brake(at: np.ndarray, v: np.ndarray, accel: float) -> Accelerating:
    """Return the straight stop from ``at`` [m], ``v`` [m/s] with ``accel`` [m/s^2]."""
    speed = max(float(np.hypot(*v)), 1e-12)
    return Accelerating(at, v, speed / accel, -accel * v / speed)


def _then_stop(swerve: Accelerating, accel: float) -> Spliced:
    """Return ``swerve`` followed by the straight stop from where it ends."""
    end_v = swerve.velocity(np.array([swerve.duration_s]))[0]
    return Spliced(swerve, _brake(swerve.end_xy, end_v, accel), swerve.duration_s)


def _swerve_to_stop(world: Scenario, swerve: Accelerating,
                    fixed: Sequence[Tuple[str, Curve]]) -> Optional[Spliced]:
    """
    Return ``swerve`` followed by a straight stop, or None.

    None when the drone cannot hover or the stop comes within
    :data:`SWERVE_CLEARANCE_M` of a strike zone, leaves the area or comes
    within ``d_min`` of a ``fixed`` drone. Planned from rest, the drone may
    then turn any way, where the turn at its speed after the swerve ran
    into a zone.
    """
    if world.min_speed_mps > 0.0:
        return None
    stopped = _then_stop(swerve, SWERVE_SHARE * world.max_accel_mps2)
    t, xy = stopped.second.sample(0.05)
    strike = geometry.circles_array(world.strike_zones)
    if len(strike) and geometry.points_clearance_each(xy, strike).min() <= SWERVE_CLEARANCE_M:
        return None
    if world.bounds is not None and not world.bounds.contains_all(xy):
        return None
    if _near_fixed(fixed, t + swerve.duration_s, xy, world.min_separation_m):
        return None
    return stopped


def _after_swerve(swerve: Curve, result: Plan) -> Plan:
    """Return ``result`` flown after ``swerve`` (perhaps with its stop)."""
    t, xy = swerve.sample(0.05)
    dp = result.drones[0]
    length = float(np.hypot(*np.diff(xy, axis=0).T).sum())
    flown = dataclasses.replace(
        dp, trajectory=Spliced(swerve, dp.trajectory, swerve.arrival_s),
        waypoints=np.vstack([xy[:1], dp.waypoints]), length_m=dp.length_m + length)
    stops = ', then stops,' if isinstance(swerve, Spliced) else ''
    note = (f'{dp.id}: swerves for {swerve.arrival_s:.1f} s (brakes and turns at once){stops} '
            'before its plan')
    return dataclasses.replace(result, drones=(flown,), warnings=result.warnings + (note,))


def _turn_away(world: Scenario, drone: str, state: Optional[Pose2D], fixed, attempt,
               allow_unavoidable: bool) -> Tuple[Optional[Plan], str]:
    """
    Return a plan of one drone that first turns away, and how (``evasive``/``unavoidable``).

    Every evasive lead-in is tried (:func:`_evasive_leads`); the first plan
    that avoids every zone wins. Otherwise, when allowed, the plan that
    crosses the zones it cannot keep out of with the least length inside.
    """
    crossing: List[Tuple[float, int, Plan]] = []
    # one random try per turn: the turns themselves are the alternatives
    world = dataclasses.replace(world, planner=dataclasses.replace(world.planner, attempts=1))
    headings: List[object] = []
    if state is not None and state.heading_rad is not None and (state.speed_mps or 0.0) > 0.0:
        headings = _evasive_leads(world, state)
    for psi in headings + [None]:
        result = attempt(STEP_EVASIVE if psi is not None else STEP_UNAVOIDABLE, world,
                         [drone], fixed, {drone: psi})
        if result is None:
            continue
        if not result.drones[0].unavoidable and not result.drones[0].caught_in:
            return result, STEP_EVASIVE
        crossing.append((_inside_m(world, result.drones[0].trajectory), len(crossing),
                         result))
    swerves = _swerves(world, state, fixed) if headings and state is not None else []
    # each swerve flown on at its speed, then each braked to a stop after it
    stops = (_swerve_to_stop(world, swerve, fixed) for swerve in swerves)
    for swerve in itertools.chain(swerves, (stop for stop in stops if stop is not None)):
        result = attempt(STEP_EVASIVE, world, [drone], fixed, None, swerve)
        if result is not None and not result.drones[0].unavoidable \
                and not result.drones[0].caught_in:
            return _after_swerve(swerve, result), STEP_EVASIVE
    if crossing and allow_unavoidable:
        return _proof_noted(world, state, min(crossing)[2]), STEP_UNAVOIDABLE
    return None, STEP_UNAVOIDABLE


def _proven(world: Scenario, state: Pose2D, entering: bool = False) -> bool:
    """
    Return True when no flight from ``state`` keeps out of every strike zone (proven).

    With ``entering``, of the zones it is not inside: that entering one of
    them is unavoidable (a zone it is in holds it already, trivially).
    """
    v = (state.speed_mps or 0.0) * np.array([math.cos(state.heading_rad or 0.0),
                                             math.sin(state.heading_rad or 0.0)])
    zones = [z for z in world.strike_zones if not entering
             or math.hypot(state.x - z.center[0], state.y - z.center[1]) >= z.radius]
    return proven_unavoidable(np.array([state.x, state.y]), v, zones, world.max_accel_mps2)


def _proof_noted(world: Scenario, state: Optional[Pose2D], result: Plan) -> Plan:
    """
    Return the crossing ``result`` with a warning that says whether its crossing is proven.

    Proven (:func:`~.reach.proven_unavoidable`): no flight from the drone's
    state keeps out of every strike zone. Otherwise no evasion tried keeps
    out, but one the planner does not fly may exist: the warning says so.
    """
    drone = result.drones[0]
    zones = ', '.join(drone.unavoidable)
    if state is not None and _proven(world, state, entering=True):
        note = (f'{drone.id}: proven unavoidable: no flight from its state keeps out of '
                f'every strike zone')
    else:
        note = (f'{drone.id}: strike zone {zones} is not proven unavoidable: no evasion tried '
                f'keeps out of it, but one the planner does not fly may')
    return dataclasses.replace(result, warnings=result.warnings + (note,))


def replan(scenario: Scenario, committed: Optional[Committed], handover_s: float,
           poses: Optional[Mapping[str, Pose2D]] = None, seed: int = 0,
           horizon_s: Optional[float] = None, time_budget_s: Optional[float] = None,
           others: Sequence[Tuple[str, Curve]] = (), plan_fn: Callable[..., Plan] = plan,
           measured_s: Optional[float] = None,
           ladder_handover: Optional[Callable[[str], Optional[LadderSlot]]] = None,
           cancelled: Optional[Callable[[], bool]] = None) -> Replan:
    """
    Replan the formation from the handover instant ``handover_s`` [s]; see the module docstring.

    ``committed`` is what the drones fly now (``None`` before the first
    plan: then ``poses`` or the scenario's starts are used). ``poses``
    override a drone's state at the handover (a drone that does not track
    its plan). ``horizon_s`` [s] is the time left to the goals at the
    handover; ``others`` are moving obstacles (other formations) on the
    handover's clock. ``measured_s`` [s] is when ``poses`` were measured
    (they are given at the handover, flown straight on since): a drone
    planned from its pose flies that straight line up to the handover.
    ``plan_fn`` plans one step (default
    :func:`~formation_planner_ros.core.planner.plan`). ``ladder_handover``,
    called with :data:`LADDER_URGENT` before the full replan when a drone
    flies into a zone soon (see the module docstring), and when the full
    replan failed with :data:`LADDER_REFLEX`, then
    :data:`LADDER_QUICK` (and :data:`LADDER_AGAIN` when the quick ladder
    ran out of its time), returns the :class:`LadderSlot` of that phase, or
    ``None`` to skip it (the caller knows how its mission clock counts);
    when its instant is later than ``handover_s``, the phase plans from
    there (``others`` moved with it, a drone planned from its pose flown
    straight on to it). Without it the ladder runs once, from
    ``handover_s``, and there is no reflex. Once ``cancelled()`` returns
    True (newer input makes the answer moot), the running attempt stops at
    its next stage (``plan_fn`` is given ``cancelled``), the reflex and the
    ladder at their next step, no phase starts, and the replan fails as out
    of time (:data:`~.result.CUT_SHORT`). Never
    raises, except when ``plan_fn`` raises or returns something that is not
    a plan.
    """
    started = perf_counter()
    deadline = None if time_budget_s is None else started + time_budget_s
    states: Dict[str, Pose2D] = {}
    upcoming: Dict[str, Tuple[np.ndarray, np.ndarray]] = {}
    if committed is not None:       # the handover states, and the flights on (urgent)
        upcoming = committed.upcoming([d.id for d in scenario.drones], handover_s)
        states = {d: _pose(xy[0], v[0]) for d, (xy, v) in upcoming.items()}
    states.update(poses or {})
    names = [d.id for d in scenario.drones]
    tried: List[str] = []
    failure: Optional[Plan] = None
    seen: List[Plan] = []           # every failed attempt (what may be worth relaxing)

    phase_deadline: Optional[float] = None      # the ladder phase's, when it runs
    cut = False         # an attempt of the phase was skipped or ran out of time
    full_cut_s: Optional[float] = None          # see Replan.full_cut_s

    def limit() -> Optional[float]:
        """Return the instant (perf_counter [s]) the current attempts must end by."""
        if cancelled is not None and cancelled():
            return started              # past: nothing more is tried
        if phase_deadline is None or deadline is None:
            return deadline if phase_deadline is None else phase_deadline
        return min(deadline, phase_deadline)

    def moot() -> bool:
        """Return True once the caller has cut the replan short (nothing more is planned)."""
        return cancelled is not None and cancelled()

    def left() -> Optional[float]:
        end = limit()
        return None if end is None else max(end - perf_counter(), 1e-3)

    def attempt(step: str, world: Scenario, which: Sequence[str],
                fixed: Sequence[Tuple[str, Curve]],
                leads: Optional[Mapping[str, object]] = None,
                swerve: Optional[Curve] = None) -> Optional[Plan]:
        """Plan ``which``; with a ``swerve`` (one drone) from where the swerve ends."""
        nonlocal failure, cut
        if moot():
            raise _Moot()
        end = limit()
        if end is not None and perf_counter() > end:
            cut = True
            return None
        if step not in tried:
            tried.append(step)
        poses = {d: states[d] for d in which if d in states}
        horizon = horizon_s
        if swerve is not None:
            to = swerve.end_xy
            v = swerve.velocity(np.array([swerve.arrival_s]))[0]
            speed = float(math.hypot(v[0], v[1]))
            poses = {which[0]: Pose2D(float(to[0]), float(to[1]),
                                      math.atan2(v[1], v[0]) if speed > 0.0 else None, speed)}
            fixed = [(n, Shifted(c, swerve.arrival_s)) for n, c in fixed]
            horizon = None if horizon_s is None else max(horizon_s - swerve.arrival_s, 1.0)
        result = plan_fn(_sub(world, which), seed=seed, poses=poses, horizon_s=horizon,
                         time_budget_s=left(), fixed=fixed, leads=leads, cancelled=cancelled)
        if not isinstance(result, Plan):
            raise TypeError(f'the planner returned {type(result).__name__}, not a Plan')
        if result.ok:
            return result
        cut = cut or result.failure_code == FAIL_TIMEOUT
        seen.append(result)
        if failure is None or failure.failure_code in (FAIL_TIMEOUT,):
            failure = result
        if moot():
            raise _Moot()
        return None

    def finish(step: str, result: Plan, kept: Mapping[str, Curve]) -> Replan:
        flown: Dict[str, Curve] = {}
        if committed is not None:
            start = committed.start_s
        else:
            start = handover_s if measured_s is None else min(measured_s, handover_s)
        for d in result.drones:
            if d.id in (poses or {}) and (committed is None or d.id not in kept):
                flown[d.id] = _from_measured(d.trajectory, states[d.id], handover_s,
                                             measured_s, start)
            elif committed is None:
                flown[d.id] = (d.trajectory if start == handover_s
                               else Shifted(d.trajectory, start - handover_s))
            elif d.id in kept:
                flown[d.id] = committed.curves[d.id]
            elif d.id not in committed.curves or d.id in (poses or {}):
                # planned from its measured state: the new plan from the handover on
                flown[d.id] = Shifted(d.trajectory, start - handover_s)
            else:
                flown[d.id] = Spliced(committed.curves[d.id], d.trajectory,
                                      handover_s - committed.start_s)
        crosses = {d.id: ((committed.crosses.get(d.id, ()) if committed is not None else ())
                          if d.id in kept else tuple(d.caught_in) + tuple(d.unavoidable))
                   for d in result.drones}
        return Replan(result, handover_s, start, flown, step, tuple(tried),
                      tuple(sorted(kept)), tuple(d for d in names if d not in kept), states,
                      horizon_s, crosses={d: z for d, z in crosses.items() if z},
                      full_cut_s=full_cut_s)

    at_full = (handover_s, horizon_s, dict(states), list(others), failure)

    def hand_over_at(slot: LadderSlot, earlier: bool = False) -> None:
        """
        Plan the ladder from ``slot``'s handover: where the drones will be then.

        Never before ``handover_s``, unless ``earlier`` and every drone is
        read off its committed flight (no ``poses``, no ``others``).
        """
        nonlocal handover_s, horizon_s, others, failure, cut
        handover_s, horizon_s, states0, others0, failure = at_full
        cut = False
        delay = slot.handover_s - handover_s
        if delay < 0.0 and not (earlier and committed is not None and not poses
                                and not others0):
            delay = 0.0
        states.update(states0)
        others = list(others0)
        if delay != 0.0:
            for d in names:
                if d in (poses or {}):
                    states[d] = ahead(states0[d], delay)
                elif committed is not None and d in committed.curves:
                    states[d] = committed.state(d, slot.handover_s)
            others = [(n, Shifted(c, delay)) for n, c in others0]
            horizon_s, handover_s = slot.horizon_s, float(slot.handover_s)

    def run_phase(phase: str, slot: LadderSlot, run: Callable[[], Optional[Replan]]
                  ) -> Optional[Replan]:
        """Return what ``run`` planned from ``slot``, as the phase's (``cut``: cut short)."""
        nonlocal phase_deadline, cut
        hand_over_at(slot, earlier=phase == LADDER_URGENT)
        phase_deadline = (None if slot.budget_s is None
                          else perf_counter() + max(slot.budget_s, 0.0))
        out = unless_moot(run)
        cut = cut or (phase_deadline is not None and perf_counter() > phase_deadline)
        phase_deadline = None       # late for its handover is cut short, too
        return None if out is None else dataclasses.replace(out, ladder=phase)

    def unless_moot(run: Callable[[], Optional[Any]]) -> Optional[Any]:
        """Return what ``run`` returns, or None once the caller cut the replan short."""
        try:
            return run()
        except _Moot:
            return None

    def out_of_time() -> bool:
        """Return True past the deadline, or when every attempt so far ran out of time."""
        end = limit()
        return (end is not None and perf_counter() > end) or (
            failure is not None and failure.failure_code == FAIL_TIMEOUT)

    def worth(item: str) -> bool:
        """Return True when giving ``item`` up could help: a failure named it."""
        if item == RELAX_LENGTH:
            return scenario.max_path_length_m is not None and any(
                p.failure_code == FAIL_PATH_LENGTH or 'L_max' in (p.failure or '')
                for p in seen)
        # a route may exist outside the area when none exists inside it
        return item == RELAX_BOUNDS and scenario.bounds is not None and any(
            'bounds' in (p.failure or '') or p.failure_code == FAIL_NO_ROUTE for p in seen)

    def ladder() -> Optional[Replan]:
        """Return the plan of the ladder's steps 2-7 from ``handover_s``, or None."""
        worlds = [scenario]
        for world in worlds:
            relaxed = _given_up(scenario, world)
            if world is worlds[-1]:   # what else may help, in the user's order
                for item in scenario.planner.relax:
                    if worth(item) and item not in relaxed:
                        worlds.append(dataclasses.replace(world, max_path_length_m=None)
                                      if item == RELAX_LENGTH
                                      else dataclasses.replace(world, bounds=None))
                        break
            result = _ladder(world, committed, handover_s, names, attempt, others, states,
                             allow_unavoidable=world is worlds[-1], out_of_time=out_of_time,
                             off_plan=tuple(poses or {}), horizon_s=horizon_s)
            if result is not None:
                step, parts, kept = result
                merged = _merge(scenario, parts, kept, started, horizon_s)
                if relaxed:
                    merged = dataclasses.replace(
                        merged, relaxed=tuple(dict.fromkeys(merged.relaxed + relaxed)),
                        warnings=merged.warnings + tuple(f'gave up {r} to find a safe plan'
                                                         for r in relaxed))
                return finish(step, merged, kept)
        return None

    def reflex(urgent: bool = False, fallback_s: Optional[float] = None) -> Optional[Replan]:
        """Return the plan in which the drones flying into a zone brake and hold, or None."""
        nonlocal cut

        def past() -> bool:
            if moot():
                raise _Moot()
            end = limit()
            return end is not None and perf_counter() > end

        if past():
            cut = True
            return None             # a part of the replan's budget, as every step
        found = _reflex(scenario, committed, handover_s, names, states, others,
                        tuple(poses or {}), attempt, horizon_s, urgent, past, fallback_s)
        if found is None:
            return None
        step, parts, kept = found
        return finish(step, _merge(scenario, parts, kept, started, horizon_s), kept)

    urgent = (ladder_handover(LADDER_URGENT) if ladder_handover is not None
              and _urgent(scenario, committed, handover_s, names, upcoming) else None)
    if urgent is not None:
        out = run_phase(LADDER_URGENT, urgent, lambda: reflex(True, urgent.fallback_s))
        if out is not None and not cut:
            return out
        handover_s, horizon_s, states0, others, _ = at_full     # as if it had not run
        states.update(states0)
        failure, cut = None, False
        seen.clear()
        if urgent.full_budget_s is not None:
            # the urgent reflex left the answer to the full replan on the promise that
            # the reflex after a failed one comes by fallback_s: a slow one is cut short
            phase_deadline = perf_counter() + max(urgent.full_budget_s, 0.0)
    full = unless_moot(lambda: attempt(STEP_FULL, scenario, names, others))
    late = phase_deadline is not None and perf_counter() > phase_deadline
    if phase_deadline is not None and (late or (full is None and cut)):
        full_cut_s = perf_counter() - started
    phase_deadline = None
    if full is not None and not late:
        return finish(STEP_FULL, full, {})
    no_plan = ('the full replan ended after the time the urgent reflex left it'
               if full is not None else 'planning time budget exceeded before the first '
               'replan attempt')
    if failure is not None and failure.failure_code == FAIL_INPUT and not _bound_in(
            scenario, committed, handover_s, names):
        # what the inputs refuse no step can plan; but a drone flying into a zone (one over
        # its goal, say) still brakes and holds on the ladder's last step
        return Replan(failure, handover_s, handover_s, {}, STEP_FULL, tuple(tried),
                      states=states, horizon_s=horizon_s, full_cut_s=full_cut_s)
    at_full = (handover_s, horizon_s, dict(states), list(others), failure)
    if ladder_handover is None:
        out = unless_moot(ladder)
        if out is not None:
            return out
    else:
        for phase in (LADDER_REFLEX, LADDER_QUICK, LADDER_AGAIN):
            if moot():
                break
            slot = ladder_handover(phase)
            if slot is None:
                continue
            out = run_phase(phase, slot, reflex if phase == LADDER_REFLEX else ladder)
            # a phase cut short answers only as the last one (better than flying into a zone)
            if out is not None and (not cut or phase == LADDER_AGAIN):
                return out
            if phase == LADDER_REFLEX:
                continue
            if not cut or (deadline is not None and perf_counter() > deadline):
                break       # it ran to its end: again would find the same
        handover_s, horizon_s, states0, _, _ = at_full   # the failure's: as the full replan's
        states.update(states0)
        if cut and failure is not None and failure.failure_code != FAIL_TIMEOUT:
            failure = dataclasses.replace(
                failure, failure_code=FAIL_TIMEOUT,
                failure=f'planning time budget exceeded in the ladder ({failure.failure})')
    if moot():
        no_plan = f'{CUT_SHORT} (the replan)'
        if failure is not None and not (failure.failure or '').startswith(CUT_SHORT):
            failure = None
    final = failure if failure is not None else Plan(
        scenario=scenario.name, status=STATUS_FAILED, seed=seed, planning_time_s=0.0,
        failure=no_plan, failure_code=FAIL_TIMEOUT, method=scenario.planner.method)
    return Replan(dataclasses.replace(final, planning_time_s=perf_counter() - started),
                  handover_s, handover_s, {}, tried[-1] if tried else STEP_FULL, tuple(tried),
                  states=states, horizon_s=horizon_s, full_cut_s=full_cut_s)


def _reflex(world: Scenario, committed: Optional[Committed], handover_s: float,
            names: Sequence[str], states: Mapping[str, Pose2D],
            others: Sequence[Tuple[str, Curve]], off_plan: Sequence[str], attempt,
            horizon_s: Optional[float] = None, urgent: bool = False,
            out_of_time: Callable[[], bool] = lambda: False,
            fallback_s: Optional[float] = None
            ) -> Optional[Tuple[str, List[Plan], Dict[str, Curve]]]:
    """
    Return ``(step, plans, kept curves)`` of the reflex: the drones flying into a zone stop.

    Every drone whose committed flight from ``handover_s`` [s] enters a
    strike zone brakes to a stop outside every zone (:func:`_hold_one`,
    nearest the zones first); one too close to stop outside crosses where
    it is shortest and stops beyond it (:func:`_through_one`) when no flight
    from its state keeps out (:func:`~.reach.proven_unavoidable`: planning
    could find it nothing better, and the reflex must not wait for that),
    and is planned against them otherwise, one at a time
    (:func:`_one_by_one`: priority, evasive, unavoidable), as is one that
    finds no such crossing; the others keep their flights.
    When ``urgent``, a drone inside a zone whose flight leaves it and keeps
    out keeps that flight for now (:func:`_out_on_its_flight`), and the
    reflex answers only when a drone outside every zone stops outside them
    and could not from ``fallback_s`` [s] on (the one thing the full
    replan's time would cost). ``None`` when no
    drone flies into a zone, when one finds nothing, when another one may
    not keep its flight (off its plan, near a zone, or it arrives after
    ``horizon_s`` [s] and ``relax`` keeps the arrival), or when
    ``out_of_time`` says so before a drone. A drone whose flight ends short
    of its goal (it holds there after an earlier reflex) keeps it
    (:func:`_merge` gives its goal up).
    """
    if committed is None or any(d not in committed.curves for d in names) or \
            any(d in off_plan for d in names):
        return None
    rests = {d: committed.rest(d, handover_s) for d in names}
    into = [d for d in names if _enters_zone(world, rests[d])]
    if not into:
        return None
    circles = geometry.circles_array(world.strike_zones)
    if any(_near_zone(rests[d], circles) or _too_long(world, rests[d])
           for d in names if d not in into):
        return None                 # the others (short of their goals, too) keep theirs
    kept = {d: rests[d] for d in names if d not in into}
    if RELAX_ARRIVAL not in world.planner.relax and _arrive_late(kept, horizon_s):
        return None                 # a kept flight would arrive after T
    fixed = list(kept.items()) + list(others)
    parts: List[Plan] = []
    close: List[str] = []
    saved = False           # a drone outside every zone stops outside them
    for drone in sorted(into, key=lambda d: _zone_distance(world, states.get(d))):
        if out_of_time():
            return None
        one = _out_on_its_flight(world, drone, rests[drone], horizon_s) if urgent else None
        if one is None:
            one = _hold_one(world, drone, states.get(drone), fixed)
            saved = saved or (one is not None and not one.drones[0].caught_in and (
                fallback_s is None or _hold_one(world, drone, committed.state(drone, fallback_s),
                                                fixed) is None))
        if one is None:
            close.append(drone)
            continue
        parts.append(one)
        fixed.append((drone, one.drones[0].trajectory))
    if urgent and not saved:
        return None             # nothing the full replan's time would cost
    # no flight keeps a proven one out: it crosses where it is shortest; the rest plan
    for drone in list(close):
        state = states.get(drone)
        if state is None or out_of_time():
            return None
        if not _proven(world, state):
            continue
        one = _through_one(world, drone, state, fixed)
        if one is None:
            continue                # no such way: it is planned, with the others
        close.remove(drone)
        parts.append(one)
        fixed.append((drone, one.drones[0].trajectory))
    if not close:
        return STEP_HOLD, parts, kept
    held = [(p.drones[0].id, p.drones[0].trajectory) for p in parts]
    rest = _one_by_one(world, close, kept, list(others) + held, states, attempt, True, {},
                       horizon_s=horizon_s)
    if rest is None or isinstance(rest, str):
        return None
    step, planned, _ = rest
    return (max(step, STEP_HOLD, key=_GRAVITY.index) if parts else step), parts + planned, kept


def _urgent(world: Scenario, committed: Optional[Committed], handover_s: float,
            names: Sequence[str],
            upcoming: Optional[Mapping[str, Tuple[np.ndarray, np.ndarray]]] = None) -> bool:
    """Return True when a drone outside every strike zone flies into one within URGENT_S."""
    return bool(bound_for(committed, world.strike_zones, handover_s, names, upcoming))


def bound_for(committed: Optional[Committed], zones: Sequence[Threat], at_s: float,
              names: Optional[Sequence[str]] = None,
              upcoming: Optional[Mapping[str, Tuple[np.ndarray, np.ndarray]]] = None
              ) -> List[str]:
    """
    Return the drones that fly into one of the strike ``zones`` within URGENT_S of ``at_s``.

    Each from outside every one of them, on its committed flight from
    ``at_s`` [s] (``names``: these drones only; ``upcoming``: their
    :meth:`Committed.upcoming` of ``at_s`` when known). A zone its flight was
    planned to cross (``Committed.crosses``) does not count: the replan that
    planned it knew it.
    """
    zones = [z for z in zones if z.kind == STRIKE]
    strike = geometry.circles_array(zones)
    if committed is None or not len(strike):
        return []
    ids = np.array([z.id for z in zones])
    drones = [d for d in (committed.curves if names is None else names) if d in committed.curves]
    if upcoming is None or not all(d in upcoming for d in drones):
        upcoming = committed.upcoming(drones, at_s)
    out = []
    for d in drones:
        inside = geometry.points_clearance_each(upcoming[d][0], strike) < 0.0
        crosses = committed.crosses.get(d, ())
        if not inside[0].any() and (inside[:, ~np.isin(ids, crosses)] if crosses else
                                    inside).any():
            out.append(d)
    return out


def _stops(world: Scenario, state: Pose2D) -> Iterator[Curve]:
    """
    Yield the ways of a flying drone to a stop: straight on, then after each swerve.

    (The swerves are worked out only when a caller asks past the straight stop.)
    """
    speed = state.speed_mps or 0.0
    here = np.array([state.x, state.y])
    if world.min_speed_mps > 0.0:
        return                  # it cannot hover
    if state.heading_rad is None or speed <= 0.0:
        yield Straight(here, np.zeros(2), 0.0)
        return
    accel = SWERVE_SHARE * world.max_accel_mps2
    strike = geometry.circles_array(world.strike_zones)
    if len(strike) and (geometry.points_clearance_each(here[None, :], strike) < 0.0).any():
        # caught inside a zone: out by the soonest way out, then to a stop
        limits = Limits.of(world)
        lead = way_out(here, state.heading_rad, speed, strike,
                       ESCAPE_CLEARANCE_FACTOR * world.planner.safety_margin_m, world.bounds,
                       limits)
        out = None
        try:
            if lead is not None:
                out = fastest(lead.path, limits, speed, 0.0).timed()
        except ProfileError:
            pass
        if out is not None:
            yield out

    yield _brake(here, speed * np.array([math.cos(state.heading_rad),
                                         math.sin(state.heading_rad)]), accel)
    for swerve in _swerves(world, state):
        yield _then_stop(swerve, accel)


def _bound_in(world: Scenario, committed: Optional[Committed], at_s: float,
              names: Sequence[str]) -> bool:
    """Return True when a drone's committed flight from ``at_s`` [s] enters a strike zone."""
    return committed is not None and any(
        _enters_zone(world, committed.rest(d, at_s)) for d in names if d in committed.curves)


def _enters_zone(world: Scenario, curve: Curve) -> bool:
    """Return True when ``curve`` comes inside a strike zone of ``world`` (sampled)."""
    strike = geometry.circles_array(world.strike_zones)
    if not len(strike):
        return False
    _, xy = curve.sample(CHECK_DT_S)
    return bool((geometry.points_clearance_each(xy, strike) < 0.0).any())


def _keep_one(world: Scenario, drone: str, flight: Curve,
              horizon_s: Optional[float] = None) -> Optional[Plan]:
    """
    Return the plan of a drone that finds no plan and keeps its safe ``flight``, or None.

    A flight that reaches the goal after ``horizon_s`` [s] gives the arrival
    up where ``relax`` allows it (elsewhere it is not kept: None), and one
    longer than ``L_max`` is not kept either (a flight short of the goal,
    a drone holding, has no arrival to keep).
    """
    _, xy = flight.sample(CHECK_DT_S)
    length = float(np.hypot(*np.diff(xy, axis=0).T).sum())
    goal = next(d.goal for d in world.drones if d.id == drone)
    short = math.dist(xy[-1], goal) > 1e-6
    if _too_long(world, flight) or (not short and RELAX_ARRIVAL not in world.planner.relax
                                    and _arrive_late({drone: flight}, horizon_s)):
        return None
    note = (f'{drone}: no safe plan reaches its goal; it keeps its flight'
            + (f', which ends at ({xy[-1][0]:.1f}, {xy[-1][1]:.1f})' if short else ''))
    late = (not short and RELAX_ARRIVAL in world.planner.relax
            and bool(_arrive_late({drone: flight}, horizon_s)))
    return Plan(scenario=world.name, status=STATUS_OK, seed=0, planning_time_s=0.0,
                drones=(DronePlan(drone, xy[[0, -1]], flight, length, 0.0, length),),
                method=world.planner.method, warnings=(note,),
                relaxed=(RELAX_GOAL,) if short else ((RELAX_ARRIVAL,) if late else ()),
                held=(drone,) if short else ())


def _hold_one(world: Scenario, drone: str, state: Optional[Pose2D],
              fixed: Sequence[Tuple[str, Curve]]) -> Optional[Plan]:
    """
    Return the plan of one drone that brakes to a stop outside every zone and holds, or None.

    The first of :func:`_stops` that keeps out of every strike zone, inside
    the area, and ``d_min`` from the ``fixed`` flights (while it holds,
    until they arrive).
    """
    if state is None:
        return None
    strike = geometry.circles_array(world.strike_zones)
    caught = (geometry.points_clearance_each(np.array([[state.x, state.y]]), strike)[0] < 0.0
              if len(strike) else np.zeros(0, dtype=bool))
    for stop in _stops(world, state):
        t, xy = stop.sample(0.05)
        gap = geometry.points_clearance_each(xy, strike)
        # out of every zone it is not in already, and out of all of them where it stops
        if len(strike) and (gap[:, ~caught].min(initial=math.inf) <= 0.0
                            or gap[-1].min() <= 0.0):
            continue
        if not _holds_clear(world, stop, t, xy, fixed):
            continue
        length = float(np.hypot(*np.diff(xy, axis=0).T).sum())
        note = (f'{drone}: no safe plan reaches its goal; it brakes to a stop at '
                f'({xy[-1][0]:.1f}, {xy[-1][1]:.1f}) outside every strike zone and holds there')
        inside = tuple(world.strike_zones[k].id for k in np.nonzero(caught)[0])
        return Plan(scenario=world.name, status=STATUS_OK, seed=0, planning_time_s=0.0,
                    drones=(DronePlan(drone, xy[[0, -1]], stop, length, 0.0, length,
                                      caught_in=inside),),
                    method=world.planner.method, warnings=(note,), relaxed=(RELAX_GOAL,),
                    held=(drone,))
    return None


def _out_on_its_flight(world: Scenario, drone: str, rest: Curve,
                       horizon_s: Optional[float]) -> Optional[Plan]:
    """
    Return the plan of a drone inside a zone that keeps its flight ``rest``, or None.

    Only when ``rest`` leaves every zone it starts in, never enters one
    after, and arrives within ``horizon_s`` [s]: the zones are named as the
    ones it is caught in (the audit checks them as ways out).
    """
    strike = geometry.circles_array(world.strike_zones)
    _, xy = rest.sample(CHECK_DT_S)
    inside = geometry.points_clearance_each(xy, strike) < 0.0
    caught = inside[0]
    if not caught.any() or inside[:, ~caught].any() or _arrive_late({drone: rest}, horizon_s) \
            or _too_long(world, rest):
        return None
    anywhere = np.asarray(inside.any(axis=1))
    out = int(np.argmin(anywhere))
    if out == 0 or anywhere[out:].any():
        return None
    ids = tuple(world.strike_zones[k].id for k in np.nonzero(caught)[0])
    step = np.hypot(*np.diff(xy, axis=0).T)
    note = (f'{drone}: inside strike zone {", ".join(ids)}; keeps its flight, which leaves '
            f'it after {step[:out].sum():.1f} m, until the next plan')
    return Plan(scenario=world.name, status=STATUS_OK, seed=0, planning_time_s=0.0,
                drones=(DronePlan(drone, xy[[0, -1]], rest, float(step.sum()), 0.0,
                                  float(step.sum()), caught_in=ids),),
                method=world.planner.method, warnings=(note,))


def _holds_clear(world: Scenario, stop: Curve, t: np.ndarray, xy: np.ndarray,
                 fixed: Sequence[Tuple[str, Curve]]) -> bool:
    """Return True when ``stop`` (sampled ``t``, ``xy``) keeps in the area, d_min off ``fixed``."""
    if world.bounds is not None and not world.bounds.contains_all(xy):
        return False
    end = max([t[-1]] + [c.arrival_s for _, c in fixed])
    later = np.append(t, np.arange(t[-1], end + CHECK_DT_S, CHECK_DT_S))
    return not _near_fixed(fixed, later, stop(later), world.min_separation_m)


def _through_one(world: Scenario, drone: str, state: Optional[Pose2D],
                 fixed: Sequence[Tuple[str, Curve]]) -> Optional[Plan]:
    """
    Return the plan of a drone too close to stop outside: through, then a stop and a hold.

    Of the soonest way out (:func:`~.escape.way_out`: a turn at its speed,
    then straight) and the braked turns (:data:`THROUGH_TURNS` off its
    heading, braking to :data:`THROUGH_SHARES` of its speed first), least
    length inside new zones first, it flies the first lead-in at its fastest
    that stops at its end outside every zone, inside the area and ``d_min``
    from the ``fixed`` flights, and is inside each zone on one stretch at
    most (a zone it starts in, from the start: it never flies back into
    one it left). The zones it enters are named unavoidable. A drone at rest
    (inside a zone) has only the soonest way out. ``None`` when there is no
    such way.
    """
    if state is None:
        return None
    flying = is_flying(state.heading_rad, state.speed_mps or 0.0)
    heading, speed = (state.heading_rad, state.speed_mps or 0.0) if flying else (None, 0.0)
    strike = geometry.circles_array(world.strike_zones)
    here = np.array([state.x, state.y])
    limits = Limits.of(world)
    clearance = ESCAPE_CLEARANCE_FACTOR * world.planner.safety_margin_m
    turns = [BrakeTurn(heading + side * turn, share) for turn in THROUGH_TURNS
             for side in (1.0, -1.0) for share in THROUGH_SHARES] if heading is not None else []
    leads = [way_out(here, heading, speed, strike, clearance, world.bounds, limits, psi)
             for psi in [None] + turns]
    found = sorted((lead for lead in leads if lead is not None),
                   key=lambda c: (c.entered_m, c.inside_m, c.length_m))
    for lead in found:
        try:
            stop = fastest(lead.path, limits, speed, 0.0).timed()
        except ProfileError:
            continue
        t, xy = stop.sample(0.05)
        gap = geometry.points_clearance_each(xy, strike)
        inside = gap < 0.0
        stretches = inside[0].astype(int) + (inside[1:] & ~inside[:-1]).sum(axis=0)
        if gap[-1].min() <= 0.0 or np.any(stretches > 1) or \
                not _holds_clear(world, stop, t, xy, fixed):
            continue
        caught = inside[0]
        entered = inside.any(axis=0) & ~caught
        ids = [z.id for z in world.strike_zones]
        length = float(np.hypot(*np.diff(xy, axis=0).T).sum())
        inside_m = float(np.hypot(*np.diff(xy, axis=0).T)[inside[1:].any(axis=1)].sum())
        names = ', '.join(ids[k] for k in np.nonzero(entered | caught)[0])
        how = (f'cannot stop outside strike zone {names} at {speed:.1f} m/s; crosses it where '
               f'it is shortest' if flying else
               f'inside strike zone {names} at rest, no plan reaches its goal; leaves it by the '
               f'soonest way out')
        note = (f'{drone}: {how} ({inside_m:.1f} m inside), brakes to a stop at '
                f'({xy[-1][0]:.1f}, {xy[-1][1]:.1f}) and holds there')
        return Plan(scenario=world.name, status=STATUS_OK, seed=0, planning_time_s=0.0,
                    drones=(DronePlan(drone, xy[[0, -1]], stop, length, 0.0, length,
                                      caught_in=tuple(ids[k] for k in np.nonzero(caught)[0]),
                                      unavoidable=tuple(ids[k] for k in np.nonzero(entered)[0])),),
                    method=world.planner.method, warnings=(note,), relaxed=(RELAX_GOAL,),
                    held=(drone,))
    return None


def _given_up(scenario: Scenario, world: Scenario) -> Tuple[str, ...]:
    out = []
    if scenario.max_path_length_m is not None and world.max_path_length_m is None:
        out.append(RELAX_LENGTH)
    if scenario.bounds is not None and world.bounds is None:
        out.append(RELAX_BOUNDS)
    return tuple(out)


def _ladder(world: Scenario, committed: Optional[Committed], handover_s: float,
            names: Sequence[str], attempt, others: Sequence[Tuple[str, Curve]],
            states: Mapping[str, Pose2D], allow_unavoidable: bool,
            out_of_time: Callable[[], bool] = lambda: False, off_plan: Sequence[str] = (),
            horizon_s: Optional[float] = None):
    """
    Return ``(step, plans, kept curves)`` of the first ladder step that plans, or None.

    ``out_of_time`` says when the planning time is spent: a drone holds
    because no plan exists, never because the planner had no time.
    ``off_plan`` drones (planned from their measured poses) do not fly their
    committed curves: they are replanned, never kept. A kept flight that
    arrives after ``horizon_s`` [s] gives the arrival up where ``relax``
    allows it (:func:`_merge`, :func:`_keep_one`); elsewhere the plan is
    refused by the audit, as the arrival by ``T`` must hold.
    """
    kept: Dict[str, Curve] = {}
    moving = list(names)
    if committed is not None:
        hit = touched(world, committed, handover_s)
        hit += [d for d in names if d in off_plan and d not in hit]
        if RELAX_ARRIVAL not in world.planner.relax:        # a strict horizon: late is refused
            hit += _arrive_late({d: committed.rest(d, handover_s) for d in names
                                 if d not in hit}, horizon_s)
        kept = {d: committed.rest(d, handover_s) for d in names if d not in hit}
        moving = [d for d in names if d in hit]
        if moving and kept:
            fixed = list(kept.items()) + list(others)
            part = attempt(STEP_PARTIAL, world, moving, fixed)
            if part is not None:
                return STEP_PARTIAL, [part], kept
        if not moving:
            return None
    order = sorted(moving, key=lambda d: _zone_distance(world, states.get(d)))
    # the last resort of a drone that flies into a known zone and finds no plan: stop, hold
    holdable: Dict[str, Optional[Curve]] = {}
    if committed is not None:
        for d in moving:
            rest = committed.rest(d, handover_s) if d in committed.curves else None
            # None: it must stop; a flight: it may keep it (safe, but not to its goal)
            holdable[d] = None if (rest is None or d in off_plan
                                   or _enters_zone(world, rest)) else rest
    for _ in range(3):
        result = _one_by_one(world, order, kept, others, states, attempt, allow_unavoidable,
                             holdable, out_of_time, horizon_s)
        if not isinstance(result, str):
            return _unavoidable_first(world, order, kept, others, states, attempt, result,
                                      holdable, out_of_time, horizon_s)
        if result != order[0]:
            order = [result] + [d for d in order if d != result]   # the stuck drone first
        elif kept:
            # stuck against the drones that keep their flights: they make way too
            order = order + sorted(kept, key=lambda d: _zone_distance(world, states.get(d)))
            kept = {}
        else:
            break
    return None


def _crossers(parts: Sequence[Plan]) -> List[str]:
    """Return the drones of ``parts`` that cross a zone they could not avoid."""
    return [d.id for p in parts for d in p.drones if d.unavoidable]


def _unavoidable_first(world: Scenario, order: Sequence[str], kept: Mapping[str, Curve],
                       others: Sequence[Tuple[str, Curve]], states: Mapping[str, Pose2D],
                       attempt, result, holdable: Optional[Mapping[str, Optional[Curve]]] = None,
                       out_of_time: Callable[[], bool] = lambda: False,
                       horizon_s: Optional[float] = None):
    """
    Return ``result``, or a plan with fewer drones crossing zones: a crosser planned first.

    A drone planned after others may find its evasive ways blocked by their
    new flights (``d_min``); planned first, it may evade, and the others
    make way. Each of the first :data:`FIRST_CROSSERS` crossers is tried
    first in turn (one that is the first already is not) until one plan
    has fewer crossers.
    """
    if result is None or result[0] != STEP_UNAVOIDABLE:
        return result
    crossers = _crossers(result[1])
    for first in crossers[:FIRST_CROSSERS]:
        if first == order[0] or out_of_time():
            continue
        again = _one_by_one(world, [first] + [d for d in order if d != first], kept,
                            others, states, attempt, True, holdable, out_of_time, horizon_s)
        if not isinstance(again, str) and again is not None and \
                len(_crossers(again[1])) < len(crossers):
            return again
    return result


def _one_by_one(world: Scenario, order: Sequence[str], kept: Mapping[str, Curve],
                others: Sequence[Tuple[str, Curve]], states: Mapping[str, Pose2D], attempt,
                allow_unavoidable: bool,
                holdable: Optional[Mapping[str, Optional[Curve]]] = None,
                out_of_time: Callable[[], bool] = lambda: False,
                horizon_s: Optional[float] = None):
    """
    Plan ``order`` one drone at a time; return ``(step, plans, kept)`` or the stuck drone.

    With ``allow_unavoidable``, a drone of ``holdable`` that finds no plan
    at all (not for want of time: ``out_of_time``) stops and holds
    (:func:`_hold_one`) when its flight enters a strike zone (``None``), and
    keeps its flight otherwise (a drone that holds already, or one whose
    goal moved out of reach; one that arrives after ``horizon_s`` [s] gives
    the arrival up where ``relax`` allows it). ``step`` is the gravest step taken (hold,
    unavoidable, evasive, priority).
    """
    parts: List[Plan] = []
    fixed = list(kept.items()) + list(others)
    holdable = holdable or {}
    step = STEP_PRIORITY
    for drone in order:
        how = STEP_PRIORITY
        one = attempt(STEP_PRIORITY, world, [drone], fixed)
        if one is None:
            one, how = _turn_away(world, drone, states.get(drone), fixed, attempt,
                                  allow_unavoidable)
        if one is None and allow_unavoidable and drone in holdable and not out_of_time():
            flight = holdable[drone]
            one, how = (_hold_one(world, drone, states.get(drone), fixed) if flight is None
                        else _keep_one(world, drone, flight, horizon_s)), STEP_HOLD
            if one is None and _zone_distance(world, states.get(drone)) < 0.0:
                # it cannot stop where it is: out by the soonest way, then it holds
                one = _through_one(world, drone, states.get(drone), fixed)
        step = max(step, how, key=_GRAVITY.index)
        if one is None:
            return drone
        parts.append(one)
        fixed.append((drone, one.drones[0].trajectory))
    return (step, parts, kept) if parts else None
