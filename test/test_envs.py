"""Tests of ftc_ros.envs: the Gymnasium and PettingZoo environments, on real SUMO runs.

Short copies of the training scenarios (4 simulated minutes, 1 min warm-up) keep each
episode near a second of wall time.
"""
import dataclasses
import gc

import gymnasium as gym
from gymnasium.utils.env_checker import check_env
import numpy as np
from pettingzoo.test import parallel_api_test
import pytest

from ftc_ros.agent.config import load_agent_config
from ftc_ros.agent.mdp import N_ACTIONS
from ftc_ros.agent.qlearning import QAgent, QTable, Transition
from ftc_ros.envs import SINGLE_SECTION_ID, CorridorEnv, SingleSectionEnv, parallel_env
from ftc_ros.training.coordinated import train
from ftc_ros.training.loop import TrainingOptions
from ftc_ros.training.seeds import episode_seed, exploration_rng
from sim_ros.scenario import IncidentSpec, realise
from sim_ros.sumo_seam import SumoBusyError, running_simulation

pytestmark = pytest.mark.requires_sumo

ONE_SUMO = 'one SUMO simulation per process'


def short(book, name='training', duration_s=240.0, incident=(90.0, 210.0, 0.5)):
    """Scenario ``name`` shortened: ``duration_s`` s, 60 s warm-up, the incident given."""
    return dataclasses.replace(book.get(name), duration_s=duration_s, warmup_s=60.0,
                               incident=IncidentSpec(*incident) if incident else None)


@pytest.fixture
def envs():
    """``envs(factory, *args, **kw)`` makes an environment and closes it after the test
    (also when it fails, so that the next test finds this process's SUMO free)."""
    made = []

    def make(factory, *args, **kwargs):
        env = factory(*args, **kwargs)
        made.append(env)
        return env
    yield make
    for env in made:
        env.close()


def assert_same_table(a, b):
    for x, y in zip(a.to_arrays(), b.to_arrays()):
        np.testing.assert_array_equal(x, y)


# the raw observations' Box is unbounded (densities, flows, queues have no fixed maximum)
@pytest.mark.filterwarnings('ignore:.*Box observation space m..imum value is .*infinity')
def test_gymnasium_env_checker_passes(book, single_section_net, envs):
    for observation in ('bins', 'raw'):
        env = envs(gym.make, SINGLE_SECTION_ID, scenario=short(book), book=book,
                   observation=observation)
        assert env.unwrapped.spec is not None   # so check_env checks the seeded determinism
        assert env.action_space == gym.spaces.Discrete(N_ACTIONS)
        assert env.observation_space.shape == (9,)
        # its close check makes a second env while this one runs (it never resets it)
        check_env(env.unwrapped, skip_render_check=True)
        env.close()
        env.close()


@pytest.mark.filterwarnings("ignore:reset options \\['options'\\] ignored")
def test_pettingzoo_parallel_api_test_passes(book, corridor_net, envs):
    env = envs(parallel_env, short(book, 'corridor_training', duration_s=150.0,
                                   incident=None), book=book)
    assert env.possible_agents == [f'section_{i}' for i in range(1, 7)]
    parallel_api_test(env, num_cycles=1000)
    assert env.agents == []
    obs, infos = env.reset(seed=1)
    masks = {a: int(info['action_mask'].sum()) for a, info in infos.items()}
    assert masks['section_1'] == 32 and masks['section_6'] == 2  # at 100 km/h; no on-ramp


def episode_trace(env, rng, seed=None):
    """Observations, rewards and infos' seeds of one episode with random actions (any of
    the 48, the unavailable ones included)."""
    obs, info = env.reset(seed=seed)
    trace = [(obs.tolist(), info['episode_seed'], info['demand_factor'], info['incident'])]
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(int(rng.integers(N_ACTIONS)))
        trace.append((obs.tolist(), reward, info['reward_defined'], info['time_s']))
        done = terminated or truncated
    return trace


