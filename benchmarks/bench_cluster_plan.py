"""Benchmark (not a test): the learner's costs, and the cluster plan they and the runs give.

Training runs episodes in parallel on a table frozen per batch and applies their transitions
in one learner, in episode order (``ftc_ros/training/loop.py``).  However many cores run
episodes, every transition passes through that one learner, and every task carries a copy
of the table.  This measures, on tables of the shipped table's states and on larger ones
drawn over the same state space:

- the learner's update rate (``QAgent.apply_transitions``, transitions/s);
- the per-batch learner work: the frozen copy, the convergence report, saving the table;
- what goes over the wire: the pickled size of a task's table and of an episode's
  transitions, and the time to serialise the table;
- what a fresh worker pays once: building the networks into an empty cache (netconvert).

It prints them, and the number of cores at which the learner would be busy all the time,
given an episode's CPU cost (``--episode-cpu-s``, the single-section episode by default)
and its transitions (``--transitions``).  Training parallelises over the episodes of one
batch only (``batch_episodes`` of ``config/agent.yaml``), so the training plan (the wall time
of ``--budget-episodes`` episodes on 16, 64 and 256 cores) is given with the shipped batch
and with a batch as large as the cluster.

On Ray the trainers put a batch's frozen table into the object store once
(``ray.put``, ``RayTasks.map(..., shared='table')``) rather than inside every task's
arguments; ``--ray-batch B`` measures both ways on a local Ray instance (``--ray-cpus``):
the wall time of a batch of B tasks that only read the table, at the plan's table size.
The plan gives both (``--save-every``: the table saved every so many batches).

With ``--records`` (an evaluation's ``runs.json``, or a run cache's folder; repeat it for
several) it also prints the plan of the evaluation on 16, 64 and 256 cores: the runs are
independent, so the wall time is the greedy schedule of the measured run times (longest
first) over the cores, plus a network build per node.  One record counts per scenario,
controller and seed (a folder may hold variants of a run), within ``--seeds`` if given.

    .venv/bin/python benchmarks/bench_cluster_plan.py [--states 933 9076 30000] \
        [--network single_section --network corridor] [--records evaluation/runs.json] \
        [--seeds 1-10] [--ray-batch 16 --ray-cpus 2] [--save-every 1]
"""
from __future__ import annotations

import argparse
import dataclasses
import heapq
import io
import json
from pathlib import Path
import pickle
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ftc_eval.cli import parse_seeds  # noqa: E402
from ftc_ros.agent.config import load_agent_config  # noqa: E402
from ftc_ros.agent.mdp import N_ACTIONS  # noqa: E402
from ftc_ros.agent.qlearning import QAgent, QTable, Transition  # noqa: E402
from ftc_ros.agent.qtable_io import save_qtable  # noqa: E402
from sim_ros.network import load_network  # noqa: E402


def random_states(sizes: np.ndarray, n: int, rng: np.random.Generator) -> list[tuple]:
    """``n`` distinct state tuples drawn uniformly over bin sizes ``sizes``."""
    out: set[tuple] = set()
    while len(out) < n:
        out.update(tuple(int(v) for v in row)
                   for row in rng.integers(0, sizes, size=(n - len(out), len(sizes))))
    return list(out)


def transitions(states: list[tuple], n: int, rng: np.random.Generator) -> list[Transition]:
    """``n`` transitions between the given states, every action available."""
    avail = tuple(range(N_ACTIONS))
    i, j = rng.integers(len(states), size=n), rng.integers(len(states), size=n)
    return [Transition(states[a], int(rng.integers(N_ACTIONS)), float(rng.random()),
                       states[b], avail) for a, b in zip(i, j)]


def timed(fn, repeat: int = 3) -> float:
    """Best wall time of ``repeat`` calls, s."""
    best = float('inf')
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def schedule_s(durations: list[float], cores: int) -> float:
    """Wall time of independent runs of ``durations`` (s) on ``cores``, longest first."""
    free = [0.0] * cores
    for d in sorted(durations, reverse=True):
        heapq.heapreplace(free, free[0] + d)
    return max(free)


def read_records(path: Path) -> list[dict]:
    """The records of an evaluation's ``runs.json`` or of a run cache folder (a file each)."""
    if path.is_dir():
        return [json.loads(f.read_text()) for f in sorted(path.glob('*.json'))]
    return json.loads(path.read_text())


