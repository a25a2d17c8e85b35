"""
Replanning in flight (formation_planner_ros.core.replan): every pop-up gets a safe answer.

The formation flies the paper's scenario 1; zones pop up across its paths.
Each test judges the flown (spliced) curves itself: continuity at the
handover, the zones, d_min; and the independent safety gate judges the plan.
"""

import dataclasses
import math
import pathlib
import time

from formation_planner_ros.core import geometry, load_scenario
from formation_planner_ros.core import replan as replan_module
from formation_planner_ros.core.curves import Accelerating, Shifted, Spliced, Straight
from formation_planner_ros.core.escape import BrakeTurn, STOP, way_out
from formation_planner_ros.core.model import (
    DETECTION, Drone, Pose2D, RELAX_ARRIVAL, RELAX_GOAL, STRIKE, Threat)
from formation_planner_ros.core.planner import plan
from formation_planner_ros.core.reach import disc_covered, PROOF_TAUS_S, proven_unavoidable
from formation_planner_ros.core.replan import (
    _comes_within, _hold_one, _keep_one, _swerves, _through_one, ahead as ahead_of)
from formation_planner_ros.core.replan import (
    bound_for, BRAKE_SHARES, Committed, LADDER_AGAIN, LADDER_QUICK, LADDER_REFLEX, LADDER_URGENT,
    LadderSlot, replan, STEP_EVASIVE, STEP_FULL, STEP_HOLD, STEP_UNAVOIDABLE,
    SWERVE_CLEARANCE_M, SWERVE_ON_S, SWERVE_TRIES, touched)
from formation_planner_ros.core.result import CUT_SHORT, FAIL_TIMEOUT, STATUS_FAILED
from formation_planner_ros.core.speed_profile import Limits
from formation_planner_ros.evaluation.closed_loop import run_mission
from formation_planner_ros.safety import safety_gate
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

SCENARIO = dataclasses.replace(load_scenario(
    pathlib.Path(__file__).resolve().parents[2] / 'config' / 'scenarios' /
    'paper_scenario1.yaml'), threats=())


def first_plan():
    out = replan(SCENARIO, None, 0.0, seed=1)
    assert out.ok and out.step == STEP_FULL
    return Committed(out.flown, 0.0)


def ahead(committed, drone, at_s, distance_m):
    """Return the point ``distance_m`` [m] ahead of ``drone`` along its committed flight."""
    rest = committed.rest(drone, at_s)
    t, xy = rest.sample(0.1)
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    return xy[int(np.searchsorted(along, distance_m))]


def judge(out, world, committed, handover):
    """Check a replan as a user would: gate, continuity, zones after the pop-up, d_min."""
    assert out.ok, out.plan.failure
    states = {d.id: committed.state(d.id, handover) for d in world.drones}
    violations, _ = safety_gate(out.plan, world, states, 1e9)
    assert violations == [], violations
    for drone, curve in out.flown.items():
        t = handover - out.start_s
        before = committed.curves[drone]
        for eps in (1e-6, 1e-3):
            np.testing.assert_allclose(curve(np.array([t + eps]))[0],
                                       before(np.array([t]))[0], atol=0.02 + 20.0 * eps)
        dv = curve.velocity(np.array([t + 1e-6]))[0] - before.velocity(np.array([t - 1e-6]))[0]
        assert math.hypot(*dv) < 1e-3, (drone, dv)       # no jump in velocity at the splice
        for c in (curve, Shifted(curve, t)):     # the audit's one-lookup answers
            t_all = np.linspace(-1.0, c.arrival_s + 1.0, 999)
            for got, want in zip(c.kinematics(t_all), (c(t_all), c.velocity(t_all),
                                                       c.acceleration(t_all))):
                np.testing.assert_allclose(got, want, atol=1e-9)
    return states


def zone_ahead(committed, drone, at_s, edge_m, radius_m=150.0):
    """Return the scenario with a zone popping up ``edge_m`` [m] straight ahead of ``drone``."""
    state = committed.state(drone, at_s)
    heading = np.array([math.cos(state.heading_rad), math.sin(state.heading_rad)])
    centre = np.array([state.x, state.y]) + (edge_m + radius_m) * heading
    return dataclasses.replace(SCENARIO, threats=(Threat('pop', STRIKE, tuple(centre),
                                                         radius_m, at_s - 0.3),))


def no_full_plan(scenario, **kwargs):
    """Plan as the planner does, but fail a plan of all four drones (a hard pop-up's)."""
    if len(scenario.drones) == len(SCENARIO.drones):
        return dataclasses.replace(plan(scenario, **kwargs), status=STATUS_FAILED,
                                   failure='failed for the test', drones=())
    return plan(scenario, **kwargs)


def test_a_pop_up_across_a_path_is_avoided_with_a_continuous_handover():
    committed = first_plan()
    centre = ahead(committed, 'uav1', 30.0, 400.0)
    zone = Threat('pop', STRIKE, tuple(centre), 90.0, 30.0)
    world = dataclasses.replace(SCENARIO, threats=(zone,))
    assert 'uav1' in touched(world, committed, 30.3)
    out = replan(world, committed, 30.3, seed=2, horizon_s=SCENARIO.horizon_s - 30.3)
    judge(out, world, committed, 30.3)
    for drone, curve in out.flown.items():
        t = np.linspace(30.3, curve.arrival_s, 5000)
        xy = curve(t)
        assert np.hypot(xy[:, 0] - centre[0], xy[:, 1] - centre[1]).min() > 90.0, drone


def test_only_the_drones_a_change_touches_are_touched():
    committed = first_plan()
    centre = ahead(committed, 'uav4', 40.0, 300.0)
    zone = Threat('pop', STRIKE, tuple(centre), 40.0, 40.0)
    world = dataclasses.replace(SCENARIO, threats=(zone,))
    hit = touched(world, committed, 40.3)
    assert 'uav4' in hit and len(hit) < 4
    for drone in [d.id for d in SCENARIO.drones if d.id not in hit]:
        t, xy = committed.rest(drone, 40.3).sample(0.1)
        assert np.hypot(xy[:, 0] - centre[0], xy[:, 1] - centre[1]).min() > 40.0
    moved = dataclasses.replace(SCENARIO, drones=tuple(
        dataclasses.replace(d, goal=(d.goal[0] - 50.0, d.goal[1])) if d.id == 'uav2' else d
        for d in SCENARIO.drones))
    assert touched(moved, committed, 40.3) == ['uav2']


def test_a_zone_too_close_to_turn_away_from_is_stopped_for_or_crossed_by_the_shortest_way():
    committed = first_plan()
    state = committed.state('uav2', 50.0)
    heading = np.array([math.cos(state.heading_rad), math.sin(state.heading_rad)])
    # the edge 12 m ahead at ~15 m/s: no stop (22 m), no turn (radius 56 m) avoids it
    centre = np.array([state.x, state.y]) + (12.0 + 150.0) * heading
    zone = Threat('pop', STRIKE, tuple(centre), 150.0, 49.7)
    world = dataclasses.replace(SCENARIO, threats=(zone,))
    out = replan(world, committed, 50.0, seed=4, horizon_s=100.0)
    judge(out, world, committed, 50.0)
    assert out.step == STEP_UNAVOIDABLE
    uav2 = out.plan.drone('uav2')
    assert uav2.unavoidable == ('pop',)
    assert any('cannot keep out of strike zone pop ' in w for w in out.plan.warnings)
    v = committed.curves['uav2'].velocity(np.array([50.0]))[0]
    assert proven_unavoidable(np.array([state.x, state.y]), v, zone, SCENARIO.max_accel_mps2)
    assert 'uav2: proven unavoidable: no flight from its state keeps out of every strike ' \
        'zone' in out.plan.warnings
    # 35 m ahead it can brake to a stop in time: then it must not enter it
    centre = np.array([state.x, state.y]) + (35.0 + 150.0) * heading
    zone = Threat('pop', STRIKE, tuple(centre), 150.0, 49.7)
    world = dataclasses.replace(SCENARIO, threats=(zone,))
    out = replan(world, committed, 50.0, seed=4, horizon_s=100.0)
    judge(out, world, committed, 50.0)
    assert out.step == STEP_EVASIVE and not out.plan.drone('uav2').unavoidable