def test_a_seeded_episode_is_reproducible(book, single_section_net, envs):
    scenario = short(book)
    env = envs(SingleSectionEnv, scenario, book=book)
    assert env.control_period_s == book.settings.control_period_s == 30.0
    first = [episode_trace(env, np.random.default_rng(0), seed=7),
             episode_trace(env, np.random.default_rng(1))]
    again = [episode_trace(env, np.random.default_rng(0), seed=7),
             episode_trace(env, np.random.default_rng(1))]
    assert first == again
    for e, trace in enumerate(first):   # episode e of training seed 7, as train_agent runs it
        plan = realise(scenario, episode_seed(7, e))
        assert trace[0][1:] == (plan.seed, plan.demand_factor, plan.incident is not None)
        assert [step[3] for step in trace[1:]] == [90.0, 120.0, 150.0, 180.0, 210.0, 240.0]
    assert first[0] != first[1]
    _, info = env.reset(options={'episode_seed': 12})
    assert info['episode_seed'] == 12


def explore_and_learn(config, seed, episodes, run_episode):
    """The project's Q-learner as train() runs it, fed by an environment: each batch of
    ``config.batch_episodes`` episodes explores a frozen copy of the table, with episode e's
    generator ``exploration_rng(episode_seed(seed, e))``; the learner then applies the
    batch's transitions in episode order.  ``run_episode(e, agent)`` returns the episode's
    transitions."""
    table = QTable(config.spec(), config.gamma, config.tolerance)
    learner = QAgent(table, np.random.default_rng(seed))
    for start in range(0, episodes, config.batch_episodes):
        frozen = table.copy()
        batch = []
        for e in range(start, min(start + config.batch_episodes, episodes)):
            batch += run_episode(e, QAgent(frozen, exploration_rng(episode_seed(seed, e))))
        learner.apply_transitions(batch)
    return table


def test_learning_through_the_env_gives_train_agents_table(book, single_section_net, envs):
    config = dataclasses.replace(load_agent_config(), batch_episodes=2)
    scenario = short(book)
    # batches [0, 1] and [2] (the last explores a learnt table); incident in episode 1 only
    seed, episodes = 3, 3
    env = envs(SingleSectionEnv, scenario, book=book, config=config)

    def run_episode(e, agent):
        obs, info = env.reset(seed=seed) if e == 0 else env.reset()
        assert info['episode_seed'] == episode_seed(seed, e)
        state, available = tuple(obs), np.flatnonzero(info['action_mask'])
        transitions, done = [], False
        while not done:
            action = agent.act(state, available)
            obs, reward, terminated, truncated, info = env.step(action)
            next_state, next_available = tuple(obs), np.flatnonzero(info['action_mask'])
            if info['reward_defined']:
                transitions.append(Transition(state, action, reward, next_state,
                                              next_available))
            state, available = next_state, next_available
            done = terminated or truncated
        return transitions

    through_env = explore_and_learn(config, seed, episodes, run_episode)
    env.close()
    trained = train(config, TrainingOptions(episodes, seed, scenario=scenario, book=book))
    assert len(trained.table) > 0
    assert_same_table(through_env, trained.table)


def test_learning_through_the_corridor_env_gives_train_agents_table(book, corridor_net, envs):
    config = load_agent_config()
    scenario = short(book, 'corridor_training', duration_s=210.0, incident=(90.0, 180.0, 1.0))
    seed = 2
    env = envs(parallel_env, scenario, book=book, config=config)

    def run_episode(e, agent):
        obs, infos = env.reset(seed=seed)
        transitions = []
        while env.agents:
            # the sections in corridor order, as the controller asks the one agent
            actions = {a: agent.act(tuple(obs[a]), np.flatnonzero(infos[a]['action_mask']))
                       for a in env.agents}
            new_obs, rewards, _, _, new_infos = env.step(actions)
            transitions += [Transition(tuple(obs[a]), actions[a], rewards[a],
                                       tuple(new_obs[a]),
                                       np.flatnonzero(new_infos[a]['action_mask']))
                            for a in actions if new_infos[a]['reward_defined']]
            obs, infos = new_obs, new_infos
        return transitions

    through_env = explore_and_learn(config, seed, 1, run_episode)
    env.close()
    trained = train(config, TrainingOptions(1, seed, scenario=scenario, book=book))
    assert len(trained.table) > 0
    assert_same_table(through_env, trained.table)


