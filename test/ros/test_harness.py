"""Tests of the evaluation harness: ROS domains, shipped files, child processes, the rig."""

import sys
import threading

from formation_planner_ros.evaluation.package_files import package_file, scenario_file
from formation_planner_ros.evaluation.rig import Rig
from formation_planner_ros.evaluation.ros_harness import (
    ChildProcesses, DOMAIN_RANGES, MAX_DOMAIN_ID, ros_domain_id, ros_environment, wait_until,
    WaitTimeout)
import pytest


def test_the_domain_ranges_are_disjoint_and_valid():
    seen = set()
    for user, ids in DOMAIN_RANGES.items():
        assert 0 <= ids.start and ids.stop - 1 <= MAX_DOMAIN_ID, user
        assert not seen & set(ids), user
        seen |= set(ids)


def test_a_requested_domain_wins_then_the_environment_then_the_users_range(monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', '57')
    assert ros_domain_id('demo', 12) == 12
    assert ros_domain_id('demo') == 57
    monkeypatch.delenv('ROS_DOMAIN_ID')
    for user, ids in DOMAIN_RANGES.items():
        assert ros_domain_id(user) in ids
    with pytest.raises(ValueError, match='0..101'):
        ros_domain_id('demo', 102)


def test_a_child_environment_stays_on_this_machine():
    env = ros_environment(55, {'ROS_LOCALHOST_ONLY': '0', 'ROS_STATIC_PEERS': 'x', 'A': 'b'})
    assert env == {'A': 'b', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
                   'ROS_DOMAIN_ID': '55', 'PYTHONUNBUFFERED': '1'}


def test_shipped_files_come_from_an_installed_share_before_the_source_tree(tmp_path,
                                                                           monkeypatch):
    source = scenario_file('paper_scenario1.yaml')
    assert source.is_file()
    share = tmp_path / 'share' / 'formation_planner_ros' / 'config' / 'scenarios'
    share.mkdir(parents=True)
    (share / 'paper_scenario1.yaml').write_text('installed', encoding='utf-8')
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path))
    assert scenario_file('paper_scenario1.yaml') == share / 'paper_scenario1.yaml'
    assert scenario_file('demo_popup.yaml').samefile(source.parent / 'demo_popup.yaml')
    with pytest.raises(FileNotFoundError, match='no_such.yaml'):
        package_file('config/no_such.yaml')


def test_child_processes_are_stopped_and_killed_at_the_deadline(tmp_path):
    children = ChildProcesses(tmp_path, ros_environment(ros_domain_id('tests')))
    # Ctrl-C ends it even when the test runs with SIGINT ignored (a shell's background job,
    # whose children inherit that: Python then installs no KeyboardInterrupt handler)
    children.start('polite', [sys.executable, '-c', 'import signal, time; '
                                                    'signal.signal(signal.SIGINT, '
                                                    'signal.default_int_handler); '
                                                    'print("up", flush=True); time.sleep(60)'])
    children.start('deaf', [sys.executable, '-c', 'import signal, time; '
                                                  'signal.signal(signal.SIGINT, signal.SIG_IGN); '
                                                  'print("up", flush=True); time.sleep(60)'])
    assert wait_until(lambda: all(children.output(n)[0] == 'up\n'
                                  for n in ('polite', 'deaf')), 20.0)
    codes = children.stop(timeout_s=2.0)
    assert codes['polite'] is not None and codes['deaf'] is None
    assert children.running() == [] and sorted(children.dead()) == ['deaf', 'polite']


def _planner_threads():
    return [t.name for t in threading.enumerate() if '-planner-' in t.name]


def test_the_rig_destroys_its_nodes_when_its_start_up_wait_fails(ros_context):
    assert _planner_threads() == []
    # no starts and goals: the first plan never comes
    with pytest.raises(WaitTimeout, match='path publications'):
        Rig(ros_context, params_file=False, timeout_s=1.0)
    # destroy_node() stopped the replanner's planning worker
    assert wait_until(lambda: not _planner_threads(), 5.0), _planner_threads()
