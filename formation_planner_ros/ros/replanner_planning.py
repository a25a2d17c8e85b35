"""
The replanner's planning step: one replan of the current state, gated, then published.

:class:`PlanningMixin` is the part of the
:class:`~formation_planner_ros.ros.replanner.Replanner` node that plans: it
takes one consistent snapshot of the inputs
(:class:`~formation_planner_ros.ros.replanner_state.ReplannerState`), plans
in flight from the handover instant (:func:`formation_planner_ros.core.replan.replan`,
the drones of other formations this one yields to as moving obstacles:
:mod:`formation_planner_ros.ros.other_formations`), lets the independent
audit (:func:`formation_planner_ros.safety.safety_gate`) refuse an unsafe
plan, and publishes each drone's flight as a ``nav_msgs/Path`` (CDR bytes,
poses at the drone's altitude) together with a ``/diagnostics`` status.
Nothing is published unless the lifecycle node is active. It holds no
planning logic of its own.
"""

from typing import Dict, FrozenSet, List, Optional, Tuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from formation_planner_ros.core.model import Pose2D, Threat
from formation_planner_ros.core.replan import (
    bound_for, Committed, LADDER_AGAIN, LADDER_QUICK, LADDER_REFLEX, LADDER_URGENT,
    LadderSlot, measured_states, Replan, replan as replan_in_flight)
from formation_planner_ros.core.result import FAIL_INTERNAL, FAIL_TIMEOUT, Plan
from formation_planner_ros.ros.conversions import plan_to_diagnostic_status
from formation_planner_ros.ros.flight_messages import flights_to_path_bytes
from formation_planner_ros.ros.params import ReplannerSettings, scenario_from_settings
from formation_planner_ros.ros.plan_worker import Outcome
from formation_planner_ros.safety import safety_gate

#: Name of the DiagnosticStatus of each replan.
DIAG_PLAN = 'replanner: plan'
#: What a replan answers while the lifecycle node is not active.
NOT_ACTIVE = 'not active: the replanner plans only in the lifecycle state active'
#: What a replan of the timer answers while inputs are missing (it stays pending).
WAITING = 'waiting'


#: The outcome of a replan cut short for a new strike zone across the committed flights.
PREEMPTED = 'cut short: a new strike zone lies across the committed flights'