def inside_stretches(curve, zone, dt=0.01):
    """Return how many times ``curve`` is inside ``zone`` (stretches of samples), and its depth."""
    t = np.arange(0.0, curve.arrival_s + dt, dt)
    depth = zone.radius - np.hypot(*(curve(t) - np.asarray(zone.center)).T)
    inside = depth > 0.0
    return int(inside[0]) + int((inside[1:] & ~inside[:-1]).sum()), float(depth.max())


def test_a_zone_over_a_drones_goal_stops_it_outside_instead_of_keeping_its_flight_into_it():
    """No plan reaches a goal inside a strike zone: the drone brakes and holds outside it."""
    committed = first_plan()
    goal = next(d.goal for d in SCENARIO.drones if d.id == 'uav2')
    zone = Threat('over_goal', STRIKE, (goal[0] + 2.0, goal[1]), 40.0, 59.7)
    world = dataclasses.replace(SCENARIO, threats=(zone,))
    assert inside_stretches(committed.rest('uav2', 60.0), zone)[1] > 30.0    # as it flies now
    out = replan(world, committed, 60.0, seed=3, horizon_s=SCENARIO.horizon_s - 60.0)
    judge(out, world, committed, 60.0)
    assert out.step == STEP_HOLD and out.plan.held == ('uav2',)
    assert inside_stretches(Shifted(out.flown['uav2'], 60.0), zone)[0] == 0
    # one hovering at its goal when the zone pops up over it leaves it, then holds
    at = committed.curves['uav2'].arrival_s + 5.0
    out = replan(world, committed, at, seed=3, horizon_s=10.0)
    assert out.ok and out.plan.held == ('uav2',), out.plan.failure
    assert out.plan.drone('uav2').caught_in == ('over_goal',)
    assert safety_gate(out.plan, world, out.states, 10.0)[0] == []
    flight = Shifted(out.flown['uav2'], at)
    assert inside_stretches(flight, zone)[0] == 1
    assert math.dist(flight.end_xy, zone.center) > zone.radius


def test_a_drone_crossing_out_of_its_zone_never_flies_back_into_it():
    """The lead-in with least length in new zones, unless its stop re-enters the zone it left."""
    committed = first_plan()
    a = Threat('A', STRIKE, (1240.5782031177732, 1301.1073200684264), 86.08684302174382, 0.0)
    b = Threat('B', STRIKE, (1253.6522914417046, 1496.5543150857472), 100.8388476739815, 0.0)
    world = dataclasses.replace(SCENARIO, threats=(a, b))
    state = committed.state('uav1', 109.08)      # just inside A, flying out towards B
    one = _through_one(world, 'uav1', state, [])
    assert one is not None and one.drones[0].caught_in == ('A',)
    flight = one.drones[0].trajectory
    assert [inside_stretches(flight, z)[0] for z in (a, b)] == [1, 1]
    alone = dataclasses.replace(world, drones=tuple(d for d in world.drones if d.id == 'uav1'))
    assert safety_gate(one, alone, {'uav1': state}, 1e9)[0] == []


def test_flights_longer_than_a_strict_l_max_are_not_kept():
    """L_max may not be given up: the ladder keeps no flight over it, the replan says why."""
    committed = first_plan()
    world = dataclasses.replace(
        SCENARIO, max_path_length_m=100.0,
        planner=dataclasses.replace(SCENARIO.planner, relax=()),
        drones=tuple(dataclasses.replace(d, goal=(d.goal[0] + 50.0, d.goal[1]))
                     if d.id == 'uav1' else d for d in SCENARIO.drones))
    out = replan(world, committed, 50.0, seed=3, horizon_s=100.0)
    assert not out.ok and out.plan.failure_code == 'path_length', out.plan.failure
    assert 'exceeds L_max 100 m' in out.plan.failure


def test_flights_late_for_a_strict_horizon_are_not_kept():
    """The arrival may not be given up: no late flight is kept, the replan says why."""
    committed = first_plan()
    world = dataclasses.replace(
        SCENARIO, planner=dataclasses.replace(SCENARIO.planner, relax=()),
        drones=tuple(dataclasses.replace(d, goal=(d.goal[0] + 50.0, d.goal[1]))
                     if d.id == 'uav1' else d for d in SCENARIO.drones))
    out = replan(world, committed, 50.0, seed=3, horizon_s=30.0)
    assert not out.ok and out.plan.failure_code == 'horizon', out.plan.failure


def test_the_ladder_hands_over_later_when_the_caller_says_it_takes_longer():
    """A replan past the full step plans from the later handover; the full step never asks."""
    committed = first_plan()
    calls = []

    def later(phase):
        """Hand the ladder over at 50.4 s; offer no reflex (a caller may skip a phase)."""
        calls.append(phase)
        return None if phase in (LADDER_URGENT, LADDER_REFLEX) else LadderSlot(50.4, 99.5)

    world = zone_ahead(committed, 'uav2', 50.0, 35.0)
    out = replan(world, committed, 50.0, seed=4, horizon_s=100.0, ladder_handover=later)
    assert calls == [LADDER_URGENT, LADDER_REFLEX, LADDER_QUICK] and out.ladder == LADDER_QUICK
    assert out.step != STEP_FULL
    assert out.handover_s == 50.4 and out.horizon_s == 99.5     # the caller's horizon
    states = judge(out, world, committed, 50.4)    # continuous at the later handover
    assert out.states['uav2'] == states['uav2']
    far = ahead(committed, 'uav1', 30.0, 400.0)
    world = dataclasses.replace(SCENARIO, threats=(Threat('pop', STRIKE, tuple(far), 90.0,
                                                          30.0),))
    out = replan(world, committed, 30.3, seed=2, horizon_s=100.0, ladder_handover=later)
    assert out.step == STEP_FULL and out.handover_s == 30.3 and len(calls) == 3
    assert out.ladder is None


def test_a_quick_ladder_out_of_time_starts_again_from_a_later_handover():
    """The quick ladder's answer counts only on time; out of time, it plans again from later."""
    committed = first_plan()
    world = zone_ahead(committed, 'uav2', 50.0, 35.0)
    calls = []

    def slots(budget_s):
        def slot(phase):
            if phase in (LADDER_URGENT, LADDER_REFLEX):
                return None
            calls.append(phase)
            return (LadderSlot(50.2, 99.7, budget_s) if phase == LADDER_QUICK
                    else LadderSlot(50.9, 99.0))
        return slot

    out = replan(world, committed, 50.0, seed=4, horizon_s=100.0, ladder_handover=slots(0.0))
    assert calls == [LADDER_QUICK, LADDER_AGAIN] and out.ok, out.plan.failure
    assert out.ladder == LADDER_AGAIN and out.handover_s == 50.9 and out.horizon_s == 99.0
    states = judge(out, world, committed, 50.9)         # from the later state, continuous
    assert out.states['uav2'] == states['uav2']
    calls.clear()
    quick = replan(world, committed, 50.0, seed=4, horizon_s=100.0,
                   ladder_handover=slots(60.0))
    assert calls == [LADDER_QUICK] and quick.ladder == LADDER_QUICK
    assert quick.handover_s == 50.2
    judge(quick, world, committed, 50.2)
    # a quick answer that comes after its budget is late for its handover: again
    calls.clear()

    def slow(scenario, **kwargs):
        if len(scenario.drones) < len(SCENARIO.drones):
            time.sleep(0.06)        # every ladder attempt ends past the 0.05 s budget
        return plan(scenario, **kwargs)

    late = replan(world, committed, 50.0, seed=4, horizon_s=100.0, plan_fn=slow,
                  ladder_handover=slots(0.05))
    assert calls == [LADDER_QUICK, LADDER_AGAIN] and late.ok
    assert late.ladder == LADDER_AGAIN and late.handover_s == 50.9


