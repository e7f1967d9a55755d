"""``ftc_ros/SingleSection-v0``: the paper's offline training task as a Gymnasium env.

Yuan and Ioannou, subsection "Freeway Traffic Control Agent": one freeway section with its
on-ramp, off-ramp and the intersection beside it (the ``training`` scenario: 30 min, 5 min
warm-up, an incident with probability 0.2, a demand level drawn per episode).

MDP (docs/AGENT.md, docs/ENVS.md):

* step: one control cycle T (``simulation.control_period_s`` of ``config/scenarios.yaml``,
  30 s), starting after the warm-up;
* observation: the state's bin indices (``MultiDiscrete``), or the raw values (``Box``);
* action: one of the 48 joint actions (VSL change, ramp-meter red, LC advice),
  ``Discrete(48)``; ``info['action_mask']`` marks the available ones (32 at a VSL bound,
  3 or 2 without an on-ramp);
* reward: R in [0, 1] of the cycle after the action (``controller.section_reward``);
* an episode ends (``truncated``) with the scenario's demand period or, where the
  scenario has a cool-down, once no vehicle waits to enter (at most ``cooldown_max_s``
  later); it never ``terminates`` (docs/ENVS.md, "End").
"""
from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ftc_ros.agent.config import AgentConfig
from sim_ros.scenario import Scenario, ScenarioBook
from sim_ros.sumo_seam import SEED_LIMIT

from .control_loop import EpisodeSeeds, check_render_mode, open_loop
from .spaces import action_space, encode, observation_space, reset_info, step_info


class SingleSectionEnv(gym.Env):
    """The single-section training task over the simulator seam (needs SUMO).

    ``reset(seed=S)`` starts the episodes of ``train_agent --seed S``: episode e of them
    (the e-th reset since) runs with ``ftc_ros.training.seeds.episode_seed(S, e)``, which
    draws its demand level and incident and seeds SUMO; ``options={'episode_seed': s}``
    runs the episode of seed s itself.

    Args:
        scenario: Scenario name in ``config/scenarios.yaml`` or a Scenario (e.g. a shorter
            ``dataclasses.replace`` of one); None: the agent config's training scenario.
            Its network must have one freeway section.
        observation: ``'bins'`` (bin indices, ``MultiDiscrete``) or ``'raw'`` (the values,
            float64 ``Box``; units in :mod:`ftc_ros.envs.spaces`).
        config: Agent parameters; None reads ``config/agent.yaml``.
        book: Scenario book; None reads ``config/scenarios.yaml``.
        render_mode: None (the env renders nothing; Gymnasium passes it through
            ``gym.make``).

    Construction starts no SUMO: ``reset`` does, and ``reset`` raises RuntimeError while
    another simulation runs in this process (libsumo runs one per process).

    Raises:
        ValueError: The scenario's network has more than one section, an unknown
            observation kind, or a render mode.
    """

    metadata = {'render_modes': []}

    def __init__(self, scenario: str | Scenario | None = None, *, observation: str = 'bins',
                 config: AgentConfig | None = None, book: ScenarioBook | None = None,
                 render_mode: str | None = None):
        check_render_mode(render_mode)
        self.render_mode = render_mode
        self.observation_kind = observation
        loop = open_loop(scenario, config, book)
        try:
            if len(loop.sections) != 1:
                raise ValueError(f'{loop.describe()} has {len(loop.sections)} freeway '
                                 'sections; SingleSectionEnv takes one (the corridor: '
                                 'ftc_ros.envs.parallel_env)')
            self.observation_space = observation_space(loop.spec, observation)
        except BaseException:
            loop.close()
            raise
        self.action_space = action_space()
        self._loop = loop
        self._seeds = EpisodeSeeds()
        #: simulated time of one step, s
        self.control_period_s = loop.control_period_s

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict]:
        """Start an episode and run its warm-up; the first observation and its info
        (``action_mask``, ``episode_seed``, ``demand_factor``, ``incident``, ...)."""
        super().reset(seed=seed)
        if seed is None and self._seeds.training_seed is None:
            seed = int(self.np_random.integers(SEED_LIMIT))   # unseeded: Gymnasium's entropy
        (first,) = self._seeds.start(self._loop.start, seed, options)
        return (encode(first, self._loop.spec, self.observation_kind),
                reset_info(first, self._loop.time_s, self._loop.plan))

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Apply joint action ``action`` for one control cycle.

        Returns:
            (observation, reward, terminated (always False), truncated (the episode has
            ended), info).  The reward is R of the cycle; where none is owed (no demand)
            it is 0.0 and ``info['reward_defined']`` is False.
        """
        section = self._loop.sections[0].index
        (now,) = self._loop.step({section: action})
        reward = 0.0 if now.reward is None else float(now.reward)
        return (encode(now, self._loop.spec, self.observation_kind), reward, False,
                bool(self._loop.done), step_info(now, self._loop.time_s, self._loop.plan.seed))

    def render(self) -> None:
        """Nothing to render (``render_mode`` is None): None, as Gymnasium's convention has
        it for an env without a render mode."""
        return None

    def close(self) -> None:
        """Stop SUMO and free this process's simulation for another environment."""
        self._loop.close()
        super().close()
