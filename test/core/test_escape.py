"""A drone that finds itself inside a strike zone leaves it first, by the shortest way out."""

import dataclasses
import math
import tracemalloc

from formation_planner_ros.core import escape, load_scenario, plan, Pose2D
from formation_planner_ros.core.escape import BrakeTurn, STOP, way_out
from formation_planner_ros.core.model import Bounds
from formation_planner_ros.core.result import FAIL_INPUT
from formation_planner_ros.core.speed_profile import (
    AT_REST_MPS, fastest, is_flying, Limits, max_speed_and_accel)
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

SCENARIO = 'config/scenarios/paper_scenario1.yaml'


def _clearance(xy, scenario):
    """Return per sample the distance [m] to the nearest strike zone (< 0 inside)."""
    c = np.array([[*t.center, t.radius] for t in scenario.strike_zones])
    d = np.hypot(xy[:, None, 0] - c[None, :, 0], xy[:, None, 1] - c[None, :, 1]) - c[None, :, 2]
    return d.min(axis=1)


@pytest.mark.parametrize('pose, depth', [(Pose2D(900.0, 700.0, 0.8), 26.7),
                                         (Pose2D(960.0, 800.0, -2.0), 98.7)])
def test_escape_then_never_again(pose, depth):
    """The plan says so, leaves the zone straight out, and never enters any zone after."""
    scenario = load_scenario(SCENARIO)
    result = plan(scenario, seed=3, poses={'uav1': pose}, horizon_s=120.0)
    assert result.ok, result.failure
    assert any('uav1' in w and 't2' in w for w in result.warnings)
    drone = result.drone('uav1')
    t, xy = drone.trajectory.sample(0.1)
    assert np.allclose(xy[0], (pose.x, pose.y))
    clearance = _clearance(xy, scenario)
    assert clearance[0] < 0.0
    out = int(np.argmax(clearance > 0.0))
    assert out > 0 and np.all(clearance[out:] > 0.0)
    # shortest way out: the distance flown until outside is about the depth (radial exit)
    flown = np.hypot(*np.diff(xy[:out + 1], axis=0).T).sum()
    assert flown < depth + 15.0
    # no longer than the radial way out (10 m of clearance beyond the edge) allows
    assert depth + 9.0 < drone.escape_m < depth + 12.0
    # the other drones are untouched by the warning
    assert not any('uav2' in w for w in result.warnings)


def test_goal_inside_a_strike_zone_is_bad_input():
    """No plan can end inside a strike zone: a clear input failure, no trajectory."""
    scenario = load_scenario(SCENARIO)
    drones = list(scenario.drones)
    drones[1] = dataclasses.replace(drones[1], goal=(948.0, 781.0))
    result = plan(dataclasses.replace(scenario, drones=tuple(drones)))
    assert not result.ok
    assert result.failure_code == FAIL_INPUT
    assert 'uav2' in result.failure and 'goal' in result.failure and 't2' in result.failure
    assert result.drones == ()


# --- lead-ins (formation_planner_ros.core.escape) ----------------------------

LIMITS = Limits(25.0, 5.0)


@settings(derandomize=True, deadline=None, max_examples=60, database=None)
@given(px=st.floats(-50.0, 50.0), py=st.floats(-50.0, 50.0),
       circles=st.lists(st.tuples(st.floats(-60.0, 60.0), st.floats(-60.0, 60.0),
                                  st.floats(1.0, 40.0)), min_size=1, max_size=4),
       clearance=st.floats(0.0, 10.0), heading=st.none() | st.floats(-math.pi, math.pi),
       speed=st.floats(0.0, 20.0) | st.sampled_from([1e-24, 0.5 * AT_REST_MPS, AT_REST_MPS]))
def test_a_way_out_leaves_every_zone_it_enters(px, py, circles, clearance, heading, speed):
    """A lead-in ends clearance outside every zone it entered, and starts along the heading."""
    arr = np.array(circles)
    lead = way_out(np.array([px, py]), heading, speed, arr, clearance, None, LIMITS)
    assert lead is not None                     # no bounds: some way out always works
    entered = list(lead.crosses)
    if entered:
        gap = np.hypot(*(arr[entered, :2] - lead.via).T) - arr[entered, 2]
        assert np.all(gap >= clearance - 1e-6)
    if is_flying(heading, speed):
        assert abs(math.remainder(float(lead.path.heading(np.array([0.0]))[0]) - heading,
                                  2.0 * math.pi)) < 1e-9