def test_a_second_simulation_in_the_process_is_refused(book, single_section_net,
                                                       corridor_net, envs):
    scenario = short(book)
    first = envs(SingleSectionEnv, scenario, book=book)
    other = envs(SingleSectionEnv, scenario, book=book)   # constructing starts no SUMO
    corridor = envs(CorridorEnv, book=book)
    first.reset(seed=1)
    with pytest.raises(RuntimeError, match=ONE_SUMO) as refused:
        other.reset(seed=1)
    assert 'AsyncVectorEnv' in str(refused.value) and "'single_section'" in str(refused.value)
    with pytest.raises(RuntimeError, match=ONE_SUMO):
        corridor.reset(seed=1)
    # nor may a training run in this process replace the env's simulation under it
    with pytest.raises(SumoBusyError, match=ONE_SUMO):
        train(load_agent_config(), TrainingOptions(1, 9, scenario=scenario, book=book))
    first.step(0)               # the first one still runs
    with pytest.raises(RuntimeError, match=ONE_SUMO):
        other.reset()           # refused again: neither refusal used up an episode
    first.close()
    _, info = other.reset()
    assert info['episode_seed'] == episode_seed(1, 0)
    assert other.render() is None and corridor.render() is None   # Gymnasium's convention
    other.close()
    second = envs(parallel_env, short(book, 'corridor_training', incident=None), book=book)
    second.reset(seed=1)
    second.close()
    assert second.agents == []
    with pytest.raises(RuntimeError, match='call reset'):
        second.step({})
    with pytest.raises(ValueError, match='6 freeway sections'):
        SingleSectionEnv('corridor_training', book=book)
    envs(SingleSectionEnv, scenario, book=book).reset(seed=1)   # the refusals freed SUMO


def test_a_dropped_env_frees_sumo_and_its_run_folder(book, single_section_net, envs):
    scenario = short(book)

    def run_and_drop():
        env = SingleSectionEnv(scenario, book=book)
        env.reset(seed=2)
        env.step(0)
        run_dir = env.unwrapped._loop._episode.sim.run_dir
        assert running_simulation() is not None and run_dir.is_dir()
        with pytest.raises(ValueError, match='action 99'):
            env.step(99)         # a user's bug: the env is never closed
        return run_dir

    run_dir = run_and_drop()
    gc.collect()
    assert running_simulation() is None and not run_dir.exists()
    envs(SingleSectionEnv, scenario, book=book).reset(seed=2)


def test_reset_options_seeds_actions_and_render_mode_are_checked(book, single_section_net,
                                                                  envs):
    env = envs(SingleSectionEnv, short(book), book=book)
    with pytest.warns(UserWarning, match="'episode_seeds'.*ignored"):
        env.reset(options={'episode_seeds': 5})
    with pytest.raises(ValueError, match=r"options\['episode_seed'\] must be an integer in"):
        env.reset(options={'episode_seed': 2 ** 31})
    env.reset(seed=2 ** 40)             # a training seed of any size; SUMO's are derived
    _, info = env.reset(options={'episode_seed': 2 ** 31 - 1})
    assert info['episode_seed'] == 2 ** 31 - 1
    obs, *_ = env.step(np.array(3))     # a 0-d integer array, as a policy's predict gives
    assert env.observation_space.contains(obs)
    for bad in (np.array(3.0), np.array([3]), 3.0, True):
        with pytest.raises(ValueError, match='joint-action index'):
            env.step(bad)
    with pytest.raises(ValueError, match='render'):
        SingleSectionEnv(short(book), book=book, render_mode='rgb_array')
    assert SingleSectionEnv(short(book), book=book, render_mode=None).render_mode is None


def test_several_envs_run_as_a_subprocess_vector_env(book, single_section_net):
    vec = gym.make_vec(SINGLE_SECTION_ID, num_envs=2, vectorization_mode='async',
                       vector_kwargs={'context': 'spawn'}, scenario=short(book), book=book)
    try:
        obs, info = vec.reset(seed=3)
        assert obs.shape == (2, 9) and info['action_mask'].shape == (2, N_ACTIONS)
        rewards = []
        for _ in range(2):
            obs, reward, terminated, truncated, info = vec.step(np.zeros(2, dtype=np.int64))
            rewards.append(reward)
        assert reward.shape == (2,) and not truncated.any()
    finally:
        vec.close()
    # each sub-environment is the single environment of its seed (Gymnasium seeds them
    # 3 and 4): the same observations and rewards, step by step
    for i, seed in enumerate((3, 4)):
        env = SingleSectionEnv(short(book), book=book)
        try:
            env.reset(seed=seed)
            for k in range(2):
                alone, r, *_ = env.step(0)
                assert r == rewards[k][i]
            np.testing.assert_array_equal(alone, obs[i])
        finally:
            env.close()
