"""The freeway controllers by name, for the commands, the evaluation and the agent node.

Each entry is a factory called once before a run starts: ``feedback`` and ``alinea`` read
``config/feedback.yaml``, the Q-learning ones their shipped tables (docs/BASELINES.md,
docs/AGENT.md). A new controller is registered here.
"""
from __future__ import annotations

from collections.abc import Callable

from ftc_contracts.control import Controller, NoControl

from .agent.controller import load_controller
from .baselines.feedback import AlineaController, FeedbackController
from .baselines.feedback_config import load_feedback_config
from .baselines.uncoordinated import load_uncoordinated


def _ql_coordinated() -> Controller:
    return load_controller(coordinated=True)


def _feedback() -> Controller:
    return FeedbackController(load_feedback_config())


def _alinea() -> Controller:
    return AlineaController(load_feedback_config())


#: Controller factories by name.
CONTROLLERS: dict[str, Callable[[], Controller]] = {
    'none': NoControl, 'feedback': _feedback, 'ql_uncoordinated': load_uncoordinated,
    'ql_coordinated': _ql_coordinated, 'alinea': _alinea}
