"""Command line: run a scenario with a controller and print the paper's metrics.

    run_scenario --scenario high_incident --controller none --seed 1
    build_networks            # build (or check the cache of) every configured network
    build_networks --networks-file my_networks.yaml   # the networks of your own file
"""
from __future__ import annotations

import argparse
import hashlib
from pathlib import Path
import sys
import time

from ftc_contracts.config import ConfigError
from ftc_contracts.console import error, warning
from ftc_contracts.files import (JSON_FILE, check_output_file, json_text, make_folder,
                                 write_text_atomic)
from ftc_contracts.processes import stops_on_ctrl_c
from ftc_ros.registry import (CONFIGURED, CONTROLLERS, add_config_arguments, shipped_constants,
                             with_configs)

from .cycle_log import CycleLog
from .metrics import TOTAL_COLUMNS, format_table
from .network import NetworkBuildError, load_network, load_network_spec
from .network.spec import network_names
from .runner import RunHooks, RunSetup, run
from .scenario import load_scenarios, realise
from .sumo_seam import SimulationError, seed_problem
from .time_space import plot_time_space


def run_label(scenario: str, controller: str, *configs: Path | None) -> str:
    """``scenario_controller``, and for each file given (a scenarios file of one's own, an
    agent or feedback config) its name and the start of its sha256 (``A-1f2e3d4c``): the
    output files of runs on other corridors or configs never share a name."""
    parts = [scenario, controller]
    for path in configs:
        if path is not None:
            digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()[:8]
            parts.append(f'{Path(path).stem}-{digest}')
    return '_'.join(parts)


def _progress_bar(total: float, label: str):
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return None, None
    bar = tqdm(total=int(total), unit='sim-s', desc=label, leave=False, file=sys.stderr,
               disable=not sys.stderr.isatty())
    state = {'t': 0}

    def update(t: float, _total: float) -> None:
        bar.update(int(t) - state['t'])
        state['t'] = int(t)
    return bar, update