def test_a_failed_full_replan_first_brakes_the_drone_flying_into_the_zone_then_refines():
    """The reflex: the drone bound for the zone brakes and holds at once; then it is planned."""
    committed = first_plan()
    world = zone_ahead(committed, 'uav2', 50.0, 60.0)

    calls = []

    def slot(phase):
        calls.append(phase)
        return None if phase == LADDER_URGENT else LadderSlot(50.1, 99.9, 1.0)

    out = replan(world, committed, 50.0, seed=4, horizon_s=100.0, plan_fn=no_full_plan,
                 ladder_handover=slot)
    assert calls == [LADDER_URGENT, LADDER_REFLEX] and out.ladder == LADDER_REFLEX
    assert out.step == STEP_HOLD
    into = touched(world, committed, 50.1)          # the drones whose flight enters it
    assert 'uav2' in into and sorted(out.plan.held) == sorted(into)
    assert sorted(out.kept) == sorted(set(out.flown) - set(into))
    judge(out, world, committed, 50.1)          # audited, continuous, out of the zone
    states = {d.id: committed.state(d.id, 50.1) for d in world.drones}
    assert safety_gate(out.plan, world, states, 99.9)[0] == []      # and on time
    stop = out.flown['uav2']
    t = np.array([stop.arrival_s + 20.0])
    assert math.hypot(*stop.velocity(t)[0]) < 1e-6      # it stopped and holds
    # the refinement: from the braking drone, a plan to its goal (no second reflex)
    braking = Committed(out.flown, out.start_s)
    again = replan(world, braking, 51.0, seed=5, horizon_s=99.0, plan_fn=no_full_plan,
                   ladder_handover=lambda phase: LadderSlot(51.1, 98.9))
    assert again.ok and again.ladder == LADDER_QUICK and not again.plan.held, again.step
    judge(again, world, braking, 51.1)
    for d in world.drones:
        assert math.dist(again.flown[d.id].end_xy, d.goal) < 1e-6


def test_after_a_reflex_the_held_drones_keep_their_holds_in_the_next_reflex():
    """A second zone ahead of the one drone still flying: the reflex answers again at once."""
    committed = first_plan()
    world = zone_ahead(committed, 'uav2', 50.0, 60.0)

    def reflex_slot(at_s):
        return lambda phase: None if phase == LADDER_URGENT else LadderSlot(at_s, 99.9, 1.0)

    first = replan(world, committed, 50.0, seed=4, horizon_s=100.0, plan_fn=no_full_plan,
                   ladder_handover=reflex_slot(50.1))
    assert first.ladder == LADDER_REFLEX and sorted(first.plan.held) == ['uav1', 'uav2', 'uav3']
    braking = Committed(first.flown, first.start_s)
    pop = zone_ahead(braking, 'uav4', 51.0, 60.0, 100.0).threats[0]
    world = dataclasses.replace(world, threats=world.threats + (
        dataclasses.replace(pop, id='pop2'),))
    assert touched(world, braking, 51.1) == ['uav1', 'uav2', 'uav3', 'uav4']   # off their goals
    out = replan(world, braking, 51.0, seed=5, horizon_s=99.0, plan_fn=no_full_plan,
                 ladder_handover=reflex_slot(51.1))
    assert out.ok and out.ladder == LADDER_REFLEX and out.step == STEP_HOLD, out.ladder
    assert sorted(out.kept) == ['uav1', 'uav2', 'uav3'] and sorted(out.plan.held) == [
        'uav1', 'uav2', 'uav3', 'uav4']
    assert RELAX_GOAL in out.plan.relaxed
    assert any(w.startswith('uav1: keeps its flight, which ends at (') for w in out.plan.warnings)
    for drone in ('uav1', 'uav2', 'uav3'):         # where they hold, bit for bit
        np.testing.assert_array_equal(out.flown[drone].end_xy, first.flown[drone].end_xy)
    judge(out, world, braking, 51.1)


def _reflex_only(world, committed, planned):
    """Replan at 50 s with the full replan failing and no urgent reflex; record every plan."""
    def counting(scenario, **kwargs):
        planned.append(tuple(d.id for d in scenario.drones))
        return no_full_plan(scenario, **kwargs)

    return replan(world, committed, 50.0, seed=4, horizon_s=100.0, plan_fn=counting,
                  ladder_handover=lambda phase: (None if phase == LADDER_URGENT
                                                 else LadderSlot(50.1, 99.9, 5.0)))


def test_in_the_reflex_a_drone_that_cannot_keep_out_crosses_at_once_and_the_others_stop():
    """No flight keeps it out (proven): it crosses where it is shortest, with no planning."""
    committed = first_plan()
    # 15 m ahead at about 15 m/s: braking at max_accel_mps2 takes 22 m
    world = zone_ahead(committed, 'uav2', 50.0, 15.0)
    state = committed.state('uav2', 50.1)
    v = committed.curves['uav2'].velocity(np.array([50.1]))[0]
    assert proven_unavoidable(np.array([state.x, state.y]), v, world.threats,
                              world.max_accel_mps2)
    planned = []
    out = _reflex_only(world, committed, planned)
    assert out.ok and out.ladder == LADDER_REFLEX, (out.ladder, out.plan.failure)
    assert planned == [tuple(d.id for d in world.drones)], 'only the (failed) full replan'
    uav2 = out.plan.drone('uav2')
    assert uav2.unavoidable == ('pop',) and 'uav2' in out.plan.held
    assert any('uav2: cannot stop outside strike zone pop' in w for w in out.plan.warnings)
    assert len(out.plan.held) > 1, 'the drones that can stop, stop'
    judge(out, world, committed, 50.1)
    states = {d.id: committed.state(d.id, 50.1) for d in world.drones}
    assert safety_gate(out.plan, world, states, 99.9)[0] == []
    stop = out.flown['uav2']
    assert math.hypot(*stop.velocity(np.array([stop.arrival_s + 20.0]))[0]) < 1e-6


def test_in_the_reflex_a_drone_that_finds_no_crossing_is_planned_not_given_up(monkeypatch):
    """Without a crossing that stops outside, the proven one is planned; the reflex answers."""
    committed = first_plan()
    world = zone_ahead(committed, 'uav2', 50.0, 15.0)
    monkeypatch.setattr(replan_module, '_through_one', lambda *args: None)
    planned = []
    out = _reflex_only(world, committed, planned)
    assert out.ok and out.ladder == LADDER_REFLEX, (out.ladder, out.plan.failure)
    assert ('uav2',) in planned and 'uav2' not in out.plan.held
    assert len(out.plan.held) > 1, 'the drones that can stop, stop'
    judge(out, world, committed, 50.1)


