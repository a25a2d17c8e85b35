"""
Scenario YAML loader, validation and round-trip dump.

Every problem with a scenario raises one :class:`ScenarioError` whose message
names the source (file), the field path and the problem, for example::

    paper.yaml: threats[3].radius: must be > 0, got -5.0

List indices in field paths count from 0. Lengths are in metres [m], angles
in radians [rad], times in seconds [s].
"""

import dataclasses
import difflib
import math
import re
from typing import Any, Dict, List, Mapping, NoReturn, Optional, Tuple

from formation_planner_ros.core.model import (
    ACCEL_LIMIT_MPS2, Bounds, COORDINATE_LIMIT_M, Drone, MAX_FLIGHT_S, METHODS, PlannerConfig,
    RELAXATIONS, Scenario, SPEED_LIMIT_MPS, Threat, THREAT_KINDS)
from formation_planner_ros.core.placement import placement_problems
import yaml


class ScenarioError(ValueError):
    """A scenario that cannot be planned: the message names file, field and problem."""


_ID_PATTERN = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')

_TOP_REQUIRED = ('name', 'horizon_s', 'min_separation_m', 'max_turn_rad', 'drones')
_TOP_OPTIONAL = ('frame_id', 'bounds', 'max_path_length_m', 'eta', 'max_speed_mps',
                 'max_accel_mps2', 'min_speed_mps', 'threats', 'planner')
_TOP_NUMBERS = ('eta', 'max_speed_mps', 'max_accel_mps2', 'min_speed_mps')
_DRONE_REQUIRED = ('id', 'start', 'goal')
_DRONE_OPTIONAL = ('heading_rad',)
_THREAT_REQUIRED = ('id', 'kind', 'center', 'radius')
_THREAT_OPTIONAL = ('appear_s', 'disappear_s')
#: The planner's keys are the fields of PlannerConfig, in their order.
_PLANNER_KEYS = tuple(f.name for f in dataclasses.fields(PlannerConfig))
#: How a planner field that is not a plain number is described in messages.
_PLANNER_SHAPES = {
    'step_range': '[low, high] (two fractions of the distance to the goal)',
    'weights': 'a list of numbers (one weight per drone)',
    'relax': f'a list of what may be given up, from {list(RELAXATIONS)}',
}

# Largest check step the planner accepts [s] (the issue asks for <= 0.1 s).
MAX_CHECK_DT_S = 0.1


# --------------------------------------------------------------------------- YAML


#: A scenario file longer than this is refused unread (a device, a wrong file).
MAX_SCENARIO_CHARS = 16 * 1024 * 1024


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads ``1e3`` as a number and rejects duplicate keys."""


# YAML 1.1 (PyYAML) reads ``1e3`` as text; accept every float spelling.
_Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                |[-+]?\.(?:inf|Inf|INF)
                |\.(?:nan|NaN|NAN))$""", re.X),
    list('-+0123456789.'))


