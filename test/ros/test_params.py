"""Tests of the replanner's parameter table, validation and scenario building."""

import dataclasses
import math

from formation_planner_ros.core.model import METHOD_PAPER, STRIKE, Threat
from formation_planner_ros.evaluation.package_files import (
    formation_params_file, params_file_section)
from formation_planner_ros.evaluation.ros_harness import params_file_args
from formation_planner_ros.evaluation.scenarios import paper_scenario
from formation_planner_ros.ros import mock_formation, path_echo, threat_publisher
from formation_planner_ros.ros.parameter_table import markdown_table
from formation_planner_ros.ros.params import (
    PARAMETER_NAMES, parameter_table_markdown, ParameterError, PARAMETERS, ReplannerSettings,
    scenario_from_settings, settings_from_values)
from formation_planner_ros.ros.replanner import Replanner
import pytest


def _defaults():
    return {spec.name: spec.default for spec in PARAMETERS}


def _scenario1():
    values = params_file_section(formation_params_file(), 'replanner')
    return {**_defaults(), **values}


def test_every_parameter_has_a_description_and_the_yaml_sets_only_known_ones():
    for spec in PARAMETERS:
        assert spec.descriptor().description, spec.name
    values = params_file_section(formation_params_file(), 'replanner')
    assert set(values) <= set(PARAMETER_NAMES)


def test_scenario1_parameters_build_the_paper_scenario():
    settings = settings_from_values(_scenario1())
    threats = [Threat('strike/1', STRIKE, (948.22, 781.19), 121.13)]
    starts = {d: settings.start_of(d) for d in settings.drones}
    goals = {d: settings.goal_of(d) for d in settings.drones}
    scenario = scenario_from_settings(settings, starts, goals, threats)
    assert [d.id for d in scenario.drones] == ['uav1', 'uav2', 'uav3', 'uav4']
    assert scenario.drones[0].start == (150.0, 100.0)
    assert scenario.drones[3].goal == (1450.0, 1900.0)
    assert scenario.min_separation_m == 10.0
    assert scenario.max_turn_rad == pytest.approx(math.pi / 3)
    assert scenario.max_path_length_m == 4500.0
    assert scenario.bounds.x_max == 2000.0 and scenario.bounds.y_min == 0.0
    assert scenario.threats == tuple(threats)
    assert scenario.planner.method == 'guided' and scenario.planner.safety_margin_m == 5.0


def test_zero_path_length_means_no_limit_and_empty_bounds_none():
    values = {**_scenario1(), 'max_path_length_m': 0.0, 'bounds': [], 'method': METHOD_PAPER}
    settings = settings_from_values(values)
    assert settings.max_path_length_m is None and settings.bounds is None
    assert settings.method == METHOD_PAPER


def test_missing_starts_and_goals_are_allowed():
    settings = settings_from_values({**_scenario1(), 'starts': None, 'goals': []})
    assert settings.start_of('uav2') is None and settings.goal_of('uav2') is None


@pytest.mark.parametrize('changes, words', [
    ({'drones': []}, 'drones is empty'),
    ({'drones': ['uav1', 'uav1', 'a', 'b']}, 'duplicate'),
    ({'drones': ['uav 1', 'b', 'c', 'd']}, "'uav 1' is not a valid topic name"),
    ({'starts': [1.0, 2.0, 3.0]}, 'starts has 3 numbers'),
    ({'goals': [math.nan] * 8}, 'goals: uav1: goal (nan, nan) is not a finite point'),
    ({'frame_id': ''}, 'frame_id'),
    ({'horizon_s': 0.0}, 'horizon_s=0.0 must be in (0.0'),
    ({'min_separation_m': -1.0}, 'min_separation_m=-1.0'),
    ({'max_turn_rad': 4.0}, 'max_turn_rad=4.0'),
    ({'eta': 1.5}, 'eta=1.5'),
    ({'path_dt': math.inf}, 'path_dt=inf must be a finite number'),
    ({'seed': -2}, 'seed=-2'),
    ({'method': 'astar'}, "method='astar' is unknown"),
    ({'bounds': [0.0, 0.0, 1.0]}, 'bounds=[0.0, 0.0, 1.0] must be 4'),
    ({'bounds': [0.0, 5.0, 10.0, 5.0]}, 'ymin < ymax'),
])
def test_bad_values_are_refused_with_the_reason(changes, words):
    with pytest.raises(ParameterError) as info:
        settings_from_values({**_scenario1(), **changes})
    assert words in str(info.value)