def test_in_the_reflex_a_drone_too_close_to_stop_that_may_evade_is_planned():
    """It cannot stop outside, but no proof says it must enter: it gets a plan of its own."""
    committed = first_plan()
    state = committed.state('uav2', 50.1)
    heading = np.array([math.cos(state.heading_rad), math.sin(state.heading_rad)])
    left = np.array([-heading[1], heading[0]])
    here = np.array([state.x, state.y])
    # three small zones ahead (forward, left, radius [m]): every stop ends in one
    zones = tuple(Threat(f'pop{k}', STRIKE, tuple(here + f * heading + s * left), r, 49.7)
                  for k, (f, s, r) in enumerate(((44.9, -10.6, 19.7), (25.7, -17.3, 11.5),
                                                 (37.1, 6.1, 18.1))))
    world = dataclasses.replace(SCENARIO, threats=zones)
    v = committed.curves['uav2'].velocity(np.array([50.1]))[0]
    assert not proven_unavoidable(here, v, zones, world.max_accel_mps2)
    planned = []
    out = _reflex_only(world, committed, planned)
    assert out.ok and out.ladder == LADDER_REFLEX, (out.ladder, out.plan.failure)
    assert ('uav2',) in planned
    assert 'uav2' not in out.plan.held and 'uav2' not in out.kept
    judge(out, world, committed, 50.1)
    states = {d.id: committed.state(d.id, 50.1) for d in world.drones}
    assert safety_gate(out.plan, world, states, 99.9)[0] == []
    # it crosses a zone, and the plan does not claim more than it knows
    crossed = out.plan.drone('uav2').unavoidable
    assert crossed and f'uav2: strike zone {", ".join(crossed)} is not proven unavoidable: ' \
        'no evasion tried keeps out of it, but one the planner does not fly may' \
        in out.plan.warnings


def test_a_drone_flying_into_a_zone_soon_brakes_before_the_full_replan_then_refines():
    """The urgent reflex: no planning before the drone bound for the zone brakes."""
    committed = first_plan()
    world = zone_ahead(committed, 'uav2', 50.0, 40.0)     # 3 s of flight to its edge
    calls, planned = [], []

    def slot(phase):
        calls.append(phase)
        return LadderSlot(50.1, 99.9, 1.0)

    def counting(scenario, **kwargs):
        planned.append(len(scenario.drones))
        return plan(scenario, **kwargs)

    out = replan(world, committed, 50.0, seed=4, horizon_s=100.0, plan_fn=counting,
                 ladder_handover=slot)
    assert calls == [LADDER_URGENT] and out.ladder == LADDER_URGENT and planned == []
    assert 'uav2' in out.plan.held and out.handover_s == 50.1
    judge(out, world, committed, 50.1)
    assert safety_gate(out.plan, world, out.states, 99.9)[0] == []
    # the refinement plans everyone to the goals (no drone flies into the zone any more)
    braking = Committed(out.flown, out.start_s)
    again = replan(world, braking, 50.5, seed=5, horizon_s=99.5, plan_fn=counting,
                   ladder_handover=slot)
    assert again.ok and again.ladder in (None, LADDER_QUICK) and not again.plan.held
    assert LADDER_URGENT not in calls[1:]       # nothing flies into the zone any more
    judge(again, world, braking, again.handover_s)
    for d in world.drones:
        assert math.dist(again.flown[d.id].end_xy, d.goal) < 1e-6
    # out of its budget, the urgent reflex gives nothing: the full replan plans as before
    calls.clear()
    cut = replan(world, committed, 50.0, seed=4, horizon_s=100.0,
                 ladder_handover=lambda phase: calls.append(phase) or LadderSlot(
                     50.1, 99.9, 0.0 if phase == LADDER_URGENT else None))
    assert calls[0] == LADDER_URGENT and cut.ok and cut.ladder != LADDER_URGENT
    # nor a drone that can still stop outside when a reflex after the full replan would come
    calls.clear()
    later = replan(world, committed, 50.0, seed=4, horizon_s=100.0,
                   ladder_handover=lambda phase: calls.append(phase) or LadderSlot(
                       50.1, 99.9, 1.0, 50.6 if phase == LADDER_URGENT else None))
    assert calls[0] == LADDER_URGENT and later.ok and later.ladder != LADDER_URGENT
    # ... unless the full replan is slower than that promise: then the reflex after it

    def slow(scenario, **kwargs):
        time.sleep(0.3)                 # a loaded machine
        return plan(scenario, **kwargs)

    avoidable = zone_ahead(committed, 'uav2', 50.0, 55.0, 40.0)   # a full replan avoids it
    for full_budget_s, ladder in ((None, None), (0.05, LADDER_REFLEX)):
        calls.clear()
        out = replan(avoidable, committed, 50.0, seed=4, horizon_s=100.0, plan_fn=slow,
                     ladder_handover=lambda phase: calls.append(phase) or LadderSlot(
                         50.1, 99.9, 1.0, *((50.6, full_budget_s) if phase == LADDER_URGENT
                                            else ())))
        assert out.ok and out.ladder == ladder, (full_budget_s, out.ladder, out.step)
        # cut short, it says when, so that the node gives the next one more time
        assert (out.full_cut_s is None) == (full_budget_s is None), out.full_cut_s
    assert out.full_cut_s >= 0.3      # it slept that long before it was cut short
    assert calls == [LADDER_URGENT, LADDER_REFLEX] and 'uav2' in out.plan.held
    judge(out, avoidable, committed, 50.1)
    # nor a zone the committed flights were planned to cross (an unavoidable crossing)
    calls.clear()
    planned = Committed(committed.curves, committed.start_s,
                        {d: ('pop',) for d in committed.curves})
    replan(world, planned, 50.0, seed=4, horizon_s=100.0, ladder_handover=slot)
    assert LADDER_URGENT not in calls
    # a zone far ahead is no reason for it
    calls.clear()
    far = zone_ahead(committed, 'uav2', 50.0, 300.0, 60.0)
    assert replan(far, committed, 50.0, seed=4, horizon_s=100.0,
                  ladder_handover=slot).ok and calls == []


def test_in_the_urgent_reflex_a_drone_too_close_to_stop_crosses_by_the_soonest_way_out():
    """One too close to stop crosses where it is shortest and stops beyond; it says so."""
    committed = first_plan()
    world = zone_ahead(committed, 'uav2', 50.0, 12.0)   # braking takes about 22 m
    out = replan(world, committed, 50.0, seed=4, horizon_s=100.0,
                 ladder_handover=lambda phase: LadderSlot(50.1, 99.9, 1.0))
    assert out.ok and out.ladder == LADDER_URGENT, (out.ladder, out.plan.failure)
    assert out.plan.drone('uav2').unavoidable == ('pop',) and out.crosses['uav2'] == ('pop',)
    assert any('uav2: cannot stop outside strike zone pop' in w for w in out.plan.warnings)
    assert len(out.plan.held) >= 2, 'a drone that can stop outside stops'
    judge(out, world, committed, 50.1)
    assert safety_gate(out.plan, world, out.states, 99.9)[0] == []
    stop = out.flown['uav2']
    assert math.hypot(*stop.velocity(np.array([stop.arrival_s + 1.0]))[0]) < 1e-6
    # it crossed the zone once, well short of the committed flight's way through it
    pop = world.threats[0]
    _, xy = stop.sample(0.05)
    inside = np.hypot(*(xy - pop.center).T) < pop.radius
    assert inside.any() and not inside[-1]


def test_a_hold_stops_inside_the_area():
    """A drone near the area's edge brakes to a stop inside it, or finds no hold."""
    one = dataclasses.replace(SCENARIO, drones=SCENARIO.drones[:1], threats=())
    x_max = one.bounds.x_max
    # flying east at 15 m/s: it needs 22.5 m to stop
    assert _hold_one(one, 'uav1', Pose2D(x_max - 5.0, 1000.0, 0.0, 15.0), []) is None
    state = Pose2D(x_max - 40.0, 1000.0, 0.0, 15.0)
    held = _hold_one(one, 'uav1', state, [])
    _, xy = held.drones[0].trajectory.sample(0.05)
    assert x_max - 20.0 < xy[:, 0].max() <= x_max
    assert safety_gate(held, one, {'uav1': state}, 1e9)[0] == []


