"""
``formation-planner bench ros-latency``: end-to-end replanning latency over ROS 2.

A child process runs the real ``replanner`` node (paper scenario 1, real
planner) and an *echo* node; this process runs a probe node. Each round:

1. **ping-pong** (the transport's floor): the probe publishes the threat
   MarkerArray on ``/bench/ping``; the echo node answers with four Paths of
   the size the replanner publishes, on ``/bench/pong/<drone>``; the time is
   from publishing to receiving the last of the four.
2. **end-to-end**: the probe publishes a changed threat set on ``/threats``;
   the time is from publishing to receiving every drone's new
   ``/<drone>/planned_path``. It includes the replanner's coalescing timer
   (``--replan-period``), the planning and the transport both ways.

Both run over the same rmw and QoS in the same run; the result is the ratio
of the two and the absolute numbers. Then the same against a replanner of a
64-drone grid (through 16 zones, a 17th popping up each round): what the
replanner adds to its planning there (the audit, 64 Paths) against the
ping-pong floor of 64 Paths. Every process runs Fast DDS with
``config/fastdds_formation.xml`` (unless ``FASTRTPS_DEFAULT_PROFILES_FILE``
names another): with the defaults the 64 Paths of one replan overflow the
buffers and some wait 3 s for a heartbeat. Before all that, the Path
conversion is timed in this process at 4 and 64 drones
(:func:`conversion_times`). The command sets
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a ``ROS_DOMAIN_ID`` itself
(``--domain-id``, else ``$ROS_DOMAIN_ID``, else one in 80..99: see
:func:`formation_planner_ros.evaluation.ros_harness.ros_domain_id`) for this
process and the child, and restores them afterwards.
"""

import argparse
import os
import subprocess
import sys
import threading
import time
from typing import Dict, List, Optional

from formation_planner_ros.evaluation.package_files import package_file
from formation_planner_ros.evaluation.ros_harness import (
    require_localhost, ros_domain, ros_domain_id, ros_environment, spin_until, stop_process)
from formation_planner_ros.evaluation.scenarios import formation_scenario, paper_scenario
import numpy as np

DRONES = tuple(d.id for d in paper_scenario(1).drones)
PING_TOPIC = '/bench/ping'
PONG_TOPIC = '/bench/pong/%s'
DEFAULT_ROUNDS = 60
QUICK_ROUNDS = 5
WARMUP_ROUNDS = 2
ROUND_TIMEOUT_S = 15.0
START_TIMEOUT_S = 60.0
DEFAULT_REPLAN_PERIOD_S = 0.01
POPUP_RADIUS_M = 80.0
#: The measures of a formation's rounds (rows of the results).
MEASURE_PING = 'ping-pong (transport floor)'
MEASURE_E2E = 'end-to-end replan'
MEASURE_PLANNER = 'planner inside the node'
MEASURE_AFTER = 'in the node after planning (audit, Path bytes)'
#: The Path conversion is timed for these formations (drones), about this many poses a path.
CONVERSION_DRONES = (4, 64)
CONVERSION_POSES = 300
CONVERSION_REPS, QUICK_CONVERSION_REPS = 30, 5
#: The Fast DDS profile the benchmark runs with (unless the variable names another).
DDS_PROFILE = 'config/fastdds_formation.xml'
DDS_PROFILE_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'


#: The formations of the end-to-end rounds (drones) and their measured rounds (full, quick).
FORMATIONS = (4, 64)
FORMATION_ROUNDS = {4: (DEFAULT_ROUNDS, QUICK_ROUNDS), 64: (20, 2)}
#: Pop-up zones among the 64-drone grid's zones: radius [m], least distance to a zone [m].
GRID_POPUP_RADIUS_M = 40.0
GRID_POPUP_SPACING_M = 100.0


def bench_scenario(drones: int):
    """Return the scenario of a formation: paper scenario 1 (4), else a grid through 16 zones."""
    return paper_scenario(1) if drones == 4 else formation_scenario(drones, 16, 0)


