"""Q-learning without coordination: three separate sub-agents (VSL, LC, RM), one table each.

Yuan and Ioannou, "Numerical Simulations", baseline 3 ("Q-learning without coordination"):
the same learning algorithm as the coordinated agent (:mod:`ftc_ros.qlearning`: learning
rate, exploration, gamma, convergence rule unchanged), but

* three independent learners, each choosing **one action variable**: the VSL change
  {0, -10, +10} km/h, the ramp-meter red time {0, 0.5, ..., 6} s (3 s green), or the LC
  advice upstream of the on-ramp merge {off, on};
* their state **lacks the arterial variables** (dominant phase n_p and the four estimated
  demands): ``DiscretisationSpec(include_arterial=False)``, i.e. (rho_i, q_net, w_o, n_c);
  the controller never reads the signal state;
* each learner gets the section's reward R (:func:`ftc_ros.controller.section_reward`) for
  its own action, the other two being part of its environment (independent learners).

Each sub-agent's table keeps the joint-action columns of :data:`ftc_ros.mdp.ACTIONS` (so the
table files and their checks are the same as the coordinated agent's) but acts only on its
own slice: the VSL agent on the actions with red 0 and LC off, the RM agent on those with
VSL hold and LC off, the LC agent on VSL hold and red 0 (:func:`sub_actions`).  Their three
choices are composed into one joint command (:func:`compose`).  In a section without an
on-ramp only the VSL agent acts (the other two have the single "off" action and record
nothing).

Training uses the coordinated trainer's scheme unchanged (:mod:`ftc_ros.training`): same
episode seeds, the same batches on frozen tables, transitions applied in episode order, the
same budget when called with the same arguments; the three tables are saved atomically after
every batch as ``qtable_uncoordinated_<vsl|rm|lc>.npz``.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Tuple

import numpy as np

from ftc_ros.agent_config import AgentConfig
from ftc_ros.controller import (action_command, build_observation, due_reward,
                                snap_speed_limit_kmh)
from ftc_ros.mdp import ACTIONS, action_index, available_actions
from ftc_ros.qlearning import QAgent, QTable, Transition
from sim_ros.runner import Commands, ControlLayout

#: The sub-agents, in the order their exploration generators are salted.
SUB_AGENTS: Tuple[str, ...] = ('vsl', 'rm', 'lc')
#: Shipped table folder (inside the package) and file name pattern.
DATA_DIR = Path(__file__).resolve().parent / 'data'
FILE_PATTERN = 'qtable_uncoordinated_{}.npz'


def table_paths(directory: Optional[Path] = None) -> Dict[str, Path]:
    """The three table files in ``directory`` (default: the shipped ``ftc_ros/data``)."""
    folder = Path(directory) if directory is not None else DATA_DIR
    return {kind: folder / FILE_PATTERN.format(kind) for kind in SUB_AGENTS}


def sub_actions(kind: str, has_onramp: bool, speed_limit_kmh: float) -> Tuple[int, ...]:
    """Joint-action indices sub-agent ``kind`` may choose now (its one variable varies).

    Args:
        kind: 'vsl', 'rm' or 'lc'.
        has_onramp: Whether the section has an on-ramp.
        speed_limit_kmh: Current limit on the VSL grid, km/h.
    """
    joint = available_actions(has_onramp, speed_limit_kmh)
    if kind == 'vsl':
        keep = [a for a in joint if ACTIONS[a].red_s == 0.0 and not ACTIONS[a].lc_on]
    elif kind == 'rm':
        keep = [a for a in joint if ACTIONS[a].vsl_change_kmh == 0 and not ACTIONS[a].lc_on]
    elif kind == 'lc':
        keep = [a for a in joint if ACTIONS[a].vsl_change_kmh == 0 and ACTIONS[a].red_s == 0.0]
    else:
        raise ValueError(f'unknown sub-agent {kind!r}; known: {", ".join(SUB_AGENTS)}')
    return tuple(keep)


def compose(vsl_action: int, rm_action: int, lc_action: int) -> int:
    """Joint action of the three sub-agents' choices (VSL change, red time, LC advice)."""
    return action_index(ACTIONS[vsl_action].vsl_change_kmh, ACTIONS[rm_action].red_s,
                        ACTIONS[lc_action].lc_on)


