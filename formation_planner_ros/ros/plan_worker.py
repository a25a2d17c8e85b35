"""
The replanner's planning worker: jobs, worker tokens, the watchdog, fault retries.

A :class:`PlanWorker` runs one planning thread. Callers hand it
:class:`PlanJob` requests; the thread takes every job queued so far and
plans once for all of them (a burst coalesces), then hands each job the
outcome. Each thread carries a *token*: the watchdog
(:meth:`PlanWorker.abandon_if_hung`, called on steady time) abandons a
thread that planned for too long by giving the worker a new token and a new
thread, so that the abandoned thread's result is never published (the node
publishes only while :meth:`PlanWorker.is_current` holds for the token of
the thread that planned). After a fault the same state is planned again
later: :meth:`PlanWorker.schedule_retry` and :meth:`PlanWorker.take_due_retry`.
A running plan that newer input makes moot can be cut short
(:meth:`PlanWorker.preempt`; the planner reads its
:meth:`PlanWorker.preemption` flag at each of its stages and
:meth:`PlanWorker.settle` once it has its answer), once: the plan after it
(trigger :data:`TRIGGER_PREEMPT`) runs to its end.

The worker shares the node's (re-entrant) lock, so the node can read its
state and the worker's in one consistent snapshot. It holds no ROS entities
and no planning logic.
"""

import itertools
import threading
from typing import Callable, List, Optional, Tuple

from formation_planner_ros.core.result import Plan
from rclpy.clock import Clock, ClockType
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

#: Planning threads the watchdog may abandon before planning stops for good.
MAX_HUNG_PLANNERS = 3
#: Errors that a thread sees when the ROS context goes down under it.
SHUTDOWN_ERRORS = (_rclpy.RCLError, RuntimeError)

#: The trigger of the replan that replaces one cut short (:meth:`PlanWorker.preempt`).
TRIGGER_PREEMPT = 'preempt'

#: What a replan returns: the plan (``None`` when there is none) and a text.
Outcome = Tuple[Optional[Plan], str]
#: The replan the worker runs: ``run(trigger, waits_for_inputs, token)``.
RunReplan = Callable[[str, bool, int], Outcome]


#: Tokens of planning threads, unique across workers: the thread of a worker a lifecycle
#: cleanup replaced never holds a token the new one calls current.
_TOKENS = itertools.count(1)


class PlanJob:
    """
    A replan request handed to the planning worker; ``wait`` returns its outcome.

    ``waits_for_inputs`` marks a job of the replan timer: while inputs are
    missing it stays pending (nothing is reported, the timer submits it again
    later). A job without it (a ``~/replan`` service call) must be answered,
    with the reason when there is nothing to plan with.
    """

    def __init__(self, trigger: str, waits_for_inputs: bool) -> None:
        """Create a job for ``trigger`` (a word for the diagnostics)."""
        self.trigger = trigger
        self.waits_for_inputs = waits_for_inputs
        self._done = threading.Event()
        self._result: Outcome = (None, '')

    def finish(self, result: Outcome) -> None:
        """Set the outcome (the first one wins)."""
        if not self._done.is_set():
            self._result = result
            self._done.set()

    def wait(self, timeout_s: float) -> Optional[Outcome]:
        """Return the outcome, ``None`` when none came within ``timeout_s`` [s]."""
        return self._result if self._done.wait(timeout_s) else None


