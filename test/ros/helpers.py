"""
Shared helpers of the ROS tests: bounded spinning, discovery waits, collectors.

Every wait here has a deadline and returns False (or raises) when it passes;
nothing sleeps for discovery: waits count publishers and subscribers.
"""

import os
import time
from typing import Any, Callable, List, Optional

from rclpy.executors import Executor
from rclpy.node import Node

#: The package's parameter file (paper scenario 1 for every node).
FORMATION_YAML = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))), 'config', 'formation.yaml')


def spin_until(executor: Executor, predicate: Callable[[], bool],
               timeout_s: float = 10.0) -> bool:
    """Spin ``executor`` until ``predicate()`` is true; return False at the deadline [s]."""
    deadline = time.monotonic() + timeout_s
    while True:
        if predicate():
            return True
        remaining = deadline - time.monotonic()
        if remaining <= 0.0:
            return bool(predicate())
        executor.spin_once(timeout_sec=min(0.05, remaining))


def spin_for(executor: Executor, duration_s: float) -> None:
    """Spin ``executor`` for ``duration_s`` [s] of wall time (to let messages flow)."""
    spin_until(executor, lambda: False, duration_s)


def wait_for_discovery(node: Node, topic: str, n_pubs: int = 0, n_subs: int = 0,
                       timeout_s: float = 10.0, executor: Optional[Executor] = None) -> bool:
    """
    Wait until ``topic`` has at least ``n_pubs`` publishers and ``n_subs`` subscribers.

    Counts them in ``node``'s graph view; spins ``executor`` meanwhile when
    given (otherwise polls). Returns False at the deadline [s].
    """
    def discovered() -> bool:
        return (node.count_publishers(topic) >= n_pubs
                and node.count_subscribers(topic) >= n_subs)

    if executor is not None:
        return spin_until(executor, discovered, timeout_s)
    deadline = time.monotonic() + timeout_s
    while not discovered():
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.02)
    return True


def wait_for_service(client, executor: Executor, timeout_s: float = 10.0) -> bool:
    """Wait until ``client``'s service is available, spinning; False at the deadline [s]."""
    return spin_until(executor, lambda: client.service_is_ready(), timeout_s)


def call_service(client, request, executor: Executor, timeout_s: float = 30.0) -> Any:
    """Call a service and return its response; raise AssertionError at the deadline [s]."""
    future = client.call_async(request)
    if not spin_until(executor, future.done, timeout_s):
        raise AssertionError(f'no answer from {client.srv_name} within {timeout_s} s')
    return future.result()


class Collector:
    """Subscribes to a topic and keeps every message received, in order."""

    def __init__(self, node: Node, msg_type, topic: str, qos) -> None:
        """Subscribe ``node`` to ``topic`` with ``qos``."""
        self.topic = topic
        self.messages: List[Any] = []
        self.subscription = node.create_subscription(msg_type, topic, self.messages.append,
                                                     qos)

    @property
    def last(self) -> Any:
        """Return the last message received (``None`` before the first)."""
        return self.messages[-1] if self.messages else None

    def __len__(self) -> int:
        """Return how many messages arrived."""
        return len(self.messages)


def params_file_args(path: str = FORMATION_YAML) -> List[str]:
    """Return node ``cli_args`` that load a ROS 2 parameter file."""
    return ['--ros-args', '--params-file', path]
