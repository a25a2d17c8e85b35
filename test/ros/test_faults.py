"""
Faults around the replanner node: a failing, unsafe or hung planner, a restart, stale poses.

Faults are injected only through the node's ``planner=`` argument
(:class:`~formation_planner_ros.evaluation.rig.FaultyPlanner`); everything
else goes through the running node over real rclpy and DDS, and the test
checks what a user sees: an ERROR (or WARN) status on ``/diagnostics`` that
names the problem, no unsafe path, the last safe plan kept, and a node that
goes on planning.
"""

from diagnostic_msgs.msg import DiagnosticStatus
from formation_planner_ros.core.model import Pose2D
from formation_planner_ros.core.replan import LADDER_AGAIN, LADDER_QUICK, LADDER_REFLEX
from formation_planner_ros.evaluation.rig import (
    CAUGHT, DRONES, FAR, FaultyPlanner, min_distance, ON_PATH, Rig, stamp, STARTS, TIMEOUT_S)
from formation_planner_ros.evaluation.ros_harness import (
    Collector, params_file_args, spin_for, spin_until)
from formation_planner_ros.ros.conversions import diagnostic_values, path_to_arrays, time_to_ns
from formation_planner_ros.ros.params import PARAMETERS, settings_from_values
from formation_planner_ros.ros.replanner import DIAG_PLAN, DIAG_POSES, Replanner
from formation_planner_ros.ros.replanner_state import (
    FIRST_LADDER_LATENCY_S, FIRST_POST_LATENCY_S, LATENCY_FACTOR, QUICK_LADDER_S,
    ReplannerState)
import numpy as np
import pytest
from rcl_interfaces.msg import Log
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

#: /rosout as rcl publishes it (reliable, transient local, deep): no log line is missed.
ROSOUT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
NS_PER_S = 1_000_000_000


def test_a_drone_caught_in_a_zone_gets_a_way_out_and_the_way_out_is_audited(ros_context):
    planner = FaultyPlanner(visible_ids={CAUGHT.id})
    rig = Rig(ros_context, planner=planner)
    try:
        first = rig.wait_paths(1)
        # a planner that plans the way out of CAUGHT but ignores ON_PATH: refused
        planner.mode = 'half-blind'
        mark = rig.mark()
        rig.publish_threats([CAUGHT, ON_PATH])
        status = rig.wait_status(DIAG_PLAN, mark, lambda s: 'plan refused' in s.message)
        assert status.level == DiagnosticStatus.ERROR
        assert 'enters strike zone strike/1' in status.message, status.message
        rig.expect_plan_kept(first, 1)
        # the real planner: WARN naming the drone, published, out at once and never back
        planner.mode = 'ok'
        mark = rig.mark()
        paths = rig.wait_paths(2)
        status = rig.wait_status(DIAG_PLAN, mark, lambda s: s.level == DiagnosticStatus.WARN)
        assert 'uav1: started inside strike zone strike/3' in status.message
        assert diagnostic_values(status)['audit'].startswith('passed with the zones')
        _, xy, _ = path_to_arrays(paths['uav1'])
        inside = np.hypot(xy[:, 0] - CAUGHT.center[0], xy[:, 1] - CAUGHT.center[1]) < \
            CAUGHT.radius
        assert inside[0] and not inside[int(np.argmax(~inside)):].any()
        for drone, path in paths.items():
            assert min_distance(path, ON_PATH.center) >= ON_PATH.radius, drone
    finally:
        rig.destroy()


