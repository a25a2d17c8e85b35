"""
Command line interface ``formation-planner``.

Subcommands::

    formation-planner plan SCENARIO.yaml --out PLAN.json [--plot FIG.png]
                           [--seed N] [--dt 0.1] [--method paper|guided]
    formation-planner check SCENARIO.yaml
    formation-planner audit SCENARIO.yaml PLAN.json
    formation-planner bench BENCHMARK [--quick] [--out DIR] ...

Exit status: 0 the plan is ok (or the scenario is valid, or the audit
passed), 1 planning failed (the plan JSON is still written, with the reason)
or the audit found violations, 2 bad input (the message is on stderr). The
benchmarks are the evaluation harness
(:mod:`formation_planner_ros.evaluation.bench`): they are imported only when
``bench`` is the command, so ``plan``, ``check`` and ``audit`` never load them.
"""

import argparse
import dataclasses
import importlib
import math
import os
import sys
import textwrap
from typing import Callable, List, Optional, Tuple

from formation_planner_ros import __version__
from formation_planner_ros.core.model import METHODS, Scenario
from formation_planner_ros.core.plan_io import read_plan_json, write_plan_json
from formation_planner_ros.core.planner import plan as make_plan, route_berth_m
from formation_planner_ros.core.result import FAIL_INPUT, Plan
from formation_planner_ros.core.scenario import load_scenario, ScenarioError
from formation_planner_ros.safety.audit import audit_plan

EXIT_OK = 0
EXIT_PLAN_FAILED = 1
EXIT_BAD_INPUT = 2
#: Modules that may add subcommands: each has ``register(subparsers)``.
PLUGIN_MODULES: Tuple[str, ...] = ('formation_planner_ros.tools.replay',)
BENCH_HELP = 'benchmarks: latency, success, dcent, turn, runtime, scaling, ros-latency, report'


class _ArgumentError(Exception):
    """Bad command line arguments (argparse would otherwise exit the process)."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser that raises instead of exiting, so main() returns a code."""

    def error(self, message):
        """Raise _ArgumentError carrying the usage and ``message``."""
        raise _ArgumentError(f'{self.format_usage()}{self.prog}: error: {message}')


#: The sample steps [s] of a plan JSON the CLI writes.
MIN_SAMPLE_DT_S, MAX_SAMPLE_DT_S = 0.01, 60.0


def sample_seconds(text: str) -> float:
    """Return ``text`` as a sample step of a plan JSON, 0.01 to 60 s (an argparse type) [s]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'must be a number of seconds, got {text!r}') from None
    if not MIN_SAMPLE_DT_S <= value <= MAX_SAMPLE_DT_S:      # nan too
        raise argparse.ArgumentTypeError(
            f'must be {MIN_SAMPLE_DT_S:g} to {MAX_SAMPLE_DT_S:g} s, got {text!r}')
    return value


def seed_value(text: str) -> int:
    """Return ``text`` as a non-negative integer seed (an argparse type)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'must be an integer >= 0, got {text!r}') from None
    if value < 0:
        raise argparse.ArgumentTypeError(f'must be an integer >= 0, got {text!r}')
    return value


def build_parser(with_benchmarks: bool = True) -> argparse.ArgumentParser:
    """
    Return the argument parser with every subcommand registered.

    Without ``with_benchmarks`` the ``bench`` subcommand is only named (its
    benchmarks, from the evaluation harness, are not imported).
    """
    parser = _Parser(prog='formation-planner',
                     description='Plan safe trajectories for a drone formation around '
                                 'circular threats (convex per-node QP, PIQP).')
    parser.add_argument('--version', action='version', version=f'%(prog)s {__version__}',
                        help='print the package version and exit')
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND',
                                       parser_class=_Parser)
    _register_plan(subparsers)
    _register_check(subparsers)
    _register_audit(subparsers)
    bench = subparsers.add_parser(
        'bench', help=BENCH_HELP,
        description='Benchmarks against the paper; results as JSON, CSV and PNG.')
    if with_benchmarks:
        from formation_planner_ros.evaluation.bench import register_benchmarks
        register_benchmarks(bench)
    for name in PLUGIN_MODULES:
        _register_plugin(name, subparsers)
    return parser


