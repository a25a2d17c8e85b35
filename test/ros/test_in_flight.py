"""
The replanner in flight, over real rclpy and DDS: mission clock, holds, Odometry input.

- The mission clock (what ``horizon_s`` counts from) starts with the first
  motion of a drone (``mission_clock: first_motion``) or with ``~/start``
  (``service``): drones that wait on the ground keep the full horizon.
- Drones that hold (no plan reaches their goals) are planned again every
  ``retry_period_s`` until they fly to their goals.
- With ``pose_input: odometry`` the node takes ``/<drone>/odom``
  (nav_msgs/Odometry, speed from its body-frame twist): a replan starts from
  that state; a bad Odometry is rejected with a WARN naming the topic.

Each test runs its own replanner and probe (:class:`~formation_planner_ros.evaluation.rig.Rig`)
in its own rclpy Context; every wait has a deadline.
"""

import math
import time

from diagnostic_msgs.msg import DiagnosticStatus
from formation_planner_ros.core.model import Pose2D, STRIKE, Threat
from formation_planner_ros.core.replan import (
    ahead, LADDER_AGAIN, LADDER_QUICK, LADDER_REFLEX, LADDER_URGENT)
from formation_planner_ros.evaluation.rig import (
    DRONES, FaultyPlanner, min_distance, ON_PATH, Rig, STARTS, TIMEOUT_S)
from formation_planner_ros.evaluation.ros_harness import spin_until
from formation_planner_ros.ros.conversions import diagnostic_values, path_to_arrays, time_to_ns
from formation_planner_ros.ros.replanner import DIAG_INPUT, DIAG_PLAN
from formation_planner_ros.ros.replanner_state import FIRST_LADDER_LATENCY_S
import numpy as np
import pytest
from rclpy.parameter import Parameter

#: Mission time T of these tests [s]: scenario 1's longest leg (2273 m) needs
#: 91 s at max_speed_mps 25 m/s, so that T is met (not the dynamic limits).
HORIZON_S = 120.0
#: Heading of the drones towards their goals (ENU) [rad].
HEADING = 0.88
#: How far the drones move to start the mission clock (more than its 2 m) [m].
MOVE_M = 3.0
#: Forward speed of the drones in the Odometry tests [m/s].
SPEED_MPS = 12.0
#: A zone popping up across uav1's way: its edge this far ahead [m] of the drone flying
#: at this speed [m/s] (a turn at speed crosses it, braking does not), and its radius [m].
CLOSE_EDGE_M, CLOSE_SPEED_MPS, CLOSE_RADIUS_M = 45.0, 15.0, 50.0
#: The ladder steps after a failed full replan (core.replan).
LADDER_STEPS = ('partial', 'priority', 'evasive', 'unavoidable', 'hold')


def _horizon_rig(ros_context, mission_clock: str) -> Rig:
    return Rig(ros_context, overrides=[Parameter('horizon_s', value=HORIZON_S),
                                       Parameter('mission_clock', value=mission_clock)])


def _duration_s(path) -> float:
    """Return the time [s] from a path's first pose to its last (its arrival)."""
    t, _, _ = path_to_arrays(path)
    return float(t[-1])


def _replan(rig: Rig):
    """Call ~/replan; return ``(paths, values of its plan status)``."""
    count = rig.publications()
    mark = rig.mark()
    response = rig.replan()
    assert response.success, response.message
    paths = rig.wait_paths(count + 1)
    status = rig.wait_status(DIAG_PLAN, mark, lambda s: diagnostic_values(s).get('trigger')
                             == 'service' and s.level != DiagnosticStatus.ERROR)
    return paths, diagnostic_values(status)


def _on_the_ground(rig: Rig, seconds: float, positions=None) -> None:
    """Spin for ``seconds`` [s] while the probe republishes still poses (10 per second)."""
    positions = positions or STARTS
    last = [0.0]

    def publish() -> bool:
        if time.monotonic() - last[0] >= 0.1:
            last[0] = time.monotonic()
            for drone in DRONES:
                rig.publish_pose(drone, *positions[drone], heading=HEADING)
        return False

    spin_until(rig.executor, publish, seconds)


