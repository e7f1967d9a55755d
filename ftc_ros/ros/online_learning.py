"""The paper's online loop: deploy through ROS, record, learn from the bags, repeat.

    online_learning --out runs/online [--scenario moderate ...] [--seed 1]
                    [--max-iterations 10] [--workers 2] [--backend ray [--address A]]

Iteration i runs every scenario through the ROS nodes (:func:`ftc_ros.ros.bringup.bring_up`,
the agent on table i, exploring unless ``--greedy``), records each run to a bag and learns
table i + 1 from the bags (:func:`ftc_ros.ros.bags.learn_from_bags`), until the mean T_t,
w_o and w_a change by less than ``--tolerance`` over three iterations or
``--max-iterations``.  Everything is kept under ``OUT/iter_<i>/``; an interrupted loop
resumes.  An iteration's runs go to ``--workers`` local processes, or with ``--backend ray``
to Ray tasks (each run its own ROS domain and a fresh worker process; the nodes, the bags
and ``OUT`` must then be on the machine or a shared file system every Ray node sees,
docs/SCALE_OUT.md).  Units: T_t in min, queues in m.  See docs/AGENT.md ("The paper's
online loop").
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import hashlib
import json
import os
from pathlib import Path
import shutil
import sys

from ftc_contracts.config import ConfigError
from ftc_contracts.console import error
from ftc_contracts.files import hold_file, make_folder, write_text_atomic
from ftc_contracts.processes import spawn_pool, stops_on_ctrl_c
from ftc_ros import backends
from ftc_ros.agent.config import load_agent_config
from ftc_ros.agent.qtable_io import QTableError, load_qtable
from ftc_ros.ros.bags import learn_from_bags
from ftc_ros.registry import add_config_arguments, with_configs
from ftc_ros.ros.bringup import BringupOptions, bring_up
from sim_ros.scenario import PAPER_SCENARIOS, load_scenarios
from sim_ros.sumo_seam import seed_problem

WATCHED = ('travel_time_min', 'onramp_queue_m', 'arterial_queue_m')


def _run_one(job: tuple) -> dict:
    (scenario, seed, table, bag, logs, domain, explore, exploration_seed, scenarios_file,
     agent_config, feedback_config) = job
    if domain is None:   # bring-up takes a domain no other run on the machine holds
        os.environ.pop('ROS_DOMAIN_ID', None)
    else:
        os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if bag.exists():  # a half-written bag of an interrupted run
        shutil.rmtree(bag)
    out = bring_up(scenario, seed, BringupOptions(record=bag, table=table, log_dir=logs,
                                                  explore=explore,
                                                  exploration_seed=exploration_seed,
                                                  scenarios_file=scenarios_file,
                                                  agent_config=agent_config,
                                                  feedback_config=feedback_config))
    return {k: out[k] for k in ('scenario', 'seed', *WATCHED, 'stops', 'co2_g_veh_km',
                                'trips', 'failsafe_cycles', 'rejected_commands')}


#: The highest ROS domain id whose DDS ports exist on Linux (docs.ros.org, "The ROS_DOMAIN_ID").
MAX_DOMAIN_ID = 232


def relative_change(a: float, b: float) -> float:
    """|b - a| / |a| (0 when both are 0)."""
    if a == b:
        return 0.0
    return abs(b - a) / abs(a) if a else float('inf')


def converged(history: Sequence[dict], tolerance: float, pairs: int = 2) -> bool:
    """True when each watched mean changed by < ``tolerance`` over the last ``pairs``
    iteration-to-iteration steps (3 consecutive iterations for pairs = 2)."""
    if len(history) < pairs + 1:
        return False
    tail = history[-(pairs + 1):]
    return all(relative_change(a[k], b[k]) < tolerance
               for a, b in zip(tail, tail[1:]) for k in WATCHED)


def iterate(out: Path, scenarios: Sequence[str], seed: int, table: Path | None,
            max_iterations: int, tolerance: float, workers: int, base_domain: int | None,
            explore: bool = True, backend: backends.Backend | None = None,
            scenarios_file: Path | None = None, agent_config: Path | None = None,
            feedback_config: Path | None = None) -> dict:
    """Run the loop (see the module docstring); returns the report.  ``backend``: where an
    iteration's runs go (None: local processes); ``scenarios_file``, ``agent_config`` and
    ``feedback_config``: config files other than the shipped ones (a corridor of one's own),
    for the runs and the learning."""
    start = Path(table) if table is not None \
        else load_agent_config(agent_config).resolved_table_path()
    try:   # the user's table, by its own name, before anything is copied
        load_qtable(start)
    except (QTableError, FileNotFoundError) as exc:
        raise ConfigError(f'--table {exc}') from None
    # two loops on one folder would share its bags, logs and tables
    make_folder(out, f'--out {out}')
    with hold_file(out / 'report.json', '--out', 'another online_learning'):
        return _iterate(out, scenarios, seed, table, start, max_iterations, tolerance, workers,
                        base_domain, explore, backend,
                        (scenarios_file, agent_config, feedback_config))


def _iterate(out: Path, scenarios: Sequence[str], seed: int, table: Path | None, start: Path,
             max_iterations: int, tolerance: float, workers: int, base_domain: int | None,
             explore: bool, backend: backends.Backend | None,
             configs: tuple = (None, None, None)) -> dict:
    current = out / 'iter_0' / 'table.npz'
    configs = tuple(None if c is None else Path(c).resolve() for c in configs)
    scenarios_file, agent_config, feedback_config = configs
    held = out / 'inputs.json'     # a loop resumes on the config files it started with
    inputs = {flag: 'shipped' if c is None else hashlib.sha256(c.read_bytes()).hexdigest()
              for flag, c in zip(('--scenarios-file', '--agent-config', '--feedback-config'),
                                 configs)}
    if held.exists():
        before = json.loads(held.read_text())
        changed = [flag for flag in inputs if before.get(flag) != inputs[flag]]
        if changed:
            raise ConfigError(f'--out {out}: its loop ran on another {", ".join(changed)}; '
                              'give the same to resume it, or another --out')
    write_text_atomic(held, json.dumps(inputs, indent=1))
    if current.exists():
        if table is not None and current.read_bytes() != start.read_bytes():
            raise ConfigError(f'--out {out}: its loop started from another table ({current}); '
                              'give the same --table to resume it, or another --out')
    else:
        make_folder(current.parent, f'--out {out}')
        shutil.copyfile(start, current)
    history: list[dict] = []
    for i in range(max_iterations):
        folder = out / f'iter_{i}'
        done = folder / 'runs.json'
        if done.exists():
            runs = json.loads(done.read_text())
        else:
            jobs = [(sc, seed, folder / 'table.npz', folder / f'bag_{sc}', folder / f'log_{sc}',
                     None if base_domain is None else base_domain + j, explore, 1000 * i + j,
                     scenarios_file, agent_config, feedback_config)
                    for j, sc in enumerate(scenarios)]
            if backend is not None and backend.is_ray:
                with backends.ray_tasks(backend, workers, fresh_process=True) as remote:
                    runs = remote.map(_run_one, jobs)
            else:
                with spawn_pool(workers, lost=f'iteration {i}: a deployment worker died '
                                              '(killed, or a SUMO crash); the same command '
                                              'runs the iteration again') as pool:
                    runs = list(pool.map(_run_one, jobs))
            write_text_atomic(done, json.dumps(runs, indent=1))
        means = {k: sum(r[k] for r in runs) / len(runs) for k in WATCHED}
        history.append(dict(iteration=i, **means, runs=runs))
        print(f'iteration {i}: ' + ', '.join(f'{k} {v:.3f}' for k, v in means.items()),
              flush=True)
        if converged(history, tolerance):
            break
        nxt = out / f'iter_{i + 1}' / 'table.npz'
        if not nxt.exists():
            nxt.parent.mkdir(parents=True, exist_ok=True)
            learnt = learn_from_bags([folder / f'bag_{sc}' for sc in scenarios], nxt,
                                     folder / 'table.npz', agent_config)
            write_text_atomic(folder / 'learning.json', json.dumps(learnt, indent=1))
            if learnt['table_out'] is None:
                raise RuntimeError(f'iteration {i}: nothing learnt from the bags '
                                   f'({folder / "learning.json"})')
    report = dict(scenarios=list(scenarios), seed=seed, tolerance=tolerance, explore=explore,
                  converged=converged(history, tolerance), iterations=history)
    write_text_atomic(out / 'report.json', json.dumps(report, indent=1))
    return report


@stops_on_ctrl_c('online_learning', '; the finished iterations are kept, and the same command '
                                    'goes on from them')
def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog='online_learning', description=__doc__.splitlines()[0])
    p.add_argument('--out', type=Path, required=True, help='folder of the iterations')
    p.add_argument('--scenario', action='append', help='repeat; default: the paper\'s 4')
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--table', type=Path, help='starting table (default: the shipped one)')
    p.add_argument('--scenarios-file', type=Path, default=None,
                   help='a scenarios.yaml of your own (a corridor of your own: '
                        'docs/CORRIDOR.md); a loop resumes only on the one it started with')
    add_config_arguments(p, '; a loop resumes only on the one it started with')
    p.add_argument('--max-iterations', type=int, default=10)
    p.add_argument('--tolerance', type=float, default=0.01)
    p.add_argument('--workers', type=int, default=1)
    p.add_argument('--greedy', action='store_true', help='deploy without exploring')
    p.add_argument('--base-domain', type=int, default=None,
                   help='ROS domain of the first parallel run, the next ones after it '
                        '(default: each run the first domain that no other bring-up on the '
                        'machine holds, as bringup gives them)')
    backends.add_arguments(p)
    args = p.parse_args(argv)
    for flag, value in (('--workers', args.workers), ('--max-iterations', args.max_iterations)):
        if value < 1:   # before any folder is made
            p.error(f'{flag} must be >= 1, got {value}')
    if not args.tolerance > 0:
        p.error(f'--tolerance must be > 0, got {args.tolerance}')
    if seed_problem(args.seed):
        p.error(f'--seed {seed_problem(args.seed)}')
    scenarios = args.scenario or list(PAPER_SCENARIOS)
    twice = sorted({sc for sc in scenarios if scenarios.count(sc) > 1})
    if twice:   # each run of an iteration records its own bag_<scenario>
        p.error(f'--scenario {", ".join(twice)} given twice: each scenario is one run of an '
                'iteration, with its own bag')
    if args.base_domain is not None and not (
            0 <= args.base_domain and args.base_domain + len(scenarios) - 1 <= MAX_DOMAIN_ID):
        p.error(f'--base-domain: the runs take ROS domains {args.base_domain} to '
                f'{args.base_domain + len(scenarios) - 1}; they must lie in 0-{MAX_DOMAIN_ID}')
    try:
        backend = backends.from_arguments(args)
        book = load_scenarios(args.scenarios_file)
        book.check_names(scenarios, defaulted=not args.scenario)
        with_configs(args.agent_config, args.feedback_config)   # a malformed one: now
        report = iterate(args.out, scenarios, args.seed, args.table, args.max_iterations,
                         args.tolerance, args.workers, args.base_domain,
                         explore=not args.greedy, backend=backend,
                         scenarios_file=args.scenarios_file, agent_config=args.agent_config,
                         feedback_config=args.feedback_config)
    except (ConfigError, RuntimeError, FileNotFoundError) as exc:   # BackendError too
        error('online_learning', str(exc))
        return 2
    print('| iteration | T_t (min) | w_o (m) | w_a (m) |')
    print('|---:|---:|---:|---:|')
    for h in report['iterations']:
        print(f"| {h['iteration']} | {h['travel_time_min']:.3f} | {h['onramp_queue_m']:.1f} | "
              f"{h['arterial_queue_m']:.1f} |")
    print(f"{'converged' if report['converged'] else 'not converged'} after "
          f"{len(report['iterations'])} iteration(s) (tolerance {args.tolerance:.0%})")
    return 0


if __name__ == '__main__':
    sys.exit(main())
