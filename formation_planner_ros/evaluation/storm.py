"""
Threat storm harness: a replanner under a flood of threat events while the formation flies.

Used by ``benchmarks/threat_storm.py`` (prints the numbers) and by
``test/ros/test_storm.py`` (checks them). This process runs the real
``replanner`` (on a NodeExecutor, as its ``main()`` does) in a ROS
context of its own, and a probe that records ``/diagnostics`` and the paths
(only what it needs: memory is measured; the paths as their bytes, since the
probe shares the node's executor thread and a Path object per pose would
slow the node it measures) and calls ``~/replan`` every
``service_period_s`` during the storm. A child process (``python -m
formation_planner_ros.evaluation.storm publish``, same ROS environment) runs the
``mock_formation`` flying the planned paths in real time and the storm
publisher on ``/threats``: one MarkerArray per event, each the full set after
the event (a threat added, moved or removed, deterministic from the seed),
stamped with the publication time. The storm is another process, as in a
real system, so it does not compete with the node for the interpreter lock.

Measured: events published and taken by the node, replans and published
plans during the storm, the latency from an event to the arrival of the first
plan that includes it, service round trips, poses the node took, Python
heap (tracemalloc, optional: it slows the node) and RSS growth over the
storm, and after the storm
whether the node's threat set and last plan are exactly the final set.
"""

import argparse
from dataclasses import dataclass, field
import gc
import os
import pickle
import queue
import subprocess
import sys
import threading
import time
import tracemalloc
from typing import Dict, List, Optional, Tuple

from formation_planner_ros import core
from formation_planner_ros.core.model import STRIKE, Threat
from formation_planner_ros.core.result import FAIL_INTERNAL
from formation_planner_ros.evaluation.package_files import formation_params_file
from formation_planner_ros.evaluation.rig import DRONES, polyline_clearance
from formation_planner_ros.evaluation.ros_harness import (
    require_localhost, ros_domain_id, ros_environment, stop_process, wait_until)
from formation_planner_ros.ros.conversions import diagnostic_values, ns_to_time
from formation_planner_ros.ros.path_wire import decode_path
from formation_planner_ros.ros.replanner import SWITCH_INTERVAL_S
from formation_planner_ros.ros.threat_markers import threats_to_marker_array
import numpy as np

FORMATION_YAML = str(formation_params_file())
#: Storm threats: centres in this square [m], radii in this range [m] (clear
#: of scenario 1's starts and goals).
AREA_M = (500.0, 1500.0)
RADIUS_M = (25.0, 50.0)


@dataclass
class StormReport:
    """What a storm run measured (times [s], memory [bytes])."""

    rate_hz: float
    duration_s: float
    events: int = 0
    events_taken: int = 0
    publish_s: float = 0.0
    replans: int = 0
    published: int = 0
    faults: int = 0
    latencies_s: List[float] = field(default_factory=list)
    service_s: List[float] = field(default_factory=list)
    service_failures: int = 0
    poses_taken: int = 0
    poses_published: int = 0
    heap_growth_b: int = 0
    rss_growth_b: int = 0
    final_set: Dict[str, Threat] = field(default_factory=dict)
    node_set: Dict[str, Threat] = field(default_factory=dict)
    final_plan_threats: Optional[int] = None
    final_plan_level: Optional[int] = None
    final_plan_stamp_ok: bool = False
    final_clearance_m: float = float('nan')
    settled: bool = False
    child_code: Optional[int] = None
    internal_failures: List[str] = field(default_factory=list)

    def lines(self) -> List[str]:
        """Return the report as text lines: what the benchmark prints."""
        def q(values, p):
            return float(np.percentile(values, p)) if values else float('nan')

        plan_rate = self.replans / self.publish_s if self.publish_s else float('nan')
        return [
            f'storm: {self.events} events in {self.publish_s:.2f} s '
            f'({self.events / max(self.publish_s, 1e-9):.0f}/s requested {self.rate_hz:g}/s), '
            f'{self.events_taken} taken by the node',
            f'replans: {self.replans} ({plan_rate:.1f}/s), published {self.published}, '
            f'faults {self.faults}, coalescing {self.events / max(self.replans, 1):.0f} '
            'events/replan',
            f'latency event->plan [s]: median {q(self.latencies_s, 50):.3f} '
            f'p95 {q(self.latencies_s, 95):.3f} max {q(self.latencies_s, 100):.3f} '
            f'({len(self.latencies_s)} events)',
            f'service ~/replan [s]: median {q(self.service_s, 50):.3f} '
            f'max {q(self.service_s, 100):.3f} ({len(self.service_s)} calls, '
            f'{self.service_failures} unanswered)',
            f'poses taken during the storm: {self.poses_taken} '
            f'(the formation published {self.poses_published})',
            f'memory growth: heap {self.heap_growth_b / 1e6:.2f} MB, '
            f'rss {self.rss_growth_b / 1e6:.2f} MB',
            f'final: node set == last message: {self.node_set == self.final_set} '
            f'({len(self.final_set)} threats), last plan threats {self.final_plan_threats}, '
            f'level {self.final_plan_level}, stamp of last event {self.final_plan_stamp_ok}, '
            f'min clearance {self.final_clearance_m:.1f} m, settled {self.settled}, '
            f'storm process exit {self.child_code}',
        ] + [f'planner internal error: {text}' for text in self.internal_failures[:3]]


