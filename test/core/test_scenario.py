"""Tests of the scenario loader: valid files load, every broken file says what is wrong."""

import copy
import dataclasses
import math
import pathlib

from formation_planner_ros.core.model import (
    Bounds, Drone, PlannerConfig, RELAXATIONS, Scenario, STRIKE, Threat)
from formation_planner_ros.core.scenario import (
    dump_scenario, load_scenario, load_scenario_text, read_scenario_yaml, scenario_from_dict,
    scenario_to_dict, ScenarioError, validate_scenario)
from formation_planner_ros.tools.cli import main
from hypothesis import given, settings, strategies as st
import pytest
import yaml

REPO = pathlib.Path(__file__).resolve().parents[2]
SCENARIOS = REPO / 'config' / 'scenarios'

TABLE_1 = [  # the seed paper's Table 1: centre [m], radius [m]
    ((429.32, 1316.68), 122.62), ((948.22, 781.19), 121.13),
    ((781.02, 1288.78), 117.98), ((1184.42, 1292.42), 127.91),
    ((1548.32, 527.10), 137.13), ((1522.88, 1217.87), 121.22),
    ((949.46, 955.91), 121.47), ((688.57, 654.59), 106.24),
]
GOALS = [(1600, 1850), (1600, 1750), (1550, 1900), (1450, 1900)]


def valid_data():
    """Return a small valid scenario mapping (two drones, two threats)."""
    return {
        'name': 'test',
        'frame_id': 'map',
        'bounds': [[0, 0], [2000, 2000]],
        'horizon_s': 150.0,
        'min_separation_m': 10.0,
        'max_turn_rad': math.pi / 3,
        'max_path_length_m': 4500.0,
        'eta': 1.0,
        'drones': [
            {'id': 'uav1', 'start': [150, 100], 'goal': [1600, 1850]},
            {'id': 'uav2', 'start': [250, 100], 'goal': [1600, 1750]},
        ],
        'threats': [
            {'id': 't1', 'kind': 'strike', 'center': [429.32, 1316.68], 'radius': 122.62},
            {'id': 't2', 'kind': 'detection', 'center': [948.22, 781.19], 'radius': 121.13},
        ],
    }


def write(tmp_path, data, name='paper.yaml'):
    """Write ``data`` as YAML into ``tmp_path/name``; return the path."""
    path = tmp_path / name
    text = data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False)
    path.write_text(text, encoding='utf-8')
    return path


def error_of(path):
    """Return the message of the ScenarioError that loading ``path`` raises."""
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    return str(info.value)


# --------------------------------------------------------------------------- valid input


@pytest.mark.parametrize('number', [1, 2])
def test_paper_scenarios_match_the_paper(number):
    s = load_scenario(SCENARIOS / f'paper_scenario{number}.yaml')
    assert s.bounds == Bounds(0.0, 0.0, 2000.0, 2000.0)
    assert s.horizon_s == 150.0
    assert s.min_separation_m == 10.0
    assert s.max_turn_rad == pytest.approx(math.pi / 3, abs=1e-15)
    assert s.max_path_length_m == 4500.0
    assert [(t.center, t.radius) for t in s.threats] == TABLE_1
    assert all(t.kind == STRIKE for t in s.threats)
    assert [d.goal for d in s.drones] == GOALS
    starts = {1: [(150, 100), (250, 100), (100, 150), (100, 250)],
              2: [(600, 500), (750, 800), (300, 1250), (1150, 250)]}[number]
    assert [d.start for d in s.drones] == starts
    assert [d.id for d in s.drones] == ['uav1', 'uav2', 'uav3', 'uav4']


@pytest.mark.parametrize('path', sorted(SCENARIOS.glob('*.yaml')), ids=lambda p: p.name)
def test_every_shipped_scenario_loads_and_round_trips(path):
    s = load_scenario(path)
    assert scenario_from_dict(scenario_to_dict(s)) == s
    assert load_scenario_text(dump_scenario(s)) == s


def test_optional_keys_take_the_model_defaults(tmp_path):
    data = valid_data()
    for key in ('frame_id', 'bounds', 'max_path_length_m', 'eta', 'threats'):
        del data[key]
    s = load_scenario(write(tmp_path, data))
    assert (s.frame_id, s.bounds, s.max_path_length_m, s.eta, s.threats) == (
        'map', None, None, 1.0, ())
    assert s.planner == PlannerConfig()
    assert s.drones[0] == Drone('uav1', (150.0, 100.0), (1600.0, 1850.0), None)


