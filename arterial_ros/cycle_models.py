"""The cycle-length models a run can use: the paper's preset or one of our SUMO fits.

The fits are written by ``calibrate_signals`` (:mod:`arterial_ros.calibration`) to
``config/cycle_model.yaml`` and ``config/cycle_model_per_lane.yaml``; docs/SIGNALS.md.
Units: alpha1, alpha2 and the lost time in s.
"""
from __future__ import annotations

from pathlib import Path

from ftc_contracts.config import ConfigError, config_path, load_yaml

from .planner import PAPER_CYCLE_MODEL, CycleModel

CYCLE_MODEL_NAME = 'sumo-calibrated'
"""Name of the :class:`CycleModel` that :func:`load_cycle_model` returns."""

MODEL_FILE = 'cycle_model.yaml'
"""File name of the fitted model in ``config/``."""

PER_LANE_MODEL_FILE = 'cycle_model_per_lane.yaml'
"""File name in ``config/`` of the model fitted with phase 5 sized by its critical lane
(``calibrate_signals --left-phase per_lane``; docs/SIGNALS.md)."""


def load_cycle_model(path: Path | None = None) -> CycleModel:
    """Read the fitted model from ``cycle_model.yaml`` (default: the shipped one).

    Reads the top-level ``alpha1``, ``alpha2`` [s] and ``lost_time_s`` [s]; the rest of the
    file is a record of how they were made.

    Raises:
        ConfigError: the file is missing or malformed, or a key is missing or invalid; the
            message names the file and the key.
    """
    path = Path(path) if path is not None else config_path(MODEL_FILE)
    top = load_yaml(path)
    alpha1 = top.number('alpha1')
    if alpha1 < 0.0:     # the cycle would shorten as the flow ratio grows
        raise top.error(f'must be >= 0 (Webster\'s cycle lengthens as the flow ratio grows), '
                        f'got {alpha1!r}', 'alpha1')
    alpha2 = top.number('alpha2')
    lost = top.number('lost_time_s', min=0.0)
    if lost <= 0.0:
        raise top.error(f'must be > 0, got {lost!r}', 'lost_time_s')
    return CycleModel(alpha1=alpha1, alpha2=alpha2, lost_time_s=lost, name=CYCLE_MODEL_NAME)


def cycle_model_file(name: str) -> Path | None:
    """The file the cycle model ``name`` is read from (None for ``'paper'``, whose
    coefficients are the paper's own): a run's result depends on its content."""
    return {'calibrated': config_path(MODEL_FILE),
            'calibrated_per_lane': config_path(PER_LANE_MODEL_FILE)}.get(name)


def cycle_model_by_name(name: str, path: Path | None = None) -> CycleModel:
    """``'paper'``: :data:`PAPER_CYCLE_MODEL`; ``'calibrated'``: :func:`load_cycle_model`;
    ``'calibrated_per_lane'``: the model of :data:`PER_LANE_MODEL_FILE` (``path`` replaces
    either file).

    Raises:
        ConfigError: an unknown name, or the calibrated file cannot be read.
    """
    if name == 'paper':
        return PAPER_CYCLE_MODEL
    if name == 'calibrated':
        return load_cycle_model(path)
    if name == 'calibrated_per_lane':
        return load_cycle_model(path if path is not None else config_path(PER_LANE_MODEL_FILE))
    raise ConfigError(f'unknown cycle model {name!r}; expected paper, calibrated or '
                      f'calibrated_per_lane')