def test_planner_exceptions_and_unsafe_plans_are_errors_and_the_last_plan_stays(
        ros_context):
    planner = FaultyPlanner()
    rig = Rig(ros_context, planner=planner)
    try:
        first = rig.wait_paths(1)
        assert 1.5 < planner.budgets[-1] <= 2.0, 'plan_timeout_s is the time budget'
        for mode, words in (('raise', 'planner raised RuntimeError: injected fault'),
                            ('garbage', 'the planner returned NoneType, not a Plan')):
            planner.mode = mode
            mark = rig.mark()
            response = rig.replan()
            assert not response.success and words in response.message, response.message
            status = rig.wait_status(DIAG_PLAN, mark)
            assert status.level == DiagnosticStatus.ERROR and words in status.message
            assert diagnostic_values(status)['last_plan_kept'] == 'True'
            rig.expect_plan_kept(first, 1)
        # a planner that ignores the threats: its "ok" plan crosses ON_PATH (the
        # threat arrives first, so that no retry plans without it)
        rig.publish_threats([ON_PATH])
        assert spin_until(rig.executor, lambda: ON_PATH.id in rig.replanner.threats,
                          TIMEOUT_S)
        planner.mode = 'blind'
        mark = rig.mark()
        response = rig.replan()
        assert not response.success and 'plan refused' in response.message
        status = rig.wait_status(DIAG_PLAN, mark, lambda s: 'plan refused' in s.message)
        assert status.level == DiagnosticStatus.ERROR
        assert 'enters strike zone strike/1' in status.message, status.message
        rig.expect_plan_kept(first, 1)
        assert rig.replanner.stats['faults'] >= 3
        planner.mode = 'ok'   # the node retries after a fault (retry_period_s)
        paths = rig.wait_paths(2)
        for drone, path in paths.items():
            assert min_distance(path, ON_PATH.center) >= ON_PATH.radius, drone
    finally:
        rig.destroy()


def test_planning_past_plan_timeout_s_is_a_timeout_error(rig):
    first = rig.wait_paths(1)
    mark = rig.mark()
    (result,) = rig.set_parameters(Parameter('plan_timeout_s', value=0.001))
    assert result.successful, result.reason
    rig.publish_threats([ON_PATH])
    status = rig.wait_status(DIAG_PLAN, mark, lambda s: s.level == DiagnosticStatus.ERROR)
    assert diagnostic_values(status)['failure_code'] == 'timeout', status.message
    rig.expect_plan_kept(first, 1)
    (result,) = rig.set_parameters(Parameter('plan_timeout_s', value=2.0))
    assert result.successful
    rig.wait_paths(2)


def test_a_hung_planner_is_abandoned_and_planning_goes_on(ros_context):
    planner = FaultyPlanner()
    rig = Rig(ros_context, planner=planner, overrides=[
        Parameter('plan_timeout_s', value=0.2), Parameter('watchdog_timeout_s', value=0.6)])
    try:
        first = rig.wait_paths(1)
        planner.mode = 'hang'
        mark = rig.mark()
        rig.publish_threats([ON_PATH])
        status = rig.wait_status(DIAG_PLAN, mark, lambda s: 'planner hung' in s.message)
        assert status.level == DiagnosticStatus.ERROR
        assert rig.publications() == 1 and stamp(rig.paths['uav1'].last) == stamp(first['uav1'])
        # the service still answers (the new worker plans; the planner works again)
        response = rig.replan(timeout_s=10.0)
        assert response.success, response.message
        paths = rig.wait_paths(2)
        assert min_distance(paths['uav1'], ON_PATH.center) >= ON_PATH.radius
        # every plan the node published so far has arrived (the new worker's own
        # replan of the abandoned state and the service's may both be on the way)
        assert spin_until(rig.executor, lambda: rig.publications() == rig.replanner.stats[
            'published'], TIMEOUT_S)
        count = rig.publications()
        # the abandoned call returns at last: its result is never published
        planner.release.set()
        assert planner.hung_returned.wait(10.0)
        rig.spin(0.5)
        assert rig.publications() == count
        assert rig.replanner.stats['hung'] == 1
    finally:
        planner.release.set()
        rig.destroy()


