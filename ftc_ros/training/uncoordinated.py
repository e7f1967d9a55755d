"""Training of the uncoordinated baseline: three sub-agents (VSL, RM, LC), one table each.

The coordinated trainer's scheme unchanged (:mod:`ftc_ros.training.loop`): same episode
seeds, the same batches on frozen tables, transitions applied in episode order; the three
tables are saved as ``qtable_uncoordinated_<vsl|rm|lc>.npz`` (docs/BASELINES.md).
"""
from __future__ import annotations

from collections.abc import Mapping
import dataclasses
from dataclasses import dataclass
import time

import numpy as np

from sim_ros.network import load_network
from sim_ros.runner import RunSetup, run
from sim_ros.scenario import load_scenarios, realise

from ..agent.config import AgentConfig
from ..agent.qlearning import QAgent, QTable, Transition
from ..agent.qtable_io import save_qtable
from ..baselines.uncoordinated import SUB_AGENTS, UncoordinatedController, table_paths
from .loop import TrainingOptions, book_files, budget_block, episode_batches
from .seeds import episode_seed, exploration_rng


@dataclass(frozen=True)
class SubEpisodeTask:
    """One episode for a worker (picklable): frozen copies of the three tables."""

    episode: int
    seed: int
    tables: Mapping[str, QTable]
    config: AgentConfig
    scenario: object
    book: object = None


@dataclass(frozen=True)
class SubEpisodeResult:
    """Per sub-agent transitions of one episode, its rewards and what it was."""

    episode: int
    seed: int
    demand_factor: float
    incident: bool
    transitions: Mapping[str, tuple[Transition, ...]]
    rewards: tuple[float, ...]
    wall_s: float


def run_sub_episode(task: SubEpisodeTask) -> SubEpisodeResult:
    """Run one exploring, non-learning episode of the three sub-agents (needs SUMO)."""
    started = time.monotonic()
    book = task.book if task.book is not None else load_scenarios()
    plan = realise(task.scenario, task.seed)
    agents = {k: QAgent(task.tables[k], exploration_rng(task.seed, n))
              for n, k in enumerate(SUB_AGENTS)}
    controller = UncoordinatedController(agents, task.config, learning=True)
    run(RunSetup(plan, book, measure=False),
        controller)
    return SubEpisodeResult(task.episode, task.seed, plan.demand_factor,
                            plan.incident is not None,
                            {k: tuple(v) for k, v in controller.transitions.items()},
                            tuple(controller.rewards), time.monotonic() - started)


def train_uncoordinated(config: AgentConfig, options: TrainingOptions, *,
                        tables: Mapping[str, QTable] | None = None, episodes_done: int = 0,
                        prior_wall_s: float = 0.0,
                        runner=run_sub_episode) -> tuple[dict[str, QTable], dict]:
    """Train the three sub-agents as :func:`~ftc_ros.training.coordinated.train` trains the
    joint one: same episode seeds, same batches of ``config.batch_episodes`` on frozen
    tables, transitions applied in episode order; with ``options.out`` (a folder) the three
    tables are saved atomically after every batch (or every ``options.save_every``).

    Returns:
        (tables by sub-agent, metadata of the last save).
    """
    seed, episodes, out_dir = options.seed, options.episodes, options.out
    config = dataclasses.replace(config, coordinated=False)
    book = options.book if options.book is not None else load_scenarios()
    scenario = options.scenario if options.scenario is not None else book.get(config.scenario)
    if tables is None:
        tables = {k: QTable(config.spec(), config.gamma, config.tolerance) for k in SUB_AGENTS}
    tables = dict(tables)
    learners = {k: QAgent(t, np.random.default_rng(seed)) for k, t in tables.items()}
    load_network(scenario.network, path=book.networks_file)
    started = time.monotonic()
    rewards_per_batch: list[float | None] = []
    metadata: dict = {}

    def batch_tasks(start: int, stop: int) -> list[SubEpisodeTask]:
        frozen = {k: t.copy() for k, t in tables.items()}
        return [SubEpisodeTask(e, episode_seed(seed, e), frozen, config, scenario, book)
                for e in range(start, stop)]

    last = episodes_done + episodes
    for number, (tasks, results) in enumerate(episode_batches(
            batch_tasks, episodes_done, last, config.batch_episodes,
            runner, options.workers,
            desc='train_agent --uncoordinated' if options.progress else None,
            backend=options.backend, shared='tables'), start=1):
        for kind in SUB_AGENTS:
            learners[kind].apply_transitions([tr for r in results
                                              for tr in r.transitions[kind]])
        rewards = [x for r in results for x in r.rewards]
        mean = float(np.mean(rewards)) if rewards else None
        rewards_per_batch.append(mean)
        done = tasks[-1].episode + 1
        metadata = dict(
            trainer='ftc_ros.baselines.uncoordinated', seed=int(seed), episodes=int(done),
            budget=budget_block(episodes_done, done, episodes, config.batch_episodes),
            scenario=dataclasses.asdict(scenario) if dataclasses.is_dataclass(scenario)
            else str(scenario),
            **book_files(book),
            mean_reward_per_batch=rewards_per_batch,
            wall_time_s=float(prior_wall_s + time.monotonic() - started),
            agent=dict(gamma=config.gamma, free_flow_speed_kmh=config.free_flow_speed_kmh,
                       reference_queue_m=config.reference_queue_m,
                       capacity_no_incident_veh_h=config.capacity_no_incident_veh_h,
                       capacity_incident_veh_h=config.capacity_incident_veh_h,
                       coordinated=False, config_file=config.path))
        if options.saves_after(number, done == last):
            for kind, path in table_paths(out_dir).items():
                conv = tables[kind].convergence_report(config.window).as_dict()
                save_qtable(path, tables[kind], dict(metadata, sub_agent=kind,
                                                     convergence=conv))
    return tables, metadata