def _construct_int(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> int:
    """Return a YAML integer; refuse ``010`` and ``1:30``, which YAML 1.1 reads as 8 and 90."""
    text = str(loader.construct_scalar(node))
    digits = text.replace('_', '').lstrip('+-')
    if ':' in digits or (len(digits) > 1 and digits[0] == '0' and digits[1].isdigit()):
        raise yaml.constructor.ConstructorError(
            None, None, f'{text!r} is read as an octal or base-60 number by YAML 1.1: write '
            f'it without leading zeros or colons', node.start_mark)
    return yaml.constructor.SafeConstructor.construct_yaml_int(loader, node)


def _construct_float(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> float:
    """Return a YAML float; refuse ``1:30.0``, which YAML 1.1 reads as 90.0."""
    text = str(loader.construct_scalar(node))
    if ':' in text:
        raise yaml.constructor.ConstructorError(
            None, None, f'{text!r} is read as a base-60 number by YAML 1.1: write it in '
            f'decimal', node.start_mark)
    return yaml.constructor.SafeConstructor.construct_yaml_float(loader, node)


_Loader.add_constructor('tag:yaml.org,2002:int', _construct_int)
_Loader.add_constructor('tag:yaml.org,2002:float', _construct_float)


class _DuplicateKey(yaml.MarkedYAMLError):
    """A mapping that names the same key twice."""


def _construct_mapping(loader, node, deep=False):
    """Return the mapping of ``node``, refusing a key given twice."""
    loader.flatten_mapping(node)
    seen = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            hash(key)
        except TypeError:
            continue  # the base constructor reports unhashable keys
        if key in seen:
            raise _DuplicateKey(
                'while constructing a mapping', node.start_mark,
                f'duplicate key {key!r} (first given on line {seen[key] + 1})',
                key_node.start_mark)
        seen[key] = key_node.start_mark.line
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _parse_yaml(text: str, source: str) -> Any:
    """Return the parsed YAML document ``text``; syntax errors name the line."""
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f'line {mark.line + 1}, column {mark.column + 1}' if mark else 'somewhere'
        problem = exc.problem or exc.context or 'invalid YAML'
        raise ScenarioError(f'{source}: {where}: YAML syntax error: {problem}') from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f'{source}: YAML syntax error: {exc}') from None
    except RecursionError:
        raise ScenarioError(f'{source}: YAML nested too deeply') from None


# --------------------------------------------------------------------------- public API


def load_scenario(path) -> Scenario:
    """
    Load and validate the scenario YAML file at ``path``; return the Scenario.

    Raises :class:`ScenarioError` naming the file, the field and the problem.
    """
    return scenario_from_dict(read_scenario_yaml(path), source=str(path))


def read_scenario_yaml(path) -> Any:
    """
    Return the parsed YAML document of the file at ``path``, not yet validated.

    For tools that take extra keys out before :func:`scenario_from_dict`; it
    reads YAML as :func:`load_scenario` does (``1e3`` is a number, a key given
    twice is an error) and raises :class:`ScenarioError` naming the file.
    """
    source = str(path)
    try:
        with open(path, encoding='utf-8') as stream:
            text = stream.read(MAX_SCENARIO_CHARS + 1)
    except FileNotFoundError:
        raise ScenarioError(f'{source}: cannot read scenario: no such file') from None
    except IsADirectoryError:
        raise ScenarioError(f'{source}: cannot read scenario: is a directory') from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f'{source}: cannot read scenario: not UTF-8 text ({exc.reason} '
                            f'at byte {exc.start})') from None
    except OSError as exc:
        raise ScenarioError(f'{source}: cannot read scenario: {exc.strerror}') from None
    if len(text) > MAX_SCENARIO_CHARS:
        raise ScenarioError(f'{source}: cannot read scenario: longer than '
                            f'{MAX_SCENARIO_CHARS} characters')
    return _parse_yaml(text, source)


def load_scenario_text(text: str, source: str = '<text>') -> Scenario:
    """Parse and validate scenario YAML ``text``; return the Scenario."""
    return scenario_from_dict(_parse_yaml(text, source), source=source)


def scenario_from_dict(data, source='<dict>') -> Scenario:
    """
    Build and validate a Scenario from a parsed mapping ``data``.

    Raises :class:`ScenarioError` naming ``source``, the field and the problem.
    """
    scenario = _Parser(source).scenario(data)
    validate_scenario(scenario, source=source)
    return scenario


def validate_scenario(scenario: Scenario, source: str = '<scenario>') -> None:
    """
    Check an already-built Scenario; raise :class:`ScenarioError` on the first problem.

    These are the semantic checks of :func:`load_scenario` (ranges, finite
    numbers, unique ids, starts and goals outside strike zones and inside the
    bounds, separation of starts and of goals), for scenarios built in code,
    for example from ROS parameters and messages.
    """
    _Validator(source).scenario(scenario)


def scenario_to_dict(scenario: Scenario) -> Dict[str, Any]:
    """
    Return ``scenario`` as a plain mapping in the YAML format.

    ``scenario_from_dict(scenario_to_dict(s)) == s`` for every valid ``s``.
    """
    data: Dict[str, Any] = {
        'name': scenario.name,
        'frame_id': scenario.frame_id,
    }
    if scenario.bounds is not None:
        b = scenario.bounds
        data['bounds'] = [[b.x_min, b.y_min], [b.x_max, b.y_max]]
    data['horizon_s'] = scenario.horizon_s
    data['min_separation_m'] = scenario.min_separation_m
    data['max_turn_rad'] = scenario.max_turn_rad
    if scenario.max_path_length_m is not None:
        data['max_path_length_m'] = scenario.max_path_length_m
    data['eta'] = scenario.eta
    data['max_speed_mps'] = scenario.max_speed_mps
    data['max_accel_mps2'] = scenario.max_accel_mps2
    if scenario.min_speed_mps:
        data['min_speed_mps'] = scenario.min_speed_mps
    data['drones'] = [_drone_to_dict(d) for d in scenario.drones]
    data['threats'] = [_threat_to_dict(t) for t in scenario.threats]
    planner = _planner_to_dict(scenario.planner)
    if planner:
        data['planner'] = planner
    return data


