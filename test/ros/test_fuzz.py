"""
Fuzzing (hypothesis, derandomized): the planner and the node's message handlers.

Random and adversarial threat sets, poses and parameters go to
:func:`formation_planner_ros.core.plan`, to the conversions the node uses, to
the node's own handlers (called directly on a Replanner that is not spun) and,
for a few, through DDS to a running node. Properties: no exception escapes
(bad input raises only the documented :class:`MessageError` /
:class:`ParameterError`), the state the node keeps is always valid, and every
plan that says ok passes the independent audit
(:func:`formation_planner_ros.safety.audit.audit_plan`; for a plan in which a
drone leaves a zone it started in, the node's gate built on it,
:func:`formation_planner_ros.ros.replanner.safety_gate`).
"""

import math
import random

from formation_planner_ros import core
from formation_planner_ros.core.model import (
    Bounds, DETECTION, Drone, METHODS, PlannerConfig, Pose2D, Scenario, STRIKE, Threat,
    THREAT_KINDS)
from formation_planner_ros.evaluation.rig import DRONES, GOALS, Rig, STARTS, TIMEOUT_S
from formation_planner_ros.evaluation.ros_harness import params_file_args, spin_until
from formation_planner_ros.ros.conversions import COORDINATE_LIMIT_M, MessageError, pose_to_pose2d
from formation_planner_ros.ros.params import (
    ParameterError, PARAMETERS, scenario_from_settings, settings_from_values)
from formation_planner_ros.ros.replanner import Replanner
from formation_planner_ros.ros.threat_markers import apply_marker_array
from formation_planner_ros.safety import safety_gate
from formation_planner_ros.safety.audit import audit_plan
from geometry_msgs.msg import PoseStamped
from hypothesis import given, HealthCheck, settings, strategies as st
import pytest
import rclpy
from rclpy.context import Context
from rclpy.serialization import serialize_message
from visualization_msgs.msg import Marker, MarkerArray

_BASE = settings(derandomize=True, deadline=None, database=None,
                 suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


def fuzz(examples: int):
    """Return the settings of a fuzz test: derandomized, ``examples`` examples."""
    return settings(_BASE, max_examples=examples)


#: Any float, with the adversarial ones over-represented.
nasty_floats = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e-300, -1.0, 1e300,
                     COORDINATE_LIMIT_M, 2.0 * COORDINATE_LIMIT_M + 1.0]),
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.floats(-100.0, 2100.0))
area = st.floats(0.0, 2000.0)


# ------------------------------------------------------------------- the planner

@st.composite
def scenarios(draw):
    """Return ``(scenario, poses, horizon)``: random, often adversarial, planning inputs."""
    n = draw(st.integers(1, 4))
    drones = tuple(Drone(id=f'uav{i + 1}', start=(draw(area), draw(area)),
                         goal=(draw(area), draw(area))) for i in range(n))
    kind = st.sampled_from([STRIKE, STRIKE, DETECTION])
    threats = []
    for k in range(draw(st.integers(0, 14))):
        layout = draw(st.sampled_from(['random', 'wall', 'on_start', 'on_goal', 'huge']))
        d = drones[k % n]
        if layout == 'wall':   # a row of overlapping circles across the area
            c, r = (200.0 + 130.0 * k, 1000.0), 80.0
        elif layout == 'on_start':
            c, r = (d.start[0] + draw(st.floats(-30, 30)), d.start[1]), draw(st.floats(5, 120))
        elif layout == 'on_goal':
            c, r = (d.goal[0], d.goal[1] + draw(st.floats(-40, 40))), draw(st.floats(5, 60))
        elif layout == 'huge':
            c, r = (draw(area), draw(area)), draw(st.floats(300, 3000))
        else:
            c, r = (draw(area), draw(area)), draw(st.floats(1, 250))
        threats.append(Threat(f't{k}', draw(kind), c, r))
    bounds = draw(st.sampled_from([None, Bounds(0.0, 0.0, 2000.0, 2000.0)]))
    scenario = Scenario(
        name='fuzz', drones=drones, threats=tuple(threats),
        horizon_s=draw(st.floats(5.0, 400.0)),
        min_separation_m=draw(st.floats(0.5, 60.0)),
        max_turn_rad=draw(st.floats(0.05, math.pi)),
        bounds=bounds,
        max_path_length_m=draw(st.sampled_from([None, 1500.0, 3000.0, 6000.0])),
        eta=draw(st.floats(0.0, 1.0)),
        planner=PlannerConfig(method=draw(st.sampled_from(METHODS)),
                              safety_margin_m=draw(st.floats(0.0, 20.0))))
    poses = None
    if draw(st.booleans()):
        poses = {d.id: Pose2D(draw(area), draw(area),
                              draw(st.one_of(st.none(), st.floats(-7.0, 7.0))))
                 for d in drones if draw(st.booleans())}
    horizon = draw(st.one_of(st.none(), st.floats(1.0, 300.0)))
    return scenario, poses or None, horizon


