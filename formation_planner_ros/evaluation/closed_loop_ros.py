"""
Closed-loop missions over ROS 2: the replanner and the mock formation fly, zones pop up.

The ``replanner`` and ``mock_formation`` console scripts run as separate
processes on a ROS domain of their own (discovery on localhost only), in
simulated time (``mock_formation`` publishes ``/clock`` at ``time_scale``).
This process runs a probe node that pops strike zones up across the drones'
current paths at random simulated times (the full set on ``/threats``, as a
threat publisher does), records the poses the mock formation flies and every
path it receives, and judges the mission on the flown tracks:

- the *handover*: when a new path arrives, how far its position and velocity
  at that instant are from the path the drone was flying. The velocity is
  that of the curve the poses sample (a cubic spline through them), so that
  two paths sampled from the same curve at different instants agree; what a
  follower that interpolates the poses *linearly* sees is reported too (in a
  turn it differs between two samplings by up to about the curve's
  acceleration times ``path_dt``, handover or not);
- how hard every received path asks the drone to accelerate: the largest
  second divided difference of its poses, a weighted mean of the curve's
  acceleration, so it is at most the curve's largest acceleration; a jump
  in velocity anywhere in the path (its splice included) shows up in it;
- the reaction time from a pop-up to new paths of every drone [s, wall];
- zones entered after they popped up, and whether entering was proven
  unavoidable (:func:`~formation_planner_ros.core.reach.proven_unavoidable`)
  as on the core API's missions: a drone can react
  :data:`HANDOVER_LATENCY_S` after a pop-up at the earliest (the least
  handover a replan may have); an entry before that instant of its zone's
  pop-up could not be helped, a later one is proven from the drone's state
  at that instant of its zone's or a later pop-up (before the entry),
  against the zones popped up by then. The judge does not ask when the
  paths came: a slow replanner gains nothing;
- ``d_min`` between drones, and every drone at its goal (within
  :data:`ARRIVAL_M`, by :data:`ARRIVAL_SLACK_S` after ``T``).
"""

from dataclasses import dataclass, field
import math
from pathlib import Path as FilePath
import tempfile
import time
from typing import Dict, List, Optional, Tuple

from formation_planner_ros.core import load_scenario, Scenario
from formation_planner_ros.core.model import Threat
from formation_planner_ros.core.reach import proven_unavoidable
from formation_planner_ros.evaluation.closed_loop import zone_across
from formation_planner_ros.evaluation.demo import heading_to_goal, node_command
from formation_planner_ros.evaluation.package_files import scenario_file
from formation_planner_ros.evaluation.ros_harness import (
    ChildProcesses, ros_domain_id, ros_environment, spin_until, use_ros_domain)
from formation_planner_ros.ros.conversions import path_bytes_to_arrays, time_to_ns
from formation_planner_ros.ros.qos import PATH_QOS, POSE_QOS, THREATS_QOS
from formation_planner_ros.ros.threat_markers import threats_to_marker_array
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from scipy.interpolate import CubicSpline
import yaml

ARRIVAL_M = 2.0
#: A mission ends when every drone is at its goal, at the latest this long after T [s]:
#: a degraded replan may give the arrival by T up (drones that braked and held, then
#: flew on, arrived up to 44 s after T on the core API).
ARRIVAL_SLACK_S = 60.0
#: Poses every 0.1 s (the default is 0.5 s): fine enough that the poses resolve the
#: velocity of the curve they sample to about 0.1 m/s in a turn at the limit [s].
PATH_DT_S = 0.1
#: The least time from a replan's start to its handover [s of mission time], as on the
#: core API's missions (closed_loop.run_mission's latency_s).
HANDOVER_LATENCY_S = 0.3


@dataclass
class PathSwitch:
    """
    A new path arriving while a drone flies another: the jump it sees [m], [m/s].

    ``velocity_jump_mps`` compares the curves the two paths sample,
    ``linear_velocity_jump_mps`` the mean velocities over the next 0.25 s of
    their linear interpolations.
    """

    drone: str
    sim_s: float
    position_jump_m: float
    velocity_jump_mps: float
    linear_velocity_jump_mps: float


