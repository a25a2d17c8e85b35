"""
The replanner as a managed node, driven through the real lifecycle services.

A client node calls ``/replanner/change_state`` and ``/replanner/get_state``
(``lifecycle_msgs``) of a replanner started with ``autostart: false`` and
checks what each state means on the wire: nothing is planned or published
while unconfigured or inactive, paths come after ``activate``, none after
``deactivate`` (the last plan still latched for a late subscriber), and
``cleanup`` / ``shutdown`` release every topic and service. The replanner
runs in a namespace of its own (:data:`NS`), so that nodes of other tests
still in the graph cannot be mistaken for it. Real rclpy over DDS, one
Context per test, every wait with a deadline.
"""

import gc

from diagnostic_msgs.msg import DiagnosticArray
from formation_planner_ros.core.model import STRIKE, Threat
from formation_planner_ros.evaluation.fleet import node_arguments, write_params_file
from formation_planner_ros.evaluation.package_files import (
    formation_params_file, params_file_section)
from formation_planner_ros.evaluation.rig import (
    DRONES, FaultyPlanner, min_distance, stamp, TIMEOUT_S)
from formation_planner_ros.evaluation.ros_harness import (
    call_service, Collector, params_file_args, spin_for, spin_until, wait_for_discovery,
    wait_for_service)
from formation_planner_ros.ros.qos import DIAGNOSTICS_QOS, PATH_QOS, PATH_RECORD_QOS, THREATS_QOS
from formation_planner_ros.ros.replanner import Replanner
from formation_planner_ros.ros.threat_markers import threats_to_marker_array
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.msg import Path
import pytest
from rcl_interfaces.msg import Log
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

ROSOUT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The managed replanner's namespace.
NS = '/managed'
ON_PATH = Threat('strike/1', STRIKE, (875.0, 975.0), 80.0)
LATER = Threat('strike/2', STRIKE, (1300.0, 1500.0), 60.0)


class Client:
    """A node that drives a replanner's lifecycle and watches its topics."""

    def __init__(self, context, executor) -> None:
        """Create the lifecycle and ~/replan clients and the collectors."""
        self.node = Node('lifecycle_client', context=context)
        self.executor = executor
        executor.add_node(self.node)
        self.change = self.node.create_client(ChangeState, f'{NS}/replanner/change_state')
        self.get = self.node.create_client(GetState, f'{NS}/replanner/get_state')
        self.replan = self.node.create_client(Trigger, f'{NS}/replanner/replan')
        self.paths = {d: Collector(self.node, Path, f'{NS}/{d}/planned_path', PATH_RECORD_QOS)
                      for d in DRONES}
        self.diagnostics = Collector(self.node, DiagnosticArray, '/diagnostics',
                                     DIAGNOSTICS_QOS)
        self.threats = self.node.create_publisher(MarkerArray, f'{NS}/threats', THREATS_QOS)

    def statuses(self) -> list:
        """Return the statuses the managed replanner published on /diagnostics."""
        return [s for m in self.diagnostics.messages for s in m.status
                if s.hardware_id == f'{NS.strip("/")}/replanner']

    def state(self) -> str:
        """Return the replanner's lifecycle state label (``~/get_state``)."""
        return call_service(self.get, GetState.Request(), self.executor).current_state.label

    def transition(self, transition_id: int) -> bool:
        """Ask ``~/change_state`` for transition ``transition_id``; True on success."""
        request = ChangeState.Request()
        request.transition.id = transition_id
        return call_service(self.change, request, self.executor).success

    def publications(self) -> int:
        """Return how many paths every drone received (the minimum)."""
        return min(len(c) for c in self.paths.values())

    def graph_has(self, n_path_pubs: int, n_threat_subs: int) -> bool:
        """Return True when the graph shows that many path publishers and threat readers."""
        return (self.node.count_publishers(f'{NS}/uav1/planned_path') == n_path_pubs
                and self.node.count_subscribers(f'{NS}/threats') == n_threat_subs)


