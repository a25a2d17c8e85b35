"""
``formation-planner bench closed-loop``: missions with pop-up zones, flown in closed loop.

On the core API (:mod:`.closed_loop`, hundreds of missions a minute): far
pop-ups (250-600 m ahead, radius 50-120 m) and close ones (120-350 m ahead,
radius 80-200 m), ``--popups`` per mission, each replanned from the
handover state. Over ROS (:mod:`.closed_loop_ros`, a few missions): the
replanner and the mock formation in simulated time at ``--time-scale``.
Reported: missions flown safely to the goals (and those whose every zone
entry was proven unavoidable), replans by ladder step and failures by
reason, zones entered, velocity and position jumps at handovers, reaction
times, extra flown length against a planner that knew every zone from the
start. Writes ``closed-loop.json``, ``.csv`` and ``.png``.
"""

from concurrent.futures import ProcessPoolExecutor
import dataclasses
import time
from typing import Dict, List

from formation_planner_ros.core import load_scenario
from formation_planner_ros.evaluation.bench_results import payload_head, write_outputs
from formation_planner_ros.evaluation.closed_loop import run_mission, summarise
from formation_planner_ros.evaluation.package_files import scenario_file

NAME = 'closed-loop'
MISSIONS, QUICK_MISSIONS = 100, 4
ROS_MISSIONS, QUICK_ROS_UNTIL_S = 6, 50.0


def register(sub, common) -> None:
    """Add ``closed-loop`` to the benchmark subcommands (``common`` adds --quick etc.)."""
    p = sub.add_parser(NAME, help='closed-loop missions with pop-up zones (core API and ROS)',
                       description=__doc__.split('\n\n')[1])
    common(p, MISSIONS)
    p.add_argument('--popups', type=int, default=5, help='pop-ups per mission (default 5)')
    p.add_argument('--ros-missions', type=int, default=None,
                   help=f'missions over ROS (default {ROS_MISSIONS}, 1 short one with --quick, '
                        '0: none)')
    p.add_argument('--time-scale', type=float, default=4.0,
                   help='simulated seconds per wall second over ROS (default 4)')
    p.set_defaults(func=run, bench_name=NAME)


def _mission(args) -> object:
    seed, kind, popups = args
    base = dataclasses.replace(load_scenario(scenario_file('paper_scenario1.yaml')), threats=())
    result = run_mission(base, seed, kind, popups=popups)
    if seed != 0:
        result.flown = {}
    return result


def run(args) -> int:
    """Run the closed-loop benchmark; return 0."""
    started = time.perf_counter()
    n = args.runs if args.runs is not None else (QUICK_MISSIONS if args.quick else MISSIONS)
    rows: List[Dict] = []
    tables: Dict[str, Dict] = {}
    picture = None
    for kind in ('far', 'close'):
        jobs = [(args.seed + k, kind, args.popups) for k in range(n)]
        t0 = time.perf_counter()
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            results = list(pool.map(_mission, jobs))
        summary = summarise(results)
        summary['wall_s'] = time.perf_counter() - t0
        tables[kind] = summary
        rows.append({'api': 'core', 'kind': kind, **summary})
        if kind == 'close':
            picture = results[0]
    ros = args.ros_missions
    if ros is None:
        ros = 1 if args.quick else ROS_MISSIONS
    if ros:
        from formation_planner_ros.evaluation.closed_loop_ros import (
            run_ros_mission, summarise_ros)
        missions = [run_ros_mission(args.seed + k, 'far' if k % 2 == 0 else 'close',
                                    popups=3, time_scale=args.time_scale,
                                    until_s=QUICK_ROS_UNTIL_S if args.quick else None)
                    for k in range(ros)]
        tables['ros'] = summarise_ros(missions)
        rows.append({'api': 'ros', 'kind': 'far+close', **tables['ros']})
    payload = payload_head(NAME, ['bench', NAME] + (['--quick'] if args.quick else []),
                           args.quick, {'missions': n, 'popups': args.popups,
                                        'ros_missions': ros, 'time_scale': args.time_scale})
    payload['rows'] = rows
    payload['elapsed_s'] = time.perf_counter() - started
    paths = write_outputs(args.out, NAME, payload, rows)
    png = f'{args.out}/{NAME}.png'
    plot(picture, tables, png)
    for line in table_lines(tables):
        print(line)
    print(f'wrote {paths["json"]}, {paths["csv"]}, {png}')
    return 0