@dataclass(frozen=True)
class Short:
    """A drone that did not reach its goal, and what its last received path asked of it."""

    drone: str
    seed: int
    end_s: float              # the last pose's stamp [s]
    distance_m: float         # from the last pose to the goal [m]
    path_end_s: float         # the last received path's last stamp [s]
    path_distance_m: float    # from that path's last pose to the goal [m]
    paths: int                # paths received for the drone
    path_received_s: float    # simulated time the last path arrived [s]

    def reason(self) -> str:
        """Return which of the planner, the timing or the flying left the drone short."""
        if self.path_distance_m > ARRIVAL_M:
            return 'its last path ends %.0f m from the goal' % self.path_distance_m
        if self.path_end_s > self.end_s:
            return 'its last path arrives at t=%.1f s, after the mission ended' % self.path_end_s
        return 'its last path reaches the goal at t=%.1f s but the drone did not follow it' \
            % self.path_end_s


@dataclass
class RosMission:
    """What one mission over ROS flew."""

    seed: int
    kind: str
    popups: List[Threat] = field(default_factory=list)
    switches: List[PathSwitch] = field(default_factory=list)
    reaction_s: List[float] = field(default_factory=list)
    entered: List[Tuple[str, str, float, bool]] = field(default_factory=list)
    min_separation_m: float = math.inf
    arrived: bool = False
    wall_s: float = 0.0
    max_accel_mps2: float = math.inf
    path_accel_mps2: float = 0.0         # the most any received path asks for [m/s^2]
    short: List[Short] = field(default_factory=list)

    @property
    def safe_or_unavoidable(self) -> bool:
        """Return True when every zone entered was proven unavoidable and the rest holds."""
        return all(e[3] for e in self.entered) and self.arrived and \
            self.min_separation_m >= 10.0 - 1e-6


class _Timed:
    """A received path as absolute stamps [s] and positions [m]."""

    def __init__(self, t: np.ndarray, xy: np.ndarray) -> None:
        """Keep stamps ``t`` [s] (non-decreasing; of equal ones the last) and positions [m]."""
        t = np.asarray(t, dtype=float)
        keep = np.append(np.diff(t) > 0.0, True)
        self.t = t[keep]
        self.xy = np.asarray(xy, dtype=float)[keep]
        self._spline = CubicSpline(self.t, self.xy) if len(self.t) >= 4 else None

    @classmethod
    def from_cdr(cls, data: bytes) -> '_Timed':
        """Return the path of a ``nav_msgs/Path`` from its CDR bytes."""
        _, start_ns, t, xy, _ = path_bytes_to_arrays(data, yaw=False)
        return cls(start_ns * 1e-9 + t, xy)

    def at(self, t: float) -> np.ndarray:
        """Return the linearly interpolated position [m] at ``t`` [s]."""
        return np.array([np.interp(t, self.t, self.xy[:, 0]), np.interp(t, self.t, self.xy[:, 1])])

    def linear_velocity(self, t: float, h: float = 0.25) -> np.ndarray:
        """Return the mean velocity [m/s] of the linear interpolation over the next ``h`` [s]."""
        return (self.at(t + h) - self.at(t)) / h

    def velocity(self, t: float) -> np.ndarray:
        """Return the velocity [m/s] at ``t`` [s] of the cubic spline through the poses."""
        if self._spline is None:
            return self.linear_velocity(t)
        return np.asarray(self._spline(min(max(t, self.t[0]), self.t[-1]), 1))

    def max_accel_mps2(self) -> float:
        """
        Return the largest second divided difference of the poses [m/s^2].

        ``2 [x_0, x_1, x_2]`` is a mean of the acceleration over ``t_0..t_2``
        weighted by a positive kernel, so no curve through the poses
        accelerates less at its hardest.
        """
        if len(self.t) < 3:
            return 0.0
        v = np.diff(self.xy, axis=0) / np.diff(self.t)[:, None]
        a = 2.0 * np.diff(v, axis=0) / (self.t[2:] - self.t[:-2])[:, None]
        return float(np.hypot(a[:, 0], a[:, 1]).max())