def _moved() -> dict:
    """Return every drone's start moved by :data:`MOVE_M` along :data:`HEADING` [m]."""
    return {d: (x + MOVE_M * math.cos(HEADING), y + MOVE_M * math.sin(HEADING))
            for d, (x, y) in STARTS.items()}


def _arrival_stamps_s(paths) -> list:
    return [time_to_ns(p.poses[-1].header.stamp) * 1e-9 for p in paths.values()]


def test_drones_waiting_on_the_ground_keep_the_full_horizon_until_they_move(ros_context):
    with _horizon_rig(ros_context, 'first_motion') as rig:
        first = rig.wait_paths(1)
        values = diagnostic_values(rig.statuses(DIAG_PLAN)[-1])
        latency = float(values['handover_in_s'])
        assert float(values['horizon_s']) == HORIZON_S
        assert _duration_s(first['uav1']) == pytest.approx(HORIZON_S + latency, abs=0.1)
        # ~3 s on the ground (the start poses again and again): the clock does not run
        _on_the_ground(rig, 3.0)
        paths, values = _replan(rig)
        assert float(values['horizon_s']) == HORIZON_S, values
        for drone, path in paths.items():
            assert _duration_s(path) == pytest.approx(
                HORIZON_S + float(values['handover_in_s']), abs=0.1), drone
        # the drones move (> 2 m): the clock starts; T counts from then, not from the start
        moved_s = time.time()
        _on_the_ground(rig, 0.3, _moved())
        paths, values = _replan(rig)
        assert HORIZON_S - 1.5 < float(values['horizon_s']) < HORIZON_S, values
        for arrival in _arrival_stamps_s(paths):
            assert arrival == pytest.approx(moved_s + HORIZON_S, abs=0.5)
        # later replans keep that arrival: the horizon shrinks with the mission time
        _on_the_ground(rig, 1.0, _moved())
        paths, values = _replan(rig)
        assert float(values['horizon_s']) < HORIZON_S - 1.0, values
        for arrival in _arrival_stamps_s(paths):
            assert arrival == pytest.approx(moved_s + HORIZON_S, abs=0.5)


def test_with_mission_clock_service_only_start_starts_the_clock(ros_context):
    with _horizon_rig(ros_context, 'service') as rig:
        rig.wait_paths(1)
        _on_the_ground(rig, 0.5, _moved())   # motion does not start this clock
        _, values = _replan(rig)
        assert float(values['horizon_s']) == HORIZON_S, values
        started_s = time.time()
        response = rig.start_mission()
        assert response.success and 'mission clock started' in response.message, response
        again = rig.start_mission()
        assert not again.success and 'runs already' in again.message, again
        _on_the_ground(rig, 2.0, _moved())
        paths, values = _replan(rig)
        assert HORIZON_S - 3.5 < float(values['horizon_s']) < HORIZON_S - 2.0, values
        for arrival in _arrival_stamps_s(paths):
            assert arrival == pytest.approx(started_s + HORIZON_S, abs=0.5)


# ----------------------------------------------------------------------- odometry

def _odometry_rig(ros_context) -> Rig:
    return Rig(ros_context, overrides=[Parameter('pose_input', value='odometry')])


def _fly_off_the_plan(rig: Rig, speed_mps: float = SPEED_MPS, off_m: float = 100.0) -> dict:
    """Publish every drone ``off_m`` [m] off its path at ``speed_mps``; return the positions."""
    positions = {d: (x + off_m, y + off_m) for d, (x, y) in STARTS.items()}
    for drone, (x, y) in positions.items():
        rig.publish_odometry(drone, x, y, HEADING, forward_mps=speed_mps)

    def taken():
        poses = rig.replanner.poses
        return all(d in poses and poses[d].x == positions[d][0] for d in DRONES)

    assert spin_until(rig.executor, taken, TIMEOUT_S)
    return positions


