"""
The replanner's state: what it plans from and what it counts, under one lock.

:class:`ReplannerState` holds the current threat set, poses and goals, the
parameters in force, the *generation* (bumped by every event that needs a
replan, compared with the generation last planned), the message counters
the throttle of rejected input and which drones' poses are stale. The node's callbacks
convert messages and hand the results here; a replan takes one consistent
:class:`ReplanInputs` snapshot. Everything is guarded by :attr:`lock`, a
re-entrant lock that the planning worker shares. No ROS entities here.
"""

import collections
from dataclasses import dataclass
import math
import threading
from typing import Callable, Deque, Dict, List, Optional, Set, Tuple

from formation_planner_ros.core.model import Pose2D, Threat
from formation_planner_ros.core.placement import placement_problems
from formation_planner_ros.core.replan import (
    Committed, LADDER_AGAIN, LADDER_REFLEX, LADDER_URGENT)
from formation_planner_ros.core.result import Plan
from formation_planner_ros.ros.params import (
    MISSION_FIRST_MOTION, MISSION_FIRST_PLAN, ReplannerSettings)
from formation_planner_ros.ros.throttle import problem_kind, ReportThrottle

Point = Tuple[float, float]

#: Rejected input is reported at most once a second per kind; so is the
#: pose-age status on /diagnostics while a pose is stale.
REPORT_PERIOD_NS = 1_000_000_000
#: Kinds of rejected input remembered by the throttle at most.
MAX_THROTTLE_KEYS = 64
#: A drone that moved this far from its first pose has started: the mission clock runs [m].
MOTION_THRESHOLD_M = 2.0
#: The handover latency is this much longer than the slowest of the recent replans [-].
LATENCY_FACTOR = 1.5
#: Recent replan latencies remembered.
LATENCY_SAMPLES = 20
#: The node clock's rate is measured against the steady clock over at least this long [s]
#: (simulated time ticks in steps: over one replan it may not move at all) ...
RATE_BASELINE_S = 2.0
#: ... from the last of its marks (the node marks both clocks every 0.1 s) [-].
CLOCK_MARKS = 256
#: The node clock runs at most this much faster than the steady clock; a faster jump
#: of it is a reset [-].
MAX_CLOCK_RATE = 100.0
#: Wall time [s] from the quick replan ladder's start (after a failed full replan) to
#: its handover: it plans for this long less the time after planning (``post_latency_s``).
#: Core close missions: ladders that end partial or evasive take 13 and 54 ms p50,
#: 16 and 92 ms p90; those that end unavoidable 146 ms p50 (they start again).
QUICK_LADDER_S = 0.15
#: Wall time [s] the reflex (the drones flying into a zone brake and hold) may take
#: after a failed full replan: about 1 ms a drone that stops, a few ms one too close to
#: stop that no flight keeps out (it crosses where it is shortest), 5-100 ms one that
#: may still evade (it is planned: priority, evasive, unavoidable). In ROS mission 9 at
#: 4x on a computer 3.3x slower than that of docs/RESULTS.md, a reflex that planned
#: such a crossing took 51 ms on the core API and more than 0.15 s in the node, where
#: the executor's threads share the interpreter; crossing at once, 16 ms.
REFLEX_S = 0.15
#: Wall time [s] the urgent reflex (a drone flies into a zone within ``URGENT_S`` of
#: flight: the reflex before the full replan, no planning) may take: 25 ms for the four
#: drones of ROS mission 5's first pop-up on the core API (three in the zone already),
#: 3-6 ms a drone for its stops and swerves. It is handed over this much and the time
#: after planning later, times the clock rate: with 0.06 s, 0.36 s of flight at 4x,
#: later than the 0.3 s a replan's handover has in the closed-loop judge. A zone that
#: popped up 4 m ahead of a drone at 14.7 m/s (ROS mission 5) left a way past
#: (a swerve, then a stop, 0.3 m clear) from 0.3 s after it, none from 0.38 s: 4 of 9
#: missions entered it with 0.06 s, none of 4 with 0.03 s (0.24 s at 4x).
URGENT_REFLEX_S = 0.03
#: ... and how much longer it may still plan, late for its handover by at most that much
#: [s] (wall time): a brake that comes this late leaves the drone at most
#: ``a t^2 / 2`` from where it brakes (0.14 m at 5 m/s^2 and 4x simulated time), while
#: without it the next answer is the full replan's, tenths of a second later. The four
#: drones of ROS mission 5's first pop-up took 31-35 ms on the core API, more beside
#: the node's callbacks; mission 5 entered its zone 10 m deep when this answer was lost.
URGENT_GRACE_S = 0.06
#: Wall time [s] from planning's end to the publication (the audit, the Path bytes)
#: expected before one was measured.
FIRST_POST_LATENCY_S = 0.03
#: Wall time [s] the replan ladder that starts again (the quick one ran out of time) is
#: expected to take before one was measured (bench closed-loop, whole replans: p95 0.32 s).
FIRST_LADDER_LATENCY_S = 0.4
#: A pose's speed is estimated from the previous pose when it is at most this old [s].
SPEED_WINDOW_S = 2.0


