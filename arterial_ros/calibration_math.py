"""Calibration of the cycle length model: sample design, performance index, regression.

Pure helpers (stdlib + numpy; no SUMO) for the calibration of subsection "Cycle Length
Model" of Yuan & Ioannou. The procedure there, on an isolated five-phase intersection:

1. choose approach demands d^E, d^S, d^W, d^N from {400, 500, ..., 2000} veh/h
   (:data:`DEMAND_LEVELS_VEH_H`; here by :func:`latin_hypercube_design`);
2. simulate every cycle of {40, 50, ..., 180} s (:data:`CYCLE_OPTIONS_S`) and score each
   by the performance index of eq. ``optcycperformindex`` (:func:`performance_index`),
   relative to the base case Tc = 60 s (:data:`BASE_CYCLE_S`);
3. keep the best cycle of each demand point (:func:`best_cycle`) and regress it on
   ``x = ln(Tl / (1 - Y))`` (:func:`fit_cycle_model`), Y from :func:`isolated_y_total`.

The simulation of step 2 lives elsewhere; this module only does the arithmetic.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
import numbers

import numpy as np

from arterial_ros.planner import (APPROACHES, LOST_TIME_S, SATURATION_FLOW_VEH_H, ApproachDemands,
                                  CycleModel, flow_ratios)

DEMAND_LEVELS_VEH_H: tuple[int, ...] = tuple(range(400, 2001, 100))
"""The paper's demand space per approach {400, 500, ..., 2000} veh/h (17 levels)."""

CYCLE_OPTIONS_S: tuple[int, ...] = tuple(range(40, 181, 10))
"""The paper's cycle space {40, 50, ..., 180} s (15 options)."""

BASE_CYCLE_S = 60
"""Cycle of the base case [s] whose results normalise the performance index."""

PERFORMANCE_WEIGHTS: tuple[float, float, float] = (0.4, 0.3, 0.3)
"""Weights (gamma1, gamma2, gamma3) of travel time, fuel and CO2 (paper, after Li 2004)."""


class CalibrationInputError(ValueError):
    """Invalid calibration input (bad design size, base values, or regression points)."""


