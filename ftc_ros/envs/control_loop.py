"""The loop the environments share: one SUMO episode, one control cycle per step.

:class:`ControlLoop` runs a scenario of ``config/scenarios.yaml`` over the simulator seam
(:class:`sim_ros.runner.Episode`) the way :func:`sim_ros.runner.run` runs a training
episode (:func:`ftc_ros.training.coordinated.run_episode`): the signal planner, the warm-up
without control, then per control cycle the readings, each section's state, and the
commands of a :class:`~ftc_ros.agent.controller.QLearningController` whose choices are the
caller's.  So an environment measures, bins, rewards and acts exactly as the agent does in
training, evaluation and behind the agent node (docs/ENVS.md).

libsumo runs one simulation per process: one :class:`ControlLoop` at a time holds it, from
its first :meth:`ControlLoop.start` to :meth:`ControlLoop.close` (the seam's rule,
:class:`sim_ros.sumo_seam.SumoBusyError`); starting a second raises :class:`RuntimeError`.

Units: time s, speed km/h, flows veh/h, density veh/km, queue m.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
import numbers
from typing import Any
import warnings

import numpy as np

from ftc_contracts.readings import IntersectionReading, SectionReading
from ftc_ros.agent.config import AgentConfig, load_agent_config
from ftc_ros.agent.controller import (QLearningController, build_observation, section_reward,
                                      snap_speed_limit_kmh)
from ftc_ros.agent.mdp import N_ACTIONS, DiscretisationSpec, SectionObservation, available_actions
from ftc_ros.agent.qlearning import QAgent, QTable
from ftc_ros.training.seeds import episode_seed
from sim_ros.network import load_network
from sim_ros.runner import Episode, RunSetup, apply_commands, control_layout, signal_control
from sim_ros.scenario import RunPlan, Scenario, ScenarioBook, load_scenarios, realise
from sim_ros.sumo_seam import SEED_LIMIT, SumoBusyError


@dataclass(frozen=True)
class SectionStep:
    """What the agent of one section gets at the end of a control cycle.

    Attributes:
        index: Section number, 1-based from upstream.
        state: Bin indices of the state, in ``DiscretisationSpec.state_fields`` order.
        observation: The raw observation those bins come from.
        available: Indices of the joint actions available now, ascending (they depend on
            the section's current limit and on whether it has an on-ramp).
        reward: R in [0, 1] of the cycle just simulated, owed to the action of the step
            before; None where none is owed: the first observation of an episode, or a
            cycle without demand (d = 0, R undefined), which training does not learn from.
    """

    index: int
    state: tuple[int, ...]
    observation: SectionObservation
    available: tuple[int, ...]
    reward: float | None


class _CallerChoice(QAgent):
    """The controller's agent inside an environment: it answers with the caller's action.

    The controller asks once per section, in reading order; each answer is checked against
    the state and the available set the environment reported for that section.
    """

    def __init__(self, spec: DiscretisationSpec):
        super().__init__(QTable(spec), np.random.default_rng(0))  # never draws
        self._pending: list[tuple[tuple[int, ...], tuple[int, ...], int]] = []

    def expect(self, steps: Sequence[SectionStep], actions: Sequence[int]) -> None:
        self._pending = [(s.state, s.available, a) for s, a in zip(steps, actions)]

    def greedy(self, state: Sequence[int], available: Sequence[int],
               min_visits: int = 0) -> int:
        """The caller's action for this section (``min_visits`` does not apply: the
        environment's caller chooses)."""
        if not self._pending:
            raise RuntimeError('ftc_ros.envs: the controller asks for more actions than '
                               'there are sections')
        expected_state, expected_available, action = self._pending.pop(0)
        if tuple(state) != expected_state or tuple(available) != expected_available:
            raise RuntimeError('ftc_ros.envs: the controller sees another state or action '
                               f'set ({tuple(state)}, {tuple(available)}) than the '
                               f'environment reported ({expected_state}, '
                               f'{expected_available})')
        return action

    act = greedy

    def check_done(self) -> None:
        if self._pending:
            raise RuntimeError(f'ftc_ros.envs: {len(self._pending)} chosen actions were not '
                               'asked for by the controller')


class EpisodeSeeds:
    """Which seed each episode runs with, as ``train_agent --seed S`` draws them.

    ``next(S)`` starts the sequence of training seed S: episode e of it runs with
    :func:`ftc_ros.training.seeds.episode_seed` (S, e), which fixes the demand level, the
    incident draw (:func:`sim_ros.scenario.realise`), the demand and SUMO's seed.
    ``next()`` without a seed goes on to the next episode; before any seed, a training seed
    is drawn from fresh entropy.
    """

    def __init__(self):
        self.training_seed: int | None = None
        self.episode = 0

    def next(self, seed: int | None = None, options: Mapping | None = None) -> int:
        """The seed of the next episode.

        Args:
            seed: A training seed (an integer >= 0) to start from; None: the next episode.
            options: ``{'episode_seed': s}`` runs this one episode with seed s itself (as
                ``run_scenario --seed s`` and the evaluation do; 0 <= s < 2**31, SUMO's
                seeds), leaving the sequence as it is.  Other keys are ignored, with a
                warning naming them (a misspelt ``episode_seed`` would run another
                episode; API checkers pass keys of their own).

        Raises:
            ValueError: A seed out of range.
        """
        unknown = sorted(str(k) for k in (options or {}) if k != 'episode_seed')
        if unknown:
            warnings.warn(f"reset options {unknown} ignored; the one option is "
                          "'episode_seed'", stacklevel=3)
        if seed is not None:
            self.training_seed, self.episode = _seed('seed', seed), 0
        elif self.training_seed is None:
            self.training_seed = int(np.random.SeedSequence().generate_state(1)[0] >> 1)
        if options and options.get('episode_seed') is not None:
            return _seed("options['episode_seed']", options['episode_seed'], SEED_LIMIT)
        self.episode += 1
        return episode_seed(self.training_seed, self.episode - 1)

    def start(self, start: Callable[[int], Any], seed: int | None = None,
              options: Mapping | None = None) -> Any:
        """``start(self.next(seed, options))``; a start that raises (another simulation of
        the process is running) leaves the episode to come the same: the reset after it
        runs the episode this one would have (a training seed given stays given)."""
        drawn = self.next(seed, options)
        try:
            return start(drawn)
        except BaseException:
            if not (options and options.get('episode_seed') is not None):
                self.episode -= 1
            raise


def _seed(name: str, value, limit: int | None = None) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) \
            or value < 0 or (limit is not None and value >= limit):
        bound = '>= 0' if limit is None else 'in [0, 2**31)'
        raise ValueError(f'{name} must be an integer {bound}, got {value!r}')
    return int(value)


