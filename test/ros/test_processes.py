"""
Multi-process tests: the installed console scripts, as a user starts them.

``replanner``, ``mock_formation``, ``threat_publisher`` and ``path_echo`` run
as subprocesses (the scripts next to this Python, in the virtualenv) with
the package's ``config/formation.yaml``; this test process talks to them over
real DDS (localhost only, the ROS_DOMAIN_ID of the test run, see
``test/conftest.py``). Every wait has a deadline; every process is stopped
with SIGINT and must exit cleanly.
"""

import math
import os
import select
import signal
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from formation_planner_ros.core import load_scenario
from formation_planner_ros.evaluation.package_files import formation_params_file, scenario_file
from formation_planner_ros.evaluation.ros_harness import (
    call_service, ChildProcesses, Collector, ros_domain_id, ros_environment, spin_until,
    wait_for_discovery, wait_for_service)
from formation_planner_ros.ros.conversions import path_to_arrays, time_to_ns
from formation_planner_ros.ros.qos import THREATS_QOS
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

BIN_DIR = os.path.dirname(sys.executable)
SCENARIO_1 = load_scenario(scenario_file('paper_scenario1.yaml'))
DRONES = tuple(d.id for d in SCENARIO_1.drones)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
POSES = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.VOLATILE)
#: ROS processes (console scripts, the demo): slow, `make test-fast` leaves it out.
pytestmark = pytest.mark.slow


def script(name: str) -> str:
    """Return the path of an installed console script; skip when it is not installed."""
    path = os.path.join(BIN_DIR, name)
    if not os.access(path, os.X_OK):
        pytest.skip(f'console script {name} is not installed next to {sys.executable}')
    return path


def ros_env() -> dict:
    """Return the environment of the child processes (the test run's ROS settings)."""
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    return ros_environment(ros_domain_id('tests'))


class Children(ChildProcesses):
    """The console scripts started by one test, output in files in its tmp folder."""

    def __init__(self, tmp_path):
        """Send the children's output to ``tmp_path``."""
        super().__init__(tmp_path, ros_env())

    def start(self, name: str, *args: str):
        """Start console script ``name`` with ``args``."""
        return super().start(name, [script(name), *args])


@pytest.fixture
def children(tmp_path):
    """Yield a :class:`Children`; whatever is still running at the end is stopped."""
    kids = Children(tmp_path)
    try:
        yield kids
    finally:
        kids.stop()


def _strike_gap(x: float, y: float) -> float:
    """Return the clearance [m] of a point to the closest strike zone of scenario 1."""
    return min(math.hypot(x - t.center[0], y - t.center[1]) - t.radius
               for t in SCENARIO_1.strike_zones)


def _last_plan_threats(diagnostics: Collector):
    """Return the threat count of the last successful plan on /diagnostics (or None)."""
    count = None
    for msg in diagnostics.messages:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name == 'replanner: plan' and status.level == DiagnosticStatus.OK:
                count = values.get('threats')
    return count


def _replanned_with_threats(client, executor, diagnostics: Collector, count: int) -> bool:
    """Call ~/replan once; return True when the resulting plan knew ``count`` threats."""
    seen = len(diagnostics)
    response = call_service(client, Trigger.Request(), executor)
    if not response.success:
        return False
    spin_until(executor, lambda: len(diagnostics) > seen, 10.0)
    return _last_plan_threats(diagnostics) == str(count)


