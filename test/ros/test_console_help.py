"""
``--help``, ``-h`` and ``--version`` of the installed console scripts, as a user runs them.

The scripts run as subprocesses (the ones next to this Python, in the
virtualenv). Help and version are answered before ``rclpy.init``: the
proof is that a ROS argument that would end a starting node with exit code
2 (a parameter file that does not exist) changes nothing, and that the
replanner's parameter checks never run (``max_threats:=0`` would be refused).
"""

import os
import subprocess
import sys
from xml.etree import ElementTree

from formation_planner_ros.ros import mock_formation, path_echo, replanner, threat_publisher
from formation_planner_ros.ros.node_support import answer_help, NodeHelp, user_arguments
from formation_planner_ros.ros.parameter_table import text_table
from formation_planner_ros.ros.params import PARAMETERS
import pytest

BIN_DIR = os.path.dirname(sys.executable)
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
#: Console script -> its node module (PARAMETERS, HELP).
NODES = {'replanner': replanner, 'mock_formation': mock_formation,
         'threat_publisher': threat_publisher, 'path_echo': path_echo}
#: ROS arguments that end a node that does start with exit code 2.
BAD_ROS_ARGS = ['--ros-args', '--params-file', '/nonexistent/params.yaml',
                '-p', 'max_threats:=0']
TIMEOUT_S = 10.0


def _script(name: str) -> str:
    path = os.path.join(BIN_DIR, name)
    if not os.access(path, os.X_OK):
        pytest.skip(f'console script {name} is not installed next to {sys.executable}')
    return path


def _run_all(commands):
    """Run every command at once; return ``[(exit code, stdout, stderr)]`` in order."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    procs = [subprocess.Popen(c, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              stdin=subprocess.DEVNULL, text=True, env=env) for c in commands]
    results = []
    try:
        for proc in procs:
            out, err = proc.communicate(timeout=TIMEOUT_S)
            results.append((proc.returncode, out, err))
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=TIMEOUT_S)
    return results


def _manifest_version() -> str:
    return ElementTree.parse(os.path.join(REPO, 'package.xml')).getroot().findtext('version')


def _row(text: str, name: str) -> str:
    """Return the first line of parameter ``name``'s row in a help text."""
    return next(line for line in text.splitlines() if line.startswith(f'  {name} '))


@pytest.mark.parametrize('name', sorted(NODES))
def test_help_lists_parameters_units_defaults_and_topics_and_starts_no_node(name):
    module = NODES[name]
    script = _script(name)
    results = _run_all([[script, '--help'], [script, '-h', *BAD_ROS_ARGS]])
    for code, out, err in results:
        assert code == 0, err
        assert 'Traceback' not in err and 'cannot start ROS' not in err, err
        assert out.startswith(f'usage: {name} ') and module.HELP.summary in out
    long_help, short_help = results[0][1], results[1][1]
    assert long_help == short_help
    for spec in module.PARAMETERS:
        row = _row(long_help, spec.name)
        assert spec.default_text.split()[0] in row, row
        if spec.unit:
            assert f'  {spec.unit}  ' in row, row
        if spec.range_text:
            assert spec.range_text in row, row
    for endpoint in module.HELP.endpoints:
        assert f'  {endpoint.name}  ' in long_help and endpoint.type_name in long_help
    assert max(len(line) for line in long_help.splitlines()) <= 100


def test_the_replanner_help_names_every_parameter_its_units_and_its_topics():
    (code, out, err), = _run_all([[_script('replanner'), '--help']])
    assert code == 0, err
    for spec in PARAMETERS:
        assert _row(out, spec.name)
    for unit in ('m', 's', 'rad', 'm/s', 'm/s^2'):
        assert f'  {unit}  ' in out, unit
    for topic in ('threats', '<drone>/pose', '<drone>/odom', '<drone>/goal',
                  '<drone>/planned_path', '/diagnostics', '~/replan', '~/start'):
        assert f'  {topic}  ' in out, topic
    assert '(0, 1e+06]' in _row(out, 'horizon_s') and '150' in _row(out, 'horizon_s')


def test_path_echo_lists_its_own_options_and_they_still_work():
    script = _script('path_echo')
    (code, out, err), (bad, _, bad_err) = _run_all([
        [script, '--once', '--help'], [script, '--timeout', '-1']])
    assert code == 0, err
    for flags in ('--once', '--raw', '--timeout S'):
        assert f'  {flags}  ' in out, flags
    # its options are still parsed (a bad --timeout is refused before ROS starts)
    assert bad == 2 and '--timeout must be a number of seconds > 0' in bad_err, bad_err


def test_version_of_every_script_is_the_version_of_package_xml():
    version = _manifest_version()
    scripts = sorted(NODES) + ['formation-planner']
    results = _run_all([[_script(name), '--version'] for name in scripts])
    for name, (code, out, err) in zip(scripts, results):
        assert code == 0, (name, err)
        assert out.strip() == f'{name} {version}', (name, out)


def test_only_the_arguments_before_ros_args_ask_for_help(capsys):
    node_help = NodeHelp('demo', 'A demo node.')
    assert user_arguments(['demo', '-x', '--ros-args', '-p', 'a:=--help']) == ['-x']
    assert answer_help(['demo', '--ros-args', '-r', '__node:=--help'], node_help) is None
    assert answer_help(['demo', '--version', '--ros-args'], node_help) == 0
    assert answer_help(['demo', '-h'], node_help) == 0
    out = capsys.readouterr().out
    assert out.startswith('demo ') and 'usage: demo [-h] [--version]' in out
    assert 'A demo node.' in out


def test_the_text_table_aligns_its_columns_and_wraps_within_the_width():
    text = text_table(PARAMETERS, width=100)
    lines = text.splitlines()
    header = lines[0]
    columns = [header.index(word) for word in ('default', 'unit', 'range', 'description')]
    for line in lines:
        assert len(line) <= 100, line
        for start in columns:   # every cell starts at its column (or the line is shorter)
            assert len(line) <= start or line[start - 2:start] == '  ', line
    row = _row(text, 'max_accel_mps2').split()
    assert row[:4] == ['max_accel_mps2', '5', 'm/s^2', '(0,']
