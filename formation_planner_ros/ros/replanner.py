"""
The ``replanner`` node: replans the formation's paths whenever threats change.

Subscribes ``threats`` (MarkerArray), ``<drone>/pose`` (or ``<drone>/odom``)
and ``<drone>/goal`` (PoseStamped); publishes ``<drone>/planned_path`` (Path,
all drones with one stamp, poses at the flight altitude), ``/diagnostics``
and ``formation_priority`` (std_msgs/Int32); serves ``~/replan`` and
``~/start`` (std_srvs/Trigger); the list with types and the parameters:
``replanner --help`` (:data:`HELP`). Names are relative (but ``/diagnostics``): a
namespace (``-r __ns:=/alpha``) moves the whole formation, and
``-r threats:=/threats`` lets several formations share one threat topic.
Other formations' paths (``other_paths``) are moving obstacles when this
one yields (``priority``, :mod:`formation_planner_ros.ros.other_formations`).

It is a managed (lifecycle) node: unconfigured and inactive it plans and
publishes nothing, active it plans, deactivated it keeps the last plan
latched; with ``autostart`` (the default) it configures and activates
itself at start (:mod:`formation_planner_ros.ros.lifecycle`).

Events (a changed threat set, a new goal, another formation's new path, a
parameter change) mark the state dirty
(:mod:`formation_planner_ros.ros.replanner_state`) and arm a timer on the
node clock, which hands one replan per ``replan_period_s`` at most to the
planning worker (:mod:`formation_planner_ros.ros.plan_worker`), so bursts
coalesce; an event during a plan causes one more plan after it (handed over
as the plan ends, once a period has passed): the last state is never
dropped. With nothing pending the timer does not tick. A new threat set or
goal is planned at once when the worker is idle and the last replan is a
period old; the first plan, 0.1 s after start, plans the latched inputs of a
start together. The subscriptions and the timers never wait for a plan,
so poses, threats and the clock are handled while the planner works; the
``~/replan`` service, which waits for its plan, is in a
:class:`~formation_planner_ros.ros.executor.WaitingCallbackGroup` (spin the
node on a :class:`~formation_planner_ros.ros.executor.NodeExecutor`, as
:func:`main` does, and it waits in a thread of its own). Each replan has a time budget
(``plan_timeout_s``); a watchdog on steady time abandons a planner that
hangs past ``watchdog_timeout_s`` (its result is never published) and goes
on in a new worker.

Only a plan the core calls ``ok``, and that passes the independent audit of
:mod:`formation_planner_ros.safety`, is turned into Path messages and
published (:mod:`formation_planner_ros.ros.replanner_planning`; a plan in
which a drone leaves a zone it was caught in is audited without that zone,
and the drone must leave it at once and never re-enter); otherwise the last
safe plan stays on the transient-local path topics and ``/diagnostics`` says
why. Bad input is rejected with a WARN naming the problem (throttled:
:mod:`formation_planner_ros.ros.throttle`) and the last good state is kept.
The node converts messages and calls the planner (by default
:func:`formation_planner_ros.core.plan`); it holds no planning logic. See
"Safety contract" in the README.
"""

import gc
import sys
import threading
from typing import Callable, Dict, List, Optional, Tuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from formation_planner_ros import core
from formation_planner_ros.core.model import Pose2D, Threat
from formation_planner_ros.core.result import Plan
from formation_planner_ros.ros.executor import NodeExecutor, WaitingCallbackGroup
from formation_planner_ros.ros.lifecycle import LifecycleMixin
from formation_planner_ros.ros.node_support import (
    docstring_summary, Endpoint, guarded, keep_freed_memory, NodeHelp, PUBLISHES, run_node,
    SERVES, SUBSCRIBES)
from formation_planner_ros.ros.other_formations import OtherFormations, PRIORITY_TOPIC
from formation_planner_ros.ros.params import (
    declare_replanner_parameters, PARAMETER_NAMES, ParameterError, PARAMETERS,
    POSE_INPUT_ODOMETRY, ReplannerSettings, settings_from_values, values_with)
from formation_planner_ros.ros.plan_worker import (
    Outcome, PlanWorker, SHUTDOWN_ERRORS, TRIGGER_PREEMPT)
from formation_planner_ros.ros.qos import (
    DIAGNOSTICS_QOS, GOAL_QOS, PATH_QOS, POSE_SUB_QOS, THREATS_SUB_QOS)
