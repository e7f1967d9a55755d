"""Offline training of the Q-learning FTC agent on the single-section network.

Yuan and Ioannou, subsection "Freeway Traffic Control Agent": episodes of the ``training``
scenario (30 min, 5 min warm-up, an incident with probability 0.2, a demand level drawn
per episode), repeated until the Q-values converge.

Scheme (deterministic, parallel):

* Episode e of training seed S gets the seed :func:`episode_seed` (S, e); it fixes the
  scenario draw (:func:`sim_ros.scenario.realise`: demand level, incident), SUMO's seed and
  the agent's exploration generator.
* Episodes run in batches of ``batch_episodes``.  Each episode of a batch runs in a worker
  process (``multiprocessing`` 'spawn' context: one libsumo per process) with a frozen copy
  of the table taken at the start of the batch, exploration on and no learning; it returns
  its transitions (:func:`run_episode`).
* The learner applies each batch's transitions in episode order.  The batch size, not the
  worker count, decides which table an episode explores with, so a seed gives the same
  table on any number of workers.  Resuming continues the episode numbering (and so the
  seeds) from the file's metadata; it reproduces an uninterrupted run when the earlier
  runs ended on batch boundaries.
* After each batch: mean reward of the batch's transitions and the convergence report;
  the table is saved atomically (:func:`ftc_ros.qtable_io.save_qtable`) with its metadata,
  so a killed run resumes from its last batch.

CLI: ``train_agent --episodes N --workers 2 --seed S --out PATH [--resume PATH]``.
"""
from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
import multiprocessing
import os
from pathlib import Path
import sys
import time
from typing import Callable, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from ftc_ros.agent_config import AgentConfig, load_agent_config
from ftc_ros.controller import QLearningController
from ftc_ros.qlearning import QAgent, QTable, Transition
from ftc_ros.qtable_io import load_qtable, save_qtable

#: Salt of the exploration generator's seed (keeps it apart from the scenario draws).
_EXPLORATION_SALT = 0xF7C0
#: Salt of the episode seeds.
_EPISODE_SALT = 0x7EA1


def episode_seed(training_seed: int, episode: int) -> int:
    """Seed of episode ``episode`` (0-based) of training seed ``training_seed`` (31 bits)."""
    seq = np.random.SeedSequence([int(training_seed), int(episode), _EPISODE_SALT])
    return int(seq.generate_state(1, dtype=np.uint32)[0] >> 1)


@dataclass(frozen=True)
class EpisodeTask:
    """What a worker needs to run one episode (picklable).

    Attributes:
        episode: Episode number (0-based, over the whole training).
        seed: Its seed (:func:`episode_seed`).
        table: Frozen copy of the Q-table to act on.
        config: Agent parameters.
        scenario: The training scenario (a ``sim_ros.scenario.Scenario``).
        book: The scenario book (simulation settings); None loads ``scenarios.yaml``.
    """

    episode: int
    seed: int
    table: QTable
    config: AgentConfig
    scenario: object
    book: object = None


@dataclass(frozen=True)
class EpisodeResult:
    """Transitions of one episode and what it was.

    Attributes:
        episode: Episode number.
        seed: Its seed.
        demand_factor: Demand level drawn.
        incident: Whether an incident happened.
        transitions: Recorded transitions, in recording order.
        wall_s: Wall time of the episode, s.
    """

    episode: int
    seed: int
    demand_factor: float
    incident: bool
    transitions: Tuple[Transition, ...]
    wall_s: float

    @property
    def mean_reward(self) -> float:
        """Mean reward of the episode's transitions (nan when there are none)."""
        if not self.transitions:
            return float('nan')
        return float(np.mean([t.reward for t in self.transitions]))