def test_odometry_gives_the_state_a_replan_starts_from(ros_context):
    with _odometry_rig(ros_context) as rig:
        rig.wait_paths(1)
        assert rig.probe.count_subscribers('/uav1/pose') == 0
        positions = _fly_off_the_plan(rig)
        pose = rig.replanner.poses['uav1']
        assert (pose.heading_rad, pose.speed_mps) == (pytest.approx(HEADING), SPEED_MPS)
        paths, values = _replan(rig)
        latency = float(values['handover_in_s'])
        for drone, (x, y) in positions.items():
            # the handover state: the measured one, flown straight on to the handover
            expected = ahead(Pose2D(x, y, HEADING, SPEED_MPS), latency)
            state = rig.replanner.planned_from[drone]
            assert (state.x, state.y) == (pytest.approx(expected.x), pytest.approx(expected.y))
            assert state.speed_mps == pytest.approx(SPEED_MPS)
            # the plan flies on from it with the drone's velocity: the first pose after
            # the handover is where the drone gets flying straight on at 12 m/s
            t, xy, _ = path_to_arrays(paths[drone])
            k = int(np.searchsorted(t, latency + 1e-6))
            on = ahead(expected, t[k] - latency)
            assert math.dist(xy[k], (on.x, on.y)) < 0.5, (drone, xy[k], on)
            v = (xy[k + 1] - xy[k]) / (t[k + 1] - t[k])
            assert math.hypot(*v) == pytest.approx(SPEED_MPS, abs=1.5), drone
            assert math.atan2(v[1], v[0]) == pytest.approx(HEADING, abs=0.05), drone


def test_a_path_from_odometry_starts_where_the_drone_is_with_its_velocity(ros_context):
    with _odometry_rig(ros_context) as rig:
        rig.wait_paths(1)
        published_s = time.time()
        positions = _fly_off_the_plan(rig)
        paths, _ = _replan(rig)
        for drone, (x, y) in positions.items():
            t, xy, _ = path_to_arrays(paths[drone])
            # where the drone is at the first stamp: at most its pose flown on since then
            flown_m = SPEED_MPS * (time_to_ns(paths[drone].poses[0].header.stamp) * 1e-9
                                   - published_s)
            assert math.dist(xy[0], (x, y)) <= flown_m + 0.5, (drone, xy[0], (x, y))
            v = (xy[1] - xy[0]) / (t[1] - t[0])
            assert math.hypot(*v) == pytest.approx(SPEED_MPS, abs=1.5), (drone, v)
            assert math.atan2(v[1], v[0]) == pytest.approx(HEADING, abs=0.05), drone


def test_a_bad_odometry_is_rejected_with_a_warn_naming_its_topic(ros_context):
    with _odometry_rig(ros_context) as rig:
        rig.wait_paths(1)
        positions = _fly_off_the_plan(rig)
        before = rig.replanner.poses['uav2']
        count = rig.settle()
        mark = rig.mark()
        msg = rig.publish_odometry('uav2', positions['uav2'][0] + 5.0, positions['uav2'][1],
                                   HEADING, forward_mps=math.nan)
        assert math.isnan(msg.twist.twist.linear.x)
        status = rig.wait_status(f'{DIAG_INPUT} poses', mark,
                                 lambda s: '/uav2/odom' in s.message)
        assert status.level == DiagnosticStatus.WARN
        assert 'twist (nan' in status.message and 'is not finite' in status.message, status
        rig.spin(0.3)
        assert rig.replanner.poses['uav2'] == before
        assert rig.publications() == count


