"""The seeds of training: one per episode, and the exploration generators' salts.

Episode e of training seed S runs with :func:`episode_seed` (S, e), which fixes the scenario
draw, SUMO's seed and the agent's exploration generator (:func:`exploration_rng`).
"""
from __future__ import annotations

import numpy as np

#: Salt of the exploration generators' seeds (keeps them apart from the scenario draws).
EXPLORATION_SALT = 0xF7C0
#: Salt of the episode seeds.
EPISODE_SALT = 0x7EA1


def episode_seed(training_seed: int, episode: int) -> int:
    """Seed of episode ``episode`` (0-based) of training seed ``training_seed`` (31 bits)."""
    seq = np.random.SeedSequence([int(training_seed), int(episode), EPISODE_SALT])
    return int(seq.generate_state(1, dtype=np.uint32)[0] >> 1)


def exploration_rng(seed: int, *stream: int) -> np.random.Generator:
    """The exploration generator of an episode's agent (``stream``: a sub-agent's number)."""
    return np.random.default_rng([int(seed), EXPLORATION_SALT, *stream])
