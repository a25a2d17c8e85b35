"""
A running replanner and a probe node: the rig of the replanner's ROS tests.

The replanner runs with the parameters of ``config/formation.yaml`` (paper
scenario 1) on a NodeExecutor, as its ``main()`` runs it; the probe
publishes threats, poses (PoseStamped, or Odometry when the replanner runs
with ``pose_input: odometry``) and goals as a user would and collects what
comes back. Use it as a context manager: the nodes are destroyed on leaving, and
also when the rig's own start-up waits fail. Every wait has a deadline and
raises :class:`~formation_planner_ros.evaluation.ros_harness.WaitTimeout`
when it passes.
"""

import dataclasses
import threading
import time
from typing import Callable, Dict, List, Optional, Tuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from formation_planner_ros import core
from formation_planner_ros.core import load_scenario
from formation_planner_ros.core.model import Pose2D, STRIKE, Threat
from formation_planner_ros.core.result import STATUS_FAILED
from formation_planner_ros.evaluation.package_files import scenario_file
from formation_planner_ros.evaluation.ros_harness import (
    call_service, Collector, params_file_args, spin_for, spin_until, wait_for_discovery,
    wait_for_service, WaitTimeout)
from formation_planner_ros.ros.conversions import (
    path_to_arrays, pose2d_to_pose_stamped, time_to_ns)
from formation_planner_ros.ros.executor import NodeExecutor
from formation_planner_ros.ros.params import POSE_INPUT_ODOMETRY
from formation_planner_ros.ros.path_echo import segment_distances
from formation_planner_ros.ros.qos import (
    DIAGNOSTICS_QOS, GOAL_QOS, PATH_QOS, PATH_RECORD_QOS, THREATS_QOS)
from formation_planner_ros.ros.replanner import DIAG_PLAN, Replanner
from formation_planner_ros.ros.threat_markers import threats_to_marker_array
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
import numpy as np
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter_client import AsyncParameterClient
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

#: Paper scenario 1, as the replanner's parameter file has it.
SCENARIO_1 = load_scenario(scenario_file('paper_scenario1.yaml'))
DRONES: Tuple[str, ...] = tuple(d.id for d in SCENARIO_1.drones)
STARTS: Dict[str, Tuple[float, float]] = {d.id: d.start for d in SCENARIO_1.drones}
GOALS: Dict[str, Tuple[float, float]] = {d.id: d.goal for d in SCENARIO_1.drones}
TIMEOUT_S = 20.0
#: Threats placed against scenario 1's paths: away from every path (a good later message).
FAR = Threat('strike/900', STRIKE, (1900.0, 150.0), 30.0)
#: A threat across uav1's straight line to its goal.
ON_PATH = Threat('strike/1', STRIKE, (875.0, 975.0), 80.0)
#: A pop-up around uav1's start (not uav2's, 100 m away).
CAUGHT = Threat('strike/3', STRIKE, (170.0, 110.0), 50.0)


def _expect(condition: bool, message: str) -> None:
    if not condition:
        raise WaitTimeout(message)