def test_a_zone_too_close_for_the_full_replan_gets_a_degraded_plan_handed_over_later(
        ros_context):
    """The full replan cannot turn away in time; a ladder step answers, from a later handover."""
    with _odometry_rig(ros_context) as rig:
        rig.wait_paths(1)
        # measured just now: the node flies the poses on from when they were taken
        positions = _fly_off_the_plan(rig, CLOSE_SPEED_MPS, off_m=101.0)
        x, y = positions['uav1']
        ahead_m = CLOSE_EDGE_M + CLOSE_RADIUS_M
        centre = (x + ahead_m * math.cos(HEADING), y + ahead_m * math.sin(HEADING))
        count, mark = rig.publications(), rig.mark()
        rig.publish_threats([Threat('close', STRIKE, centre, CLOSE_RADIUS_M)])
        paths = rig.wait_paths(count + 1)
        status = rig.wait_status(DIAG_PLAN, mark, lambda s: 'step' in diagnostic_values(s))
        values = diagnostic_values(status)
        assert values['step'] in LADDER_STEPS, values
        # it gives nothing up here: no relaxation, nothing unavoidable
        assert status.level == DiagnosticStatus.OK and not values.get('unavoidable'), values
        # off their plans, the drones get no reflex: the ladder plans them, and one that
        # starts again hands over as late as it is expected to take (wall clock: rate 1)
        assert values['ladder'] in (LADDER_QUICK, LADDER_AGAIN), values
        latency = float(values['handover_in_s'])
        if values['ladder'] == LADDER_AGAIN:
            assert latency >= FIRST_LADDER_LATENCY_S - 1e-6, values
        state = rig.replanner.planned_from['uav1']
        expected = ahead(Pose2D(x, y, HEADING, CLOSE_SPEED_MPS), latency)
        assert (state.x, state.y) == (pytest.approx(expected.x), pytest.approx(expected.y))
        t, xy, _ = path_to_arrays(paths['uav1'])
        k = int(np.searchsorted(t, latency + 1e-6))
        on = ahead(expected, t[k] - latency)
        assert math.dist(xy[k], (on.x, on.y)) < 0.5, (xy[k], on)    # on with its velocity
        gap = np.hypot(xy[:, 0] - centre[0], xy[:, 1] - centre[1]).min()
        assert gap > CLOSE_RADIUS_M, gap                           # it keeps out


def test_a_failed_full_replan_brakes_the_drones_bound_for_the_zone_at_once_then_refines(
        ros_context):
    """The reflex comes first (the drones bound for the zone hold), a full answer at once."""
    planner = FaultyPlanner()
    with Rig(ros_context, planner=planner) as rig:
        first = rig.wait_paths(1)
        bound = [d for d, path in first.items()
                 if min_distance(path, ON_PATH.center) < ON_PATH.radius]
        assert bound, 'ON_PATH lies across the first plan'
        planner.mode = 'no-full'
        count, mark = rig.publications(), rig.mark()
        rig.publish_threats([ON_PATH])
        rig.wait_paths(count + 2)          # the reflex, then the refined plan

        def plan_statuses():
            return [diagnostic_values(s) for s in rig.statuses(DIAG_PLAN, mark)
                    if 'step' in diagnostic_values(s)]

        assert spin_until(rig.executor, lambda: len(plan_statuses()) >= 2, TIMEOUT_S)
        reflex, refined = plan_statuses()[:2]
        assert (reflex['step'], reflex['ladder']) == ('hold', 'reflex'), reflex
        assert sorted(reflex['kept'].split(', ')) == sorted(set(DRONES) - set(bound)), reflex
        # the refinement follows at once (not a replan period later) and holds no drone
        assert refined['trigger'] == 'refine', refined
        assert refined['ladder'] in (LADDER_QUICK, LADDER_AGAIN), refined
        assert refined['step'] != 'hold', refined
        paths = rig.wait_paths(count + 2)
        for drone, path in paths.items():
            assert min_distance(path, ON_PATH.center) >= ON_PATH.radius, drone
            _, xy, _ = path_to_arrays(path)
            assert math.dist(xy[-1], rig.replanner.settings.goal_of(drone)) < 1.0, drone