class ControlLoop:
    """One scenario's episodes over the seam, one control cycle per :meth:`step`.

    Args:
        scenario: The scenario to run (``ScenarioBook.get(name)``, or a
            ``dataclasses.replace`` of one, e.g. shorter).
        book: The scenario book (simulation settings: step, control period, drivers).
        config: Agent parameters (state bins, reward constants, the upstream sign).

    Construction starts no SUMO; :meth:`start` does.
    """

    def __init__(self, scenario: Scenario, book: ScenarioBook, config: AgentConfig):
        self.scenario = scenario
        self.book = book
        self.config = config
        self.spec = config.spec()
        self.net = load_network(scenario.network, path=self.book.networks_file)
        #: the sections, upstream first (``sim_ros.network`` layout)
        self.sections = tuple(self.net.layout.sections)
        self._choice = _CallerChoice(self.spec)
        self._controller = QLearningController(self._choice, config)
        self._episode: Episode | None = None
        self._signals = None
        self._layout = None
        self._readings: tuple[list[SectionReading], list[IntersectionReading]] = ([], [])
        #: the realised scenario of the running episode (None before the first)
        self.plan: RunPlan | None = None
        #: the last step's per-section view
        self.steps: tuple[SectionStep, ...] = ()

    def describe(self) -> str:
        """Scenario and network, for messages."""
        return f'scenario {self.scenario.name!r} on network {self.scenario.network!r}'

    @property
    def control_period_s(self) -> float:
        """Simulated time of one step: the control cycle T of the scenario book, s."""
        return float(self.book.settings.control_period_s)

    @property
    def done(self) -> bool:
        """True once the episode has ended (its demand period and any cool-down)."""
        return self._episode is None or self._episode.done

    @property
    def time_s(self) -> float:
        """Simulation time at the end of the last cycle, s."""
        return self._episode.time_s

    def start(self, seed: int) -> tuple[SectionStep, ...]:
        """Start episode ``seed`` and run its warm-up; the first decision's view.

        The run is the training episode of that seed: ``realise(scenario, seed)`` (demand
        level, incident), its demand draw and SUMO's seed.  The controller commands nothing
        before the warm-up ends, so the warm-up runs without it, and the first observation
        is that of the first cycle ending at or after it (rewards None).

        Raises:
            RuntimeError: Another simulation (an environment's, a training or evaluation
                run's) is running in this process.
        """
        self._close_episode()
        self.plan = realise(self.scenario, seed)
        setup = RunSetup(self.plan, self.book, net=self.net, measure=False)
        try:
            self._episode = Episode(setup).open()
        except SumoBusyError as exc:
            raise RuntimeError(
                f'ftc_ros.envs: cannot start {self.describe()}: {exc}. Run several '
                'environments in subprocesses (gymnasium.vector.AsyncVectorEnv with '
                "context='spawn', or one process per PettingZoo env; docs/ENVS.md)") from exc
        sim = self._episode.sim
        self._signals = signal_control(self._episode.setup, sim.net.spec)
        if self._signals is not None:
            self._signals.start(sim)
        layout = control_layout(sim, self.plan)
        self._layout = {s.index: s for s in layout.sections}
        self._controller.reset(layout)
        self._advance()
        while sim.time_s + 1e-9 < self.plan.scenario.warmup_s and not self._episode.done:
            self._advance()
        self.steps = self._observe(rewards=False)
        return self.steps

    def step(self, actions: Mapping[int, int]) -> tuple[SectionStep, ...]:
        """Apply one joint action per section for one control cycle; the new view.

        Args:
            actions: Joint-action index (0..47) by section number.  An action outside the
                section's available set acts as its clamped equivalent (a VSL change beyond
                [60, 100] km/h holds the limit; without an on-ramp the meter and the advice
                stay off), as the controller's command would.

        Raises:
            RuntimeError: No episode running (call :meth:`start`), or it has ended.
            ValueError: A section without an action, or an index outside 0..47.
        """
        self.check_running()
        missing = [s.index for s in self.steps if s.index not in actions]
        if missing:
            raise ValueError(f'no action for section(s) {missing}')
        chosen = [_action(actions[s.index]) for s in self.steps]
        self._choice.expect(self.steps, chosen)
        sim = self._episode.sim
        sections, inters = self._readings
        signals = self._signals.state if self._signals is not None else ()
        apply_commands(sim, self._controller.act(sim.time_s, sections, inters, signals))
        self._choice.check_done()
        self._advance()
        self.steps = self._observe(rewards=True)
        return self.steps

    def check_running(self) -> None:
        """Raise RuntimeError unless an episode is running and has not ended."""
        if self._episode is None:
            raise RuntimeError('ftc_ros.envs: no episode running; call reset() first')
        if self._episode.done:
            raise RuntimeError('ftc_ros.envs: the episode has ended; call reset()')

    def close(self) -> None:
        """Stop SUMO, remove the run's files and free the process's simulation
        (idempotent)."""
        self._close_episode()

    def _close_episode(self) -> None:
        if self._episode is not None:
            episode, self._episode = self._episode, None
            episode.close()

    def _advance(self) -> None:
        """One cycle of the seam, then the signal planner (as :func:`sim_ros.runner.run`)."""
        sections, inters = self._episode.step()
        if self._signals is not None:
            self._signals.step(self._episode.sim, sections, inters)
        self._readings = (sections, inters)

    def _observe(self, *, rewards: bool) -> tuple[SectionStep, ...]:
        """Each section's state, available actions and reward from the last readings, as
        the controller builds them (:meth:`QLearningController.act`)."""
        sections, inters = self._readings
        signals = {s.index: s for s in (self._signals.state if self._signals else ())}
        readings_by = {r.index: r for r in inters}
        out = []
        for reading in sections:
            section = self._layout[reading.index]
            k = section.intersection
            obs = build_observation(reading, signals.get(k), readings_by.get(k))
            limit = snap_speed_limit_kmh(float(reading.speed_limit_kmh))
            out.append(SectionStep(
                index=reading.index, state=self.spec.discretise(obs), observation=obs,
                available=available_actions(section.has_onramp, limit),
                reward=section_reward(reading, self.config) if rewards else None))
        return tuple(out)