def test_all_problems_are_named_at_once():
    with pytest.raises(ParameterError) as info:
        settings_from_values({**_scenario1(), 'eta': 2.0, 'method': 'x'})
    assert 'eta=2.0' in str(info.value) and "method='x'" in str(info.value)


def test_settings_have_one_field_per_row_of_the_table_in_its_order():
    assert tuple(f.name for f in dataclasses.fields(ReplannerSettings)) == PARAMETER_NAMES


@pytest.mark.parametrize('spec', [s for s in PARAMETERS if s.low is not None],
                         ids=lambda s: s.name)
def test_descriptor_and_validation_agree_on_the_range(spec):
    descriptor = spec.descriptor()
    ranges = descriptor.floating_point_range or descriptor.integer_range
    assert (ranges[0].from_value, ranges[0].to_value) == (spec.low, spec.high)
    assert spec.range_text in descriptor.description
    values = _scenario1()
    for value, ok in ((spec.low, not spec.low_open), (spec.high, True)):
        assert (spec.problem(value) is None) == ok, (spec.name, value)
    below = spec.low - (1 if isinstance(spec.low, int) else 1e-9 + abs(spec.low) * 1e-9)
    with pytest.raises(ParameterError, match=spec.name):
        settings_from_values({**values, spec.name: below})


def _declared(node_class, ros_context, **kwargs):
    node = node_class(context=ros_context, **kwargs)
    try:
        return set(node.get_parameters_by_prefix('')) - {'use_sim_time',
                                                         'start_type_description_service'}
    finally:
        node.destroy_node()


def test_the_markdown_table_lists_every_parameter_the_node_declares(ros_context):
    declared = _declared(Replanner, ros_context, cli_args=params_file_args())
    rows = parameter_table_markdown().splitlines()[2:]
    listed = [row.split('|')[1].strip().strip('`') for row in rows]
    assert sorted(listed) == sorted(declared) == sorted(PARAMETER_NAMES)
    horizon = next(row for row in rows if row.startswith('| `horizon_s` '))
    assert horizon.split('|')[2:5] == [' `150` ', ' s ', ' (0, 1e+06] ']


@pytest.mark.parametrize('module', [mock_formation, threat_publisher, path_echo],
                         ids=lambda m: m.__name__.split('.')[-1])
def test_every_helper_node_declares_exactly_its_table(ros_context, module):
    node_class = {mock_formation: mock_formation.MockFormation,
                  threat_publisher: threat_publisher.ThreatPublisher,
                  path_echo: path_echo.PathEcho}[module]
    rows = markdown_table(module.PARAMETERS).splitlines()[2:]
    assert sorted(row.split('|')[1].strip().strip('`') for row in rows) == sorted(
        _declared(node_class, ros_context)) == sorted(s.name for s in module.PARAMETERS)
    for spec in module.PARAMETERS:
        assert spec.description and spec.descriptor().read_only == spec.read_only


def test_the_parameter_file_holds_paper_scenario_1():
    """config/formation.yaml repeats the scenario as ROS parameters: it must agree."""
    paper = paper_scenario(1)
    settings = settings_from_values(_scenario1())
    assert settings.drones == tuple(d.id for d in paper.drones)
    assert settings.starts == tuple(d.start for d in paper.drones)
    assert settings.goals == tuple(d.goal for d in paper.drones)
    assert (settings.horizon_s, settings.min_separation_m, settings.max_turn_rad,
            settings.max_path_length_m, settings.bounds) == (
        paper.horizon_s, paper.min_separation_m, paper.max_turn_rad,
        paper.max_path_length_m, paper.bounds)
    mock = params_file_section(formation_params_file(), 'mock_formation')
    assert mock['starts'] == [v for d in paper.drones for v in d.start]
