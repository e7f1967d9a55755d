"""Benchmark: the training budget the convergence rule needs, from measured figures.

Issue 4 asks for the episodes to convergence on 2 cores. A pair counts as converged when
each of its last ``window`` updates changed Q by less than ``tolerance``
(``config/agent.yaml``). This script puts a lower bound on the episodes that takes, from
three measured parts and one Monte Carlo:

1. **Reward noise sigma**: ``--episodes`` real training episodes (SUMO, the training
   scenario, an empty table, so the agent explores uniformly) give the reward sequence of
   each episode. sigma = std(R[t+1] - R[t]) / sqrt(2) over consecutive 30 s cycles: the
   cycle-to-cycle noise of the reward while the traffic state drifts slowly.
2. **Updates per pair**: the paper's learning rate eta = [1 / (1 + n (1 - gamma))]^0.8
   applied to targets of mean 0.5 and noise sigma (Monte Carlo, ``--trials``): how many
   updates until the rule first holds. The real target R + gamma max Q' is noisier than R
   alone, so this is a lower bound.
3. **States visited** by ``--table`` (its own metadata: states after each batch), and how
   many distinct states the same visits make under coarser net-flow and demand bins
   (re-binning the table's states).
4. **Budget**: states x actions x updates per pair / transitions per episode, in episodes
   and in hours at ``--episodes-per-hour`` (2 workers, ``bench_training.py``). A lower
   bound: it assumes that no new state appears and that exploration spreads the visits
   evenly.

    .venv/bin/python benchmarks/bench_convergence_budget.py [--table PATH] [--episodes 4]
"""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Dict, List, Sequence, Tuple

import numpy as np

from ftc_ros.agent.config import load_agent_config
from ftc_ros.agent.mdp import ACTIONS, bin_grid, nearest_bin
from ftc_ros.agent.qlearning import QTable, learning_rate
from ftc_ros.agent.qtable_io import load_qtable
from ftc_ros.training.coordinated import EpisodeTask, run_episode
from ftc_ros.training.loop import episode_batches
from ftc_ros.training.seeds import episode_seed
from sim_ros.network import load_network
from sim_ros.scenario import load_scenarios

SHIPPED = Path(__file__).resolve().parents[1] / 'ftc_ros' / 'data' / 'qtable.npz'
# (net-flow step, demand step) in veh/h; the first is the paper's.
COARSER = ((100, 100), (500, 500), (1000, 1000), (2000, 2000))


def reward_noise(episodes: int, seed: int, workers: int) -> Tuple[float, int]:
    """sigma of the 30 s reward from ``episodes`` exploring training episodes, and the
    number of cycle-to-cycle differences it pools."""
    config = load_agent_config()
    book = load_scenarios()
    scenario = book.get(config.scenario)
    load_network(scenario.network)  # build the network once, before the workers
    table = QTable(config.spec(), config.gamma, config.tolerance)

    def tasks(start: int, stop: int) -> List[EpisodeTask]:
        return [EpisodeTask(e, episode_seed(seed, e), table, config, scenario, book)
                for e in range(start, stop)]

    # one batch of all the episodes, through the trainer's worker pool
    [(_, results)] = episode_batches(tasks, 0, episodes, episodes, run_episode, workers)
    diffs: List[float] = []
    for r in results:
        rewards = np.array([t.reward for t in r.transitions])
        diffs.extend(np.diff(rewards))
    return float(np.std(diffs) / np.sqrt(2.0)), len(diffs)


def updates_until_converged(sigma: float, gamma: float, tolerance: float, window: int,
                            trials: int, seed: int = 0) -> Tuple[float, float]:
    """Median and 90th percentile of the updates a pair takes until its last ``window``
    changes of Q are all below ``tolerance``, with targets 0.5 + N(0, sigma)."""
    rng = np.random.default_rng(seed)
    counts = []
    for _ in range(trials):
        q, streak, n = 0.0, 0, 0
        while streak < window or n <= window:
            change = learning_rate(n, gamma) * (0.5 + sigma * rng.standard_normal() - q)
            q += change
            n += 1
            streak = streak + 1 if abs(change) < tolerance else 0
        counts.append(n)
    return float(np.median(counts)), float(np.percentile(counts, 90))


