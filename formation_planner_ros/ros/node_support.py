"""
Shared plumbing of the nodes: ``main()``, ``--help``, guarded callbacks, optional parameters.

Used by every node (``replanner``, ``mock_formation``, ``threat_publisher``,
``path_echo``): one place that turns a bad parameter into a one-line
message instead of a traceback, that shuts rclpy down the same way in every
node, and that answers ``--help`` / ``-h`` and ``--version`` before ROS
starts (:class:`NodeHelp`: what the node does, its parameter table, its
topics and services).
"""

import ctypes
from dataclasses import dataclass
import faulthandler
import signal
import sys
import textwrap
import time
from typing import Callable, List, Optional, Sequence, Tuple

import formation_planner_ros
from formation_planner_ros.ros.parameter_table import ParameterSpec, text_table
import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter

EXIT_OK = 0
EXIT_BAD_INPUT = 2
HELP_FLAGS = ('-h', '--help')
VERSION_FLAG = '--version'
#: Width of the ``--help`` text [characters].
HELP_WIDTH = 100
#: A fault while spinning is a shutdown when the context is down within this long [s].
SHUTDOWN_GRACE_S = 1.0
#: Destroying the node and shutting rclpy down may take this long [s]; past it
#: the process prints every thread's traceback and exits with code 1. (Five
#: processes of a test stopped at once on two loaded cores: one node's
#: destroy_node was still in the middleware after 5 s, once in many runs.)
CLEANUP_TIMEOUT_S = 8.0
#: On this signal a running node prints every thread's traceback to stderr
#: (and goes on): a harness asks a node that does not stop where it hangs.
TRACEBACK_SIGNAL = signal.SIGUSR1
#: Kinds of :class:`Endpoint`, in the order ``--help`` lists them.
SUBSCRIBES, PUBLISHES, SERVES = 'subscribes', 'publishes', 'serves'
#: glibc's ``mallopt`` parameters (``malloc.h``) and what :func:`keep_freed_memory` sets.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
#: Freed memory up to this much stays with the process [bytes] ...
KEEP_FREED_BYTES = 256 * 2 ** 20
#: ... and blocks below this come from the heap, not a fresh mapping [bytes] (glibc's maximum).
MMAP_FROM_BYTES = 32 * 2 ** 20


def keep_freed_memory() -> bool:
    """
    Let the C library's malloc keep freed memory for the next arrays; return True when set.

    By default glibc maps blocks above 128 kB afresh and hands the top of
    the heap back once a few megabytes of it are free, so the temporary
    arrays of every replan (the Path bytes of 64 drones are about 10 MB of
    them) are faulted in page by page again: about 1100 page faults and a
    third of that conversion's time on the development machine. With
    :data:`KEEP_FREED_BYTES` and :data:`MMAP_FROM_BYTES` the process keeps
    what it freed, up to its peak. A process-wide setting, made once in a
    node's ``main()`` (the replanner's); False where the C library has no
    ``mallopt`` (not glibc), which changes nothing else.
    """
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (AttributeError, OSError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(_M_TRIM_THRESHOLD, KEEP_FREED_BYTES)
                and mallopt(_M_MMAP_THRESHOLD, MMAP_FROM_BYTES))


class NodeInputError(ValueError):
    """Bad node input (parameters, files): the message names what is wrong."""


@dataclass(frozen=True)
class Endpoint:
    """A topic or service of a node, for its ``--help``: kind, name, type, what it carries."""

    kind: str            # SUBSCRIBES, PUBLISHES or SERVES
    name: str            # as the node resolves it: relative, absolute or ~/private
    type_name: str       # 'nav_msgs/msg/Path', 'std_srvs/srv/Trigger'
    description: str = ''


@dataclass(frozen=True)
class Option:
    """A command-line option of a node's own (before ``--ros-args``), for its ``--help``."""

    flags: str           # '--timeout S'
    description: str