def _random_way_outs(seed: int, count: int):
    """Yield ``count`` random drones, zones (some touching the drone) and areas."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        xy = rng.uniform(0.0, 1000.0, 2)
        flying = rng.random() < 0.85
        heading = float(rng.uniform(-math.pi, math.pi)) if flying else None
        speed = float(rng.uniform(3.0, 20.0)) if flying else 0.0
        zones = []
        for _ in range(int(rng.integers(0, 6))):
            r = float(rng.uniform(5.0, 200.0))
            d = float(rng.uniform(-0.8, 2.5)) * r
            a = float(rng.uniform(-math.pi, math.pi))
            zones.append((xy[0] + d * math.cos(a), xy[1] + d * math.sin(a), r))
        zones = np.array(zones).reshape(-1, 3)
        if len(zones) and rng.random() < 0.1:           # the drone on a zone's edge
            zones[0, 2] = float(np.hypot(*(xy - zones[0, :2])))
        bounds = (Bounds(*(xy - rng.uniform(10.0, 400.0, 2)), *(xy + rng.uniform(10.0, 400.0, 2)))
                  if rng.random() < 0.6 else None)
        yield xy, heading, speed, zones, float(rng.uniform(0.0, 10.0)), bounds


def test_the_screened_way_out_is_the_one_every_heading_tried_finds(monkeypatch):
    """The screening of all headings at once never changes the answer, to the last bit."""
    cases = list(_random_way_outs(7, 120))
    screened = [escape._way_out(*c, LIMITS) for c in cases]
    shortlists = []
    original = escape._shortlist

    def counting(*args):
        shortlists.append((len(args[3]), len(original(*args))))
        return original(*args)

    monkeypatch.setattr(escape, '_shortlist', counting)
    for c in cases:
        escape._way_out(*c, LIMITS)
    monkeypatch.setattr(escape, '_shortlist', lambda xy, heading, radius, headings, *a:
                        list(headings))
    for c, lead in zip(cases, screened):
        every = escape._way_out(*c, LIMITS)
        assert (lead is None) == (every is None), c
        if lead is not None:
            assert (lead.heading, lead.length_m, lead.inside_m, lead.entered_m, lead.crosses) \
                == (every.heading, every.length_m, every.inside_m, every.entered_m, every.crosses)
            assert np.array_equal(lead.via, every.via)
    tried, kept = np.sum(shortlists, axis=0)
    assert kept < 0.2 * tried, 'the screening lets (almost) every heading through'


def test_where_the_screening_is_sure_it_measures_as_the_lead_in_does():
    """Its lengths inside zones are _lead's exactly, its length to within the tolerance."""
    sure = 0
    for xy, heading, speed, zones, clearance, bounds in _random_way_outs(11, 40):
        flying = is_flying(heading, speed)
        radius = escape.START_RADIUS_FACTOR * LIMITS.turn_radius_m(speed) if flying else 0.0
        psi = np.linspace(-math.pi, math.pi, escape.DIRECTIONS, endpoint=False)
        keys, certain = escape._screen(xy, heading if flying else None, radius, psi, zones,
                                       clearance, bounds)
        for k in np.nonzero(certain)[0]:
            lead = escape._lead(xy, heading if flying else None, radius, float(psi[k]), zones,
                                clearance, bounds)
            assert (lead is None) == (not np.isfinite(keys[k, 2]))
            if lead is not None:
                assert (keys[k, 0], keys[k, 1]) == (lead.entered_m, lead.inside_m)
                assert abs(keys[k, 2] - lead.length_m) <= escape.SCREEN_LENGTH_TOL_M
            sure += 1
    assert sure > 0.8 * 40 * escape.DIRECTIONS


def test_lead_ins_too_long_to_screen_are_left_to_the_exact_one(monkeypatch):
    """A way out of a zone kilometres wide is not sampled for every heading at once."""
    here, zone = np.array([0.0, 0.0]), np.array([[100.0, 0.0, 8000.0]])
    psi = np.linspace(-math.pi, math.pi, escape.DIRECTIONS, endpoint=False)
    keys, certain = escape._screen(here, 0.0, 60.0, psi, zone, 5.0, None)
    assert not certain.any() and np.isinf(keys).all()
    lead = escape._way_out(here, 0.0, 15.0, zone, 5.0, None, LIMITS)
    monkeypatch.setattr(escape, '_shortlist', lambda xy, heading, radius, headings, *a:
                        list(headings))
    every = escape._way_out(here, 0.0, 15.0, zone, 5.0, None, LIMITS)
    assert (lead.heading, lead.length_m, lead.inside_m) == \
        (every.heading, every.length_m, every.inside_m)