@pytest.fixture
def planner():
    """Return the real planner, which a test can make hang until released."""
    return FaultyPlanner()


@pytest.fixture
def managed(ros_context, planner, tmp_path):
    """Yield ``(replanner, client)``: a replanner with ``autostart: false`` and its client."""
    params = write_params_file(tmp_path / 'managed.yaml', f'{NS}/replanner',
                               params_file_section(formation_params_file(), 'replanner'))
    replanner = Replanner(context=ros_context, planner=planner,
                          cli_args=node_arguments(NS, params, remaps=()),
                          parameter_overrides=[Parameter('autostart', value=False),
                                               Parameter('initial_threats_wait_s', value=0.0)])
    executor = MultiThreadedExecutor(num_threads=4, context=ros_context)
    executor.add_node(replanner)
    client = Client(ros_context, executor)
    try:
        for service in (client.change, client.get):
            assert wait_for_service(service, executor, TIMEOUT_S)
        yield replanner, client
    finally:
        executor.shutdown(timeout_sec=2.0)
        replanner.destroy_node()
        client.node.destroy_node()


def test_transitions_start_stop_and_release_planning(managed):
    replanner, client = managed
    executor = client.executor
    assert client.state() == 'unconfigured' and replanner.lifecycle_state == 'unconfigured'
    spin_for(executor, 0.5)
    assert client.graph_has(0, 0), 'unconfigured: no topics'

    assert client.transition(Transition.TRANSITION_CONFIGURE)
    assert client.state() == 'inactive'
    assert spin_until(executor, lambda: client.graph_has(1, 1), TIMEOUT_S)
    assert wait_for_discovery(client.node, f'{NS}/uav4/planned_path', n_pubs=1, n_subs=1,
                              timeout_s=TIMEOUT_S, executor=executor)
    client.threats.publish(threats_to_marker_array([ON_PATH], 'map'))
    assert spin_until(executor, lambda: 'strike/1' in replanner.threats, TIMEOUT_S), \
        'inactive: inputs are taken'
    assert wait_for_service(client.replan, executor, TIMEOUT_S)
    response = call_service(client.replan, Trigger.Request(), executor)
    assert not response.success and 'not active' in response.message
    spin_for(executor, 1.0)
    assert client.publications() == 0 and client.statuses() == [], \
        'inactive: nothing planned, nothing published'
    assert replanner.stats['replans'] == 0

    assert client.transition(Transition.TRANSITION_ACTIVATE)
    assert client.state() == 'active' and replanner.active
    assert spin_until(executor, lambda: client.publications() >= 1, TIMEOUT_S), 'active: paths'
    first = {d: c.last for d, c in client.paths.items()}
    assert min_distance(first['uav1'], ON_PATH.center) >= ON_PATH.radius, \
        'planned from the state taken while inactive'
    assert spin_until(executor, lambda: replanner.idle, TIMEOUT_S)

    assert client.transition(Transition.TRANSITION_DEACTIVATE)
    assert client.state() == 'inactive' and not replanner.active
    published = replanner.stats['published']
    client.threats.publish(threats_to_marker_array([ON_PATH, LATER], 'map'))
    assert spin_until(executor, lambda: 'strike/2' in replanner.threats, TIMEOUT_S)
    spin_for(executor, 1.0)
    assert replanner.stats['published'] == published and client.publications() == 1, \
        'inactive again: no new paths'
    late = Collector(client.node, Path, f'{NS}/uav1/planned_path', PATH_QOS)
    assert spin_until(executor, lambda: len(late) >= 1, TIMEOUT_S), 'the last plan is latched'
    assert stamp(late.last) == stamp(first['uav1'])

    assert client.transition(Transition.TRANSITION_CLEANUP)
    assert client.state() == 'unconfigured'
    assert spin_until(executor, lambda: client.graph_has(0, 0), TIMEOUT_S), \
        'cleanup releases every topic'
    assert spin_until(executor, lambda: client.node.count_services(
        f'{NS}/replanner/replan') == 0, TIMEOUT_S), 'cleanup releases the services'
    assert client.node.count_services(f'{NS}/replanner/change_state') == 1, \
        'the lifecycle services stay'

    # Configured and activated again, it plans from a fresh state (the latched threat set
    # arrives again).
    assert client.transition(Transition.TRANSITION_CONFIGURE)
    assert replanner.stats['published'] == 0 and replanner.last_plan is None
    assert spin_until(executor, lambda: sorted(replanner.threats) == ['strike/1', 'strike/2'],
                      TIMEOUT_S)
    assert client.transition(Transition.TRANSITION_ACTIVATE)
    assert spin_until(executor, lambda: client.publications() >= 2, TIMEOUT_S)

    assert client.transition(Transition.TRANSITION_ACTIVE_SHUTDOWN)
    assert client.state() == 'finalized'
    assert spin_until(executor, lambda: client.graph_has(0, 0) and client.node.count_services(
        f'{NS}/replanner/start') == 0, TIMEOUT_S), 'shutdown releases every topic and service'


