"""Benchmark: offline training wall time on 1 and 2 worker processes, side by side.

The same training (``ftc_ros.training.coordinated.train``: the shipped agent config, ``--episodes``
episodes of the training scenario, seed 1, batches of 4 episodes on a frozen table) runs
twice in one call, first with 1 worker and then with 2, from an empty table. It prints both
wall times, the speed-up, the episodes per hour, and checks that the two tables are equal
(the learner applies the episodes in a fixed order, so the worker count must not change
the result).  It also splits the 2-worker wall time into contention, the batches' tails
(a batch waits for its longest episode) and overhead (``wall_split.py``).  With ``--rounds
N`` it trains N times on each worker count, the order alternating (1 then 2 workers, then 2
then 1, ...), so that a drift of the machine's speed falls on both; the speed-up and the
split are then those of the summed times.

    .venv/bin/python benchmarks/bench_training.py [--episodes 8] [--rounds 1]
"""
from __future__ import annotations

import argparse

import numpy as np

from ftc_ros.agent.config import load_agent_config
from ftc_ros.training.coordinated import train
from ftc_ros.training.loop import TrainingOptions
from wall_split import add_rounds_argument, alternating, split_line


def same_table(a, b) -> bool:
    states = set(a.states())
    return states == set(b.states()) and all(
        np.array_equal(a.q_values(s), b.q_values(s)) for s in states)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--episodes', type=int, default=8)
    p.add_argument('--seed', type=int, default=1)
    add_rounds_argument(p, 'trainings per worker count')
    args = p.parse_args()
    config = load_agent_config()
    print(f'{args.episodes} episodes of {config.scenario!r}, seed {args.seed}, batches of '
          f'{config.batch_episodes}, {args.rounds} round(s)')
    print('| round | workers | wall (s) | episodes per hour |')
    print('|---:|---:|---:|---:|')
    runs: dict[int, list] = {1: [], 2: []}
    for r, w in alternating((1, 2), args.rounds):
        result = train(config, TrainingOptions(args.episodes, args.seed, w))
        runs[w].append(result)
        print(f'| {r} | {w} | {result.wall_s:.1f} | '
              f'{3600 * args.episodes / result.wall_s:.0f} |', flush=True)
    walls = {w: sum(x.wall_s for x in rs) for w, rs in runs.items()}
    reference = runs[1][0].table
    same = all(same_table(reference, x.table) for rs in runs.values() for x in rs)
    print(f'speed-up of 2 workers over 1: {walls[1] / walls[2]:.2f}x; '
          f'identical tables: {same}')
    print(split_line(walls[1], [b.episode_wall_s for x in runs[1] for b in x.reports],
                     walls[2], [b.episode_wall_s for x in runs[2] for b in x.reports]))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