class Probe(Node):
    """Pops zones up, records poses and paths, measures the path switches."""

    def __init__(self, drones, frame_id: str, **kwargs) -> None:
        """Subscribe every drone's pose and path; publish the threat set."""
        super().__init__('closed_loop_probe', parameter_overrides=[
            Parameter('use_sim_time', value=True)], **kwargs)
        self.frame_id = frame_id
        self.poses: Dict[str, List[Tuple[float, float, float]]] = {d: [] for d in drones}
        self.paths: Dict[str, List[Tuple[float, _Timed]]] = {d: [] for d in drones}
        self.switches: List[PathSwitch] = []
        self.received_s: Dict[str, float] = {}
        self.path_accel_mps2 = 0.0
        self.threat_pub = self.create_publisher(type(threats_to_marker_array([], 'map')),
                                                'threats', THREATS_QOS)
        for d in drones:
            self.create_subscription(PoseStamped, f'{d}/pose',
                                     lambda m, d=d: self._on_pose(d, m), POSE_QOS)
            self.create_subscription(Path, f'{d}/planned_path',
                                     lambda m, d=d: self._on_path(d, m), PATH_QOS, raw=True)

    def sim_s(self) -> float:
        """Return the simulated time [s]."""
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_pose(self, drone: str, msg: PoseStamped) -> None:
        self.poses[drone].append((time_to_ns(msg.header.stamp) * 1e-9, msg.pose.position.x,
                                  msg.pose.position.y))

    def _on_path(self, drone: str, data: bytes) -> None:
        new = _Timed.from_cdr(data)
        now = self.sim_s()
        self.path_accel_mps2 = max(self.path_accel_mps2, new.max_accel_mps2())
        if self.paths[drone] and now > 0.0:
            old = self.paths[drone][-1][1]
            self.switches.append(PathSwitch(
                drone, now, float(np.hypot(*(new.at(now) - old.at(now)))),
                float(np.hypot(*(new.velocity(now) - old.velocity(now)))),
                float(np.hypot(*(new.linear_velocity(now) - old.linear_velocity(now))))))
        self.paths[drone].append((time.monotonic(), new))
        self.received_s[drone] = now


def _parameters(scenario: Scenario, time_scale: float, seed: int) -> Dict[str, dict]:
    drones = [d.id for d in scenario.drones]
    starts = [float(v) for d in scenario.drones for v in d.start]
    replanner = {
        'use_sim_time': True, 'drones': drones, 'starts': starts,
        'goals': [float(v) for d in scenario.drones for v in d.goal],
        'frame_id': scenario.frame_id, 'horizon_s': float(scenario.horizon_s),
        'min_separation_m': float(scenario.min_separation_m), 'seed': int(seed),
        'max_speed_mps': float(scenario.max_speed_mps),
        'max_accel_mps2': float(scenario.max_accel_mps2), 'mission_clock': 'first_plan',
        'path_dt': PATH_DT_S,
        # the least handover latency is wall time: at time_scale x the drones would fly
        # time_scale x as far before a new plan takes over as on the core API's missions
        'handover_latency_s': HANDOVER_LATENCY_S / float(time_scale),
    }
    if scenario.bounds is not None:
        b = scenario.bounds
        replanner['bounds'] = [float(b.x_min), float(b.y_min), float(b.x_max), float(b.y_max)]
    mock = {'drones': list(drones), 'starts': list(starts), 'frame_id': scenario.frame_id,
            'headings_rad': [heading_to_goal(d) for d in scenario.drones],
            # it owns simulated time at every scale (the replanner runs on /clock)
            'time_scale': float(time_scale), 'publish_clock': True, 'rate_hz': 50.0,
            'wait_for_subscribers': 2,
            'max_speed_mps': 2.0 * float(scenario.max_speed_mps)}
    return {'replanner': {'ros__parameters': replanner},
            'mock_formation': {'ros__parameters': mock}}


def _popup(rng, kind: str, probe: Probe, drones, n: int, scenario: Scenario
           ) -> Optional[Threat]:
    """Return a zone across a random drone's current path, ahead of where it is now."""
    drone = drones[int(rng.integers(len(drones)))]
    if not probe.paths[drone] or not probe.poses[drone]:
        return None
    path = probe.paths[drone][-1][1]
    now = probe.sim_s()
    xy = np.vstack([probe.poses[drone][-1][1:], path.xy[path.t >= now]])
    return zone_across(rng, kind, xy, scenario, f'strike/{n}', now)