def dump_scenario(scenario: Scenario) -> str:
    """Return ``scenario`` as YAML text that :func:`load_scenario_text` reads back."""
    return yaml.safe_dump(scenario_to_dict(scenario), sort_keys=False,
                          default_flow_style=None)


def write_scenario(scenario: Scenario, path) -> None:
    """Write ``scenario`` as a YAML file at ``path``."""
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(dump_scenario(scenario))


def _drone_to_dict(drone: Drone) -> Dict[str, Any]:
    """Return one drone as a mapping of the YAML format."""
    data: Dict[str, Any] = {'id': drone.id, 'start': list(drone.start),
                            'goal': list(drone.goal)}
    if drone.heading_rad is not None:
        data['heading_rad'] = drone.heading_rad
    return data


def _threat_to_dict(threat: Threat) -> Dict[str, Any]:
    """Return one threat as a mapping of the YAML format."""
    data = {'id': threat.id, 'kind': threat.kind, 'center': list(threat.center),
            'radius': threat.radius, 'appear_s': threat.appear_s}
    if threat.disappear_s is not None:
        data['disappear_s'] = threat.disappear_s
    return data


def _planner_to_dict(config: PlannerConfig) -> Dict[str, Any]:
    """Return the planner settings that differ from the defaults."""
    default = PlannerConfig()
    data = {}
    for f in dataclasses.fields(PlannerConfig):
        value = getattr(config, f.name)
        if value != getattr(default, f.name):
            data[f.name] = list(value) if isinstance(value, tuple) else value
    return data


# --------------------------------------------------------------------------- parsing


def _describe(value: Any) -> str:
    """Return a short description of ``value`` with its YAML type, for messages."""
    names = {bool: 'boolean', str: 'text', list: 'list', dict: 'mapping',
             type(None): 'nothing (null)', int: 'integer', float: 'number'}
    kind = names.get(type(value), type(value).__name__)
    if value is None:
        return kind
    shown = repr(value)
    if len(shown) > 40:
        shown = shown[:37] + '...'
    return f'{kind} {shown}'


def _join(path: str, key: str) -> str:
    """Return the field path ``path.key`` (``key`` alone at the top level)."""
    return f'{path}.{key}' if path else key


