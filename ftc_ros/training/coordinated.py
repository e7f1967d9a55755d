"""Offline training of the coordinated Q-learning agent on the single-section network.

Yuan and Ioannou, subsection "Freeway Traffic Control Agent": episodes of the ``training``
scenario (30 min, 5 min warm-up, an incident with probability 0.2, a demand level drawn
per episode), repeated until the Q-values converge. Episodes explore on frozen tables in
workers and the learner applies them in episode order (:mod:`ftc_ros.training.loop`); the
table is saved atomically after every batch (or every ``save_every``), so a killed run
resumes (docs/AGENT.md).
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
import dataclasses
from dataclasses import dataclass
import hashlib
from pathlib import Path
import time

import numpy as np

from sim_ros.network import load_network
from sim_ros.runner import RunSetup, run
from sim_ros.scenario import load_scenarios, realise

from ..agent.config import AgentConfig
from ..agent.controller import QLearningController
from ..agent.qlearning import QAgent, QTable, Transition
from ..agent.qtable_io import save_qtable
from .loop import TrainingOptions, book_files, budget_block, episode_batches
from .seeds import episode_seed, exploration_rng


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
    transitions: tuple[Transition, ...]
    wall_s: float

    @property
    def mean_reward(self) -> float:
        """Mean reward of the episode's transitions (nan when there are none)."""
        if not self.transitions:
            return float('nan')
        return float(np.mean([t.reward for t in self.transitions]))


