"""
Tests of the benchmarks (``--quick``), the results page and the scenario generators.

Each benchmark subcommand runs once (module fixture) through the real CLI,
the real planner and the audit; the tests check what a reader of the
results would: files written, rates within [0, 100], verified <= node stage,
threat counts increasing, the paper's numbers beside ours, no false success.
"""

import csv
import json
import math
import os

from formation_planner_ros.core import load_scenario
from formation_planner_ros.evaluation.bench import (
    DCENT_COUNTS_QUICK, DCENT_VALUES_QUICK, fit_growth, PAPER_RUNTIME_S, PAPER_TABLE2,
    RUNTIME_COUNTS_QUICK, SCALING_SIZES_QUICK, SUCCESS_COUNTS_QUICK, TURN_DEGREES_QUICK)
from formation_planner_ros.evaluation.bench_results import exclusive_stages, wilson_pct
from formation_planner_ros.evaluation.scenarios import (
    formation_scenario, MC_CENTRE_RANGE_M, monte_carlo_scenario, paper_scenario, SamplingError)
from formation_planner_ros.tools.cli import main
import numpy as np
import pytest

BENCHMARKS = ('latency', 'success', 'dcent', 'turn', 'runtime', 'scaling', 'ros-latency',
              'closed-loop')
SCENARIO1 = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'scenarios',
                         'paper_scenario1.yaml')
PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


@pytest.fixture(scope='module')
def results(tmp_path_factory):
    """Run every benchmark with --quick into one folder; return (folder, {name: JSON})."""
    out = str(tmp_path_factory.mktemp('bench'))
    data = {}
    for name in BENCHMARKS:
        assert main(['bench', name, '--quick', '--out', out]) == 0, name
        with open(os.path.join(out, name + '.json'), encoding='utf-8') as stream:
            data[name] = json.load(stream)
    return out, data


def _rates_sane(row):
    """Assert the rates of one row are percentages and verified <= node stage."""
    for key in ('node_stage_pct', 'verified_pct', 'ok_pct'):
        value = row[key]
        assert value is None or 0.0 <= value <= 100.0, (key, row)
    if row['verified_pct'] is not None:
        assert row['verified_pct'] <= row['ok_pct'] <= 100.0
        assert row['verified_pct'] <= row['node_stage_pct']


def _increasing(values):
    """Return True when ``values`` strictly increase."""
    return all(a < b for a, b in zip(values, values[1:]))


@pytest.mark.slow
@pytest.mark.parametrize('name', BENCHMARKS)
def test_every_benchmark_writes_json_csv_png(results, name):
    """JSON (with command and machine), CSV with one line per row, and a PNG plot."""
    out, data = results
    payload = data[name]
    assert payload['benchmark'] == name and payload['quick'] is True
    assert payload['command'].startswith('formation-planner bench %s' % name)
    assert payload['machine']['cores'] and payload['machine']['piqp']
    assert payload['elapsed_s'] > 0.0
    with open(os.path.join(out, name + '.csv'), encoding='utf-8') as stream:
        assert len(list(csv.DictReader(stream))) == len(payload['rows']) > 0
    with open(os.path.join(out, name + '.png'), 'rb') as stream:
        assert stream.read(8) == PNG_MAGIC


@pytest.mark.slow
def test_success_matches_table_2_layout(results):
    """Both methods, the quick threat counts in order, the paper's column, no false success."""
    rows = results[1]['success']['rows']
    for method in ('paper', 'guided'):
        mine = [r for r in rows if r['method'] == method]
        counts = [r['n_threats'] for r in mine]
        assert counts == list(SUCCESS_COUNTS_QUICK) and _increasing(counts)
        for r in mine:
            _rates_sane(r)
            assert r['runs'] == r['sampled'] == 3
            assert r['paper_pct'] == PAPER_TABLE2[r['n_threats']]
            assert r['false_successes'] == 0 and r['exceptions'] == 0
            low, high = r['verified_ci95_pct']
            assert 0.0 <= low <= r['verified_pct'] <= high <= 100.0
            if r['verified_pct']:
                assert 2000.0 < r['mean_length_m'] < 4500.0


