"""
Live demo over ROS 2: the paper's scenario 1 with pop-up threats.

``python -m formation_planner_ros.tools.demo`` (``make demo``) starts the
``replanner``, ``threat_publisher`` and ``mock_formation`` console scripts as
separate processes, on a ROS domain of their own with discovery limited to
this machine, in simulated time (``mock_formation`` publishes ``/clock``,
``time_scale`` times faster than real time). The demo process subscribes to
the poses, paths, threats and diagnostics, stops everything once every drone
reached its goal (or at a wall-time deadline), writes a picture of what was
flown and prints a summary. Exit code 0 means: every drone arrived, no strike
zone was entered and ``d_min`` was kept.
"""

import argparse
from dataclasses import dataclass, field
import itertools
import json
import math
import os
from pathlib import Path as FilePath
import shutil
import signal
import subprocess
import sys
import time
from typing import Dict, List, Optional, Sequence, Tuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from formation_planner_ros.core import load_scenario, Scenario, ScenarioError, STRIKE
from formation_planner_ros.core.model import Threat
from formation_planner_ros.ros.conversions import (
    apply_marker_array, MessageError, path_to_arrays, time_to_ns)
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import MarkerArray
import yaml

PACKAGE = 'formation_planner_ros'
SCENARIO_NAME = 'demo_popup.yaml'
EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
NODES = ('replanner', 'threat_publisher', 'mock_formation')
_NS_PER_S = 1e9

RECORD_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=200, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE)
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL)


class DemoError(RuntimeError):
    """The demo cannot run; the message says why."""


def default_scenario_path() -> FilePath:
    """Return the demo scenario: from the source tree, else from the installed share."""
    here = FilePath(__file__).resolve().parents[2] / 'config' / 'scenarios' / SCENARIO_NAME
    if here.is_file():
        return here
    return FilePath(sys.prefix) / 'share' / PACKAGE / 'config' / 'scenarios' / SCENARIO_NAME


def heading_to_goal(drone) -> float:
    """Return the heading [rad] from a drone's start to its goal (its initial heading)."""
    if drone.heading_rad is not None:
        return float(drone.heading_rad)
    return math.atan2(drone.goal[1] - drone.start[1], drone.goal[0] - drone.start[0])


def node_parameters(scenario: Scenario, scenario_file: str, time_scale: float,
                    rate_hz: float, seed: int) -> Dict[str, dict]:
    """Return the ROS parameter file contents for the three nodes of the demo."""
    drones = [d.id for d in scenario.drones]
    starts = [float(v) for d in scenario.drones for v in d.start]
    goals = [float(v) for d in scenario.drones for v in d.goal]
    replanner = {
        'use_sim_time': True, 'drones': drones, 'starts': starts, 'goals': goals,
        'frame_id': scenario.frame_id, 'horizon_s': float(scenario.horizon_s),
        'min_separation_m': float(scenario.min_separation_m),
        'max_turn_rad': float(scenario.max_turn_rad), 'eta': float(scenario.eta),
        'seed': int(seed), 'path_dt': 0.5,
        'max_path_length_m': float(scenario.max_path_length_m or 0.0),
    }
    if scenario.bounds is not None:
        b = scenario.bounds
        replanner['bounds'] = [float(b.x_min), float(b.y_min), float(b.x_max), float(b.y_max)]
    mock = {
        'drones': list(drones), 'starts': list(starts), 'frame_id': scenario.frame_id,
        'headings_rad': [heading_to_goal(d) for d in scenario.drones],
        'time_scale': float(time_scale), 'publish_clock': True, 'rate_hz': float(rate_hz),
        'wait_for_subscribers': 2,  # the replanner and the demo's recorder
    }
    threats = {'use_sim_time': True, 'scenario_file': str(scenario_file),
               'frame_id': scenario.frame_id}
    return {'replanner': {'ros__parameters': replanner},
            'mock_formation': {'ros__parameters': mock},
            'threat_publisher': {'ros__parameters': threats}}