def run_episode(task: EpisodeTask) -> EpisodeResult:
    """Run one exploring, non-learning episode in this process (needs SUMO)."""
    from sim_ros.network import load_network
    from sim_ros.runner import run
    from sim_ros.scenario import load_scenarios, realise

    started = time.monotonic()
    book = task.book if task.book is not None else load_scenarios()
    plan = realise(task.scenario, task.seed)
    agent = QAgent(task.table, np.random.default_rng([task.seed, _EXPLORATION_SALT]))
    controller = QLearningController(agent, task.config, learning=True, learn_online=False)
    run(plan, controller, book=book, net=load_network(plan.scenario.network))
    return EpisodeResult(episode=task.episode, seed=task.seed,
                         demand_factor=plan.demand_factor, incident=plan.incident is not None,
                         transitions=tuple(controller.transitions),
                         wall_s=time.monotonic() - started)


@dataclass(frozen=True)
class BatchReport:
    """Figures after one batch has been applied.

    Attributes:
        episodes_done: Episodes applied so far (including earlier runs when resumed).
        mean_reward: Mean reward of the batch's transitions (nan without any).
        transitions: Number of transitions applied in the batch.
        convergence: ``ConvergenceReport.as_dict()`` of the table.
    """

    episodes_done: int
    mean_reward: float
    transitions: int
    convergence: dict


@dataclass(frozen=True)
class TrainingResult:
    """Outcome of :func:`train`.

    Attributes:
        table: The learnt table.
        episodes_done: Total episodes in the table (earlier runs included).
        reports: One :class:`BatchReport` per batch of this call.
        wall_s: Wall time of this call, s.
        metadata: What was (or would be) saved with the table.
    """

    table: QTable
    episodes_done: int
    reports: Tuple[BatchReport, ...]
    wall_s: float
    metadata: dict


def _nan_to_none(value: float):
    return None if not np.isfinite(value) else float(value)


def episode_batches(batch_tasks: Callable[[int, int], list], first: int, last: int,
                    batch_episodes: int, runner: Callable, workers: int, *,
                    desc: Optional[str] = None, postfix: Optional[Callable[[], dict]] = None):
    """Run episodes ``first`` .. ``last - 1`` in batches; yield (tasks, results) per batch.

    ``batch_tasks(start, stop)`` makes a batch's tasks (on a table frozen for the batch);
    they run in ``workers`` spawned processes (in this one for 1), and the results come
    back in episode order, so the learner applies them in the same order on any worker
    count.  With ``desc`` a tqdm bar counts the episodes (``postfix()`` after each batch).
    The pool and the bar are closed at the end, also on error.
    """
    bar = None
    if desc is not None:
        from tqdm import tqdm
        bar = tqdm(total=last - first, unit='episode', desc=desc)
    pool = multiprocessing.get_context('spawn').Pool(workers) if workers > 1 else None
    try:
        for start in range(first, last, batch_episodes):
            tasks = batch_tasks(start, min(start + batch_episodes, last))
            results = pool.map(runner, tasks, chunksize=1) if pool else [runner(t)
                                                                         for t in tasks]
            yield tasks, sorted(results, key=lambda r: r.episode)
            if bar is not None:
                bar.update(len(tasks))
                if postfix is not None:
                    bar.set_postfix(**postfix())
    finally:
        if pool is not None:
            pool.close()
            pool.join()
        if bar is not None:
            bar.close()