@pytest.mark.slow
def test_dcent_cells_and_impossible_layouts(results):
    """Every d_cent has the quick counts in order; a layout that cannot be drawn has no rate."""
    rows = results[1]['dcent']['rows']
    for method in ('paper', 'guided'):
        for d in DCENT_VALUES_QUICK:
            cell = [r for r in rows if r['method'] == method and r['d_cent'] == d]
            assert [r['n_threats'] for r in cell] == list(DCENT_COUNTS_QUICK)
            for r in cell:
                _rates_sane(r)
                assert (r['sampled'] == 0) == (r['verified_pct'] is None)
    impossible = [r for r in rows if r['d_cent'] == 300.0 and r['n_threats'] == 20]
    assert impossible and all(r['sampled'] == 0 for r in impossible)


@pytest.mark.slow
def test_turn_rows_increase_in_theta(results):
    """Turn limits in increasing order, in degrees and radians, rates sane."""
    rows = results[1]['turn']['rows']
    for method in ('paper', 'guided'):
        mine = [r for r in rows if r['method'] == method]
        assert [r['theta_r_deg'] for r in mine] == pytest.approx(list(TURN_DEGREES_QUICK))
        for r in mine:
            _rates_sane(r)
            assert r['theta_r_rad'] == pytest.approx(math.radians(r['theta_r_deg']))


@pytest.mark.slow
def test_runtime_beside_the_paper_and_stages_add_up(results):
    """The paper's runtimes sit beside ours; p50 <= p99 <= max; stages sum to the total."""
    rows = results[1]['runtime']['rows']
    for method in ('paper', 'guided'):
        mine = [r for r in rows if r['method'] == method]
        assert [r['n_threats'] for r in mine] == list(RUNTIME_COUNTS_QUICK)
        for r in mine:
            assert r['paper_mean_s'] == PAPER_RUNTIME_S[r['n_threats']]
            assert 0.0 < r['p50_s'] <= r['p99_s'] <= r['max_s']
            parts = exclusive_stages(r['stage_mean_s'])
            assert sum(parts.values()) == pytest.approx(r['stage_mean_s']['total'])
            assert r['stage_mean_s']['total'] <= r['mean_s'] * 1.05


@pytest.mark.slow
def test_latency_of_both_scenarios_and_methods(results):
    """Scenario 1 and 2, both methods, percentiles ordered, the guided/paper ratio given."""
    payload = results[1]['latency']
    keys = [(r['scenario'], r['method']) for r in payload['rows']]
    assert sorted(keys) == sorted((s, m) for s in ('paper-scenario-1', 'paper-scenario-2')
                                  for m in ('paper', 'guided'))
    for r in payload['rows']:
        assert 0.0 < r['p50_s'] <= r['p99_s']
        _rates_sane(r)
    assert payload['guided_over_paper_p50'] > 0.0


@pytest.mark.slow
def test_scaling_grid_and_fit(results):
    """The quick grid is complete and the growth exponents are finite numbers."""
    payload = results[1]['scaling']
    cells = {(r['n_drones'], r['n_threats']) for r in payload['rows']}
    assert cells == {(d, n) for d in SCALING_SIZES_QUICK for n in SCALING_SIZES_QUICK}
    fit = payload['fits']['guided']
    assert math.isfinite(fit['drones_exponent']) and math.isfinite(fit['threats_exponent'])


@pytest.mark.slow
def test_ros_latency_against_the_ping_pong(results):
    """Every round measured; the end-to-end time holds the planner's time; ratio given."""
    payload = results[1]['ros-latency']
    rows = {r['measure']: r for r in payload['rows']}
    ping = rows['ping-pong (transport floor)']
    e2e = rows['end-to-end replan']
    planner = rows['planner inside the node']
    after = rows['in the node after planning (audit, Path bytes)']
    rounds = payload['params']['rounds']
    assert ping['samples'] + payload['params']['lost_pings'] == rounds
    assert e2e['samples'] + payload['params']['failed_replans'] == rounds
    assert e2e['samples'] >= 1 and ping['samples'] >= 1
    assert e2e['p50_s'] > planner['p50_s'] > 0.0
    # every published replan tells its time after planning; it is part of the end-to-end time
    assert after['samples'] == planner['samples'] and 0.0 < after['p50_s'] < e2e['p50_s']
    assert payload['ratio_p50'] == pytest.approx(e2e['p50_s'] / ping['p50_s'])
    # the test run's domain (conftest): a ROS_DOMAIN_ID in the environment wins
    assert payload['params']['ros_domain_id'] == int(os.environ['ROS_DOMAIN_ID'])
    assert payload['params']['discovery_range'] == 'LOCALHOST'
    # the same at 64 drones, with the shipped Fast DDS profile
    formations = {f['drones']: f for f in payload['formations']}
    assert sorted(formations) == [4, 64]
    assert formations[4]['rows'] == payload['rows']
    for f in formations.values():
        e2e = {r['measure']: r for r in f['rows']}['end-to-end replan']
        assert e2e['samples'] + f['failed_replans'] == f['rounds'] >= 1
    assert payload['params']['dds_profile'].endswith('fastdds_formation.xml')
    # the Path conversion, timed at 4 and 64 drones (times are numbers, not judged here)
    conversion = {r['drones']: r for r in payload['conversion']}
    assert sorted(conversion) == [4, 64]
    for row in conversion.values():
        assert 290 <= row['poses_per_path'] <= 310
        assert all(row[k] > 0.0 for k in ('encode_p50_s', 'decode_p50_s', 'rclpy_p50_s'))