class PlanWorker:
    """A planning thread fed with jobs, replaced by the watchdog when it hangs."""

    def __init__(self, run: RunReplan, lock: threading.RLock, name: str,
                 context_ok: Callable[[], bool],
                 on_abandon: Callable[[], None] = lambda: None,
                 on_idle: Callable[[Outcome], None] = lambda outcome: None) -> None:
        """
        Prepare the worker; :meth:`start` starts its first thread.

        ``run`` plans (called in the worker thread, ``lock`` not held);
        ``lock`` is the node's re-entrant lock; ``name`` prefixes the thread
        names; ``context_ok`` tells whether the ROS context is still up (a
        shutdown error then ends the thread quietly); ``on_abandon`` is
        called, lock held, when the watchdog abandons a plan (the node marks
        its state to be planned again); ``on_idle`` with each plan's outcome,
        lock not held, once the worker takes jobs again (the node hands over
        what came meanwhile).
        """
        self._run = run
        self._lock = lock
        self._wake = threading.Condition(lock)
        self._name = name
        self._context_ok = context_ok
        self._on_abandon = on_abandon
        self._on_idle = on_idle
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._jobs: List[PlanJob] = []
        self._running: List[PlanJob] = []
        self._busy_since_ns: Optional[int] = None
        self._token = next(_TOKENS)
        self._stopping = False
        self._thread: Optional[threading.Thread] = None
        self._retry_at_ns: Optional[int] = None
        self._preempt = threading.Event()       # the running plan is to be cut short
        self._preemptible = False
        self._after_preempt = False             # the last plan was cut short
        self.hung = 0   # planning threads abandoned so far

    # ----------------------------------------------------------------- threads

    def start(self) -> None:
        """Start a planning thread for the current token (lock not held)."""
        with self._wake:
            token = self._token
        thread = threading.Thread(target=self._work, args=(token,),
                                  name=f'{self._name}-planner-{token}', daemon=True)
        with self._wake:
            self._thread = thread
        thread.start()

    def stop(self, timeout_s: float = 1.0) -> None:
        """Stop planning (a running plan is abandoned); wait up to ``timeout_s`` [s]."""
        with self._wake:
            self._stopping = True
            self._token = next(_TOKENS)
            self._wake.notify_all()
            thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=timeout_s)

    def is_current(self, token: Optional[int]) -> bool:
        """Return True unless ``token`` is one of an abandoned thread (``None``: caller's own)."""
        with self._lock:
            return token is None or token == self._token

    @property
    def stopped(self) -> bool:
        """Return True once planning stopped for good (too many hung planners)."""
        with self._lock:
            return self.hung > MAX_HUNG_PLANNERS

    @property
    def idle(self) -> bool:
        """Return True when no job is queued or running."""
        with self._lock:
            return not self._jobs and self._busy_since_ns is None

    def preemption(self) -> threading.Event:
        """Return the running plan's flag, set when it is to be cut short (:meth:`preempt`)."""
        with self._lock:
            return self._preempt

    def settle(self, preemption: threading.Event) -> bool:
        """
        Return True when the plan of flag ``preemption`` is cut short, else make sure it is not.

        The planner asks once it has its answer: from then on a new zone
        is planned by the next replan, as any change.
        """
        with self._lock:
            if preemption.is_set():
                return True
            if preemption is self._preempt:
                self._preemptible = False
            return False

    @property
    def preemptible(self) -> bool:
        """
        Return True when the running plan may be cut short (:meth:`preempt`).

        Only a plan of the replan timer's jobs (no ``~/replan`` call waits
        for it), not the one right after a plan cut short, only once, and
        only until it has its answer (:meth:`settle`).
        """
        with self._lock:
            return (self._busy_since_ns is not None and self._preemptible
                    and not self._preempt.is_set())

    def preempt(self) -> bool:
        """Ask the running plan to stop at its next attempt; return True if it will."""
        with self._lock:
            if not self.preemptible:
                return False
            self._preempt.set()
            return True

    # -------------------------------------------------------------------- jobs

    def submit(self, trigger: str, waits_for_inputs: bool) -> PlanJob:
        """Queue a job and return it; after too many hung planners it is refused at once."""
        job = PlanJob(trigger, waits_for_inputs)
        with self._wake:
            if self.hung > MAX_HUNG_PLANNERS:
                job.finish((None, f'planning stopped: the planner hung {self.hung} times'))
            else:
                self._jobs.append(job)
                self._wake.notify_all()
        return job

    def _work(self, token: int) -> None:
        """Worker loop: take every queued job, plan once for all of them."""
        while True:
            with self._wake:
                while not self._jobs and not self._stopping and self._token == token:
                    self._wake.wait(0.5)
                if self._stopping or self._token != token:
                    return
                jobs, self._jobs = self._jobs, []
                self._running = jobs
                self._busy_since_ns = self._steady.now().nanoseconds
                self._preempt = threading.Event()      # this plan's own (a thread keeps it)
                self._preemptible = not self._after_preempt and all(
                    j.waits_for_inputs and j.trigger != TRIGGER_PREEMPT for j in jobs)
            answered = [j for j in jobs if not j.waits_for_inputs]
            trigger = answered[0].trigger if answered else jobs[0].trigger
            try:
                result = self._run(trigger, not answered, token)
            except SHUTDOWN_ERRORS:
                if not self._context_ok():
                    return   # the context went down under the worker
                result = (None, 'internal error while publishing')
            except Exception as err:  # noqa: B902 - the worker must survive any fault
                result = (None, f'internal error: {type(err).__name__}: {err}')
            with self._wake:
                current = self._token == token
                if current:
                    self._busy_since_ns = None
                    self._running = []
                    self._after_preempt = self._preempt.is_set()
            for job in jobs:
                job.finish(result)
            if current:
                self._on_idle(result)

    # ------------------------------------------------------- watchdog, retries

    def abandon_if_hung(self, limit_s: float) -> Optional[str]:
        """
        Abandon a plan that has run longer than ``limit_s`` [s]; return what happened.

        The abandoned jobs are answered with that text and a new thread takes
        over, until more than :data:`MAX_HUNG_PLANNERS` threads hung: then
        planning stops. Returns ``None`` when nothing hung.
        """
        now = self._steady.now().nanoseconds
        with self._wake:
            busy = self._busy_since_ns
            if busy is None or self._stopping or (now - busy) * 1e-9 <= limit_s:
                return None
            abandoned = self._running
            self._running = []
            self._busy_since_ns = None
            self._token = next(_TOKENS)
            self.hung += 1
            restart = self.hung <= MAX_HUNG_PLANNERS
            self._on_abandon()
        text = (f'planner hung: no result after {(now - busy) * 1e-9:.1f} s '
                f'(watchdog_timeout_s={limit_s:g}); abandoned it (its result will not be '
                f'published), keeping the last plan')
        if not restart:
            text += f'; planning stopped after {self.hung} hung planners'
        for job in abandoned:
            job.finish((None, text))
        if restart:
            self.start()
        return text

    def schedule_retry(self, period_s: float) -> None:
        """Plan the same state again ``period_s`` [s] (steady time) from now."""
        with self._lock:
            self._retry_at_ns = self._steady.now().nanoseconds + int(period_s * 1e9)

    def cancel_retry(self) -> None:
        """Drop a scheduled retry (a fresh safe plan was published)."""
        with self._lock:
            self._retry_at_ns = None

    def take_due_retry(self) -> bool:
        """Return True (once) when a scheduled retry is due."""
        with self._lock:
            due = (self._retry_at_ns is not None
                   and self._steady.now().nanoseconds >= self._retry_at_ns)
            if due:
                self._retry_at_ns = None
            return due
