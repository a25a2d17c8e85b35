"""
Small PNG plots of the benchmark results (matplotlib, Agg canvas).

Each ``plot_*`` takes a result payload (as written to JSON) and a PNG path,
writes the picture and returns its matplotlib Figure (every one has a
title, labelled axes and a legend). matplotlib is imported on first use, so
that the CLI starts fast; no pyplot state is kept.
"""

import textwrap
from typing import Dict, List, Sequence

from formation_planner_ros.evaluation.bench_results import exclusive_stages

FIGSIZE = (6.4, 4.0)
DPI = 80
STYLE = {'paper': {'color': 'tab:orange'}, 'guided': {'color': 'tab:blue'}}


def _figure(ncols: int = 1, sharey: bool = False):
    """Return ``(figure, axes)``: a new Figure on the Agg canvas, ``ncols`` panels."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=FIGSIZE, layout='constrained')
    FigureCanvasAgg(fig)
    if ncols == 1:
        return fig, fig.subplots()
    return fig, fig.subplots(1, ncols, sharey=sharey, squeeze=False)[0]


def _save(fig, path: str):
    """Write ``fig`` to ``path``; return it."""
    fig.savefig(path, dpi=DPI)
    return fig


def _plain_log_axis(axis) -> None:
    """Label a log axis with plain numbers (2, 5, 10, 20, ...), not powers of ten."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f'{v:g}'))
    axis.set_minor_formatter(NullFormatter())


def _save_log_plot(fig, ax, path: str, xlabel: str, ylabel: str, title: str):
    """Label a plot with a log time axis, add grid, legend and title, save it to ``path``."""
    ax.set_yscale('log')
    _plain_log_axis(ax.yaxis)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3, which='both')
    ax.legend(fontsize=7)
    return _save(fig, path)


def _integer_formatter():
    """Return a tick formatter that writes 1, 2, 4, 8 (not 2^0, 2^1, ...)."""
    from matplotlib.ticker import FuncFormatter

    return FuncFormatter(lambda v, _: f'{v:g}')


def _by_method(rows: Sequence[Dict]) -> Dict[str, List[Dict]]:
    """Return ``rows`` grouped by method."""
    out: Dict[str, List[Dict]] = {}
    for r in rows:
        out.setdefault(r['method'], []).append(r)
    return out


def _color(method: str) -> str:
    """Return the plot colour of ``method``."""
    return STYLE.get(method, {}).get('color', 'tab:gray')


def plot_success(payload: Dict, path: str):
    """Plot node-stage and verified success vs threat count beside Table 2."""
    fig, ax = _figure()
    rows = payload['rows']
    paper = sorted({(r['n_threats'], r['paper_pct']) for r in rows if r['paper_pct']})
    ax.plot([p[0] for p in paper], [p[1] for p in paper], 'k--o', label='paper Table 2')
    for method, mrows in _by_method(rows).items():
        n = [r['n_threats'] for r in mrows]
        ax.plot(n, [r['node_stage_pct'] for r in mrows], ':^', color=_color(method),
                label='%s: node stage' % method)
        ax.plot(n, [r['verified_pct'] for r in mrows], '-s', color=_color(method),
                label='%s: verified' % method)
    ax.set_xlabel('number of strike zones')
    ax.set_ylabel('success [%]')
    ax.set_ylim(-2, 102)
    ax.set_title('Monte-Carlo success (radius 150 m)')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc='lower left')
    return _save(fig, path)


def plot_dcent(payload: Dict, path: str):
    """Plot verified success vs threat count, one line per d_cent, one panel per method."""
    groups = _by_method(payload['rows'])
    fig, axes = _figure(len(groups), sharey=True)
    axes = [axes] if len(groups) == 1 else list(axes)
    for ax, (method, mrows) in zip(axes, groups.items()):
        for d in sorted({r['d_cent'] for r in mrows}):
            cell = [r for r in mrows if r['d_cent'] == d and r['verified_pct'] is not None]
            ax.plot([r['n_threats'] for r in cell], [r['verified_pct'] for r in cell], '-o',
                    label='d_cent %g m' % d)
        ax.set_title(method)
        ax.set_xlabel('number of strike zones')
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc='lower left')
    axes[0].set_ylabel('verified success [%]')
    fig.suptitle('verified success vs threat count, by threat spacing d_cent')
    return _save(fig, path)