def test_a_kept_flight_that_arrives_late_gives_the_arrival_up_or_is_replanned():
    """A kept flight an earlier plan let arrive after T gives T up, where T may go."""
    committed = first_plan()
    centre = ahead(committed, 'uav4', 40.0, 300.0)
    world = dataclasses.replace(SCENARIO, threats=(Threat('pop', STRIKE, tuple(centre),
                                                          40.0, 40.0),))
    left = committed.rest('uav1', 40.3).arrival_s - 5.0    # the kept flights arrive later

    out = replan(world, committed, 40.3, seed=3, horizon_s=left, plan_fn=no_full_plan)
    assert out.ok and out.kept, (out.step, out.plan.failure)
    assert RELAX_ARRIVAL in out.plan.relaxed
    assert any('keeps its flight' in w and 'after' in w for w in out.plan.warnings)
    states = {d.id: committed.state(d.id, 40.3) for d in world.drones}
    violations, _ = safety_gate(out.plan, world, states, left)
    assert violations == [], violations                    # the node publishes it
    strict = dataclasses.replace(world, planner=dataclasses.replace(
        world.planner, relax=tuple(r for r in world.planner.relax if r != RELAX_ARRIVAL)))
    out = replan(strict, committed, 40.3, seed=3, horizon_s=left, plan_fn=no_full_plan)
    if out.ok:          # the arrival may not go: never given up, and never published late
        assert RELAX_ARRIVAL not in out.plan.relaxed
        violations, _ = safety_gate(out.plan, strict, states, left)
        late = [d for d in out.kept if committed.rest(d, 40.3).arrival_s > left]
        assert bool(late) == any('arrives at' in v for v in violations), violations


def test_a_drone_that_keeps_a_late_flight_at_the_hold_step_gives_the_arrival_up():
    """The ladder's last resort keeps a safe flight; arriving after T, it says so."""
    committed = first_plan()
    rest = committed.rest('uav1', 40.0)
    one = dataclasses.replace(SCENARIO, drones=SCENARIO.drones[:1])
    start = {'uav1': committed.state('uav1', 40.0)}
    cases = ((rest.arrival_s + 1.0, ()), (rest.arrival_s - 5.0, (RELAX_ARRIVAL,)))
    for horizon, relaxed in cases:
        kept = _keep_one(one, 'uav1', rest, horizon)
        assert kept.relaxed == relaxed
        assert safety_gate(kept, one, start, horizon)[0] == []


def test_at_a_later_handover_measured_drones_fly_on_and_others_move_with_the_clock():
    """A drone off its plan is flown straight on to the later handover and never kept."""
    committed = first_plan()
    world = zone_ahead(committed, 'uav2', 50.0, 35.0)
    off = committed.state('uav4', 50.0)
    measured = dataclasses.replace(off, x=off.x - 30.0)       # 30 m off its plan
    # another formation's drone: far away, on the handover's clock
    other = Straight(np.array([3000.0, 0.0]), np.array([0.0, 10.0]), 100.0)
    seen = []

    def plan_fn(scenario, **kwargs):
        seen.append(kwargs['fixed'])
        return plan(scenario, **kwargs)

    out = replan(world, committed, 50.0, poses={'uav4': measured}, seed=4, horizon_s=100.0,
                 others=[('b/uav9', other)], plan_fn=plan_fn,
                 ladder_handover=lambda phase: LadderSlot(50.4, 99.6))
    assert out.ok and out.step != STEP_FULL and 'uav4' not in out.kept
    moved = out.states['uav4']
    assert (moved.x, moved.y) == pytest.approx((ahead_of(measured, 0.4).x,
                                                ahead_of(measured, 0.4).y))
    first_step = dict(seen[1])['b/uav9']       # the first attempt after the full one
    np.testing.assert_allclose(first_step(np.array([0.0]))[0], other(np.array([0.4]))[0])
    violations, _ = safety_gate(out.plan, world, out.states, out.horizon_s)
    assert violations == [], violations


def test_a_braked_turn_keeps_out_of_a_zone_a_turn_at_speed_crosses():
    """The planner flies a braked evasive turn within every limit (the audit judges)."""
    committed = first_plan()
    state = committed.state('uav2', 50.0)
    u = np.array([math.cos(state.heading_rad), math.sin(state.heading_rad)])
    centre = np.array([state.x, state.y]) + 330.0 * u     # a wide zone, its edge 30 m ahead
    zone = Threat('pop', STRIKE, tuple(centre), 300.0, 49.7)
    world = dataclasses.replace(SCENARIO, threats=(zone,), drones=tuple(
        d for d in SCENARIO.drones if d.id == 'uav2'))
    left = state.heading_rad + math.pi / 2
    at_speed = plan(world, seed=3, poses={'uav2': state}, horizon_s=100.0,
                    leads={'uav2': left})
    assert at_speed.ok and at_speed.drone('uav2').unavoidable == ('pop',)
    braked = plan(world, seed=3, poses={'uav2': state}, horizon_s=100.0,
                  leads={'uav2': BrakeTurn(left, 0.25)})
    assert braked.ok, braked.failure
    assert not braked.drone('uav2').unavoidable
    violations, _ = safety_gate(braked, world, {'uav2': state}, 1e9)
    assert violations == [], violations
    curve = braked.drone('uav2').trajectory
    _, xy = curve.sample(0.02)
    assert np.hypot(xy[:, 0] - centre[0], xy[:, 1] - centre[1]).min() > 300.0
    v0 = curve.velocity(np.array([0.0]))[0]
    assert math.hypot(*(v0 - state.speed_mps * u)) < 1e-6   # it starts with the drone's velocity


def test_a_drone_no_lead_in_gets_out_of_the_way_swerves_braking_and_turning_at_once():
    """Every turn, stop and braked turn enters the zone; a swerve at max_accel does not."""
    committed = first_plan()
    state = committed.state('uav2', 50.0)
    xy = np.array([state.x, state.y])
    u = np.array([math.cos(state.heading_rad), math.sin(state.heading_rad)])
    n = np.array([-u[1], u[0]])
    angle = math.radians(40.0)     # the edge 18 m ahead, the zone off to the right
    centre = xy + (18.0 + 150.0 * math.cos(angle)) * u - 150.0 * math.sin(angle) * n
    zone = Threat('pop', STRIKE, tuple(centre), 150.0, 49.7)
    world = dataclasses.replace(SCENARIO, threats=(zone,))
    strike = np.array([[centre[0], centre[1], 150.0]])
    limits = Limits.of(world)
    psis = [state.heading_rad + a for a in np.radians(np.arange(-150.0, 151.0, 10.0))]
    leads = [way_out(xy, state.heading_rad, state.speed_mps, strike, 10.0, world.bounds, limits,
                     lead)
             for lead in psis + [STOP] + [BrakeTurn(p, k) for p in psis for k in BRAKE_SHARES]]
    assert all(lead is None or lead.entered_m > 0.0 for lead in leads)
    out = replan(world, committed, 50.0, seed=4, horizon_s=100.0)
    judge(out, world, committed, 50.0)
    assert out.step == STEP_EVASIVE and not out.plan.drone('uav2').unavoidable
    assert any('uav2: swerves' in w for w in out.plan.warnings)
    t = np.arange(49.7, out.flown['uav2'].arrival_s, 0.01)
    flown = out.flown['uav2'](t - out.start_s)
    assert np.hypot(flown[:, 0] - centre[0], flown[:, 1] - centre[1]).min() > 150.0
    v = committed.curves['uav2'].velocity(np.array([50.0]))[0]
    assert not proven_unavoidable(xy, v, zone, world.max_accel_mps2)