def node_command(name: str, params_file: str) -> List[str]:
    """Return the command that starts node ``name`` (its console script) with a params file."""
    bin_dir = os.path.dirname(sys.executable)
    script = shutil.which(name, path=bin_dir + os.pathsep + os.environ.get('PATH', ''))
    start = [script] if script else [sys.executable, '-m', f'{PACKAGE}.ros.{name}']
    return start + ['--ros-args', '--params-file', params_file]


@dataclass
class FlightRecord:
    """What the demo saw on the topics; times are simulated ROS times [ns]."""

    drones: Tuple[str, ...]
    poses: Dict[str, List[Tuple[int, float, float]]] = field(default_factory=dict)
    paths: List[Tuple[str, int, np.ndarray]] = field(default_factory=list)
    threat_events: List[Tuple[int, Dict[str, Threat]]] = field(default_factory=list)
    plan_statuses: List[DiagnosticStatus] = field(default_factory=list)

    def latest(self, drone: str) -> Optional[Tuple[int, float, float]]:
        """Return the drone's latest ``(stamp [ns], x [m], y [m])``, ``None`` before any."""
        samples = self.poses.get(drone)
        return samples[-1] if samples else None


class Recorder(Node):
    """Records poses, paths, threats and replan diagnostics of the demo."""

    def __init__(self, drones: Sequence[str], frame_id: str, **kwargs):
        """Subscribe to every topic the demo summarises."""
        super().__init__('demo_recorder', **kwargs)
        self.record = FlightRecord(tuple(drones))
        self._frame_id = frame_id
        self._threats: Dict[str, Threat] = {}
        for drone in drones:
            self.record.poses[drone] = []
            self.create_subscription(PoseStamped, f'/{drone}/pose',
                                     lambda m, d=drone: self._on_pose(d, m), RECORD_QOS)
            self.create_subscription(Path, f'/{drone}/planned_path',
                                     lambda m, d=drone: self._on_path(d, m), LATCHED_QOS)
        self.create_subscription(MarkerArray, '/threats', self._on_threats, LATCHED_QOS)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                 RECORD_QOS)

    def _on_pose(self, drone: str, msg: PoseStamped) -> None:
        self.record.poses[drone].append(
            (time_to_ns(msg.header.stamp), msg.pose.position.x, msg.pose.position.y))

    def _on_path(self, drone: str, msg: Path) -> None:
        try:
            _, xy, _ = path_to_arrays(msg)
        except MessageError:
            return
        self.record.paths.append((drone, time_to_ns(msg.header.stamp), xy))

    def _on_threats(self, msg: MarkerArray) -> None:
        self._threats, _ = apply_marker_array(self._threats, msg, self._frame_id)
        stamp = time_to_ns(msg.markers[0].header.stamp) if msg.markers else 0
        self.record.threat_events.append((stamp, dict(self._threats)))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == 'replanner: plan':
                self.record.plan_statuses.append(status)


@dataclass(frozen=True)
class DemoSummary:
    """The outcome of a demo run (lengths [m], times [s] of simulated time)."""

    replans: int
    failed_replans: int
    min_separation_m: float
    min_strike_clearance_m: float
    arrival_s: Dict[str, Optional[float]]
    threats_seen: int

    def success(self, min_separation_m: float) -> bool:
        """Return True when all drones arrived, safely apart and outside every strike zone."""
        return (all(t is not None for t in self.arrival_s.values())
                and self.min_strike_clearance_m >= 0.0
                and self.min_separation_m >= min_separation_m)


def _active_threats(events: List[Tuple[int, Dict[str, Threat]]], t_ns: int) -> List[Threat]:
    """Return the threats known at time ``t_ns`` [ns]: the latest set stamped no later."""
    current: Dict[str, Threat] = {}
    for stamp, threats in events:
        if stamp <= t_ns:
            current = threats
    return list(current.values())