def test_planner_settings_and_headings_are_read(tmp_path):
    data = valid_data()
    data['drones'][0]['heading_rad'] = 0.5
    data['threats'][0]['appear_s'] = 12.5
    data['planner'] = {'method': 'paper', 'step_range': [0.2, 0.4], 'max_nodes': 30,
                       'safety_margin_m': 2.0, 'weights': [1.0, 2.0], 'check_dt_s': 0.05,
                       'max_speed_ratio': 1.5}
    s = load_scenario(write(tmp_path, data))
    assert s.drones[0].heading_rad == 0.5
    assert s.threats[0].appear_s == 12.5
    assert s.planner == PlannerConfig(method='paper', step_range=(0.2, 0.4), max_nodes=30,
                                      safety_margin_m=2.0, weights=(1.0, 2.0),
                                      check_dt_s=0.05, max_speed_ratio=1.5)
    assert scenario_from_dict(scenario_to_dict(s)) == s


def test_exponent_without_dot_is_a_number(tmp_path):
    text = yaml.safe_dump(valid_data(), sort_keys=False).replace(
        'max_path_length_m: 4500.0', 'max_path_length_m: 45e2')
    assert load_scenario(write(tmp_path, text)).max_path_length_m == 4500.0


def test_integer_threat_ids_become_text(tmp_path):
    data = valid_data()
    data['threats'][0]['id'] = 7
    assert load_scenario(write(tmp_path, data)).threats[0].id == '7'


def test_round_trip_of_a_built_scenario():
    s = Scenario(name='built', drones=(Drone('a', (0.0, 0.0), (100.0, 0.0), 0.25),),
                 threats=(Threat('k', 'detection', (50.0, 30.0), 10.0, 3.0),),
                 bounds=Bounds(-10.0, -10.0, 200.0, 200.0), max_path_length_m=None, eta=0.3,
                 planner=PlannerConfig(max_nodes=9))
    assert scenario_from_dict(scenario_to_dict(s)) == s


# --------------------------------------------------------------------------- bad input


def _set(path, value):
    """Return a mutation that sets the field at ``path`` (a key tuple) to ``value``."""
    def mutate(data):
        target = data
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
    return mutate


def _delete(path):
    """Return a mutation that deletes the field at ``path``."""
    def mutate(data):
        target = data
        for key in path[:-1]:
            target = target[key]
        del target[path[-1]]
    return mutate


def _rename(path, new):
    """Return a mutation that renames the key at ``path`` to ``new``."""
    def mutate(data):
        target = data
        for key in path[:-1]:
            target = target[key]
        target[new] = target.pop(path[-1])
    return mutate


def _dup_drone(data):
    """Give the second drone the first drone's id."""
    data['drones'][1]['id'] = 'uav1'


def _dup_threat(data):
    """Give the second threat the first threat's id."""
    data['threats'][1]['id'] = 't1'


