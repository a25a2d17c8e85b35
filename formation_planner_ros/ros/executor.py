"""
The executor the package's nodes spin on: one thread, and a thread of its own for a waiting call.

rclpy's ``MultiThreadedExecutor`` keeps a node's callbacks apart at a high
price in Python: after handing a callback to its pool it builds the wait set
of every entity again, and yields the handed-over callback again until a
pool thread has started it, all under the interpreter lock the pool thread
and the planning thread need. Measured in one run against the replanner's
process (four drones, 21 kB Paths, Fast DDS over localhost): a ping-pong
through that process took 11-26 ms p50 on a ``MultiThreadedExecutor(3)``
and 2.4-2.7 ms on one thread; threat to all new paths 39-45 ms and 21-29 ms.

:class:`NodeExecutor` runs every callback in the spinning thread, as the
``SingleThreadedExecutor`` does, but a callback of a
:class:`WaitingCallbackGroup` (a service that waits for a plan) in a thread
of its own, so that inputs, timers and the simulated clock go on while it
waits. A fault in such a callback is raised in the spinning thread, as for
any other callback.
"""

import threading
import time
from typing import Callable, List, Optional

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.context import Context
from rclpy.executors import (ConditionReachedException, ShutdownException,
                             SingleThreadedExecutor, TimeoutException)
from rclpy.task import Task


class WaitingCallbackGroup(MutuallyExclusiveCallbackGroup):
    """
    A callback group whose callbacks may wait (for a plan, an event of another thread).

    On a :class:`NodeExecutor` they run in a thread of their own, one at a
    time; on any other executor they are a mutually exclusive group.
    """


class NodeExecutor(SingleThreadedExecutor):
    """One thread for the callbacks, a thread of its own for each waiting one (module doc)."""

    def __init__(self, *, context: Optional[Context] = None) -> None:
        """Create the executor on ``context`` (the default context when None)."""
        super().__init__(context=context)
        self._waiting: List[Task] = []       # callbacks of waiting groups, started or running

    def _spin_once_impl(self, timeout_sec=None,
                        wait_condition: Callable[[], bool] = lambda: False) -> None:
        """Run one ready callback: here, or in a thread of its own when it may wait."""
        self._raise_waiting_faults()
        try:
            handler, entity, _ = self.wait_for_ready_callbacks(timeout_sec, None,
                                                               wait_condition)
        except (ConditionReachedException, ShutdownException, TimeoutException):
            return      # as the SingleThreadedExecutor: an external shutdown propagates
        if not isinstance(getattr(entity, 'callback_group', None), WaitingCallbackGroup):
            handler()
            handler.result()      # raises the callback's exception
            return
        if handler in self._waiting:
            # handed over, not yet started: wait for its thread to take it
            time.sleep(0.0005)
            return
        self._waiting.append(handler)
        threading.Thread(target=self._run_waiting, args=(handler,), daemon=True,
                         name='ros-waiting-callback').start()

    def _run_waiting(self, handler: Task) -> None:
        """Run a waiting callback, then wake the spinning thread to report its end."""
        handler()
        try:
            self.wake()
        except Exception:  # noqa: B902 - the executor was shut down meanwhile
            pass

    def _raise_waiting_faults(self) -> None:
        """Forget the waiting callbacks that ended; raise the first one's exception."""
        done = [h for h in self._waiting if h.done()]
        if not done:
            return
        self._waiting = [h for h in self._waiting if not h.done()]
        for handler in done:
            handler.result()
