"""
The ``replanner`` node: replans the formation's paths whenever threats change.

Subscribes ``/threats`` (MarkerArray), ``/<drone>/pose`` and ``/<drone>/goal``
(PoseStamped); publishes ``/<drone>/planned_path`` (Path, all drones with one
stamp) and ``/diagnostics``; serves ``~/replan`` (std_srvs/Trigger).

Events (a changed threat set, a new goal, a parameter change) mark the state
dirty; a timer on the node clock replans once per period at most, so bursts
coalesce, and an event that arrives during a plan causes one more plan after
it: the last state is never dropped. Only a plan the core calls ``ok``, and
that passes the independent audit of :mod:`formation_planner_ros.tools.audit`
(unless the plan carries warnings such as a drone leaving a zone it was
caught in), is published; otherwise the last safe plan stays on the
transient-local path topics and ``/diagnostics`` says why. The node converts
messages and calls :func:`formation_planner_ros.core.plan`; it holds no
planning logic.
"""

import sys
import threading
from typing import Dict, List, Optional, Tuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from formation_planner_ros import core
from formation_planner_ros.core.model import Pose2D, Threat
from formation_planner_ros.core.result import Plan
from formation_planner_ros.ros.conversions import (
    apply_marker_array, MessageError, ns_to_time, plan_to_diagnostic_status, plan_to_paths,
    pose_to_pose2d)
from formation_planner_ros.ros.params import (
    build_scenario, PARAMETER_NAMES, ParameterError, PARAMETERS, ReplannerSettings,
    settings_from_values, values_with)
from formation_planner_ros.tools.audit import audit_plan
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

NODE_NAME = 'replanner'
EXIT_BAD_INPUT = 2

#: ``/threats``: the publisher sends the full set each time (DELETEALL + ADDs);
#: transient-local so that a (re)started replanner gets the current set.
THREATS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Subscription side of ``/threats``: a few more samples kept while a plan
#: runs, so that incremental ADD/DELETE arrays are not overwritten.
THREATS_SUB_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: ``/<drone>/pose`` (sensor-like): best effort accepts reliable and
#: best-effort publishers alike.
POSE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=5, reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE)
#: ``/<drone>/goal``: latched, so a restarted replanner gets the last goal.
GOAL_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: ``/<drone>/planned_path``: a late subscriber gets the current plan.
PATH_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: ``/diagnostics``.
DIAGNOSTICS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE)

#: Name of the DiagnosticStatus of each replan, and of rejected input.
DIAG_PLAN = 'replanner: plan'
DIAG_INPUT = 'replanner: input'
_INPUT_DIAG_PERIOD_NS = 1_000_000_000
_LOG_THROTTLE_S = 1.0


def _start(settings: ReplannerSettings, poses: Dict[str, Pose2D], drone: str):
    """Return the start [m] of ``drone``: its parameter, else its first known pose."""
    start = settings.start_of(drone)
    if start is None and drone in poses:
        start = (poses[drone].x, poses[drone].y)
    return start


