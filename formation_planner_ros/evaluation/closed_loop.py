"""
Closed-loop missions on the core API: threats pop up while the formation flies.

A mission flies the paper's formation from its starts to its goals. Strike
zones pop up at random times across the drones' current paths: *far* ones
(centre 250-600 m ahead along a drone's committed flight, radius 50-120 m)
or *close* ones (120-350 m ahead, radius 80-200 m). At every pop-up the
replanner (:func:`formation_planner_ros.core.replan.replan`) plans from the
state the drones will be in at the handover, ``latency_s`` after the
pop-up, and the drones fly the spliced result (or keep their plan when the
replan fails). The drones fly their plans exactly.

Judged on the flown tracks, not by the planner: a zone entered after it
popped up, ``d_min`` between drones, every drone at its goal, and for each
entry into a zone whether it was *proven* unavoidable. A drone at ``p``
with velocity ``v`` and acceleration at most ``a_max`` is, ``tau`` seconds
later, somewhere in the disc of radius ``a_max tau^2 / 2`` around
``p + v tau`` (exactly the reachable set of a double integrator); if for
some ``tau`` that disc lies inside the union of the strike zones known then,
no flight could have kept out of all of them. The state is the one at the
last handover before the entry (the replan whose plan flew into the zone),
with the zones known at that replan: a zone avoided at its own pop-up may
become unavoidable when a later one pops up beside it. A drone inside a
zone before the handover of its pop-up could not react at all.
"""

import dataclasses
from dataclasses import dataclass, field
import math
from typing import Dict, List, Optional, Sequence, Tuple

from formation_planner_ros.core.curves import Curve
from formation_planner_ros.core.model import Scenario, STRIKE, Threat
from formation_planner_ros.core.planner import plan
from formation_planner_ros.core.reach import proven_unavoidable
from formation_planner_ros.core.replan import Committed, replan
import numpy as np

KINDS = {'far': ((250.0, 600.0), (50.0, 120.0)), 'close': ((120.0, 350.0), (80.0, 200.0))}
FLY_DT_S = 0.1


@dataclass
class Handover:
    """One accepted replan: when, how it was planned, the jumps at the splice."""

    time_s: float
    step: str
    planning_s: float
    velocity_jump_mps: float
    position_jump_m: float
    degraded: Tuple[str, ...] = ()


@dataclass
class ZoneEntry:
    """A zone a drone entered after it popped up, how deep, and whether it was unavoidable."""

    drone: str
    zone: str
    depth_m: float
    proven_unavoidable: bool
    after_failed_replan: bool


@dataclass
class MissionResult:
    """What one mission flew."""

    seed: int
    kind: str
    popups: int
    handovers: List[Handover] = field(default_factory=list)
    failed: List[str] = field(default_factory=list)
    failed_zones: List[str] = field(default_factory=list)
    entries: List[ZoneEntry] = field(default_factory=list)
    min_separation_m: float = math.inf
    all_arrived: bool = True
    flown_m: float = 0.0
    hindsight_m: Optional[float] = None
    zones: List[Threat] = field(default_factory=list)
    flown: Dict[str, Curve] = field(default_factory=dict)

    @property
    def safe(self) -> bool:
        """Return True when no zone was entered, d_min was kept and every drone arrived."""
        return not self.entries and self.d_min_kept and self.all_arrived

    d_min_kept: bool = True

    @property
    def safe_or_unavoidable(self) -> bool:
        """Return True when every zone entered was proven unavoidable (and the rest holds)."""
        return (all(e.proven_unavoidable for e in self.entries) and self.d_min_kept
                and self.all_arrived)


def _popup(rng: np.random.Generator, kind: str, committed: Committed, at_s: float,
           scenario: Scenario, name: str) -> Optional[Threat]:
    """Return a zone across a random drone's committed flight ahead of it, or None."""
    drones = [d.id for d in scenario.drones]
    drone = drones[int(rng.integers(len(drones)))]
    _, xy = committed.rest(drone, at_s).sample(0.5)
    return zone_across(rng, kind, xy, scenario, name, at_s)


