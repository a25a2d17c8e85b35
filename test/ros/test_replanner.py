"""
Tests of the replanner node over real rclpy and DDS, with the real planner.

Each test runs the node (parameters from ``config/formation.yaml``, the
paper's scenario 1) and a probe node on one executor of its own context,
publishes threats, poses and goals as a user would and checks what comes
back on the planned-path topics, ``/diagnostics`` and ``~/replan``.
"""

import math
import time

from diagnostic_msgs.msg import DiagnosticStatus
from formation_planner_ros.core.model import DETECTION, Pose2D, STRIKE, Threat
from formation_planner_ros.evaluation.rig import (
    DRONES, GOALS, min_distance, Rig, stamp, STARTS, TIMEOUT_S)
from formation_planner_ros.evaluation.ros_harness import (
    call_service, Collector, params_file_args, spin_for, spin_until, wait_for_discovery,
    wait_for_service)
from formation_planner_ros.ros.conversions import (
    diagnostic_values, path_to_arrays, pose2d_to_pose_stamped)
from formation_planner_ros.ros.params import ParameterError
from formation_planner_ros.ros.qos import GOAL_QOS, PATH_QOS, THREATS_QOS
from formation_planner_ros.ros.replanner import DIAG_INPUT, DIAG_PLAN, Replanner
from formation_planner_ros.ros.threat_markers import threats_to_marker_array
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray


@pytest.fixture
def rig(ros_context):
    """Yield a running replanner with scenario-1 parameters and a probe node."""
    with Rig(ros_context, wait_first_plan=False) as r:
        yield r


def test_initial_paths_arrive_together_and_reach_the_goals(rig):
    paths = rig.wait_paths(1)
    stamps = {stamp(p) for p in paths.values()}
    assert len(stamps) == 1, 'all drones are published with one stamp'
    status = rig.wait_plan_status(1)
    values = diagnostic_values(status)
    handover_s = float(values['handover_in_s'])   # the plan starts a little ahead of now
    assert 0.3 <= handover_s < 2.0
    for drone, path in paths.items():
        assert path.header.frame_id == 'map'
        end = path.poses[-1].pose.position
        assert (end.x, end.y) == pytest.approx(GOALS[drone])
        t, xy, _ = path_to_arrays(path)
        # the whole horizon T (the cruise search arrives within 10 ms before it)
        assert t[-1] == pytest.approx(handover_s + 150.0, abs=0.011)
        assert np.allclose(np.diff(t)[:-1], 0.5), 'poses every path_dt'
        assert np.allclose(xy[t <= handover_s], STARTS[drone]), 'at rest until the handover'
    assert status.level == DiagnosticStatus.OK
    for key in ('planning_time_s', 'nodes', 'min_separation_m', 'min_strike_clearance_m',
                'exposure_m/uav1'):
        assert key in values
    assert float(values['min_separation_m']) >= 10.0
    assert values['audit'] == 'passed', 'the independent audit gates every publication'


def test_late_subscriber_gets_the_current_plan(rig):
    first = rig.wait_paths(1)
    late = Collector(rig.probe, Path, '/uav3/planned_path', PATH_QOS)
    assert spin_until(rig.executor, lambda: len(late) >= 1, TIMEOUT_S)
    assert stamp(late.last) == stamp(first['uav3'])