class Rig:
    """The replanner under test, a probe node and one executor; a context manager."""

    def __init__(self, context, overrides=(), planner: Optional[Callable] = None,
                 single_threaded: bool = False, wait_first_plan: bool = True,
                 params_file: bool = True, timeout_s: float = TIMEOUT_S) -> None:
        """
        Start both nodes, wait for discovery of every topic, publish an empty threat set.

        ``single_threaded`` spins a plain ``SingleThreadedExecutor`` (the
        ``~/replan`` service then waits in the spinning thread), else the
        :class:`~formation_planner_ros.ros.executor.NodeExecutor` of the
        replanner's ``main()``; ``params_file`` False
        starts the replanner from its defaults and ``overrides`` only;
        ``wait_first_plan`` waits for the first paths and their plan status.
        Each start-up wait lasts ``timeout_s`` [s] at most; when one fails the
        nodes are destroyed before the error propagates.
        """
        kwargs = {} if planner is None else {'planner': planner}
        self.replanner = Replanner(context=context,
                                   cli_args=params_file_args() if params_file else None,
                                   parameter_overrides=list(overrides), **kwargs)
        self.probe = Node('probe', context=context)
        self.executor = (SingleThreadedExecutor(context=context) if single_threaded else
                         NodeExecutor(context=context))
        self._destroyed = False
        try:
            self.executor.add_node(self.replanner)
            self.executor.add_node(self.probe)
            self._create_probe_entities()
            self._wait_ready(wait_first_plan, timeout_s)
        except BaseException:
            self.destroy()
            raise

    def _create_probe_entities(self) -> None:
        self.paths = {d: Collector(self.probe, Path, f'/{d}/planned_path', PATH_RECORD_QOS)
                      for d in DRONES}
        self.diagnostics = Collector(self.probe, DiagnosticArray, '/diagnostics',
                                     DIAGNOSTICS_QOS)
        self.threat_pub = self.probe.create_publisher(MarkerArray, '/threats', THREATS_QOS)
        self.odometry = self.replanner.settings.pose_input == POSE_INPUT_ODOMETRY
        self.pose_topic = 'odom' if self.odometry else 'pose'
        self.pose_pubs = {d: self.probe.create_publisher(
            Odometry if self.odometry else PoseStamped, f'/{d}/{self.pose_topic}', 10)
            for d in DRONES}
        self.goal_pubs = {d: self.probe.create_publisher(PoseStamped, f'/{d}/goal', GOAL_QOS)
                          for d in DRONES}
        self.client = self.probe.create_client(Trigger, '/replanner/replan')
        self.start_client = self.probe.create_client(Trigger, '/replanner/start')

    def _wait_ready(self, wait_first_plan: bool, timeout_s: float) -> None:
        topics = [f'/{d}/{name}' for d in DRONES
                  for name in ('planned_path', self.pose_topic, 'goal')]
        for topic in topics + ['/threats', '/diagnostics']:
            _expect(wait_for_discovery(self.probe, topic, n_pubs=1, n_subs=1,
                                       timeout_s=timeout_s, executor=self.executor),
                    f'{topic} not discovered')
        _expect(wait_for_service(self.client, self.executor, timeout_s), 'no ~/replan service')
        self.publish_threats([])
        if wait_first_plan:
            self.wait_paths(1, timeout_s)
            self.wait_plan_status(1, timeout_s)   # its status too: never taken for a later one

    def __enter__(self) -> 'Rig':
        """Return the running rig."""
        return self

    def __exit__(self, *exc) -> None:
        """Destroy both nodes."""
        self.destroy()

    # ------------------------------------------------------------------ publishing

    def publish_threats(self, threats) -> None:
        """Publish the full threat set (DELETEALL + ADDs)."""
        self.threat_pub.publish(threats_to_marker_array(threats, 'map'))

    def publish_pose(self, drone: str, x: float, y: float, heading: float = 0.8) -> None:
        """Publish a good pose of ``drone`` [m], [rad] (an Odometry at rest with odometry)."""
        if self.odometry:
            self.publish_odometry(drone, x, y, heading)
            return
        self.pose_pubs[drone].publish(pose2d_to_pose_stamped(Pose2D(x, y, heading), 'map'))

    def publish_odometry(self, drone: str, x: float, y: float, heading: float = 0.8,
                         forward_mps: float = 0.0, left_mps: float = 0.0) -> Odometry:
        """
        Publish an Odometry of ``drone`` (pose_input: odometry) and return it.

        Position [m] and yaw ``heading`` [rad] in the map frame; the twist
        [m/s] in the body frame (``child_frame_id``), as nav_msgs/Odometry
        defines it: ``forward_mps`` along the heading, ``left_mps`` across it.
        """
        pose = pose2d_to_pose_stamped(Pose2D(x, y, heading), 'map')
        msg = Odometry(header=pose.header, child_frame_id=f'{drone}/base_link')
        msg.pose.pose = pose.pose
        msg.twist.twist.linear.x = float(forward_mps)
        msg.twist.twist.linear.y = float(left_mps)
        self.pose_pubs[drone].publish(msg)
        return msg

    def publish_goal(self, drone: str, x: float, y: float) -> None:
        """Publish a goal of ``drone`` [m]."""
        self.goal_pubs[drone].publish(pose2d_to_pose_stamped(Pose2D(x, y, 0.0), 'map'))

    # ---------------------------------------------------------------------- waiting

    def publications(self) -> int:
        """Return how many path messages each drone received (the minimum over drones)."""
        return min(len(c) for c in self.paths.values())

    def wait_paths(self, count: int, timeout_s: float = TIMEOUT_S):
        """Spin until every drone received ``count`` paths; return the last of each."""
        _expect(spin_until(self.executor, lambda: self.publications() >= count, timeout_s),
                f'expected {count} path publications, got {self.publications()}')
        return {d: c.last for d, c in self.paths.items()}

    def settle(self, timeout_s: float = TIMEOUT_S) -> int:
        """Spin until the replanner is idle and every published plan arrived; return the count."""
        def settled():
            return (self.replanner.idle
                    and self.publications() >= self.replanner.stats['published'])

        _expect(spin_until(self.executor, settled, timeout_s), 'the replanner did not settle')
        return self.publications()

    def statuses(self, name: str = DIAG_PLAN, since: int = 0) -> List[DiagnosticStatus]:
        """Return the DiagnosticStatus entries called ``name`` from message ``since`` on."""
        return [s for m in self.diagnostics.messages[since:] for s in m.status
                if s.name == name]

    def wait_status(self, name: str, since: int, predicate=lambda s: True,
                    timeout_s: float = TIMEOUT_S) -> DiagnosticStatus:
        """Spin until a status ``name`` that satisfies ``predicate`` arrived after ``since``."""
        def found():
            return [s for s in self.statuses(name, since) if predicate(s)]

        _expect(spin_until(self.executor, lambda: bool(found()), timeout_s),
                f'no {name!r} status as expected; got '
                f'{[(s.level, s.message) for s in self.statuses(name, since)]}')
        return found()[-1]

    def wait_plan_status(self, count: int, timeout_s: float = TIMEOUT_S) -> DiagnosticStatus:
        """Spin until ``count`` replan statuses arrived in all; return the last one."""
        _expect(spin_until(self.executor, lambda: len(self.statuses(DIAG_PLAN)) >= count,
                           timeout_s), 'no replan diagnostics')
        return self.statuses(DIAG_PLAN)[-1]

    def mark(self) -> int:
        """Return the current number of diagnostics messages (for ``since``)."""
        return len(self.diagnostics.messages)

    def replan(self, timeout_s: float = TIMEOUT_S):
        """Call ~/replan and return the response; raise at the deadline [s]."""
        return call_service(self.client, Trigger.Request(), self.executor, timeout_s)

    def start_mission(self, timeout_s: float = TIMEOUT_S):
        """Call ~/start (the mission clock) and return the response; raise at the deadline [s]."""
        _expect(wait_for_service(self.start_client, self.executor, timeout_s),
                'no ~/start service')
        return call_service(self.start_client, Trigger.Request(), self.executor, timeout_s)

    def set_parameters(self, *params):
        """Set parameters through the parameter services; return the results."""
        client = AsyncParameterClient(self.probe, 'replanner')
        _expect(spin_until(self.executor, client.services_are_ready, TIMEOUT_S),
                'no parameter services')
        future = client.set_parameters(list(params))
        _expect(spin_until(self.executor, future.done, TIMEOUT_S), 'no set_parameters answer')
        return future.result().results

    def expect_plan_kept(self, first: Dict[str, Path], count: int) -> None:
        """
        Check that no new path was published and a late subscriber gets the last safe plan.

        ``first`` are the paths published last, ``count`` how many were
        published in all; raises AssertionError otherwise.
        """
        self.spin(0.3)
        if self.publications() != count:
            raise AssertionError('an unsafe or failed plan was published')
        late = Collector(self.probe, Path, '/uav1/planned_path', PATH_QOS)
        try:
            _expect(spin_until(self.executor, lambda: len(late) >= 1, TIMEOUT_S),
                    'a late subscriber got no plan')
            if stamp(late.last) != stamp(first['uav1']):
                raise AssertionError('a late subscriber got another plan than the last safe one')
        finally:
            self.probe.destroy_subscription(late.subscription)

    def spin(self, duration_s: float) -> None:
        """Spin for ``duration_s`` [s] of wall time."""
        spin_for(self.executor, duration_s)

    def destroy(self) -> None:
        """Destroy both nodes (once; later calls do nothing)."""
        if self._destroyed:
            return
        self._destroyed = True
        self.executor.shutdown(timeout_sec=2.0)
        self.replanner.destroy_node()
        self.probe.destroy_node()