def zone_across(rng: np.random.Generator, kind: str, xy: np.ndarray, scenario: Scenario,
                name: str, at_s: float) -> Optional[Threat]:
    """
    Return a strike zone of ``kind`` across the flight ``xy`` [m] ahead, or None.

    Its centre lies on the flight (within 0.3 radii of it) at a random
    distance along it; ``None`` when the flight is too short or the zone
    would come within 2 d_min of a goal. ``at_s`` [s] is when it pops up.
    """
    (ahead_lo, ahead_hi), (r_lo, r_hi) = KINDS[kind]
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    ahead = rng.uniform(ahead_lo, ahead_hi)
    if along[-1] < ahead + 50.0:
        return None
    k = int(np.searchsorted(along, ahead))
    tangent = xy[min(k + 1, len(xy) - 1)] - xy[max(k - 1, 0)]
    normal = np.array([-tangent[1], tangent[0]]) / max(float(np.hypot(*tangent)), 1e-9)
    radius = rng.uniform(r_lo, r_hi)
    centre = xy[k] + rng.uniform(-0.3, 0.3) * radius * normal
    zone = Threat(name, STRIKE, (float(centre[0]), float(centre[1])), float(radius), at_s)
    for d in scenario.drones:
        if math.dist(d.goal, zone.center) <= radius + 2.0 * scenario.min_separation_m:
            return None
    return zone


def _jumps(before: Curve, after: Curve, t: float) -> Tuple[float, float]:
    eps = 1e-6
    x0, x1 = before(np.array([t])), after(np.array([t + eps]))
    v0, v1 = before.velocity(np.array([t - eps])), after.velocity(np.array([t + eps]))
    return float(np.hypot(*(v1 - v0)[0])), float(np.hypot(*(x1 - x0)[0]))


def run_mission(base: Scenario, seed: int, kind: str, popups: int = 4,
                latency_s: float = 0.3, hindsight: bool = True,
                time_budget_s: float = 5.0) -> MissionResult:
    """
    Fly one mission of ``base`` with ``popups`` zones of ``kind``; return what was flown.

    Each replan may plan for ``time_budget_s`` [s] of wall time.
    """
    rng = np.random.default_rng(np.random.SeedSequence([seed, 17 if kind == 'far' else 29]))
    result = MissionResult(seed, kind, 0)
    horizon = base.horizon_s
    first = replan(base, None, 0.0, seed=seed)
    if not first.ok:
        result.failed.append(f'first plan: {first.plan.failure_code}')
        result.all_arrived = False
        return result
    committed = Committed(first.flown, 0.0)
    times = np.sort(rng.uniform(5.0, 0.7 * horizon, popups))
    zones: List[Threat] = list(base.threats)
    for n, t_pop in enumerate(times):
        zone = None
        for _ in range(20):
            zone = _popup(rng, kind, committed, float(t_pop), base, f'pop{n}')
            if zone is not None:
                break
        if zone is None:
            continue
        result.popups += 1
        zones.append(zone)
        world = dataclasses.replace(base, threats=tuple(zones))
        handover = float(t_pop) + latency_s
        left = max(horizon - handover, 10.0)
        outcome = replan(world, committed, handover, seed=seed + n + 1, horizon_s=left,
                         time_budget_s=time_budget_s)
        if not outcome.ok:
            result.failed.append(f'{outcome.plan.failure_code}: {outcome.plan.failure}')
            result.failed_zones.append(zone.id)
            continue
        worst_v = worst_x = 0.0
        for drone, curve in outcome.flown.items():
            if drone in outcome.kept:
                continue
            dv, dx = _jumps(committed.curves[drone], curve, handover - committed.start_s)
            worst_v, worst_x = max(worst_v, dv), max(worst_x, dx)
        result.handovers.append(Handover(handover, outcome.step, outcome.plan.planning_time_s,
                                         worst_v, worst_x, outcome.plan.relaxed))
        committed = Committed(outcome.flown, committed.start_s, outcome.crosses)
    _judge(result, base, committed, zones, latency_s)
    result.zones = [z for z in zones if z.kind == STRIKE]
    result.flown = dict(committed.curves)
    if hindsight and result.popups:
        known = plan(dataclasses.replace(base, threats=tuple(zones)), seed=seed)
        if known.ok:
            result.hindsight_m = sum(d.length_m for d in known.drones)
    return result