def test_a_zone_that_leaves_a_way_past_of_a_centimetre_is_kept_out_of():
    """
    The swerve's grid of directions is refined when none of it keeps clear.

    The zone's edge 20.675 m ahead, 10 degrees off the flight: on the grid
    (every 2.5 degrees) every swerve reaches in; between two of its
    directions one keeps out by 1.4 cm. It used to be crossed as unavoidable.
    """
    committed = first_plan()
    state = committed.state('uav2', 50.0)
    xy = np.array([state.x, state.y])
    u = np.array([math.cos(state.heading_rad), math.sin(state.heading_rad)])
    n = np.array([-u[1], u[0]])
    angle = math.radians(10.0)
    centre = xy + (20.675 + 150.0 * math.cos(angle)) * u - 150.0 * math.sin(angle) * n
    world = dataclasses.replace(SCENARIO, threats=(Threat('pop', STRIKE, tuple(centre), 150.0,
                                                          49.7),))
    out = replan(world, committed, 50.0, seed=4, horizon_s=100.0)
    judge(out, world, committed, 50.0)
    assert out.step == STEP_EVASIVE and not out.plan.drone('uav2').unavoidable
    assert any('uav2: swerves' in w for w in out.plan.warnings)
    t = np.arange(49.7, out.start_s + out.flown['uav2'].arrival_s, 0.001)
    flown = out.flown['uav2'](t - out.start_s)
    assert 0.0 < np.hypot(flown[:, 0] - centre[0], flown[:, 1] - centre[1]).min() - 150.0 < 0.05


def test_every_swerve_found_keeps_out_sampled_one_by_one():
    """
    The swerves, checked in one pass, keep out when each is sampled on its own.

    Drones of scenario 1 at random speeds, a zone just ahead (and sometimes
    more): every swerve ``_swerves`` returns, sampled with
    ``Accelerating.sample`` and flown straight on for ``SWERVE_ON_S``, stays
    ``SWERVE_CLEARANCE_M`` out of every strike zone, ends no slower than
    ``min_speed_mps``, and is a braking one; at most ``SWERVE_TRIES``.
    """
    committed = first_plan()
    rng = np.random.default_rng(7)
    found = 0
    for k in range(40):
        drone = f'uav{k % 4 + 1}'
        at = float(rng.uniform(5.0, 120.0))
        state = committed.state(drone, at)
        state = Pose2D(state.x, state.y, state.heading_rad, float(rng.uniform(4.0, 25.0)))
        zones = []
        for z in range(int(rng.integers(1, 4))):
            angle = state.heading_rad + rng.normal(0.0, 0.5 if z == 0 else 1.5)
            radius, edge = float(rng.uniform(20.0, 150.0)), float(rng.uniform(0.5, 40.0))
            zones.append(Threat(f'z{z}', STRIKE, (state.x + (edge + radius) * math.cos(angle),
                                                  state.y + (edge + radius) * math.sin(angle)),
                                radius, at))
        world = dataclasses.replace(SCENARIO, threats=tuple(zones))
        circles = geometry.circles_array(world.strike_zones)
        swerves = _swerves(world, state)
        assert len(swerves) <= SWERVE_TRIES
        found += bool(swerves)
        v0 = state.speed_mps * np.array([math.cos(state.heading_rad),
                                         math.sin(state.heading_rad)])
        for swerve in swerves:
            _, xy = swerve.sample(0.05)
            end_v = swerve.velocity(np.array([swerve.duration_s]))[0]
            on = xy[-1] + np.linspace(0.0, SWERVE_ON_S, 50)[:, None] * end_v
            gap = geometry.points_clearance_each(np.vstack([xy, on]), circles).min()
            assert gap > SWERVE_CLEARANCE_M, (k, gap)
            assert math.hypot(*end_v) >= world.min_speed_mps
            assert float(swerve.accel_mps2 @ v0) < 0.0      # against the flight: it brakes
    assert found >= 10, 'most of these drones have a swerve'


def test_the_windowed_zone_check_of_touched_is_the_point_by_point_one():
    """``_comes_within`` (windows with a broad phase) answers as every point checked alone."""
    rng = np.random.default_rng(3)
    for k in range(300):
        n = int(rng.integers(1, 400))
        xy = np.cumsum(rng.normal(0.0, 3.0, (n, 2)), axis=0) + rng.uniform(-500.0, 500.0, 2)
        m = int(rng.integers(1, 6))
        circles = np.column_stack([rng.uniform(-600.0, 600.0, (m, 2)), rng.uniform(1.0, 200.0, m)])
        slack = float(rng.uniform(0.0, 0.5))
        if k % 3 == 0:      # a zone whose reach ends at a point, to the last bit
            i, j = int(rng.integers(n)), int(rng.integers(m))
            d = float(np.hypot(xy[i, 0] - circles[j, 0], xy[i, 1] - circles[j, 1]))
            circles[j, 2] = d - slack + float(rng.choice([-1e-9, 0.0, 1e-9]))
        elif k % 3 == 1:    # ... straight along an axis from a lone point (the broad phase's edge)
            xy = xy[:1]
            reach = float(circles[0, 2]) + slack + float(rng.choice([-1e-9, 0.0, 1e-9]))
            circles[0, :2] = xy[0] + (reach if k % 2 else 0.0, 0.0 if k % 2 else -reach)
        brute = any(bool(np.any(np.hypot(xy[:, 0] - cx, xy[:, 1] - cy) < r + slack))
                    for cx, cy, r in circles)
        assert _comes_within(xy, circles, slack) == brute, k


def test_a_drone_whose_turn_after_a_swerve_runs_into_a_zone_stops_and_turns_from_rest():
    """
    After its swerve the drone brakes to a stop; planned from rest, it turns on the spot.

    A close mission's state (seed 87): a zone popped up 23.9 m ahead at
    15.9 m/s, another 8.5 m beside. Swerving, the drone ends 2 cm from
    the new zone, and the first turn at its speed from there reaches 8.7 m
    into it. It used to cross the zone 1.9 m deep.
    """
    zones = (Threat('pop0', STRIKE, (286.975, 366.269), 132.234, 9.54),
             Threat('pop1', STRIKE, (529.47, 452.768), 179.98, 17.5),
             Threat('pop2', STRIKE, (520.673, 229.815), 137.751, 18.39))
    state = Pose2D(359.8212726756501, 245.8911909168002, 0.10970234815078643,
                   15.940866128613926)
    world = dataclasses.replace(
        SCENARIO, threats=zones,
        drones=(Drone('uav1', (state.x, state.y), (1600.0, 1850.0),
                      heading_rad=state.heading_rad),))
    out = replan(world, None, 18.69, poses={'uav1': state}, seed=88, horizon_s=131.3,
                 time_budget_s=5.0)
    assert out.ok and out.step == STEP_EVASIVE, out.plan.failure
    assert not out.plan.drone('uav1').unavoidable
    assert any('uav1: swerves' in w and 'then stops' in w for w in out.plan.warnings)
    violations, _ = safety_gate(out.plan, world, {'uav1': state}, 1e9)
    assert violations == [], violations
    curve = out.flown['uav1']
    _, xy = curve.sample(0.001)
    assert geometry.points_clearance_each(xy, geometry.circles_array(zones)).min() > 0.0
    v0 = curve.velocity(np.array([18.69 - out.start_s + 1e-9]))[0]
    assert math.hypot(*v0) == pytest.approx(state.speed_mps, abs=1e-3)