def plot_turn(payload: Dict, path: str):
    """Plot node-stage and verified success vs the turn limit theta_r."""
    fig, ax = _figure()
    for method, mrows in _by_method(payload['rows']).items():
        deg = [r['theta_r_deg'] for r in mrows]
        ax.plot(deg, [r['node_stage_pct'] for r in mrows], ':^', color=_color(method),
                label='%s: node stage' % method)
        ax.plot(deg, [r['verified_pct'] for r in mrows], '-s', color=_color(method),
                label='%s: verified' % method)
    ax.set_xlabel('turn limit theta_r [deg]')
    ax.set_ylabel('success [%]')
    ax.set_ylim(-2, 102)
    ax.set_title('success vs turn limit (%d strike zones)' % payload['params']['n_threats'])
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc='lower right')
    return _save(fig, path)


def plot_runtime(payload: Dict, path: str):
    """Plot mean and p99 planning time vs threat count beside the paper's runtimes."""
    fig, ax = _figure()
    rows = payload['rows']
    paper = sorted({(r['n_threats'], r['paper_mean_s']) for r in rows})
    ax.plot([p[0] for p in paper], [1e3 * p[1] for p in paper], 'k--o',
            label='paper (MATLAB+CVX, i7-4510U)')
    for method, mrows in _by_method(rows).items():
        n = [r['n_threats'] for r in mrows if r['mean_s'] is not None]
        ax.plot(n, [1e3 * r['mean_s'] for r in mrows if r['mean_s'] is not None], '-s',
                color=_color(method), label='%s: mean' % method)
        ax.plot(n, [1e3 * r['p99_s'] for r in mrows if r['p99_s'] is not None], ':v',
                color=_color(method), label='%s: p99' % method)
    return _save_log_plot(fig, ax, path, 'number of strike zones', 'planning time [ms]',
                          'planning time vs threat count')


def plot_latency(payload: Dict, path: str):
    """Plot the mean stage breakdown per scenario and method, with p50/p99 markers."""
    fig, ax = _figure()
    rows = payload['rows']
    parts = [exclusive_stages(r['stage_mean_s']) for r in rows]
    stages = []
    for part in parts:
        stages.extend(k for k in part if k not in stages)
    labels = ['%s\n%s' % (r['scenario'].replace('paper-scenario-', 'scen. '), r['method'])
              for r in rows]
    x = range(len(rows))
    bottom = [0.0] * len(rows)
    for stage in stages:
        h = [1e3 * part.get(stage, 0.0) for part in parts]
        ax.bar(x, h, bottom=bottom, label=stage)
        bottom = [b + v for b, v in zip(bottom, h)]
    ax.plot(x, [1e3 * (r['p50_s'] or 0.0) for r in rows], 'k_', markersize=20, label='p50')
    ax.plot(x, [1e3 * (r['p99_s'] or 0.0) for r in rows], 'r_', markersize=20, label='p99')
    ax.set_xticks(list(x))
    ax.set_xticklabels(labels, fontsize=8)
    ax.set_ylabel('planning time [ms]')
    ax.set_title('where the planning time goes (mean per stage; p50, p99)')
    ax.legend(fontsize=7, ncols=2)
    ax.grid(alpha=0.3, axis='y')
    return _save(fig, path)


def plot_scaling(payload: Dict, path: str):
    """Plot p50 planning time vs drones, one line per threat count (log-log)."""
    fig, ax = _figure()
    rows = [r for r in payload['rows'] if r['p50_s']]
    for method, mrows in _by_method(rows).items():
        for n in sorted({r['n_threats'] for r in mrows}):
            cell = [r for r in mrows if r['n_threats'] == n]
            ax.plot([r['n_drones'] for r in cell], [1e3 * r['p50_s'] for r in cell], '-o',
                    label='%s, %d threats' % (method, n))
    ax.set_xscale('log', base=2)
    ax.xaxis.set_major_formatter(_integer_formatter())
    return _save_log_plot(fig, ax, path, 'drones', 'p50 planning time [ms]',
                          'planning time vs formation size')


def plot_ros_latency(payload: Dict, path: str):
    """Plot end-to-end replanning latency against the same-size ping-pong."""
    fig, ax = _figure()
    rows = payload['rows']
    names = [r['measure'] for r in rows]
    x = range(len(rows))
    ax.bar([i - 0.2 for i in x], [1e3 * (r['p50_s'] or 0.0) for r in rows], 0.4, label='p50')
    ax.bar([i + 0.2 for i in x], [1e3 * (r['p99_s'] or 0.0) for r in rows], 0.4, label='p99')
    ax.set_xticks(list(x))
    ax.set_xticklabels([textwrap.fill(name, 18) for name in names], fontsize=7)
    ax.set_ylabel('latency [ms]')
    ax.set_title('replanning latency over ROS 2')
    ax.grid(alpha=0.3, axis='y')
    ax.legend(fontsize=7)
    return _save(fig, path)
