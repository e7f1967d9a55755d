"""Benchmark: offline training wall time on 1 and 2 worker processes, side by side.

The same training (``ftc_ros.training.coordinated.train``: the shipped agent config, ``--episodes``
episodes of the training scenario, seed 1, batches of 4 episodes on a frozen table) runs
twice in one call, first with 1 worker and then with 2, from an empty table. It prints both
wall times, the speed-up, the episodes per hour, and checks that the two tables are equal
(the learner applies the episodes in a fixed order, so the worker count must not change
the result).  It also splits the 2-worker wall time into contention, the batches' tails
(a batch waits for its longest episode) and overhead (``wall_split.py``).

    .venv/bin/python benchmarks/bench_training.py [--episodes 8]
"""
from __future__ import annotations

import argparse

import numpy as np

from ftc_ros.agent.config import load_agent_config
from ftc_ros.training.coordinated import train
from ftc_ros.training.loop import TrainingOptions
from wall_split import split_line


def same_table(a, b) -> bool:
    states = set(a.states())
    return states == set(b.states()) and all(
        np.array_equal(a.q_values(s), b.q_values(s)) for s in states)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--episodes', type=int, default=8)
    p.add_argument('--seed', type=int, default=1)
    args = p.parse_args()
    config = load_agent_config()
    runs = {w: train(config, TrainingOptions(args.episodes, args.seed, w)) for w in (1, 2)}
    one, two = runs[1], runs[2]
    print(f'{args.episodes} episodes of {config.scenario!r}, seed {args.seed}, batches of '
          f'{config.batch_episodes}')
    print('| workers | wall (s) | episodes per hour |')
    print('|---:|---:|---:|')
    for w, r in runs.items():
        print(f'| {w} | {r.wall_s:.1f} | {3600 * args.episodes / r.wall_s:.0f} |')
    print(f'speed-up of 2 workers over 1: {one.wall_s / two.wall_s:.2f}x; '
          f'identical tables: {same_table(one.table, two.table)}')
    print(split_line(one.wall_s, [r.episode_wall_s for r in one.reports],
                     two.wall_s, [r.episode_wall_s for r in two.reports]))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