def _finite(value, what: str) -> float:
    """Return ``value`` as a float; raise :class:`CalibrationInputError` if not finite."""
    if value is None or isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise CalibrationInputError(f'{what} must be a real number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise CalibrationInputError(f'{what} must be finite, got {value}')
    return value


def latin_hypercube_design(
    n_points: int,
    seed: int,
    levels_veh_h: Sequence[int] = DEMAND_LEVELS_VEH_H,
) -> list[dict[str, int]]:
    """Return a seeded Latin hypercube of approach demands on a discrete grid.

    For each approach (E, S, W, N, drawn in that order) the column of ``n_points`` levels
    holds every level ``n_points // L`` times (L = number of levels) plus ``n_points % L``
    distinct levels drawn without replacement, then is shuffled independently. So every
    level appears equally often per approach when ``n_points`` is a multiple of L (17 for
    the paper's grid), and the counts differ by at most one otherwise; the independent
    shuffles spread the points, hence Y, over the whole demand space.

    Args:
        n_points: number of design points, >= 1.
        seed: seed of ``numpy.random.Generator(PCG64(seed))``; same seed, same design.
        levels_veh_h: demand levels [veh/h] (default :data:`DEMAND_LEVELS_VEH_H`).

    Returns:
        ``n_points`` dicts ``{'E': .., 'S': .., 'W': .., 'N': ..}`` of demands [veh/h],
        each value taken from ``levels_veh_h``.

    Raises:
        CalibrationInputError: ``n_points < 1``, ``seed`` not a non-negative integer, or
            no levels.
    """
    if isinstance(n_points, bool) or not isinstance(n_points, numbers.Integral) \
            or n_points < 1:
        raise CalibrationInputError(f'n_points must be an integer >= 1, got {n_points!r}')
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise CalibrationInputError(f'seed must be an integer >= 0, got {seed!r}')
    levels = list(levels_veh_h)
    if not levels:
        raise CalibrationInputError('levels_veh_h must not be empty')
    n_points = int(n_points)
    rng = np.random.Generator(np.random.PCG64(int(seed)))
    n_levels = len(levels)
    full, rest = divmod(n_points, n_levels)
    columns = {}
    for approach in APPROACHES:
        idx = np.concatenate([np.tile(np.arange(n_levels), full),
                              rng.choice(n_levels, size=rest, replace=False)])
        columns[approach] = rng.permutation(idx)
    return [{a: levels[int(columns[a][i])] for a in APPROACHES} for i in range(n_points)]


def isolated_y_total(
    demands_veh_h: Mapping[str, float],
    turning_ratios: Mapping[str, Mapping[str, float]],
    saturation_flow_veh_h: float = SATURATION_FLOW_VEH_H,
) -> float:
    """Return Y [-] of an isolated intersection (demands are the approach inputs).

    The regressor of :func:`fit_cycle_model` for one design point; eq. calcflowratio via
    :func:`arterial_ros.planner.flow_ratios`.
    """
    demands = ApproachDemands.from_mapping(demands_veh_h)
    return float(sum(flow_ratios(demands, turning_ratios,
                                 saturation_flow_veh_h=saturation_flow_veh_h)))


def performance_index(
    tt: float,
    fuel: float,
    co2: float,
    tt0: float,
    fuel0: float,
    co20: float,
    weights: Sequence[float] = PERFORMANCE_WEIGHTS,
) -> float:
    """Return ``P = g1 Tt/Tt0 + g2 F/F0 + g3 E/E0`` [-] (eq. optcycperformindex).

    Args:
        tt, fuel, co2: average travel time, fuel consumption and CO2 emission of the run
            scored, each finite and >= 0 (any unit, the same as its base value: e.g. s,
            g or ml, g per vehicle).
        tt0, fuel0, co20: the same from the base case (Tc = 60 s), each finite and > 0.
        weights: (g1, g2, g3), finite and >= 0 (paper: 0.4, 0.3, 0.3).

    Raises:
        CalibrationInputError: a base value is zero, negative, NaN or infinite; a result is
            negative or not finite; or the weights are invalid.
    """
    weights = list(weights)
    if len(weights) != 3:
        raise CalibrationInputError(f'weights must have 3 entries, got {len(weights)}')
    total = 0.0
    for j, (name, value, base) in enumerate(
            (('travel time', tt, tt0), ('fuel', fuel, fuel0), ('CO2', co2, co20))):
        base = _finite(base, f'base {name}')
        if base <= 0.0:
            raise CalibrationInputError(f'base {name} must be > 0, got {base:g}')
        value = _finite(value, name)
        if value < 0.0:
            raise CalibrationInputError(f'{name} must be >= 0, got {value:g}')
        weight = _finite(weights[j], f'weight of {name}')
        if weight < 0.0:
            raise CalibrationInputError(f'weight of {name} must be >= 0, got {weight:g}')
        total += weight * value / base
    return total


def best_cycle(results_by_cycle: Mapping[float, float]):
    """Return the cycle [s] with the lowest performance index.

    Ties (exactly equal P) go to the shortest cycle: the paper gives no rule, and the
    shorter cycle is the cheaper choice in delay for the same score.

    Args:
        results_by_cycle: mapping cycle [s] -> performance index P [-].

    Raises:
        CalibrationInputError: the mapping is empty or a P is NaN/infinite.
    """
    if not results_by_cycle:
        raise CalibrationInputError('results_by_cycle must not be empty')
    scores = {c: _finite(p, f'performance index of cycle {c!r}')
              for c, p in results_by_cycle.items()}
    return min(scores, key=lambda c: (scores[c], c))


@dataclass(frozen=True)
class CycleFit:
    """Least-squares fit of ``Tc = alpha1 ln(Tl / (1 - Y)) + alpha2``.

    Attributes:
        alpha1: slope [s].
        alpha2: intercept [s].
        r_squared: coefficient of determination [-]; 1.0 when all cycles are equal
            (the fit, alpha1 = 0, is then exact).
        n_points: number of points fitted.
        lost_time_s: lost time Tl [s] used in the regressor.
    """

    alpha1: float
    alpha2: float
    r_squared: float
    n_points: int
    lost_time_s: float = LOST_TIME_S

    def cycle_model(self, name: str = 'calibrated') -> CycleModel:
        """Return the fitted :class:`arterial_ros.planner.CycleModel`."""
        return CycleModel(alpha1=self.alpha1, alpha2=self.alpha2,
                          lost_time_s=self.lost_time_s, name=name)


def fit_cycle_model(
    y_values: Sequence[float],
    best_cycles_s: Sequence[float],
    lost_time_s: float = LOST_TIME_S,
) -> CycleFit:
    """Fit alpha1, alpha2 by ordinary least squares of Tc on ``x = ln(Tl / (1 - Y))``.

    Args:
        y_values: flow ratio sum Y [-] of each point, each in [0, 1).
        best_cycles_s: best cycle [s] of each point (same length).
        lost_time_s: lost time Tl [s], > 0.

    Raises:
        CalibrationInputError: lengths differ, a value is not finite, a Y is outside
            [0, 1) (oversaturated points have no regressor; drop them first), or fewer than
            two distinct x remain.
    """
    lost_time_s = _finite(lost_time_s, 'lost time')
    if lost_time_s <= 0.0:
        raise CalibrationInputError(f'lost time must be > 0, got {lost_time_s:g}')
    ys = [_finite(y, f'Y of point {i}') for i, y in enumerate(y_values)]
    cycles = [_finite(c, f'cycle of point {i}') for i, c in enumerate(best_cycles_s)]
    if len(ys) != len(cycles):
        raise CalibrationInputError(
            f'{len(ys)} Y values but {len(cycles)} cycles; expected equal lengths')
    for i, y in enumerate(ys):
        if not 0.0 <= y < 1.0:
            raise CalibrationInputError(
                f'point {i}: Y = {y:g} is outside [0, 1); ln(Tl / (1 - Y)) is undefined '
                '(drop oversaturated points before fitting)')
    x = np.log(lost_time_s / (1.0 - np.asarray(ys, dtype=float)))
    t = np.asarray(cycles, dtype=float)
    if np.unique(x).size < 2:
        raise CalibrationInputError(
            f'need at least 2 distinct x = ln(Tl / (1 - Y)), got {np.unique(x).size}')
    dx = x - x.mean()
    dt = t - t.mean()
    alpha1 = float(np.dot(dx, dt) / np.dot(dx, dx))
    alpha2 = float(t.mean() - alpha1 * x.mean())
    ss_res = float(np.sum((t - (alpha1 * x + alpha2)) ** 2))
    ss_tot = float(np.dot(dt, dt))
    r_squared = 1.0 if ss_tot == 0.0 else 1.0 - ss_res / ss_tot
    return CycleFit(alpha1=alpha1, alpha2=alpha2, r_squared=r_squared, n_points=len(ys),
                    lost_time_s=lost_time_s)