from formation_planner_ros.ros.qos_watch import publisher_events, QosWatch, subscription_events
from formation_planner_ros.ros.replanner_inputs import DIAG_INPUT, DIAG_MISSING, InputsMixin
from formation_planner_ros.ros.replanner_planning import (
    DIAG_PLAN, NOT_ACTIVE, PlanningMixin, PREEMPTED, WAITING)
from formation_planner_ros.ros.replanner_state import ReplannerState
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode
from rclpy.service import Service
from rclpy.subscription import Subscription
from rclpy.timer import Timer
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

NODE_NAME = 'replanner'

#: Name of the DiagnosticStatus of pose age (of each replan: DIAG_PLAN; of input: DIAG_INPUT).
DIAG_POSES = 'replanner: pose age'
__all__ = ['DIAG_INPUT', 'DIAG_MISSING', 'DIAG_PLAN', 'DIAG_POSES', 'main', 'Replanner']
#: Interpreter thread switch interval set by :func:`main` [s] (Python's default
#: is 5 ms): callbacks then wait at most this long for the planning thread to
#: yield the interpreter lock, instead of 5 ms per executor wake-up.
SWITCH_INTERVAL_S = 0.0005
#: Period of the watchdog, retry and pose-age checks [s] (steady time).
HEALTH_PERIOD_S = 0.1
#: The replan timer ticks this many times per ``replan_period_s`` while a replan
#: is pending, so that one waits at most this share of a period past its due time.
REPLAN_TICKS_PER_PERIOD = 4
#: ... but not more often than this [s].
MIN_REPLAN_TICK_S = 0.001

Planner = Callable[..., Plan]

#: What ``replanner --help`` prints (see :class:`~.node_support.NodeHelp`).
HELP = NodeHelp(
    prog=NODE_NAME, summary=docstring_summary(__doc__), parameters=PARAMETERS,
    endpoints=(
        Endpoint(SUBSCRIBES, 'threats', 'visualization_msgs/msg/MarkerArray',
                 'the threat set: CYLINDER markers, ns strike or detection (latched)'),
        Endpoint(SUBSCRIBES, '<drone>/pose', 'geometry_msgs/msg/PoseStamped',
                 'drone pose (pose_input: pose; speed from successive poses)'),
        Endpoint(SUBSCRIBES, '<drone>/odom', 'nav_msgs/msg/Odometry',
                 'drone state (pose_input: odometry; speed from the body-frame twist)'),
        Endpoint(SUBSCRIBES, '<drone>/goal', 'geometry_msgs/msg/PoseStamped',
                 "overrides the drone's goals entry (latched)"),
        Endpoint(PUBLISHES, '<drone>/planned_path', 'nav_msgs/msg/Path',
                 'the timed path of each safe plan, poses stamped when the drone is due '
                 'there (latched)'),
        Endpoint(PUBLISHES, '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray',
                 'replanner: plan, replanner: input <category>, replanner: pose age'),
        Endpoint(SUBSCRIBES, '<other_paths>', 'nav_msgs/msg/Path',
                 "other formations' drone paths: moving obstacles when this formation "
                 'yields (latched)'),
        Endpoint(SUBSCRIBES, '<namespace>/' + PRIORITY_TOPIC, 'std_msgs/msg/Int32',
                 'the priority of each other formation (latched)'),
        Endpoint(PUBLISHES, PRIORITY_TOPIC, 'std_msgs/msg/Int32',
                 "this formation's priority, lower = higher (latched, once active)"),
        Endpoint(SERVES, '~/replan', 'std_srvs/srv/Trigger', 'replan now; answers the outcome'),
        Endpoint(SERVES, '~/start', 'std_srvs/srv/Trigger',
                 'start the mission clock (mission_clock: service)'),
        Endpoint(SERVES, '~/change_state', 'lifecycle_msgs/srv/ChangeState',
                 'lifecycle transitions (with ~/get_state and the other lifecycle services)'),
    ),
    notes=('<drone> is each name of the drones parameter. Names without a leading / resolve '
           'under the node namespace (--ros-args -r __ns:=/alpha); ~/ is the node name. '
           'With use_sim_time:=true the node clock follows /clock.',
           'Example: replanner --ros-args --params-file config/formation.yaml'))