class UncoordinatedController:
    """Runner controller of the three sub-agents (the paper's QL without coordination).

    Args:
        agents: One :class:`QAgent` per sub-agent name in :data:`SUB_AGENTS`; every table's
            spec must exclude the arterial variables.
        config: Agent parameters (v_f, w_r, C_b of the reward).
        learning: Explore (each agent epsilon-greedy with its own generator) and record
            transitions; False: greedy.

    Attributes:
        transitions: Per sub-agent, the transitions recorded since :meth:`reset`.
        rewards: The section rewards recorded (one per section and cycle).
    """

    name = 'ql_uncoordinated'

    def __init__(self, agents: Mapping[str, QAgent], config: AgentConfig, *,
                 learning: bool = False):
        if set(agents) != set(SUB_AGENTS):
            raise ValueError(f'need exactly the sub-agents {SUB_AGENTS}, got {sorted(agents)}')
        for kind, agent in agents.items():
            if agent.table.spec.include_arterial:
                raise ValueError(f'sub-agent {kind!r}: its table includes the arterial '
                                 'variables; the uncoordinated agents must not')
        self.agents = dict(agents)
        self.config = config
        self.learning = learning
        self.spec = agents['vsl'].table.spec
        self.transitions: Dict[str, List[Transition]] = {k: [] for k in SUB_AGENTS}
        self.rewards: List[float] = []
        self._onramp: Dict[int, bool] = {}
        self._warmup_s = 0.0
        self._limits: Dict[int, float] = {}
        self._previous: Dict[int, Tuple[Tuple[int, ...], Dict[str, int], float]] = {}

    def reset(self, layout: ControlLayout) -> None:
        """Start a run: the sections (on-ramps) and the warm-up; clears all memory."""
        self._onramp = {s.index: s.has_onramp for s in layout.sections}
        self._warmup_s = layout.warmup_s
        self._limits = {}
        self._previous = {}
        self.transitions = {k: [] for k in SUB_AGENTS}
        self.rewards = []

    def state(self, reading) -> Tuple[int, ...]:
        """Discretised state of a section: (rho, q_net, w_o, n_c); no arterial variable."""
        return self.spec.discretise(build_observation(reading, None))

    def act(self, time_s: float, sections, intersections=(), signals=()) -> Commands:
        """Commands for the next cycle; ``intersections`` and ``signals`` are not read."""
        if time_s + 1e-9 < self._warmup_s:
            return Commands()
        commands = {}
        for reading in sections:
            i = reading.index
            if i not in self._onramp:
                raise ValueError(f'section {i} is not in the layout given to reset()')
            state = self.state(reading)
            limit = self._limits.get(i)
            if limit is None:
                limit = snap_speed_limit_kmh(float(reading.speed_limit_kmh))
            available = {k: sub_actions(k, self._onramp[i], limit) for k in SUB_AGENTS}
            if self.learning:
                self._record(i, reading, state, available)
                chosen = {k: self.agents[k].act(state, available[k]) for k in SUB_AGENTS}
            else:
                chosen = {k: self.agents[k].greedy(state, available[k]) for k in SUB_AGENTS}
            joint = compose(chosen['vsl'], chosen['rm'], chosen['lc'])
            command = action_command(joint, limit, self._onramp[i])
            self._limits[i] = command.speed_limit_kmh
            self._previous[i] = (state, chosen, float(time_s))
            commands[i] = command
        incident = any(r.closed_lanes > 0 for r in sections)
        return Commands(sections=commands, incident_lc_advice=incident)

    def _record(self, i: int, reading, state, available: Mapping[str, Tuple[int, ...]]):
        previous = self._previous.get(i)
        r = due_reward(previous, reading, self._warmup_s, self.config)
        if r is None:
            return
        prev_state, prev_actions, _ = previous
        self.rewards.append(r)
        for kind in SUB_AGENTS:
            if kind != 'vsl' and not self._onramp[i]:
                continue  # no on-ramp: the RM and LC agents have no choice, nothing to learn
            self.transitions[kind].append(
                Transition(prev_state, prev_actions[kind], r, state, available[kind]))


def load_uncoordinated(directory: Optional[Path] = None,
                       config: Optional[AgentConfig] = None) -> UncoordinatedController:
    """A greedy controller from the three saved tables in ``directory`` (default: shipped).

    Raises:
        FileNotFoundError: A table file is missing (the message names it).
        QTableError: A table is corrupt or made for another state spec.
    """
    from ftc_ros.agent_config import load_agent_config
    from ftc_ros.qtable_io import load_qtable
    config = dataclasses.replace(config or load_agent_config(), coordinated=False)
    agents = {}
    for kind, path in table_paths(directory).items():
        if not path.is_file():
            raise FileNotFoundError(f'{path}: no such Q-table file (sub-agent {kind!r} of '
                                    "ql_uncoordinated; make it with 'train_agent "
                                    "--uncoordinated')")
        loaded = load_qtable(path, expected_spec=config.spec())
        agents[kind] = QAgent(loaded.table, np.random.default_rng(0))
    return UncoordinatedController(agents, config)


# -- Training ------------------------------------------------------------------------------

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
    transitions: Mapping[str, Tuple[Transition, ...]]
    rewards: Tuple[float, ...]
    wall_s: float