def entry_proven(track: np.ndarray, entry_s: float, zone: Threat, popups: List[Threat],
                 max_accel: float) -> bool:
    """
    Return True when a drone's entry into ``zone`` at ``entry_s`` [s] was proven unavoidable.

    ``track`` holds rows ``t`` [s], ``x``, ``y`` [m] of the flown poses;
    ``popups`` every zone popped up, ``max_accel`` [m/s^2] the drone's
    bound (see the module docstring).
    """
    if entry_s <= zone.appear_s + HANDOVER_LATENCY_S:
        return True             # before the drone could react
    for pop in popups:          # this one's replan, and every later one's before the entry
        react = pop.appear_s + HANDOVER_LATENCY_S
        if pop.appear_s < zone.appear_s or react > entry_s:
            continue
        k = min(max(int(np.searchsorted(track[:, 0], react)), 1), len(track) - 1)
        v = (track[k, 1:] - track[k - 1, 1:]) / max(track[k, 0] - track[k - 1, 0], 1e-6)
        known = [z for z in popups if z.appear_s <= pop.appear_s]
        if proven_unavoidable(track[k, 1:], v, known, max_accel):
            return True
    return False


def _judge(mission: RosMission, probe: Probe, scenario: Scenario) -> None:
    tracks = {d: np.array(p) for d, p in probe.poses.items() if p}
    goals = {d.id: d.goal for d in scenario.drones}
    mission.arrived = all(len(tr) and math.dist(tr[-1, 1:], goals[d]) <= ARRIVAL_M
                          for d, tr in tracks.items())
    for d, tr in tracks.items():
        gap = math.dist(tr[-1, 1:], goals[d])
        if gap > ARRIVAL_M and probe.paths[d]:
            last = probe.paths[d][-1][1]
            mission.short.append(Short(
                d, mission.seed, float(tr[-1, 0]), gap, float(last.t[-1]),
                math.dist(last.xy[-1], goals[d]), len(probe.paths[d]),
                probe.received_s.get(d, math.nan)))
    for d, tr in tracks.items():
        for zone in mission.popups:
            depth = zone.radius - np.hypot(tr[:, 1] - zone.center[0], tr[:, 2] - zone.center[1])
            after = tr[:, 0] >= zone.appear_s
            if not np.any(after & (depth > 0.0)):
                continue
            entry_s = float(tr[after & (depth > 0.0), 0][0])
            proof = entry_proven(tr, entry_s, zone, mission.popups, scenario.max_accel_mps2)
            mission.entered.append((d, zone.id, float(depth[after].max()), proof))
    names = list(tracks)
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            a, b = tracks[names[i]], tracks[names[j]]
            common, ia, ib = np.intersect1d(a[:, 0], b[:, 0], return_indices=True)
            if len(common):
                gap = np.hypot(*(a[ia, 1:] - b[ib, 1:]).T).min()
                mission.min_separation_m = min(mission.min_separation_m, float(gap))


