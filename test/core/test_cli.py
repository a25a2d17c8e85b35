"""Tests of the ``formation-planner`` command line, with the real planner."""

import json
import math
import pathlib
import struct
import subprocess
import sys

from formation_planner_ros.core.result import DronePlan, Plan, Trajectory
from formation_planner_ros.core.scenario import load_scenario
from formation_planner_ros.safety.audit import audit_plan
from formation_planner_ros.tools.cli import main
from formation_planner_ros.tools.plot import pairwise_distances
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

REPO = pathlib.Path(__file__).resolve().parents[2]
SCENARIOS = REPO / 'config' / 'scenarios'
PAPER_1 = SCENARIOS / 'paper_scenario1.yaml'


def png_size(path):
    """Return ``(width, height)`` [px] of the PNG at ``path``; fail if it is not a PNG."""
    head = pathlib.Path(path).read_bytes()[:24]
    assert head[:8] == b'\x89PNG\r\n\x1a\n', f'{path} is not a PNG'
    return struct.unpack('>II', head[16:24])


def strict_json(path):
    """Return the JSON at ``path``, refusing NaN and Infinity."""
    def refuse(constant):
        raise AssertionError(f'{path}: non-standard JSON constant {constant}')
    return json.loads(pathlib.Path(path).read_text(), parse_constant=refuse)


def run_cli(args, capsys):
    """Return ``(exit status, stdout, stderr)`` of ``formation-planner args``."""
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    assert 'Traceback' not in out + err
    return code, out, err


@pytest.mark.parametrize('name', ['paper_scenario1', 'detection_example'])
def test_plan_ok_writes_a_verified_plan_and_a_plot(tmp_path, capsys, name):
    scenario_path = SCENARIOS / f'{name}.yaml'
    out_path, fig_path = tmp_path / 'out' / 'plan.json', tmp_path / 'fig.png'
    code, out, err = run_cli(['plan', scenario_path, '--out', out_path, '--plot', fig_path,
                              '--seed', 4], capsys)
    assert code == 0, err
    data = strict_json(out_path)
    scenario = load_scenario(scenario_path)
    assert data['status'] == 'ok' and data['failure'] is None
    assert data['scenario'] == scenario.name and data['seed'] == 4
    assert [d['id'] for d in data['drones']] == [d.id for d in scenario.drones]
    assert audit_plan(data, scenario) == []  # independent check of the written samples
    for drone, spec in zip(data['drones'], scenario.drones):
        traj = drone['trajectory']
        assert len(traj['t']) == len(traj['x']) == len(traj['y'])
        assert traj['t'][0] == 0.0
        assert (traj['x'][0], traj['y'][0]) == spec.start
        assert (traj['x'][-1], traj['y'][-1]) == spec.goal
        assert drone['waypoints'][0] == list(spec.start)
        assert drone['waypoints'][-1] == list(spec.goal)
        assert drone['length_m'] >= math.dist(spec.start, spec.goal)
        assert drone['id'] in out and f"{drone['length_m']:.1f} m" in out
    assert 'planned in' in out
    width, height = png_size(fig_path)
    assert width > 800 and height > 400


def test_dt_sets_the_sample_step(tmp_path, capsys):
    out_path = tmp_path / 'plan.json'
    code, _, err = run_cli(['plan', PAPER_1, '--out', out_path, '--dt', 0.5], capsys)
    assert code == 0, err
    data = strict_json(out_path)
    for drone in data['drones']:
        t = drone['trajectory']['t']
        steps = [b - a for a, b in zip(t, t[1:])]
        assert max(steps) <= 0.5 + 1e-9 and min(steps) > 0.0
        assert steps[0] == pytest.approx(0.5)
    assert data['dt_s'] == 0.5


@pytest.mark.parametrize('method', ['paper', 'guided'])
def test_method_option_reaches_the_planner(tmp_path, capsys, method):
    out_path = tmp_path / 'plan.json'
    code, _, err = run_cli(['plan', PAPER_1, '--out', out_path, '--method', method], capsys)
    data = strict_json(out_path)
    assert data['method'] == method
    assert code == (0 if data['status'] == 'ok' else 1), err


def test_same_seed_gives_the_same_plan(tmp_path, capsys):
    paths = [tmp_path / 'a.json', tmp_path / 'b.json']
    for path in paths:
        assert run_cli(['plan', PAPER_1, '--out', path, '--seed', 7], capsys)[0] == 0
    a, b = (strict_json(p) for p in paths)
    assert a['drones'] == b['drones']


def _enclosed_goal(tmp_path):
    """Return the shipped scenario whose goal is walled in by strike zones."""
    return SCENARIOS / 'failing_enclosed_goal.yaml'


def _short_l_max(tmp_path):
    """Return a copy of paper scenario 1 whose L_max is below the straight-line distance."""
    path = tmp_path / 'short.yaml'
    path.write_text(PAPER_1.read_text().replace('max_path_length_m: 4500.0',
                                                'max_path_length_m: 1500.0'))
    return path


@pytest.mark.parametrize('make', [_enclosed_goal, _short_l_max], ids=['enclosed', 'l-max'])
def test_planning_failure_exits_1_and_still_writes_the_json(tmp_path, capsys, make):
    out_path = tmp_path / 'plan.json'
    code, out, err = run_cli(['plan', make(tmp_path), '--out', out_path,
                              '--plot', tmp_path / 'fig.png'], capsys)
    assert code == 1
    data = strict_json(out_path)
    assert data['status'] == 'failed'
    assert data['failure'] and data['failure_code']
    assert data['drones'] == []
    assert f"planning failed: {data['failure']}" in err
    assert 'failed' in out
    png_size(tmp_path / 'fig.png')