def _register_plan(subparsers) -> None:
    """Add the ``plan`` subcommand."""
    p = subparsers.add_parser('plan', help='plan a scenario and write the plan JSON',
                              description='Plan SCENARIO.yaml and write the plan as JSON. '
                                          'Exit 0: plan ok; 1: planning failed (JSON '
                                          'written with the reason); 2: bad input.')
    p.add_argument('scenario', metavar='SCENARIO.yaml', help='scenario file')
    p.add_argument('--out', required=True, metavar='PLAN.json', help='plan JSON to write')
    p.add_argument('--plot', metavar='FIG.png', help='also draw the plan (PNG)')
    p.add_argument('--seed', type=seed_value, default=0,
                   help='seed of the random step lengths (default 0)')
    p.add_argument('--dt', type=sample_seconds, default=0.1, metavar='SECONDS',
                   help='sampling step of the trajectories in the JSON [s] (default 0.1)')
    p.add_argument('--method', choices=METHODS, default=None,
                   help="override the scenario's planner.method")
    p.set_defaults(func=run_plan)


def _register_check(subparsers) -> None:
    """Add the ``check`` subcommand."""
    p = subparsers.add_parser('check', help='validate a scenario file',
                              description='Load and validate SCENARIO.yaml. Exit 0 when '
                                          'valid, 2 with the problem on stderr otherwise.')
    p.add_argument('scenario', metavar='SCENARIO.yaml', help='scenario file')
    p.set_defaults(func=run_check)


def _register_plugin(name: str, subparsers) -> None:
    """Let module ``name`` add its subcommands, when it exists."""
    try:
        module = importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name == name:
            return  # not installed: no such subcommand
        print(f'warning: {name} unavailable: {exc}', file=sys.stderr)
        return
    except Exception as exc:  # a broken plugin must not break `plan`
        print(f'warning: {name} unavailable: {type(exc).__name__}: {exc}', file=sys.stderr)
        return
    register = getattr(module, 'register', None)
    if register is None:
        print(f'warning: {name} has no register(subparsers)', file=sys.stderr)
        return
    register(subparsers)


def _register_audit(subparsers) -> None:
    """Add ``audit SCENARIO.yaml PLAN.json``: the independent check of a plan JSON."""
    p = subparsers.add_parser(
        'audit', help='check a plan JSON against its scenario, independently',
        description='Check every constraint on the sampled trajectories of PLAN.json. '
                    'Exit 0: all hold; 1: violations (listed); 2: bad input.')
    p.add_argument('scenario', metavar='SCENARIO.yaml')
    p.add_argument('plan', metavar='PLAN.json')
    p.set_defaults(func=run_audit)


def _error(message: str) -> int:
    """Print ``message`` on stderr; return the bad-input exit status."""
    print(f'formation-planner: error: {message}', file=sys.stderr)
    return EXIT_BAD_INPUT


def _with_method(scenario: Scenario, method: Optional[str]) -> Scenario:
    """Return ``scenario`` with its planner method replaced by ``method`` (if given)."""
    if method is None:
        return scenario
    planner = dataclasses.replace(scenario.planner, method=method)
    return dataclasses.replace(scenario, planner=planner)


def _fmt_m(value: Optional[float]) -> str:
    """Return a length [m] for the summary."""
    if value is None or not math.isfinite(value):
        return 'n/a'
    return f'{value:.1f} m'


def gap_text(gap: Optional[float]) -> str:
    """Return an optimality gap (a fraction) as ``'+1.23 %'``, ``'n/a'`` without one."""
    return 'n/a' if gap is None or not math.isfinite(gap) else f'{100.0 * gap:+.2f} %'


def gap_note(plan: Plan, scenario: Scenario) -> Optional[str]:
    """Return why some optimality gaps are below 0, ``None`` when none is."""
    if not any(d.optimality_gap is not None and d.optimality_gap < 0.0 for d in plan.drones):
        return None
    berth = route_berth_m(scenario, max(0, plan.diagnostics.node_attempts - 1))
    return (f'gap < 0: the yardstick route keeps a {berth:g} m berth from '
            'the strike zones (safety margin + room for the formation); a flown path that '
            'passes closer can be a little shorter')