BAD_CASES = [
    # (case id, mutation, field path, words of the problem)
    ('missing-key', _delete(('horizon_s',)), 'horizon_s:', ['missing required key']),
    ('missing-drone-goal', _delete(('drones', 1, 'goal')), 'drones[1].goal:',
     ['missing required key']),
    ('unknown-key', _rename(('horizon_s',), 'horizon'), 'horizon:',
     ['unknown key', "did you mean 'horizon_s'"]),
    ('unknown-drone-key', _rename(('drones', 0, 'goal'), 'goall'), 'drones[0].goall:',
     ['unknown key', "did you mean 'goal'"]),
    ('unknown-key-no-hint', _set(('colour',), 'red'), 'colour:',
     ['unknown key', 'allowed: name']),
    ('bool-is-not-a-number', _set(('horizon_s',), True), 'horizon_s:',
     ['must be a number', 'boolean True']),
    ('text-is-not-a-number', _set(('threats', 0, 'radius'), '120 m'), 'threats[0].radius:',
     ['must be a number', "'120 m'"]),
    ('null-is-not-a-number', _set(('min_separation_m',), None), 'min_separation_m:',
     ['must be a number']),
    ('point-length', _set(('drones', 0, 'start'), [1, 2, 3]), 'drones[0].start:',
     ['must be [x, y]']),
    ('point-element', _set(('drones', 0, 'start'), [1, 'a']), 'drones[0].start[1]:',
     ['must be a number']),
    ('nan', _set(('threats', 1, 'center'), [float('nan'), 5]), 'threats[1].center[0]:',
     ['finite', 'nan']),
    ('inf', _set(('horizon_s',), float('inf')), 'horizon_s:', ['finite', 'inf']),
    ('radius-negative', _set(('threats', 1, 'radius'), -5), 'threats[1].radius:',
     ['must be > 0', 'got -5']),
    ('radius-zero', _set(('threats', 0, 'radius'), 0), 'threats[0].radius:',
     ['must be > 0', 'got 0']),
    ('duplicate-drone-id', _dup_drone, 'drones[1].id:', ['duplicate drone id', "'uav1'"]),
    ('duplicate-threat-id', _dup_threat, 'threats[1].id:', ['duplicate threat id', "'t1'"]),
    ('unknown-kind', _set(('threats', 0, 'kind'), 'strik'), 'threats[0].kind:',
     ['unknown threat kind', "'strik'", "did you mean 'strike'", 'strike, detection']),
    ('start-in-strike-zone', _set(('drones', 1, 'start'), [430, 1300]), 'drones[1].start:',
     ['inside strike zone', "'t1'"]),
    ('goal-in-strike-zone', _set(('drones', 0, 'goal'), [429, 1316]), 'drones[0].goal:',
     ['inside strike zone', "'t1'"]),
    ('start-outside-bounds', _set(('drones', 0, 'start'), [-5, 100]), 'drones[0].start:',
     ['outside the bounds']),
    ('goal-outside-bounds', _set(('drones', 1, 'goal'), [1600, 2100]), 'drones[1].goal:',
     ['outside the bounds']),
    ('starts-too-close', _set(('drones', 1, 'start'), [155, 100]), 'drones[1].start:',
     ['closer than min_separation_m', 'uav1 and uav2', '5.00 m apart']),
    ('goals-too-close', _set(('drones', 1, 'goal'), [1600, 1845]), 'drones[1].goal:',
     ['closer than min_separation_m', 'uav1 and uav2', 'goals']),
    ('horizon-zero', _set(('horizon_s',), 0), 'horizon_s:', ['must be > 0', 'got 0']),
    ('horizon-weeks', _set(('horizon_s',), 2e6), 'horizon_s:', ['at most 1e+06 s', 'got 2e+06']),
    ('threat-radius-absurd', _set(('threats', 0, 'radius'), 1e308), 'threats[0].radius:',
     ['at most 1e+07 m', 'got 1e+308']),
    ('threat-far', _set(('threats', 0, 'center'), [2e7, 0]), 'threats[0].center:',
     ['within 1e+07 m of the origin']),
    ('speed-absurd', _set(('max_speed_mps',), 1e300), 'max_speed_mps:',
     ['at most 1000 m/s', 'got 1e+300']),
    ('accel-absurd', _set(('max_accel_mps2',), 5e3), 'max_accel_mps2:',
     ['at most 1000 m/s^2', 'got 5000']),
    ('d-min-negative', _set(('min_separation_m',), -1), 'min_separation_m:',
     ['must be > 0', 'got -1']),
    ('turn-zero', _set(('max_turn_rad',), 0), 'max_turn_rad:', ['(0, pi]', 'got 0']),
    ('turn-over-pi', _set(('max_turn_rad',), 3.5), 'max_turn_rad:', ['(0, pi]', 'got 3.5']),
    ('eta-over-one', _set(('eta',), 1.5), 'eta:', ['[0, 1]', 'got 1.5']),
    ('eta-negative', _set(('eta',), -0.1), 'eta:', ['[0, 1]', 'got -0.1']),
    ('l-max-zero', _set(('max_path_length_m',), 0), 'max_path_length_m:', ['must be > 0']),
    ('no-drones', _set(('drones',), []), 'drones:', ['at least one drone']),
    ('drones-not-a-list', _set(('drones',), {'id': 'uav1'}), 'drones:', ['must be a list']),
    ('drone-not-a-mapping', _set(('drones', 0), 'uav1'), 'drones[0]:', ['must be a mapping']),
    ('drone-id-not-a-topic-name', _set(('drones', 0, 'id'), 'uav-1'), 'drones[0].id:',
     ['letters, digits and underscores', "'uav-1'"]),
    ('bounds-shape', _set(('bounds',), [0, 0, 2000, 2000]), 'bounds:',
     ['[[x_min, y_min], [x_max, y_max]]']),
    ('bounds-empty', _set(('bounds',), [[0, 0], [0, 2000]]), 'bounds:',
     ['x_min must be < x_max']),
    ('appear-negative', _set(('threats', 0, 'appear_s'), -1), 'threats[0].appear_s:',
     ['must be >= 0']),
    ('heading-inf', _set(('drones', 0, 'heading_rad'), float('-inf')),
     'drones[0].heading_rad:', ['finite']),
    ('name-empty', _set(('name',), ''), 'name:', ['must not be empty']),
    ('method', _set(('planner',), {'method': 'cvx'}), 'planner.method:',
     ['unknown method', "'cvx'", 'guided, paper']),
    ('step-range-order', _set(('planner',), {'step_range': [0.5, 0.3]}), 'planner.step_range:',
     ['0 < low <= high < 1', '[0.5, 0.3]']),
    ('step-range-one', _set(('planner',), {'step_range': [0.3, 1.0]}), 'planner.step_range:',
     ['0 < low <= high < 1']),
    ('check-dt', _set(('planner',), {'check_dt_s': 0.5}), 'planner.check_dt_s:',
     ['(0, 0.1]', 'got 0.5']),
    ('max-nodes-fraction', _set(('planner',), {'max_nodes': 2.5}), 'planner.max_nodes:',
     ['must be an integer']),
    ('max-nodes-zero', _set(('planner',), {'max_nodes': 0}), 'planner.max_nodes:',
     ['must be >= 1']),
    ('weights-count', _set(('planner',), {'weights': [1.0]}), 'planner.weights:',
     ['one weight per drone (2)', 'got 1']),
    ('weight-zero', _set(('planner',), {'weights': [1.0, 0.0]}), 'planner.weights[1]:',
     ['must be > 0']),
    ('margin-negative', _set(('planner',), {'safety_margin_m': -1}),
     'planner.safety_margin_m:', ['must be >= 0']),
    ('speed-ratio', _set(('planner',), {'max_speed_ratio': 0.5}), 'planner.max_speed_ratio:',
     ['must be >= 1']),
    ('planner-unknown-key', _set(('planner',), {'metod': 'paper'}), 'planner.metod:',
     ["did you mean 'method'"]),
]