class FaultyPlanner:
    """The real core planner, or a fault: raise, return garbage, hang until released, ..."""

    def __init__(self, visible_ids=()) -> None:
        """Start in mode ``'ok'``; mode ``'half-blind'`` sees only the threats ``visible_ids``."""
        self.mode = 'ok'
        self.visible_ids = set(visible_ids)
        self.release = threading.Event()
        self.budgets = []
        self.hung_returned = threading.Event()
        self.slow_s = 1.0
        self.slowed = threading.Event()

    def __call__(self, scenario, **kwargs):
        """Plan like :func:`formation_planner_ros.core.plan`, unless a fault is set."""
        self.budgets.append(kwargs.get('time_budget_s'))
        mode = self.mode
        if mode == 'raise':
            raise RuntimeError('injected fault')
        if mode == 'garbage':
            return None
        if mode == 'blind':   # ignores every threat: an unsafe "ok" plan
            return core.plan(dataclasses.replace(scenario, threats=()), **kwargs)
        if mode == 'half-blind':   # sees only some threats (the zone a drone is caught in)
            seen = tuple(t for t in scenario.threats if t.id in self.visible_ids)
            return core.plan(dataclasses.replace(scenario, threats=seen), **kwargs)
        if mode == 'fail':      # no plan at all (only the reflexes and holds answer)
            return dataclasses.replace(core.plan(scenario, **kwargs), status=STATUS_FAILED,
                                       drones=(), failure='no plan (injected)')
        if mode == 'no-full' and len(scenario.drones) == len(DRONES):
            # a hard pop-up's: no plan of the whole formation (the ladder plans fewer drones)
            failed = core.plan(scenario, **kwargs)
            return dataclasses.replace(failed, status=STATUS_FAILED, drones=(),
                                       failure='no plan of all drones (injected)')
        if mode == 'slow':   # once: a plan that takes slow_s longer (a loaded machine)
            self.mode = 'ok'
            self.slowed.set()
            time.sleep(self.slow_s)
            return core.plan(scenario, **kwargs)
        if mode == 'hang':   # once: the next call plans again
            self.mode = 'ok'
            self.release.wait(30.0)
            result = core.plan(scenario, **kwargs)
            self.hung_returned.set()
            return result
        return core.plan(scenario, **kwargs)


def stamp(path: Path) -> int:
    """Return a path's header stamp [ns]."""
    return time_to_ns(path.header.stamp)


def polyline_clearance(xy: np.ndarray, center, radius: float) -> float:
    """Return the least distance [m] of the polyline ``xy`` [m] from a circle's boundary."""
    return float(segment_distances(xy, center).min()) - radius


def min_distance(path: Path, center) -> float:
    """Return the least distance [m] of a path's poses from ``center``."""
    _, xy, _ = path_to_arrays(path)
    return float(np.min(np.hypot(xy[:, 0] - center[0], xy[:, 1] - center[1])))