def run_ros_mission(seed: int, kind: str, popups: int = 3, time_scale: float = 4.0,
                    until_s: Optional[float] = None, domain_id: Optional[int] = None,
                    log_dir: Optional[str] = None) -> RosMission:
    """Fly one closed-loop mission of paper scenario 1 over ROS; see the module docstring."""
    scenario = load_scenario(scenario_file('paper_scenario1.yaml'))
    scenario = type(scenario)(**{**scenario.__dict__, 'threats': ()})
    drones = [d.id for d in scenario.drones]
    rng = np.random.default_rng(np.random.SeedSequence([seed, 41 if kind == 'far' else 43]))
    end_s = until_s if until_s is not None else scenario.horizon_s + ARRIVAL_SLACK_S
    times = sorted(rng.uniform(8.0, min(0.6 * scenario.horizon_s, 0.7 * end_s), popups))
    domain = ros_domain_id('closed-loop') if domain_id is None else domain_id
    out = FilePath(log_dir or tempfile.mkdtemp(prefix='closed_loop_ros_'))
    out.mkdir(parents=True, exist_ok=True)
    params = out / 'params.yaml'
    params.write_text(yaml.safe_dump(_parameters(scenario, time_scale, seed)),
                      encoding='utf-8')
    use_ros_domain(domain)
    mission = RosMission(seed, kind, max_accel_mps2=float(scenario.max_accel_mps2))
    context = Context()
    rclpy.init(context=context)
    processes = ChildProcesses(out, ros_environment(domain), merge_stderr=True)
    probe = None
    started = time.monotonic()
    try:
        probe = Probe(drones, scenario.frame_id, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(probe)
        probe.threat_pub.publish(threats_to_marker_array([], scenario.frame_id))
        processes.start('replanner', node_command('replanner', str(params)))
        processes.start('mock_formation', node_command('mock_formation', str(params)))
        deadline = 60.0
        if not spin_until(executor, lambda: all(probe.paths[d] for d in drones), deadline,
                          stop=processes.dead):
            raise RuntimeError(f'no first plan: {processes.log_tail("replanner")}')
        wall_limit = started + 2.0 * end_s / time_scale + 60.0
        pending = list(times)
        while probe.sim_s() < end_s and time.monotonic() < wall_limit:
            executor.spin_once(timeout_sec=0.02)
            if pending and probe.sim_s() >= pending[0]:
                pending.pop(0)
                zone = None
                for _ in range(20):
                    zone = _popup(rng, kind, probe, drones, len(mission.popups), scenario)
                    if zone is not None:
                        break
                if zone is None:
                    continue
                mission.popups.append(zone)
                counts = {d: len(probe.paths[d]) for d in drones}
                sent = time.monotonic()
                probe.threat_pub.publish(threats_to_marker_array(mission.popups,
                                                                 scenario.frame_id))
                if spin_until(executor, lambda: all(len(probe.paths[d]) > counts[d]
                                                    for d in drones), 20.0):
                    mission.reaction_s.append(max(probe.paths[d][-1][0] for d in drones)
                                              - sent)
            if until_s is None and all(
                    probe.poses[d] and math.dist(probe.poses[d][-1][1:], goal) < ARRIVAL_M
                    for d, goal in ((d.id, d.goal) for d in scenario.drones)):
                break
        mission.switches = list(probe.switches)
        mission.path_accel_mps2 = probe.path_accel_mps2
        _judge(mission, probe, scenario)
        if until_s is not None:
            mission.arrived = True      # a truncated mission is judged on what it flew
    finally:
        processes.stop()
        if probe is not None:
            probe.destroy_node()
        context.try_shutdown()
    mission.wall_s = time.monotonic() - started
    return mission


def summarise_ros(missions: List[RosMission]) -> Dict[str, object]:
    """Return the table of ROS missions: safety, handover jumps, reaction times."""
    switches = [s for m in missions for s in m.switches]

    def spread(values: List[float]) -> Dict[str, float]:
        a = np.array(values) if values else np.zeros(1)
        return {'p50': float(np.median(a)), 'p95': float(np.percentile(a, 95)),
                'max': float(a.max())}

    react = np.array([r for m in missions for r in m.reaction_s]) \
        if any(m.reaction_s for m in missions) else np.zeros(1)
    return {
        'missions': len(missions),
        'safe_or_unavoidable': sum(m.safe_or_unavoidable for m in missions),
        'popups': sum(len(m.popups) for m in missions),
        'zones_entered': sum(len(m.entered) for m in missions),
        'entered_unavoidable': sum(e[3] for m in missions for e in m.entered),
        'position_jump_m': spread([s.position_jump_m for s in switches]),
        'velocity_jump_mps': spread([s.velocity_jump_mps for s in switches]),
        'linear_velocity_jump_mps': spread([s.linear_velocity_jump_mps for s in switches]),
        'path_accel_mps2_max': max((m.path_accel_mps2 for m in missions), default=0.0),
        'max_accel_mps2': min((m.max_accel_mps2 for m in missions), default=math.inf),
        'reaction_wall_s': {'p50': float(np.median(react)), 'max': float(react.max())},
        'min_separation_m': min(m.min_separation_m for m in missions),
        'short': [f'seed {s.seed} {s.drone}: {s.distance_m:.0f} m from its goal at '
                  f't={s.end_s:.1f} s; {s.reason()} ({s.paths} paths, the last at '
                  f't={s.path_received_s:.1f} s)' for m in missions for s in m.short],
    }
