"""
Threat publisher: pops up the threats of a scenario at their own times.

The threats come from the scenario YAML named by the parameter
``scenario_file`` (each threat's ``appear_s``, default 0, and an optional
``disappear_s``), or from the
parameters ``threats`` / ``threat_kinds`` (handy for tests). Whenever the
set of active threats changes, the node publishes the FULL current set on
``threats`` (one DELETEALL, then one ADD per threat), reliable and
transient-local, so that a late subscriber gets the current set. The
service ``~/clear`` (std_srvs/Trigger) deletes every threat for good. Names
are relative: in a namespace (``-r __ns:=/alpha``) the topic is
``/alpha/threats`` (``-r threats:=/threats`` shares one threat topic between
formations).

Times are on the node clock: with ``use_sim_time`` they count from
simulated time 0 (the mission start of ``mock_formation``), otherwise from
the moment the node started.
"""

from dataclasses import dataclass
import math
from typing import List, Optional, Sequence, Tuple

from formation_planner_ros.core import load_scenario, ScenarioError
from formation_planner_ros.core.model import COORDINATE_LIMIT_M, STRIKE, Threat, THREAT_KINDS
from formation_planner_ros.ros.node_support import (
    docstring_summary, Endpoint, NodeHelp, NodeInputError, optional_list, PUBLISHES, run_node,
    SERVES)
from formation_planner_ros.ros.parameter_table import (
    declare_parameter_table, ParameterSpec, Type)
from formation_planner_ros.ros.qos import THREATS_QOS
from formation_planner_ros.ros.threat_markers import threats_to_marker_array
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

NODE_NAME = 'threat_publisher'


#: Numbers per threat in the ``threats`` parameter: x, y, radius, appear_s.
THREAT_FIELDS = 4

_P = ParameterSpec
#: Every parameter of the node (see :mod:`formation_planner_ros.ros.parameter_table`).
PARAMETERS = (
    _P('scenario_file', '', Type.STRING,
       'Scenario YAML whose threats are published (appear_s, optional disappear_s).',
       read_only=True),
    _P('threats', None, Type.DOUBLE_ARRAY,
       'Threats x, y, radius [m], appear_s [s] per threat, used without scenario_file.',
       read_only=True),
    _P('threat_kinds', None, Type.STRING_ARRAY,
       'Kind per threat of the threats parameter (strike, detection); unset = strike.',
       read_only=True),
    _P('frame_id', '', Type.STRING, 'Frame of the markers; empty = the scenario frame (or map).',
       read_only=True),
    _P('check_period_s', 0.1, Type.DOUBLE,
       'How often the pop-up times are checked, on the node clock.', 's', 0.001, 10.0,
       read_only=True),
)


#: What ``threat_publisher --help`` prints (see :class:`~.node_support.NodeHelp`).
HELP = NodeHelp(
    prog=NODE_NAME, summary=docstring_summary(__doc__), parameters=PARAMETERS,
    endpoints=(
        Endpoint(PUBLISHES, 'threats', 'visualization_msgs/msg/MarkerArray',
                 'the full active set whenever it changes: DELETEALL, then one CYLINDER ADD '
                 'per threat, ns strike or detection (reliable, latched)'),
        Endpoint(SERVES, '~/clear', 'std_srvs/srv/Trigger', 'delete every threat for good'),
    ),
    notes=('Pop-up times count on the node clock: from simulated time 0 with '
           'use_sim_time:=true, else from the start of the node. Names without a leading / '
           'resolve under the node namespace (-r threats:=/threats shares one topic).',
           'Example: threat_publisher --ros-args -p scenario_file:=config/scenarios/'
           'paper_scenario1.yaml'))


@dataclass(frozen=True)
class ScheduledThreat:
    """A threat with its pop-up time and, optionally, the time it goes away [s]."""

    threat: Threat
    appear_s: float
    disappear_s: Optional[float] = None

    def active(self, t: float) -> bool:
        """Return True when the threat exists at time ``t`` [s] of the schedule."""
        return self.appear_s <= t and (self.disappear_s is None or t < self.disappear_s)