def test_a_way_out_of_a_zone_a_thousand_kilometres_wide_is_sampled_coarsely():
    """At most MAX_LEAD_SAMPLES samples a lead-in: its lengths to a step, its memory bounded."""
    here, zone = np.array([0.0, 0.0]), np.array([[0.0, 0.0, 1.0e6]])
    tracemalloc.start()
    try:
        lead = escape._way_out(here, None, 0.0, zone, 5.0, None, LIMITS)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20e6, f'{peak / 1e6:.0f} MB'         # 0.5 m samples: about 1 GB
    step = lead.length_m / escape.MAX_LEAD_SAMPLES
    assert lead.crosses == (0,) and lead.entered_m == 0.0
    assert 1.0e6 <= lead.inside_m <= 1.0e6 + 2.0 * step
    assert lead.length_m >= 1.0e6 + 5.0                # out of it, and its clearance
    short = escape._way_out(here, None, 0.0, np.array([[0.0, 0.0, 4000.0]]), 5.0, None, LIMITS)
    assert short.inside_m == round(short.inside_m / escape.SAMPLE_STEP_M) * \
        escape.SAMPLE_STEP_M                           # 0.5 m samples up to 10 km


def test_the_screening_samples_only_zones_within_reach_and_so_much_at_once(monkeypatch):
    """Far zones cost it nothing; more values than it may hold leave every heading to _lead."""
    here = np.array([500.0, 500.0])
    near = [[560.0, 500.0, 30.0]]
    far = [[5000.0 + 40.0 * k, 9000.0, 10.0] for k in range(300)]      # out of reach
    psi = np.linspace(-math.pi, math.pi, escape.DIRECTIONS, endpoint=False)
    alone = escape._screen(here, 0.3, 50.0, psi, np.array(near), 2.0, None)
    keys, certain = escape._screen(here, 0.3, 50.0, psi, np.array(near + far), 2.0, None)
    assert certain.all() and np.array_equal(certain, alone[1])
    assert np.array_equal(keys, alone[0])
    monkeypatch.setattr(escape, 'SCREEN_MAX_VALUES', 1000)
    keys, certain = escape._screen(here, 0.3, 50.0, psi, np.array(near), 2.0, None)
    assert not certain.any()
    nan = escape._screen(np.array([math.nan, 0.0]), 0.3, 50.0, psi, np.array(near), 2.0, None)
    assert not nan[1].any()


def test_at_rest_the_way_out_of_one_zone_is_radial():
    lead = way_out(np.array([3.0, 4.0]), None, 0.0, np.array([[0.0, 0.0, 20.0]]), 2.0, None,
                   LIMITS)
    assert lead.heading == pytest.approx(math.atan2(4.0, 3.0))
    assert lead.inside_m == pytest.approx(15.0, abs=0.6)      # 20 - 5 m, sampled every 0.5 m
    assert np.hypot(*lead.via) >= 22.0 - 1e-6


def test_a_way_out_stays_in_the_area_or_there_is_none():
    bounds = Bounds(0.0, 0.0, 100.0, 100.0)
    lead = way_out(np.array([5.0, 50.0]), None, 0.0, np.array([[0.0, 50.0, 30.0]]), 1.0,
                   bounds, LIMITS)
    assert lead is not None and lead.path.inside(bounds)
    assert np.hypot(lead.via[0], lead.via[1] - 50.0) >= 31.0 - 1e-6
    walled = np.array([[50.0, 50.0, 200.0]])
    assert way_out(np.array([50.0, 50.0]), None, 0.0, walled, 1.0, bounds, LIMITS) is None


def test_a_way_out_does_not_run_into_a_second_zone_when_it_need_not():
    zones = np.array([[0.0, 0.0, 30.0], [60.0, 0.0, 25.0]])   # the second right of the first
    lead = way_out(np.array([10.0, 0.0]), None, 0.0, zones, 2.0, None, LIMITS)
    assert lead.crosses == (0,) and lead.entered_m == 0.0