def test_a_restarted_replanner_recovers_threats_and_goals_and_replans(ros_context):
    rig = Rig(ros_context)
    second = None
    try:
        rig.publish_threats([ON_PATH, FAR])
        rig.publish_goal('uav2', 1700.0, 1600.0)
        assert spin_until(rig.executor, lambda: rig.replanner.goals.get('uav2') is not None
                          and len(rig.replanner.threats) == 2, TIMEOUT_S)
        count = rig.publications()
        rig.executor.remove_node(rig.replanner)
        rig.replanner.destroy_node()   # the replanner goes down ...
        second = Replanner(context=ros_context, cli_args=params_file_args())
        born_ns = second.get_clock().now().nanoseconds
        rig.executor.add_node(second)   # ... and a new one comes up

        def recovered_goal_planned() -> bool:
            last = rig.paths['uav2'].last
            # a path of the new replanner (the old one may have published one more on its way out)
            if rig.publications() <= count or last is None or \
                    time_to_ns(last.header.stamp) < born_ns:
                return False
            end = last.poses[-1].pose.position
            return (end.x, end.y) == (1700.0, 1600.0)

        # the latched threats and goal arrive in any order: the plan with both follows
        assert spin_until(rig.executor, recovered_goal_planned, TIMEOUT_S)
        assert second.threats == {ON_PATH.id: ON_PATH, FAR.id: FAR}
        assert second.goals == {'uav2': (1700.0, 1600.0)}
        paths = {d: c.last for d, c in rig.paths.items()}
        assert min_distance(paths['uav1'], ON_PATH.center) >= ON_PATH.radius
    finally:
        rig.replanner = second if second is not None else rig.replanner
        rig.destroy()


def _replanner_logs(rosout: Collector, level: int, word: str):
    """Return the replanner's /rosout lines of ``level`` that contain ``word``."""
    return [m.msg for m in rosout.messages
            if m.name == 'replanner' and m.level == level and word in m.msg]


def test_a_stale_pose_is_logged_once_reported_each_second_and_planned_from(ros_context):
    rig = Rig(ros_context, overrides=[Parameter('pose_timeout_s', value=2.0)])
    try:
        rosout = Collector(rig.probe, Log, '/rosout', ROSOUT_QOS)
        poses = {d: (x + 100.0, y + 100.0) for d, (x, y) in STARTS.items()}
        for drone, (x, y) in poses.items():
            rig.publish_pose(drone, x, y)
        assert spin_until(rig.executor, lambda: len(rig.replanner.poses) == 4, TIMEOUT_S)
        mark = rig.mark()

        def warnings():
            return [s for s in rig.statuses(DIAG_POSES, mark) if s.level == DiagnosticStatus.WARN]

        def fresh_except_uav2():
            for drone in ('uav1', 'uav3', 'uav4'):
                rig.publish_pose(drone, *poses[drone])
            return bool(warnings())

        assert spin_until(rig.executor, fresh_except_uav2, TIMEOUT_S)
        # ~3 s more of uav2 stale: the status each second, the log line once
        assert not spin_until(rig.executor, lambda: fresh_except_uav2() and False, 3.2)
        status = warnings()[0]
        assert 'stale pose of uav2' in status.message and 'uav1' not in status.message
        values = diagnostic_values(status)
        assert values['stale'] == 'uav2' and values['pose_timeout_s'] == '2.0'
        assert values['uav2.last_pose'] == f'{poses["uav2"][0]:.1f}, {poses["uav2"][1]:.1f}'
        assert 2.0 <= float(values['uav2.age_s']) < 3.0     # stale past 2 s, shown to 0.01 s
        assert 3 <= len(warnings()) <= 5, [s.message for s in warnings()]
        assert spin_until(rig.executor, lambda: _replanner_logs(rosout, Log.WARN, 'stale'),
                          TIMEOUT_S)
        (line,) = _replanner_logs(rosout, Log.WARN, 'stale')
        assert line.startswith('uav2: pose stale (') and line.endswith(' s old)'), line
        assert len(line) < 40, line
        count = rig.publications()
        response = rig.replan()
        assert response.success, response.message
        paths = rig.wait_paths(count + 1)
        _, xy, _ = path_to_arrays(paths['uav2'])
        assert tuple(xy[0]) == pytest.approx(poses['uav2']), 'planned from its last pose'
        plan = rig.wait_status(DIAG_PLAN, mark, lambda s: s.level == DiagnosticStatus.OK)
        assert 'uav2' in diagnostic_values(plan)['stale_poses'].split(', ')
        # fresh poses end the report
        mark = rig.mark()

        def all_fresh():
            for drone in DRONES:
                rig.publish_pose(drone, *poses[drone])
            return bool([s for s in rig.statuses(DIAG_POSES, mark)
                         if s.level == DiagnosticStatus.OK])

        assert spin_until(rig.executor, all_fresh, TIMEOUT_S)
        assert spin_until(rig.executor, lambda: _replanner_logs(rosout, Log.INFO, 'fresh'),
                          TIMEOUT_S)
        spin_for(rig.executor, 0.3)
        (line,) = _replanner_logs(rosout, Log.INFO, 'fresh')
        assert line.startswith('uav2: pose fresh again'), line
        assert len(_replanner_logs(rosout, Log.WARN, 'stale')) == 1
    finally:
        rig.destroy()