def evaluation_plan(records_paths: list[Path], build_s: float, seeds=None) -> None:
    """Print the evaluation's wall time on 16, 64 and 256 cores from its records: the
    full-length runs that finished, one per scenario, controller and seed (in ``seeds`` if
    given)."""
    runs = {}
    for path in records_paths:
        for r in read_records(path):
            if r.get('status') != 'ok' or r.get('duration_s') is not None:
                continue
            if seeds is not None and r['seed'] not in seeds:
                continue
            runs.setdefault((r['scenario'], r['controller'], r['seed']), r)
    walls = [float(r['wall_s']) for r in runs.values()]
    where = ', '.join(str(p) for p in records_paths)
    print(f'\n{len(walls)} runs of {where}: {sum(walls) / 3600:.2f} h of run time '
          f'(mean {np.mean(walls):.0f} s, longest {max(walls):.0f} s), as measured there')
    print('| cores | evaluation wall time (min) |\n|---:|---:|')
    for cores in (2, 16, 64, 256):
        print(f'| {cores} | {(schedule_s(walls, cores) + build_s) / 60:.1f} |')


def training_plan(args, cost: dict, n_states: int, shipped_batch: int) -> None:
    """Print the wall time of ``--budget-episodes`` training episodes on 16, 64 and 256
    cores: a batch runs its episodes in parallel (one round when batch = cores), then the
    learner applies their transitions, copies, reports and saves the table (every
    ``--save-every`` batches), and ships it: serialised and sent (at ``--bandwidth-mb-s``)
    with every task, or once per batch into the object store."""
    ship_once = cost['serialise_s'] + cost['task_mb'] / args.bandwidth_mb_s

    def batch_s(batch: int, cores: int, per_task: bool) -> float:
        rounds = -(-batch // cores)
        learner = (batch * args.transitions / cost['rate'] + cost['copy_report_s']
                   + cost['save_s'] / args.save_every
                   + (batch if per_task else 1) * ship_once)
        return rounds * args.episode_cpu_s + learner
    print(f'\n{args.budget_episodes:,} training episodes of {args.episode_cpu_s:.1f} CPU s, '
          f'a table of {n_states:,} states ({cost["task_mb"]:.1f} MB, serialised in '
          f'{cost["serialise_s"] * 1e3:.0f} ms, sent at {args.bandwidth_mb_s:.0f} MB/s), '
          f'saved every {args.save_every} batch(es):')
    print('| cores | batch_episodes | table shipped | learner share of a batch | '
          'wall time (h) |')
    print('|---:|---:|---|---:|---:|')
    for cores in (16, 64, 256):
        for batch in (shipped_batch, cores):
            for per_task in (True, False):
                t = batch_s(batch, cores, per_task)
                share = 1 - -(-batch // cores) * args.episode_cpu_s / t
                hours = args.budget_episodes / batch * t / 3600
                print(f'| {cores} | {batch} | {"with every task" if per_task else "once"} | '
                      f'{share:.0%} | {hours:,.1f} |')


@dataclasses.dataclass(frozen=True)
class _ReadTask:
    """A task that only reads its table (the shipping cost, without an episode)."""

    episode: int
    table: object = None


def _read_table(task: _ReadTask) -> int:
    return task.episode + len(task.table)


def ray_shipping(table, batch: int, cpus: int, repeat: int = 3) -> None:
    """Print the wall time of a batch of ``batch`` table-reading tasks on a local Ray
    instance of ``cpus`` CPUs, the table inside every task against put once."""
    from ftc_ros.backends import Backend, ray_tasks
    tasks = [_ReadTask(e, table) for e in range(batch)]
    with ray_tasks(Backend('ray'), cpus) as remote:
        remote.map(_read_table, tasks[:cpus])                       # start the workers
        inline = timed(lambda: remote.map(_read_table, tasks), repeat)
        once = timed(lambda: remote.map(_read_table, tasks, shared='table'), repeat)
    print(f'\nA batch of {batch} tasks reading a table of {len(table):,} states, local Ray '
          f'on {cpus} CPUs (best of {repeat}):')
    print('| table shipped | batch wall time (s) |\n|---|---:|')
    print(f'| with every task | {inline:.2f} |\n| once (ray.put) | {once:.2f} |')
    print(f'ratio: {inline / once:.2f}x')


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--states', type=int, nargs='+', default=[933, 9076, 30000],
                   help='table sizes (states) to measure')
    p.add_argument('--updates', type=int, default=200_000, help='transitions to apply')
    p.add_argument('--episode-cpu-s', type=float, default=3600 / 280,
                   help='CPU s of one training episode (default: the single section, '
                        'docs/BENCHMARKS.md)')
    p.add_argument('--transitions', type=int, default=50,
                   help='transitions one episode gives (the single section: 50)')
    p.add_argument('--network', action='append',
                   help='networks to build into an empty cache (default: single_section, '
                        'corridor)')
    p.add_argument('--budget-episodes', type=int, default=357_231,
                   help="training episodes to plan for (default: the paper's convergence "
                        'rule at its bins, a lower bound, docs/AGENT.md)')
    p.add_argument('--plan-states', type=int, default=9076,
                   help="the table size of the training plan (the measured size nearest it; "
                        "default: the paper's bins after 200 episodes, docs/AGENT.md)")
    p.add_argument('--bandwidth-mb-s', type=float, default=1000.0,
                   help='what the driver sends tasks per second, MB/s (an assumption; '
                        'default 1000)')
    p.add_argument('--save-every', type=int, default=1,
                   help='the plan saves the table every N batches (train_agent --save-every)')
    p.add_argument('--ray-batch', type=int, default=None, metavar='B',
                   help='measure shipping the plan-sized table to B tasks on local Ray, '
                        'inside every task and once per batch (needs Ray)')
    p.add_argument('--ray-cpus', type=int, default=2, help='CPUs of that Ray instance')
    p.add_argument('--records', type=Path, action='append',
                   help="an evaluation's runs.json, or a run cache folder (repeatable): "
                        "print the evaluation's cluster plan (full-length runs only)")
    p.add_argument('--seeds', default=None,
                   help="with --records: only these seeds' runs (e.g. 1-10)")
    args = p.parse_args(argv)
    config = load_agent_config()
    sizes = np.asarray([len(v) for v in config.spec().state_values()], dtype=np.int64)
    rng = np.random.default_rng(1)
    print(f'state space {sizes.tolist()}, {N_ACTIONS} actions; episodes of '
          f'{args.episode_cpu_s:.1f} CPU s and {args.transitions} transitions')
    print('| states | updates/s | copy (ms) | convergence report (ms) | save (ms) | '
          'task table (kB) | serialise it (ms) | episode transitions (kB) | '
          'cores the learner keeps up with |')
    print('|---:|---:|---:|---:|---:|---:|---:|---:|---:|')
    costs = {}
    for n_states in args.states:
        states = random_states(sizes, n_states, rng)
        table = QTable(config.spec(), config.gamma, config.tolerance)
        agent = QAgent(table, np.random.default_rng(0))
        agent.apply_transitions(transitions(states, 4 * n_states, rng))   # fill the table
        batch = transitions(states, args.updates, rng)
        t0 = time.perf_counter()
        agent.apply_transitions(batch)
        rate = args.updates / (time.perf_counter() - t0)
        copy_s = timed(table.copy)
        report_s = timed(lambda: table.convergence_report(config.window))
        with tempfile.TemporaryDirectory() as tmp:
            save_s = timed(lambda: save_qtable(Path(tmp) / 'q.npz', table, {}))
        task_kb = len(pickle.dumps(table)) / 1e3
        serialise_s = timed(lambda: pickle.dumps(table, protocol=5))
        buf = io.BytesIO()
        pickle.dump(batch[:args.transitions], buf)
        episode_kb = buf.tell() / 1e3
        # per episode the learner applies its transitions; per batch (batch_episodes
        # episodes) it copies, reports and saves once
        learner_s = (args.transitions / rate
                     + (copy_s + report_s + save_s) / config.batch_episodes)
        cores = args.episode_cpu_s / learner_s
        costs[n_states] = dict(rate=rate, copy_report_s=copy_s + report_s, save_s=save_s,
                               task_mb=task_kb / 1e3, serialise_s=serialise_s, table=table)
        print(f'| {n_states:,} | {rate:,.0f} | {copy_s * 1e3:.1f} | {report_s * 1e3:.1f} | '
              f'{save_s * 1e3:.1f} | {task_kb:.0f} | {serialise_s * 1e3:.1f} | '
              f'{episode_kb:.1f} | {cores:,.0f} |')
    print('\n| network | build into an empty cache (s) |\n|---|---:|')
    build_s = 0.0
    for name in args.network or ['single_section', 'corridor']:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            load_network(name, cache=Path(tmp))
            build_s += time.perf_counter() - t0
            print(f'| {name} | {time.perf_counter() - t0:.1f} |')
    plan_states = min(costs, key=lambda n: abs(n - args.plan_states))
    training_plan(args, costs[plan_states], plan_states, config.batch_episodes)
    if args.ray_batch is not None:
        ray_shipping(costs[plan_states]['table'], args.ray_batch, args.ray_cpus)
    if args.records is not None:
        evaluation_plan(args.records, build_s,
                        None if args.seeds is None else set(parse_seeds(args.seeds)))
    return 0


if __name__ == '__main__':
    sys.exit(main())