def test_threat_on_the_path_causes_new_paths_that_avoid_it(rig):
    first = rig.wait_paths(1)
    _, xy, _ = path_to_arrays(first['uav1'])
    center = tuple(xy[len(xy) // 2])
    radius = 80.0
    assert min_distance(first['uav1'], center) < radius, 'the threat blocks the first path'
    rig.publish_threats([Threat('strike/1', STRIKE, center, radius),
                         Threat('detection/1', DETECTION, (300.0, 1700.0), 100.0)])
    second = rig.wait_paths(2)
    assert len({stamp(p) for p in second.values()}) == 1
    assert stamp(second['uav1']) > stamp(first['uav1'])
    for drone, path in second.items():
        assert min_distance(path, center) >= radius, f'{drone} enters the strike zone'
        end = path.poses[-1].pose.position
        assert (end.x, end.y) == pytest.approx(GOALS[drone])
    status = rig.wait_plan_status(2)
    assert status.level == DiagnosticStatus.OK
    assert diagnostic_values(status)['threats'] == '2'
    assert float(diagnostic_values(status)['min_strike_clearance_m']) >= 0.0
    assert sorted(rig.replanner.threats) == ['detection/1', 'strike/1']


def test_unchanged_threat_set_does_not_replan(rig):
    rig.wait_paths(1)
    threats = [Threat('strike/4', STRIKE, (1000.0, 300.0), 50.0)]
    rig.publish_threats(threats)
    rig.wait_paths(2)
    rig.wait_plan_status(2)
    rig.publish_threats(threats)
    spin_for(rig.executor, 1.0)
    assert rig.publications() == 2
    assert len(rig.statuses(DIAG_PLAN)) == 2


def test_replan_starts_from_the_current_poses(rig):
    rig.wait_paths(1)
    poses = {'uav1': Pose2D(600.0, 500.0, 0.9), 'uav2': Pose2D(700.0, 480.0, 0.8),
             'uav3': Pose2D(560.0, 560.0, 0.9), 'uav4': Pose2D(540.0, 640.0, 0.7)}
    for drone, pose in poses.items():
        rig.pose_pubs[drone].publish(pose2d_to_pose_stamped(pose, 'map'))
    # The poses are kept, not replanned on; the ~/replan service plans from them.
    client = rig.probe.create_client(Trigger, '/replanner/replan')
    assert wait_for_service(client, rig.executor)
    spin_for(rig.executor, 0.5)
    response = call_service(client, Trigger.Request(), rig.executor)
    assert response.success, response.message
    assert 'published paths of 4 drones' in response.message
    paths = rig.wait_paths(2)
    for drone, pose in poses.items():
        start = paths[drone].poses[0].pose.position
        assert (start.x, start.y) == pytest.approx((pose.x, pose.y))
        t, xy, yaw = path_to_arrays(paths[drone])
        end = paths[drone].poses[-1].pose.position
        assert (end.x, end.y) == pytest.approx(GOALS[drone])
        # the drones left their starts: the mission clock runs, arrival by T from its start
        assert t[-1] <= 150.0 + 1e-3


def test_a_zone_over_a_goal_holds_the_drone_outside_and_failed_replans_keep_that(rig):
    first = rig.wait_paths(1)
    zone = Threat('strike/9', STRIKE, GOALS['uav1'], 60.0)
    mark = rig.mark()
    rig.publish_threats([zone])
    # its flight ran into the zone: it brakes to a stop outside it and holds (ERROR)
    held = rig.wait_paths(2)
    status = rig.wait_status(DIAG_PLAN, mark, lambda s: diagnostic_values(s)['held'] != '')
    assert status.level == DiagnosticStatus.ERROR and 'uav1' in status.message
    assert diagnostic_values(status)['held'] == 'uav1'
    _, xy, _ = path_to_arrays(held['uav1'])
    assert np.hypot(*(xy - np.asarray(zone.center)).T).min() > zone.radius
    assert stamp(held['uav1']) > stamp(first['uav1'])
    # replanned again (it holds short of its goal): no plan reaches the goal, the hold stays
    mark = rig.mark()
    status = rig.wait_status(DIAG_PLAN, mark, lambda s: s.level == DiagnosticStatus.ERROR
                             and diagnostic_values(s)['failure_code'] == 'input')
    assert 'uav1' in status.message and 'goal' in status.message
    assert diagnostic_values(status)['last_plan_kept'] == 'True'
    count = rig.publications()
    spin_for(rig.executor, 0.5)
    assert rig.publications() == count, 'a failed plan publishes nothing'
    late = Collector(rig.probe, Path, '/uav1/planned_path', PATH_QOS)
    assert spin_until(rig.executor, lambda: len(late) >= 1, TIMEOUT_S)
    assert stamp(late.last) == stamp(rig.paths['uav1'].last), 'the last safe plan stays'
    # The next event (the threat goes away) plans again, to the goal.
    rig.publish_threats([])
    again = rig.wait_paths(count + 1)
    end = again['uav1'].poses[-1].pose.position
    assert (end.x, end.y) == pytest.approx(GOALS['uav1'])


def test_a_strict_horizon_counted_from_the_first_plan_is_the_one_its_flights_meet(ros_context):
    """mission_clock first_plan starts at that plan's handover: kept flights are not late."""
    overrides = [Parameter('strict_horizon', value=True),
                 Parameter('mission_clock', value='first_plan')]
    with Rig(ros_context, overrides) as rig:
        first = rig.wait_paths(1)
        zone = Threat('strike/9', STRIKE, GOALS['uav1'], 30.0)
        mark = rig.mark()
        rig.publish_threats([zone])
        # uav1 holds outside the zone; the others keep their flights, on time by T
        status = rig.wait_status(DIAG_PLAN, mark, lambda s: diagnostic_values(s)['held'] != '')
        assert diagnostic_values(status)['held'] == 'uav1', status.message
        assert diagnostic_values(status)['audit'].startswith('passed'), status.message
        held = rig.wait_paths(2)['uav1']
        assert stamp(held) > stamp(first['uav1'])
        assert rig.replanner.stats['faults'] == 0


def test_replan_service_answers_and_republishes(rig):
    first = rig.wait_paths(1)
    client = rig.probe.create_client(Trigger, '/replanner/replan')
    assert wait_for_service(client, rig.executor)
    response = call_service(client, Trigger.Request(), rig.executor)
    assert response.success, response.message
    second = rig.wait_paths(2)
    assert stamp(second['uav2']) > stamp(first['uav2'])
    # a goal moved into a zone no flight enters: no plan
    zone = Threat('strike/9', STRIKE, (1000.0, 200.0), 60.0)
    rig.publish_threats([zone])
    rig.wait_plan_status(3)
    rig.publish_goal('uav2', *zone.center)
    rig.wait_plan_status(4)
    response = call_service(client, Trigger.Request(), rig.executor)
    assert not response.success
    assert 'planning failed' in response.message and 'uav2' in response.message


def test_goal_topic_moves_a_goal(rig):
    rig.wait_paths(1)
    goal = PoseStamped()
    goal.header.frame_id = 'map'
    goal.pose.position.x, goal.pose.position.y = 1800.0, 1500.0
    goal.pose.orientation.w = 1.0
    rig.goal_pubs['uav4'].publish(goal)
    paths = rig.wait_paths(2)
    end = paths['uav4'].poses[-1].pose.position
    assert (end.x, end.y) == pytest.approx((1800.0, 1500.0))
    end = paths['uav1'].poses[-1].pose.position
    assert (end.x, end.y) == pytest.approx(GOALS['uav1'])


@pytest.mark.parametrize('where, why', [
    ((2500.0, 1850.0), 'outside the bounds'),
    ((GOALS['uav2'][0] + 2.0, GOALS['uav2'][1]), 'closer than min_separation_m')])
def test_a_goal_the_goals_parameter_refuses_is_refused_on_the_topic_too(rig, where, why):
    """Outside the bounds, or next to another goal: a WARN naming it, the goal stays."""
    rig.wait_paths(1)
    mark = rig.mark()
    rig.publish_goal('uav1', *where)
    status = rig.wait_status(f'{DIAG_INPUT} goals', mark)
    assert status.level == DiagnosticStatus.WARN
    assert '/uav1/goal' in status.message and why in status.message, status.message
    assert 'uav1' not in rig.replanner.goals
    # the formation still replans: a zone across its paths gives new paths to the goals
    rig.publish_threats([Threat('strike/9', STRIKE, (900.0, 900.0), 80.0)])
    paths = rig.wait_paths(2)
    end = paths['uav1'].poses[-1].pose.position
    assert (end.x, end.y) == pytest.approx(GOALS['uav1'])


def test_a_parameter_the_goals_from_the_topic_break_is_refused(rig):
    """d_min above the gap of a topic goal to another goal: refused, naming the topic."""
    rig.wait_paths(1)
    rig.publish_goal('uav2', GOALS['uav1'][0] + 15.0, GOALS['uav1'][1])
    assert spin_until(rig.executor, lambda: 'uav2' in rig.replanner.goals, TIMEOUT_S)
    (result,) = rig.set_parameters(Parameter('min_separation_m', value=20.0))
    assert not result.successful
    assert 'goals 15.00 m apart' in result.reason and '/uav2/goal' in result.reason, \
        result.reason
    assert rig.replanner.settings.min_separation_m == 10.0


def test_limits_the_drones_break_as_they_fly_now_are_refused(rig):
    """No plan from where they are keeps them: refused, saying which drone flies how."""
    rig.wait_paths(1)
    rig.spin(2.0)                               # the drones fly their first plan
    (slower,) = rig.set_parameters(Parameter('max_speed_mps', value=5.0))
    assert not slower.successful and 'max_speed_mps=5 is below the ' in slower.reason
    assert 'uav1 flies now' in slower.reason, slower.reason
    strict, sooner = rig.set_parameters(Parameter('strict_horizon', value=True),
                                        Parameter('horizon_s', value=60.0))
    assert strict.successful and not sooner.successful
    assert 'horizon_s=60 with strict_horizon: uav1 arrives ' in sooner.reason, sooner.reason
    assert rig.replanner.settings.max_speed_mps == 25.0
    assert rig.replanner.settings.horizon_s == 150.0


def test_bad_markers_and_poses_are_reported_and_ignored(rig):
    rig.wait_paths(1)
    bad = Marker()
    bad.header.frame_id = 'map'
    bad.ns = STRIKE
    bad.id = 5
    bad.type = Marker.CYLINDER
    bad.pose.position.x = math.nan
    bad.scale.x = bad.scale.y = 100.0
    good = threats_to_marker_array([Threat('strike/2', STRIKE, (1200.0, 400.0), 50.0)], 'map')
    rig.threat_pub.publish(MarkerArray(markers=list(good.markers) + [bad]))
    pose = pose2d_to_pose_stamped(Pose2D(500.0, 500.0, 0.0), 'map')
    pose.pose.orientation.w = 0.0
    rig.pose_pubs['uav2'].publish(pose)

    def inputs():
        return {s.name: s for m in rig.diagnostics.messages for s in m.status
                if s.name.startswith(DIAG_INPUT)}

    assert spin_until(rig.executor, lambda: len(inputs()) >= 2, TIMEOUT_S), inputs()
    threats = inputs()[f'{DIAG_INPUT} threats']
    assert threats.level == DiagnosticStatus.WARN and 'not finite' in threats.message
    poses = inputs()[f'{DIAG_INPUT} poses']
    assert 'zero quaternion' in poses.message and '/uav2/pose' in poses.message
    rig.wait_paths(2)
    assert sorted(rig.replanner.threats) == ['strike/2'], 'the good marker still applies'


def test_bad_parameter_sets_are_rejected_with_a_reason(rig):
    rig.wait_paths(1)
    client = AsyncParameterClient(rig.probe, 'replanner')
    assert spin_until(rig.executor, lambda: client.services_are_ready(), TIMEOUT_S)

    def set_params(*params):
        future = client.set_parameters(list(params))
        assert spin_until(rig.executor, future.done, TIMEOUT_S)
        return future.result().results

    cases = [
        (Parameter('min_separation_m', value=-1.0), 'min_separation_m'),
        (Parameter('goals', value=[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]), 'expected 2 per drone'),
        (Parameter('method', value='astar'), "method='astar' is unknown"),
        (Parameter('horizon_s', value=0.0), 'horizon_s=0.0 must be in (0.0'),
        (Parameter('bounds', value=[0.0, 0.0, -5.0, 10.0]), 'xmin < xmax'),
        (Parameter('drones', value=['a', 'b']), 'read-only'),
    ]
    for param, words in cases:
        (result,) = set_params(param)
        assert not result.successful, param.name
        assert words in result.reason, result.reason
    assert rig.replanner.get_parameter('min_separation_m').value == 10.0
    (result,) = set_params(Parameter('min_separation_m', value=20.0))
    assert result.successful, result.reason
    assert rig.replanner.settings.min_separation_m == 20.0
    rig.wait_paths(2)
    status = rig.wait_plan_status(2)
    assert float(diagnostic_values(status)['min_separation_m']) >= 20.0


def test_bad_start_parameters_are_refused_with_the_reason(ros_context):
    with pytest.raises(ParameterError, match='goals has 3 numbers, expected 2 per drone'):
        Replanner(context=ros_context, cli_args=params_file_args(),
                  parameter_overrides=[Parameter('goals', value=[1.0, 2.0, 3.0])])


def test_without_starts_it_waits_for_the_poses(ros_context):
    goals = [v for d in DRONES for v in GOALS[d]]
    rig = Rig(ros_context, overrides=[Parameter('goals', value=goals)], params_file=False,
              single_threaded=True, wait_first_plan=False)
    try:
        client = rig.probe.create_client(Trigger, '/replanner/replan')
        assert wait_for_service(client, rig.executor)
        response = call_service(client, Trigger.Request(), rig.executor)
        assert not response.success and 'pose or start of uav1' in response.message
        spin_for(rig.executor, 0.5)
        assert rig.publications() == 0
        best_effort = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
        pubs = {d: rig.probe.create_publisher(PoseStamped, f'/{d}/pose', best_effort)
                for d in DRONES}
        for d in DRONES:
            assert wait_for_discovery(rig.probe, f'/{d}/pose', n_subs=1, executor=rig.executor)
        starts = {'uav1': (150.0, 100.0), 'uav2': (250.0, 100.0), 'uav3': (100.0, 150.0),
                  'uav4': (100.0, 250.0)}

        last = [0.0]

        def publish_poses():
            # like a 20 Hz pose source, not a flood that starves the executor
            if time.monotonic() - last[0] >= 0.05:
                last[0] = time.monotonic()
                for d, (x, y) in starts.items():
                    pubs[d].publish(pose2d_to_pose_stamped(Pose2D(x, y, 0.8), 'map'))
            return rig.publications() >= 1

        assert spin_until(rig.executor, publish_poses, TIMEOUT_S), (
            'no plan after the poses; diagnostics: '
            f'{[(s.level, s.message) for s in rig.statuses(DIAG_PLAN)]}')
        for d, (x, y) in starts.items():
            first = rig.paths[d].last.poses[0].pose.position
            assert (first.x, first.y) == pytest.approx((x, y))
    finally:
        rig.destroy()


def test_first_plan_waits_for_the_threat_set_of_a_publisher(ros_context):
    replanner = Replanner(context=ros_context, cli_args=params_file_args())
    probe = Node('probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    for node in (replanner, probe):
        executor.add_node(node)
    try:
        paths = Collector(probe, Path, '/uav1/planned_path', PATH_QOS)
        threat_pub = probe.create_publisher(MarkerArray, '/threats', THREATS_QOS)
        assert wait_for_discovery(probe, '/threats', n_pubs=1, n_subs=1, executor=executor)
        spin_for(executor, 0.5)
        assert len(paths) == 0, 'no plan before the publisher sent its threat set'
        center = (875.0, 975.0)   # on uav1's straight line to its goal
        threat_pub.publish(threats_to_marker_array([Threat('a', STRIKE, center, 80.0)], 'map'))
        assert spin_until(executor, lambda: len(paths) >= 1, TIMEOUT_S)
        assert min_distance(paths.last, center) >= 80.0
        spin_for(executor, 0.5)
        assert len(paths) == 1, 'one plan, made with the threats'
    finally:
        executor.shutdown(timeout_sec=1.0)
        replanner.destroy_node()
        probe.destroy_node()


def test_drone_caught_inside_a_popup_leaves_it_and_the_node_warns(rig):
    rig.wait_paths(1)
    rig.wait_plan_status(1)
    center, radius = (170.0, 110.0), 50.0   # around uav1's start, not uav2's (100 m away)
    rig.publish_threats([Threat('strike/3', STRIKE, center, radius)])
    paths = rig.wait_paths(2)
    status = rig.wait_plan_status(2)
    assert status.level == DiagnosticStatus.WARN
    assert 'uav1' in status.message
    assert diagnostic_values(status)['audit'].startswith('passed with the zones drones started in')
    _, xy, _ = path_to_arrays(paths['uav1'])
    inside = np.hypot(*(xy - center).T) < radius
    assert inside[0], 'the path starts where the drone is: inside the zone'
    out = int(np.argmax(~inside))
    assert out > 0 and not np.any(inside[out:]), 'once out, it never enters again'
    for drone in ('uav2', 'uav3', 'uav4'):
        assert min_distance(paths[drone], center) >= radius


def test_a_burst_of_threat_events_coalesces_and_the_last_set_wins(ros_context):
    # As the node's main() runs it: events arrive while the planning thread plans.
    rig = Rig(ros_context, wait_first_plan=False)
    try:
        rig.wait_paths(1)
        rig.wait_plan_status(1)
        sets = [[Threat(f'strike/{k}', STRIKE, (400.0 + 20.0 * k, 1500.0), 40.0)
                 for k in range(n)] for n in range(1, 31)]
        for threats in sets:
            rig.publish_threats(threats)
        final = {t.id for t in sets[-1]}
        assert spin_until(rig.executor, lambda: set(rig.replanner.threats) == final, TIMEOUT_S)

        def settled():
            statuses = rig.statuses(DIAG_PLAN)
            return (statuses[-1].level == DiagnosticStatus.OK
                    and diagnostic_values(statuses[-1])['threats'] == str(len(final)))

        assert spin_until(rig.executor, settled, TIMEOUT_S), 'the final set was not planned'
        spin_for(rig.executor, 0.5)
        replans = len(rig.statuses(DIAG_PLAN)) - 1
        assert 1 <= replans < len(sets) // 2, f'{replans} replans for {len(sets)} events'
        assert diagnostic_values(rig.statuses(DIAG_PLAN)[-1])['threats'] == str(len(final))
        for drone in DRONES:
            path = rig.paths[drone].last
            for threat in sets[-1]:
                assert min_distance(path, threat.center) >= threat.radius
    finally:
        rig.destroy()


def test_the_first_plan_comes_soon_and_a_set_within_the_period_waits_for_the_timer(
        ros_context):
    """With a 30 s replan period the first plan comes at once; a set within the period waits."""
    started = time.monotonic()
    rig = Rig(ros_context, overrides=[Parameter('replan_period_s', value=30.0)],
              wait_first_plan=False)
    try:
        rig.wait_paths(1, timeout_s=10.0)     # the rig's (empty) threat set, long before 30 s
        assert time.monotonic() - started < 15.0
        rig.publish_threats([Threat('strike/1', STRIKE, (875.0, 975.0), 80.0)])
        assert spin_until(rig.executor, lambda: set(rig.replanner.threats) == {'strike/1'},
                          TIMEOUT_S)
        spin_for(rig.executor, 1.0)
        assert rig.publications() == 1 and rig.replanner.stats['published'] == 1
    finally:
        rig.destroy()


def test_an_idle_replanner_plans_a_popup_at_once(ros_context):
    """A threat set a period after the last replan is planned on arrival (trigger input)."""
    rig = Rig(ros_context, overrides=[Parameter('replan_period_s', value=0.5)])
    try:
        spin_for(rig.executor, 0.6)
        mark = rig.mark()
        rig.publish_threats([Threat('strike/1', STRIKE, (875.0, 975.0), 80.0)])
        status = rig.wait_status(DIAG_PLAN, mark, lambda s: s.level == DiagnosticStatus.OK)
        assert diagnostic_values(status)['trigger'] == 'input', diagnostic_values(status)
        assert diagnostic_values(status)['threats'] == '1'
    finally:
        rig.destroy()


def test_an_idle_replanner_does_not_tick_and_an_event_wakes_it(rig):
    """With nothing pending the replan timer stands still; a new threat set starts it."""
    rig.wait_paths(1)
    rig.wait_plan_status(1)
    timer = rig.replanner._replan_timer
    assert spin_until(rig.executor, lambda: rig.replanner.idle and timer.is_canceled(),
                      TIMEOUT_S), 'the replan timer still ticks with nothing to plan'
    mark = rig.mark()
    rig.publish_threats([Threat('strike/1', STRIKE, (875.0, 975.0), 80.0)])
    status = rig.wait_status(DIAG_PLAN, mark, lambda s: s.level == DiagnosticStatus.OK)
    assert diagnostic_values(status)['threats'] == '1'
    assert spin_until(rig.executor, lambda: rig.replanner.idle and timer.is_canceled(),
                      TIMEOUT_S)


def test_a_started_replanner_gets_threats_and_goals_published_before_it(ros_context):
    probe = Node('probe', context=ros_context)
    threat_pub = probe.create_publisher(MarkerArray, '/threats', THREATS_QOS)
    goal_pub = probe.create_publisher(PoseStamped, '/uav2/goal', GOAL_QOS)
    center = (875.0, 975.0)   # on uav1's straight line to its goal
    threat_pub.publish(threats_to_marker_array([Threat('a', STRIKE, center, 80.0)], 'map'))
    goal_pub.publish(pose2d_to_pose_stamped(Pose2D(1700.0, 1600.0, 0.0), 'map'))
    replanner = Replanner(context=ros_context, cli_args=params_file_args())
    executor = SingleThreadedExecutor(context=ros_context)
    for node in (replanner, probe):
        executor.add_node(node)
    try:
        paths = {d: Collector(probe, Path, f'/{d}/planned_path', PATH_QOS) for d in DRONES}

        def planned():
            return (all(len(c) for c in paths.values())
                    and min_distance(paths['uav1'].last, center) >= 80.0
                    and paths['uav2'].last.poses[-1].pose.position.x == 1700.0)

        assert spin_until(executor, planned, TIMEOUT_S), 'latched threats/goal not used'
    finally:
        executor.shutdown(timeout_sec=1.0)
        replanner.destroy_node()
        probe.destroy_node()