class _Parser:
    """Turns a parsed YAML document into model objects, checking keys and types."""

    def __init__(self, source: str):
        """Remember ``source`` (the file name) for the messages."""
        self.source = source

    def fail(self, path: str, problem: str) -> NoReturn:
        """Raise the ScenarioError for field ``path``."""
        where = f'{path}: ' if path else ''
        raise ScenarioError(f'{self.source}: {where}{problem}')

    def mapping(self, data: Any, path: str, required: Tuple[str, ...],
                optional: Tuple[str, ...]) -> Mapping[str, Any]:
        """Return ``data`` checked to be a mapping with exactly the allowed keys."""
        if not isinstance(data, dict):
            what = 'the top level must' if not path else 'must'
            if data is None and not path:
                self.fail(path, 'the file is empty: expected a mapping with keys '
                          + ', '.join(required))
            self.fail(path, f'{what} be a mapping (key: value), got {_describe(data)}')
        allowed = required + optional
        for key in data:
            if not isinstance(key, str):
                self.fail(path, f'keys must be text, got {_describe(key)}')
            if key not in allowed:
                close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
                hint = f"; did you mean '{close[0]}'?" if close else ''
                self.fail(_join(path, key),
                          f"unknown key{hint} (allowed: {', '.join(allowed)})")
        for key in required:
            if key not in data:
                self.fail(_join(path, key), 'missing required key')
        return data

    def number(self, value: Any, path: str) -> float:
        """Return ``value`` as a float; booleans, text and null are type errors."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(path, f'must be a number, got {_describe(value)}')
        try:
            return float(value)
        except OverflowError:
            self.fail(path, f'must be a finite number, got {_describe(value)}')

    def optional_number(self, value: Any, path: str) -> Optional[float]:
        """Return ``value`` as a float, or None when it is null."""
        return None if value is None else self.number(value, path)

    def integer(self, value: Any, path: str) -> int:
        """Return ``value`` as an int; floats with a fraction are type errors."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(path, f'must be an integer, got {_describe(value)}')
        if isinstance(value, float) and not value.is_integer():
            self.fail(path, f'must be an integer, got {_describe(value)}')
        return int(value)

    def text(self, value: Any, path: str) -> str:
        """Return ``value`` checked to be non-empty text."""
        if not isinstance(value, str):
            self.fail(path, f'must be text, got {_describe(value)}')
        if not value.strip():
            self.fail(path, 'must not be empty')
        return value

    def ident(self, value: Any, path: str) -> str:
        """Return an id: text, or an integer written as text."""
        if isinstance(value, int) and not isinstance(value, bool):
            return str(value)
        return self.text(value, path)

    def numbers(self, value: Any, path: str, count: Optional[int], what: str) -> List[float]:
        """Return ``value`` as a list of floats (exactly ``count`` when given)."""
        if not isinstance(value, list) or (count is not None and len(value) != count):
            self.fail(path, f'must be {what}, got {_describe(value)}')
        return [self.number(v, f'{path}[{i}]') for i, v in enumerate(value)]

    def point(self, value: Any, path: str) -> Tuple[float, float]:
        """Return ``value`` as an ``(x, y)`` tuple [m]."""
        x, y = self.numbers(value, path, 2, '[x, y] (two numbers, metres)')
        return (x, y)

    def items(self, value: Any, path: str) -> List[Any]:
        """Return ``value`` checked to be a list."""
        if not isinstance(value, list):
            self.fail(path, f'must be a list, got {_describe(value)}')
        return value

    def scenario(self, data: Any) -> Scenario:
        """Return the Scenario described by the top-level mapping ``data``."""
        data = self.mapping(data, '', _TOP_REQUIRED, _TOP_OPTIONAL)
        drones = tuple(self.drone(d, f'drones[{i}]')
                       for i, d in enumerate(self.items(data['drones'], 'drones')))
        threats_data = data.get('threats')
        threats = () if threats_data is None else tuple(
            self.threat(t, f'threats[{i}]')
            for i, t in enumerate(self.items(threats_data, 'threats')))
        kwargs: Dict[str, Any] = {
            'name': self.text(data['name'], 'name'),
            'drones': drones,
            'threats': threats,
            'horizon_s': self.number(data['horizon_s'], 'horizon_s'),
            'min_separation_m': self.number(data['min_separation_m'], 'min_separation_m'),
            'max_turn_rad': self.number(data['max_turn_rad'], 'max_turn_rad'),
            'bounds': self.bounds(data.get('bounds'), 'bounds'),
            'max_path_length_m': self.optional_number(data.get('max_path_length_m'),
                                                      'max_path_length_m'),
        }
        if 'frame_id' in data:
            kwargs['frame_id'] = self.text(data['frame_id'], 'frame_id')
        for key in _TOP_NUMBERS:
            if key in data:
                kwargs[key] = self.number(data[key], key)
        if data.get('planner') is not None:
            kwargs['planner'] = self.planner(data['planner'], 'planner')
        return Scenario(**kwargs)

    def drone(self, data: Any, path: str) -> Drone:
        """Return the Drone described by mapping ``data``."""
        data = self.mapping(data, path, _DRONE_REQUIRED, _DRONE_OPTIONAL)
        return Drone(id=self.ident(data['id'], _join(path, 'id')),
                     start=self.point(data['start'], _join(path, 'start')),
                     goal=self.point(data['goal'], _join(path, 'goal')),
                     heading_rad=self.optional_number(data.get('heading_rad'),
                                                      _join(path, 'heading_rad')))

    def threat(self, data: Any, path: str) -> Threat:
        """Return the Threat described by mapping ``data``."""
        data = self.mapping(data, path, _THREAT_REQUIRED, _THREAT_OPTIONAL)
        appear = data.get('appear_s')
        return Threat(id=self.ident(data['id'], _join(path, 'id')),
                      kind=self.text(data['kind'], _join(path, 'kind')),
                      center=self.point(data['center'], _join(path, 'center')),
                      radius=self.number(data['radius'], _join(path, 'radius')),
                      appear_s=0.0 if appear is None else self.number(
                          appear, _join(path, 'appear_s')),
                      disappear_s=self.optional_number(data.get('disappear_s'),
                                                       _join(path, 'disappear_s')))

    def bounds(self, value: Any, path: str) -> Optional[Bounds]:
        """Return the Bounds ``[[x_min, y_min], [x_max, y_max]]``, or None when null."""
        if value is None:
            return None
        what = '[[x_min, y_min], [x_max, y_max]] (metres)'
        if not isinstance(value, list) or len(value) != 2:
            self.fail(path, f'must be {what}, got {_describe(value)}')
        lo = self.numbers(value[0], f'{path}[0]', 2, '[x_min, y_min] (two numbers)')
        hi = self.numbers(value[1], f'{path}[1]', 2, '[x_max, y_max] (two numbers)')
        return Bounds(x_min=lo[0], y_min=lo[1], x_max=hi[0], y_max=hi[1])

    def planner(self, data: Any, path: str) -> PlannerConfig:
        """Return the PlannerConfig of the optional ``planner:`` mapping (keys = its fields)."""
        data = self.mapping(data, path, (), _PLANNER_KEYS)
        defaults = PlannerConfig()
        kwargs: Dict[str, Any] = {}
        for key, value in data.items():
            field_path = _join(path, key)
            default = getattr(defaults, key)
            if key == 'weights':
                kwargs[key] = None if value is None else tuple(self.numbers(
                    value, field_path, None, _PLANNER_SHAPES[key]))
            elif key == 'relax':
                kwargs[key] = tuple(self.text(v, f'{field_path}[{i}]')
                                    for i, v in enumerate(self.items(value, field_path)))
            elif isinstance(default, tuple):
                kwargs[key] = tuple(self.numbers(value, field_path, len(default),
                                                 _PLANNER_SHAPES[key]))
            elif isinstance(default, str):
                kwargs[key] = self.text(value, field_path)
            elif isinstance(default, int):
                kwargs[key] = self.integer(value, field_path)
            else:
                kwargs[key] = self.number(value, field_path)
        return PlannerConfig(**kwargs)