def popup_threats(rounds: int, seed: int = 0, drones: int = 4) -> List:
    """
    Return one threat set per round: the scenario's plus a pop-up zone that moves each round.

    Paper scenario 1: Table 1 and a zone of :data:`POPUP_RADIUS_M`; the grid:
    its zones and one of :data:`GRID_POPUP_RADIUS_M`, clear of every start,
    goal and zone.
    """
    from formation_planner_ros.core.model import STRIKE, Threat
    scenario = bench_scenario(drones)
    base = scenario.threats
    rng = np.random.default_rng(seed)
    radius = POPUP_RADIUS_M if drones == 4 else GRID_POPUP_RADIUS_M
    ends = np.array([p for d in scenario.drones for p in (d.start, d.goal)])
    centres = np.array([t.center for t in base]).reshape(-1, 2)
    sets = []
    for k in range(rounds):
        while True:
            c = rng.uniform(600.0, 1400.0, size=2)
            if drones == 4 or (
                    np.hypot(*(ends - c).T).min() > radius + 2.0 * GRID_POPUP_SPACING_M
                    and (len(centres) == 0
                         or np.hypot(*(centres - c).T).min() > GRID_POPUP_SPACING_M)):
                break
        sets.append(base + (Threat('popup%d' % k, STRIKE, (float(c[0]), float(c[1])),
                                   radius),))
    return sets


def run(args) -> int:
    """Run the benchmark (parent side); write JSON/CSV/PNG; return 0 (1 when it could not run)."""
    rounds = args.rounds or (QUICK_ROUNDS if args.quick else DEFAULT_ROUNDS)
    try:
        domain = ros_domain_id('ros-latency', args.domain_id)
    except ValueError as error:
        raise SystemExit(f'formation-planner bench ros-latency: --domain-id: {error}') from None
    period = getattr(args, 'replan_period', None) or DEFAULT_REPLAN_PERIOD_S
    conversion = conversion_times(QUICK_CONVERSION_REPS if args.quick else CONVERSION_REPS)
    measured = {}
    # the shipped Fast DDS profile for large formations (a user's own one wins): without
    # it the 64 Paths of one replan overflow the default buffers (see the profile)
    profile = os.environ.get(DDS_PROFILE_VARIABLE) or str(package_file(DDS_PROFILE))
    saved = os.environ.get(DDS_PROFILE_VARIABLE)
    os.environ[DDS_PROFILE_VARIABLE] = profile
    try:
        for drones in FORMATIONS:
            full, quick = FORMATION_ROUNDS[drones]
            count = rounds if drones == FORMATIONS[0] else (quick if args.quick else full)
            result = _run_formation(domain, period, drones, count)
            if result is None:
                print('formation-planner bench ros-latency: the replanner of %d drones did '
                      'not come up within %.0f s' % (drones, START_TIMEOUT_S), file=sys.stderr)
                return 1
            measured[drones] = result
    finally:
        if saved is None:
            os.environ.pop(DDS_PROFILE_VARIABLE, None)
        else:
            os.environ[DDS_PROFILE_VARIABLE] = saved
    result = dict(measured[FORMATIONS[0]])      # the first formation's, and all of them
    result['conversion'] = conversion
    result['formations'] = measured
    result['dds_profile'] = profile
    return _write(args, rounds, period, domain, result)


def _run_formation(domain: int, period: float, drones: int, rounds: int) -> Optional[Dict]:
    """Return the samples of ``rounds`` rounds against a replanner of ``drones`` (a child)."""
    with ros_domain(domain):
        child = subprocess.Popen(
            [sys.executable, '-m', 'formation_planner_ros.evaluation.bench_ros', '--serve',
             '--replan-period', repr(period), '--drones', str(drones)],
            stdin=subprocess.PIPE, env=ros_environment(domain))
        try:
            return _measure(rounds, period, drones)
        finally:
            stop_process(child, close_stdin=True)