def load_threat_schedule(path: str) -> Tuple[List[ScheduledThreat], str]:
    """
    Return the threats of the scenario file ``path`` with their times, and its frame.

    The file is read and validated by the core loader (``appear_s``,
    ``disappear_s``). Raises :class:`NodeInputError` naming the file, the
    field and the problem.
    """
    try:
        scenario = load_scenario(path)
    except ScenarioError as error:
        raise NodeInputError(str(error)) from None
    schedule = [ScheduledThreat(t, t.appear_s, t.disappear_s) for t in scenario.threats]
    return schedule, scenario.frame_id


def schedule_from_parameters(values: Sequence[float],
                             kinds: Sequence[str]) -> List[ScheduledThreat]:
    """
    Return the threats given as ``[x, y, radius, appear_s] * n`` [m, m, m, s].

    ``kinds`` names each threat's kind (``strike`` or ``detection``); empty
    means all strike. Raises :class:`NodeInputError` naming the problem.
    """
    values = [float(v) for v in values]
    if len(values) % THREAT_FIELDS:
        raise NodeInputError(
            f'parameter threats: need {THREAT_FIELDS} numbers per threat (x, y, radius, '
            f'appear_s), got {len(values)} numbers')
    count = len(values) // THREAT_FIELDS
    kinds = list(kinds) or [STRIKE] * count
    if len(kinds) != count:
        raise NodeInputError(f'parameter threat_kinds: need {count} kinds (one per threat), '
                             f'got {len(kinds)}')
    schedule = []
    for index in range(count):
        x, y, radius, appear = values[THREAT_FIELDS * index:THREAT_FIELDS * (index + 1)]
        if not all(math.isfinite(v) for v in (x, y, radius, appear)):
            raise NodeInputError(f'parameter threats: threat {index} has a non-finite number')
        if not 0.0 < radius <= COORDINATE_LIMIT_M:
            raise NodeInputError(f'parameter threats: threat {index}: radius must be > 0 m and '
                                 f'at most {COORDINATE_LIMIT_M:g} m, got {radius:g}')
        if max(abs(x), abs(y)) > COORDINATE_LIMIT_M:
            raise NodeInputError(f'parameter threats: threat {index}: centre ({x:g}, {y:g}) is '
                                 f'farther than {COORDINATE_LIMIT_M:g} m from the origin')
        if appear < 0.0:
            raise NodeInputError(f'parameter threats: threat {index}: appear_s must be >= 0 s, '
                                 f'got {appear:g}')
        if kinds[index] not in THREAT_KINDS:
            raise NodeInputError(f'parameter threat_kinds: threat {index}: unknown kind '
                                 f'{kinds[index]!r} (allowed: {", ".join(THREAT_KINDS)})')
        threat = Threat(id=f't{index + 1}', kind=kinds[index], center=(x, y), radius=radius,
                        appear_s=appear)
        schedule.append(ScheduledThreat(threat, appear))
    return schedule


def brief_threats(schedule: Sequence[ScheduledThreat], period_s: float) -> List[str]:
    """
    Return the ids of the threats that exist for less than ``period_s`` [s].

    The publisher looks at its schedule once a period: such a threat may
    come and go between two looks and never be published.
    """
    return [s.threat.id for s in schedule
            if s.disappear_s is not None and s.disappear_s - s.appear_s < period_s]


