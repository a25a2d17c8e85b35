"""
What the tests, benchmarks and the demo share to run ROS 2: domain, waits, child processes.

- **The ROS domain.** Every ROS process started by the harness runs with
  ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a ``ROS_DOMAIN_ID`` from
  :func:`ros_domain_id`: the one asked for, else the one already in the
  environment (the caller's choice: a test run, CI, a developer's shell),
  else one from the user's own range in :data:`DOMAIN_RANGES` (the ranges
  do not overlap, so a test run, a demo and a benchmark started side by side
  do not see each other). :func:`ros_environment` is the environment of a
  child process, :func:`use_ros_domain` sets this process's.
- **Waits with deadlines.** :func:`spin_until` spins an executor until a
  predicate holds, :func:`wait_until` polls one; discovery is awaited by
  counting publishers and subscribers (:func:`wait_for_discovery`), never by
  sleeping. Each returns False at its deadline; :func:`call_service` raises
  :class:`WaitTimeout`.
- **Child processes.** :class:`ChildProcesses` starts commands with their
  output in log files and stops them (SIGINT, then SIGKILL at a deadline);
  :func:`stop_process` stops one.

Importing this module does not import rclpy, so a configuration (the test
conftest) can set the environment first.
"""

import contextlib
import os
from pathlib import Path
import signal
import subprocess
import time
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple

from formation_planner_ros.evaluation.package_files import formation_params_file

LOCALHOST = 'LOCALHOST'
#: ``ROS_DOMAIN_ID`` ranges of the harness's users, used when neither the
#: caller nor the environment chooses a domain (disjoint; ROS allows 0..101).
DOMAIN_RANGES: Dict[str, range] = {
    'tests': range(10, 40),        # one per pytest run (test/conftest.py)
    'demo': range(40, 50),         # python -m formation_planner_ros.evaluation.demo
    'storm': range(60, 70),        # benchmarks/threat_storm.py
    'closed-loop': range(70, 80),  # formation-planner bench closed-loop (ROS missions)
    'ros-latency': range(80, 100),  # formation-planner bench ros-latency
}
MAX_DOMAIN_ID = 101
#: A child that did not stop gets this long [s] to print its tracebacks before the kill.
TRACEBACK_WAIT_S = 1.0
#: Variables that would widen discovery beyond this machine: never passed on.
_WIDENING = ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS')


class WaitTimeout(AssertionError):
    """A wait of the harness passed its deadline; the message says what was awaited."""


# ----------------------------------------------------------------------- domain

def ros_domain_id(user: str, requested: Optional[int] = None) -> int:
    """
    Return the ``ROS_DOMAIN_ID`` for ``user`` (a key of :data:`DOMAIN_RANGES`).

    ``requested`` wins (it must be in 0..101, else ValueError); then a valid
    ``ROS_DOMAIN_ID`` of the environment; else the user's range, by process id.
    """
    if requested is not None:
        if not 0 <= requested <= MAX_DOMAIN_ID:
            raise ValueError(f'ROS_DOMAIN_ID must be in 0..{MAX_DOMAIN_ID}, got {requested}')
        return requested
    current = os.environ.get('ROS_DOMAIN_ID', '')
    if current.isdigit() and int(current) <= MAX_DOMAIN_ID:
        return int(current)
    ids = DOMAIN_RANGES[user]
    return ids[os.getpid() % len(ids)]


def ros_environment(domain_id: int, base: Optional[Dict[str, str]] = None) -> Dict[str, str]:
    """Return the environment of a child ROS process: localhost only, ``domain_id``."""
    env = dict(os.environ if base is None else base)
    for name in _WIDENING:
        env.pop(name, None)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = LOCALHOST
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def use_ros_domain(domain_id: int) -> None:
    """Confine this process's ROS to localhost and ``domain_id`` (before rclpy starts)."""
    for name in _WIDENING:
        os.environ.pop(name, None)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = LOCALHOST
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)


@contextlib.contextmanager
def ros_domain(domain_id: int) -> Iterator[int]:
    """Confine this process's ROS like :func:`use_ros_domain`, then restore the environment."""
    names = ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID') + _WIDENING
    previous = {name: os.environ.get(name) for name in names}
    use_ros_domain(domain_id)
    try:
        yield domain_id
    finally:
        for name, value in previous.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def require_localhost() -> None:
    """Raise RuntimeError unless discovery is confined to this machine."""
    if os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') != LOCALHOST:
        raise RuntimeError('set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST first')


def params_file_args(path: Optional[str] = None) -> List[str]:
    """Return node ``cli_args`` that load a ROS 2 parameter file (default: formation.yaml)."""
    return ['--ros-args', '--params-file', str(path or formation_params_file())]


# ------------------------------------------------------------------------ waits

def wait_until(predicate: Callable[[], bool], timeout_s: float, step_s: float = 0.01) -> bool:
    """Poll ``predicate`` (no spinning) until true; return False at the deadline [s]."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() >= deadline:
            return bool(predicate())
        time.sleep(step_s)
    return True


def spin_until(executor, predicate: Callable[[], bool], timeout_s: float = 10.0,
               step_s: float = 0.05, stop: Callable[[], Any] = lambda: False) -> bool:
    """
    Spin ``executor`` until ``predicate()`` is true; return False at the deadline [s].

    Each spin waits at most ``step_s`` [s]; a truthy ``stop()`` (a child
    process died) ends the wait early with False.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        if predicate():
            return True
        remaining = deadline - time.monotonic()
        if remaining <= 0.0 or stop():
            return bool(predicate())
        executor.spin_once(timeout_sec=min(step_s, remaining))