def test_pose_ages_tell_each_change_once_and_the_status_once_a_second():
    values = {spec.name: spec.default for spec in PARAMETERS}
    state = ReplannerState(settings_from_values(values), 0)
    state.set_pose('uav1', Pose2D(10.0, 20.0), 0, 0)
    state.set_pose('uav2', Pose2D(30.0, 40.0), 0, 0)
    assert state.pose_ages(NS_PER_S).status_due is False   # 1 s old: fresh
    ages = state.pose_ages(2_100_000_000)                    # 2.1 s > pose_timeout_s 2 s
    assert [d for d, _, _ in ages.went_stale] == ['uav1', 'uav2'] and ages.status_due
    for t_ns in (2_200_000_000, 2_900_000_000):               # still stale: nothing new
        ages = state.pose_ages(t_ns)
        assert not ages.went_stale and not ages.status_due and ages.still_stale == [
            'uav1', 'uav2']
    assert state.pose_ages(3_100_000_000).status_due       # the status once a second
    state.set_pose('uav2', Pose2D(31.0, 40.0), 3_200_000_000, 3_200_000_000)
    ages = state.pose_ages(3_300_000_000)
    assert ages.recovered == [('uav2', pytest.approx(1.2))] and ages.status_due
    assert ages.still_stale == ['uav1'] and not ages.went_stale
    state.set_pose('uav1', Pose2D(11.0, 20.0), 3_400_000_000, 3_400_000_000)
    ages = state.pose_ages(3_500_000_000)
    assert [d for d, _ in ages.recovered] == ['uav1'] and ages.stale == [] and ages.status_due
    assert not state.pose_ages(5_000_000_000).status_due   # all fresh: nothing more


