"""The corridor as a PettingZoo ``ParallelEnv``: one agent per freeway section.

Agents ``section_1`` .. ``section_N`` (upstream first; 6 on the corridor) act together every
control cycle, each with the single-section env's spaces (:mod:`ftc_ros.envs.spaces`): its
own state, the 48 joint actions with its available-action mask in its info (a section
without an on-ramp has only the 3 VSL actions, 2 at a bound), and its own reward R.  The
corridor-wide commands follow the controller, as in every run of the agent: the incident's
lane-change advice while a lane is closed, and the upstream sign's v0 and L0
(docs/AGENT.md).  Incidents and demand levels come from the scenario of
``config/scenarios.yaml``; the default is ``corridor_training``, the evaluation's scenarios
(``high_incident``, ...) run as well.  See docs/ENVS.md.
"""
from __future__ import annotations

from typing import Any

from gymnasium import spaces
import numpy as np
from pettingzoo import ParallelEnv

from ftc_ros.agent.config import AgentConfig
from sim_ros.scenario import Scenario, ScenarioBook

from .control_loop import EpisodeSeeds, check_render_mode, open_loop
from .spaces import action_space, encode, observation_space, reset_info, step_info

#: The corridor's training scenario.
DEFAULT_SCENARIO = 'corridor_training'


class CorridorEnv(ParallelEnv):
    """The corridor's sections as parallel agents over the simulator seam (needs SUMO).

    Seeds as :class:`ftc_ros.envs.SingleSectionEnv`: ``reset(seed=S)`` starts the episodes
    of ``train_agent --scenario <scenario> --seed S``, ``options={'episode_seed': s}`` runs
    the episode of seed s itself (seed s of ``run_scenario`` and the evaluation).

    Args:
        scenario: Scenario name in ``config/scenarios.yaml`` or a Scenario.
        observation: ``'bins'`` or ``'raw'`` (:mod:`ftc_ros.envs.spaces`).
        config: Agent parameters; None reads ``config/agent.yaml``.
        book: Scenario book; None reads ``config/scenarios.yaml``.

        render_mode: None (the env renders nothing).

    Construction starts no SUMO: ``reset`` does, and ``reset`` raises RuntimeError while
    another simulation runs in this process (libsumo runs one per process).

    Raises:
        ValueError: An unknown observation kind or a render mode.
    """

    metadata = {'name': 'ftc_ros_corridor_v0', 'render_modes': [], 'is_parallelizable': True}

    def __init__(self, scenario: str | Scenario = DEFAULT_SCENARIO, *,
                 observation: str = 'bins', config: AgentConfig | None = None,
                 book: ScenarioBook | None = None, render_mode: str | None = None):
        check_render_mode(render_mode)
        self.render_mode = render_mode
        self.observation_kind = observation
        loop = open_loop(scenario, config, book)
        try:
            self._names = {s.index: f'section_{s.index}' for s in loop.sections}
            self.possible_agents = list(self._names.values())
            self.observation_spaces = {a: observation_space(loop.spec, observation)
                                       for a in self.possible_agents}
        except BaseException:
            loop.close()
            raise
        self.action_spaces = {a: action_space() for a in self.possible_agents}
        self.agents: list[str] = []
        self._loop = loop
        self._seeds = EpisodeSeeds()
        #: simulated time of one step, s
        self.control_period_s = loop.control_period_s

    def observation_space(self, agent: str) -> spaces.Space:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start an episode and run its warm-up; every agent's observation and info."""
        steps = self._seeds.start(self._loop.start, seed, options)
        self.agents = list(self.possible_agents)
        loop = self._loop
        return ({self._names[s.index]: encode(s, loop.spec, self.observation_kind)
                 for s in steps},
                {self._names[s.index]: reset_info(s, loop.time_s, loop.plan) for s in steps})

    def step(self, actions: dict[str, int]):
        """Apply every agent's joint action for one control cycle.

        Returns:
            Dicts by agent: observations, rewards (R of the cycle; 0.0 where none is owed,
            with ``info['reward_defined']`` False), terminations (always False),
            truncations (all True once the episode has ended; the agents list is then
            empty) and infos.

        Raises:
            RuntimeError: No episode running (call ``reset()``), or it has ended.
            ValueError: An agent without an action, or an unknown agent.
        """
        self._loop.check_running()
        unknown = sorted(set(actions) - set(self.agents))
        missing = [a for a in self.agents if a not in actions]
        if unknown or missing:
            raise ValueError(f'actions for unknown or finished agents {unknown}, none for '
                             f'{missing}')
        by_index = {i: actions[name] for i, name in self._names.items() if name in actions}
        steps = self._loop.step(by_index)
        loop = self._loop
        done = bool(loop.done)
        names = [self._names[s.index] for s in steps]
        obs = {n: encode(s, loop.spec, self.observation_kind) for n, s in zip(names, steps)}
        rewards = {n: 0.0 if s.reward is None else float(s.reward) for n, s in zip(names, steps)}
        infos = {n: step_info(s, loop.time_s, loop.plan.seed) for n, s in zip(names, steps)}
        if done:
            self.agents = []
        return (obs, rewards, dict.fromkeys(names, False), dict.fromkeys(names, done), infos)

    def render(self) -> None:
        """Nothing to render (``render_mode`` is None): None, as Gymnasium's convention has
        it for an env without a render mode."""
        return None

    def close(self) -> None:
        """Stop SUMO and free this process's simulation for another environment."""
        self.agents = []
        self._loop.close()


def parallel_env(scenario: str | Scenario = DEFAULT_SCENARIO, **kwargs) -> CorridorEnv:
    """The corridor ``ParallelEnv`` (keywords of :class:`CorridorEnv`)."""
    return CorridorEnv(scenario, **kwargs)