def test_a_drone_walled_in_by_pop_ups_stops_outside_them_and_holds():
    """No route to the goal is left: the drone brakes to a stop outside every zone, holds."""
    committed = first_plan()
    state = committed.state('uav4', 40.0)
    xy = np.array([state.x, state.y])
    # a ring of zones 150 m round the drone, overlapping: no way to its goal
    ring = tuple(Threat(f'ring{k}', STRIKE, tuple(xy + 230.0 * np.array(
        [math.cos(a), math.sin(a)])), 90.0, 39.7)
        for k, a in enumerate(np.linspace(0.0, 2.0 * math.pi, 10, endpoint=False)))
    world = dataclasses.replace(SCENARIO, threats=ring)
    out = replan(world, committed, 40.0, seed=4, horizon_s=100.0, time_budget_s=20.0)
    assert out.ok, out.plan.failure
    assert out.step == STEP_HOLD and 'uav4' in out.plan.held
    assert 'goal' in out.plan.relaxed
    assert any('uav4: no safe plan reaches its goal' in w for w in out.plan.warnings)
    judge(out, world, committed, 40.0)        # the gate passes it: goal given up, nothing else
    flown = out.flown['uav4']
    t = np.arange(40.0, 200.0, 0.05)
    track = flown(t - out.start_s)
    for zone in ring:
        assert np.hypot(*(track - np.asarray(zone.center)).T).min() > zone.radius
    speed = np.hypot(*flown.velocity(np.array([150.0 - out.start_s]))[0])
    assert speed == 0.0 and math.dist(track[-1], xy) < 60.0    # it stopped near, and holds
    # a plan without the held drone named is no pass for the gate
    unnamed = dataclasses.replace(out.plan, held=())
    states = {d.id: committed.state(d.id, 40.0) for d in world.drones}
    violations, _ = safety_gate(unnamed, world, states, 1e9)
    assert any('uav4: ends' in v and 'from its goal' in v for v in violations)