@dataclass(frozen=True)
class ReplanInputs:
    """A consistent snapshot of what one replan plans from (lengths [m], stamps [ns])."""

    generation: int
    threats: Tuple[Threat, ...]          # sorted by name
    threats_stamp_ns: int                # newest marker stamp of an applied /threats array
    poses: Dict[str, Pose2D]
    starts: Dict[str, Point]             # start parameter, else the first known pose
    goals: Dict[str, Point]
    mission_start_ns: Optional[int]      # node time the mission clock started
    stale: Tuple[str, ...]               # drones whose pose is stale
    committed: Optional[Committed]       # what the drones fly now (node clock [s])
    latency_s: float                     # expected time from now to the handover [s]
    ladder_latency_s: float = 0.0        # ... from a quick ladder out of time on [s]
    quick_ladder_s: float = 0.0          # ... from a failed full replan on [s]
    quick_budget_s: float = 0.0          # wall time the quick ladder may plan [s]
    reflex_s: float = 0.0                # ... the reflex's handover from its start on [s]
    reflex_budget_s: float = 0.0         # wall time the reflex may plan [s]
    urgent_s: float = 0.0                # ... the urgent reflex's handover from its start [s]
    urgent_budget_s: float = 0.0         # wall time the urgent reflex may take [s]
    full_budget_s: Optional[float] = None  # ... the full replan after it declined [s]


@dataclass(frozen=True)
class StaleReport:
    """
    What one pose-age check found.

    ``went_stale`` and ``recovered`` are the drones whose pose became stale
    or fresh again at this check (each is logged once); ``stale`` is every
    drone stale now; ``status_due`` says that the pose-age status is due on
    /diagnostics: at a change, and once a :data:`REPORT_PERIOD_NS` while a
    pose is stale.
    """

    went_stale: List[Tuple[str, float, Pose2D]]   # (drone, age [s], last pose)
    recovered: List[Tuple[str, float]]           # (drone, how long it was stale [s])
    stale: List[Tuple[str, float, Pose2D]]        # (drone, age [s], last pose)
    status_due: bool

    @property
    def still_stale(self) -> List[str]:
        """Return the drones stale now, sorted."""
        return sorted(drone for drone, _, _ in self.stale)