# --------------------------------------------------------------------------- validation


def _fmt(value: float) -> str:
    """Return ``value`` formatted compactly for messages."""
    return f'{value:.6g}'


class _Validator:
    """Semantic checks of a built Scenario; raises on the first problem found."""

    def __init__(self, source: str):
        """Remember ``source`` (the file name) for the messages."""
        self.source = source

    def fail(self, path: str, problem: str):
        """Raise the ScenarioError for field ``path``."""
        raise ScenarioError(f'{self.source}: {path}: {problem}')

    def finite(self, value: Any, path: str) -> float:
        """Return ``value`` as a float, failing unless it is a finite number."""
        if isinstance(value, bool):
            self.fail(path, f'must be a number, got {_describe(value)}')
        try:
            number = float(value)
        except (TypeError, ValueError):
            self.fail(path, f'must be a number, got {_describe(value)}')
        if not math.isfinite(number):
            self.fail(path, f'must be a finite number, got {value}')
        return number

    def positive(self, value: Any, path: str) -> float:
        """Return ``value``, failing unless it is finite and > 0."""
        number = self.finite(value, path)
        if number <= 0.0:
            self.fail(path, f'must be > 0, got {_fmt(number)}')
        return number

    def point(self, value: Any, path: str) -> Tuple[float, float]:
        """Return ``value`` as a finite ``(x, y)`` [m]."""
        try:
            x, y = value
        except (TypeError, ValueError):
            self.fail(path, f'must be [x, y] (two numbers, metres), got {value!r}')
        return (self.finite(x, f'{path}[0]'), self.finite(y, f'{path}[1]'))

    def ident(self, value: Any, path: str) -> str:
        """Return ``value`` checked to be a usable id."""
        if not isinstance(value, str) or not value.strip():
            self.fail(path, f'must be non-empty text, got {value!r}')
        return value

    def scenario(self, s: Scenario) -> None:
        """Check every field of ``s`` and the relations between them."""
        if not isinstance(s.name, str) or not s.name.strip():
            self.fail('name', f'must be non-empty text, got {s.name!r}')
        if not isinstance(s.frame_id, str) or not s.frame_id.strip():
            self.fail('frame_id', f'must be non-empty text, got {s.frame_id!r}')
        if self.positive(s.horizon_s, 'horizon_s') > MAX_FLIGHT_S:
            self.fail('horizon_s', f'must be at most {_fmt(MAX_FLIGHT_S)} s (the longest flight '
                      f'planned), got {_fmt(s.horizon_s)}')
        self.positive(s.min_separation_m, 'min_separation_m')
        turn = self.finite(s.max_turn_rad, 'max_turn_rad')
        if not 0.0 < turn <= math.pi:
            self.fail('max_turn_rad', f'must be in (0, pi], got {_fmt(turn)}')
        if s.max_path_length_m is not None:
            self.positive(s.max_path_length_m, 'max_path_length_m')
        eta = self.finite(s.eta, 'eta')
        if not 0.0 <= eta <= 1.0:
            self.fail('eta', f'must be in [0, 1], got {_fmt(eta)}')
        top = self.positive(s.max_speed_mps, 'max_speed_mps')
        accel = self.positive(s.max_accel_mps2, 'max_accel_mps2')
        if top > SPEED_LIMIT_MPS:
            self.fail('max_speed_mps', f'must be at most {_fmt(SPEED_LIMIT_MPS)} m/s, got '
                      f'{_fmt(top)}')
        if accel > ACCEL_LIMIT_MPS2:
            self.fail('max_accel_mps2', f'must be at most {_fmt(ACCEL_LIMIT_MPS2)} m/s^2, got '
                      f'{_fmt(accel)}')
        low = self.finite(s.min_speed_mps, 'min_speed_mps')
        if not 0.0 <= low < top:
            self.fail('min_speed_mps', f'must be >= 0 and below max_speed_mps ({_fmt(top)}), '
                      f'got {_fmt(low)}')
        if s.bounds is not None:
            self.bounds(s.bounds)
        self.drones(s)
        self.threats(s)
        self.planner(s.planner, len(s.drones))
        self.placement(s)

    def bounds(self, b: Bounds) -> None:
        """Check that the bounds are finite and not empty."""
        values = (b.x_min, b.y_min, b.x_max, b.y_max)
        paths = ('bounds[0][0]', 'bounds[0][1]', 'bounds[1][0]', 'bounds[1][1]')
        for value, path in zip(values, paths):
            self.finite(value, path)
        if not b.x_min < b.x_max:
            self.fail('bounds', f'x_min must be < x_max, got x_min {_fmt(b.x_min)}, '
                      f'x_max {_fmt(b.x_max)}')
        if not b.y_min < b.y_max:
            self.fail('bounds', f'y_min must be < y_max, got y_min {_fmt(b.y_min)}, '
                      f'y_max {_fmt(b.y_max)}')

    def drones(self, s: Scenario) -> None:
        """Check the drones: at least one, valid unique ids, finite poses."""
        if not s.drones:
            self.fail('drones', 'must list at least one drone, got an empty list')
        seen: Dict[str, int] = {}
        for i, d in enumerate(s.drones):
            path = f'drones[{i}]'
            drone_id = self.ident(d.id, f'{path}.id')
            if not _ID_PATTERN.match(drone_id):
                self.fail(f'{path}.id', 'must start with a letter and contain only letters, '
                          f'digits and underscores (it names ROS topics), got {drone_id!r}')
            if drone_id in seen:
                self.fail(f'{path}.id', f'duplicate drone id {drone_id!r} (also drones'
                          f'[{seen[drone_id]}])')
            seen[drone_id] = i
            self.point(d.start, f'{path}.start')
            self.point(d.goal, f'{path}.goal')
            if d.heading_rad is not None:
                self.finite(d.heading_rad, f'{path}.heading_rad')

    def threats(self, s: Scenario) -> None:
        """Check the threats: valid unique ids, known kinds, radius > 0."""
        seen: Dict[str, int] = {}
        for k, t in enumerate(s.threats):
            path = f'threats[{k}]'
            threat_id = self.ident(t.id, f'{path}.id')
            if threat_id in seen:
                self.fail(f'{path}.id', f'duplicate threat id {threat_id!r} (also threats'
                          f'[{seen[threat_id]}])')
            seen[threat_id] = k
            if t.kind not in THREAT_KINDS:
                close = difflib.get_close_matches(str(t.kind), THREAT_KINDS, n=1, cutoff=0.6)
                hint = f"; did you mean '{close[0]}'?" if close else ''
                self.fail(f'{path}.kind', f'unknown threat kind {t.kind!r}{hint} (allowed: '
                          f"{', '.join(THREAT_KINDS)})")
            x, y = self.point(t.center, f'{path}.center')
            if max(abs(x), abs(y)) > COORDINATE_LIMIT_M:
                self.fail(f'{path}.center', f'must be within {_fmt(COORDINATE_LIMIT_M)} m of the '
                          f'origin, got ({_fmt(x)}, {_fmt(y)})')
            if self.positive(t.radius, f'{path}.radius') > COORDINATE_LIMIT_M:
                self.fail(f'{path}.radius', f'must be at most {_fmt(COORDINATE_LIMIT_M)} m, got '
                          f'{_fmt(t.radius)}')
            appear = self.finite(t.appear_s, f'{path}.appear_s')
            if appear < 0.0:
                self.fail(f'{path}.appear_s', f'must be >= 0, got {_fmt(appear)}')
            if t.disappear_s is not None:
                gone = self.finite(t.disappear_s, f'{path}.disappear_s')
                if gone <= appear:
                    self.fail(f'{path}.disappear_s', f'must be later than appear_s '
                              f'({_fmt(appear)} s), got {_fmt(gone)}')

    def planner(self, p: PlannerConfig, n_drones: int) -> None:
        """Check the planner settings."""
        if p.method not in METHODS:
            self.fail('planner.method', f'unknown method {p.method!r} (allowed: '
                      f"{', '.join(METHODS)})")
        try:
            lo, hi = p.step_range
        except (TypeError, ValueError):
            self.fail('planner.step_range', f'must be [low, high], got {p.step_range!r}')
        lo = self.finite(lo, 'planner.step_range[0]')
        hi = self.finite(hi, 'planner.step_range[1]')
        if not 0.0 < lo <= hi < 1.0:
            self.fail('planner.step_range', 'must satisfy 0 < low <= high < 1, got '
                      f'[{_fmt(lo)}, {_fmt(hi)}]')
        if isinstance(p.max_nodes, bool) or not isinstance(p.max_nodes, int):
            self.fail('planner.max_nodes', f'must be an integer, got {p.max_nodes!r}')
        if p.max_nodes < 1:
            self.fail('planner.max_nodes', f'must be >= 1, got {p.max_nodes}')
        margin = self.finite(p.safety_margin_m, 'planner.safety_margin_m')
        if margin < 0.0:
            self.fail('planner.safety_margin_m', f'must be >= 0, got {_fmt(margin)}')
        dt = self.finite(p.check_dt_s, 'planner.check_dt_s')
        if not 0.0 < dt <= MAX_CHECK_DT_S:
            self.fail('planner.check_dt_s', f'must be in (0, {MAX_CHECK_DT_S}], got {_fmt(dt)}')
        ratio = self.finite(p.max_speed_ratio, 'planner.max_speed_ratio')
        if ratio < 1.0:
            self.fail('planner.max_speed_ratio', f'must be >= 1, got {_fmt(ratio)}')
        if isinstance(p.attempts, bool) or not isinstance(p.attempts, int) or p.attempts < 1:
            self.fail('planner.attempts', f'must be an integer >= 1, got {p.attempts!r}')
        for i, item in enumerate(p.relax):
            if item not in RELAXATIONS:
                close = difflib.get_close_matches(str(item), RELAXATIONS, n=1, cutoff=0.6)
                hint = f"; did you mean '{close[0]}'?" if close else ''
                self.fail(f'planner.relax[{i}]', f'unknown {item!r}{hint} (allowed: '
                          f"{', '.join(RELAXATIONS)})")
        if len(set(p.relax)) != len(p.relax):
            self.fail('planner.relax', f'names an item twice: {list(p.relax)}')
        if p.weights is not None:
            if len(p.weights) != n_drones:
                self.fail('planner.weights', f'must give one weight per drone ({n_drones}), '
                          f'got {len(p.weights)}')
            for i, w in enumerate(p.weights):
                self.positive(w, f'planner.weights[{i}]')

    def placement(self, s: Scenario) -> None:
        """Check starts and goals against strike zones, bounds and each other."""
        problems = placement_problems([d.id for d in s.drones], [d.start for d in s.drones],
                                      [d.goal for d in s.drones], s.min_separation_m,
                                      s.bounds, s.threats)
        if problems:
            first = problems[0]
            self.fail(f'drones[{first.index}].{first.what}', first.text)