class PlanningMixin:
    """Replans and publishes; mixed into the replanner node (see the module docstring)."""

    _planning_threats: FrozenSet[Threat] = frozenset()   # those of the running replan

    def _preempt_if_bound(self) -> None:
        """
        Cut the running replan short when a strike zone it does not know lies ahead.

        That is, when a committed flight enters a new (or changed) strike
        zone within ``URGENT_S`` of flight from now: the running replan's
        answer would not know it, and the one after it would come that much
        later (see :meth:`~.plan_worker.PlanWorker.preempt`).
        """
        if not self._worker.preemptible:
            return
        with self._state.lock:
            committed = self._state.committed
            new = [t for t in self._state.threats.values() if t not in self._planning_threats]
        bound = bound_for(committed, new, self.get_clock().now().nanoseconds * 1e-9)
        if bound and self._worker.preempt():
            self.get_logger().warn(
                f'a new strike zone lies across the committed flights of {", ".join(bound)}: '
                f'the running replan is cut short, the next one starts at once')

    @property
    def hardware_id(self) -> str:
        """Return the hardware_id of the statuses: ``replanner``, ``alpha/replanner``."""
        return self.get_fully_qualified_name().lstrip('/')

    def replan(self, trigger: str, waits_for_inputs: bool = False,
               token: Optional[int] = None) -> Outcome:
        """
        Plan from the current state and publish the paths when the plan is safe.

        Runs in the calling thread (the node calls it from its planning
        worker, whose ``token`` must still be current for the paths to be
        published). Returns ``(plan, text)``: ``plan`` is ``None`` when there
        was nothing to plan with (inputs missing), the planner raised, the
        plan was refused or the node is not active; ``text`` says what
        happened. With ``waits_for_inputs`` (the replan timer's jobs) a
        replan that lacks inputs stays pending instead of being reported.
        """
        with self._state.lock:
            if not self._active:
                return None, NOT_ACTIVE
            settings = self._state.settings
            missing = self._state.missing(settings, waits_for_inputs,
                                          self._steady.now().nanoseconds)
            if missing and waits_for_inputs:
                self._report_missing(missing, settings)
                return None, WAITING
            inputs = None if missing else self._state.take_inputs(settings)
            if inputs is not None:      # what a new threat set is compared with (preempt)
                self._planning_threats = frozenset(inputs.threats)
        if inputs is None:
            text = f'cannot plan yet: waiting for {", ".join(missing)}'
            self._publish_status(DiagnosticStatus.WARN, DIAG_PLAN, text, {'trigger': trigger})
            return None, text
        preemption = self._worker.preemption()      # this plan's flag (preempt)
        started_ns = self.get_clock().now().nanoseconds
        steady_ns = self._steady.now().nanoseconds
        now_s = started_ns * 1e-9
        handover_s = now_s + inputs.latency_s

        def horizon_at(at_s: float) -> float:
            """Return the time [s] to the goals from ``at_s`` [s] on the node clock."""
            if inputs.mission_start_ns is None:       # the mission clock does not run yet
                return settings.horizon_s
            elapsed = at_s - inputs.mission_start_ns * 1e-9
            return max(settings.min_horizon_s, settings.horizon_s - elapsed)

        horizon = horizon_at(handover_s)
        others, other_samples = (self._others.obstacles(handover_s) if self._others is not None
                                 else ([], {}))
        extra = {'trigger': trigger, 'replan': self._state.count('replans'),
                 'threats': len(inputs.threats), 'threats_stamp_ns': inputs.threats_stamp_ns,
                 'horizon_s': horizon, 'handover_in_s': inputs.latency_s,
                 'generation': inputs.generation, 'stale_poses': ', '.join(inputs.stale),
                 'other_drones': len(others)}
        ladder_steady_ns: Dict[str, int] = {}

        reflex_refused: List[str] = []      # the audit refused a reflex: plan without one

        def ladder_handover(phase: str) -> Optional[LadderSlot]:
            """Return the ladder phase's handover (its expected latency from now) and budget."""
            if phase in (LADDER_REFLEX, LADDER_URGENT) and reflex_refused:
                return None
            ladder_steady_ns[phase] = self._steady.now().nanoseconds
            latency, budget = {LADDER_URGENT: (inputs.urgent_s, inputs.urgent_budget_s),
                               LADDER_REFLEX: (inputs.reflex_s, inputs.reflex_budget_s),
                               LADDER_QUICK: (inputs.quick_ladder_s, inputs.quick_budget_s),
                               LADDER_AGAIN: (inputs.ladder_latency_s, None)}[phase]
            now = self.get_clock().now().nanoseconds * 1e-9
            later = now + latency
            if phase != LADDER_URGENT:
                return LadderSlot(later, horizon_at(later), budget)
            # the reflex after a failed full replan would come then: the full replan
            # gets the time of its expected latency, no more
            return LadderSlot(later, horizon_at(later), budget,
                              now + inputs.latency_s + inputs.reflex_s, inputs.full_budget_s)

        try:
            scenario = scenario_from_settings(settings, inputs.starts, inputs.goals,
                                              inputs.threats)
            poses = measured_states(inputs.committed, inputs.poses, now_s, inputs.latency_s,
                                    settings.tracking_tolerance_m)
            while True:
                out = replan_in_flight(
                    scenario, inputs.committed, handover_s, poses=poses, seed=settings.seed,
                    horizon_s=horizon, time_budget_s=settings.plan_timeout_s, others=others,
                    plan_fn=self._planner, measured_s=now_s, ladder_handover=ladder_handover,
                    cancelled=preemption.is_set)
                if self._worker.settle(preemption):     # a new zone across the flights
                    self._state.count('preempted')
                    self._state.mark_dirty()    # its inputs are planned again, at once
                    return None, PREEMPTED
                planned_steady_ns = self._steady.now().nanoseconds
                if out.full_cut_s is not None:
                    self._state.full_replan_cut(out.full_cut_s)
                    self.get_logger().warn(
                        f'the full replan was cut short after {out.full_cut_s:.3f} s (the '
                        f'urgent reflex left it less): the next ones expect '
                        f'{self._state.latency_s():.3f} s (node clock) to their handover')
                delay = out.handover_s - handover_s          # the ladder handed over later
                samples = ({n: (t - delay, xy) for n, (t, xy) in other_samples.items()}
                           if delay > 0.0 else other_samples)
                violations, audit = (safety_gate(
                    out.plan, scenario, out.states,
                    horizon if out.horizon_s is None else out.horizon_s, others=samples)
                    if out.plan.ok else ([], ''))
                if not (violations and out.ladder in (LADDER_REFLEX, LADDER_URGENT)):
                    break
                # never the reason to keep a plan that flies into the zone: try the ladder
                reflex_refused.extend(violations[:3])
                self.get_logger().warn('reflex refused by the independent audit '
                                       f'({"; ".join(reflex_refused)}): planning without it')
                extra['reflex_refused'] = '; '.join(reflex_refused)
            result = out.plan
            if out.ladder is not None:
                extra['ladder'] = out.ladder
            if out.full_cut_s is not None:     # the next one gets more time (full_replan_cut)
                extra['full_replan_cut_s'] = round(out.full_cut_s, 4)
            if delay != 0.0:      # the ladder handed over later (the urgent reflex: earlier)
                extra.update(handover_in_s=out.handover_s - now_s, horizon_s=out.horizon_s)
            if delay > 0.0:
                extra['handover_delayed_s'] = delay
            # Path messages only for a plan that passed the gate.
            paths = (self._path_messages(out, settings, started_ns)
                     if result.ok and not violations else None)
        except Exception as err:  # noqa: B902 - a planner fault must not stop the node
            return self._report_fault(f'planner raised {type(err).__name__}: {err}', extra,
                                      token)
        extra.update(audit=audit, step=out.step, kept=', '.join(out.kept),
                     unavoidable=', '.join(f'{d.id}: {z}' for d in result.drones
                                           for z in d.unavoidable))
        if violations:
            shown = '; '.join(violations[:3])
            extra['audit'] = shown
            return self._report_fault(
                f'plan refused: {len(violations)} violations in the independent audit: '
                f'{shown}', extra, token)
        if paths is not None:
            published_ns = self.get_clock().now().nanoseconds
            published_steady_ns = self._steady.now().nanoseconds
            wall_ns = published_steady_ns - steady_ns
            committed = Committed(out.flown, out.start_s, out.crosses).rebase(now_s)
            late_s = published_ns * 1e-9 - out.handover_s
            ladder_s = (None if out.ladder not in ladder_steady_ns else
                        (published_steady_ns - ladder_steady_ns[out.ladder]) * 1e-9)
            short = committed.short_of({d.id: d.goal for d in scenario.drones})
            if not self._publish_paths(paths, result, token, published_ns, committed,
                                       wall_ns * 1e-9, out.states, ladder_s, out.ladder,
                                       (published_steady_ns - planned_steady_ns) * 1e-9,
                                       bool(short), round(out.handover_s * 1e9)):
                return None, 'abandoned by the watchdog or deactivated: result discarded'
            if set(short) - set(result.held):
                self.get_logger().warn(
                    f'paths of {", ".join(sorted(set(short) - set(result.held)))} end short of '
                    f'their goals though the plan holds no such drone ({out.step}, ladder '
                    f'{out.ladder}): planning them again in {settings.retry_period_s:g} s')
            if late_s > 0.0:
                extra['handover_late_s'] = late_s    # the drones passed the handover already
                self.get_logger().warn(
                    f'paths published {late_s:.3f} s after their handover ({out.step}): '
                    f'a drone that flies the stamps jumps by what the new plan flew meanwhile')
            extra['paths_stamp_ns'] = started_ns
            # the audit and the Path bytes: what the node adds to planning before the wire
            extra['after_planning_s'] = round((published_steady_ns - planned_steady_ns) * 1e-9, 6)
            text = (f'published paths of {len(result.drones)} drones ({out.step}), '
                    f'planned in {result.planning_time_s:.3f} s ({trigger})')
            self.get_logger().info(text)
        else:
            if not self._worker.is_current(token):
                return None, 'abandoned by the watchdog: result discarded'
            text = f'planning failed: {result.failure}; keeping the last plan'
            with self._state.lock:
                committed = self._state.committed
            held = committed is not None and bool(committed.short_of(
                {d.id: d.goal for d in scenario.drones}))
            if result.failure_code in (FAIL_TIMEOUT, FAIL_INTERNAL) or held:
                self._worker.schedule_retry(settings.retry_period_s)
                text += f' (retry in {settings.retry_period_s:g} s)'
            self.get_logger().error(f'{text} ({trigger})')
        extra['last_plan_kept'] = (not result.ok) and self._state.last_plan is not None
        self._publish_diagnostics(plan_to_diagnostic_status(result, DIAG_PLAN,
                                                            self.hardware_id, extra))
        return result, text

    @staticmethod
    def _path_messages(out: Replan, settings: ReplannerSettings,
                       now_ns: int) -> Dict[str, bytes]:
        """Return each drone's Path (CDR bytes) from now on; raise ValueError if one is missing."""
        planned = sorted(out.flown)
        if planned != sorted(settings.drones):
            raise ValueError(f'plan has drones {planned}, expected {list(settings.drones)}')
        return flights_to_path_bytes(out.flown, now_ns, now_ns * 1e-9 - out.start_s,
                                     settings.frame_id, settings.path_dt,
                                     {d: settings.altitude_of(d) for d in out.flown})

    def _publish_paths(self, paths: Dict[str, bytes], result: Plan, token: Optional[int],
                       now_ns: int, committed: Committed, latency_s: float,
                       states: Dict[str, Pose2D],
                       ladder_latency_s: Optional[float] = None,
                       ladder: Optional[str] = None, post_s: Optional[float] = None,
                       short: bool = False, handover_ns: Optional[int] = None) -> bool:
        """
        Publish the paths unless the worker ``token`` was abandoned; return True if so.

        ``short``: a drone's flight ends short of its goal (it holds), so the
        state is planned again after ``retry_period_s``; ``handover_ns`` [ns]
        the plan's handover (node time).
        """
        with self._state.lock:
            # Published under the lock: neither the watchdog nor a deactivation
            # can come between the check and the publication.
            if not self._worker.is_current(token) or not self._active:
                return False
            for drone, path in paths.items():
                self._path_pubs[drone].publish(path)
            self._state.published(result, now_ns, committed, latency_s, states,
                                  ladder_latency_s, ladder, post_s, handover_ns)
            self._worker.cancel_retry()   # a fresh safe plan: no retry of an old fault
            if short:           # drones hover short of their goals: plan them again later
                self._worker.schedule_retry(self._state.settings.retry_period_s)
        return True

    def _report_fault(self, text: str, extra: Dict[str, object],
                      token: Optional[int] = None) -> Tuple[None, str]:
        """Log and report an internal fault of a replan (ERROR); the last plan stays."""
        with self._state.lock:
            if not self._worker.is_current(token):
                return None, 'abandoned by the watchdog: result discarded'
            self._state.count('faults')
        self._worker.schedule_retry(self._state.settings.retry_period_s)
        self.get_logger().error(f'{text}; keeping the last plan')
        self._publish_status(DiagnosticStatus.ERROR, DIAG_PLAN, text,
                             {**extra, 'last_plan_kept': self._state.last_plan is not None})
        return None, text

    def _publish_status(self, level: bytes, name: str, message: str,
                        values: Optional[Dict[str, object]] = None) -> None:
        """Publish one DiagnosticStatus of this node on /diagnostics."""
        self._publish_diagnostics(DiagnosticStatus(
            level=level, name=name, hardware_id=self.hardware_id, message=message,
            values=[KeyValue(key=k, value=str(v)) for k, v in (values or {}).items()]))

    def _publish_diagnostics(self, status: DiagnosticStatus) -> None:
        """Publish a status on /diagnostics (dropped while the node is not active)."""
        publisher = self._diag_pub
        if publisher is None:
            return
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status]
        publisher.publish(msg)