def test_handover_latency_follows_the_clock_rate_and_the_ladder_its_own_latency():
    """At 4x the handover is 4x the wall latency ahead, the ladder's further; jumps reset."""
    values = {spec.name: spec.default for spec in PARAMETERS}
    state = ReplannerState(settings_from_values(values), 0)
    floor = values['handover_latency_s']
    assert state.clock_rate() == 1.0 and state.latency_s() == pytest.approx(floor)
    state.mark_clocks(0, 0)
    state.mark_clocks(4 * NS_PER_S, NS_PER_S)        # one second apart: too short to tell
    assert state.clock_rate() == 1.0
    state.mark_clocks(12 * NS_PER_S, 3 * NS_PER_S)   # a tick-free 3 s: 4x
    assert state.clock_rate() == pytest.approx(4.0)
    assert state.latency_s() == pytest.approx(4.0 * floor)
    assert state.ladder_latency_s() == pytest.approx(4.0 * FIRST_LADDER_LATENCY_S)
    quick_s, budget_s = state.quick_ladder()
    assert quick_s == pytest.approx(4.0 * QUICK_LADDER_S)        # on the node clock
    assert budget_s == pytest.approx(QUICK_LADDER_S - FIRST_POST_LATENCY_S)   # wall time
    state.published(None, 12 * NS_PER_S, None, 0.05, ladder_latency_s=1.0, ladder=LADDER_AGAIN,
                    post_s=0.02)
    assert state.latency_s() == pytest.approx(4.0 * floor)     # the ladder's not counted
    assert state.ladder_latency_s() == pytest.approx(4.0 * LATENCY_FACTOR * 1.0)
    assert state.quick_ladder()[1] == pytest.approx(QUICK_LADDER_S - LATENCY_FACTOR * 0.02)
    state.published(None, 12 * NS_PER_S, None, 0.3, ladder_latency_s=0.1, ladder=LADDER_QUICK)
    assert state.latency_s() == pytest.approx(4.0 * floor)     # nor the quick ladder's
    assert state.ladder_latency_s() == pytest.approx(4.0 * LATENCY_FACTOR * 1.0)
    state.mark_clocks(NS_PER_S, 4 * NS_PER_S)         # the clock went back (a bag loops)
    assert state.clock_rate() == 1.0
    state.mark_clocks(5 * NS_PER_S, 6 * NS_PER_S)     # 2x from there
    assert state.clock_rate() == pytest.approx(2.0)
    state.mark_clocks(900 * NS_PER_S, 6 * NS_PER_S + NS_PER_S // 10)   # a jump ahead
    assert state.clock_rate() == 1.0


def test_a_full_replan_cut_short_gives_the_next_one_more_time():
    """A full replan slower than expected is measured too, or it would never be given time."""
    values = {spec.name: spec.default for spec in PARAMETERS}
    state = ReplannerState(settings_from_values(values), 0)
    floor = values['handover_latency_s']
    full_budget = state.urgent_reflex()[2]
    assert full_budget == pytest.approx(floor - FIRST_POST_LATENCY_S)
    state.full_replan_cut(0.29)       # cut short after 0.29 s: it needs more than that
    expected = LATENCY_FACTOR * (0.29 + FIRST_POST_LATENCY_S)
    assert state.latency_s() == pytest.approx(expected)
    assert state.urgent_reflex()[2] == pytest.approx(expected - FIRST_POST_LATENCY_S)
    state.full_replan_cut(expected)   # again: 1.5 x more each time, until one is on time
    longer = LATENCY_FACTOR * (expected + FIRST_POST_LATENCY_S)
    assert state.latency_s() == pytest.approx(longer)
    state.published(None, 0, None, 0.6 * longer, ladder=LADDER_REFLEX)   # a ladder's: not yet
    assert state.latency_s() == pytest.approx(longer)
    state.published(None, 0, None, 0.1)         # a full replan published in 0.1 s: measured
    assert state.latency_s() == pytest.approx(floor)


def test_a_pose_gets_its_speed_from_the_stamps_and_keeps_it_within_one_clock_tick():
    """Poses of a drone at 15 m/s: the speed from their stamps, kept for a repeated stamp."""
    values = {spec.name: spec.default for spec in PARAMETERS}
    state = ReplannerState(settings_from_values(values), 0)
    state.set_pose('uav1', Pose2D(0.0, 0.0, 0.0), 0, 0, stamp_ns=NS_PER_S)
    # arrives within the same tick of a simulated clock (node time unchanged): the stamp counts
    state.set_pose('uav1', Pose2D(3.0, 0.0, 0.0), 1, 0, stamp_ns=NS_PER_S + NS_PER_S // 5)
    assert state.poses['uav1'].speed_mps == pytest.approx(15.0)
    state.set_pose('uav1', Pose2D(3.0, 0.0, 0.0), 2, 0, stamp_ns=NS_PER_S + NS_PER_S // 5)
    assert state.poses['uav1'].speed_mps == pytest.approx(15.0)   # not a drone at rest
    state.set_pose('uav1', Pose2D(6.0, 0.0, 0.0), 3, 2 * NS_PER_S // 5)   # no stamp: arrival
    assert state.poses['uav1'].speed_mps is None      # an arrival time vs a stamp: unknown