@pytest.mark.parametrize('mutate,field,words', [c[1:] for c in BAD_CASES],
                         ids=[c[0] for c in BAD_CASES])
def test_bad_input_names_file_field_and_problem(tmp_path, mutate, field, words):
    data = copy.deepcopy(valid_data())
    mutate(data)
    message = error_of(write(tmp_path, data))
    assert message.startswith(f'{tmp_path / "paper.yaml"}: {field} '), message
    for word in words:
        assert word in message, message
    assert '\n' not in message


@pytest.mark.parametrize('mutate,field,words', [c[1:] for c in BAD_CASES[::7]],
                         ids=[c[0] for c in BAD_CASES[::7]])
def test_cli_exits_2_with_the_message_on_stderr(tmp_path, capsys, mutate, field, words):
    data = copy.deepcopy(valid_data())
    mutate(data)
    path = write(tmp_path, data)
    code = main(['plan', str(path), '--out', str(tmp_path / 'plan.json')])
    out, err = capsys.readouterr()
    assert code == 2
    assert f'{path}: {field}' in err
    assert all(word in err for word in words), err
    assert 'Traceback' not in err + out
    assert not (tmp_path / 'plan.json').exists()


YAML_CASES = [
    ('syntax', 'name: x\ndrones: [\n  {id: a\n', ['YAML syntax error', 'line ']),
    ('tab-indent', 'name: x\n\thorizon_s: 1\n', ['YAML syntax error', 'line 2']),
    ('duplicate-key', 'name: x\nhorizon_s: 1\nname: y\n',
     ['duplicate key', "'name'", 'line 3', 'first given on line 1']),
    ('top-level-list', '- a\n- b\n', ['the top level must be a mapping', 'list']),
    ('top-level-text', 'hello\n', ['the top level must be a mapping', "'hello'"]),
    ('empty', '', ['the file is empty']),
    ('octal', 'name: x\nmin_separation_m: 010\n', ['line 2', "'010' is read as an octal"]),
    ('base-60-float', 'name: x\nhorizon_s: 1:30.0\n', ['line 2', "'1:30.0' is read as a base-60"]),
    ('base-60', 'name: x\nhorizon_s: 1:30\n', ['line 2', "'1:30' is read as an octal or base-60"]),
    ('nested-deep', 'name: ' + '[' * 5000 + '\n', ['YAML nested too deeply']),
]


