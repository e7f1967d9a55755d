"""Q-learning without coordination: three separate sub-agents (VSL, LC, RM), one table each.

The paper's baseline 3: the coordinated agent's learning algorithm
(:mod:`ftc_ros.agent.qlearning`), but three independent learners, each choosing one action
variable (:func:`sub_actions`, joined into one joint command by :func:`compose`), on a state
without the arterial variables (``DiscretisationSpec(include_arterial=False)``), each
rewarded with the section's R.  :class:`UncoordinatedController` runs them (it never reads
the signal state); :func:`load_uncoordinated` loads the three
``qtable_uncoordinated_<vsl|rm|lc>.npz`` tables.

Units as in :mod:`ftc_ros.agent.mdp` (km/h, s, veh/h, veh/km).  See docs/BASELINES.md.
"""
from __future__ import annotations

from collections.abc import Mapping
import dataclasses
from pathlib import Path

import numpy as np

from ftc_contracts.control import Commands, ControlLayout
from ftc_ros.agent.config import AgentConfig, load_agent_config
from ftc_ros.agent.controller import (FallbackScope, action_command, build_observation,
                                      due_reward, snap_speed_limit_kmh, with_fallback)
from ftc_ros.agent.mdp import ACTIONS, action_index, available_actions
from ftc_ros.agent.qlearning import QAgent, Transition
from ftc_ros.agent.qtable_io import load_qtable
from ftc_ros.baselines.feedback_config import load_fallback

#: The sub-agents, in the order their exploration generators are salted.
SUB_AGENTS: tuple[str, ...] = ('vsl', 'rm', 'lc')
#: The SectionCommand field each sub-agent decides (what a fallback law replaces).
COMMAND_FIELD = {'vsl': 'speed_limit_kmh', 'rm': 'ramp_red_s', 'lc': 'lc_advice'}
#: Shipped table folder (inside the package) and file name pattern.
DATA_DIR = Path(__file__).resolve().parent.parent / 'data'
FILE_PATTERN = 'qtable_uncoordinated_{}.npz'


def table_paths(directory: Path | None = None) -> dict[str, Path]:
    """The three table files in ``directory`` (default: the shipped ``ftc_ros/data``)."""
    folder = Path(directory) if directory is not None else DATA_DIR
    return {kind: folder / FILE_PATTERN.format(kind) for kind in SUB_AGENTS}


def sub_actions(kind: str, has_onramp: bool, speed_limit_kmh: float) -> tuple[int, ...]:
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
        fallback: As for :class:`ftc_ros.agent.controller.QLearningController`, per
            sub-agent: the field a sub-agent decides comes from the law where that
            sub-agent's table has no evidence for the state.

    Attributes:
        transitions: Per sub-agent, the transitions recorded since :meth:`reset`.
        rewards: The section rewards recorded (one per section and cycle).
    """

    name = 'ql_uncoordinated'

    def __init__(self, agents: Mapping[str, QAgent], config: AgentConfig, *,
                 learning: bool = False, fallback=None):
        if set(agents) != set(SUB_AGENTS):
            raise ValueError(f'need exactly the sub-agents {SUB_AGENTS}, got {sorted(agents)}')
        for kind, agent in agents.items():
            if agent.table.spec.include_arterial:
                raise ValueError(f'sub-agent {kind!r}: its table includes the arterial '
                                 'variables; the uncoordinated agents must not')
        self.agents = dict(agents)
        self.config = config
        self.learning = learning
        self.fallback = fallback
        self.spec = agents['vsl'].table.spec
        self.transitions: dict[str, list[Transition]] = {k: [] for k in SUB_AGENTS}
        self.rewards: list[float] = []
        self._onramp: dict[int, bool] = {}
        self._warmup_s = 0.0
        self._limits: dict[int, float] = {}
        self._previous: dict[int, tuple[tuple[int, ...], dict[str, int], float]] = {}
        self._scope = FallbackScope(config.fallback_scope,
                                    config.upstream_vsl.critical_density_veh_km_lane)

    def reset(self, layout: ControlLayout) -> None:
        """Start a run: the sections (on-ramps) and the warm-up; clears all memory."""
        self._onramp = {s.index: s.has_onramp for s in layout.sections}
        self._warmup_s = layout.warmup_s
        if self.fallback is not None:
            self.fallback.reset(layout)
        self._limits = {}
        self._previous = {}
        self._scope.reset(layout)
        self.transitions = {k: [] for k in SUB_AGENTS}
        self.rewards = []

    def state(self, reading) -> tuple[int, ...]:
        """Discretised state of a section: (rho, q_net, w_o, n_c); no arterial variable."""
        return self.spec.discretise(build_observation(reading, None))

    def act(self, time_s: float, sections, intersections=(), signals=()) -> Commands:
        """Commands for the next cycle; ``intersections`` and ``signals`` are not read."""
        if time_s + 1e-9 < self._warmup_s:
            return Commands()
        self._scope.update(sections)
        law = None
        if self.fallback is not None and not self.learning:
            law = self.fallback.act(time_s, sections, intersections, signals).sections
        commands = {}
        for reading in sections:
            i = reading.index
            state = self.state(reading)
            limit = self._limits.get(i)
            if limit is None:
                limit = snap_speed_limit_kmh(float(reading.speed_limit_kmh))
            available = {k: sub_actions(k, self._onramp[i], limit) for k in SUB_AGENTS}
            if self.learning:
                self._record(i, reading, state, available)
                chosen = {k: self.agents[k].act(state, available[k]) for k in SUB_AGENTS}
            else:
                chosen = {k: self.agents[k].greedy(state, available[k],
                                                   self.config.deploy_min_visits)
                          for k in SUB_AGENTS}
            joint = compose(chosen['vsl'], chosen['rm'], chosen['lc'])
            command = action_command(joint, limit, self._onramp[i])
            if law is not None:
                m = self.config.deploy_min_visits
                unknown = [COMMAND_FIELD[k] for k in SUB_AGENTS
                           if not self.agents[k].known(state, available[k], m)] \
                    if self._scope.allows(i, law.get(i)) else []
                command = with_fallback(command, law.get(i), unknown)
                self.fallback.follow(i, command)
            self._limits[i] = command.speed_limit_kmh
            self._previous[i] = (state, chosen, float(time_s))
            commands[i] = command
        incident = any(r.closed_lanes > 0 for r in sections)
        return Commands(sections=commands, incident_lc_advice=incident)

    def _record(self, i: int, reading, state, available: Mapping[str, tuple[int, ...]]):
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


def load_uncoordinated(directory: Path | None = None, config: AgentConfig | None = None,
                       feedback_path: Path | str | None = None) -> UncoordinatedController:
    """A greedy controller from the three saved tables in ``directory`` (default: shipped),
    with ``config`` (default: ``config/agent.yaml``) and the law to fall back on from
    ``feedback_path`` (default: ``config/feedback.yaml``).

    Raises:
        FileNotFoundError: A table file is missing (the message names it).
        QTableError: A table is corrupt or made for another state spec.
    """
    config = dataclasses.replace(config or load_agent_config(), coordinated=False)
    agents = {}
    for kind, path in table_paths(directory).items():
        if not path.is_file():
            raise FileNotFoundError(f'{path}: no such Q-table file (sub-agent {kind!r} of '
                                    "ql_uncoordinated; make it with 'train_agent "
                                    "--uncoordinated')")
        loaded = load_qtable(path, expected_spec=config.spec())
        agents[kind] = QAgent(loaded.table, np.random.default_rng(0))
    return UncoordinatedController(agents, config,
                                   fallback=load_fallback(config, feedback_path))
