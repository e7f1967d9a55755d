"""Standard RL environments of the project's task, over the simulator seam (docs/ENVS.md).

* ``ftc_ros/SingleSection-v0`` (:class:`SingleSectionEnv`): the paper's single-section
  training task as a Gymnasium env, registered when this package is imported.
* :func:`parallel_env` (:class:`CorridorEnv`): the corridor as a PettingZoo
  ``ParallelEnv``, one agent per section.

Both run SUMO in this process (libsumo: one simulation per process, so one environment at
a time); run several in subprocesses.
"""
import gymnasium

from .corridor import CorridorEnv, parallel_env
from .single_section import SingleSectionEnv

__all__ = ['SINGLE_SECTION_ID', 'CorridorEnv', 'SingleSectionEnv', 'parallel_env']

#: The Gymnasium id of :class:`SingleSectionEnv`.
SINGLE_SECTION_ID = 'ftc_ros/SingleSection-v0'

if SINGLE_SECTION_ID not in gymnasium.registry:
    gymnasium.register(id=SINGLE_SECTION_ID,
                       entry_point='ftc_ros.envs.single_section:SingleSectionEnv')