def _activate_with_a_hung_plan(client, planner) -> None:
    """Configure and activate the replanner; its first plan blocks until released."""
    assert client.transition(Transition.TRANSITION_CONFIGURE)
    planner.mode = 'hang'
    assert client.transition(Transition.TRANSITION_ACTIVATE)
    assert spin_until(client.executor, lambda: len(planner.budgets) >= 1, TIMEOUT_S), \
        'a plan runs'


def test_a_plan_running_at_deactivation_is_never_published(managed, planner):
    replanner, client = managed
    executor = client.executor
    _activate_with_a_hung_plan(client, planner)
    assert client.transition(Transition.TRANSITION_DEACTIVATE)
    planner.release.set()
    assert planner.hung_returned.wait(TIMEOUT_S), 'the planner returned its plan'
    spin_for(executor, 1.0)
    assert replanner.stats['published'] == 0 and client.publications() == 0
    assert client.state() == 'inactive'


def test_a_plan_running_across_a_cleanup_is_never_published_by_the_next_configuration(
        managed, planner):
    """The thread of the configuration a cleanup ended holds no token the next one honours."""
    replanner, client = managed
    executor = client.executor
    _activate_with_a_hung_plan(client, planner)
    for transition in (Transition.TRANSITION_DEACTIVATE, Transition.TRANSITION_CLEANUP,
                       Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE):
        assert client.transition(transition)
    assert spin_until(executor, lambda: client.publications() >= 1, TIMEOUT_S)
    published = client.publications()
    planner.release.set()
    assert planner.hung_returned.wait(TIMEOUT_S), 'the planner returned its plan'
    spin_for(executor, 1.0)
    assert client.publications() == published == replanner.stats['published']


def test_autostart_configures_and_activates_at_start(ros_context):
    replanner = Replanner(context=ros_context, cli_args=params_file_args())
    try:
        assert replanner.lifecycle_state == 'active' and replanner.active
    finally:
        replanner.destroy_node()


def test_a_destroyed_replanner_does_not_take_the_log_of_the_next_one(ros_context):
    """A LifecycleNode of rclpy kept its rcl node until collected: /rosout lost the next one."""
    first = Replanner(context=ros_context, cli_args=params_file_args())
    first.destroy_node()
    second = Replanner(context=ros_context, cli_args=params_file_args())
    probe = Node('rosout_probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    try:
        logs = Collector(probe, Log, '/rosout', ROSOUT_QOS)
        for node in (second, probe):
            executor.add_node(node)
        assert wait_for_discovery(probe, '/rosout', n_pubs=2, timeout_s=TIMEOUT_S,
                                  executor=executor)
        del first
        gc.collect()   # the first replanner is collected while the second runs
        second.get_logger().warning('the second replanner still logs')
        assert spin_until(executor, lambda: any(
            m.name == 'replanner' and 'still logs' in m.msg for m in logs.messages), TIMEOUT_S)
    finally:
        executor.shutdown(timeout_sec=1.0)
        second.destroy_node()
        probe.destroy_node()