class Replanner(Node):
    """Replans all drones' paths around the current threats; see the module docstring."""

    def __init__(self, node_name: str = NODE_NAME, **kwargs) -> None:
        """
        Declare and check parameters, create topics, service and timer.

        Raises :class:`~formation_planner_ros.ros.params.ParameterError`
        when the parameters the node starts with are invalid.
        """
        super().__init__(node_name, **kwargs)
        self.declare_parameters('', list(PARAMETERS))
        self._settings = settings_from_values(self._parameter_values())
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self._lock = threading.Lock()
        self._threats: Dict[str, Threat] = {}
        self._poses: Dict[str, Pose2D] = {}
        self._goals: Dict[str, Tuple[float, float]] = {}
        self._generation = 1          # bumped by every event that needs a replan
        self._planned_generation = 0  # generation of the last replan attempt
        self._last_plan: Optional[Plan] = None
        self._mission_start_ns: Optional[int] = None
        self._replans = 0
        self._input_diag_ns: Dict[str, int] = {}
        self._rejected_since_diag: Dict[str, int] = {}
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._started_ns = self._steady.now().nanoseconds
        self._threats_received = False

        frame = self._settings.frame_id
        self._plan_group = MutuallyExclusiveCallbackGroup()
        self._input_group = MutuallyExclusiveCallbackGroup()
        self.create_subscription(MarkerArray, '/threats', self._on_threats, THREATS_SUB_QOS,
                                 callback_group=self._input_group)
        self._path_pubs = {}
        for drone in self._settings.drones:
            self.create_subscription(
                PoseStamped, f'/{drone}/pose',
                lambda msg, d=drone: self._on_pose(d, msg), POSE_QOS,
                callback_group=self._input_group)
            self.create_subscription(
                PoseStamped, f'/{drone}/goal',
                lambda msg, d=drone: self._on_goal(d, msg), GOAL_QOS,
                callback_group=self._input_group)
            self._path_pubs[drone] = self.create_publisher(
                Path, f'/{drone}/planned_path', PATH_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', DIAGNOSTICS_QOS)
        self.create_service(Trigger, '~/replan', self._on_replan_service,
                            callback_group=self._plan_group)
        # On the node clock: with use_sim_time the coalescing period is simulated
        # time, so a faster-than-real-time simulation does not delay replans.
        self._timer = self.create_timer(self._settings.replan_period_s, self._on_timer,
                                        callback_group=self._plan_group)
        self.get_logger().info(
            f'replanning {len(self._settings.drones)} drones '
            f'({", ".join(self._settings.drones)}) in frame {frame!r}, '
            f'method {self._settings.method!r}')

    # ------------------------------------------------------------------ parameters

    def _parameter_values(self) -> Dict[str, object]:
        return {name: self.get_parameter_or(name).value for name in PARAMETER_NAMES}

    def _check_parameters(self, parameters) -> SetParametersResult:
        try:
            settings_from_values(values_with(self._parameter_values(), parameters))
        except ParameterError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters) -> None:
        settings = settings_from_values(self._parameter_values())
        with self._lock:
            self._settings = settings
            self._generation += 1

    @property
    def settings(self) -> ReplannerSettings:
        """Return the current validated parameters."""
        return self._settings

    @property
    def last_plan(self) -> Optional[Plan]:
        """Return the last plan that was published (``None`` before the first)."""
        return self._last_plan

    @property
    def threats(self) -> Dict[str, Threat]:
        """Return a copy of the current threat set, by name ``'ns/id'``."""
        with self._lock:
            return dict(self._threats)

    # ---------------------------------------------------------------------- inputs

    def _on_threats(self, msg: MarkerArray) -> None:
        with self._lock:
            self._threats_received = True
            threats, rejected = apply_marker_array(self._threats, msg,
                                                   self._settings.frame_id)
            changed = threats != self._threats
            if changed:
                self._threats = threats
                self._generation += 1
        if rejected:
            self._report_rejected('threats', [str(r) for r in rejected])

    def _on_pose(self, drone: str, msg: PoseStamped) -> None:
        try:
            pose = pose_to_pose2d(msg, self._settings.frame_id)
        except MessageError as err:
            self._report_rejected('poses', [f'/{drone}/pose: {err}'])
            return
        with self._lock:
            if drone not in self._poses and self._settings.start_of(drone) is None:
                self._generation += 1   # the first pose of a drone without a start
            self._poses[drone] = pose

    def _on_goal(self, drone: str, msg: PoseStamped) -> None:
        try:
            pose = pose_to_pose2d(msg, self._settings.frame_id)
        except MessageError as err:
            self._report_rejected('goals', [f'/{drone}/goal: {err}'])
            return
        goal = (pose.x, pose.y)
        with self._lock:
            if self._goals.get(drone) != goal:
                self._goals[drone] = goal
                self._generation += 1

    def _report_rejected(self, category: str, reasons: List[str]) -> None:
        """Log rejected input (throttled) and report it on /diagnostics at most 1/s."""
        shown = '; '.join(reasons[:5])
        if len(reasons) > 5:
            shown += f' (+{len(reasons) - 5} more)'
        self.get_logger().warning(f'rejected {category}: {shown}',
                                  throttle_duration_sec=_LOG_THROTTLE_S)
        now = self._steady.now().nanoseconds
        with self._lock:
            count = self._rejected_since_diag.get(category, 0) + len(reasons)
            last = self._input_diag_ns.get(category)
            due = last is None or now - last >= _INPUT_DIAG_PERIOD_NS
            self._rejected_since_diag[category] = 0 if due else count
            if due:
                self._input_diag_ns[category] = now
        if due:
            status = DiagnosticStatus(
                level=DiagnosticStatus.WARN, name=f'{DIAG_INPUT} {category}',
                hardware_id=self.get_name(), message=f'rejected {category}: {shown}',
                values=[KeyValue(key='rejected', value=str(count))])
            self._publish_diagnostics(status)

    # --------------------------------------------------------------------- planning

    def _on_timer(self) -> None:
        with self._lock:
            dirty = self._generation != self._planned_generation
        if dirty:
            self.replan('event', only_when_ready=True)

    def _on_replan_service(self, request, response):
        result, why = self.replan('service')
        response.success = result is not None and result.ok
        response.message = why
        return response

    def _missing_inputs(self, settings: ReplannerSettings) -> List[str]:
        missing = []
        for drone in settings.drones:
            if drone not in self._poses and settings.start_of(drone) is None:
                missing.append(f'pose or start of {drone}')
            if drone not in self._goals and settings.goal_of(drone) is None:
                missing.append(f'goal of {drone}')
        return missing

    def _threats_pending(self, settings: ReplannerSettings) -> bool:
        """Return True while a /threats publisher exists whose set has not arrived yet."""
        if self._threats_received:
            return False
        waited_s = (self._steady.now().nanoseconds - self._started_ns) * 1e-9
        return (waited_s < settings.initial_threats_wait_s
                and self.count_publishers('/threats') > 0)

    def replan(self, trigger: str, only_when_ready: bool = False) -> Tuple[Optional[Plan], str]:
        """
        Plan from the current state and publish the paths when the plan is ok.

        Returns ``(plan, text)``: ``plan`` is ``None`` when there was nothing
        to plan with (inputs missing) or the planner raised; ``text`` says
        what happened. With ``only_when_ready`` a replan that lacks inputs
        stays pending instead of being reported.
        """
        with self._lock:
            settings = self._settings
            missing = self._missing_inputs(settings)
            if only_when_ready and self._threats_pending(settings):
                missing.append('the threat set of the /threats publisher')
            if missing and only_when_ready:
                self.get_logger().info(f'waiting for {", ".join(missing)}',
                                       throttle_duration_sec=5.0)
                return None, 'waiting'
            generation = self._generation
            if not missing:
                self._planned_generation = generation
            threats = [self._threats[k] for k in sorted(self._threats)]
            poses = {d: self._poses[d] for d in settings.drones if d in self._poses}
            goals = {d: self._goals.get(d) or settings.goal_of(d) for d in settings.drones}
            starts = {d: _start(settings, poses, d) for d in settings.drones}
            mission_start = self._mission_start_ns
        if missing:
            text = f'cannot plan yet: waiting for {", ".join(missing)}'
            self._publish_diagnostics(DiagnosticStatus(
                level=DiagnosticStatus.WARN, name=DIAG_PLAN, hardware_id=self.get_name(),
                message=text, values=[KeyValue(key='trigger', value=trigger)]))
            return None, text
        now_ns = self.get_clock().now().nanoseconds
        horizon = settings.horizon_s
        if mission_start is not None:
            elapsed = (now_ns - mission_start) * 1e-9
            horizon = max(settings.min_horizon_s, settings.horizon_s - elapsed)
        self._replans += 1
        extra = {'trigger': trigger, 'replan': self._replans, 'threats': len(threats),
                 'horizon_s': horizon, 'generation': generation}
        try:
            scenario = build_scenario(settings, starts, goals, threats)
            result = core.plan(scenario, seed=settings.seed, poses=poses or None,
                               horizon_s=horizon)
            paths = self._paths_of(result, settings, now_ns) if result.ok else None
            # The independent audit (tools.audit) as a second gate; a plan with
            # warnings (a drone leaving a zone it was caught in) fails it by design.
            violations = (audit_plan(result, scenario, poses=poses or None)
                          if result.ok and not result.warnings else [])
        except Exception as err:  # noqa: B902 - a planner fault must not stop the node
            return self._report_fault(f'planner raised {type(err).__name__}: {err}', extra)
        extra['audit'] = ('skipped (plan warnings)' if result.ok and result.warnings
                          else 'passed' if result.ok and not violations else '')
        if violations:
            shown = '; '.join(violations[:3])
            extra['audit'] = shown
            return self._report_fault(
                f'plan refused: {len(violations)} violations in the independent audit: '
                f'{shown}', extra)
        if paths is not None:
            for drone in settings.drones:
                self._path_pubs[drone].publish(paths[drone])
            with self._lock:
                self._last_plan = result
                if self._mission_start_ns is None:
                    self._mission_start_ns = now_ns
            text = (f'published paths of {len(result.drones)} drones, '
                    f'planned in {result.planning_time_s:.3f} s ({trigger})')
            self.get_logger().info(text)
        else:
            text = f'planning failed: {result.failure}; keeping the last plan'
            self.get_logger().error(f'{text} ({trigger})')
        extra['last_plan_kept'] = (not result.ok) and self._last_plan is not None
        self._publish_diagnostics(plan_to_diagnostic_status(
            result, DIAG_PLAN, self.get_name(), extra))
        return result, text

    @staticmethod
    def _paths_of(result: Plan, settings: ReplannerSettings, now_ns: int) -> Dict[str, Path]:
        """Return the Path of every drone of an ok plan; raise ValueError if one is missing."""
        planned = [d.id for d in result.drones]
        if sorted(planned) != sorted(settings.drones):
            raise ValueError(f'plan has drones {planned}, expected {list(settings.drones)}')
        return plan_to_paths(result, settings.frame_id, ns_to_time(now_ns), settings.path_dt)

    def _report_fault(self, text: str, extra: Dict[str, object]) -> Tuple[None, str]:
        """Log and report an internal fault of a replan; the last plan stays published."""
        self.get_logger().error(f'{text}; keeping the last plan')
        self._publish_diagnostics(DiagnosticStatus(
            level=DiagnosticStatus.ERROR, name=DIAG_PLAN, hardware_id=self.get_name(),
            message=text, values=[KeyValue(key=k, value=str(v)) for k, v in extra.items()]))
        return None, text

    def _publish_diagnostics(self, status: DiagnosticStatus) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status]
        self._diag_pub.publish(msg)


def main(args=None) -> int:
    """Run the replanner node until Ctrl-C; return 2 (one line on stderr) on bad parameters."""
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = Replanner()
        executor = MultiThreadedExecutor(num_threads=2)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ParameterError, ParameterException) as err:
        print(f'replanner: bad parameters: {err}', file=sys.stderr)
        code = EXIT_BAD_INPUT
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