def summary_lines(plan: Plan, scenario: Scenario) -> List[str]:
    """
    Return the human summary of ``plan``: one line per drone, then the margins.

    Each drone's line gives its optimality gap: its length against the
    shortest safe route (see :func:`gap_note` for why it can be < 0).
    """
    head = (f'{plan.scenario}: {plan.status} (method {plan.method or scenario.planner.method}, '
            f'seed {plan.seed}), planned in {plan.planning_time_s * 1e3:.2f} ms')
    lines = [head]
    if not plan.ok:
        lines.append(f'  failure: {plan.failure}')
        return lines
    for d in plan.drones:
        lines.append(f'  {d.id}: length {_fmt_m(d.length_m)} (gap {gap_text(d.optimality_gap)} '
                     f'vs route), exposure {_fmt_m(d.exposure_m)}, nodes {len(d.waypoints)}, '
                     f'arrival {d.trajectory.arrival_s:.1f} s')
    diag = plan.diagnostics
    lines.append(f'  min separation {_fmt_m(diag.min_separation_m)} '
                 f'(d_min {scenario.min_separation_m:g} m), min strike clearance '
                 f'{_fmt_m(diag.min_strike_clearance_m)}, QP solves {diag.qp_solves}')
    note = gap_note(plan, scenario)
    if note:
        lines.extend(textwrap.wrap(note, 96, initial_indent='  ', subsequent_indent='    '))
    return lines


def _ensure_parent(path: str) -> None:
    """Create the folder that will hold ``path``, if it is missing."""
    parent = os.path.dirname(os.path.abspath(path))
    os.makedirs(parent, exist_ok=True)


def run_plan(args) -> int:
    """Run ``formation-planner plan``; return the exit status."""
    try:
        scenario = _with_method(load_scenario(args.scenario), args.method)
    except ScenarioError as exc:
        return _error(str(exc))
    try:
        result = make_plan(scenario, seed=args.seed)
    except ScenarioError as exc:
        return _error(str(exc))
    try:
        _ensure_parent(args.out)
        write_plan_json(result, args.out, dt=args.dt)
    except OSError as exc:
        return _error(f'{args.out}: cannot write the plan: {exc.strerror or exc}')
    if args.plot:
        try:
            from formation_planner_ros.tools.plot import plot_plan
            _ensure_parent(args.plot)
            plot_plan(scenario, result, args.plot)
        except OSError as exc:
            return _error(f'{args.plot}: cannot write the plot: {exc.strerror or exc}')
        except ValueError as exc:
            return _error(f'{args.plot}: {exc}')
    for line in summary_lines(result, scenario):
        print(line)
    print(f'wrote {args.out}' + (f' and {args.plot}' if args.plot else ''))
    if result.ok:
        return EXIT_OK
    print(f'formation-planner: planning failed: {result.failure}', file=sys.stderr)
    if result.failure_code == FAIL_INPUT:
        return EXIT_BAD_INPUT
    return EXIT_PLAN_FAILED


def run_check(args) -> int:
    """Run ``formation-planner check``; return the exit status."""
    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as exc:
        return _error(str(exc))
    print(f'{args.scenario}: ok ({scenario.name}: {len(scenario.drones)} drones, '
          f'{len(scenario.strike_zones)} strike zones, '
          f'{len(scenario.detection_zones)} detection zones)')
    return EXIT_OK


def run_audit(args) -> int:
    """Run ``formation-planner audit``; return 0 (pass), 1 (violations) or 2 (bad input)."""
    try:
        scenario = load_scenario(args.scenario)
        data = read_plan_json(args.plan)
    except (ScenarioError, ValueError, OSError) as exc:
        return _error(str(exc))
    violations = audit_plan(data, scenario)
    for v in violations:
        print(v)
    print(f'{args.plan}: ' + ('every constraint holds' if not violations
                              else f'{len(violations)} violations'))
    return EXIT_PLAN_FAILED if violations else EXIT_OK


def main(argv: Optional[List[str]] = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); return the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(with_benchmarks=bool(argv) and argv[0] == 'bench')
    try:
        args = parser.parse_args(argv)
    except _ArgumentError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except SystemExit as exc:  # --help, --version
        return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_BAD_INPUT
    func: Optional[Callable] = getattr(args, 'func', None)
    if func is None:
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    return int(func(args))


if __name__ == '__main__':
    sys.exit(main())
