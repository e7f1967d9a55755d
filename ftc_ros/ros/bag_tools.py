"""Command-line tools over recorded bags: continuous learning and offline analysis.

    learn_from_bags BAG [BAG ...] --out NEW.npz [--table OLD.npz] [--agent-config F]
    analyse_bag BAG [--out DIR]

``learn_from_bags`` applies the Q-updates of every transition the bags hold
(:func:`ftc_ros.ros.bags.learn_from_bags`), writes the new table and reports the
transitions used and skipped per bag.  ``analyse_bag`` prints the paper's metrics of the
recorded run and writes PNG plots over time, the time-space diagram of the freeway among
them.  See docs/INTERFACES.md ("Bags").
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import math
from pathlib import Path
import sys

from ftc_contracts.config import ConfigError
from ftc_contracts.console import error, warning
from ftc_contracts.files import (JSON_FILE, check_output_file, json_text, make_folder,
                                 write_text_atomic)
from ftc_contracts.processes import stops_on_ctrl_c
from ftc_ros.agent.qtable_io import QTABLE_FILE, QTableError
from ftc_ros.ros.bags import BagError, BagRun, learn_from_bags, read_bag
from sim_ros.metrics import arterial_queue_m, onramp_queue_m
from sim_ros.sumo_seam import SpeedField
from sim_ros.time_space import plot_time_space


@stops_on_ctrl_c('learn_from_bags')
def learn_main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog='learn_from_bags', description='Continuous learning from recorded bags: the '
        'Q-updates of every transition they hold, applied to a table written as a new file.')
    p.add_argument('bags', nargs='+', type=Path, help='bag folders (rosbag2, mcap or sqlite3)')
    p.add_argument('--out', type=Path, required=True, help='the new table (.npz)')
    p.add_argument('--table', type=Path, help='the table to start from (default: the '
                                              "agent config's, i.e. the shipped one)")
    p.add_argument('--agent-config', type=Path, help='agent.yaml (default: the shipped one)')
    p.add_argument('--json', type=Path, help='also write the report here')
    args = p.parse_args(argv)
    try:   # the outputs' places first, so that no bag is read for nothing
        for flag, path, kind in (('--out', args.out, QTABLE_FILE),
                                 ('--json', args.json, JSON_FILE)):
            if path is not None:
                check_output_file(path, f'{flag} {path}', kind)
        report = learn_from_bags(args.bags, args.out, args.table, args.agent_config)
    except (QTableError, FileNotFoundError, ConfigError) as exc:
        error('learn_from_bags', str(exc))
        return 2
    for b in report['bags']:
        if 'error' in b:
            print(f"{b['bag']}: ERROR {b['error']}", file=sys.stderr)
            continue
        why = ', '.join(f'{n} {r}' for r, n in sorted(b['skipped'].items())) or 'none'
        print(f"{b['bag']}: {b['used']} transitions used; skipped: {why}")
        if 'damaged' in b:
            print(f"{b['damaged']}; the transitions above are of what was read", file=sys.stderr)
        for line in b.get('assumed', ()):
            print(line, file=sys.stderr)
    if report.get('reward_changed'):
        warning('learn_from_bags',
                f"the table was trained under another agent config "
                f"({'; '.join(report['reward_changed'])}): its values mix the two (the "
                "table's agent_history keeps the old one)")
    print(f"total: {report['used']} used, {report['skipped']} skipped; table "
          f"{report['table_out'] or 'not written (nothing to learn)'}")
    if args.json:
        try:
            write_text_atomic(args.json, json_text(report))
        except OSError as exc:     # the table is written and the report printed
            error('learn_from_bags', f'--json {args.json}: {exc}')
            return 1
    if report['used'] == 0:
        error('learn_from_bags', 'no transition to learn from in the bags given; no table '
                                 'written')
        return 2
    return 1 if any('error' in b or 'damaged' in b for b in report['bags']) else 0


def queue_check(run: BagRun) -> tuple[float, float]:
    """(w_o, w_a) in m recomputed from the recorded state, after the warm-up."""
    warmup = run.scenario.warmup_s if run.scenario else 0.0
    onramps = {s.index for s in run.sections if s.has_onramp}
    return (onramp_queue_m([c.sections for c in run.cycles], warmup, onramps),
            arterial_queue_m([c.intersections for c in run.cycles], warmup))


def plot_run(run: BagRun, out: Path) -> list[Path]:
    """PNG plots of the recorded run in ``out``: densities, speed limits, ramp queues,
    signal cycles."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    out.mkdir(parents=True, exist_ok=True)
    cycles = [c for c in run.cycles if c.sections]
    t_min = [c.time_s / 60 for c in cycles]
    written = []

    def figure(name: str, ylabel: str, series: dict, title: str) -> None:
        fig, ax = plt.subplots(figsize=(8, 4))
        for label, ys in series.items():
            ax.plot(t_min[:len(ys)], ys, label=label)
        ax.set_xlabel('simulation time (min)')
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        if series:
            ax.legend(fontsize=7, ncol=2)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        path = out / f'{name}.png'
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    idx = [s.index for s in run.sections]
    by = [{r.index: r for r in c.sections} for c in cycles]
    figure('density', 'density (veh/km)',
           {f'section {i}': [b[i].density_veh_km for b in by] for i in idx},
           'Section densities')
    # one panel per section: equal limits would hide each other on one axis
    fig, axes = plt.subplots(len(idx), 1, figsize=(8, 1.2 + 0.9 * len(idx)), sharex=True,
                             squeeze=False)
    for ax, i in zip(axes[:, 0], idx):
        ax.step(t_min, [b[i].speed_limit_kmh for b in by], where='post')
        ax.set_ylabel(f'sec. {i}', fontsize=8)
        ax.set_ylim(50, 110)
        ax.grid(alpha=0.3)
    axes[0, 0].set_title('Speed limits in force (km/h)')
    axes[-1, 0].set_xlabel('simulation time (min)')
    fig.tight_layout()
    path = out / 'speed_limit.png'
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)
    figure('onramp_queue', 'on-ramp queue (m)',
           {f'on-ramp {s.index}': [b[s.index].onramp_queue_m for b in by]
            for s in run.sections if s.has_onramp}, 'On-ramp queues')
    plans = [c for c in run.cycles if c.signals]
    if plans:
        fig, ax = plt.subplots(figsize=(8, 4))
        for k in sorted({st.index for c in plans for st in c.signals}):
            points = [(c.time_s / 60, st.plan.cycle_s) for c in plans for st in c.signals
                      if st.index == k]
            ax.step(*zip(*points), where='post', label=f'intersection {k}')
        ax.set_xlabel('simulation time (min)')
        ax.set_ylabel('cycle length (s)')
        ax.set_title('Signal plans in force')
        ax.legend(fontsize=7, ncol=2)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        path = out / 'signal_plans.png'
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    field = speed_field_of(run)
    if field is not None:
        sc = run.scenario
        incident = (sc.incident[0] / 60, sc.incident[1] / 60) \
            if sc is not None and sc.incident else None
        written.append(plot_time_space(
            field, out / 'time_space.png', f'{run.path.name}: mean speed per edge',
            incident_min=incident, demand_end_min=sc.duration_s / 60 if sc else None))
    return written