def table_lines(tables: Dict[str, Dict]) -> List[str]:
    """Return the printed table of the results."""
    lines = ['%-6s %8s %7s %9s %7s %8s %9s %9s %9s %9s' % (
        'kind', 'missions', 'safe%', 'safe|unav', 'entered', 'failed', 'dv_p95', 'dv_max',
        'react_p95', 'extra%')]
    for kind in ('far', 'close'):
        s = tables.get(kind)
        if not s:
            continue
        lines.append('%-6s %8d %7.1f %9.1f %7d %8d %9.2g %9.2g %9.3f %9s' % (
            kind, s['missions'], s['safe_pct'], s['safe_or_unavoidable_pct'],
            s['zones_entered'], sum(s['failed_replans'].values()),
            s['velocity_jump_mps']['p95'], s['velocity_jump_mps']['max'],
            s['reaction_s']['p95'], '-' if s['extra_length_pct'] is None
            else '%.1f' % s['extra_length_pct']))
    if 'ros' in tables:
        r = tables['ros']
        lines.append('ros: %d missions, %d safe or proven unavoidable (%d of %d zone entries '
                     'proven unavoidable), reaction p50 %.2f s max %.2f s wall'
                     % (r['missions'], r['safe_or_unavoidable'], r['entered_unavoidable'],
                        r['zones_entered'], r['reaction_wall_s']['p50'],
                        r['reaction_wall_s']['max']))
        lines.append('ros handover: position jump p95 %.2f m max %.2f m; velocity jump of the '
                     'sampled curves p95 %.2f m/s max %.2f m/s (linear interpolation of the '
                     'poses: p95 %.2f max %.2f)' % (
                         r['position_jump_m']['p95'], r['position_jump_m']['max'],
                         r['velocity_jump_mps']['p95'], r['velocity_jump_mps']['max'],
                         r['linear_velocity_jump_mps']['p95'],
                         r['linear_velocity_jump_mps']['max']))
        for short in r.get('short', ()):
            lines.append('ros short of its goal: ' + short)
        if 'path_accel_mps2_max' in r:
            lines.append('ros paths: largest acceleration any received path asks for %.2f '
                         'm/s^2 (max_accel_mps2 %.2f)'
                         % (r['path_accel_mps2_max'], r['max_accel_mps2']))
    return lines


def plot(mission, tables: Dict[str, Dict], path: str) -> None:
    """Draw one close mission as flown (left) and the replans by ladder step (right)."""
    from formation_planner_ros.core.model import Scenario
    from formation_planner_ros.tools.plot import draw_world
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    import numpy as np
    fig = Figure(figsize=(11.0, 5.0), dpi=90)
    FigureCanvasAgg(fig)
    ax, bx = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    if mission is not None and mission.flown:
        draw_world(ax, Scenario(name='closed loop', drones=(), threats=tuple(
            dataclasses.replace(z, appear_s=round(z.appear_s)) for z in mission.zones)))
        for drone, curve in sorted(mission.flown.items()):
            t = np.linspace(0.0, curve.arrival_s, 3000)
            xy = curve(t)
            ax.plot(xy[:, 0], xy[:, 1], label=f'{drone} flown')
        ax.set_xlim(0, 2000)
        ax.set_ylim(0, 2000)
        ax.set_aspect('equal')
        ax.legend(loc='lower right', fontsize=7)
    ax.set_title('a close-pop-up mission, flown in closed loop')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    kinds = [k for k in ('far', 'close') if k in tables]
    steps = sorted({s for k in kinds for s in tables[k]['steps']})
    width = 0.8 / max(len(kinds), 1)
    for i, kind in enumerate(kinds):
        counts = [tables[kind]['steps'].get(s, 0) for s in steps]
        bx.bar(np.arange(len(steps)) + i * width, counts, width, label=kind)
    bx.set_xticks(np.arange(len(steps)) + 0.4 - width / 2.0)
    bx.set_xticklabels(steps)
    bx.set_ylabel('replans')
    bx.set_title('replans by the ladder step that gave the plan')
    bx.legend()
    fig.tight_layout()
    fig.savefig(path)