def train(config: AgentConfig, episodes: int, *, seed: int, workers: int = 1,
          table: Optional[QTable] = None, episodes_done: int = 0,
          scenario=None, book=None, out: Optional[Path] = None,
          prior: Optional[Mapping] = None, progress: bool = False,
          runner: Callable[[EpisodeTask], EpisodeResult] = run_episode) -> TrainingResult:
    """Train for ``episodes`` more episodes; return the table and the batch reports.

    Args:
        config: Agent parameters (gamma, tolerance, window, batch size, ...).
        episodes: Episodes to run in this call, >= 1.
        seed: Training seed; episode e runs with ``episode_seed(seed, e)``.
        workers: Worker processes; 1 runs the episodes in this process.
        table: Table to continue (resume); None starts an empty one with the config's spec.
        episodes_done: Episodes already in ``table`` (numbering continues from it).
        scenario: Training scenario; None reads ``config.scenario`` from the book.
        book: Scenario book; None loads ``scenarios.yaml``.
        out: If given, the table is saved there after every batch (atomically).
        prior: Metadata of the table being resumed: its wall time and per-batch history
            continue in the new metadata.
        progress: Show a tqdm bar (episodes, mean reward, share converged).
        runner: Episode runner (a picklable top-level function for workers > 1).
    """
    from sim_ros.network import load_network
    from sim_ros.scenario import load_scenarios

    if episodes < 1 or workers < 1:
        raise ValueError(f'episodes and workers must be >= 1, got {episodes} and {workers}')
    book = book if book is not None else load_scenarios()
    scenario = scenario if scenario is not None else book.get(config.scenario)
    if table is None:
        table = QTable(config.spec(), config.gamma, config.tolerance)
    elif table.gamma != config.gamma or table.tolerance != config.tolerance \
            or table.spec != config.spec():
        raise ValueError('the table to resume was learnt with another gamma, tolerance or '
                         'discretisation than the config gives')
    load_network(scenario.network)  # build (or check) the cache once, before the workers
    agent = QAgent(table, np.random.default_rng(seed))  # the learner never draws
    started = time.monotonic()
    reports: List[BatchReport] = []
    first, last = episodes_done, episodes_done + episodes
    metadata: dict = {}
    postfix: dict = {}

    def batch_tasks(start: int, stop: int) -> List[EpisodeTask]:
        frozen = table.copy()
        return [EpisodeTask(e, episode_seed(seed, e), frozen, config, scenario, book)
                for e in range(start, stop)]

    for tasks, results in episode_batches(batch_tasks, first, last, config.batch_episodes,
                                          runner, workers, desc='train_agent' if progress
                                          else None, postfix=lambda: postfix):
        batch: List[Transition] = [tr for r in results for tr in r.transitions]
        agent.apply_transitions(batch)
        mean_reward = float(np.mean([t.reward for t in batch])) if batch else float('nan')
        conv = table.convergence_report(config.window).as_dict()
        done = tasks[-1].episode + 1
        reports.append(BatchReport(done, mean_reward, len(batch), conv))
        metadata = _metadata(config, seed, done, episodes, scenario, reports, conv,
                             time.monotonic() - started, prior or {})
        if out is not None:
            save_qtable(out, table, metadata)
        postfix.update(reward=f'{mean_reward:.3f}', converged=f'{conv["share_converged"]:.1%}')
    return TrainingResult(table, last, tuple(reports), time.monotonic() - started, metadata)