def test_a_drone_too_fast_to_turn_away_brakes_to_a_stop():
    zone = np.array([[0.0, 80.0, 50.0]])           # edge 30 m ahead of a drone at 15 m/s
    lead = way_out(np.array([0.0, 0.0]), math.pi / 2, 15.0, zone, 2.0, None, LIMITS, psi=STOP)
    assert lead.heading is None and not lead.crosses
    assert lead.length_m == pytest.approx(1.02 * 15.0 ** 2 / 10.0 + 0.3, abs=1e-6)


def test_a_braked_turn_turns_inside_a_zone_a_turn_at_speed_runs_into():
    """Braking first, the drone turns on the tight circle of its low speed, within its limits."""
    limits = Limits(25.0, 5.0)
    strike = np.array([[330.0, 0.0, 300.0]])      # a wide zone, its edge 30 m ahead
    xy = np.zeros(2)
    at_speed = way_out(xy, 0.0, 15.0, strike, 4.0, None, limits, math.pi / 2)
    assert at_speed.entered_m > 0.0               # the 57 m circle at 15 m/s reaches in
    braked = way_out(xy, 0.0, 15.0, strike, 4.0, None, limits, BrakeTurn(math.pi / 2, 0.25))
    assert braked.entered_m == 0.0 and braked.crosses == ()
    assert braked.corner is not None and braked.corner_radius_m < 5.0
    # flown at its fastest from 15 m/s, the braked turn keeps every limit
    flown = fastest(braked.path, limits, 15.0).timed()
    top_speed, top_accel = max_speed_and_accel(flown)
    assert top_speed <= 15.0 + 1e-9 and top_accel <= 5.0 * (1.0 + 1e-6)
    t, pts = flown.sample(0.01)
    assert np.hypot(pts[:, 0] - 330.0, pts[:, 1]).min() > 300.0
    # a drone at rest has no braked turn, nor does a turn beyond 150 degrees
    assert way_out(xy, None, 0.0, strike, 4.0, None, limits, BrakeTurn(1.0, 0.5)) is None
    assert way_out(xy, 0.0, 15.0, strike, 4.0, None, limits, BrakeTurn(3.0, 0.5)) is None


def test_a_way_out_asked_again_is_the_same_and_cannot_be_changed():
    """The ladder asks for one drone's way out with every attempt: it is computed once."""
    strike = np.array([[0.0, 0.0, 100.0], [300.0, 50.0, 80.0]])
    limits = Limits(max_speed_mps=20.0, max_accel_mps2=10.0)
    args = (np.array([20.0, -30.0]), 0.3, 15.0, strike, 5.0, None, limits)
    lead = way_out(*args)
    again = way_out(np.array([20.0, -30.0]), 0.3, 15.0, strike.copy(), 5.0, None, limits)
    assert again is lead and lead is not None
    assert math.hypot(*(lead.via - strike[0, :2])) >= strike[0, 2]   # it leaves the zone
    with pytest.raises(ValueError):
        lead.via[0] = 0.0          # shared by every caller: read-only
    for other in (way_out(*args, psi=1.0), way_out(*args, psi=BrakeTurn(1.0, 0.5)),
                  way_out(np.array([20.0, -31.0]), *args[1:])):
        assert other is not lead
    assert way_out(*args, psi=1.0) is way_out(*args, psi=1.0)


def test_a_drone_flying_along_the_edge_of_the_area_brakes_before_it_turns_out_of_a_zone():
    """Every turn at its speed leaves the area; braked first, it leaves the zone inside it."""
    bounds = Bounds(0.0, 0.0, 2000.0, 2000.0)
    limits = Limits(25.0, 5.0)
    zone = np.array([[80.0, 40.0, 60.0]])         # the drone is 24 m inside, 9.6 m off the edge
    xy = np.array([60.0, 9.6])
    turns = np.linspace(-math.pi, math.pi, 36, endpoint=False)
    assert all(way_out(xy, math.pi, 20.0, zone, 2.0, bounds, limits, float(psi)) is None
               for psi in turns)
    lead = way_out(xy, math.pi, 20.0, zone, 2.0, bounds, limits)
    assert lead is not None and lead.corner is not None and lead.path.inside(bounds)
    assert math.dist(lead.via, zone[0, :2]) >= 62.0 - 1e-6
    flown = fastest(lead.path, limits, 20.0).timed()
    top_speed, top_accel = max_speed_and_accel(flown)
    assert top_speed <= 25.0 + 1e-9 and top_accel <= 5.0 * (1.0 + 1e-6)
    assert bounds.contains_all(flown.sample(0.01)[1])