class _Storm:
    """Deterministic threat events: add, move or remove one threat per event."""

    def __init__(self, seed: int, n_min: int = 4, n_max: int = 12) -> None:
        self.rng = np.random.default_rng(seed)
        self.n_min, self.n_max = n_min, n_max
        self.threats: Dict[str, Threat] = {}
        self.next_id = 0
        while len(self.threats) < n_min:
            self._add()

    def _add(self) -> None:
        x, y = self.rng.uniform(*AREA_M, size=2)
        name = f'strike/{self.next_id}'
        self.next_id += 1
        self.threats[name] = Threat(name, STRIKE, (float(x), float(y)),
                                    float(self.rng.uniform(*RADIUS_M)))

    def step(self) -> None:
        op = self.rng.integers(3)
        names = sorted(self.threats)
        if op == 0 and len(self.threats) < self.n_max:
            self._add()
        elif op == 1 and len(self.threats) > self.n_min:
            del self.threats[names[self.rng.integers(len(names))]]
        else:
            name = names[self.rng.integers(len(names))]
            t = self.threats[name]
            dx, dy = self.rng.uniform(-20.0, 20.0, size=2)
            cx = float(np.clip(t.center[0] + dx, *AREA_M))
            cy = float(np.clip(t.center[1] + dy, *AREA_M))
            self.threats[name] = Threat(name, STRIKE, (cx, cy), t.radius)


def _rss_bytes() -> int:
    with open('/proc/self/statm') as f:
        return int(f.read().split()[1]) * os.sysconf('SC_PAGE_SIZE')


def _storm_events(rate_hz: float, seconds: float) -> int:
    return max(1, int(round(rate_hz * seconds)))


