"""The freeway controllers by name, for the commands, the evaluation and the agent node.

Each entry is a factory called once before a run starts: ``feedback`` and ``alinea`` read
``config/feedback.yaml``, the Q-learning ones their shipped tables (docs/BASELINES.md,
docs/AGENT.md). A new controller is registered here.
"""
from __future__ import annotations

from collections.abc import Callable
import functools

from ftc_contracts.control import Controller, NoControl

from .agent.config import load_agent_config
from .agent.controller import QLearningController, load_controller
from .baselines.feedback import AlineaController, FeedbackController
from .baselines.feedback_config import load_fallback, load_feedback_config
from .baselines.uncoordinated import load_uncoordinated


def load_coordinated(config_path=None) -> QLearningController:
    """The coordinated agent of ``config/agent.yaml`` (or ``config_path``) with its table,
    and the feedback law to fall back on where ``agent.fallback`` says so.

    Raises:
        QTableError: The table is missing, corrupt, or made for another state spec.
        ConfigError: A malformed agent or feedback config.
    """
    fallback = load_fallback(load_agent_config(config_path))
    return load_controller(config_path=config_path, coordinated=True, fallback=fallback)


def _ql_coordinated() -> Controller:
    return load_coordinated()


def _feedback() -> Controller:
    return FeedbackController(load_feedback_config())


def _alinea() -> Controller:
    return AlineaController(load_feedback_config())


#: Controller factories by name.
CONTROLLERS: dict[str, Callable[[], Controller]] = {
    'none': NoControl, 'feedback': _feedback, 'ql_uncoordinated': load_uncoordinated,
    'ql_coordinated': _ql_coordinated, 'alinea': _alinea}

#: The controllers that an agent config (``--agent-config``) applies to.
AGENTS = ('ql_coordinated', 'ql_uncoordinated')


def with_agent_config(agent_config) -> dict[str, Callable[[], Controller]]:
    """:data:`CONTROLLERS` with both agents read from ``agent_config`` (a path) instead of
    ``config/agent.yaml`` (picklable factories, for worker processes).

    Raises:
        ConfigError: A malformed agent config.
    """
    config = load_agent_config(agent_config)
    return dict(CONTROLLERS, ql_coordinated=functools.partial(load_coordinated,
                                                              str(agent_config)),
                ql_uncoordinated=functools.partial(load_uncoordinated, None, config))
