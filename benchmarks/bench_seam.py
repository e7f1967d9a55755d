"""Benchmark: simulated seconds per wall second of the corridor, our seam vs plain ``sumo``.

For each scenario the same network, routes, detectors and signal programs are run twice,
side by side in this one process run:

1. the plain ``sumo`` binary on the files (the incident as the same stopped vehicles and a
   variable speed sign for the rubbernecking, written as XML);
2. the project's in-process run (libsumo through ``sim_ros.sumo_seam``, readings every
   control cycle, the metrics, no control), with the same fixed signal plans (the signal
   planner is switched off for the comparison).

The ratio wall(seam) / wall(plain) is the cost of the seam; the target is <= 1.10.  The
plain binary computes no metric that way, so each scenario also runs it a second time with
what it needs to give the paper's metrics itself, ``--tripinfo-output`` with the HBEFA4
emissions device on every vehicle (T_t, stops and E are read from that file), and prints
the seam's ratio to that run as well.

The plain binary has no drivers' queue memory (``vehicle.queue_memory``, a seam feature),
so the compared seam run switches it off too; a fourth run, the seam with the shipped
memory, gives what the memory costs on top (its traffic differs, so that ratio holds the
memory's bookkeeping and SUMO stepping a different, more congested network).

With ``--rounds N`` each scenario's four runs are made N times, their order reversed every
other round, and the ratios are those of the summed times.

    .venv/bin/python benchmarks/bench_seam.py [--scenarios moderate high ...] [--seed 1] \
        [--rounds 2]
"""
from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time

from ftc_contracts.control import NoControl
from sim_ros.metrics import format_table
from sim_ros.network import load_network
from sim_ros.runner import RunSetup, prepare_run, run
from sim_ros.scenario import load_scenarios, realise
from sim_ros.sumo_seam import INCIDENT_ROUTE, incident_blockers
from wall_split import add_rounds_argument, alternating  # this folder, the script's


def incident_xml(net, book, plan) -> tuple[str, str]:
    """The seam's incident as plain SUMO XML: (stopped vehicles, rubbernecking sign)."""
    lay = net.layout
    inc = plan.incident
    edge, lane = lay.sections[lay.incident_section - 1].incident_edge, lay.incident_lane
    route, blockers = incident_blockers(lay, net.spec.incident.length_m)
    lines = ['<routes>', f'  <route id="{INCIDENT_ROUTE}" edges="{" ".join(route)}"/>']
    for vid, pos in blockers:
        lines.append(f'  <vehicle id="{vid}" type="car" route="{INCIDENT_ROUTE}" '
                     f'depart="{inc.start_s}" departLane="{lane}" departPos="{pos:.1f}" '
                     f'departSpeed="0"><stop lane="{edge}_{lane}" endPos="{pos:.1f}" '
                     f'until="{inc.end_s}"/></vehicle>')
    lines.append('</routes>')
    vehicles = '\n'.join(lines) + '\n'
    lines = ['<additional>']
    v = book.settings.incident_model.rubbernecking_speed_kmh / 3.6
    lanes = ' '.join(f'{edge}_{ln}' for ln in range(net.spec.freeway.lanes) if ln != lane)
    lines.append(f'  <variableSpeedSign id="rubberneck" lanes="{lanes}">')
    lines.append(f'    <step time="{inc.start_s}" speed="{v:.3f}"/>')
    lines.append(f'    <step time="{inc.end_s}" speed="-1"/>')
    lines.append('  </variableSpeedSign>')
    lines.append('</additional>')
    return vehicles, '\n'.join(lines) + '\n'


def plain_run(plan, book, net, end_s: float, metrics_output: bool = False) -> float:
    """Wall s of the plain binary on the run's files up to ``end_s`` (simulated s, where the
    seam's run ended); ``metrics_output`` adds the tripinfo file with the emissions device
    (what plain SUMO needs to give T_t, stops and E)."""
    run_dir = Path(tempfile.mkdtemp(prefix='ftc-bench-'))
    t0 = time.perf_counter()  # like the seam run, this includes writing the run's files
    try:
        sim = prepare_run(RunSetup(plan, book, net=net, tripinfo_file=run_dir / 'tripinfo.xml'
                                   if metrics_output else None), run_dir)
        cmd = sim.command('sumo') + ['--end', f'{end_s:g}']
        if plan.incident is not None:
            vehicles, sign = incident_xml(net, book, plan)
            (run_dir / 'incident.rou.xml').write_text(vehicles)
            (run_dir / 'incident.add.xml').write_text(sign)
            cmd[cmd.index('-r') + 1] += ',' + str(run_dir / 'incident.rou.xml')
            cmd[cmd.index('-a') + 1] += ',' + str(run_dir / 'incident.add.xml')
        subprocess.run(cmd, check=True, capture_output=True)
        return time.perf_counter() - t0
    finally:
        shutil.rmtree(run_dir, ignore_errors=True)