def run_episode(task: EpisodeTask) -> EpisodeResult:
    """Run one exploring, non-learning episode in this process (needs SUMO)."""
    started = time.monotonic()
    book = task.book if task.book is not None else load_scenarios()
    plan = realise(task.scenario, task.seed)
    agent = QAgent(task.table, exploration_rng(task.seed))
    controller = QLearningController(agent, task.config, learning=True, learn_online=False)
    run(RunSetup(plan, book, measure=False),
        controller)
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
        episode_wall_s: Each episode's wall time in its worker, s, in episode order.
    """

    episodes_done: int
    mean_reward: float
    transitions: int
    convergence: dict
    episode_wall_s: tuple[float, ...] = ()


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
    reports: tuple[BatchReport, ...]
    wall_s: float
    metadata: dict


def _nan_to_none(value: float):
    return None if not np.isfinite(value) else float(value)


def train(config: AgentConfig, options: TrainingOptions, *, table: QTable | None = None,
          episodes_done: int = 0, prior: Mapping | None = None,
          runner: Callable[[EpisodeTask], EpisodeResult] = run_episode) -> TrainingResult:
    """Train for ``options.episodes`` more episodes; return the table and batch reports.

    Args:
        config: Agent parameters (gamma, tolerance, window, batch size, ...).
        options: Episodes, seed, workers, scenario, book, output and progress bar.
        table: Table to continue (resume); None starts an empty one with the config's spec.
        episodes_done: Episodes already in ``table`` (numbering continues from it).
        prior: Metadata of the table being resumed: its wall time and per-batch history
            continue in the new metadata.
        runner: Episode runner (a picklable top-level function for workers > 1).
    """
    seed, out = options.seed, options.out
    book = options.book if options.book is not None else load_scenarios()
    scenario = options.scenario if options.scenario is not None else book.get(config.scenario)
    if table is None:
        table = QTable(config.spec(), config.gamma, config.tolerance)
    elif table.gamma != config.gamma or table.tolerance != config.tolerance \
            or table.spec != config.spec():
        differ = [f'{name} {a} (the config: {b})' for name, a, b in (
            ('gamma', table.gamma, config.gamma), ('tolerance', table.tolerance, config.tolerance))
            if a != b] + (['its state bins'] if table.spec != config.spec() else [])
        raise ValueError(f'the table to resume was learnt with another gamma, tolerance or '
                         f'discretisation than {config.path or "the config"} gives: '
                         f'{", ".join(differ)}')
    # build (or check) the cache once, before the workers
    load_network(scenario.network, path=book.networks_file)
    agent = QAgent(table, np.random.default_rng(seed))  # the learner never draws
    started = time.monotonic()
    reports: list[BatchReport] = []
    first, last = episodes_done, episodes_done + options.episodes
    metadata: dict = {}
    postfix: dict = {}

    def batch_tasks(start: int, stop: int) -> list[EpisodeTask]:
        frozen = table.copy()
        return [EpisodeTask(e, episode_seed(seed, e), frozen, config, scenario, book)
                for e in range(start, stop)]

    for number, (tasks, results) in enumerate(episode_batches(
            batch_tasks, first, last, config.batch_episodes, runner, options.workers,
            desc='train_agent' if options.progress else None, postfix=lambda: postfix,
            backend=options.backend, shared='table'), start=1):
        batch: list[Transition] = [tr for r in results for tr in r.transitions]
        agent.apply_transitions(batch)
        mean_reward = float(np.mean([t.reward for t in batch])) if batch else float('nan')
        conv = table.convergence_report(config.window).as_dict()
        done = tasks[-1].episode + 1
        reports.append(BatchReport(done, mean_reward, len(batch), conv,
                                   tuple(float(r.wall_s) for r in results)))
        metadata = _metadata(config, seed, (first, done), options.episodes, scenario, reports,
                             conv, time.monotonic() - started, prior or {}, book)
        if options.saves_after(number, done == last):
            save_qtable(out, table, metadata)
        postfix.update(reward=f'{mean_reward:.3f}', converged=f'{conv["share_converged"]:.1%}')
    return TrainingResult(table, last, tuple(reports), time.monotonic() - started, metadata)


def _metadata(config: AgentConfig, seed: int, episodes: tuple[int, int], budget: int,
              scenario, reports: Sequence[BatchReport], conv: dict, wall_s: float,
              prior: Mapping, book=None) -> dict:
    """The table's training metadata; ``episodes`` (first, done): the episodes the table
    had when this run started and has now, ``budget`` the episodes this run was asked for,
    ``wall_s`` this run's wall time, ``prior`` the resumed table's metadata (its wall time
    and per-batch lists are continued), ``book`` the scenario book the episodes came from
    (its file and networks file are named)."""
    first, done = episodes
    return dict(
        trainer='ftc_ros.training.coordinated', seed=int(seed), episodes=int(done),
        budget=budget_block(first, done, budget, config.batch_episodes),
        scenario=dataclasses.asdict(scenario) if dataclasses.is_dataclass(scenario)
        else str(scenario),
        **book_files(book),
        convergence=conv,
        mean_reward_last_batch=_nan_to_none(reports[-1].mean_reward),
        mean_reward_per_batch=list(prior.get('mean_reward_per_batch', []))
        + [_nan_to_none(r.mean_reward) for r in reports],
        # how the table grew: [episodes, states, state-action pairs, converged pairs]
        table_per_batch=list(prior.get('table_per_batch', []))
        + [[r.episodes_done, r.convergence['states_visited'], r.convergence['pairs_visited'],
            r.convergence['pairs_converged']] for r in reports],
        wall_time_s=float(prior.get('wall_time_s', 0.0)) + float(wall_s),
        agent=agent_block(config),
        # the agent blocks of the runs before that trained it otherwise, each with the
        # episodes it had by then
        agent_history=list(prior.get('agent_history', [])) + (
            [dict(prior['agent'], episodes=int(prior.get('episodes', 0)))]
            if changed_reward(prior.get('agent'), config) else []))


#: What a table's values depend on beyond its state spec: the reward's constants.
REWARD_KEYS = ('gamma', 'free_flow_speed_kmh', 'reference_queue_m', 'capacity_no_incident_veh_h',
               'capacity_incident_veh_h', 'capacity_drop_factor', 'coordinated')


def agent_block(config: AgentConfig) -> dict:
    """The ``agent`` entry of a table's metadata: the reward's constants, the file and the
    sha256 of its bytes (what else of it shapes the episodes: the sign, the deployment)."""
    return dict({k: getattr(config, k) for k in REWARD_KEYS}, config_file=config.path,
                config_sha256=_sha256(config.path))


def _sha256(path) -> str | None:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except (OSError, TypeError):
        return None


def changed_reward(prior_agent: Mapping | None, config: AgentConfig) -> list[str]:
    """The reward constants (``name: old -> new``) in which ``config`` differs from those a
    resumed table was trained with (its metadata's ``agent``); [] when none, or unknown."""
    if not prior_agent:
        return []
    out = [f'{k}: {prior_agent[k]} -> {getattr(config, k)}' for k in REWARD_KEYS
           if k in prior_agent and prior_agent[k] != getattr(config, k)]
    old_sha, new_sha = prior_agent.get('config_sha256'), _sha256(config.path)
    if not out and old_sha and new_sha and old_sha != new_sha:
        out.append(f'the agent config {prior_agent.get("config_file")} -> {config.path}, '
                   'another content')
    return out