def coarser_states(table: QTable, flow_step: float, demand_step: float) -> int:
    """Distinct states of ``table`` with net flow and demands re-binned to these steps."""
    spec = table.spec
    values = spec.state_values()
    fields = spec.state_fields
    grids: Dict[str, Tuple[float, ...]] = {'net_flow_veh_h': bin_grid(
        spec.net_flow_bins_veh_h[0], spec.net_flow_bins_veh_h[-1], flow_step)}
    demand = bin_grid(spec.demand_bins_veh_h[0], spec.demand_bins_veh_h[-1], demand_step)
    grids.update({f: demand for f in fields if f.startswith('demand_')})
    seen = set()
    for state in table.states():
        seen.add(tuple(nearest_bin(values[j][i], grids[f]) if f in grids else i
                       for j, (f, i) in enumerate(zip(fields, state))))
    return len(seen)


def main(argv: Sequence[str] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--table', type=Path, default=SHIPPED, help='trained Q-table to read')
    p.add_argument('--episodes', type=int, default=4, help='episodes measuring sigma')
    p.add_argument('--seed', type=int, default=101, help='seed of those episodes')
    p.add_argument('--workers', type=int, default=2)
    p.add_argument('--trials', type=int, default=1000, help='Monte Carlo trials')
    p.add_argument('--episodes-per-hour', type=float, default=458.0,
                   help='training rate on 2 workers (docs/BENCHMARKS.md, bench_training)')
    args = p.parse_args(argv)
    config = load_agent_config()
    loaded = load_qtable(args.table, expected_spec=config.spec())
    table, meta = loaded.table, loaded.metadata
    episodes = int(meta['episodes'])
    transitions = sum(int(table.visits(s).sum()) for s in table.states())
    per_episode = transitions / episodes

    sigma, n_diffs = reward_noise(args.episodes, args.seed, args.workers)
    print(f'reward noise: sigma = {sigma:.3f} from {n_diffs} cycle-to-cycle differences '
          f'of {args.episodes} exploring episodes (seed {args.seed})')
    print(f'\nupdates a pair needs (eta of gamma = {config.gamma}, rule: last '
          f'{config.window} |dQ| < {config.tolerance}; {args.trials} trials):')
    print('| target noise | median | 90th percentile |')
    print('|---:|---:|---:|')
    needed = {}
    for s in sorted({round(sigma, 3), 0.05, 0.1, 0.2}):
        needed[s] = updates_until_converged(s, config.gamma, config.tolerance, config.window,
                                            args.trials)
        mark = ' (measured)' if s == round(sigma, 3) else ''
        print(f'| {s:.3f}{mark} | {needed[s][0]:.0f} | {needed[s][1]:.0f} |')

    print(f'\ntable {args.table}: {episodes} episodes, {transitions} transitions '
          f'({per_episode:.1f} per episode), {len(table)} states')
    growth = meta.get('table_per_batch') or []
    if growth:
        print('| episodes | states | new states per episode since the row above |')
        print('|---:|---:|---:|')
        rows = growth[::max(1, len(growth) // 5)] + [growth[-1]]
        prev = None
        for row in dict((r[0], r) for r in rows).values():
            rate = '' if prev is None else f'{(row[1] - prev[1]) / (row[0] - prev[0]):.1f}'
            print(f'| {row[0]} | {row[1]} | {rate} |')
            prev = row
    n_actions = len(ACTIONS)
    median = needed[round(sigma, 3)][0]
    print(f'\nlower-bound budget: states x {n_actions} actions x {median:.0f} updates / '
          f'{per_episode:.1f} transitions per episode, at {args.episodes_per_hour:.0f} '
          'episodes per hour:')
    print('| net-flow / demand bins (veh/h) | states of this table | episodes | hours |')
    print('|---|---:|---:|---:|')
    for flow_step, demand_step in COARSER:
        states = coarser_states(table, flow_step, demand_step)
        need = states * n_actions * median / per_episode
        print(f'| {flow_step} / {demand_step} | {states} | {need:,.0f} | '
              f'{need / args.episodes_per_hour:,.0f} |')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