def summarize(record: FlightRecord, scenario: Scenario, start_ns: int,
              arrival_tolerance_m: float) -> DemoSummary:
    """Return the demo's summary; arrival times count from ``start_ns`` [ns]."""
    goals = {d.id: np.array(d.goal, dtype=float) for d in scenario.drones}
    by_stamp: Dict[int, Dict[str, np.ndarray]] = {}
    arrival: Dict[str, Optional[float]] = {}
    clearance = math.inf
    for drone, samples in record.poses.items():
        arrival[drone] = None
        for stamp, x, y in samples:
            p = np.array([x, y])
            by_stamp.setdefault(stamp, {})[drone] = p
            if arrival[drone] is None and np.hypot(*(p - goals[drone])) <= arrival_tolerance_m:
                arrival[drone] = (stamp - start_ns) / _NS_PER_S
            for threat in _active_threats(record.threat_events, stamp):
                if threat.kind == STRIKE:
                    gap = float(np.hypot(*(p - threat.center))) - threat.radius
                    clearance = min(clearance, gap)
    separation = math.inf
    for positions in by_stamp.values():
        if len(positions) < 2:
            continue
        for a, b in itertools.combinations(positions.values(), 2):
            separation = min(separation, float(np.hypot(*(a - b))))
    seen = set()
    for _, threats in record.threat_events:
        seen.update(threats)
    failed = sum(1 for s in record.plan_statuses if s.level == DiagnosticStatus.ERROR)
    plans = len({stamp for _, stamp, _ in record.paths})
    return DemoSummary(replans=plans, failed_replans=failed, min_separation_m=separation,
                       min_strike_clearance_m=clearance, arrival_s=arrival,
                       threats_seen=len(seen))