def _zone_just_ahead(path) -> Threat:
    """Return a zone of radius 15 m across ``path``, its edge 25 m along it."""
    _, xy, _ = path_to_arrays(path)
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    k = int(np.searchsorted(along, 25.0))
    heading = np.arctan2(*(xy[k + 1] - xy[k])[::-1])
    radius = 15.0
    centre = xy[k] + radius * np.array([math.cos(heading), math.sin(heading)])
    return Threat('ahead', STRIKE, (float(centre[0]), float(centre[1])), radius)


def _plan_statuses(rig: Rig, mark) -> list:
    return [diagnostic_values(s) for s in rig.statuses(DIAG_PLAN, mark)
            if 'step' in diagnostic_values(s)]


def test_drones_that_hold_are_planned_again_until_they_fly_to_their_goals(ros_context):
    """A plan that leaves drones hovering is retried every retry_period_s, not left as is."""
    planner = FaultyPlanner()
    with Rig(ros_context, planner=planner,
             overrides=[Parameter('retry_period_s', value=0.3)]) as rig:
        zone = _zone_just_ahead(rig.wait_paths(1)['uav1'])
        planner.mode = 'fail'           # only the reflexes and the holds answer
        mark = rig.mark()
        rig.publish_threats([zone])
        assert spin_until(rig.executor, lambda: any(
            s.get('ladder') in (LADDER_URGENT, LADDER_REFLEX) and s.get('step') == 'hold'
            for s in _plan_statuses(rig, mark)), TIMEOUT_S)
        assert spin_until(rig.executor, lambda: len(rig.statuses(DIAG_PLAN, mark)) >= 3,
                          TIMEOUT_S), 'the held drones are planned again, and again'
        planner.mode = 'ok'
        count = rig.publications()
        assert spin_until(rig.executor, lambda: any(
            s.get('step') not in (None, 'hold') and s.get('trigger') != 'refine'
            for s in _plan_statuses(rig, mark)), TIMEOUT_S)
        for drone, path in rig.wait_paths(count + 1).items():
            _, xy, _ = path_to_arrays(path)
            assert math.dist(xy[-1], rig.replanner.settings.goal_of(drone)) < 1.0, drone
            assert min_distance(path, zone.center) >= zone.radius, drone


def test_a_new_zone_across_the_flights_cuts_the_running_replan_short(ros_context):
    """The replan that cannot know the zone is dropped; the next one starts at once."""
    planner = FaultyPlanner()
    with Rig(ros_context, planner=planner) as rig:
        first = rig.wait_paths(1)
        zone = _zone_just_ahead(first['uav1'])
        far = Threat('far', STRIKE, (1950.0, 50.0), 20.0)       # across no flight
        assert all(min_distance(p, far.center) > far.radius + 100.0 for p in first.values())
        planner.mode = 'slow'           # the next plan takes a second longer
        count, mark = rig.publications(), rig.mark()
        rig.publish_threats([far])
        assert spin_until(rig.executor, planner.slowed.is_set, TIMEOUT_S)
        rig.publish_threats([far, zone])     # while it plans: a zone just ahead of uav1
        paths = rig.wait_paths(count + 1)
        assert spin_until(rig.executor, lambda: _plan_statuses(rig, mark), TIMEOUT_S)
        statuses = _plan_statuses(rig, mark)
        assert statuses[0]['trigger'] == 'preempt', statuses
        assert int(statuses[0]['threats']) == 2, statuses[0]
        assert rig.replanner.stats['preempted'] == 1
        for drone, path in paths.items():
            assert min_distance(path, zone.center) >= zone.radius, drone
        assert spin_until(rig.executor, lambda: rig.replanner.idle, TIMEOUT_S)
        assert rig.replanner.stats['preempted'] == 1    # its own ones ran to their ends