class Replanner(LifecycleMixin, InputsMixin, PlanningMixin, LifecycleNode):
    """Replans all drones' paths around the current threats; see the module docstring."""

    def __init__(self, node_name: str = NODE_NAME, planner: Planner = core.plan,
                 **kwargs) -> None:
        """
        Declare and check parameters; with ``autostart``, configure and activate.

        ``planner`` is called as ``planner(scenario, seed=, poses=,
        horizon_s=, time_budget_s=, fixed=, leads=, cancelled=)`` and returns a
        :class:`~formation_planner_ros.core.result.Plan` (default
        :func:`formation_planner_ros.core.plan`; tests inject faults here).
        Raises :class:`~formation_planner_ros.ros.params.ParameterError`
        when the parameters the node starts with are invalid.
        """
        super().__init__(node_name, **kwargs)
        declare_replanner_parameters(self)
        settings = settings_from_values(self._parameter_values())
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._planner = planner
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._active = False
        self._entities: List[object] = []    # subscriptions, services, timers (configured)
        self._path_pubs: Dict[str, object] = {}
        self._diag_pub = None
        self._others: Optional[OtherFormations] = None
        self._submit_lock = threading.Lock()
        self._last_submit_ns: Optional[int] = None
        self._replan_timer: Optional[Timer] = None
        self._new_state(settings)
        if settings.autostart:
            self.autostart()

    def _new_state(self, settings: ReplannerSettings) -> None:
        """Start from nothing: a fresh state and planning worker (not started yet)."""
        self._state = ReplannerState(settings, self._steady.now().nanoseconds)
        self._state.on_dirty = self._arm_replan_timer
        self._last_submit_ns = None    # node clock, when a replan was last handed over
        self._worker = PlanWorker(self.replan, self._state.lock, self.get_name(),
                                  lambda: rclpy.ok(context=self.context),
                                  on_abandon=self._state.mark_dirty,
                                  on_idle=self._on_worker_idle)

    # ------------------------------------------------------------------ lifecycle

    def _configure(self) -> None:
        """Create the state, the worker, topics, services and timers (lifecycle configure)."""
        self._release()
        settings = settings_from_values(self._parameter_values())
        self._new_state(settings)
        input_group = MutuallyExclusiveCallbackGroup()
        timer_group = MutuallyExclusiveCallbackGroup()
        add = self._entities.append
        # Relative names: a namespace (-r __ns:=/alpha) moves the whole node.
        # Raw: the bytes read by marker_wire, not a Python object per marker field.
        add(self.create_subscription(MarkerArray, 'threats',
                                     self._guarded('threats', self._on_threats),
                                     THREATS_SUB_QOS, callback_group=input_group,
                                     event_callbacks=subscription_events(), raw=True))
        # Other formations first: the priority publisher is announced before the paths.
        self._others = OtherFormations(
            self, settings.other_paths, settings.priority, settings.frame_id, self._state.lock,
            self._state.mark_dirty, lambda reasons: self._report_rejected('other_paths', reasons),
            callback_group=input_group)
        odometry = settings.pose_input == POSE_INPUT_ODOMETRY
        for drone in settings.drones:
            add(self.create_subscription(
                Odometry if odometry else PoseStamped,
                f'{drone}/odom' if odometry else f'{drone}/pose',
                self._guarded('poses', lambda msg, d=drone: self._on_pose(d, msg)), POSE_SUB_QOS,
                callback_group=input_group, event_callbacks=subscription_events()))
            add(self.create_subscription(
                PoseStamped, f'{drone}/goal',
                self._guarded('goals', lambda msg, d=drone: self._on_goal(d, msg)), GOAL_QOS,
                callback_group=input_group, event_callbacks=subscription_events()))
            self._path_pubs[drone] = self.create_lifecycle_publisher(
                Path, f'{drone}/planned_path', PATH_QOS, event_callbacks=publisher_events())
        self._diag_pub = self.create_lifecycle_publisher(
            DiagnosticArray, '/diagnostics', DIAGNOSTICS_QOS, event_callbacks=publisher_events())
        add(self.create_service(Trigger, '~/replan', self._on_replan_service,
                                callback_group=WaitingCallbackGroup()))
        add(self.create_service(Trigger, '~/start', self._on_start_service,
                                callback_group=MutuallyExclusiveCallbackGroup()))
        # On the node clock: with use_sim_time the coalescing period is simulated
        # time, so a faster-than-real-time simulation does not delay replans.
        # It runs only while a replan is pending (armed by every event): an idle
        # node does not wake its executor, and no tick takes the interpreter
        # from a running plan.
        tick_s = max(settings.replan_period_s / REPLAN_TICKS_PER_PERIOD, MIN_REPLAN_TICK_S)
        self._replan_timer = self.create_timer(tick_s, self._guarded('timer', self._on_timer),
                                               callback_group=timer_group)
        add(self._replan_timer)
        # Peers that cannot match a topic, told once (its timer is on steady time).
        add(QosWatch(self, timer_group, lambda check: self._guarded('timer', check),
                     busy=lambda: not self._worker.idle).timer)
        # Watchdog, retries and pose ages on steady time: they must run even
        # when simulated time stops.
        add(self.create_timer(HEALTH_PERIOD_S, self._guarded('timer', self._on_health),
                              callback_group=timer_group, clock=self._steady))
        self._worker.start()
        others = (f', yielding to the paths of {", ".join(self._others.formations())} by '
                  f'priority {settings.priority}' if self._others.topics else '')
        self.get_logger().info(
            f'replanning {len(settings.drones)} drones ({", ".join(settings.drones)}) in '
            f'frame {settings.frame_id!r}, method {settings.method!r}{others}')

    def _set_active(self, active: bool) -> None:
        """Start (from the current state: a replan is due) or stop planning and publishing."""
        if active and self._others is not None:
            self._others.publish_priority()   # before any path: the others learn who yields
        with self._state.lock:
            self._active = active
            if active:
                self._state.mark_dirty()

    def _release(self) -> None:
        """Stop the worker and destroy every entity of the configured node (idempotent)."""
        with self._state.lock:
            self._active = False
            self._replan_timer = None     # destroyed below: nothing arms it any more
        self._worker.stop()
        if self._others is not None:
            self._others.destroy()
            self._others = None
        for entity in self._entities:
            if isinstance(entity, Subscription):
                self.destroy_subscription(entity)
            elif isinstance(entity, Service):
                self.destroy_service(entity)
            elif isinstance(entity, Timer):
                self.destroy_timer(entity)
        for publisher in [*self._path_pubs.values(), self._diag_pub]:
            if publisher is not None:
                self.destroy_lifecycle_publisher(publisher)
        self._entities, self._path_pubs, self._diag_pub = [], {}, None

    def destroy_node(self) -> None:
        """Stop the planning worker (a running plan is abandoned), then destroy the node."""
        self._release()
        super().destroy_node()

    def _guarded(self, category: str, callback: Callable) -> Callable:
        """Return ``callback`` guarded: an exception is reported as rejected ``category`` input."""
        def report(err: Exception) -> None:
            self._report_rejected(category, [
                f'internal error while handling it: {type(err).__name__}: {err}'])

        return guarded(callback, self.context, self.get_logger(), report, category)

    # ------------------------------------------------------------------ parameters

    def _parameter_values(self) -> Dict[str, object]:
        return {name: self.get_parameter_or(name).value for name in PARAMETER_NAMES}

    def _check_parameters(self, parameters) -> SetParametersResult:
        try:
            settings = settings_from_values(values_with(self._parameter_values(), parameters))
            # the goals the drones have now (those of the topics too) and how they fly now
            problems = self._state.goal_problems(settings) + self._state.flight_problems(
                settings, self.get_clock().now().nanoseconds * 1e-9)
            if problems:
                raise ParameterError('; '.join(problems))
        except ParameterError as err:
            return SetParametersResult(successful=False, reason=str(err))
        except Exception as err:  # noqa: B902 - a bad value must be refused, not crash
            return SetParametersResult(successful=False,
                                       reason=f'invalid value: {type(err).__name__}: {err}')
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters) -> None:
        settings = settings_from_values(self._parameter_values())
        self._state.set_settings(settings)
        if self._others is not None:
            self._others.set_priority(settings.priority)

    # ------------------------------------------------------------------ properties

    @property
    def settings(self) -> ReplannerSettings:
        """Return the current validated parameters."""
        return self._state.settings

    @property
    def last_plan(self) -> Optional[Plan]:
        """Return the last plan that was published (``None`` before the first)."""
        return self._state.last_plan

    @property
    def planned_from(self) -> Dict[str, Pose2D]:
        """Return the drone states at the handover the last published plan started from."""
        with self._state.lock:
            return dict(self._state.last_states)

    @property
    def threats(self) -> Dict[str, Threat]:
        """Return a copy of the current threat set, by name ``'ns/id'``."""
        return self._state.threats

    @property
    def poses(self) -> Dict[str, Pose2D]:
        """Return a copy of the last accepted pose of each drone."""
        return self._state.poses

    @property
    def goals(self) -> Dict[str, Tuple[float, float]]:
        """Return a copy of the goals received on the goal topics [m]."""
        return self._state.goals

    @property
    def idle(self) -> bool:
        """Return True when no replan is pending, queued or running."""
        with self._state.lock:
            return not self._state.dirty and self._worker.idle

    @property
    def stats(self) -> Dict[str, int]:
        """
        Return counters since start.

        Messages taken (``threat_msgs``, ``pose_msgs``, ``goal_msgs``),
        ``rejected`` input items, ``replans`` attempted, ``published``
        plans, ``faults`` (planner raised, audit refused, hung), ``preempted``
        replans (cut short for a new strike zone across the committed flights),
        ``hung`` and ``other_path_msgs`` (paths of other formations taken).
        """
        with self._state.lock:
            others = 0 if self._others is None else self._others.received
            return {**self._state.stats(), 'hung': self._worker.hung, 'other_path_msgs': others}

    @property
    def active(self) -> bool:
        """Return whether the node plans and publishes (lifecycle state active)."""
        return self._active

    @property
    def yielding_to(self) -> List[str]:
        """Return the namespaces of the other formations this one yields to now."""
        return [] if self._others is None else self._others.yielding_to()

    # ---------------------------------------------------------------------- timers

    def _on_timer(self) -> None:
        """Hand over a pending replan once a period has passed; stop when none is left."""
        self._submit_if_dirty()
        with self._state.lock:
            timer = self._replan_timer
            # a replan that comes during a plan is handed over when it ends (_on_worker_idle)
            if timer is not None and not self._replan_pending():
                timer.cancel()

    def _replan_pending(self) -> bool:
        """Return True when a replan waits for the timer (state lock held)."""
        return (self._active and self._state.dirty and self._worker.idle
                and not self._worker.stopped)

    def _arm_replan_timer(self) -> None:
        """Start the replan timer again (an event asks for a replan; state lock held)."""
        timer = self._replan_timer
        if timer is not None and timer.is_canceled():
            timer.reset()

    def _on_worker_idle(self, outcome: Outcome) -> None:
        """After a plan: hand over what came meanwhile, at once when a period has passed."""
        if outcome[1] == WAITING:
            return      # inputs missing: they arm the timer as they come (or the health timer)
        try:
            # one cut short for a new zone: the next one at once (it cannot be cut short)
            preempted = outcome[1] == PREEMPTED
            if not self._submit_if_dirty(TRIGGER_PREEMPT if preempted else 'event',
                                         at_once=preempted):
                with self._state.lock:
                    if self._replan_pending():
                        self._arm_replan_timer()
        except SHUTDOWN_ERRORS:
            if rclpy.ok(context=self.context):
                raise
        except Exception as err:  # noqa: B902 - the planning thread must survive any fault
            self.get_logger().error(f'after a plan: {type(err).__name__}: {err}')

    def _plan_soon(self) -> None:
        """Plan a new threat set or goal at once (trigger ``input``; see the module doc)."""
        self._submit_if_dirty('input')

    def _submit_if_dirty(self, trigger: str = 'event', first: bool = False,
                         at_once: bool = False) -> bool:
        """
        Hand a replan to the worker when the state changed and the worker is idle.

        Only once the last one was handed over a ``replan_period_s`` ago;
        the ``first`` one (the health timer's) whenever it comes, and one
        that refines a reflex (trigger ``refine``) or is ``at_once`` at
        once. Returns True when a replan was handed over.
        """
        now_ns = self.get_clock().now().nanoseconds
        with self._submit_lock:
            with self._state.lock:
                due = self._active and self._state.dirty and self._worker.idle
                period_ns = self._state.settings.replan_period_s * 1e9
                refine = self._state.refine
            last = self._last_submit_ns
            if first:
                due = due and last is None
            else:
                due = due and last is not None and (refine or at_once
                                                    or not 0 <= now_ns - last < period_ns)
            if due:
                self._last_submit_ns = now_ns
                self._worker.submit('refine' if refine and not at_once else trigger,
                                    waits_for_inputs=True)
            return due

    def _on_replan_service(self, request, response):
        if not self._active:
            response.success, response.message = False, NOT_ACTIVE
            return response
        settings = self._state.settings
        wait_s = settings.watchdog_timeout_s + settings.plan_timeout_s + 1.0
        outcome = self._worker.submit('service', waits_for_inputs=False).wait(wait_s)
        if outcome is None:
            response.success = False
            response.message = (f'no plan result within {wait_s:.1f} s (the planner is busy '
                                'or hung); the last plan stays published')
            return response
        result, why = outcome
        response.success = result is not None and result.ok
        response.message = why
        return response

    def _on_health(self) -> None:
        """Steady-time checks: the clock rate, the planner watchdog, retries, pose ages."""
        try:
            self._state.mark_clocks(self.get_clock().now().nanoseconds,
                                    self._steady.now().nanoseconds)   # the clock rate
            hung = self._worker.abandon_if_hung(self._state.settings.watchdog_timeout_s)
            if hung is not None:
                self._report_fault(hung, {'hung': self._worker.hung})
            if self._worker.take_due_retry():
                self._state.mark_dirty()   # the replan timer plans the current state again
            if self._last_submit_ns is None:
                self._submit_if_dirty(first=True)    # whatever replan_period_s is
            with self._state.lock:
                if self._replan_pending():
                    self._arm_replan_timer()     # e.g. waiting for inputs that never bump
            self._report_pose_ages()
        except SHUTDOWN_ERRORS:
            if rclpy.ok(context=self.context):
                raise

    def _report_pose_ages(self) -> None:
        """
        Log a drone's pose going stale (WARN) and fresh again (INFO) once each.

        The details (age, last pose, ``pose_timeout_s``) go to the
        ``replanner: pose age`` status on /diagnostics: WARN once a second
        while a pose is stale, OK once when every pose is fresh again.
        """
        ages = self._state.pose_ages(self._steady.now().nanoseconds)
        if ages.went_stale:
            self.get_logger().warning('; '.join(f'{d}: pose stale ({age:.1f} s old)'
                                                for d, age, _ in ages.went_stale))
        if ages.recovered:
            self.get_logger().info('; '.join(f'{d}: pose fresh again (stale for {s:.1f} s)'
                                             for d, s in ages.recovered))
        if not ages.status_due:
            return
        limit_s = self._state.settings.pose_timeout_s
        if ages.stale:
            text = '; '.join(
                f'stale pose of {d}: last one {age:.1f} s ago (pose_timeout_s={limit_s:g}), '
                f'planning from it at ({p.x:.1f}, {p.y:.1f})' for d, age, p in ages.stale)
            values = {'stale': ', '.join(ages.still_stale), 'pose_timeout_s': limit_s}
            for d, age, p in ages.stale:
                values[f'{d}.age_s'] = f'{age:.2f}'
                values[f'{d}.last_pose'] = f'{p.x:.1f}, {p.y:.1f}'
            self._publish_status(DiagnosticStatus.WARN, DIAG_POSES, text, values)
        else:
            self._publish_status(DiagnosticStatus.OK, DIAG_POSES, 'poses fresh again ('
                                 + ', '.join(d for d, _ in ages.recovered) + ')')


def tune_process() -> None:
    """
    Set up the replanner's process: the switch interval, malloc, the garbage collector.

    :data:`SWITCH_INTERVAL_S`; freed memory kept for the next replan's
    arrays (:func:`~formation_planner_ros.ros.node_support.keep_freed_memory`);
    and the objects alive once the modules are imported (about 65 000:
    numpy, scipy, rclpy, this package) collected once and then frozen
    (``gc.freeze``): they live as long as the process, and every full
    collection of the cyclic garbage collector walked them all, 25-30 ms
    on the development machine, in the middle of whatever replan it came
    in; now it walks only what came after. What :func:`main` does before
    the node starts; harnesses that run the replanner in a process of their
    own call it too.
    """
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    keep_freed_memory()
    gc.collect()
    gc.freeze()


def main(args=None) -> int:
    """Run the replanner node until Ctrl-C; return 2 (one line on stderr) on bad parameters."""
    tune_process()
    # One thread for the callbacks (planning has its own, the ~/replan service
    # one while it waits): see formation_planner_ros.ros.executor for why.
    return run_node(Replanner, args, make_executor=NodeExecutor,
                    input_errors=(ParameterError,), node_help=HELP)


if __name__ == '__main__':
    sys.exit(main())