def margin_series(record: FlightRecord,
                  start_ns: int) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return ``(t [s], separation [m], strike clearance [m])`` over the flight.

    One entry per pose stamp at which every drone's pose was recorded:
    the smallest distance between two drones and the smallest clearance of
    any drone to the strike zones active then (``inf`` without any).
    """
    by_stamp: Dict[int, Dict[str, np.ndarray]] = {}
    for drone, samples in record.poses.items():
        for stamp, x, y in samples:
            by_stamp.setdefault(stamp, {})[drone] = np.array([x, y])
    rows = []
    for stamp in sorted(by_stamp):
        positions = by_stamp[stamp]
        if len(positions) != len(record.drones):
            continue
        pairs = [float(np.hypot(*(a - b)))
                 for a, b in itertools.combinations(positions.values(), 2)]
        gaps = [float(np.hypot(*(p - t.center))) - t.radius
                for t in _active_threats(record.threat_events, stamp) if t.kind == STRIKE
                for p in positions.values()]
        rows.append(((stamp - start_ns) / _NS_PER_S, min(pairs, default=math.inf),
                     min(gaps, default=math.inf)))
    if not rows:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    t, separation, clearance = (np.array(column) for column in zip(*rows))
    return t, separation, clearance


def record_to_dict(record: FlightRecord, start_ns: int) -> dict:
    """Return the record as plain data for JSON (times [s] from ``start_ns``, lengths [m])."""
    def seconds(stamp: int) -> float:
        return round((stamp - start_ns) / _NS_PER_S, 6)
    return {
        'drones': list(record.drones),
        'poses': {d: [[seconds(t), x, y] for t, x, y in samples]
                  for d, samples in record.poses.items()},
        'plans': [{'drone': d, 't': seconds(stamp), 'xy': xy.tolist()}
                  for d, stamp, xy in record.paths],
        'threat_sets': [{'t': seconds(stamp), 'threats': [
            {'id': name, 'kind': th.kind, 'center': list(th.center), 'radius': th.radius}
            for name, th in sorted(threats.items())]} for stamp, threats in record.threat_events],
    }


def format_summary(summary: DemoSummary, scenario: Scenario) -> str:
    """Return the summary as the lines the demo prints."""
    lines = [
        f'plans published: {summary.replans} '
        f'(failed replans kept the last plan: {summary.failed_replans})',
        f'threats seen: {summary.threats_seen}',
        f'min separation flown: {summary.min_separation_m:.1f} m '
        f'(d_min {scenario.min_separation_m:g} m)',
        f'min strike clearance flown: {summary.min_strike_clearance_m:.1f} m',
    ]
    for drone, t in summary.arrival_s.items():
        lines.append(f'{drone}: ' + ('did NOT arrive' if t is None else
                                     f'arrived {t:.1f} s after the first plan '
                                     f'(T = {scenario.horizon_s:g} s)'))
    verdict = 'OK' if summary.success(scenario.min_separation_m) else 'FAILED'
    lines.append(f'demo {verdict}')
    return '\n'.join(lines)


def plot_flight(record: FlightRecord, scenario: Scenario, summary: DemoSummary,
                start_ns: int, path: FilePath) -> None:
    """
    Write a PNG of what was flown to ``path``.

    Left: the threats (labelled with their pop-up times), every published
    plan (dashed), the flown tracks (solid), starts and goals. Right: the
    smallest separation and strike clearance over the flight [m].
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    figure = Figure(figsize=(14, 7))
    FigureCanvasAgg(figure)
    ax = figure.add_subplot(1, 2, 1)
    appear = {f'{t.kind}/{_marker_number(t.id)}': t.appear_s for t in scenario.threats}
    seen: Dict[str, Threat] = {}
    for _, threats in record.threat_events:
        seen.update(threats)
    for name, threat in seen.items():
        strike = threat.kind == STRIKE
        ax.add_patch(Circle(threat.center, threat.radius, alpha=0.35 if strike else 0.2,
                            color='#d62728' if strike else '#ff7f0e'))
        label = name.split('/')[-1]
        when = appear.get(name)
        ax.annotate(f't{label}' + ('' if when is None else f'\n@{when:g} s'), threat.center,
                    ha='center', va='center', fontsize=8)
    colors = dict(zip(record.drones, itertools.cycle(
        ['#1f77b4', '#2ca02c', '#9467bd', '#8c564b', '#e377c2', '#17becf'])))
    for drone, _, xy in record.paths:
        ax.plot(xy[:, 0], xy[:, 1], '--', color=colors[drone], linewidth=0.6, alpha=0.5)
    for drone, samples in record.poses.items():
        if samples:
            xy = np.array([(x, y) for _, x, y in samples])
            ax.plot(xy[:, 0], xy[:, 1], '-', color=colors[drone], linewidth=1.6,
                    label=f'{drone} flown')
    for drone in scenario.drones:
        ax.plot(*drone.start, 'o', color=colors.get(drone.id, 'k'), markersize=4)
        ax.plot(*drone.goal, '*', color=colors.get(drone.id, 'k'), markersize=9)
    if scenario.bounds is not None:
        ax.set_xlim(scenario.bounds.x_min, scenario.bounds.x_max)
        ax.set_ylim(scenario.bounds.y_min, scenario.bounds.y_max)
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='lower right', fontsize=8)
    ax.set_title(f'{scenario.name}: flown over ROS 2 (dashed: every published plan)\n'
                 f'{summary.replans} plans, min separation {summary.min_separation_m:.1f} m, '
                 f'min strike clearance {summary.min_strike_clearance_m:.1f} m', fontsize=10)
    margins = figure.add_subplot(1, 2, 2)
    t, separation, clearance = margin_series(record, start_ns)
    margins.plot(t, separation, color='#1f77b4', label='min separation between drones')
    margins.plot(t, np.where(np.isfinite(clearance), clearance, np.nan), color='#d62728',
                 label='min clearance to active strike zones')
    margins.axhline(scenario.min_separation_m, color='#1f77b4', linestyle=':',
                    label=f'd_min = {scenario.min_separation_m:g} m')
    margins.axhline(0.0, color='#d62728', linestyle=':', label='strike zone edge')
    for threat in scenario.threats:
        margins.axvline(threat.appear_s, color='0.6', linewidth=0.5)
    margins.set_yscale('symlog', linthresh=10.0)
    margins.set_xlabel('simulated time [s] (grey lines: pop-ups)')
    margins.set_ylabel('distance [m]')
    margins.grid(True, alpha=0.3)
    margins.legend(loc='upper right', fontsize=8)
    margins.set_title('margins flown', fontsize=10)
    figure.tight_layout()
    figure.savefig(str(path), dpi=100)


def _marker_number(threat_id: str) -> str:
    """Return the trailing number of a scenario threat id (the marker id it gets)."""
    digits = ''.join(itertools.takewhile(str.isdigit, reversed(threat_id)))
    return digits[::-1] or threat_id


