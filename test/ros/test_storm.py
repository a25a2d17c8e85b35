"""
Threat storm: the replanner under 300 threat events per second for 3 s while the formation flies.

The storm harness (:mod:`formation_planner_ros.evaluation.storm`) runs the real
replanner in this process on a MultiThreadedExecutor, and the mock formation
and the storm publisher in a child process (full MarkerArrays, one per
event). The test checks what the issue asks: the node stays responsive (every
``~/replan`` call during the storm answered before its deadline, poses taken
all along), replans coalesce (far fewer plans than events), memory stays
flat (RSS growth over the storm, after a warm-up storm), and after the storm
the node's threat set is exactly the last message's, its last plan was made
with it (the stamp of the last event) and is OK, and the final paths avoid
every final threat. The benchmark's ``--quick`` run is checked for its
output shape only.
"""

import os
import re
import subprocess
import sys

from formation_planner_ros.evaluation.storm import run_storm
import pytest

RATE_HZ = 300.0
DURATION_S = 3.0
SERVICE_DEADLINE_S = 5.0
RSS_BOUND_B = 20_000_000
BENCHMARK = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))), 'benchmarks', 'threat_storm.py')
#: a storm of threat events over ROS: slow, `make test-fast` leaves it out.
pytestmark = pytest.mark.slow


def test_storm_keeps_the_node_responsive_coalesces_and_loses_nothing():
    report = run_storm(RATE_HZ, DURATION_S, seed=0, warmup_s=1.0,
                       service_deadline_s=SERVICE_DEADLINE_S)
    text = '\n'.join(report.lines())
    assert report.child_code == 0, text
    assert report.events == int(RATE_HZ * DURATION_S), text
    assert not report.internal_failures, text
    # responsive: every service call answered before its deadline, poses taken throughout
    assert report.service_failures == 0, text
    assert len(report.service_s) >= 5, text
    # the formation flew (20 Hz x 4 drones) and the node took most of its poses
    assert report.poses_published >= 0.5 * 20.0 * 4 * DURATION_S, text
    assert report.poses_taken >= 0.5 * report.poses_published, text
    # coalescing: far fewer replans than events, but replanning went on
    assert 2 <= report.replans <= report.events / 10, text
    assert 1 <= report.events_taken <= report.events, text
    assert report.faults == 0, text
    # memory flat after the warm-up
    assert report.rss_growth_b < RSS_BOUND_B, text
    # nothing lost: the final state is exactly the last message, and planned
    assert report.settled, text
    assert report.node_set == report.final_set and len(report.final_set) >= 4, text
    assert report.final_plan_threats == len(report.final_set), text
    assert report.final_plan_stamp_ok and report.final_plan_level == 0, text
    assert report.final_clearance_m > 0.0, text
    assert report.latencies_s and len(report.latencies_s) == report.events, text


def test_the_storm_benchmark_quick_run_prints_its_numbers():
    env = dict(os.environ)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    domain = env['ROS_DOMAIN_ID']   # this test run's domain (no other node is up now)
    proc = subprocess.run([sys.executable, BENCHMARK, '--quick', '--domain-id', domain],
                          capture_output=True, text=True, timeout=120, env=env,
                          stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    assert re.search(r'^storm: 300 events in [\d.]+ s \(\d+/s requested 200/s\), \d+ taken',
                     out, re.M), out
    assert re.search(r'^replans: \d+ \([\d.]+/s\), published \d+, faults \d+', out, re.M), out
    assert re.search(r'^latency event->plan \[s\]: median [\d.]+ p95 [\d.]+ max [\d.]+', out,
                     re.M), out
    assert re.search(r'^service ~/replan \[s\]: median [\d.]+ max [\d.]+ \(\d+ calls, 0 '
                     'unanswered\\)', out, re.M), out
    assert re.search(r'^memory growth: heap [-\d.]+ MB, rss [-\d.]+ MB', out, re.M), out
    assert 'node set == last message: True' in out and out.rstrip().endswith('storm OK'), out