@pytest.mark.slow
def test_report_writes_every_section_with_the_paper_numbers(results, tmp_path):
    """RESULTS.md holds all seven results, the paper's numbers, the machine, the reading."""
    out, data = results
    docs = tmp_path / 'docs'
    docs.mkdir()
    reading = 'The reading, written by hand: worse than the paper at X because Y.\n'
    (docs / 'RESULTS_reading.md').write_text(reading)
    assert main(['bench', 'report', '--results', out, '--docs', str(docs)]) == 0
    page = (docs / 'RESULTS.md').read_text()
    for title in ('Table 2', 'Figure 10', 'Figure 11', 'runtime table', 'two scenarios',
                  'Scaling', 'ROS 2 end-to-end'):
        assert title in page
    assert '| 20 | 49 |' in page          # Table 2, 20 threats, paper's 49 %
    assert '| 10 | 43.6 |' in page        # runtime table, 10 threats, 0.0436 s
    assert data['success']['machine']['cpu'] in page
    assert 'formation-planner bench success' in page
    assert reading in page
    assert 'Guided-mode targets: lowest verified rate' in page
    assert 'p50 guided / p50 paper' in page and 'aim <= 2 ms' in page
    assert 'Not run yet' not in page
    for name in BENCHMARKS:
        assert (docs / ('bench_%s.png' % name)).read_bytes()[:8] == PNG_MAGIC
        assert '](bench_%s.png)' % name in page


@pytest.mark.slow
def test_bench_all_quick_runs_everything_and_the_report(tmp_path):
    """`bench all --quick` leaves every result and a page without gaps."""
    out, docs = tmp_path / 'out', tmp_path / 'docs'
    assert main(['bench', 'all', '--quick', '--out', str(out), '--docs', str(docs)]) == 0
    for name in BENCHMARKS:
        assert (out / (name + '.json')).exists()
    assert 'Not run yet' not in (docs / 'RESULTS.md').read_text()


@pytest.mark.slow
def test_report_without_results_says_so(tmp_path, capsys):
    """A missing results folder is an error message and exit status 2, not a traceback."""
    assert main(['bench', 'report', '--results', str(tmp_path / 'none'),
                 '--docs', str(tmp_path)]) == 2
    assert 'no results folder' in capsys.readouterr().err


def test_audit_command_passes_a_plan_and_catches_a_tampered_one(tmp_path, capsys):
    """`formation-planner audit` passes the CLI's plan JSON, fails one moved into a zone."""
    plan_path = str(tmp_path / 'plan.json')
    assert main(['plan', SCENARIO1, '--out', plan_path, '--seed', '0']) == 0
    assert main(['audit', SCENARIO1, plan_path]) == 0
    assert 'every constraint holds' in capsys.readouterr().out
    with open(plan_path, encoding='utf-8') as stream:
        data = json.load(stream)
    threat = load_scenario(SCENARIO1).threats[0]
    traj = data['drones'][0]['trajectory']
    k = len(traj['x']) // 2
    traj['x'][k], traj['y'][k] = threat.center
    with open(plan_path, 'w', encoding='utf-8') as stream:
        json.dump(data, stream)
    assert main(['audit', SCENARIO1, plan_path]) == 1
    assert 'strike zone' in capsys.readouterr().out


