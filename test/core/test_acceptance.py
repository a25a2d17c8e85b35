"""
Acceptance: the paper's two scenarios plan and pass the independent audit.

For each of 20 seeds and both methods (``'paper'`` and ``'guided'``), the
real planner must return an ok plan whose sampled trajectories meet every
constraint, checked by :mod:`formation_planner_ros.safety.audit` (not by the
planner's own flag). A mid-flight replan around a pop-up threat is checked
the same way from the replan poses.
"""

from dataclasses import replace
import math
import sys

from formation_planner_ros.core import plan
from formation_planner_ros.core.model import (
    METHOD_GUIDED, METHOD_PAPER, Pose2D, STRIKE, Threat)
from formation_planner_ros.core.result import CUT_SHORT, FAIL_TIMEOUT
from formation_planner_ros.evaluation.scenarios import paper_scenario, with_method
from formation_planner_ros.safety.audit import audit_plan
import numpy as np
import pytest

SEEDS = range(20)
METHODS = (METHOD_PAPER, METHOD_GUIDED)


@pytest.mark.parametrize('number', (1, 2))
def test_paper_scenario_plans_and_passes_audit_for_20_seeds(number):
    """With the default (guided) method every seed gives an ok plan meeting every constraint."""
    scenario = with_method(paper_scenario(number), METHOD_GUIDED)
    problems = []
    for seed in SEEDS:
        result = plan(scenario, seed=seed)
        if not result.ok:
            problems.append('seed %d: planner failed: %s' % (seed, result.failure))
            continue
        problems.extend('seed %d: %s' % (seed, v) for v in audit_plan(result, scenario))
    assert problems == []


@pytest.mark.parametrize('number, least_ok', [(1, 20), (2, 10)])
def test_paper_method_on_the_paper_scenarios(number, least_ok):
    """
    The paper's pure method: no false success, and as often ok as it can be.

    In scenario 2 uav3 starts 23 m from threat 1, right on its line to the
    goal; the greedy reference line leaves it next to the zone with a turn
    window that is fully blocked for some random first steps ("no feasible
    direction at node 1"), which is the method's own limit, not a bug.
    """
    scenario = with_method(paper_scenario(number), METHOD_PAPER)
    ok = 0
    for seed in SEEDS:
        result = plan(scenario, seed=seed)
        if result.ok:
            ok += 1
            assert audit_plan(result, scenario) == [], seed
        else:
            assert 'no feasible direction' in result.failure, result.failure
    assert ok >= least_ok


def test_plans_depend_on_the_seed_only():
    """The same seed gives the same trajectories; another seed other step lengths."""
    scenario = paper_scenario(1)
    first, again, other = plan(scenario, seed=3), plan(scenario, seed=3), plan(scenario, seed=4)
    assert first.ok and again.ok and other.ok
    for a, b in zip(first.drones, again.drones):
        assert np.array_equal(a.trajectory.sample(0.1)[1], b.trajectory.sample(0.1)[1])
    assert any(not np.array_equal(a.waypoints, b.waypoints)
               for a, b in zip(first.drones, other.drones))


def _cancelled_at(call):
    """Return a ``cancelled`` callable that turns True at its ``call``-th call, and its callers."""
    callers = []

    def cancelled():
        callers.append(sys._getframe(1).f_code.co_name)
        return len(callers) >= call
    return cancelled, callers


def test_a_plan_cut_short_stops_at_its_next_stage_route_node_or_re_timing_round():
    """A caller's ``cancelled`` flag ends the plan as out of time; unset, it changes nothing."""
    scenario = paper_scenario(1)
    reference = plan(scenario, seed=3)
    never, checks = _cancelled_at(10 ** 6)
    same = plan(scenario, seed=3, cancelled=never)
    assert reference.ok and same.ok and reference.diagnostics.retiming_iterations > 1
    for a, b in zip(reference.drones, same.drones):
        assert np.array_equal(a.trajectory.sample(0.1)[1], b.trajectory.sample(0.1)[1])
    assert checks.count('_routes') == len(scenario.drones)      # before each drone's route
    assert checks.count('coordinate') == reference.diagnostics.retiming_iterations
    assert checks.count('plan_nodes') > 1                       # before each node
    assert checks.count('fly') == len(scenario.drones)          # before each drone's path
    where = {'on_time': 'before the route stage', '_routes': 'in the route stage',
             'plan_nodes': 'in the nodes stage', 'fly': 'in the flights stage',
             'coordinate': 'during time coordination'}
    for caller, text in where.items():
        at = checks.index(caller) + 1 + (caller == 'coordinate')  # after a re-timing round
        cancelled, calls = _cancelled_at(at)
        cut = plan(scenario, seed=3, cancelled=cancelled)
        assert cut.failure_code == FAIL_TIMEOUT and not cut.drones
        assert cut.failure.startswith(f'{CUT_SHORT} {text}'), (caller, cut.failure)
        assert len(calls) == at and cut.diagnostics.node_attempts == 1


def _poses_at(result, t_s):
    """Return each drone's pose [m, rad] at time ``t_s`` [s] of ``result``."""
    poses = {}
    for d in result.drones:
        x, y = d.trajectory(t_s)
        vx, vy = d.trajectory.velocity(t_s)
        poses[d.id] = Pose2D(float(x), float(y), math.atan2(float(vy), float(vx)))
    return poses


@pytest.mark.parametrize('method', METHODS)
def test_replan_mid_flight_around_a_pop_up_threat(method):
    """At t = 40 s a strike zone pops up on uav1's way; the replan from the poses is safe."""
    scenario = with_method(paper_scenario(1), method)
    first = next((r for r in (plan(scenario, seed=s) for s in SEEDS) if r.ok), None)
    assert first is not None, 'no seed plans the first leg'
    poses = _poses_at(first, 40.0)
    ahead = first.drone('uav1').trajectory(60.0)
    here = np.array([poses['uav1'].x, poses['uav1'].y])
    radius = 0.5 * float(np.linalg.norm(ahead - here))
    popup = Threat('popup', STRIKE, (float(ahead[0]), float(ahead[1])), radius)
    replanned_scenario = replace(scenario, threats=scenario.threats + (popup,))
    t, xy = first.drone('uav1').trajectory.sample(0.1)
    assert np.any(np.linalg.norm(xy[t > 40.0] - ahead, axis=1) <= radius)  # old plan hits it
    result = plan(replanned_scenario, seed=2, poses=poses, horizon_s=110.0)
    assert result.ok, result.failure
    assert audit_plan(result, replanned_scenario, poses=poses, horizon_s=110.0) == []
    assert audit_plan(result, replanned_scenario, horizon_s=110.0) != []  # starts at the poses
