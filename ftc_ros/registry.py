"""The freeway controllers by name, for the commands, the evaluation and the agent node.

Each entry is a factory called once before a run starts: ``feedback`` and ``alinea`` read
``config/feedback.yaml`` (and C_b, eps0, v_f, w, rho_j from ``config/agent.yaml``), the
Q-learning ones their shipped tables (docs/BASELINES.md, docs/AGENT.md);
:func:`with_configs` gives them other config files. A new controller is registered here.
"""
from __future__ import annotations

import argparse
from collections.abc import Callable
import functools
from pathlib import Path

from ftc_contracts.control import Controller, NoControl

from .agent.config import load_agent_config
from .agent.controller import QLearningController, load_controller
from .baselines.feedback import AlineaController, FeedbackController
from .baselines.feedback_config import load_fallback, load_feedback_config
from .baselines.uncoordinated import load_uncoordinated


def load_coordinated(config_path=None, feedback_path=None, *, table_path=None,
                     learning: bool = False, learn_online: bool = False,
                     seed: int = 0) -> QLearningController:
    """The coordinated agent of ``config/agent.yaml`` (or ``config_path``) with its table
    (or ``table_path``), and the feedback law of ``config/feedback.yaml`` (or
    ``feedback_path``) to fall back on where ``agent.fallback`` says so; greedy unless
    ``learning`` (:func:`ftc_ros.agent.controller.load_controller`).  The in-process runs
    and the agent node alike.

    Raises:
        QTableError: The table is missing, corrupt, or made for another state spec.
        ConfigError: A malformed agent or feedback config.
    """
    fallback = load_fallback(load_agent_config(config_path), feedback_path)
    return load_controller(table_path, config_path, coordinated=True, fallback=fallback,
                           learning=learning, learn_online=learn_online, seed=seed)


def _ql_coordinated() -> Controller:
    return load_coordinated()


def _feedback(feedback_path=None, agent_path=None) -> Controller:
    return FeedbackController(load_feedback_config(feedback_path, agent_path=agent_path))


def _alinea(feedback_path=None, agent_path=None) -> Controller:
    return AlineaController(load_feedback_config(feedback_path, agent_path=agent_path))


#: Controller factories by name.
CONTROLLERS: dict[str, Callable[[], Controller]] = {
    'none': NoControl, 'feedback': _feedback, 'ql_uncoordinated': load_uncoordinated,
    'ql_coordinated': _ql_coordinated, 'alinea': _alinea}

#: The Q-learning agents.
AGENTS = ('ql_coordinated', 'ql_uncoordinated')
#: The controllers that read config files (``--agent-config``, ``--feedback-config``): all
#: but ``none``.
CONFIGURED = ('feedback', 'alinea', *AGENTS)


def shipped_constants(networks_file, controllers, agent_config=None,
                      feedback_config=None) -> str | None:
    """A warning, or None: controllers run on a networks file of one's own (a corridor of
    one's own) with the shipped corridor's constants, for want of ``--agent-config`` (the
    agents' tables and the laws' C_b, eps0, v_f, w, rho_j) or ``--feedback-config`` (the
    laws' set-points and gains), measured on the shipped 5-lane section."""
    if networks_file is None:
        return None
    missing = []
    if agent_config is None and any(c in CONFIGURED for c in controllers):
        missing.append('--agent-config (the agents\' tables, and C_b, eps0, v_f, w, rho_j)')
    if feedback_config is None and any(c in CONFIGURED for c in controllers):
        missing.append('--feedback-config (the laws\' set-points and gains)')
    if not missing:
        return None
    return (f'the scenarios run on {networks_file}, and without '
            f'{" or ".join(missing)} the controllers take the shipped corridor\'s, measured '
            'on its 5-lane section (docs/CORRIDOR.md, "Your own corridor")')


def with_configs(agent_config=None, feedback_config=None
                 ) -> dict[str, Callable[[], Controller]]:
    """:data:`CONTROLLERS` with their config files replaced (paths; None: the shipped one),
    as picklable factories for worker processes:

    * ``agent_config`` for ``config/agent.yaml``: both agents, and the constants the
      feedback laws read from it (C_b, eps0, v_f, w, rho_j);
    * ``feedback_config`` for ``config/feedback.yaml``: the feedback law, ALINEA and the law
      the agents fall back on.

    Raises:
        ConfigError: A malformed agent or feedback config (read here, before any run).
    """
    if agent_config is None and feedback_config is None:
        return dict(CONTROLLERS)
    agent = None if agent_config is None else str(agent_config)
    law = None if feedback_config is None else str(feedback_config)
    config = load_agent_config(agent)
    load_feedback_config(law, agent_path=agent)
    return dict(CONTROLLERS,
                feedback=functools.partial(_feedback, law, agent),
                alinea=functools.partial(_alinea, law, agent),
                ql_coordinated=functools.partial(load_coordinated, agent, law),
                ql_uncoordinated=functools.partial(load_uncoordinated, None, config, law))


def _config_file(text: str) -> Path:
    """A config file argument: one that exists (a missing one is named with its option)."""
    path = Path(text)
    if not path.is_file():
        raise argparse.ArgumentTypeError(f'{text}: no such file')
    return path


def add_config_arguments(parser: argparse.ArgumentParser, note: str = '') -> None:
    """``--agent-config`` and ``--feedback-config``, the files :func:`with_configs` takes
    (``note`` ends each help text, e.g. how the runs are cached)."""
    parser.add_argument('--agent-config', type=_config_file, default=None,
                        help='an agent.yaml instead of the shipped one: the agents\' (e.g. '
                             'another fallback or upstream sign), and the C_b, eps0, v_f, w '
                             f'and rho_j the feedback laws read from it{note}')
    parser.add_argument('--feedback-config', type=_config_file, default=None,
                        help='a feedback.yaml instead of the shipped one: feedback\'s, '
                             f'alinea\'s and the law the agents fall back on{note}')