def test_an_accelerating_flight_answers_as_its_formulas_say():
    """The swerve's curve: position, velocity and acceleration, clamped outside its time."""
    curve = Accelerating(np.array([1.0, 2.0]), np.array([10.0, 0.0]), 2.0,
                         np.array([-4.0, 3.0]))
    t = np.array([-1.0, 0.0, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(curve(t), [[1, 2], [1, 2], [9, 3.5], [13, 8], [13, 8]])
    np.testing.assert_allclose(curve.velocity(t), [[0, 0], [10, 0], [6, 3], [2, 6], [0, 0]])
    np.testing.assert_allclose(curve.acceleration(t)[1:4], [[-4, 3]] * 3)
    np.testing.assert_allclose(curve.end_xy, [13.0, 8.0])
    for got, want in zip(curve.kinematics(t), (curve(t), curve.velocity(t),
                                               curve.acceleration(t))):
        np.testing.assert_allclose(got, want)


class _Counted(Straight):
    """A straight flight that counts the times it is asked at."""

    asked = 0

    def _count(self, t):
        type(self).asked += np.size(t)
        return t

    def __call__(self, t):
        return super().__call__(self._count(t))

    def velocity(self, t):
        return super().velocity(self._count(t))

    def kinematics(self, t):
        t = self._count(np.asarray(t, dtype=float))
        return super().__call__(t), super().velocity(t), super().acceleration(t)


def test_a_chain_of_splices_answers_from_the_curve_each_time_belongs_to():
    """Replans faster than their handovers nest splices: each time costs one curve, not all."""
    legs = [_Counted(np.array([100.0 * k, 0.0]), np.array([10.0, 1.0 * k]), 60.0)
            for k in range(8)]
    chain = legs[0]
    for k, leg in enumerate(legs[1:], start=1):
        chain = Spliced(chain, leg, 5.0 * k)          # leg k from t = 5 k s on
    t = np.linspace(-2.0, 100.0, 1001)
    _Counted.asked = 0
    xy, v, a = chain.kinematics(t)
    assert _Counted.asked == len(t)                     # every time asked once
    owner = np.clip(np.floor(t / 5.0).astype(int), 0, 7)
    for k in range(8):
        mine = owner == k
        local = t[mine] - 5.0 * k
        np.testing.assert_allclose(xy[mine], legs[k](local))
        np.testing.assert_allclose(chain(t)[mine], legs[k](local))
        want_v = np.where((t[mine] < 0.0)[:, None], 0.0, legs[k].velocity(local))
        np.testing.assert_allclose(v[mine], want_v)
        np.testing.assert_allclose(chain.velocity(t)[mine], want_v)
    assert chain(np.float64(12.0)).shape == (2,)
    np.testing.assert_allclose(chain(np.float64(12.0)), legs[2](2.0))


@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(st.lists(st.tuples(st.floats(-40, 40), st.floats(-40, 40), st.floats(5, 60)),
                min_size=1, max_size=5),
       st.floats(-20, 20), st.floats(-20, 20), st.floats(0, 40))
def test_a_disc_is_covered_only_when_every_point_of_it_is(circles, x, y, radius):
    """The cover test behind the proof never claims a point of the disc that no zone holds."""
    circles = np.array(circles)
    if not disc_covered(np.array([x, y]), radius, circles):
        return
    rng = np.random.default_rng(0)
    a = rng.uniform(0.0, 2.0 * math.pi, 4000)
    r = radius * np.sqrt(rng.uniform(0.0, 1.0, 4000))
    r[:1000] = radius                                   # the rim too
    pts = np.column_stack([x + r * np.cos(a), y + r * np.sin(a)])
    inside = np.hypot(pts[:, None, 0] - circles[None, :, 0],
                      pts[:, None, 1] - circles[None, :, 1]) < circles[None, :, 2]
    assert inside.any(axis=1).all()


def test_two_zones_cover_a_disc_neither_covers_alone():
    two = np.array([[-30.0, 0.0, 50.0], [30.0, 0.0, 50.0]])
    assert disc_covered(np.zeros(2), 35.0, two)
    assert not disc_covered(np.zeros(2), 35.0, two[:1])
    assert not disc_covered(np.zeros(2), 35.0, two[1:])
    apart = np.array([[-45.0, 0.0, 50.0], [45.0, 0.0, 50.0]])    # a gap along y = +-10 m
    assert not disc_covered(np.zeros(2), 35.0, apart)


def test_a_drone_flying_into_the_gap_of_two_zones_is_proven_unavoidable_only_by_both():
    """Each zone alone it could turn away from; the pair it cannot leave in time."""
    a = Threat('a', STRIKE, (40.0, 60.0), 80.0, 0.0)
    b = Threat('b', STRIKE, (40.0, -60.0), 80.0, 0.0)
    xy, v = np.array([-30.0, 0.0]), np.array([15.0, 0.0])
    assert proven_unavoidable(xy, v, [a, b], 5.0)
    assert not proven_unavoidable(xy, v, a, 5.0)
    assert not proven_unavoidable(xy, v, b, 5.0)
    assert not proven_unavoidable(xy, v, [a, b], 50.0)    # a drone that can brake hard can


def test_the_proof_skips_only_instants_whose_disc_cannot_be_covered():
    """The same verdict as trying the disc of every instant, proven or not."""
    rng = np.random.default_rng(5)
    verdicts = []
    for n in range(160):
        if n % 2:       # anywhere
            zones = [Threat(f'z{j}', STRIKE, tuple(rng.uniform(-20.0, 120.0, 2)),
                            float(rng.uniform(5.0, 80.0)), 0.0)
                     for j in range(rng.integers(1, 5))]
        else:           # into the gap of two zones, where only both cover the disc
            r, ahead = rng.uniform(40.0, 100.0), rng.uniform(20.0, 120.0)
            side = rng.uniform(0.5, 1.0)
            zones = [Threat(f'z{j}', STRIKE, (ahead, sign * side * r), r, 0.0)
                     for j, sign in enumerate((1.0, -1.0))]
        xy, v = rng.uniform(-30.0, 30.0, 2), np.array([rng.uniform(5.0, 25.0), 0.0])
        circles = np.array([[z.center[0], z.center[1], z.radius] for z in zones])
        every = any(disc_covered(xy + tau * v, 2.5 * tau * tau, circles)
                    for tau in PROOF_TAUS_S)
        assert proven_unavoidable(xy, v, zones, 5.0) == every
        verdicts.append(every)
    assert 20 < sum(verdicts) < 100         # both verdicts are tried


@pytest.mark.parametrize('kind', ['far', 'close'])
def test_closed_loop_missions_quick(kind):
    """The benchmark's quick run: a few missions, judged on the flown tracks."""
    results = [run_mission(SCENARIO, seed, kind, popups=3, hindsight=False)
               for seed in range(3)]
    for r in results:
        assert r.d_min_kept and r.all_arrived
        assert all(h.velocity_jump_mps < 1e-3 and h.position_jump_m < 0.05
                   for h in r.handovers)
        assert not [e for e in r.entries if e.after_failed_replan]
        if kind == 'far':
            assert r.safe


@pytest.mark.parametrize('seed, drone', [(341, 'uav1'), (213, 'uav3'), (87, 'uav1')])
def test_close_missions_whose_entries_were_avoidable_keep_out(seed, drone):
    """
    Close missions that once flew a drone into a zone it could have kept out of.

    In each a direct optimisation of the drone's flight (a double integrator
    with the same limits) kept out where the replan had it cross: in 341 and
    213 its swerves came within d_min of neighbours that cross the zone
    themselves, until a crosser other than the first could be planned first;
    in 87 the turn at its speed after a swerve ran into the zone. What is
    planned is tested, not how fast: a replan of 341 takes 4.3 s on the
    2-core test machine, near the missions' 5 s budget, so a loaded machine
    cut it short (a budget of a minute here).
    """
    result = run_mission(SCENARIO, seed, 'close', popups=5, hindsight=False,
                         time_budget_s=60.0)
    assert result.safe_or_unavoidable
    assert all(e.proven_unavoidable for e in result.entries if e.drone == drone)
    assert not result.failed


def test_a_committed_flight_short_of_its_goal_is_named():
    """What the node plans again until it flies on: every flight that ends short of its goal."""
    committed = first_plan()
    goals = {d.id: d.goal for d in SCENARIO.drones}
    assert committed.short_of(goals) == []
    world = zone_ahead(committed, 'uav2', 50.0, 40.0)
    out = replan(world, committed, 50.0, seed=4, horizon_s=100.0,
                 ladder_handover=lambda phase: LadderSlot(50.1, 99.9, 1.0))
    assert out.ladder == LADDER_URGENT
    held = Committed(out.flown, out.start_s).rebase(60.0)
    assert held.short_of(goals) == sorted(out.plan.held) and 'uav2' in held.short_of(goals)


def _quick_ladder(world, committed, plan_fn, cancelled):
    """Replan at 50 s with ``plan_fn``: no urgent reflex, no reflex, the ladder from 50.1 s."""
    return replan(world, committed, 50.0, seed=4, horizon_s=100.0, plan_fn=plan_fn,
                  ladder_handover=lambda phase: (
                      None if phase in (LADDER_URGENT, LADDER_REFLEX)
                      else LadderSlot(50.1, 99.9, 2.0)),
                  cancelled=cancelled)


def test_a_cancelled_replan_tries_nothing_more_and_fails_as_out_of_time():
    committed = first_plan()
    world = zone_ahead(committed, 'uav2', 50.0, 35.0)
    calls = []

    def counting(scenario, **kwargs):
        calls.append(len(scenario.drones))
        return no_full_plan(scenario, **kwargs)

    def run(cancelled=None):
        calls.clear()
        return _quick_ladder(world, committed, counting, cancelled)

    assert run().ok and len(calls) > 1            # the ladder plans after the full replan
    out = run(lambda: len(calls) >= 1)            # cancelled while the full replan runs
    assert not out.ok and calls == [len(world.drones)]
    assert out.plan.failure_code == FAIL_TIMEOUT


def test_a_replan_cancelled_while_it_plans_stops_inside_that_plan():
    """The running plan itself is cut short at its next stage, not only the attempts after it."""
    committed = first_plan()
    world = zone_ahead(committed, 'uav2', 50.0, 35.0)
    calls = []

    def planning(scenario, **kwargs):
        calls.append(kwargs)
        return plan(scenario, **kwargs)

    out = replan(world, committed, 50.0, seed=4, horizon_s=100.0, plan_fn=planning,
                 cancelled=lambda: len(calls) >= 1)
    assert len(calls) == 1 and not out.ok
    assert out.plan.failure_code == FAIL_TIMEOUT
    assert out.plan.failure.startswith(f'{CUT_SHORT} before the route stage'), out.plan.failure


def test_a_replan_cancelled_in_its_ladder_plans_nothing_more(monkeypatch):
    """Once cut short, no step of the ladder goes on: no plan, no turn away, no lead-in."""
    committed = first_plan()
    world = zone_ahead(committed, 'uav2', 50.0, 35.0)
    calls, late, flag = [], [], []

    def planning(scenario, **kwargs):
        calls.append(len(scenario.drones))
        if len(calls) == 2:
            flag.append(True)       # the flag comes while the ladder's first plan runs
        return no_full_plan(scenario, **kwargs)

    for name in ('_turn_away', '_evasive_leads', '_through_one', '_hold_one', '_keep_one'):
        real = getattr(replan_module, name)
        monkeypatch.setattr(replan_module, name, lambda *args, real=real, name=name, **kw: (
            late.append(name) if flag else None) or real(*args, **kw))

    def run(cancelled):
        calls.clear()
        return _quick_ladder(world, committed, planning, cancelled)

    whole = run(None)
    assert whole.ok and len(calls) > 2 and late       # the ladder plans on without a flag
    late.clear()
    flag.clear()
    out = run(lambda: bool(flag))
    assert calls == [len(world.drones), calls[1]] and late == []
    assert out.plan.failure_code == FAIL_TIMEOUT
    assert out.plan.failure.startswith(CUT_SHORT), out.plan.failure


def test_all_flights_ahead_at_once_are_each_flight_s_own_bit_for_bit():
    committed = first_plan()
    world = zone_ahead(committed, 'uav2', 10.0, 60.0)
    out = replan(world, committed, 10.0, seed=1, horizon_s=SCENARIO.horizon_s - 10.0)
    assert out.ok
    spliced = Committed(out.flown, 0.0)         # each flight the first one, then the replan
    drones = ['uav1', 'nobody', 'uav2', 'uav3', 'uav4']
    for chain in (committed, spliced, spliced.rebase(5.0)):
        for at_s in (-1.0, 0.0, 9.95, 10.0, 37.3, 1e4):
            upcoming = chain.upcoming(drones, at_s)
            assert list(upcoming) == ['uav1', 'uav2', 'uav3', 'uav4']
            for drone, (xy, v) in upcoming.items():
                rest = chain.rest(drone, at_s)
                t = np.arange(0.0, xy.shape[0]) * 0.1
                assert np.array_equal(xy, rest(t)) and np.array_equal(v, rest.velocity(t))
                state = chain.state(drone, at_s)    # the first row: the state there
                assert (state.x, state.y) == tuple(xy[0])


def test_bound_for_names_the_drones_flying_into_a_zone_soon():
    committed = first_plan()
    state = committed.state('uav2', 50.0)
    heading = np.array([math.cos(state.heading_rad), math.sin(state.heading_rad)])

    def zone(edge_m, kind=STRIKE, radius=10.0):
        centre = np.array([state.x, state.y]) + (edge_m + radius) * heading
        return Threat('pop', kind, tuple(centre), radius)

    assert bound_for(committed, [zone(40.0)], 50.0) == ['uav2']       # in under 3 s
    assert bound_for(committed, [zone(200.0)], 50.0) == []            # 13 s ahead
    assert bound_for(committed, [zone(40.0, DETECTION)], 50.0) == []
    assert bound_for(committed, [zone(40.0)], 50.0, names=['uav1']) == []
    crossing = Committed(committed.curves, committed.start_s, {'uav2': ('pop',)})
    assert bound_for(crossing, [zone(40.0)], 50.0) == []              # planned to cross it
    assert bound_for(None, [zone(40.0)], 50.0) == []