def _judge(result: MissionResult, base: Scenario, committed: Committed,
           zones: Sequence[Threat], latency_s: float) -> None:
    """Judge the flown tracks: zones entered after popping up, d_min, arrivals, length."""
    end = max(c.arrival_s for c in committed.curves.values()) + committed.start_s
    handovers = np.array([h.time_s for h in result.handovers])
    t = np.append(np.arange(0.0, end, FLY_DT_S), end)
    tracks = {d: committed.curves[d](t - committed.start_s) for d in committed.curves}
    for d in base.drones:
        xy = tracks[d.id]
        result.flown_m += float(np.hypot(*np.diff(xy, axis=0).T).sum())
        if math.dist(xy[-1], d.goal) > 1.0:
            result.all_arrived = False
        for z in zones:
            if z.kind != STRIKE:
                continue
            after = t >= z.appear_s
            depth = z.radius - np.hypot(xy[:, 0] - z.center[0], xy[:, 1] - z.center[1])
            if not np.any(after & (depth > 0.0)):
                continue
            inside = after & (depth > 0.0)
            starts = np.nonzero(inside & ~np.r_[False, inside[:-1]])[0]
            curve = committed.curves[d.id]
            entered = [float(t[k]) if k == 0 or t[k - 1] < z.appear_s else
                       _entry_s(curve, committed.start_s, z, float(t[k - 1]), float(t[k]))
                       for k in starts]
            proof = all(_entry_unavoidable(committed, d.id, e, z, zones, handovers, latency_s,
                                           base.max_accel_mps2) for e in entered)
            result.entries.append(ZoneEntry(d.id, z.id, float(depth[after].max()), proof,
                                            z.id in result.failed_zones))
    names = list(tracks)
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            gap = float(np.hypot(*(tracks[names[i]] - tracks[names[j]]).T).min())
            result.min_separation_m = min(result.min_separation_m, gap)
    result.d_min_kept = result.min_separation_m >= base.min_separation_m - 1e-6


def _entry_s(curve: Curve, start_s: float, zone: Threat, lo: float, hi: float) -> float:
    """Return when [s] the curve enters ``zone`` between ``lo`` (outside) and ``hi`` (inside)."""
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        xy = curve(np.array([mid - start_s]))[0]
        if math.dist(xy, zone.center) < zone.radius:
            hi = mid
        else:
            lo = mid
    return hi


def _entry_unavoidable(committed: Committed, drone: str, entered_s: float, zone: Threat,
                       zones: Sequence[Threat], handovers: np.ndarray, latency_s: float,
                       max_accel: float) -> bool:
    """
    Return True when the drone's entry into ``zone`` at ``entered_s`` [s] was proven unavoidable.

    Before the handover of the zone's own pop-up the drone could not react;
    later, the entry is proven at a replan between that handover and the
    entry when from the drone's state there no flight keeps out of every zone
    known then (see the module docstring).
    """
    if entered_s <= zone.appear_s + latency_s + 1e-9:
        return True
    own = zone.appear_s + latency_s - 1e-9
    curve = committed.curves[drone]
    for at in handovers[(handovers >= own) & (handovers <= entered_s)]:
        known = [z for z in zones if z.kind == STRIKE and z.appear_s + latency_s <= at + 1e-9]
        t = np.array([at - committed.start_s])
        if proven_unavoidable(curve(t)[0], curve.velocity(t)[0], known, max_accel):
            return True
    return False


def summarise(results: Sequence[MissionResult]) -> Dict[str, object]:
    """Return the closed-loop table: rates, failures by reason, jumps, reaction times."""
    def pct(values):
        return 100.0 * sum(values) / max(len(values), 1)

    handovers = [h for r in results for h in r.handovers]
    jumps = np.array([h.velocity_jump_mps for h in handovers]) if handovers else np.zeros(1)
    moves = np.array([h.position_jump_m for h in handovers]) if handovers else np.zeros(1)
    react = np.array([h.planning_s for h in handovers]) if handovers else np.zeros(1)
    failures: Dict[str, int] = {}
    for r in results:
        for f in r.failed:
            key = f.split(':')[0]
            failures[key] = failures.get(key, 0) + 1
    steps: Dict[str, int] = {}
    for h in handovers:
        steps[h.step] = steps.get(h.step, 0) + 1
    entries = [e for r in results for e in r.entries]
    extra = [r.flown_m / r.hindsight_m - 1.0 for r in results if r.hindsight_m]
    return {
        'missions': len(results),
        'safe_pct': pct([r.safe for r in results]),
        'safe_or_unavoidable_pct': pct([r.safe_or_unavoidable for r in results]),
        'popups': sum(r.popups for r in results),
        'replans': len(handovers),
        'failed_replans': failures,
        'steps': steps,
        'zones_entered': len(entries),
        'entered_unavoidable': sum(e.proven_unavoidable for e in entries),
        'entered_after_failed_replan': sum(e.after_failed_replan for e in entries),
        'velocity_jump_mps': {q: float(np.percentile(jumps, p)) for q, p in
                              (('p50', 50), ('p95', 95), ('max', 100))},
        'position_jump_m': float(moves.max()),
        'reaction_s': {q: float(np.percentile(react, p)) for q, p in
                       (('p50', 50), ('p95', 95), ('max', 100))},
        'extra_length_pct': 100.0 * float(np.mean(extra)) if extra else None,
        'd_min_kept_pct': pct([r.d_min_kept for r in results]),
        'arrived_pct': pct([r.all_arrived for r in results]),
    }