def _check_plan(plan, scenario, poses, horizon):
    assert plan.status in ('ok', 'failed')
    if not plan.ok:
        assert plan.failure and plan.failure_code, plan
        return
    horizon = scenario.horizon_s if horizon is None else horizon
    if plan.warnings:
        violations, _ = safety_gate(plan, scenario, poses or {}, horizon)
    else:
        violations = audit_plan(plan, scenario, poses=poses, horizon_s=horizon)
    assert violations == [], (violations, scenario, poses, horizon)


@fuzz(60)
@given(scenarios(), st.integers(0, 3))
def test_the_planner_never_raises_and_every_ok_plan_passes_the_audit(case, seed):
    scenario, poses, horizon = case
    plan = core.plan(scenario, seed=seed, poses=poses, horizon_s=horizon, time_budget_s=2.0)
    _check_plan(plan, scenario, poses, horizon)


#: What the node can hand to the planner: NaN/inf (refused by the core) or
#: numbers within the node's coordinate limit (conversions and parameters).
node_floats = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -1.0, 1e-300, COORDINATE_LIMIT_M]),
    st.floats(-COORDINATE_LIMIT_M, COORDINATE_LIMIT_M))


@fuzz(30)
@given(st.lists(st.tuples(node_floats, node_floats, node_floats), max_size=6),
       st.lists(st.tuples(node_floats, node_floats, node_floats), min_size=1, max_size=3))
def test_the_planner_answers_nonsense_numbers_with_a_failure(threats, ends):
    drones = tuple(Drone(f'd{i}', (x, y), (y, z)) for i, (x, y, z) in enumerate(ends))
    scenario = Scenario(name='nonsense', drones=drones,
                        threats=tuple(Threat(f't{i}', STRIKE, (x, y), r)
                                      for i, (x, y, r) in enumerate(threats)),
                        horizon_s=100.0, min_separation_m=5.0, max_turn_rad=1.0)
    plan = core.plan(scenario, time_budget_s=2.0)
    _check_plan(plan, scenario, None, None)


def test_the_planner_refuses_a_goal_beyond_any_range():
    scenario = Scenario(name='far', drones=(Drone('d0', (0.0, 0.0), (0.0, 1e300)),),
                        horizon_s=100.0, min_separation_m=5.0, max_turn_rad=1.0)
    plan = core.plan(scenario, time_budget_s=2.0)
    assert not plan.ok and plan.failure_code == 'input' and 'd0' in plan.failure


# ------------------------------------------------------------------- conversions

@st.composite
def markers(draw):
    """Return a Marker with random, often broken, fields."""
    m = Marker()
    m.header.frame_id = draw(st.sampled_from(['map', 'map', 'odom', '', 'Map']))
    m.ns = draw(st.sampled_from([STRIKE, DETECTION, STRIKE, 'missile', '']))
    m.id = draw(st.one_of(st.integers(0, 5), st.integers(-2 ** 31, 2 ** 31 - 1)))
    m.type = draw(st.sampled_from([Marker.CYLINDER, Marker.CYLINDER, Marker.SPHERE, 42]))
    m.action = draw(st.sampled_from([Marker.ADD, Marker.ADD, Marker.ADD, Marker.DELETE,
                                     Marker.DELETEALL, 1, 7]))
    m.pose.position.x = draw(nasty_floats)
    m.pose.position.y = draw(nasty_floats)
    diameter = draw(nasty_floats)
    m.scale.x = diameter
    m.scale.y = draw(st.sampled_from([diameter, diameter, diameter + 1.0]))
    return m


def _valid(threat: Threat) -> bool:
    return (threat.kind in THREAT_KINDS and all(math.isfinite(v) for v in threat.center)
            and math.isfinite(threat.radius) and threat.radius > 0.0
            and max(abs(v) for v in threat.center) <= COORDINATE_LIMIT_M)


@fuzz(150)
@given(st.lists(markers(), max_size=12), st.lists(markers(), max_size=12),
       st.sampled_from([None, 3, 200]))
def test_marker_arrays_give_only_valid_threats_or_a_message_error(first, second, cap):
    current = {}
    for batch in (first, second):
        try:
            threats, rejected = apply_marker_array(current, MarkerArray(markers=batch), 'map',
                                                   cap)
        except MessageError as err:
            assert 'max_threats' in str(err)
            continue
        assert all(_valid(t) for t in threats.values()), threats
        assert cap is None or len(threats) <= cap
        assert all(r.reason for r in rejected)
        # a known threat is never lost to a corrupt ADD of it
        for r in rejected:
            name = f'{r.ns}/{r.marker_id}'
            if name in current and 'keeps its last valid state' in r.reason:
                assert threats[name] == current[name]
        current = threats


@fuzz(150)
@given(nasty_floats, nasty_floats, nasty_floats, nasty_floats, nasty_floats, nasty_floats,
       st.sampled_from(['map', 'odom']))
def test_poses_give_a_finite_pose_or_a_message_error(x, y, qx, qy, qz, qw, frame):
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.y = x, y
    q = msg.pose.orientation
    q.x, q.y, q.z, q.w = qx, qy, qz, qw
    try:
        pose = pose_to_pose2d(msg, 'map')
    except MessageError as err:
        assert str(err)
        return
    assert frame == 'map'
    assert all(math.isfinite(v) for v in (pose.x, pose.y, pose.heading_rad))