def conversion_times(reps: int) -> List[Dict]:
    """
    Return the times [s] (p50 of ``reps``) of the Path conversion, one row per formation.

    For paper scenario 1 (4 drones) and a 64-drone grid (through 16 zones),
    paths of about :data:`CONVERSION_POSES` poses: every drone's flight to
    its CDR bytes as the replanner publishes them
    (:func:`~formation_planner_ros.ros.flight_messages.flights_to_path_bytes`),
    those bytes back to arrays as ``mock_formation`` reads them, and the
    rclpy way for comparison (a ``PoseStamped`` object per pose, then
    ``serialize_message``; fewer repetitions, it is slow). Measured with
    the malloc setting of the replanner's process
    (:func:`~formation_planner_ros.ros.node_support.keep_freed_memory`).
    """
    from formation_planner_ros.core import plan
    from formation_planner_ros.ros.conversions import (
        ns_to_time, path_bytes_to_arrays, plan_to_paths)
    from formation_planner_ros.ros.flight_messages import flights_to_path_bytes
    from formation_planner_ros.ros.node_support import keep_freed_memory
    from rclpy.serialization import serialize_message
    keep_freed_memory()

    def p50(work, count: int) -> float:
        work()                                  # warm
        times = []
        for _ in range(count):
            t0 = time.perf_counter()
            work()
            times.append(time.perf_counter() - t0)
        return float(np.median(times))

    rows = []
    for drones in CONVERSION_DRONES:
        scenario = paper_scenario(1) if drones == 4 else formation_scenario(drones, 16, 0)
        result = next(r for r in (plan(scenario, seed=k) for k in range(20)) if r.ok)
        curves = {d.id: d.trajectory for d in result.drones}
        dt = max(c.arrival_s for c in curves.values()) / (CONVERSION_POSES - 1)
        now_ns = 1_700_000_000 * 10 ** 9
        paths = flights_to_path_bytes(curves, now_ns, 0.0, 'map', dt)
        rows.append({
            'drones': drones,
            'poses_per_path': float(np.mean([len(path_bytes_to_arrays(b)[2])
                                             for b in paths.values()])),
            'encode_p50_s': p50(lambda: flights_to_path_bytes(curves, now_ns, 0.0, 'map', dt),
                                reps),
            'decode_p50_s': p50(lambda: [path_bytes_to_arrays(b, yaw=False)   # as mock_formation
                                         for b in paths.values()], reps),
            'rclpy_p50_s': p50(lambda: [serialize_message(m) for m in plan_to_paths(
                result, 'map', ns_to_time(now_ns), dt).values()], max(1, reps // 10))})
    return rows


class _Probe:
    """The measuring node: publishes threats and pings, records arrivals with perf_counter."""

    def __init__(self, context, drones: int = 4):
        """Create the node, its publishers and subscriptions on ``context``."""
        from diagnostic_msgs.msg import DiagnosticArray
        from formation_planner_ros.ros.qos import DIAGNOSTICS_QOS, PATH_QOS, THREATS_QOS
        from nav_msgs.msg import Path
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from visualization_msgs.msg import MarkerArray
        self.node = Node('bench_ros_latency_probe', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.drones = drone_ids(drones)
        self.paths: Dict[str, List[float]] = {d: [] for d in self.drones}
        self.pongs: Dict[str, List[float]] = {d: [] for d in self.drones}
        self.plans: List[tuple] = []
        # Raw subscriptions: the CDR bytes as they arrive (a consumer decodes them with
        # ros.path_wire in a fraction of a millisecond), so the probe measures the wire.
        for d in self.drones:
            self.node.create_subscription(
                Path, '/%s/planned_path' % d,
                lambda msg, d=d: self.paths[d].append(time.perf_counter()), PATH_QOS,
                raw=True)
            self.node.create_subscription(
                Path, PONG_TOPIC % d,
                lambda msg, d=d: self.pongs[d].append(time.perf_counter()), PATH_QOS,
                raw=True)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag,
                                      DIAGNOSTICS_QOS)
        self.threat_pub = self.node.create_publisher(MarkerArray, '/threats', THREATS_QOS)
        self.ping_pub = self.node.create_publisher(MarkerArray, PING_TOPIC, THREATS_QOS)

    def _on_diag(self, msg) -> None:
        """Record each replan's arrival time, level and planning time."""
        from diagnostic_msgs.msg import DiagnosticStatus
        from formation_planner_ros.ros.replanner import DIAG_PLAN
        for status in msg.status:
            if status.name != DIAG_PLAN:
                continue
            values = {kv.key: kv.value for kv in status.values}
            if 'planning_time_s' not in values:
                continue
            after = values.get('after_planning_s')
            self.plans.append((time.perf_counter(), status.level == DiagnosticStatus.OK,
                               float(values['planning_time_s']),
                               None if after is None else float(after)))

    def spin_until(self, predicate, timeout_s: float) -> bool:
        """Spin until ``predicate()``; return False at the deadline [s]."""
        return spin_until(self.executor, predicate, timeout_s, step_s=0.005)

    def ready(self) -> bool:
        """Return True when the replanner's first paths and the echo node are there."""
        return (all(self.paths[d] for d in self.drones)
                and self.node.count_subscribers(PING_TOPIC) >= 1
                and self.node.count_subscribers('/threats') >= 1
                and all(self.node.count_publishers(PONG_TOPIC % d) >= 1 for d in self.drones))

    def ping(self, msg) -> Optional[float]:
        """Return the ping-pong time [s] of ``msg`` (None on timeout)."""
        drones = self.drones
        before = {d: len(self.pongs[d]) for d in drones}
        t0 = time.perf_counter()
        self.ping_pub.publish(msg)
        if not self.spin_until(lambda: all(len(self.pongs[d]) > before[d] for d in drones),
                               ROUND_TIMEOUT_S):
            return None
        return max(self.pongs[d][before[d]] for d in drones) - t0

    def replan(self, msg) -> tuple:
        """
        Return ``(end-to-end [s], planner [s], after planning [s], ok)`` of one replan.

        Each time is None when it was not measured; after planning: the time
        in the node from the plan's end to the publication (the audit, the
        Path bytes).
        """
        drones = self.drones
        before = {d: len(self.paths[d]) for d in drones}
        n_plans = len(self.plans)
        t0 = time.perf_counter()
        self.threat_pub.publish(msg)

        def done():
            failed = any(not ok for _, ok, _, _ in self.plans[n_plans:])
            return failed or all(len(self.paths[d]) > before[d] for d in drones)

        if not self.spin_until(done, ROUND_TIMEOUT_S):
            return None, None, None, False
        self.spin_until(lambda: len(self.plans) > n_plans, 1.0)
        new = self.plans[n_plans:]
        planner, after = (new[-1][2], new[-1][3]) if new else (None, None)
        if not all(len(self.paths[d]) > before[d] for d in drones):
            return None, planner, after, False
        return max(self.paths[d][before[d]] for d in drones) - t0, planner, after, True


def _measure(rounds: int, period: float, drones: int = 4) -> Optional[Dict]:
    """Run warm-up and measured rounds against the child; return the samples."""
    import rclpy
    from rclpy.context import Context
    from formation_planner_ros.ros.threat_markers import threats_to_marker_array
    context = Context()
    rclpy.init(context=context)
    probe = None
    try:
        probe = _Probe(context, drones)
        if not probe.spin_until(probe.ready, START_TIMEOUT_S):
            return None
        sets = popup_threats(rounds + WARMUP_ROUNDS, drones=drones)
        samples = {'ping': [], 'e2e': [], 'planner': [], 'after': [], 'failed': 0,
                   'lost_pings': 0}
        for k, threats in enumerate(sets):
            msg = threats_to_marker_array(threats, 'map')
            ping = probe.ping(msg)
            e2e, planner, after, ok = probe.replan(msg)
            if k < WARMUP_ROUNDS:
                continue
            if ping is None:
                samples['lost_pings'] += 1
            else:
                samples['ping'].append(ping)
            if ok:
                samples['e2e'].append(e2e)
                if planner is not None:
                    samples['planner'].append(planner)
                if after is not None:
                    samples['after'].append(after)
            else:
                samples['failed'] += 1
        samples['bytes'] = _serialized_size(msg)
        samples['path_bytes'] = sum(_serialized_size(p) for p in _echo_paths(drones).values())
        samples['rounds'] = rounds
        return samples
    finally:
        if probe is not None:
            probe.executor.shutdown(timeout_sec=1.0)
            probe.node.destroy_node()
        rclpy.try_shutdown(context=context)


def _serialized_size(msg) -> int:
    """Return the CDR size [bytes] of ``msg``."""
    from rclpy.serialization import serialize_message
    return len(serialize_message(msg))


def _write(args, rounds: int, period: float, domain: int, s: Dict) -> int:
    """Write the JSON/CSV/PNG and print the table; return 0."""
    from formation_planner_ros.evaluation import bench_plots
    from formation_planner_ros.evaluation.bench_results import (
        ms_text, payload_head, time_stats, write_outputs)

    def measures(samples: Dict) -> List[Dict]:
        return [dict(measure=name, samples=len(samples.get(key, [])),
                     **time_stats(samples.get(key, [])))
                for key, name in (('ping', MEASURE_PING), ('e2e', MEASURE_E2E),
                                  ('planner', MEASURE_PLANNER), ('after', MEASURE_AFTER))]

    rows = measures(s)
    e2e, ping = rows[1]['p50_s'], rows[0]['p50_s']
    formations = []
    for drones, samples in sorted(s.get('formations', {4: s}).items()):
        f_rows = measures(samples)
        f_ping, f_e2e, f_plan = (r['p50_s'] for r in f_rows[:3])
        formations.append({
            'drones': drones, 'rounds': samples.get('rounds', rounds),
            'failed_replans': samples['failed'], 'lost_pings': samples['lost_pings'],
            'paths_bytes': samples['path_bytes'], 'rows': f_rows,
            # what the replanner adds to its planning, against the transport's floor
            'overhead_p50_s': (f_e2e - f_plan) if f_e2e and f_plan else None,
            'ping_p50_s': f_ping})
    argv = ['bench', 'ros-latency'] + (['--quick'] if args.quick else [])
    if args.rounds:
        argv += ['--rounds', str(args.rounds)]
    params = {'rounds': rounds, 'warmup_rounds': WARMUP_ROUNDS, 'replan_period_s': period,
              'ros_domain_id': domain, 'discovery_range': 'LOCALHOST',
              'rmw': os.environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp (default)'),
              'threat_message_bytes': s['bytes'], 'four_paths_bytes': s['path_bytes'],
              'dds_profile': s.get('dds_profile'),
              'failed_replans': s['failed'],
              'lost_pings': s['lost_pings'],
              'description': (
                  'Replanner (method guided, paper scenario 1, Table 1 threats plus one '
                  'pop-up strike zone of radius %.0f m moved every round) in a child '
                  'process, probe in this one, Fast DDS over localhost; replan timer '
                  'period %.0f ms (its coalescing delay is part of the end-to-end time). '
                  'Ping-pong: the same %d-byte MarkerArray out, four Paths of the '
                  "replanner's size (%d bytes together) back, through an echo node in the "
                  "replanner's process. %d measured rounds after %d warm-up rounds; %d "
                  'replans failed. Fast DDS profile: %s.' % (
                      POPUP_RADIUS_M, 1e3 * period, s['bytes'], s['path_bytes'], rounds,
                      WARMUP_ROUNDS, s['failed'], _profile_name(s.get('dds_profile'))))}
    payload = payload_head('ros-latency', argv, args.quick, params)
    payload['rows'] = rows
    payload['ratio_p50'] = (e2e / ping) if e2e and ping else None
    payload['conversion'] = s.get('conversion', [])
    payload['formations'] = formations
    if hasattr(args, 'started_s'):
        payload['elapsed_s'] = time.perf_counter() - args.started_s
    os.makedirs(args.out, exist_ok=True)
    paths = write_outputs(args.out, 'ros-latency', payload, rows)
    png = os.path.join(args.out, 'ros-latency.png')
    bench_plots.plot_ros_latency(payload, png)
    for r in rows:
        print('%-47s n=%3d  p50 %8s ms  p99 %8s ms' % (
            r['measure'], r['samples'], ms_text(r['p50_s']), ms_text(r['p99_s'])))
    if payload['ratio_p50'] is not None:
        print('end-to-end p50 / ping-pong p50 = %.1f' % payload['ratio_p50'])
    for line in formation_lines(formations) + conversion_lines(payload['conversion']):
        print(line)
    print('wrote %s, %s, %s' % (paths['json'], paths['csv'], png))
    return 0


def _profile_name(path: Optional[str]) -> str:
    """Return how the description names the Fast DDS profile: the shipped one by its name."""
    if not path:
        return 'none (the defaults)'
    return DDS_PROFILE if path.endswith(os.path.basename(DDS_PROFILE)) else path


def formation_lines(formations: List[Dict]) -> List[str]:
    """Return the printed lines of end-to-end minus planning against the ping-pong floor."""
    out = []
    for f in formations:
        p50 = {r['measure']: r['p50_s'] for r in f['rows']}
        e2e, planner, after = p50[MEASURE_E2E], p50[MEASURE_PLANNER], p50.get(MEASURE_AFTER)
        if f['overhead_p50_s'] is None or f['ping_p50_s'] is None:
            out.append('%d drones: no end-to-end replan measured (%d failed)'
                       % (f['drones'], f['failed_replans']))
            continue
        out.append('%d drones: end-to-end p50 %.1f ms = planning %.1f ms + %.1f ms '
                   '(ping-pong floor %.1f ms; in the node after planning %s ms), %d rounds, '
                   '%d replans failed'
                   % (f['drones'], 1e3 * e2e, 1e3 * planner, 1e3 * f['overhead_p50_s'],
                      1e3 * f['ping_p50_s'], 'n/a' if after is None else '%.1f' % (1e3 * after),
                      f['rounds'], f['failed_replans']))
    return out


def conversion_lines(rows: List[Dict]) -> List[str]:
    """Return the printed lines of the Path conversion times."""
    return ['Path conversion, %d drones x %.0f poses: %.2f ms to CDR bytes (rclpy Path '
            'objects + serialize_message: %.1f ms, %.0fx), %.2f ms back to arrays'
            % (r['drones'], r['poses_per_path'], 1e3 * r['encode_p50_s'],
               1e3 * r['rclpy_p50_s'], r['rclpy_p50_s'] / r['encode_p50_s'],
               1e3 * r['decode_p50_s']) for r in rows]


# ------------------------------------------------------------------ child process


def drone_ids(drones: int) -> tuple:
    """Return the drone ids of the formation of ``drones`` drones."""
    return DRONES if drones == 4 else tuple(d.id for d in bench_scenario(drones).drones)


def _echo_paths(drones: int = 4):
    """Return the Paths of the replanner's size (a plan of the formation's scenario)."""
    from formation_planner_ros.core import plan
    from formation_planner_ros.ros.conversions import ns_to_time, plan_to_paths
    scenario = bench_scenario(drones)
    for seed in range(20):
        result = plan(scenario, seed=seed)
        if result.ok:
            return plan_to_paths(result, 'map', ns_to_time(0), 0.5)
    raise RuntimeError(f'no plan of {scenario.name} for the echo paths')


def _replanner_overrides(period: float, drones: int = 4) -> list:
    """Return the replanner parameters of the formation's scenario."""
    from rclpy.parameter import Parameter
    scenario = bench_scenario(drones)
    starts = [float(v) for d in scenario.drones for v in d.start]
    goals = [float(v) for d in scenario.drones for v in d.goal]
    b = scenario.bounds
    return [Parameter('drones', value=[d.id for d in scenario.drones]),
            Parameter('starts', value=starts), Parameter('goals', value=goals),
            Parameter('bounds', value=[b.x_min, b.y_min, b.x_max, b.y_max]),
            Parameter('max_path_length_m', value=float(scenario.max_path_length_m)),
            Parameter('replan_period_s', value=float(period)),
            Parameter('method', value='guided')]


def serve(period: float, drones: int = 4) -> int:
    """Run the replanner and the echo node until stdin closes (child side); return 0."""
    import rclpy
    from formation_planner_ros.ros.executor import NodeExecutor
    from formation_planner_ros.ros.qos import PATH_QOS, THREATS_QOS
    from formation_planner_ros.ros.replanner import Replanner, tune_process
    from nav_msgs.msg import Path
    from rclpy.node import Node
    from rclpy.serialization import serialize_message
    from visualization_msgs.msg import MarkerArray
    rclpy.init(args=['--ros-args', '--log-level', 'warn'])
    tune_process()          # as the replanner's main() does
    replanner = echo = None
    try:
        # the answer is the serialised paths, as the replanner publishes its own
        paths = {d: serialize_message(p) for d, p in _echo_paths(drones).items()}
        replanner = Replanner(parameter_overrides=_replanner_overrides(period, drones))
        echo = Node('bench_ros_latency_echo')
        pubs = {d: echo.create_publisher(Path, PONG_TOPIC % d, PATH_QOS) for d in paths}

        def answer(msg):
            for d in paths:
                pubs[d].publish(paths[d])

        echo.create_subscription(MarkerArray, PING_TOPIC, answer, THREATS_QOS)
        executor = NodeExecutor()   # as the replanner's main() spins
        executor.add_node(replanner)
        executor.add_node(echo)
        # stdin closed: stop spinning (every callback then finishes before the nodes go)
        threading.Thread(target=lambda: (sys.stdin.read(), executor.shutdown(timeout_sec=5.0)),
                         daemon=True).start()
        executor.spin()
    finally:
        for node in (replanner, echo):
            if node is not None:
                node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(argv=None) -> int:
    """Entry point of the child process (``--serve``)."""
    parser = argparse.ArgumentParser(description='ros-latency child: replanner + echo')
    parser.add_argument('--serve', action='store_true', required=True)
    parser.add_argument('--replan-period', type=float, default=DEFAULT_REPLAN_PERIOD_S)
    parser.add_argument('--drones', type=int, choices=FORMATIONS, default=4)
    args = parser.parse_args(argv)
    try:
        require_localhost()
    except RuntimeError as error:
        print(f'bench_ros: refusing to start: {error}', file=sys.stderr)
        return 2
    return serve(args.replan_period, args.drones)


if __name__ == '__main__':
    sys.exit(main())