class ReplannerState:
    """The replanner's mutable state; every method takes :attr:`lock` itself."""

    def __init__(self, settings: ReplannerSettings, started_ns: int) -> None:
        """Start with ``settings`` and no input; ``started_ns`` is steady time [ns]."""
        self.lock = threading.RLock()
        self.settings = settings
        self._started_ns = started_ns
        self._overdue_reported: Tuple[Set[str], Set[str]] = (set(), set())
        self._threats: Dict[str, Threat] = {}
        self._threats_stamp_ns = 0
        self._threats_received = False
        self._poses: Dict[str, Pose2D] = {}
        self._pose_rx_ns: Dict[str, int] = {}   # steady time of each drone's last pose
        self._goals: Dict[str, Point] = {}
        self._generation = 1          # bumped by every event that needs a replan
        #: Called (lock held) whenever an event asks for a replan: the node arms its timer.
        self.on_dirty: Callable[[], None] = lambda: None
        self._planned_generation = 0  # generation of the last replan attempt
        #: A reflex plan (drones brake and hold) was published: replan at once, unthrottled.
        self.refine = False
        self.last_plan: Optional[Plan] = None   # the last published plan
        self.last_states: Dict[str, Pose2D] = {}   # the states it was planned from
        self._mission_start_ns: Optional[int] = None
        self._first_pose: Dict[str, Pose2D] = {}
        self._last_stamp_ns: Dict[str, int] = {}     # stamp (or arrival) of the last pose
        self.committed: Optional[Committed] = None
        self._latencies: Deque[float] = collections.deque(maxlen=LATENCY_SAMPLES)
        self._ladder_latencies: Deque[float] = collections.deque(maxlen=LATENCY_SAMPLES)
        self._post_latencies: Deque[float] = collections.deque(maxlen=LATENCY_SAMPLES)
        self._cut_latency_s = 0.0   # a full replan cut short since the last one published [s]
        self._clock_marks: Deque[Tuple[int, int]] = collections.deque(maxlen=CLOCK_MARKS)
        self._stats = {'threat_msgs': 0, 'pose_msgs': 0, 'goal_msgs': 0, 'rejected': 0,
                       'replans': 0, 'published': 0, 'faults': 0, 'preempted': 0}
        self._rejections = ReportThrottle(REPORT_PERIOD_NS, MAX_THROTTLE_KEYS)
        self._stale: Dict[str, int] = {}   # stale drone -> steady time it went stale [ns]
        self._stale_status_ns: Optional[int] = None   # last pose-age status while stale

    # ------------------------------------------------------------------ reading

    @property
    def threats(self) -> Dict[str, Threat]:
        """Return a copy of the current threat set, by name ``'ns/id'``."""
        with self.lock:
            return dict(self._threats)

    @property
    def poses(self) -> Dict[str, Pose2D]:
        """Return a copy of the last accepted pose of each drone."""
        with self.lock:
            return dict(self._poses)

    @property
    def goals(self) -> Dict[str, Point]:
        """Return a copy of the goals received on the goal topics [m]."""
        with self.lock:
            return dict(self._goals)

    @property
    def dirty(self) -> bool:
        """Return True when an event came after the last replan attempt."""
        with self.lock:
            return self._generation != self._planned_generation

    def stats(self) -> Dict[str, int]:
        """Return a copy of the counters."""
        with self.lock:
            return dict(self._stats)

    def count(self, name: str, n: int = 1) -> int:
        """Add ``n`` to counter ``name``; return its new value."""
        with self.lock:
            self._stats[name] += n
            return self._stats[name]

    # ------------------------------------------------------------------ changes

    def mark_dirty(self) -> None:
        """Ask for a replan of the current state (retry, abandoned plan)."""
        with self.lock:
            self._bump()

    def _bump(self) -> None:
        """Count an event that needs a replan and say so (:attr:`on_dirty`); lock held."""
        self._generation += 1
        self.on_dirty()

    def set_settings(self, settings: ReplannerSettings) -> None:
        """Put new parameters in force (a replan follows)."""
        with self.lock:
            self.settings = settings
            self._bump()

    def threat_message(self) -> Dict[str, Threat]:
        """Count a /threats message and return the threat set it applies to."""
        with self.lock:
            self._stats['threat_msgs'] += 1
            self._threats_received = True
            return self._threats

    def set_threats(self, threats: Dict[str, Threat], stamp_ns: int) -> None:
        """Take the threat set of a /threats message stamped ``stamp_ns`` [ns]."""
        with self.lock:
            if threats != self._threats:
                self._threats = threats
                self._bump()
            self._threats_stamp_ns = max(self._threats_stamp_ns, stamp_ns)

    def set_pose(self, drone: str, pose: Pose2D, now_ns: int, node_ns: int,
                 stamp_ns: int = 0) -> bool:
        """
        Take a drone's pose received at steady time ``now_ns`` [ns] (node time ``node_ns``).

        A pose without a speed gets the speed of its motion since the last
        pose, timed by the poses' stamps ``stamp_ns`` [ns] (by the node
        times they arrived at when a stamp is 0); a pose at the same instant
        as the last keeps the last one's speed (a simulated clock ticks in
        steps, two poses may arrive in one). Returns True when this pose
        started the mission clock (the first motion of any drone, with
        ``mission_clock: first_motion``).
        """
        with self.lock:
            if drone not in self._poses and self.settings.start_of(drone) is None:
                self._bump()   # the first pose of a drone without a start
            at_ns = stamp_ns if stamp_ns > 0 else node_ns
            last, last_ns = self._poses.get(drone), self._last_stamp_ns.get(drone)
            if pose.speed_mps is None and last is not None and last_ns is not None:
                dt = (at_ns - last_ns) * 1e-9
                moved = math.hypot(pose.x - last.x, pose.y - last.y)
                # successive poses of a flying drone (not a jump, not a pose long ago)
                if 1e-3 < dt <= SPEED_WINDOW_S and moved / dt <= 2.0 * self.settings.max_speed_mps:
                    pose = Pose2D(pose.x, pose.y, pose.heading_rad, moved / dt)
                elif abs(dt) <= 1e-3 and last.speed_mps is not None:
                    pose = Pose2D(pose.x, pose.y, pose.heading_rad, last.speed_mps)
            self._last_stamp_ns[drone] = at_ns
            self._poses[drone] = pose
            self._pose_rx_ns[drone] = now_ns
            start = self.settings.start_of(drone)
            first = self._first_pose.setdefault(
                drone, pose if start is None else Pose2D(start[0], start[1]))
            if (self._mission_start_ns is None
                    and self.settings.mission_clock == MISSION_FIRST_MOTION
                    and math.hypot(pose.x - first.x, pose.y - first.y) > MOTION_THRESHOLD_M):
                self._mission_start_ns = node_ns
                return True
            return False

    def start_mission(self, node_ns: int) -> bool:
        """Start the mission clock at node time ``node_ns`` [ns]; False if it runs already."""
        with self.lock:
            if self._mission_start_ns is not None:
                return False
            self._mission_start_ns = node_ns
            self._bump()
            return True

    def flight_problems(self, settings: ReplannerSettings, now_s: float) -> List[str]:
        """
        Return what ``settings`` refuse of how the drones fly at ``now_s`` [s] (node clock).

        A top speed below the speed a drone flies now, or a least speed above
        it: no plan from its state keeps the new limit. Under
        ``strict_horizon``, a horizon that a committed flight to its goal
        arrives after: a replan that keeps it would be refused, the safety
        holds of the others too. None: ``[]``.
        """
        with self.lock:
            committed, start_ns = self.committed, self._mission_start_ns
        if committed is None:
            return []
        out = []
        # the horizon counts from the mission start, or (before) from the next handover
        deadline = None if not settings.strict_horizon else max(
            (now_s if start_ns is None else start_ns * 1e-9) + settings.horizon_s,
            now_s + settings.min_horizon_s)
        for drone in settings.drones:
            if drone not in committed.curves:
                continue
            flight = committed.curves[drone]
            arrival = committed.start_s + flight.arrival_s
            goal = settings.goal_of(drone)
            speed = committed.state(drone, now_s).speed_mps or 0.0
            # before the mission starts, a drone at rest is planned for the horizon anew
            if deadline is not None and arrival > deadline + 1e-6 and (
                    start_ns is not None or speed > 0.0) and (
                    goal is None or math.dist(flight.end_xy, goal) <= 1e-6):
                out.append(f'horizon_s={settings.horizon_s:g} with strict_horizon: {drone} '
                           f'arrives {arrival - deadline:.1f} s after it on its flight now '
                           f'(give the arrival up first: strict_horizon false)')
            if speed > settings.max_speed_mps * (1.0 + 1e-6):
                out.append(f'max_speed_mps={settings.max_speed_mps:g} is below the '
                           f'{speed:.2f} m/s {drone} flies now (no plan from there keeps it)')
            if 0.0 < speed < settings.min_speed_mps * (1.0 - 1e-6):
                out.append(f'min_speed_mps={settings.min_speed_mps:g} is above the '
                           f'{speed:.2f} m/s {drone} flies now (no plan from there keeps it)')
        return out

    def goal_problems(self, settings: ReplannerSettings) -> List[str]:
        """Return what ``settings`` refuse of the goals taken from the goal topics (none: [])."""
        with self.lock:
            topic = {d: g for d, g in self._goals.items() if d in settings.drones}
        if not topic:
            return []
        goals = [topic.get(d) or settings.goal_of(d) for d in settings.drones]
        return [f'{p.text} (with the goal{"s" if len(topic) > 1 else ""} of '
                f'{", ".join(f"/{d}/goal" for d in sorted(topic))})'
                for p in placement_problems(list(settings.drones), [None] * len(goals), goals,
                                            settings.min_separation_m, settings.bounds)]

    def set_goal(self, drone: str, goal: Point) -> Optional[str]:
        """
        Take a drone's goal [m] from its goal topic; return why not when it cannot be one.

        Refused as the ``goals`` parameter refuses it: outside ``bounds``, or
        closer than ``min_separation_m`` to another drone's goal. The drone
        then keeps its goal.
        """
        with self.lock:
            settings = self.settings
            others = [d for d in settings.drones if d != drone]
            goals = [self._goals.get(d) or settings.goal_of(d) for d in others] + [goal]
            problems = [p.text for p in placement_problems(
                others + [drone], [None] * len(goals), goals, settings.min_separation_m,
                settings.bounds) if p.index == len(others)]
            if problems:
                return '; '.join(problems)
            if self._goals.get(drone) != goal:
                self._goals[drone] = goal
                self._bump()
            return None

    def published(self, plan: Plan, now_ns: int, committed: Committed, latency_s: float,
                  states: Optional[Dict[str, Pose2D]] = None,
                  ladder_latency_s: Optional[float] = None, ladder: Optional[str] = None,
                  post_s: Optional[float] = None, handover_ns: Optional[int] = None) -> None:
        """
        Note a published plan (node time ``now_ns`` [ns]) and what the drones now fly.

        ``latency_s`` [s] is how long (wall time) it took from the start of
        the replan to the publication; ``ladder`` the ladder phase that
        planned (``None``: the full replan; ``'again'``: ``ladder_latency_s``
        [s] from its start to the publication); ``post_s`` [s] the time from
        planning's end to the publication. A reflex (``'reflex'``, ``'urgent'``) that holds
        drones (they brake and hold short of their goals) asks for a replan
        at once (:attr:`refine`). With ``mission_clock: first_plan`` the first plan
        starts the mission clock, at its handover ``handover_ns`` [ns] (node
        time: the instant its horizon counts from; default ``now_ns``).
        """
        with self.lock:
            self.last_plan = plan
            self.last_states = dict(states or {})
            self.committed = committed
            if ladder is None:
                self._latencies.append(latency_s)
                self._cut_latency_s = 0.0       # measured again
            elif ladder == LADDER_AGAIN and ladder_latency_s is not None:
                self._ladder_latencies.append(ladder_latency_s)
            if post_s is not None:
                self._post_latencies.append(post_s)
            if ladder in (LADDER_REFLEX, LADDER_URGENT) and plan is not None and plan.held:
                self.refine = True          # the held drones are planned to their goals next
                self._bump()
            self._stats['published'] += 1
            if self._mission_start_ns is None and \
                    self.settings.mission_clock == MISSION_FIRST_PLAN:
                self._mission_start_ns = now_ns if handover_ns is None else handover_ns

    def full_replan_cut(self, after_s: float) -> None:
        """
        Note a full replan cut short ``after_s`` [s] (wall time) after its start.

        It ran past the time the urgent reflex left it, which follows the
        recent latencies: until a full replan is published again (and
        measured), the latency is taken to be at least that plus the time
        after planning, so the next full replan gets :data:`LATENCY_FACTOR`
        times more, and more again each time it is cut. Otherwise a formation
        that takes longer to plan than the latency first expected (a slower
        computer, more drones) would never get a full replan in flight, since
        only published ones are measured. One cut does not hold back the
        replans after the next published one.
        """
        with self.lock:
            self._cut_latency_s = max(self._cut_latency_s,
                                      float(after_s) + self.post_latency_s())

    def latency_s(self) -> float:
        """Return the expected time [s] of the node clock from a replan's start to its handover."""
        with self.lock:
            measured = LATENCY_FACTOR * max(max(self._latencies, default=0.0),
                                            self._cut_latency_s)
            return max(self.settings.handover_latency_s, measured) * self.clock_rate()

    def ladder_latency_s(self) -> float:
        """Return the expected time [s] of the node clock from a ladder's new start to handover."""
        with self.lock:
            measured = (LATENCY_FACTOR * max(self._ladder_latencies) if self._ladder_latencies
                        else FIRST_LADDER_LATENCY_S)
            return max(self.latency_s(), measured * self.clock_rate())

    def post_latency_s(self) -> float:
        """Return the expected wall time [s] from planning's end to the publication."""
        with self.lock:
            return (LATENCY_FACTOR * max(self._post_latencies) if self._post_latencies
                    else FIRST_POST_LATENCY_S)

    def quick_ladder(self) -> Tuple[float, float]:
        """
        Return the quick ladder's time [s] of the node clock to its handover, and its budget.

        The budget [s] (wall time) is :data:`QUICK_LADDER_S` less the time
        after planning (:data:`LATENCY_FACTOR` x the longest recent one), but
        at least half of it (a slow audit makes the quick ladder late, not
        useless).
        """
        with self.lock:
            return (QUICK_LADDER_S * self.clock_rate(),
                    max(QUICK_LADDER_S - self.post_latency_s(), 0.5 * QUICK_LADDER_S))

    def reflex(self) -> Tuple[float, float]:
        """
        Return the reflex's time [s] of the node clock to its handover, and its budget.

        It may plan for :data:`REFLEX_S` (wall time [s]) and hands over
        when its paths are expected to be out (:meth:`post_latency_s`).
        """
        with self.lock:
            return (REFLEX_S + self.post_latency_s()) * self.clock_rate(), REFLEX_S

    def urgent_reflex(self) -> Tuple[float, float, float]:
        """
        Return the urgent reflex's time [s] of the node clock to its handover, and budgets.

        Its own budget [s] (wall time: :data:`URGENT_REFLEX_S` and the grace
        :data:`URGENT_GRACE_S`), and that of the full replan after it
        when it leaves the answer to the full replan: the full replan's
        expected time to its handover (:meth:`latency_s`, as wall time) less
        the time after planning, but at least half of it. The urgent reflex
        counts on the reflex after a failed full replan handing over by then
        (``LadderSlot.fallback_s``), so a slower full replan is cut short.
        """
        with self.lock:
            latency = self.latency_s() / self.clock_rate()
            return ((URGENT_REFLEX_S + self.post_latency_s()) * self.clock_rate(),
                    URGENT_REFLEX_S + URGENT_GRACE_S,
                    max(latency - self.post_latency_s(), 0.5 * latency))

    def mark_clocks(self, node_ns: int, steady_ns: int) -> None:
        """
        Note the node clock [ns] and the steady clock [ns] at one instant.

        A node clock that jumped (back, or forward faster than
        :data:`MAX_CLOCK_RATE`: a bag looped, a simulator reset) starts the
        measurement anew.
        """
        with self.lock:
            if self._clock_marks:
                node0, steady0 = self._clock_marks[-1]
                if steady_ns <= steady0:
                    return
                if not 0 <= node_ns - node0 <= MAX_CLOCK_RATE * (steady_ns - steady0):
                    self._clock_marks.clear()
            self._clock_marks.append((node_ns, steady_ns))

    def clock_rate(self) -> float:
        """
        Return how fast the node clock runs against the steady clock [-].

        Simulated time runs faster (``/clock`` at a time scale). Measured
        from the newest mark back to the newest one at least
        :data:`RATE_BASELINE_S` older, so that a change of the rate shows
        within seconds; 1 before that.
        """
        with self.lock:
            if len(self._clock_marks) < 2:
                return 1.0
            node1, steady1 = self._clock_marks[-1]
            for node0, steady0 in reversed(self._clock_marks):
                if steady1 - steady0 >= RATE_BASELINE_S * 1e9:
                    return min(max((node1 - node0) / (steady1 - steady0), 1e-3),
                               MAX_CLOCK_RATE)
            return 1.0

    # ------------------------------------------------------------------ reports

    def rejected(self, category: str, reasons: List[str], now_ns: int) -> Optional[int]:
        """Count rejected input; return the count to report now, ``None`` when held back."""
        with self.lock:
            self._stats['rejected'] += len(reasons)
            return self._rejections.report((category, problem_kind(reasons[0])), now_ns,
                                           len(reasons))

    def pose_ages(self, now_ns: int) -> StaleReport:
        """
        Check every drone's pose age at steady time ``now_ns`` [ns]; return what changed.

        A pose older than ``pose_timeout_s`` is stale (0: never); a stale
        drone whose pose arrives again is fresh again.
        """
        went_stale, recovered, stale = [], [], []
        with self.lock:
            limit_s = self.settings.pose_timeout_s
            for drone in sorted(self._pose_rx_ns):
                age_s = (now_ns - self._pose_rx_ns[drone]) * 1e-9
                if limit_s > 0.0 and age_s > limit_s:
                    entry = (drone, age_s, self._poses[drone])
                    stale.append(entry)
                    if drone not in self._stale:
                        self._stale[drone] = now_ns
                        went_stale.append(entry)
                elif drone in self._stale:
                    recovered.append((drone, (now_ns - self._stale.pop(drone)) * 1e-9))
            last = self._stale_status_ns
            due = bool(went_stale or recovered) or (bool(stale) and (
                last is None or now_ns - last >= REPORT_PERIOD_NS))
            if due:
                self._stale_status_ns = now_ns if stale else None
            return StaleReport(went_stale, recovered, stale, due)

    # ------------------------------------------------------------------ replans

    def missing(self, settings: ReplannerSettings, waits_for_inputs: bool,
                now_ns: int) -> List[str]:
        """
        Return what a replan at steady time ``now_ns`` [ns] still lacks.

        A timer's replan (``waits_for_inputs``) also waits for the first
        threat set, until a /threats message arrived or
        ``initial_threats_wait_s`` passed since the start, whether or not a
        publisher is discovered yet: right after a (re)start discovery may
        not have seen the latched publisher, and planning without its
        threats would fly through them.
        """
        missing = []
        with self.lock:
            for drone in settings.drones:
                if drone not in self._poses and settings.start_of(drone) is None:
                    missing.append(f'pose or start of {drone}')
                if drone not in self._goals and settings.goal_of(drone) is None:
                    missing.append(f'goal of {drone}')
            waited_s = self.waited_s(now_ns)
            if (waits_for_inputs and not self._threats_received
                    and waited_s < settings.initial_threats_wait_s):
                missing.append('the threat set of the /threats publisher')
        return missing

    def waited_s(self, now_ns: int) -> float:
        """Return how long [s] the node has run at steady time ``now_ns`` [ns]."""
        return (now_ns - self._started_ns) * 1e-9

    def overdue(self, settings: ReplannerSettings) -> Optional[Tuple[List[str], List[str]]]:
        """
        Return ``(drones without a goal, drones without a pose or start)`` to report.

        ``None`` when nothing is missing that was not reported already: a
        missing input is reported once (again only after it came and went).
        """
        with self.lock:
            goals = [d for d in settings.drones
                     if d not in self._goals and settings.goal_of(d) is None]
            poses = [d for d in settings.drones
                     if d not in self._poses and settings.start_of(d) is None]
            reported_goals, reported_poses = self._overdue_reported
            self._overdue_reported = (set(goals), set(poses))
            if set(goals) <= reported_goals and set(poses) <= reported_poses:
                return None
            return goals, poses

    def take_inputs(self, settings: ReplannerSettings) -> ReplanInputs:
        """Return the inputs of a replan (every input is there) and mark them planned."""
        with self.lock:
            self._planned_generation = self._generation
            self.refine = False
            poses = {d: self._poses[d] for d in settings.drones if d in self._poses}
            quick_s, quick_budget_s = self.quick_ladder()
            reflex_s, reflex_budget_s = self.reflex()
            urgent_s, urgent_budget_s, full_budget_s = self.urgent_reflex()
            return ReplanInputs(
                generation=self._generation,
                threats=tuple(self._threats[k] for k in sorted(self._threats)),
                threats_stamp_ns=self._threats_stamp_ns, poses=poses,
                starts={d: settings.start_of(d) or (poses[d].x, poses[d].y)
                        for d in settings.drones},
                goals={d: self._goals.get(d) or settings.goal_of(d) for d in settings.drones},
                mission_start_ns=self._mission_start_ns, stale=tuple(sorted(self._stale)),
                committed=self.committed, latency_s=self.latency_s(),
                ladder_latency_s=self.ladder_latency_s(),
                quick_ladder_s=quick_s, quick_budget_s=quick_budget_s, reflex_s=reflex_s,
                reflex_budget_s=reflex_budget_s, urgent_s=urgent_s,
                urgent_budget_s=urgent_budget_s, full_budget_s=full_budget_s)