def _defaults():
    return {spec.name: spec.default for spec in PARAMETERS}


any_value = st.one_of(nasty_floats, st.integers(-5, 600), st.booleans(), st.text(max_size=4),
                      st.none(), st.lists(nasty_floats, max_size=9))


@fuzz(150)
@given(st.dictionaries(st.sampled_from([spec.name for spec in PARAMETERS]), any_value,
                       max_size=4))
def test_parameters_give_settings_or_a_parameter_error(changes):
    values = {**_defaults(), 'starts': [v for d in DRONES for v in STARTS[d]],
              'goals': [v for d in DRONES for v in GOALS[d]], **changes}
    try:
        settings_ = settings_from_values(values)
    except ParameterError as err:
        assert str(err)
        return
    assert settings_.watchdog_timeout_s > settings_.plan_timeout_s
    assert 1 <= settings_.max_threats <= 500
    assert settings_.min_horizon_s <= settings_.horizon_s


# ----------------------------------------------------------- the node's handlers

@pytest.fixture(scope='module')
def idle_node():
    """Yield a Replanner that is never spun: its handlers are called directly."""
    context = Context()
    rclpy.init(context=context)
    node = Replanner(context=context, cli_args=params_file_args())
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _pose_msg(x, y, qw=1.0, frame='map'):
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.y = x, y
    msg.pose.orientation.w = qw
    return msg


@fuzz(30)
@given(st.lists(st.lists(markers(), max_size=8), min_size=1, max_size=3),
       st.lists(st.tuples(st.sampled_from(DRONES), nasty_floats, nasty_floats,
                          st.sampled_from([1.0, 0.0, math.nan]),
                          st.sampled_from(['map', 'odom'])), max_size=4),
       st.lists(st.tuples(st.sampled_from(DRONES), st.floats(1300.0, 1990.0),
                          st.floats(1300.0, 1990.0)), max_size=2))
def test_node_handlers_keep_a_valid_state_and_publish_only_audited_plans(
        idle_node, arrays, poses, goals):
    node = idle_node
    for batch in arrays:
        node._on_threats(serialize_message(MarkerArray(markers=batch)))   # as the wire gives it
    for drone, x, y, qw, frame in poses:
        node._on_pose(drone, _pose_msg(x, y, qw, frame))
    for drone, x, y in goals:
        node._on_goal(drone, _pose_msg(x, y))
    assert all(_valid(t) for t in node.threats.values())
    assert len(node.threats) <= node.settings.max_threats
    assert all(math.isfinite(p.x) and math.isfinite(p.y) for p in node.poses.values())
    plan, text = node.replan('fuzz')
    assert text
    if text.startswith('published'):
        settings_ = node.settings
        state_poses = node.planned_from
        starts = {d: settings_.start_of(d) for d in settings_.drones}
        goal_of = {d: node.goals.get(d) or settings_.goal_of(d) for d in settings_.drones}
        scenario = scenario_from_settings(settings_, starts, goal_of,
                                          [node.threats[k] for k in sorted(node.threats)])
        # the horizon shrinks with the mission time; arrival is audited in the node
        violations, _ = safety_gate(plan, scenario, state_poses, 1e9)
        assert violations == [], violations
    # back to the start for the next example
    node._on_threats(serialize_message(MarkerArray(markers=[Marker(action=Marker.DELETEALL)])))


def test_fuzzed_messages_through_dds_leave_the_node_up_and_valid(ros_context):
    rig = Rig(ros_context)
    try:
        rng = random.Random(0)
        choices = [math.nan, math.inf, -1.0, 0.0, 5.0, 80.0, 1e12, 900.0, 1200.0]
        for _ in range(10):
            batch = []
            for k in range(rng.randint(1, 6)):
                m = Marker()
                m.header.frame_id = rng.choice(['map', 'map', 'odom'])
                m.ns = rng.choice([STRIKE, DETECTION, 'x'])
                m.id = rng.randint(0, 4)
                m.type = rng.choice([Marker.CYLINDER, Marker.CYLINDER, Marker.CUBE])
                m.action = rng.choice([Marker.ADD, Marker.ADD, Marker.DELETE, Marker.DELETEALL])
                m.pose.position.x = rng.choice(choices)
                m.pose.position.y = rng.choice(choices)
                m.scale.x = m.scale.y = rng.choice(choices)
                batch.append(m)
            rig.threat_pub.publish(MarkerArray(markers=batch))
            drone = rng.choice(DRONES)
            rig.pose_pubs[drone].publish(_pose_msg(rng.choice(choices), rng.choice(choices),
                                                   rng.choice([1.0, 0.0, math.nan])))
        assert spin_until(rig.executor, lambda: rig.replanner.stats['threat_msgs'] >= 11,
                          TIMEOUT_S)
        assert all(_valid(t) for t in rig.replanner.threats.values())
        response = rig.replan()
        assert response.message   # answered: ok, or a clear failure
        count = rig.settle()
        assert count >= 1
        assert rig.replanner.stats['rejected'] > 0
    finally:
        rig.destroy()