def ros_environment(domain_id: int) -> Dict[str, str]:
    """Return the environment for the demo's ROS processes: local discovery, own domain."""
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env.pop('ROS_STATIC_PEERS', None)
    env['PYTHONUNBUFFERED'] = '1'
    return env


class Processes:
    """The demo's child processes, with their log files; stops them on request."""

    def __init__(self, env: Dict[str, str], log_dir: FilePath):
        """Remember where the processes log and which environment they get."""
        self._env = env
        self._log_dir = log_dir
        self._children: Dict[str, subprocess.Popen] = {}
        self._logs = {}

    def start(self, name: str, command: List[str]) -> None:
        """Start ``command`` as process ``name``, output to ``<log_dir>/<name>.log``."""
        log = open(self._log_dir / f'{name}.log', 'w', encoding='utf-8')
        self._logs[name] = log
        self._children[name] = subprocess.Popen(
            command, env=self._env, stdout=log, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL)

    def dead(self) -> List[str]:
        """Return the names of the processes that have exited."""
        return [n for n, p in self._children.items() if p.poll() is not None]

    def log_tail(self, name: str, lines: int = 15) -> str:
        """Return the last lines of a process's log."""
        self._logs[name].flush()
        text = (self._log_dir / f'{name}.log').read_text(encoding='utf-8', errors='replace')
        return '\n'.join(text.splitlines()[-lines:])

    def stop(self, grace_s: float = 10.0) -> Dict[str, int]:
        """Stop every child (SIGINT, then SIGKILL after ``grace_s`` [s]); return exit codes."""
        for child in self._children.values():
            if child.poll() is None:
                child.send_signal(signal.SIGINT)
        codes = {}
        for name, child in self._children.items():
            try:
                codes[name] = child.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                child.kill()
                codes[name] = child.wait(timeout=grace_s)
        for log in self._logs.values():
            log.close()
        return codes


def _wait(executor, condition, deadline: float, processes: Processes, what: str) -> None:
    """Spin until ``condition()`` holds; raise DemoError at the deadline or a dead process."""
    while not condition():
        dead = processes.dead()
        if dead:
            raise DemoError(f'{dead[0]} exited while waiting for {what}:\n'
                            + processes.log_tail(dead[0]))
        if time.monotonic() > deadline:
            raise DemoError(f'timed out waiting for {what}')
        executor.spin_once(timeout_sec=0.1)