@stops_on_ctrl_c('run_scenario')
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog='run_scenario', description=__doc__.splitlines()[0])
    p.add_argument('--scenario', default='high_incident',
                   help='scenario name from scenarios.yaml (default: high_incident)')
    p.add_argument('--controller', default='none', help='freeway controller (default: none)')
    p.add_argument('--seed', type=int, action='append',
                   help='seed (repeat for several runs; default 1)')
    p.add_argument('--scenarios-file', type=Path,
                   help='a scenarios.yaml of your own (with its networks_file: a corridor of '
                        'your own; docs/CORRIDOR.md)')
    p.add_argument('--json', type=Path, help='also write the metrics to this JSON file')
    add_config_arguments(p)
    p.add_argument('--time-space', type=Path, metavar='DIR',
                   help='write the time-space diagram of each run (PNG) into DIR')
    p.add_argument('--cycle-log', type=Path, metavar='DIR',
                   help="write each run's control cycles (the sections' densities and "
                        "closed lanes, the controller's commands) as CSV into DIR")
    p.add_argument('--sumo-log', type=Path, metavar='DIR',
                   help="write SUMO's messages of each run, warnings included (teleports and "
                        "their reasons, collisions, emergency braking), into DIR")
    args = p.parse_args(argv)
    for s in args.seed or []:
        if seed_problem(s):
            p.error(f'--seed {seed_problem(s)}')
    try:
        book = load_scenarios(args.scenarios_file)
        scenario = book.get(args.scenario)
        if args.controller not in CONTROLLERS:
            raise ConfigError(f'--controller: unknown controller {args.controller!r}; '
                              f'known: {", ".join(CONTROLLERS)}')
        for flag, value in (('--agent-config', args.agent_config),
                            ('--feedback-config', args.feedback_config)):
            if value is not None and args.controller not in CONFIGURED:
                raise ConfigError(f'{flag} applies to {", ".join(CONFIGURED)}, not to '
                                  f'--controller {args.controller}')
        try:
            controllers = with_configs(args.agent_config, args.feedback_config)
            controller = controllers[args.controller]()
        except (ValueError, FileNotFoundError) as exc:  # a missing or mismatched Q-table
            raise ConfigError(f'--controller {args.controller}: {exc}') from exc
        # before any run, so that no run's output is lost to a missing folder
        if args.json:
            check_output_file(args.json, f'--json {args.json}', JSON_FILE)
        for folder in [d for d in (args.time_space, args.cycle_log, args.sumo_log)
                       if d is not None]:
            make_folder(folder, f'{folder}: the output folder')
        net = load_network(scenario.network, path=book.networks_file)
        said = shipped_constants(book.networks_file, [args.controller], args.agent_config,
                                 args.feedback_config)
        if said:
            warning('run_scenario', said)
        label = run_label(scenario.name, args.controller, args.scenarios_file,
                          args.agent_config, args.feedback_config)
        rows, out = [], []
        for seed in args.seed or [1]:
            plan = realise(scenario, seed)
            bar, update = _progress_bar(scenario.duration_s, f'{scenario.name} seed {seed}')
            t0 = time.perf_counter()
            log = None
            if args.sumo_log is not None:
                log = args.sumo_log / f'sumo_{label}_s{seed}.log'
            cycles = CycleLog() if args.cycle_log is not None else None
            result = run(RunSetup(plan, book, net=net, sumo_log_file=log), controller,
                         RunHooks(progress=update,
                                  on_commands=cycles.record if cycles else None))
            wall = time.perf_counter() - t0
            if bar is not None:
                bar.close()
            rows.append((f'{args.controller} / seed {seed}', result.metrics))
            out.append({'scenario': scenario.name, 'controller': args.controller,
                        'seed': seed, 'demand_factor': plan.demand_factor,
                        'incident': plan.incident is not None, 'wall_s': round(wall, 1),
                        'peak_vehicles': result.peak_vehicles,
                        'pending_at_end': result.pending_at_end,
                        'end_s': result.end_s,
                        **{k: v for k, v in result.metrics.as_dict().items()
                           if k != 'density_series'}})
            print(f'# {scenario.name}, seed {seed}: {wall:.1f} s wall, run ended at '
                  f'{result.end_s / 60:.1f} min, peak {result.peak_vehicles} vehicles, '
                  f'{result.pending_at_end} waiting to enter at the end', file=sys.stderr)
            if cycles is not None:
                csv_path = cycles.write_csv(
                    args.cycle_log / f'cycles_{label}_s{seed}.csv')
                print(f'# control cycles: {csv_path}', file=sys.stderr)
            if args.time_space is not None:
                png = plot_time_space(
                    result.speed_field,
                    args.time_space / f'time_space_{label}_s{seed}.png',
                    f'{scenario.name}, {args.controller}, seed {seed}',
                    incident_min=(plan.incident.start_s / 60, plan.incident.end_s / 60)
                    if plan.incident else None, demand_end_min=scenario.duration_s / 60)
                print(f'# time-space diagram: {png}', file=sys.stderr)
        print(f'Scenario {scenario.name}: {scenario.description}')
        print(format_table(rows))
        print()
        print('Every vehicle of the window counted (TTS and delay; a vehicle unfinished at the '
              "end, in the network or waiting to enter, until the run's end):")
        print(format_table(rows, TOTAL_COLUMNS))
        if args.json:
            try:
                write_text_atomic(args.json, json_text(out))
            except OSError as exc:     # the tables above are printed
                error('run_scenario', f'--json {args.json}: {exc}')
                return 1
        return 0
    except (ConfigError, NetworkBuildError, SimulationError) as exc:
        error('run_scenario', str(exc))
        return 2


@stops_on_ctrl_c('build_networks')
def build_networks_main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog='build_networks',
                                description='Build every configured SUMO network (cached).')
    p.add_argument('names', nargs='*',
                   help='the networks to build (default: every network of the file)')
    p.add_argument('--networks-file', type=Path, default=None, metavar='FILE',
                   help='a networks file of your own (the format of config/networks.yaml; '
                        'default: the shipped one)')
    args = p.parse_args(argv)
    try:
        for name in args.names or network_names(args.networks_file):
            built = load_network(name, path=args.networks_file)
            spec = load_network_spec(name, args.networks_file)
            print(f'{name}: {built.net_file} ({len(spec.sections)} sections, '
                  f'{spec.n_intersections} intersections)')
        return 0
    except (ConfigError, NetworkBuildError) as exc:
        error('build_networks', str(exc))
        return 2


if __name__ == '__main__':
    sys.exit(main())