def test_monte_carlo_generator_follows_the_paper():
    """Radius 150 m, centres in [400, 1600]^2, scenario-1 drones, seeded, d_cent respected."""
    a = monte_carlo_scenario(7, 12, d_cent=200.0)
    assert a == monte_carlo_scenario(7, 12, d_cent=200.0)
    assert a != monte_carlo_scenario(8, 12, d_cent=200.0)
    centres = np.array([t.center for t in a.threats])
    assert len(a.threats) == 12 and all(t.radius == 150.0 for t in a.threats)
    low, high = MC_CENTRE_RANGE_M
    assert np.all((centres >= low) & (centres <= high))
    d = np.linalg.norm(centres[:, None] - centres[None], axis=2)
    assert np.min(d[np.triu_indices(12, 1)]) >= 200.0
    starts = [(150.0, 100.0), (250.0, 100.0), (100.0, 150.0), (100.0, 250.0)]
    assert [d.start for d in a.drones] == starts
    assert a.max_turn_rad == pytest.approx(math.pi / 3.0) and a.max_path_length_m == 4500.0
    with pytest.raises(SamplingError):
        monte_carlo_scenario(1, 20, d_cent=400.0)


def test_formation_generator_keeps_starts_and_goals_clear():
    """Drones 80 m apart, goals shifted by (1300, 1300) m, no start or goal in a zone."""
    s = formation_scenario(64, 64, seed=3)
    starts = np.array([d.start for d in s.drones])
    goals = np.array([d.goal for d in s.drones])
    assert len(s.drones) == 64 and len(s.threats) == 64
    assert np.allclose(goals - starts, 1300.0)
    d = np.linalg.norm(starts[:, None] - starts[None], axis=2)
    assert np.min(d[np.triu_indices(64, 1)]) == pytest.approx(80.0)
    for t in s.threats:
        for p in np.vstack([starts, goals]):
            assert np.hypot(*(p - t.center)) > t.radius


def test_wilson_interval_of_a_known_rate():
    """62 successes in 100 runs: 95 % Wilson interval about 52.2 % to 70.9 %."""
    low, high = wilson_pct([True] * 62 + [False] * 38)
    assert low == pytest.approx(52.21, abs=0.01) and high == pytest.approx(70.90, abs=0.01)
    assert wilson_pct([]) is None


def test_fit_growth_recovers_known_exponents():
    """The scaling fit returns the exponents of exact power-law data."""
    rows = [{'n_drones': d, 'n_threats': n, 'p50_s': 1e-3 * d ** 1.5 * n ** 0.5}
            for d in (4, 8, 16) for n in (4, 16, 64)]
    fit = fit_growth(rows)
    assert fit['drones_exponent'] == pytest.approx(1.5)
    assert fit['threats_exponent'] == pytest.approx(0.5)
    assert fit['coefficient_s'] == pytest.approx(1e-3)


def test_the_monte_carlo_setting_is_paper_scenario_1_with_other_threats():
    """One copy of the paper's scenario: the generators take it from the scenario file."""
    base = load_scenario(SCENARIO1)
    assert paper_scenario(1) == base
    for scenario in (monte_carlo_scenario(3, 8), formation_scenario(4, 4, 0)):
        assert (scenario.horizon_s, scenario.min_separation_m, scenario.max_turn_rad,
                scenario.bounds, scenario.max_path_length_m) == (
            base.horizon_s, base.min_separation_m, base.max_turn_rad, base.bounds,
            base.max_path_length_m)
    assert monte_carlo_scenario(3, 8).drones == base.drones
    assert monte_carlo_scenario(3, 8, theta_r=0.5).max_turn_rad == 0.5


@pytest.mark.slow
def test_closed_loop_quick_run_judges_the_flown_missions(results):
    """Far pop-ups are all avoided; no handover jumps; nothing entered after a failed replan."""
    _, data = results
    rows = {(r['api'], r['kind']): r for r in data['closed-loop']['rows']}
    far, close = rows[('core', 'far')], rows[('core', 'close')]
    assert far['safe_pct'] == 100.0 and far['failed_replans'] == {}
    for row in (far, close):
        assert row['velocity_jump_mps']['max'] <= 1e-3
        assert row['position_jump_m'] <= 0.05
        assert row['entered_after_failed_replan'] == 0
        assert row['d_min_kept_pct'] == 100.0 and row['arrived_pct'] == 100.0
        assert row['entered_unavoidable'] <= row['zones_entered']
    ros = rows[('ros', 'far+close')]
    assert ros['missions'] == 1 and ros['position_jump_m']['max'] <= 1.0
    assert ros['velocity_jump_mps']['max'] <= 3.0       # the bound at a handover
    # every received path asks for no more than the drones' acceleration limit
    assert 0.0 < ros['path_accel_mps2_max'] <= ros['max_accel_mps2'] * (1.0 + 1e-4)
    assert ros['min_separation_m'] >= 10.0
