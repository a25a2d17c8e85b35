"""
The replanner's inputs: threats, poses, goals and ``~/start``, and reports of bad input.

:class:`InputsMixin` is the part of the
:class:`~formation_planner_ros.ros.replanner.Replanner` node that takes its
input messages: each callback converts a message
(:mod:`formation_planner_ros.ros.conversions`) and hands the result to the
node's :class:`~formation_planner_ros.ros.replanner_state.ReplannerState`;
input that cannot be used is rejected with a WARN naming the problem, on the
log and on ``/diagnostics`` (throttled), and the last good state is kept.
"""

from typing import List

from diagnostic_msgs.msg import DiagnosticStatus
from formation_planner_ros.ros.conversions import MessageError, pose_to_pose2d, time_to_ns
from formation_planner_ros.ros.flight_messages import odometry_to_pose2d
from formation_planner_ros.ros.marker_wire import decode_marker_array
from formation_planner_ros.ros.params import POSE_INPUT_ODOMETRY, ReplannerSettings
from formation_planner_ros.ros.threat_markers import apply_marker_array
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry

#: Name of the DiagnosticStatus of rejected input (followed by its category).
DIAG_INPUT = 'replanner: input'
#: Name of the DiagnosticStatus that says which goals or poses never came.
DIAG_MISSING = 'replanner: input missing'


class InputsMixin:
    """Input callbacks of the replanner node (see the module docstring)."""

    def _on_threats(self, data: bytes) -> None:
        """Apply a threat MarkerArray, its CDR bytes (a raw subscription: see marker_wire)."""
        current = self._state.threat_message()
        settings = self._state.settings
        try:
            msg = decode_marker_array(data)
            threats, rejected = apply_marker_array(current, msg, settings.frame_id,
                                                   settings.max_threats)
        except ValueError as err:       # MessageError too
            self._report_rejected('threats', [str(err)])
            return
        # Only this callback (one mutually exclusive group) writes the set.
        self._state.set_threats(threats, max((time_to_ns(m.header.stamp) for m in msg.markers),
                                             default=0))
        if rejected:
            self._report_rejected('threats', [str(r) for r in rejected])
        self._preempt_if_bound()
        self._plan_soon()

    def _on_pose(self, drone: str, msg) -> None:
        self._state.count('pose_msgs')
        frame = self._state.settings.frame_id
        try:
            pose = (odometry_to_pose2d(msg, frame) if isinstance(msg, Odometry)
                    else pose_to_pose2d(msg, frame))
        except MessageError as err:
            topic = 'odom' if isinstance(msg, Odometry) else 'pose'
            self._report_rejected('poses', [f'/{drone}/{topic}: {err}'])
            return
        if self._state.set_pose(drone, pose, self._steady.now().nanoseconds,
                                self.get_clock().now().nanoseconds,
                                time_to_ns(msg.header.stamp)):
            self.get_logger().info(f'mission clock started: {drone} moved')

    def _on_start_service(self, request, response):
        started = self._state.start_mission(self.get_clock().now().nanoseconds)
        response.success = started
        response.message = ('mission clock started: horizon_s counts from now' if started
                            else 'the mission clock runs already')
        return response

    def _on_goal(self, drone: str, msg: PoseStamped) -> None:
        self._state.count('goal_msgs')
        try:
            pose = pose_to_pose2d(msg, self._state.settings.frame_id)
        except MessageError as err:
            self._report_rejected('goals', [f'/{drone}/goal: {err}'])
            return
        problem = self._state.set_goal(drone, (pose.x, pose.y))
        if problem is not None:
            self._report_rejected('goals', [f'/{drone}/goal: {problem}; the goal stays'])
            return
        self._plan_soon()

    def _report_rejected(self, category: str, reasons: List[str]) -> None:
        """
        Log rejected input and report it on /diagnostics (WARN).

        Throttled per category and kind of problem (the first reason with its
        values blanked): at most one log line and one status per second each,
        with the count of rejections since the last report.
        """
        shown = '; '.join(reasons[:5])
        if len(reasons) > 5:
            shown += f' (+{len(reasons) - 5} more)'
        count = self._state.rejected(category, reasons, self._steady.now().nanoseconds)
        if count is not None:
            self.get_logger().warning(f'rejected {category} ({count}): {shown}')
            self._publish_status(DiagnosticStatus.WARN, f'{DIAG_INPUT} {category}',
                                 f'rejected {category}: {shown}', {'rejected': count})

    def _report_missing(self, missing: List[str], settings: ReplannerSettings) -> None:
        """
        Say what a replan waits for: INFO during the start-up wait, then one ERROR.

        After ``initial_threats_wait_s`` a drone still without a goal or a
        pose is reported once at ERROR (log and ``/diagnostics``), naming the
        parameter and the topic that would give it; then the node is quiet.
        """
        if self._state.waited_s(self._steady.now().nanoseconds) < \
                settings.initial_threats_wait_s:
            self.get_logger().info(f'waiting for {", ".join(missing)}',
                                   throttle_duration_sec=5.0)
            return
        overdue = self._state.overdue(settings)
        if overdue is None:
            return
        goals, poses = overdue
        pose_topic = 'odom' if settings.pose_input == POSE_INPUT_ODOMETRY else 'pose'
        parts = []
        if goals:
            topics = ', '.join(self.resolve_topic_name(f'{d}/goal') for d in goals)
            parts.append(f'no goal for {", ".join(goals)}: set the goals parameter (x, y per '
                         f'drone) or publish geometry_msgs/PoseStamped on {topics}')
        if poses:
            topics = ', '.join(self.resolve_topic_name(f'{d}/{pose_topic}') for d in poses)
            parts.append(f'no pose of {", ".join(poses)}: set the starts parameter or publish '
                         f'on {topics}')
        text = f'cannot plan: {"; ".join(parts)}; planning starts when they arrive'
        self.get_logger().error(text)
        self._publish_status(DiagnosticStatus.ERROR, DIAG_MISSING, text,
                             {'goals': ', '.join(goals), 'poses': ', '.join(poses)})