@pytest.mark.parametrize('text,words', [c[1:] for c in YAML_CASES],
                         ids=[c[0] for c in YAML_CASES])
def test_broken_yaml_names_file_and_line(tmp_path, text, words):
    path = write(tmp_path, text)
    message = error_of(path)
    assert message.startswith(f'{path}: '), message
    for word in words:
        assert word in message, message


def test_a_file_too_long_to_be_a_scenario_is_refused_unread(tmp_path, monkeypatch):
    monkeypatch.setattr('formation_planner_ros.core.scenario.MAX_SCENARIO_CHARS', 100)
    path = write(tmp_path, 'name: x\n' + '#' * 200 + '\n')
    assert error_of(path) == f'{path}: cannot read scenario: longer than 100 characters'


def test_missing_file_is_a_clear_error(tmp_path):
    message = error_of(tmp_path / 'nope.yaml')
    assert message == f'{tmp_path / "nope.yaml"}: cannot read scenario: no such file'


def test_directory_is_a_clear_error(tmp_path):
    assert 'is a directory' in error_of(tmp_path)


def test_scenario_error_is_a_value_error():
    assert issubclass(ScenarioError, ValueError)


# --------------------------------------------------------------------------- built scenarios


def _built():
    """Return a valid scenario built in code."""
    return scenario_from_dict(valid_data())


@pytest.mark.parametrize('change,field,word', [
    (lambda s: dataclasses.replace(s, horizon_s=float('nan')), 'horizon_s:', 'finite'),
    (lambda s: dataclasses.replace(s, drones=()), 'drones:', 'at least one drone'),
    (lambda s: dataclasses.replace(s, drones=s.drones + (s.drones[0],)), 'drones[2].id:',
     'duplicate drone id'),
    (lambda s: dataclasses.replace(s, threats=(Threat('x', 'radar', (1.0, 1.0), 5.0),)),
     'threats[0].kind:', 'unknown threat kind'),
    (lambda s: dataclasses.replace(s, threats=(Threat('x', 'strike', (150.0, 100.0), 5.0),)),
     'drones[0].start:', 'inside strike zone'),
    (lambda s: dataclasses.replace(s, planner=PlannerConfig(method='x')), 'planner.method:',
     'unknown method'),
])
def test_validate_scenario_checks_built_scenarios(change, field, word):
    with pytest.raises(ScenarioError) as info:
        validate_scenario(change(_built()), source='<parameters>')
    assert str(info.value).startswith(f'<parameters>: {field} ')
    assert word in str(info.value)


def test_validate_scenario_accepts_a_valid_scenario():
    validate_scenario(_built())  # does not raise


def test_scenario_from_dict_names_its_source():
    data = valid_data()
    data['eta'] = 2.0
    with pytest.raises(ScenarioError, match=r'^ros params: eta: must be in \[0, 1\], got 2$'):
        scenario_from_dict(data, source='ros params')


# --------------------------------------------------------------------------- round trip


def _planner_fields(draw, n):
    """Draw a value for every field of PlannerConfig (the keys of the ``planner:`` mapping)."""
    return {
        'method': draw(st.sampled_from(('guided', 'paper'))),
        'step_range': tuple(sorted((draw(st.floats(0.05, 0.9)), draw(st.floats(0.05, 0.9))))),
        'max_nodes': draw(st.integers(1, 200)),
        'safety_margin_m': draw(st.floats(0.0, 30.0)),
        'weights': draw(st.none() | st.just(tuple(float(i + 1) for i in range(n)))),
        'check_dt_s': draw(st.floats(0.01, 0.1)),
        'max_speed_ratio': draw(st.floats(1.0, 5.0)),
        'attempts': draw(st.integers(1, 10)),
        'relax': tuple(draw(st.permutations(RELAXATIONS))[:draw(st.integers(0, 4))]),
    }


