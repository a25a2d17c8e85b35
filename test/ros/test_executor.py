"""
The NodeExecutor: one thread for the callbacks, a thread of its own for a waiting one.

Real rclpy nodes on one context: a service in a WaitingCallbackGroup waits
for a message that only the spinning thread can deliver.
"""

from contextlib import contextmanager
import threading

from formation_planner_ros.evaluation.ros_harness import (
    spin_until, wait_for_discovery, wait_for_service)
from formation_planner_ros.ros.executor import NodeExecutor, WaitingCallbackGroup
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from std_msgs.msg import Empty
from std_srvs.srv import Trigger


class _Waiter:
    """A node whose ``~/wait`` service waits until a message on ``release`` came."""

    def __init__(self, context, wait_s: float, fail: bool = False) -> None:
        self.node = Node('waiter', context=context)
        self.entered = threading.Event()
        self.released = threading.Event()
        self.threads = []
        self.node.create_subscription(Empty, 'release', lambda _: self.released.set(),
                                      QoSProfile(depth=1))

        def wait(request, response):
            self.threads.append(threading.current_thread())
            self.entered.set()
            if fail:
                raise RuntimeError('the waiting callback failed')
            response.success = self.released.wait(wait_s)
            return response

        self.node.create_service(Trigger, '~/wait', wait, callback_group=WaitingCallbackGroup())


@contextmanager
def _graph(context, executor, waiter):
    """Yield ``(release publisher, ~/wait client)`` of a caller node beside ``waiter``."""
    caller = Node('caller', context=context)
    try:
        executor.add_node(waiter.node)
        executor.add_node(caller)
        release = caller.create_publisher(Empty, '/release', QoSProfile(depth=1))
        client = caller.create_client(Trigger, '/waiter/wait')
        assert wait_for_service(client, executor)
        assert wait_for_discovery(caller, '/release', n_subs=1, executor=executor)
        yield release, client
    finally:
        executor.shutdown(timeout_sec=1.0)
        caller.destroy_node()
        waiter.node.destroy_node()


def _call_and_release(executor, waiter, release, client) -> Trigger.Response:
    """Call ``~/wait``, publish the release once the service waits; return its answer."""
    future = client.call_async(Trigger.Request())
    assert spin_until(executor, waiter.entered.is_set, 10.0)
    release.publish(Empty())
    assert spin_until(executor, future.done, 10.0)
    return future.result()


def test_a_waiting_service_waits_in_its_own_thread_while_messages_flow(ros_context):
    executor = NodeExecutor(context=ros_context)
    waiter = _Waiter(ros_context, wait_s=10.0)
    with _graph(ros_context, executor, waiter) as (release, client):
        # the release is delivered by the spinning thread while the service waits
        answer = _call_and_release(executor, waiter, release, client)
        assert answer.success, 'the message came while the service waited'
        assert waiter.threads[0] is not threading.current_thread()
        # a second call waits again, in a thread of its own too
        waiter.entered.clear()
        waiter.released.clear()
        assert _call_and_release(executor, waiter, release, client).success


def test_on_one_plain_thread_the_same_service_waits_in_vain(ros_context):
    # why the node executor exists: the spinning thread is the one that waits
    executor = SingleThreadedExecutor(context=ros_context)
    waiter = _Waiter(ros_context, wait_s=0.5)
    with _graph(ros_context, executor, waiter) as (release, client):
        answer = _call_and_release(executor, waiter, release, client)
        assert not answer.success, 'the message waited for the service to end'
        assert waiter.released.is_set() or spin_until(executor, waiter.released.is_set, 5.0)


def test_a_fault_of_a_waiting_callback_is_raised_in_the_spinning_thread(ros_context):
    executor = NodeExecutor(context=ros_context)
    waiter = _Waiter(ros_context, wait_s=1.0, fail=True)
    with _graph(ros_context, executor, waiter) as (_, client):
        client.call_async(Trigger.Request())
        with pytest.raises(RuntimeError, match='the waiting callback failed'):
            spin_until(executor, lambda: False, 10.0)