def run_demo(options: argparse.Namespace) -> int:
    """Run the demo; return the exit code (0: success)."""
    try:
        scenario = load_scenario(options.scenario)
    except ScenarioError as error:
        print(f'demo: {error}', file=sys.stderr)
        return EXIT_BAD_INPUT
    out = FilePath(options.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    params_file = out / 'demo_params.yaml'
    params_file.write_text(yaml.safe_dump(node_parameters(
        scenario, os.path.abspath(options.scenario), options.time_scale, options.rate_hz,
        options.seed), sort_keys=False), encoding='utf-8')
    env = ros_environment(options.domain_id)
    os.environ.update({k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID')})
    os.environ.pop('ROS_STATIC_PEERS', None)
    drones = [d.id for d in scenario.drones]
    deadline_s = options.deadline_s or (2.0 * scenario.horizon_s / options.time_scale + 60.0)
    print(f'demo: {scenario.name}, {len(drones)} drones, {len(scenario.threats)} pop-up '
          f'threats, {options.time_scale:g}x real time, ROS_DOMAIN_ID={options.domain_id}, '
          f'logs in {out}/', flush=True)
    context = Context()
    rclpy.init(context=context)
    processes = Processes(env, out)
    recorder = None
    code = EXIT_FAILED
    started = time.monotonic()
    try:
        recorder = Recorder(drones, scenario.frame_id, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(recorder)
        deadline = started + deadline_s
        processes.start('replanner', node_command('replanner', str(params_file)))
        processes.start('threat_publisher', node_command('threat_publisher', str(params_file)))
        _wait(executor, lambda: (recorder.count_subscribers(f'/{drones[0]}/pose') >= 2
                                 and recorder.count_publishers('/threats') >= 1),
              deadline, processes, 'replanner and threat_publisher to come up')
        processes.start('mock_formation', node_command('mock_formation', str(params_file)))
        _wait(executor, lambda: all(recorder.record.latest(d) for d in drones),
              deadline, processes, 'the first poses of mock_formation')
        start_ns = min(recorder.record.poses[d][0][0] for d in drones)
        print('demo: formation is up, flying ...', flush=True)
        goals = {d.id: d.goal for d in scenario.drones}

        def arrived() -> bool:
            for drone in drones:
                _, x, y = recorder.record.latest(drone)
                if math.hypot(x - goals[drone][0], y - goals[drone][1]) > options.arrival_m:
                    return False
            return True

        try:
            _wait(executor, arrived, deadline, processes, 'the drones to reach their goals')
        except DemoError as error:
            print(f'demo: {error}', file=sys.stderr)
        wall = time.monotonic() - started
        plan_stamps = [stamp for _, stamp, _ in recorder.record.paths]
        mission_ns = min(plan_stamps) if plan_stamps else start_ns  # T counts from here
        summary = summarize(recorder.record, scenario, mission_ns, options.arrival_m)
        png = out / 'demo_flight.png'
        (out / 'demo_flight.json').write_text(json.dumps(record_to_dict(
            recorder.record, start_ns)), encoding='utf-8')
        plot_flight(recorder.record, scenario, summary, start_ns, png)
        print(format_summary(summary, scenario))
        print(f'demo: {wall:.1f} s of wall time; picture: {png}', flush=True)
        code = EXIT_OK if summary.success(scenario.min_separation_m) else EXIT_FAILED
    except DemoError as error:
        print(f'demo: {error}', file=sys.stderr)
    except KeyboardInterrupt:
        print('demo: interrupted', file=sys.stderr)
    finally:
        codes = processes.stop()
        bad = {n: c for n, c in codes.items() if c not in (0, -signal.SIGINT)}
        if bad:
            print(f'demo: processes ended with exit codes {bad} (logs in {out}/)',
                  file=sys.stderr)
        if recorder is not None:
            recorder.destroy_node()
        context.try_shutdown()
    return code


def parse_args(argv: Optional[Sequence[str]] = None) -> argparse.Namespace:
    """Return the demo's command-line options."""
    parser = argparse.ArgumentParser(
        prog='python -m formation_planner_ros.tools.demo',
        description='Fly the paper scenario 1 with pop-up threats live over ROS 2.')
    parser.add_argument('--scenario', default=str(default_scenario_path()),
                        help='scenario YAML with appear_s pop-up times')
    parser.add_argument('--time-scale', type=float, default=10.0,
                        help='simulated seconds per wall second (default 10)')
    parser.add_argument('--rate-hz', type=float, default=50.0,
                        help='simulation steps per wall second (default 50)')
    parser.add_argument('--seed', type=int, default=0, help='planner seed')
    parser.add_argument('--domain-id', type=int,
                        default=int(os.environ.get('ROS_DOMAIN_ID', 90 + os.getpid() % 10)),
                        help='ROS_DOMAIN_ID of the demo (default: $ROS_DOMAIN_ID or 90-99)')
    parser.add_argument('--output-dir', default=os.path.join('out', 'demo'),
                        help='folder for the picture and the node logs')
    parser.add_argument('--deadline-s', type=float, default=None,
                        help='wall-time limit [s] (default 2 T / time scale + 60)')
    parser.add_argument('--arrival-m', type=float, default=2.0,
                        help='distance to the goal that counts as arrived [m]')
    options = parser.parse_args(argv)
    if not 0.1 <= options.time_scale <= 100.0:
        parser.error(f'--time-scale must be in [0.1, 100], got {options.time_scale:g}')
    if not 1.0 <= options.rate_hz <= 200.0:
        parser.error(f'--rate-hz must be in [1, 200], got {options.rate_hz:g}')
    if not 0 <= options.domain_id <= 101:
        parser.error(f'--domain-id must be in [0, 101], got {options.domain_id}')
    if options.deadline_s is not None and not options.deadline_s > 0.0:
        parser.error(f'--deadline-s must be > 0, got {options.deadline_s:g}')
    return options


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run the demo from the command line; return the exit code."""
    return run_demo(parse_args(argv))


if __name__ == '__main__':
    raise SystemExit(main())