def run_sub_episode(task: SubEpisodeTask) -> SubEpisodeResult:
    """Run one exploring, non-learning episode of the three sub-agents (needs SUMO)."""
    from ftc_ros.training import _EXPLORATION_SALT
    from sim_ros.network import load_network
    from sim_ros.runner import run
    from sim_ros.scenario import load_scenarios, realise

    started = time.monotonic()
    book = task.book if task.book is not None else load_scenarios()
    plan = realise(task.scenario, task.seed)
    agents = {k: QAgent(task.tables[k],
                        np.random.default_rng([task.seed, _EXPLORATION_SALT, n]))
              for n, k in enumerate(SUB_AGENTS)}
    controller = UncoordinatedController(agents, task.config, learning=True)
    run(plan, controller, book=book, net=load_network(plan.scenario.network))
    return SubEpisodeResult(task.episode, task.seed, plan.demand_factor,
                            plan.incident is not None,
                            {k: tuple(v) for k, v in controller.transitions.items()},
                            tuple(controller.rewards), time.monotonic() - started)


def train_uncoordinated(config: AgentConfig, episodes: int, *, seed: int, workers: int = 1,
                        tables: Optional[Mapping[str, QTable]] = None, episodes_done: int = 0,
                        scenario=None, book=None, out_dir: Optional[Path] = None,
                        prior_wall_s: float = 0.0, progress: bool = False,
                        runner=run_sub_episode) -> Tuple[Dict[str, QTable], dict]:
    """Train the three sub-agents like :func:`ftc_ros.training.train` trains the joint one.

    Same episode seeds (:func:`ftc_ros.training.episode_seed`), same batches of
    ``config.batch_episodes`` on frozen tables, transitions applied in episode order; with
    ``out_dir`` the three tables are saved atomically after every batch.

    Returns:
        (tables by sub-agent, metadata of the last save).
    """

    from ftc_ros.qtable_io import save_qtable
    from ftc_ros.training import episode_batches, episode_seed
    from sim_ros.network import load_network
    from sim_ros.scenario import load_scenarios

    if episodes < 1 or workers < 1:
        raise ValueError(f'episodes and workers must be >= 1, got {episodes} and {workers}')
    config = dataclasses.replace(config, coordinated=False)
    book = book if book is not None else load_scenarios()
    scenario = scenario if scenario is not None else book.get(config.scenario)
    if tables is None:
        tables = {k: QTable(config.spec(), config.gamma, config.tolerance) for k in SUB_AGENTS}
    tables = dict(tables)
    learners = {k: QAgent(t, np.random.default_rng(seed)) for k, t in tables.items()}
    load_network(scenario.network)
    started = time.monotonic()
    rewards_per_batch: List[Optional[float]] = []
    metadata: dict = {}

    def batch_tasks(start: int, stop: int) -> List[SubEpisodeTask]:
        frozen = {k: t.copy() for k, t in tables.items()}
        return [SubEpisodeTask(e, episode_seed(seed, e), frozen, config, scenario, book)
                for e in range(start, stop)]

    for tasks, results in episode_batches(
            batch_tasks, episodes_done, episodes_done + episodes, config.batch_episodes,
            runner, workers, desc='train_agent --uncoordinated' if progress else None):
        for kind in SUB_AGENTS:
            learners[kind].apply_transitions([tr for r in results
                                              for tr in r.transitions[kind]])
        rewards = [x for r in results for x in r.rewards]
        mean = float(np.mean(rewards)) if rewards else None
        rewards_per_batch.append(mean)
        done = tasks[-1].episode + 1
        metadata = dict(
            trainer='ftc_ros.uncoordinated', seed=int(seed), episodes=int(done),
            budget=dict(episodes_this_run=int(episodes),
                        batch_episodes=config.batch_episodes),
            scenario=dataclasses.asdict(scenario) if dataclasses.is_dataclass(scenario)
            else str(scenario),
            mean_reward_per_batch=rewards_per_batch,
            wall_time_s=float(prior_wall_s + time.monotonic() - started),
            agent=dict(gamma=config.gamma, free_flow_speed_kmh=config.free_flow_speed_kmh,
                       reference_queue_m=config.reference_queue_m,
                       capacity_no_incident_veh_h=config.capacity_no_incident_veh_h,
                       capacity_incident_veh_h=config.capacity_incident_veh_h,
                       coordinated=False, config_file=config.path))
        if out_dir is not None:
            for kind, path in table_paths(out_dir).items():
                conv = tables[kind].convergence_report(config.window).as_dict()
                save_qtable(path, tables[kind], dict(metadata, sub_agent=kind,
                                                     convergence=conv))
    return tables, metadata