def comparison_books():
    """(the shipped scenarios with fixed signal plans, the same without the drivers' queue
    memory): what the seam runs to compare with the plain binary."""
    shipped = load_scenarios()
    # The plain binary runs the default fixed signal plans from the additional file, so the
    # seam runs them too: the signal planner would change the programs, and so the traffic.
    shipped = dataclasses.replace(shipped, settings=dataclasses.replace(
        shipped.settings, signal_control='fixed'))
    # ... and it has plain Krauss drivers, without the seam's queue memory.
    book = dataclasses.replace(shipped, settings=dataclasses.replace(
        shipped.settings, vehicle=dataclasses.replace(shipped.settings.vehicle,
                                                      queue_memory=None)))
    return shipped, book


PASSES = ('seam', 'plain', 'plain_metrics', 'seam_memory')


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scenarios', nargs='+',
                   default=['moderate', 'moderate_incident', 'high', 'high_incident'])
    p.add_argument('--seed', type=int, default=1)
    add_rounds_argument(p, 'runs of each kind per scenario (the seam first)')
    args = p.parse_args(argv)
    shipped, book = comparison_books()
    memory = shipped.settings.vehicle.queue_memory is not None
    passes = PASSES if memory else PASSES[:-1]
    rows, lines = [], []
    for name in args.scenarios:
        sc = book.get(name)
        plan = realise(sc, args.seed)
        net = load_network(sc.network)
        walls = {kind: [] for kind in passes}
        result = None
        for r, kind in alternating(passes, args.rounds):
            # The seam's run goes on after the demand until the window's vehicles have
            # left; the plain binary simulates the same span (the seam runs first in round
            # 1, and its run is the same in every round).
            t0 = time.perf_counter()
            if kind == 'seam':
                result = run(RunSetup(plan, book, net=net), NoControl())
            elif kind == 'seam_memory':
                mem_result = run(RunSetup(plan, shipped, net=net), NoControl())
            else:
                plain_run(plan, book, net, result.end_s, metrics_output=kind == 'plain_metrics')
            walls[kind].append(time.perf_counter() - t0)
            print(f'{name}, round {r}: {kind} {walls[kind][-1]:.1f} s', flush=True)
        seam, plain, with_metrics = (sum(walls[k]) for k in PASSES[:3])
        rows.append((f'{name} / none / seed {args.seed}', result.metrics))
        remembering, with_memory = '-', '-'
        if memory:
            wall = sum(walls['seam_memory'])
            remembering, with_memory = f'{wall:.1f}', f'{wall / seam:.2f}'
            rows.append((f'{name} / none / seed {args.seed} / queue memory', mem_result.metrics))
        lines.append(f'| {name} | {plain:.1f} | {with_metrics:.1f} | {seam:.1f} | '
                     f'{seam / plain:.2f} | {seam / with_metrics:.2f} | '
                     f'{result.end_s / 60:.1f} | {args.rounds * result.end_s / seam:.0f} | '
                     f'{result.peak_vehicles} | {remembering} | {with_memory} |')
    print(f'\nWall times summed over {args.rounds} round(s):\n')
    print('| scenario | plain sumo wall (s) | plain + tripinfo/emissions wall (s) | '
          'seam wall (s) | ratio to plain | ratio to plain + tripinfo | '
          'simulated (min) | sim-s per wall-s (seam) | peak vehicles | seam + queue memory wall (s) | '
          'memory ratio |')
    print('|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|')
    print('\n'.join(lines))
    print('\nMetrics of the seam runs (no control):\n')
    print(format_table(rows))
    return 0


if __name__ == '__main__':
    sys.exit(main())
