"""Benchmark (not a test): how the wall time grows with the corridor's length.

Builds corridors of 6 (the shipped one), 12 and 24 sections from the shipped
``config/networks.yaml`` and ``config/demand.yaml``, by repeating the corridor's sections
1-5 (interchange, on-ramp, intersection) and ending with its section 6 (no on-ramp) and its
last intersection; the demand rows are copied the same way, so every section sees the
shipped demand of the section it copies.  Each corridor runs the same scenario (default
``moderate``, no control, the traffic-responsive signal plans) for the same simulated
demand, one after the other in this process (with ``--rounds N`` N times each, the order
reversed every other round), and the script prints the wall time per simulated
section-hour, and its ratio to the 6-section corridor's.  A run goes on after its
demand until the window's vehicles have left (the scenario's cool-down), so the simulated
time, which the section-hours count, is the run's own end.

    .venv/bin/python benchmarks/bench_corridor_length.py                    # 6, 12, 24
    .venv/bin/python benchmarks/bench_corridor_length.py --rounds 2         # twice each
    .venv/bin/python benchmarks/bench_corridor_length.py --sections 6 12 --duration 900

The network build (netconvert, cached) is not timed; the time is the run's, from starting
SUMO to its metrics.  The core must be free for the figures to mean anything.
"""
from __future__ import annotations

import argparse
import copy
import dataclasses
from pathlib import Path
import sys
import tempfile
import time

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ftc_contracts.config import config_path  # noqa: E402
from ftc_contracts.control import NoControl  # noqa: E402
from sim_ros.demand import load_demand_table  # noqa: E402
from sim_ros.network import load_network  # noqa: E402
from sim_ros.runner import RunSetup, run  # noqa: E402
from sim_ros.scenario import load_scenarios, realise  # noqa: E402
from wall_split import add_rounds_argument, alternating  # noqa: E402

#: The shipped corridor's sections that repeat (1-5, each with an on-ramp); its section 6
#: (no on-ramp) and intersection 7 close every corridor.
REPEATED = 5


def source_index(i: int, n: int) -> int:
    """The shipped corridor section (1..6) that section ``i`` (1..n) of an n-section
    corridor copies; intersection n + 1 copies the shipped intersection 7."""
    if i == n + 1:
        return 7
    if i == n:
        return 6
    return (i - 1) % REPEATED + 1


def corridor_files(n: int, folder: Path) -> tuple[Path, Path, str]:
    """Write the networks.yaml and demand.yaml of an ``n``-section corridor into ``folder``;
    (networks file, demand file, network name)."""
    nets = yaml.safe_load(config_path('networks.yaml').read_text())
    base = nets['networks']['corridor']
    net = copy.deepcopy(base)
    net['description'] = f'{n}-section copy of the corridor (bench_corridor_length)'
    net['sections'] = [base['sections'][source_index(i, n) - 1] for i in range(1, n + 1)]
    spacing = base['intersection_spacing_m']
    net['intersection_spacing_m'] = [spacing[source_index(i, n) - 1] for i in range(1, n + 1)]
    name = f'corridor_{n}'
    networks = folder / 'networks.yaml'
    networks.write_text(yaml.safe_dump({'networks': {name: net}}, sort_keys=False))

    demand = yaml.safe_load(config_path('demand.yaml').read_text())
    fw = demand['freeway']
    fw['offramp_mean_veh_h'] = [fw['offramp_mean_veh_h'][source_index(i, n) - 1]
                                for i in range(1, n + 1)]
    terminals = {t['intersection']: t for t in demand['ramp_terminal']}
    demand['ramp_terminal'] = [dict(terminals[source_index(i, n)], intersection=i)
                               for i in range(1, n + 1)]
    rows = {r['intersection']: r for r in demand['intersections']}
    demand['intersections'] = [dict(rows[source_index(k, n)], intersection=k)
                               for k in range(1, n + 2)]
    demand_file = folder / 'demand.yaml'
    demand_file.write_text(yaml.safe_dump(demand, sort_keys=False))
    return networks, demand_file, name


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--sections', type=int, nargs='+', default=[6, 12, 24])
    p.add_argument('--scenario', default='moderate')
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--duration', type=float, default=1800.0, help='simulated s per run')
    p.add_argument('--warmup', type=float, default=300.0, help='warm-up s per run')
    add_rounds_argument(p, 'runs per corridor (in the order of --sections first)')
    args = p.parse_args(argv)
    if any(n < 2 for n in args.sections):
        p.error('--sections: a corridor needs at least 2 sections')
    if len(set(args.sections)) != len(args.sections):
        p.error(f'--sections: each corridor once, got {args.sections} (use --rounds to repeat)')
    book = load_scenarios()
    scenario = dataclasses.replace(book.get(args.scenario), duration_s=args.duration,
                                   warmup_s=args.warmup)
    plan = realise(scenario, args.seed)
    print(f'scenario {args.scenario}, seed {args.seed}, {args.duration:.0f} simulated s '
          f'({args.warmup:.0f} s warm-up), no control', flush=True)
    rows = []
    with tempfile.TemporaryDirectory(prefix='bench-corridor-') as tmp:
        corridors = {}
        for n in args.sections:
            folder = Path(tmp) / str(n)
            folder.mkdir()
            networks, demand_file, name = corridor_files(n, folder)
            corridors[n] = load_network(name, path=networks), load_demand_table(demand_file)
        walls = {n: [] for n in args.sections}
        results = {}
        for r, n in alternating(args.sections, args.rounds):
            net, table = corridors[n]
            t0 = time.perf_counter()
            results[n] = run(RunSetup(plan, book, net=net, demand=table), NoControl())
            walls[n].append(time.perf_counter() - t0)
            print(f'  round {r}, {n} sections: {walls[n][-1]:.1f} s wall', flush=True)
        for n in args.sections:
            net, result, wall = corridors[n][0], results[n], sum(walls[n])
            km = sum(s.length_m for s in net.layout.sections) / 1000.0
            per = wall / (args.rounds * n * result.end_s / 3600.0)
            rows.append((n, km, wall, result.end_s / 60.0, per, result.peak_vehicles,
                         result.metrics.travel_time_min))
    base = rows[0][4]
    print(f'\nWall times summed over {args.rounds} round(s):')
    print('\n| sections | section km | wall (s) | simulated (min) | '
          f'wall per simulated section-hour (s) | ratio to {rows[0][0]} | peak vehicles | '
          'T_t (min) |')
    print('|---:|---:|---:|---:|---:|---:|---:|---:|')
    for n, km, wall, minutes, per, peak, tt in rows:
        print(f'| {n} | {km:.1f} | {wall:.1f} | {minutes:.1f} | {per:.1f} | {per / base:.2f} | '
              f'{peak} | {tt:.2f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