def test_console_scripts_plan_fly_echo_and_clear(ros_context, children):
    node = Node('process_probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    paths = {d: Collector(node, Path, f'/{d}/planned_path', LATCHED) for d in DRONES}
    poses = {d: Collector(node, PoseStamped, f'/{d}/pose', POSES) for d in DRONES}
    threats = Collector(node, MarkerArray, '/threats', THREATS_QOS)
    diagnostics = Collector(node, DiagnosticArray, '/diagnostics', POSES)
    params = ['--ros-args', '--params-file', str(formation_params_file())]
    children.start('threat_publisher', *params)
    children.start('replanner', *params, '-p', 'use_sim_time:=true')
    children.start('mock_formation', *params, '-p', 'time_scale:=10.0', '-p', 'rate_hz:=20.0')
    try:
        # the nodes come up and find each other
        assert wait_for_discovery(node, '/uav1/pose', n_pubs=1, n_subs=2, timeout_s=60.0,
                                  executor=executor), children.running()
        assert wait_for_discovery(node, '/diagnostics', n_pubs=1, executor=executor)
        assert spin_until(executor, lambda: len(threats) >= 1, 30.0)
        assert len(threats.last.markers) == 1 + 8
        # ask the replanner (its ~/replan service) until its plan knows the 8 threats
        replan = node.create_client(Trigger, '/replanner/replan')
        assert wait_for_service(replan, executor, 30.0)
        assert spin_until(executor, lambda: _replanned_with_threats(
            replan, executor, diagnostics, 8), 60.0)
        assert spin_until(executor, lambda: all(len(c) for c in paths.values()), 10.0)
        first_plan = time_to_ns(paths['uav1'].last.header.stamp)
        for drone in DRONES:
            _, xy, _ = path_to_arrays(paths[drone].last)
            goal = next(d.goal for d in SCENARIO_1.drones if d.id == drone)
            assert math.hypot(xy[-1, 0] - goal[0], xy[-1, 1] - goal[1]) < 1e-6
        # the mock formation flies the replanner's paths (in simulated time)
        start = SCENARIO_1.drones[0].start
        assert spin_until(executor, lambda: poses['uav1'].last is not None and math.hypot(
            poses['uav1'].last.pose.position.x - start[0],
            poses['uav1'].last.pose.position.y - start[1]) > 100.0, 60.0)
        # path_echo, a fourth process, prints the current plan of every drone
        echo = children.start('path_echo', '--once', '--timeout', '60')
        assert echo.wait(timeout=90) == 0, children.output('path_echo')
        lines = children.output('path_echo')[0].splitlines()
        assert [line.split(':')[0] for line in lines] == list(DRONES)
        for line in lines:
            assert ' poses, ' in line and 'strike clearance ' in line
            clearance = float(line.split('strike clearance ')[1].split(' m')[0])
            assert clearance >= 0.0
        # clearing the threats through the service makes the replanner replan
        client = node.create_client(Trigger, '/threat_publisher/clear')
        assert wait_for_service(client, executor)
        assert call_service(client, Trigger.Request(), executor).success
        assert spin_until(executor, lambda: time_to_ns(
            paths['uav1'].last.header.stamp) > first_plan, 60.0)
        assert len(threats.last.markers) == 1
        assert spin_until(executor, lambda: _last_plan_threats(diagnostics) == '0', 30.0)
        # until the threat-free plan, the drones flew plans that avoid the 8 zones
        cleared_plan = time_to_ns(paths['uav1'].last.header.stamp)
        for drone in DRONES:
            flown = [m for m in poses[drone].messages
                     if time_to_ns(m.header.stamp) < cleared_plan]
            assert len(flown) > 10, {d: len(poses[d]) for d in DRONES}
            assert min(_strike_gap(m.pose.position.x, m.pose.position.y) for m in flown) > 0.0
    finally:
        node.destroy_node()
    codes = children.stop()
    for name, code in codes.items():
        _, err = children.output(name)
        assert code == 0, f'{name} exited with {code}:\n{err}'
        assert 'Traceback' not in err, f'{name}:\n{err}'


@pytest.mark.parametrize('name, args, expected', [
    ('mock_formation', ['--ros-args', '-p', 'rate_hz:=1000.0'], 'rate_hz'),
    ('mock_formation', ['--ros-args', '-p', 'starts:=[1.0, 2.0]'], 'starts: need 8 numbers'),
    ('threat_publisher', ['--ros-args', '-p', 'scenario_file:=/nonexistent/s.yaml'],
     'no such file'),
    ('threat_publisher', ['--ros-args', '--params-file', '/nonexistent/p.yaml'],
     'cannot start ROS'),
    ('path_echo', ['--timeout', '-1'], '--timeout must be'),
])
def test_bad_input_ends_with_one_clear_line(children, name, args, expected):
    proc = children.start(name, *args)
    assert proc.wait(timeout=60) == 2
    _, err = children.output(name)
    assert expected in err and 'Traceback' not in err, err


def test_path_echo_gives_up_at_its_timeout_naming_the_missing_drone(children):
    proc = children.start('path_echo', '--once', '--timeout', '2',
                          '--ros-args', '-p', 'drones:=[ghost7]')
    assert proc.wait(timeout=60) == 1
    out, err = children.output('path_echo')
    assert out == ''
    assert 'no complete set of paths within 2 s (missing: ghost7)' in err, err


def test_demo_flies_the_popup_scenario_to_the_goals(tmp_path):
    env = ros_env()
    out = open(tmp_path / 'demo.out', 'w+', encoding='utf-8')
    demo = subprocess.Popen(
        [sys.executable, '-m', 'formation_planner_ros.evaluation.demo', '--output-dir',
         str(tmp_path), '--domain-id', env['ROS_DOMAIN_ID']],
        env=env, cwd=str(tmp_path), stdout=out, stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        code = demo.wait(timeout=250)
    finally:
        if demo.poll() is None:  # the demo and the nodes it started: its own group
            os.killpg(demo.pid, signal.SIGKILL)
            demo.wait(timeout=30)
        out.close()
    text = (tmp_path / 'demo.out').read_text(encoding='utf-8')
    assert code == 0, text
    assert 'demo OK' in text
    for drone in DRONES:
        assert f'{drone}: arrived ' in text
    assert (tmp_path / 'demo_flight.png').stat().st_size > 10_000
    assert 'Traceback' not in text
    # the demo's rosbag2 (MCAP): read back with rosbags, and by `formation-planner replay`
    from rosbags.highlevel import AnyReader
    with AnyReader([tmp_path / 'bag']) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
        stamps = [t for _, t, _ in reader.messages()]
    assert types['/threats'] == 'visualization_msgs/msg/MarkerArray'
    assert types['/uav1/planned_path'] == 'nav_msgs/msg/Path'
    assert all(counts[f'/{d}/pose'] > 100 and counts[f'/{d}/planned_path'] >= 1 for d in DRONES)
    assert counts['/clock'] > 100 and counts['/diagnostics'] >= 1
    assert stamps == sorted(stamps)
    replay = subprocess.run([sys.executable, '-m', 'formation_planner_ros.tools.replay',
                             str(tmp_path / 'bag')], capture_output=True, text=True,
                            timeout=120)
    assert replay.returncode == 0, replay.stderr
    assert all(f'{d}: ' in replay.stdout for d in DRONES)


#: A node whose destroy_node never returns, started with ``python -c``.
HANGING_NODE = """
import sys, time
from formation_planner_ros.ros import node_support
from rclpy.node import Node
node_support.CLEANUP_TIMEOUT_S = 1.0

class Hanging(Node):
    def destroy_node(self):
        time.sleep(60.0)   # a cleanup that never ends

def make():
    node = Hanging('hanging_node')
    print('up', flush=True)
    return node

sys.exit(node_support.run_node(make, ['hanging_node']))
"""


def test_a_node_tells_where_it_hangs_and_its_cleanup_is_bounded(tmp_path):
    env = ros_env()
    proc = subprocess.Popen([sys.executable, '-c', HANGING_NODE], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=open(tmp_path / 'err', 'w'),
                            stdin=subprocess.DEVNULL)
    try:
        assert select.select([proc.stdout], [], [], 60.0)[0], 'the node did not come up'
        assert proc.stdout.readline().strip() == 'up'
        # SIGUSR1: every thread's traceback on stderr, and the node goes on
        proc.send_signal(signal.SIGUSR1)
        with pytest.raises(subprocess.TimeoutExpired):
            proc.wait(timeout=1.0)
        # Ctrl-C: the cleanup hangs, and 1 s later the process says where and exits
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30.0) == 1
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    err = (tmp_path / 'err').read_text(encoding='utf-8')
    assert err.count('(most recent call first)') >= 2, err
    assert 'Timeout (0:00:01)!' in err and 'in destroy_node' in err, err
