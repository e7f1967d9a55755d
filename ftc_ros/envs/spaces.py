"""The environments' spaces and what each step hands back for one section.

Observation: the agent's state as bin indices (``'bins'``, a ``MultiDiscrete`` over the
bins of ``DiscretisationSpec.state_values()``: the Q-table's key), or the raw values they
come from (``'raw'``, a float64 ``Box`` in the same order: density veh/km, net flow veh/h,
on-ramp queue m, closed lanes, then with the arterial variables the dominant phase 1..5 and
the estimated demands E, S, W, N in veh/h).  Action: the 48 joint actions of
:data:`ftc_ros.agent.mdp.ACTIONS` (``Discrete(48)``); the available ones come as the mask
``info['action_mask']``.  See docs/ENVS.md.
"""
from __future__ import annotations

import math

from gymnasium import spaces
import numpy as np

from ftc_ros.agent.mdp import CLOSED_LANES_VALUES, N_ACTIONS, PHASE_VALUES, DiscretisationSpec
from sim_ros.scenario import RunPlan

from .control_loop import SectionStep

#: The observation kinds.
OBSERVATIONS = ('bins', 'raw')

#: (low, high) of each raw observation field.
_RAW_BOUNDS = {
    'density_veh_km': (0.0, math.inf),
    'net_flow_veh_h': (-math.inf, math.inf),   # q_i - q_{i+1} + r_i - s_i may be negative
    'onramp_queue_m': (0.0, math.inf),
    'closed_lanes': (float(min(CLOSED_LANES_VALUES)), float(max(CLOSED_LANES_VALUES))),
    'dominant_phase': (float(min(PHASE_VALUES)), float(max(PHASE_VALUES))),
    'demand_e_veh_h': (0.0, math.inf),
    'demand_s_veh_h': (0.0, math.inf),
    'demand_w_veh_h': (0.0, math.inf),
    'demand_n_veh_h': (0.0, math.inf),
}


def _check_kind(observation: str) -> str:
    if observation not in OBSERVATIONS:
        raise ValueError(f'observation must be one of {OBSERVATIONS}, got {observation!r}')
    return observation


def observation_space(spec: DiscretisationSpec, observation: str = 'bins') -> spaces.Space:
    """The observation space of one section's agent.

    Args:
        spec: The state discretisation (the agent config's ``spec()``).
        observation: ``'bins'`` (bin indices) or ``'raw'`` (the values, float64).
    """
    if _check_kind(observation) == 'bins':
        return spaces.MultiDiscrete([len(v) for v in spec.state_values()], dtype=np.int64)
    low, high = zip(*(_RAW_BOUNDS[name] for name in spec.state_fields))
    return spaces.Box(np.array(low), np.array(high), dtype=np.float64)


def action_space() -> spaces.Discrete:
    """The joint actions, ``Discrete(48)``."""
    return spaces.Discrete(N_ACTIONS)


def encode(step: SectionStep, spec: DiscretisationSpec, observation: str) -> np.ndarray:
    """A section's observation as an element of :func:`observation_space` (a new array)."""
    if observation == 'bins':
        return np.array(step.state, dtype=np.int64)
    return np.array([float(getattr(step.observation, name)) for name in spec.state_fields],
                    dtype=np.float64)


def action_mask(available) -> np.ndarray:
    """The 48-entry int8 mask of the available joint actions."""
    mask = np.zeros(N_ACTIONS, dtype=np.int8)
    mask[list(available)] = 1
    return mask


def step_info(step: SectionStep, time_s: float, seed: int) -> dict:
    """A section's ``info``: ``action_mask``, ``reward_defined`` (False: the reward 0.0 is a
    stand-in, no R is owed; training learns nothing from such a step), ``time_s`` (s, the
    end of the cycle) and ``episode_seed`` (the seed the episode runs with)."""
    return dict(action_mask=action_mask(step.available), reward_defined=step.reward is not None,
                time_s=float(time_s), episode_seed=int(seed))


def reset_info(step: SectionStep, time_s: float, plan: RunPlan) -> dict:
    """:func:`step_info`, plus the episode's draw: ``demand_factor`` and ``incident``
    (whether the incident happens)."""
    return dict(step_info(step, time_s, plan.seed), demand_factor=float(plan.demand_factor),
                incident=plan.incident is not None)