@pytest.mark.parametrize('args,words', [
    ([], ['usage: formation-planner']),
    (['plan'], ['required', 'SCENARIO.yaml']),
    (['plan', PAPER_1], ['--out']),
    (['plan', PAPER_1, '--out', 'x.json', '--dt', '0'], ['--dt', 'must be 0.01 to 60 s']),
    (['plan', PAPER_1, '--out', 'x.json', '--dt', '1e-300'], ['--dt', "got '1e-300'"]),
    (['plan', PAPER_1, '--out', 'x.json', '--dt', 'nan'], ['--dt', 'must be 0.01 to 60 s']),
    (['plan', PAPER_1, '--out', 'x.json', '--dt', 'fast'], ['--dt', "'fast'"]),
    (['plan', PAPER_1, '--out', 'x.json', '--seed', '-1'], ['--seed', 'integer >= 0']),
    (['plan', PAPER_1, '--out', 'x.json', '--method', 'cvx'], ['--method', "'cvx'"]),
    (['frobnicate'], ['invalid choice', "'frobnicate'"]),
])
def test_bad_arguments_exit_2(tmp_path, monkeypatch, capsys, args, words):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(args, capsys)
    assert code == 2
    for word in words:
        assert word in err, err
    assert not (tmp_path / 'x.json').exists()


def test_missing_scenario_exits_2(tmp_path, capsys):
    missing = tmp_path / 'missing.yaml'
    code, _, err = run_cli(['plan', missing, '--out', tmp_path / 'p.json'], capsys)
    assert code == 2
    assert f'{missing}: cannot read scenario: no such file' in err


def test_unwritable_output_exits_2(tmp_path, capsys):
    blocker = tmp_path / 'file'
    blocker.write_text('not a folder')
    code, _, err = run_cli(['plan', PAPER_1, '--out', blocker / 'plan.json'], capsys)
    assert code == 2
    assert 'cannot write the plan' in err


def test_check_subcommand(tmp_path, capsys):
    code, out, _ = run_cli(['check', PAPER_1], capsys)
    assert code == 0 and '8 strike zones' in out
    bad = tmp_path / 'bad.yaml'
    bad.write_text(PAPER_1.read_text().replace('radius: 122.62', 'radius: -5'))
    code, _, err = run_cli(['check', bad], capsys)
    assert code == 2
    assert f'{bad}: threats[0].radius: must be > 0, got -5' in err


def test_help_exits_0(capsys):
    code, out, _ = run_cli(['plan', '--help'], capsys)
    assert code == 0 and '--out' in out


def test_python_dash_m_runs_the_cli_as_a_process(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(PAPER_1.read_text().replace('kind: strike', 'kind: laser', 1))
    proc = subprocess.run(
        [sys.executable, '-m', 'formation_planner_ros.tools.cli', 'plan', str(bad),
         '--out', str(tmp_path / 'p.json')],
        capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 2
    assert f"{bad}: threats[0].kind: unknown threat kind 'laser'" in proc.stderr
    assert 'Traceback' not in proc.stderr


PLUGIN = '''
"""A subcommand plugin written by a test."""


def register(subparsers):
    """Add the ``hello`` subcommand."""
    p = subparsers.add_parser('hello')
    p.add_argument('--times', type=int, default=1)
    p.set_defaults(func=lambda args: print('hello ' * args.times) or 5)
'''


def test_plugin_modules_add_subcommands(tmp_path, monkeypatch, capsys):
    (tmp_path / 'fp_hello_plugin.py').write_text(PLUGIN)
    (tmp_path / 'fp_broken_plugin.py').write_text('import no_such_module_here\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr('formation_planner_ros.tools.cli.PLUGIN_MODULES',
                        ('fp_hello_plugin', 'fp_broken_plugin', 'fp_absent_plugin'))
    code, out, err = run_cli(['hello', '--times', 2], capsys)
    assert code == 5 and 'hello hello' in out
    assert 'fp_broken_plugin unavailable' in err and 'no_such_module_here' in err
    assert 'fp_absent_plugin' not in err  # not installed: silently no subcommand
    code, _, _ = run_cli(['check', PAPER_1], capsys)
    assert code == 0


def test_pairwise_distances_hold_the_goal_after_arrival():
    knots_t = np.array([0.0, 5.0, 10.0])
    a = Trajectory(knots_t, np.array([[0.0, 0.0], [50.0, 0.0], [100.0, 0.0]]),
                   CubicSpline(knots_t, np.array([[0.0, 0.0], [50.0, 0.0], [100.0, 0.0]])))
    knots_t_b = np.array([0.0, 10.0, 20.0])
    xy_b = np.array([[0.0, 30.0], [50.0, 30.0], [100.0, 40.0]])
    b = Trajectory(knots_t_b, xy_b, CubicSpline(knots_t_b, xy_b))
    drones = tuple(DronePlan(name, traj.knots_xy, traj, 100.0, 0.0, 100.0)
                   for name, traj in (('a', a), ('b', b)))
    plan = Plan('two', 'ok', 0, 0.001, drones, method='guided')
    t, labels, d = pairwise_distances(plan, dt=0.5)
    assert labels == ['a-b'] and t[-1] == 20.0 and d.shape == (1, len(t))
    expected = np.linalg.norm(a(t) - b(t), axis=1)
    np.testing.assert_allclose(d[0], expected)
    assert d[0][0] == pytest.approx(30.0) and d[0][-1] == pytest.approx(40.0)
    # after 10 s drone a holds its goal (100, 0)
    np.testing.assert_allclose(a(t[t >= 10.0]), [[100.0, 0.0]] * int(np.sum(t >= 10.0)))