def _metadata(config: AgentConfig, seed: int, done: int, budget: int, scenario,
              reports: Sequence[BatchReport], conv: dict, wall_s: float,
              prior: Mapping) -> dict:
    """The table's training metadata; ``wall_s`` is this run's, ``prior`` the resumed
    table's metadata (its wall time and per-batch lists are continued)."""
    return dict(
        trainer='ftc_ros.training', seed=int(seed), episodes=int(done),
        budget=dict(episodes_this_run=int(budget), batch_episodes=config.batch_episodes),
        scenario=dataclasses.asdict(scenario) if dataclasses.is_dataclass(scenario)
        else str(scenario),
        convergence=conv,
        mean_reward_last_batch=_nan_to_none(reports[-1].mean_reward),
        mean_reward_per_batch=list(prior.get('mean_reward_per_batch', []))
        + [_nan_to_none(r.mean_reward) for r in reports],
        # how the table grew: [episodes, states, state-action pairs, converged pairs]
        table_per_batch=list(prior.get('table_per_batch', []))
        + [[r.episodes_done, r.convergence['states_visited'], r.convergence['pairs_visited'],
            r.convergence['pairs_converged']] for r in reports],
        wall_time_s=float(prior.get('wall_time_s', 0.0)) + float(wall_s),
        agent=dict(gamma=config.gamma, free_flow_speed_kmh=config.free_flow_speed_kmh,
                   reference_queue_m=config.reference_queue_m,
                   capacity_no_incident_veh_h=config.capacity_no_incident_veh_h,
                   capacity_incident_veh_h=config.capacity_incident_veh_h,
                   capacity_drop_factor=config.capacity_drop_factor,
                   coordinated=config.coordinated, config_file=config.path))


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``train_agent``: offline training; defaults from ``config/agent.yaml``."""
    parser = argparse.ArgumentParser(prog='train_agent', description=__doc__.splitlines()[0])
    parser.add_argument('--config', type=Path, default=None,
                        help='agent config (default: config/agent.yaml)')
    parser.add_argument('--episodes', type=int, default=None, help='episodes to run now')
    parser.add_argument('--workers', type=int, default=None, help='worker processes')
    parser.add_argument('--seed', type=int, default=None, help='training seed')
    parser.add_argument('--out', type=Path, default=None, help='Q-table file to write')
    parser.add_argument('--resume', type=Path, default=None,
                        help='continue from this saved table (its seed unless --seed)')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')
    parser.add_argument('--uncoordinated', action='store_true',
                        help='train the three uncoordinated sub-agents (VSL, RM, LC; no '
                        'arterial state); --out is then a folder (default ftc_ros/data) '
                        'receiving qtable_uncoordinated_<vsl|rm|lc>.npz')
    args = parser.parse_args(argv)
    if args.uncoordinated:
        return _main_uncoordinated(args)
    from sim_ros.config import ConfigError
    from ftc_ros.qtable_io import QTableError
    try:
        config = load_agent_config(args.config)
        table, done, prior, seed = None, 0, {}, args.seed
        if args.resume is not None:
            loaded = load_qtable(args.resume, expected_spec=config.spec())
            table = loaded.table
            done = int(loaded.metadata.get('episodes', 0))
            prior = loaded.metadata
            if seed is None:
                seed = loaded.metadata.get('seed')
        seed = config.seed if seed is None else int(seed)
        out = args.out or args.resume or config.resolved_table_path()
        result = train(config, args.episodes or config.episodes, seed=seed,
                       workers=args.workers or config.workers, table=table,
                       episodes_done=done, out=out, prior=prior,
                       progress=not args.no_progress)
    except (ConfigError, QTableError, FileNotFoundError, ValueError) as exc:
        print(f'train_agent: {exc}', file=sys.stderr)
        return 2
    conv = result.metadata.get('convergence', {})
    print(f'train_agent: {result.episodes_done} episodes, '
          f'{conv.get("pairs_converged", 0)}/{conv.get("pairs_visited", 0)} pairs converged, '
          f'table {os.fspath(out)}')
    return 0


def _main_uncoordinated(args) -> int:
    from sim_ros.config import ConfigError
    from ftc_ros.uncoordinated import DATA_DIR, table_paths, train_uncoordinated
    if args.resume is not None:
        print('train_agent: --resume is not supported with --uncoordinated', file=sys.stderr)
        return 2
    try:
        config = load_agent_config(args.config)
        out = args.out or DATA_DIR
        out.mkdir(parents=True, exist_ok=True)
        seed = config.seed if args.seed is None else int(args.seed)
        tables, meta = train_uncoordinated(
            config, args.episodes or config.episodes, seed=seed,
            workers=args.workers or config.workers, out_dir=out,
            progress=not args.no_progress)
    except (ConfigError, FileNotFoundError, ValueError) as exc:
        print(f'train_agent: {exc}', file=sys.stderr)
        return 2
    for kind, path in table_paths(out).items():
        conv = tables[kind].convergence_report(config.window).as_dict()
        print(f'train_agent --uncoordinated: {meta.get("episodes")} episodes, sub-agent '
              f'{kind}: {conv.get("pairs_converged", 0)}/{conv.get("pairs_visited", 0)} '
              f'pairs converged, table {os.fspath(path)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