@dataclass(frozen=True)
class NodeHelp:
    """
    What ``--help`` prints for a node's console script, from the node's own tables.

    ``summary`` is one sentence (:func:`docstring_summary` of the module
    docstring), ``parameters`` the node's parameter table, ``endpoints`` its
    topics and services, ``options`` its own command-line options and
    ``notes`` further paragraphs (topic names, namespaces).
    """

    prog: str
    summary: str
    parameters: Sequence[ParameterSpec] = ()
    endpoints: Sequence[Endpoint] = ()
    options: Sequence[Option] = ()
    notes: Sequence[str] = ()

    def usage(self) -> str:
        """Return the usage line."""
        own = ''.join(f' [{option.flags}]' for option in self.options)
        return (f'usage: {self.prog} [-h] [--version]{own} '
                '[--ros-args -p NAME:=VALUE ... --params-file FILE ...]')

    def text(self, width: int = HELP_WIDTH) -> str:
        """Return the whole help text: usage, summary, options, parameters, topics, notes."""
        def paragraph(text: str, indent: str = '') -> List[str]:
            return textwrap.wrap(text, width, initial_indent=indent, subsequent_indent=indent,
                                 break_on_hyphens=False)

        options = [Option('-h, --help', 'print this help and exit (no node is started)'),
                   Option(VERSION_FLAG, 'print the package version and exit')]
        options += list(self.options)
        column = max(len(o.flags) for o in options) + 4
        lines = textwrap.wrap(self.usage(), width, subsequent_indent=' ' * len(
            f'usage: {self.prog} '), break_on_hyphens=False)
        lines += [''] + paragraph(self.summary) + ['', 'options:']
        for option in options:
            lines += textwrap.wrap(option.description, width,
                                   initial_indent=f'  {option.flags}'.ljust(column),
                                   subsequent_indent=' ' * column)
        if self.parameters:
            lines += ['', 'parameters (set with --ros-args -p NAME:=VALUE or --params-file '
                      'FILE):']
            lines += text_table(self.parameters, width).rstrip('\n').split('\n')
        for kind, title in ((SUBSCRIBES, 'subscribes'), (PUBLISHES, 'publishes'),
                            (SERVES, 'services')):
            endpoints = [e for e in self.endpoints if e.kind == kind]
            if not endpoints:
                continue
            lines += ['', f'{title}:']
            name_width = max(len(e.name) for e in endpoints) + 2
            type_width = max(len(e.type_name) for e in endpoints) + 2
            for e in endpoints:
                head = f'  {e.name.ljust(name_width)}{e.type_name.ljust(type_width)}'
                lines += textwrap.wrap(e.description, width, initial_indent=head,
                                       subsequent_indent=' ' * len(head),
                                       break_on_hyphens=False) or [head.rstrip()]
        for note in self.notes:
            lines += [''] + paragraph(note)
        return '\n'.join(lines) + '\n'


def docstring_summary(docstring: Optional[str]) -> str:
    """Return the first line of a docstring without reStructuredText markup (one sentence)."""
    first = next((line.strip() for line in (docstring or '').splitlines() if line.strip()), '')
    return first.replace('``', '').replace(':mod:', '').replace('`', '')


def user_arguments(argv: Sequence[str]) -> List[str]:
    """Return the command-line arguments of the node's own: after the program, before ROS's."""
    args = list(argv[1:])
    return args[:args.index('--ros-args')] if '--ros-args' in args else args


def answer_help(argv: Sequence[str], node_help: NodeHelp, out=None) -> Optional[int]:
    """
    Print the help or the version when ``argv`` asks for it; return the exit code, else None.

    Only the arguments before ``--ros-args`` count (:func:`user_arguments`):
    ``-h``/``--help`` prints :meth:`NodeHelp.text`, ``--version`` the
    program name and :data:`formation_planner_ros.__version__`. Neither
    starts ROS, so a bad ROS argument after them does not matter.
    """
    args = user_arguments(argv)
    stream = out or sys.stdout
    if any(a in HELP_FLAGS for a in args):
        stream.write(node_help.text())
    elif VERSION_FLAG in args:
        stream.write(f'{node_help.prog} {formation_planner_ros.__version__}\n')
    else:
        return None
    stream.flush()
    return EXIT_OK


def optional_list(node: Node, name: str) -> list:
    """Return the value of a declared array parameter, ``[]`` when it was never set."""
    return list(node.get_parameter_or(name, Parameter(name, value=[])).value or [])