class ThreatPublisher(Node):
    """Publishes the full current threat set on ``threats`` whenever it changes."""

    def __init__(self, **kwargs):
        """Declare and check the parameters, load the threats, start the timer and service."""
        super().__init__(NODE_NAME, **kwargs)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        declare_parameter_table(self, PARAMETERS)
        self._schedule, scenario_frame = self._read_schedule()
        self._frame_id = self.get_parameter('frame_id').value or scenario_frame
        # Relative: ``threats`` in the node's namespace (remap threats:=/threats to share one).
        self._publisher = self.create_publisher(MarkerArray, 'threats', THREATS_QOS)
        self._clear_service = self.create_service(Trigger, '~/clear', self._on_clear)
        self._origin_ns: Optional[int] = None
        self._active: Optional[Tuple[str, ...]] = None
        self._cleared = False
        self.publications = 0
        self._timer = self.create_timer(self.get_parameter('check_period_s').value,
                                        self.update)
        times = ', '.join(f'{s.threat.id}@{s.appear_s:g}s' for s in self._schedule)
        self.get_logger().info(f'{len(self._schedule)} threats scheduled in frame '
                               f'{self._frame_id!r}: {times or "none"}')
        period = self.get_parameter('check_period_s').value
        brief = brief_threats(self._schedule, period)
        if brief:
            self.get_logger().warning(
                f'threats {", ".join(brief)} exist for less than check_period_s '
                f'({period:g} s): they may never be published')

    def _read_schedule(self) -> Tuple[List[ScheduledThreat], str]:
        """Return the schedule from ``scenario_file`` or from the threat parameters."""
        path = self.get_parameter('scenario_file').value
        if path:
            return load_threat_schedule(path)
        values = optional_list(self, 'threats')
        kinds = optional_list(self, 'threat_kinds')
        return schedule_from_parameters(values, kinds), 'map'

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        """Reject a check period that is not positive (the range is checked by rclpy)."""
        for parameter in parameters:
            if parameter.name == 'check_period_s' and not parameter.value > 0.0:
                return SetParametersResult(successful=False,
                                           reason='check_period_s must be > 0 s')
        return SetParametersResult(successful=True)

    @property
    def schedule(self) -> List[ScheduledThreat]:
        """Return the scheduled threats."""
        return list(self._schedule)

    def elapsed_s(self) -> Optional[float]:
        """
        Return the schedule time [s] now, ``None`` before the clock runs.

        With ``use_sim_time`` the schedule counts from simulated time 0,
        otherwise from the first clock reading of the node.
        """
        now_ns = self.get_clock().now().nanoseconds
        if now_ns <= 0:
            return None
        if self._origin_ns is None:
            use_sim_time = self.get_parameter('use_sim_time').value
            self._origin_ns = 0 if use_sim_time else now_ns
        return (now_ns - self._origin_ns) * 1e-9

    def active_threats(self, t: float) -> List[Threat]:
        """Return the threats that exist at schedule time ``t`` [s]."""
        if self._cleared:
            return []
        return [s.threat for s in self._schedule if s.active(t)]

    def update(self) -> None:
        """Publish the full threat set when it differs from the last one published."""
        t = self.elapsed_s()
        if t is None:
            return
        threats = self.active_threats(t)
        names = tuple(th.id for th in threats)
        if names == self._active:
            return
        self._publish(threats)
        self._active = names
        self.get_logger().info(f't = {t:.1f} s: {len(threats)} threats active '
                               f'({", ".join(names) or "none"})')

    def _publish(self, threats: List[Threat]) -> None:
        """Publish ``threats`` as one DELETEALL followed by one ADD marker each."""
        msg = threats_to_marker_array(threats, self._frame_id, self.get_clock().now().to_msg())
        self._publisher.publish(msg)
        self.publications += 1

    def _on_clear(self, request, response):
        """Delete every threat (for good) and say how many were removed."""
        removed = len(self._active or ())
        self._cleared = True
        self._publish([])
        self._active = ()
        response.success = True
        response.message = f'cleared {removed} threats'
        self.get_logger().info(response.message)
        return response


def main(args: Optional[Sequence[str]] = None) -> int:
    """Run the threat publisher until Ctrl-C; return the exit code."""
    return run_node(ThreatPublisher, args, node_help=HELP)


if __name__ == '__main__':
    raise SystemExit(main())