def speed_field_of(run: BagRun) -> SpeedField | None:
    """The freeway's speed field from the bag's FREEWAY_SPEEDS rows (None without any);
    the ramps are not marked (the rows carry the edges only)."""
    if not run.speed_rows:
        return None
    bins = sorted({r['bin_start_s'] for r in run.speed_rows})
    edges = sorted({int(r['edge']) for r in run.speed_rows})
    at = {(r['bin_start_s'], int(r['edge'])): r for r in run.speed_rows}
    first = {int(r['edge']): r for r in run.speed_rows}
    bin_s = bins[1] - bins[0] if len(bins) > 1 else 60.0
    speeds = tuple(tuple(at[(b, e)]['speed_kmh'] if (b, e) in at
                         and at[(b, e)]['speed_kmh'] >= 0 else math.nan for e in edges)
                   for b in bins)
    return SpeedField(tuple(f'edge {e}' for e in edges),
                      tuple(first[e]['start_m'] for e in edges),
                      tuple(first[e]['length_m'] for e in edges), bin_s, speeds)


def default_plot_folder(bag: Path) -> Path:
    """``<bag>_plots`` beside the bag folder, also when ``bag`` names a storage file inside it
    (``run/run_0.mcap`` gives ``run_plots``, not a folder inside the bag)."""
    bag = Path(bag)
    if bag.is_file() and (bag.parent / 'metadata.yaml').is_file():
        bag = bag.parent
    return bag.with_name(bag.name + '_plots')


@stops_on_ctrl_c('analyse_bag')
def analyse_main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog='analyse_bag', description="Offline analysis of a recorded run: the paper's "
        'metrics, and PNG plots over time with the time-space diagram of the freeway.')
    p.add_argument('bag', type=Path)
    p.add_argument('--out', type=Path, help='folder for the PNG plots (default: '
                                            '<bag>_plots beside the bag folder)')
    args = p.parse_args(argv)
    out = args.out or default_plot_folder(args.bag)
    try:
        run = read_bag(args.bag)
    except BagError as exc:
        error('analyse_bag', str(exc))
        return 2
    try:
        make_folder(out, f'--out {out}: the folder')
    except ConfigError as exc:
        error('analyse_bag', str(exc))
        return 2
    sc = run.scenario
    states = sum(1 for c in run.cycles if c.sections)
    print(f'{run.path}: {states} control cycles, {len(run.sections)} sections'
          + (f', seed {sc.seed}, {sc.duration_s / 60:g} min, warm-up {sc.warmup_s / 60:g} min'
             if sc else ''))
    if run.unread:   # what was read is analysed below, and the exit status says so
        warning('analyse_bag', f'{run.damage()}; what follows is of what was read')
    for line in run.assumed():
        warning('analyse_bag', line)
    if run.bad_messages:
        print(f'messages that did not decode: {dict(run.bad_messages)}')
    if run.filled_plans:
        print(f'{run.filled_plans} cycle(s) without a recorded signal plan: the plan in force '
              'was filled in')
    w_o, w_a = queue_check(run)
    m = run.metrics
    if m is None:
        print('no /ftc/metrics in the bag (the run did not finish?): T_t, stops and E are '
              'unknown')
    else:
        print('| T_t (min) | stops | E (g/veh/km) | w_o (m) | w_a (m) | N_v | fail-safe '
              'cycles | rejected commands |')
        print('|---:|---:|---:|---:|---:|---:|---:|---:|')
        print(f"| {m['travel_time_min']:.2f} | {m['stops']:.2f} | {m['co2_g_veh_km']:.1f} | "
              f"{m['onramp_queue_m']:.1f} | {m['arterial_queue_m']:.1f} | {m['trips']:.0f} | "
              f"{m['failsafe_cycles']:.0f} | {m['rejected_commands']:.0f} |")
    print(f'recomputed from the recorded state: w_o {w_o:.1f} m, w_a {w_a:.1f} m')
    for path in plot_run(run, out):
        print(f'wrote {path}')
    return 1 if run.unread else 0