def publish_main(argv=None) -> int:
    """
    Child side: fly the mock formation and publish the storm when told on stdin.

    Protocol on stdin/stdout (one line each): prints ``ready`` once the
    replanner is discovered; ``warmup`` -> publishes the warm-up events,
    prints ``warm N``; ``storm`` -> publishes the storm, prints ``done N
    POSES STAMP_NS,STAMP_NS,...`` (the poses the mock formation published
    meanwhile, every event's stamp); end of input -> exits.
    """
    parser = argparse.ArgumentParser(prog='storm publish')
    parser.add_argument('--rate', type=float, required=True)
    parser.add_argument('--duration', type=float, required=True)
    parser.add_argument('--warmup', type=float, required=True)
    parser.add_argument('--seed', type=int, required=True)
    args = parser.parse_args(argv)
    try:
        require_localhost()
    except RuntimeError as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    import rclpy
    from formation_planner_ros.ros.mock_formation import MockFormation
    from formation_planner_ros.ros.qos import THREATS_QOS
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from visualization_msgs.msg import MarkerArray

    rclpy.init(args=['--ros-args', '--log-level', 'warn'])
    executor = SingleThreadedExecutor()
    nodes = []
    spinner = None
    try:
        formation = MockFormation(cli_args=['--ros-args', '--params-file', FORMATION_YAML])
        publisher = Node('storm_publisher')
        nodes = [formation, publisher]
        executor.add_node(formation)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        threat_pub = publisher.create_publisher(MarkerArray, '/threats', THREATS_QOS)
        storm = _Storm(args.seed)
        threat_pub.publish(threats_to_marker_array(storm.threats.values(), 'map'))
        if not wait_until(lambda: publisher.count_subscribers('/threats') >= 1
                          and publisher.count_publishers('/uav1/planned_path') >= 1, 30.0):
            print('error: no replanner', flush=True)
            return 1
        print('ready', flush=True)

        def publish(n: int) -> List[int]:
            t0 = time.monotonic()
            stamps = []
            for k in range(n):
                storm.step()
                now = time.time_ns()
                threat_pub.publish(threats_to_marker_array(storm.threats.values(), 'map',
                                                           ns_to_time(now)))
                stamps.append(now)
                delay = t0 + (k + 1) / args.rate - time.monotonic()
                if delay > 0.0:
                    time.sleep(delay)
            return stamps

        for line in sys.stdin:
            command = line.strip()
            if command == 'warmup':
                n = _storm_events(args.rate, args.warmup)
                publish(n)
                print(f'warm {n}', flush=True)
            elif command == 'storm':
                poses0 = formation.poses_published
                stamps = publish(_storm_events(args.rate, args.duration))
                poses = formation.poses_published - poses0
                print(f'done {len(stamps)} {poses} {",".join(map(str, stamps))}', flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        for node in nodes:
            executor.remove_node(node)
        executor.shutdown(timeout_sec=1.0)
        if spinner is not None:
            spinner.join(timeout=5.0)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def run_storm(rate_hz: float, duration_s: float, seed: int = 0, warmup_s: float = 1.0,
              service_period_s: float = 0.2, service_deadline_s: float = 5.0,
              settle_timeout_s: float = 30.0, track_memory: bool = False,
              planner=None,
              dump_failures: Optional[str] = None) -> StormReport:
    """
    Run a storm of ``rate_hz`` events per second for ``duration_s`` [s]; return the report.

    The caller sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and
    ``ROS_DOMAIN_ID`` before rclpy is imported (this function refuses to run
    without the first; the child process inherits both). ``track_memory``
    also traces the Python heap (tracemalloc: it slows the node down);
    ``planner`` replaces the node's planner.
    Internal errors of the planner are listed in the report; with
    ``dump_failures`` (a path) the first one's ``(scenario, keyword
    arguments)`` is pickled there, to reproduce it with ``core.plan``.
    """
    require_localhost()
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from formation_planner_ros.ros.executor import NodeExecutor
    from formation_planner_ros.ros.qos import DIAGNOSTICS_QOS, PATH_QOS
    from formation_planner_ros.ros.replanner import DIAG_PLAN, Replanner
    from nav_msgs.msg import Path
    from rclpy.context import Context
    from rclpy.node import Node
    from std_srvs.srv import Trigger

    report = StormReport(rate_hz=rate_hz, duration_s=duration_s)
    switch_interval = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)   # the switch interval of the replanner's main()
    context = Context()
    rclpy.init(context=context, args=['--ros-args', '--log-level', 'warn'])
    args = ['--ros-args', '--params-file', FORMATION_YAML, '--log-level', 'warn']
    nodes = []
    executor = NodeExecutor(context=context)
    spinner = child = None
    if track_memory:
        tracemalloc.start()
    try:
        inner = core.plan if planner is None else planner

        def recording_planner(scenario, **kwargs):
            result = inner(scenario, **kwargs)
            if getattr(result, 'failure_code', None) == FAIL_INTERNAL:
                if not report.internal_failures and dump_failures:
                    with open(dump_failures, 'wb') as f:
                        # the caller's cancel flag is a live threading object: not kept
                        pickle.dump((scenario, {k: v for k, v in kwargs.items()
                                                if k != 'cancelled'}), f)
                report.internal_failures.append(result.failure)
            return result

        replanner = Replanner(context=context, cli_args=args, planner=recording_planner)
        probe = Node('storm_probe', context=context)
        nodes = [replanner, probe]
        for node in nodes:
            executor.add_node(node)
        # (arrival, threats stamp, threats, level, paths stamp) of each plan status
        plans: List[Tuple[int, int, int, int, int]] = []
        last_paths = {}
        lock = threading.Lock()

        def on_diag(msg):
            now = time.time_ns()
            for s in msg.status:
                if s.name == DIAG_PLAN and 'threats_stamp_ns' in (v.key for v in s.values):
                    values = diagnostic_values(s)
                    level = s.level[0] if isinstance(s.level, bytes) else int(s.level)
                    with lock:
                        plans.append((now, int(values['threats_stamp_ns']),
                                      int(values['threats']), level,
                                      int(values.get('paths_stamp_ns') or 0)))

        probe.create_subscription(DiagnosticArray, '/diagnostics', on_diag, DIAGNOSTICS_QOS)
        for d in DRONES:
            probe.create_subscription(Path, f'/{d}/planned_path',
                                      lambda m, d=d: last_paths.__setitem__(d, m), PATH_QOS,
                                      raw=True)   # the bytes: decoding is the test's cost
        client = probe.create_client(Trigger, '/replanner/replan')
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        child = subprocess.Popen(
            [sys.executable, '-m', 'formation_planner_ros.evaluation.storm', 'publish',
             '--rate', str(rate_hz), '--duration', str(duration_s), '--warmup', str(warmup_s),
             '--seed', str(seed)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
            env=ros_environment(ros_domain_id('storm')),
            start_new_session=True)

        lines: 'queue.Queue[str]' = queue.Queue()
        threading.Thread(target=lambda: [lines.put(x) for x in child.stdout], daemon=True).start()

        def ask(command: Optional[str], timeout_s: float = 60.0) -> List[str]:
            if command is not None:
                child.stdin.write(command + '\n')
                child.stdin.flush()
            try:
                line = lines.get(timeout=timeout_s).split()
            except queue.Empty:
                raise RuntimeError(f'storm publisher: no answer within {timeout_s} s') from None
            if not line or line[0] == 'error':
                raise RuntimeError(f'storm publisher: {line}')
            return line

        ask(None)   # ready
        if not (wait_until(lambda: len(last_paths) == len(DRONES), 30.0)
                and wait_until(client.service_is_ready, 10.0)):
            raise RuntimeError('the replanner did not come up')
        storm = _Storm(seed)
        # warm-up: the same storm, not measured, for a steady heap
        warm = int(ask('warmup', 60.0 + 2.0 * warmup_s)[1])
        wait_until(lambda: replanner.idle, settle_timeout_s)
        with lock:
            plans.clear()
        gc.collect()
        heap0 = tracemalloc.get_traced_memory()[0] if track_memory else 0
        rss0 = _rss_bytes()
        stats0 = replanner.stats
        child.stdin.write('storm\n')
        child.stdin.flush()
        t_start = time.monotonic()
        deadline = t_start + 60.0 + 2.0 * duration_s
        answer: List[str] = []
        while not answer:
            try:
                answer = lines.get_nowait().split()
                break
            except queue.Empty:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError('storm publisher: the storm did not end in time')
            t_call = time.monotonic()
            future = client.call_async(Trigger.Request())
            if wait_until(future.done, service_deadline_s, 0.002):
                report.service_s.append(time.monotonic() - t_call)
            else:
                report.service_failures += 1
            time.sleep(max(0.0, service_period_s - (time.monotonic() - t_call)))
        report.publish_s = time.monotonic() - t_start
        stats1 = replanner.stats
        if len(answer) != 4:
            raise RuntimeError(f'storm publisher: {answer}')
        report.events = int(answer[1])
        report.poses_published = int(answer[2])
        stamps = [int(v) for v in answer[3].split(',')]
        final_stamp = stamps[-1]
        for _ in range(warm + report.events):
            storm.step()
        report.final_set = dict(storm.threats)

        def settled():
            with lock:
                last = plans[-1] if plans else None
            return (replanner.threats == report.final_set and replanner.idle
                    and last is not None and last[1] >= final_stamp
                    and len(last_paths) == len(DRONES)
                    and all(decode_path(p).stamp_ns == last[4]
                            for p in list(last_paths.values())))

        report.settled = wait_until(settled, settle_timeout_s)
        stats2 = replanner.stats
        report.events_taken = stats2['threat_msgs'] - stats0['threat_msgs']
        report.replans = stats1['replans'] - stats0['replans']
        report.published = stats1['published'] - stats0['published']
        report.faults = stats2['faults'] - stats0['faults']
        report.poses_taken = stats1['pose_msgs'] - stats0['pose_msgs']
        report.node_set = replanner.threats
        with lock:
            done = sorted(plans)
        if done:
            arrival = np.array([p[0] for p in done])
            covered = np.maximum.accumulate(np.array([p[1] for p in done]))
            for t in stamps:
                i = int(np.searchsorted(covered, t))
                if i < len(done):
                    report.latencies_s.append((arrival[i] - t) * 1e-9)
            report.final_plan_threats = done[-1][2]
            report.final_plan_level = done[-1][3]
            report.final_plan_stamp_ok = done[-1][1] == final_stamp
        clearances = []
        for d in DRONES:
            path = decode_path(last_paths[d]) if d in last_paths else None
            if path is not None and path.stamp_ns > 0:
                xy = path.xyz[:, :2]
                clearances += [polyline_clearance(xy, t.center, t.radius)
                               for t in report.final_set.values()]
        report.final_clearance_m = min(clearances) if clearances else float('nan')
        del done
        with lock:
            plans.clear()
        gc.collect()
        if track_memory:
            report.heap_growth_b = tracemalloc.get_traced_memory()[0] - heap0
        report.rss_growth_b = _rss_bytes() - rss0
    finally:
        if track_memory:
            tracemalloc.stop()
        if child is not None:
            report.child_code = stop_process(child, timeout_s=15.0, close_stdin=True)
        for node in nodes:
            executor.remove_node(node)
        executor.shutdown(timeout_sec=2.0)
        if spinner is not None:
            spinner.join(timeout=5.0)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        sys.setswitchinterval(switch_interval)
    return report


if __name__ == '__main__':
    if sys.argv[1:2] == ['publish']:
        sys.exit(publish_main(sys.argv[2:]))
    sys.exit('usage: python -m formation_planner_ros.evaluation.storm publish --rate R '
             '--duration S --warmup S --seed N (the child side of run_storm)')