def guarded(callback: Callable, context, logger, report: Callable[[Exception], None],
            what: str = 'callback') -> Callable:
    """
    Return ``callback`` wrapped so that an unexpected exception cannot stop the node.

    An exception escaping a callback would end ``spin()`` and the node with
    it: ``report(error)`` reports it instead (when reporting itself fails,
    ``logger`` logs it, naming ``what``). While ``context`` shuts down, errors pass silently.
    """
    def run(*args):
        try:
            return callback(*args)
        except Exception as error:  # noqa: B902 - the node must survive any input
            if not rclpy.ok(context=context):
                return None
            try:
                report(error)
            except Exception:  # noqa: B902 - reporting itself failed: log only
                logger.error(f'{what}: {type(error).__name__}: {error}')
            return None

    return run


def shutting_down(context=None, grace_s: float = SHUTDOWN_GRACE_S) -> bool:
    """
    Return True when ``context`` (default: rclpy's) is shut down, or is within ``grace_s`` [s].

    rclpy's signal handler shuts the contexts down in a thread of its own: a
    message taken meanwhile fails (``RuntimeError: Unable to convert call
    argument``, seen under load, as in ros/joint_state_publisher#117) while
    ``rclpy.ok()`` may still hold for a moment.
    """
    deadline = time.monotonic() + grace_s
    while rclpy.ok(context=context):
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.01)
    return True


def run_node(make_node: Callable[[], Node],
             args: Optional[Sequence[str]] = None,
             after_spin: Optional[Callable[[Node], int]] = None,
             make_executor: Callable[[], Executor] = SingleThreadedExecutor,
             input_errors: Tuple[type, ...] = (),
             node_help: Optional[NodeHelp] = None) -> int:
    """
    Init rclpy, spin the node ``make_node()`` builds, shut down; return an exit code.

    ``args`` is the whole command line (``sys.argv`` when ``None``). With
    ``node_help``, ``--help``/``-h`` and ``--version`` before ``--ros-args``
    are answered first (:func:`answer_help`, exit code 0): rclpy is not
    initialised and no node is made.

    A rejected parameter or bad input file ends the process with one line on
    stderr naming the problem and exit code 2, never a traceback. Ctrl-C and
    an external shutdown end it with exit code 0. Spinning also stops when
    the node sets its attribute ``finished`` (``path_echo --once``);
    ``after_spin``, when given, then returns the exit code. ``make_executor``
    builds the executor (single-threaded by default); ``input_errors`` are
    further exception types that mean bad input (exit code 2).

    :data:`TRACEBACK_SIGNAL` (SIGUSR1) prints every thread's traceback to
    stderr. The cleanup after spinning is bounded: should destroying the
    node or shutting rclpy down hang for :data:`CLEANUP_TIMEOUT_S`, the
    process prints every thread's traceback and exits with code 1 (a node
    that ignored Ctrl-C would otherwise have to be killed, saying nothing).
    """
    if node_help is not None:
        code = answer_help(sys.argv if args is None else args, node_help)
        if code is not None:
            return code
    try:
        rclpy.init(args=args)
    except _rclpy.RCLError as error:
        print(f'error: cannot start ROS: {str(error).splitlines()[0]}', file=sys.stderr)
        return EXIT_BAD_INPUT
    faulthandler.register(TRACEBACK_SIGNAL, all_threads=True, chain=False)
    node = None
    code = EXIT_OK
    try:
        node = make_node()
        executor = make_executor()
        executor.add_node(node)
        while rclpy.ok() and not getattr(node, 'finished', False):
            try:
                executor.spin_once(timeout_sec=0.2)
            except Exception:  # noqa: B902 - only while shutting down, see below
                if not shutting_down():
                    raise
                # Ctrl-C shut the context down while a callback was running.
        if after_spin is not None:
            code = after_spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (NodeInputError, ParameterException) + tuple(input_errors) as error:
        print(f'error: {error}', file=sys.stderr)
        code = EXIT_BAD_INPUT
    finally:
        faulthandler.dump_traceback_later(CLEANUP_TIMEOUT_S, exit=True)
        try:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
        finally:
            faulthandler.cancel_dump_traceback_later()
            faulthandler.unregister(TRACEBACK_SIGNAL)
    return code