def _scenario_fields(draw, n):
    """Draw a value for every field of Scenario but drones, threats and planner."""
    top = draw(st.floats(1.0, 80.0))
    return {
        'name': draw(st.text('abc-_ 1', min_size=1).filter(str.strip)),
        'horizon_s': draw(st.floats(1.0, 1e4)),
        'min_separation_m': draw(st.floats(0.1, 25.0)),
        'max_turn_rad': draw(st.floats(0.01, math.pi)),
        'frame_id': draw(st.sampled_from(('map', 'odom', 'world_enu'))),
        'bounds': draw(st.none() | st.just(Bounds(0.0, 0.0, 2100.0, 2100.0))),
        'max_path_length_m': draw(st.none() | st.floats(1.0, 1e5)),
        'eta': draw(st.floats(0.0, 1.0)),
        'max_speed_mps': top,
        'max_accel_mps2': draw(st.floats(0.1, 30.0)),
        'min_speed_mps': draw(st.just(0.0) | st.floats(0.0, 0.9 * top)),
    }


@st.composite
def scenarios(draw):
    """Draw a valid scenario, every field drawn: drones on a grid (apart), threats away."""
    n = draw(st.integers(1, 5))
    drones = tuple(
        Drone(f'uav{i}', (100.0 + 30.0 * i, draw(st.floats(0.0, 300.0))),
              (1700.0 + 30.0 * i, draw(st.floats(1700.0, 2000.0))),
              draw(st.none() | st.floats(-math.pi, math.pi)))
        for i in range(n))
    threats = []
    for k in range(draw(st.integers(0, 6))):
        appear = draw(st.floats(0.0, 100.0))
        threats.append(Threat(
            f't{k}', draw(st.sampled_from(('strike', 'detection'))),
            (draw(st.floats(500.0, 1500.0)), draw(st.floats(500.0, 1500.0))),
            draw(st.floats(1.0, 150.0)), appear,
            draw(st.none() | st.floats(appear + 0.5, appear + 500.0))))
    return Scenario(drones=drones, threats=tuple(threats),
                    planner=PlannerConfig(**_planner_fields(draw, n)),
                    **_scenario_fields(draw, n))


def test_the_round_trip_strategy_draws_every_field():
    """A field added to PlannerConfig or Scenario must be drawn by the property test too."""
    class Draw:

        def __call__(self, strategy):
            return strategy.example()

    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        planner = _planner_fields(Draw(), 2)
        top = _scenario_fields(Draw(), 2)
    assert set(planner) == {f.name for f in dataclasses.fields(PlannerConfig)}
    assert set(top) | {'drones', 'threats', 'planner'} == {
        f.name for f in dataclasses.fields(Scenario)}


def test_a_dumped_paper_mode_scenario_loads_again():
    """The bug: monte_carlo_scenario(method='paper') dumps planner.attempts, which must load."""
    s = Scenario(name='mc', drones=(Drone('a', (0.0, 0.0), (100.0, 100.0)),),
                 planner=PlannerConfig(method='paper', attempts=1))
    assert load_scenario_text(dump_scenario(s)) == s


@settings(max_examples=60, deadline=None)
@given(scenarios())
def test_dump_then_load_gives_the_same_scenario(s):
    validate_scenario(s)
    assert scenario_from_dict(scenario_to_dict(s)) == s
    assert load_scenario_text(dump_scenario(s)) == s


def test_read_scenario_yaml_returns_the_raw_mapping(tmp_path):
    data = valid_data()
    data['threats'][0]['vanish_s'] = 30.0
    raw = read_scenario_yaml(write(tmp_path, data))
    assert raw['threats'][0]['vanish_s'] == 30.0
    message = error_of(write(tmp_path, data))
    assert 'threats[0].vanish_s: unknown key' in message
    with pytest.raises(ScenarioError, match='duplicate key'):
        read_scenario_yaml(write(tmp_path, 'a: 1\na: 2\n'))


def test_disappear_s_is_read_and_must_follow_appear_s(tmp_path):
    data = valid_data()
    data['threats'][0]['appear_s'] = 10.0
    data['threats'][0]['disappear_s'] = 30.0
    scenario = load_scenario(write(tmp_path, data))
    assert (scenario.threats[0].appear_s, scenario.threats[0].disappear_s) == (10.0, 30.0)
    assert load_scenario_text(dump_scenario(scenario)) == scenario
    data['threats'][0]['disappear_s'] = 5.0
    message = error_of(write(tmp_path, data))
    assert 'threats[0].disappear_s: must be later than appear_s' in message