def open_loop(scenario: str | Scenario | None, config: AgentConfig | None,
              book: ScenarioBook | None) -> ControlLoop:
    """A :class:`ControlLoop` from a scenario name (or a Scenario; None: the config's
    training scenario), with the shipped ``config/agent.yaml`` and ``config/scenarios.yaml``
    where ``config`` / ``book`` are None.

    Raises:
        ConfigError: An unknown scenario name or a bad config file.
        RuntimeError: Another loop holds this process's SUMO simulation.
    """
    config = config if config is not None else load_agent_config()
    book = book if book is not None else load_scenarios()
    if scenario is None or isinstance(scenario, str):
        scenario = book.get(scenario if scenario is not None else config.scenario)
    return ControlLoop(scenario, book, config)


def check_render_mode(render_mode) -> None:
    """The environments render nothing: only ``render_mode=None`` is accepted.

    Raises:
        ValueError: Any other render mode.
    """
    if render_mode is not None:
        raise ValueError(f'render_mode {render_mode!r}: these environments render nothing '
                         '(render_modes: []); pass None')


def _action(action) -> int:
    """``action`` as an int: an integer, or a 0-d integer array (as a policy's
    ``predict`` gives for one env)."""
    if isinstance(action, np.ndarray) and action.ndim == 0 \
            and np.issubdtype(action.dtype, np.integer):
        action = action[()]
    if isinstance(action, (bool, np.bool_)) or not isinstance(action, numbers.Integral) \
            or not 0 <= action < N_ACTIONS:
        raise ValueError(f'action {action!r} is not a joint-action index in '
                         f'[0, {N_ACTIONS - 1}]')
    return int(action)