def spin_for(executor, duration_s: float) -> None:
    """Spin ``executor`` for ``duration_s`` [s] of wall time (to let messages flow)."""
    spin_until(executor, lambda: False, duration_s)


def wait_for_discovery(node, topic: str, n_pubs: int = 0, n_subs: int = 0,
                       timeout_s: float = 10.0, executor=None) -> bool:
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
    return wait_until(discovered, timeout_s, 0.02)


def wait_for_service(client, executor, timeout_s: float = 10.0) -> bool:
    """Wait until ``client``'s service is available, spinning; False at the deadline [s]."""
    return spin_until(executor, client.service_is_ready, timeout_s)


def call_service(client, request, executor, timeout_s: float = 30.0) -> Any:
    """Call a service and return its response; raise :class:`WaitTimeout` at the deadline [s]."""
    future = client.call_async(request)
    if not spin_until(executor, future.done, timeout_s):
        raise WaitTimeout(f'no answer from {client.srv_name} within {timeout_s} s')
    return future.result()


class Collector:
    """Subscribes to a topic and keeps every message received, in order."""

    def __init__(self, node, msg_type, topic: str, qos) -> None:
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


# ------------------------------------------------------------- child processes

def stop_process(proc: subprocess.Popen, timeout_s: float = 10.0, close_stdin: bool = False,
                 signal_number: Optional[int] = signal.SIGINT) -> Optional[int]:
    """
    Stop ``proc`` and return its exit code (``None`` when it had to be killed).

    Asks first (closes its stdin, or sends ``signal_number``; SIGINT is
    Ctrl-C), waits up to ``timeout_s`` [s], then kills it and reaps it. Before
    the kill it sends SIGUSR1 and waits :data:`TRACEBACK_WAIT_S`: a node of
    this package then prints where its threads hang to its stderr.
    """
    if proc.poll() is None:
        if close_stdin and proc.stdin is not None:
            with contextlib.suppress(OSError):
                proc.stdin.close()
        elif signal_number is not None:
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal_number)
    try:
        return proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            proc.send_signal(signal.SIGUSR1)   # node_support.TRACEBACK_SIGNAL
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=TRACEBACK_WAIT_S)
        proc.kill()
        proc.wait(timeout=timeout_s)
        return None


class ChildProcesses:
    """
    Child processes with their output in ``<log_dir>/<name>.out`` and ``.err``.

    With ``merge_stderr`` both streams go to ``<name>.log``. :meth:`stop`
    ends every child that still runs (SIGINT, SIGKILL at the deadline).
    """

    def __init__(self, log_dir, env: Optional[Dict[str, str]] = None,
                 merge_stderr: bool = False) -> None:
        """Remember where the output goes and which environment the children get."""
        self._dir = Path(log_dir)
        self._env = env
        self._merge = merge_stderr
        self.procs: Dict[str, subprocess.Popen] = {}
        self._files: Dict[str, list] = {}

    def _paths(self, name: str) -> Tuple[Path, Path]:
        if self._merge:
            return self._dir / f'{name}.log', self._dir / f'{name}.log'
        return self._dir / f'{name}.out', self._dir / f'{name}.err'

    def start(self, name: str, command: Sequence[str]) -> subprocess.Popen:
        """Start ``command`` as child ``name`` (stdin closed); return its process."""
        out_path, err_path = self._paths(name)
        out = open(out_path, 'w', encoding='utf-8')
        err = subprocess.STDOUT if self._merge else open(err_path, 'w', encoding='utf-8')
        self._files[name] = [f for f in (out, err) if f is not subprocess.STDOUT]
        self.procs[name] = subprocess.Popen(
            list(command), env=self._env if self._env is not None else ros_environment(
                ros_domain_id('tests')), stdout=out, stderr=err, stdin=subprocess.DEVNULL)
        return self.procs[name]

    def output(self, name: str) -> Tuple[str, str]:
        """Return ``(stdout, stderr)`` of a child so far (the same text when merged)."""
        for stream in self._files.get(name, []):
            stream.flush()
        out_path, err_path = self._paths(name)
        return (out_path.read_text(encoding='utf-8', errors='replace'),
                err_path.read_text(encoding='utf-8', errors='replace'))

    def log_tail(self, name: str, lines: int = 15) -> str:
        """Return the last ``lines`` lines of a child's output."""
        return '\n'.join(self.output(name)[0].splitlines()[-lines:])

    def running(self) -> List[str]:
        """Return the names of the children still running."""
        return [n for n, p in self.procs.items() if p.poll() is None]

    def dead(self) -> List[str]:
        """Return the names of the children that have exited."""
        return [n for n, p in self.procs.items() if p.poll() is not None]

    def stop(self, timeout_s: float = 15.0) -> Dict[str, Optional[int]]:
        """SIGINT every child, then return ``{name: exit code}`` (killed ones: ``None``)."""
        for proc in self.procs.values():
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    proc.send_signal(signal.SIGINT)
        codes = {name: stop_process(proc, timeout_s, signal_number=None)
                 for name, proc in self.procs.items()}
        for streams in self._files.values():
            for stream in streams:
                stream.close()
        self._files = {}
        return codes
