"""Traffic-responsive arterial signal planner: demands, flow ratios, cycle, splits.

Yuan & Ioannou, subsection "Arterial Traffic Signal Control": the demand estimate
(:func:`estimate_demands`, eq. ``estdemand``), the five-phase flow ratios
(:func:`flow_ratios`, eq. ``calcflowratio``), the modified Webster cycle
(:class:`CycleModel`, :func:`select_cycle_s`) and the greens (:func:`split_greens_s`,
:func:`round_greens_s`), put together by :func:`plan_intersection` and
:func:`plan_corridor`.  Pure core (stdlib + numpy; no rclpy, no libsumo, no yaml).

Units: demands and flows veh/h, times s, ratios dimensionless.  Intersections are 0-based
in the arguments, 1-based in messages.  See docs/SIGNALS.md ("The planner's conventions").
"""

from __future__ import annotations

import bisect
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import logging
import math
import numbers

import numpy as np

from ftc_contracts.signals import (APPROACHES, MOVEMENTS, N_PHASES, ApproachDemands,
                                   PlannerInputError, SignalPlan)
from ftc_contracts.signals import check_value as _check_value
from ftc_contracts.signals import where as _where

logger = logging.getLogger('arterial_ros.planner')

#: Saturation flow of one approach, veh/h (paper: 7200 veh/h for all directions).
SATURATION_FLOW_VEH_H = 7200.0
#: Lanes of an approach (left, 2 through, right) sharing ``SATURATION_FLOW_VEH_H``.
APPROACH_LANES = 4
#: Rules for phase 5's flow ratio: the paper's sum over the approach, or the critical lane.
LEFT_PHASE_RULES = ('paper', 'per_lane')

LOST_TIME_S = 16.0
"""Lost time per cycle [s] (paper: Tl = 16 s)."""

CYCLE_OPTIONS_S: tuple[float, ...] = tuple(float(c) for c in range(40, 181, 10))
"""The paper's cycle space {40, 50, ..., 180} s."""

GREEN_STEP_S = 0.5
"""Default grid of the greens [s]: the SUMO step length of this project."""

RATIO_TOLERANCE = 1e-3
"""Default tolerance on ``|sum of an approach's turning ratios - 1|``.

Loose enough for ratios written with three decimals in a YAML file, tight enough to
catch a forgotten movement or a typo.
"""

_TIE_TOLERANCE_S = 1e-9  # |distance difference| [s] under which a cycle counts as midway
_GRID_TOLERANCE = 1e-9   # slack, in grid steps, when testing that a time lies on the grid


# --------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------

def _check_sequence(values, name: str, length: int | None = None) -> list:
    """Return ``values`` as a list; raise if it is not a sequence of the given length."""
    if values is None or isinstance(values, (str, bytes, Mapping)):
        raise PlannerInputError(f'{name} must be a sequence, got {values!r}')
    try:
        values = list(values)
    except TypeError:
        raise PlannerInputError(f'{name} must be a sequence, got {values!r}') from None
    if length is not None and len(values) != length:
        raise PlannerInputError(
            f'{name} has {len(values)} entries, expected {length} (one per intersection)')
    return values


def _check_keys(ratios, expected: tuple, what: str, prefix: str) -> None:
    """Refuse a non-mapping, unknown keys and missing keys, naming them."""
    if not isinstance(ratios, Mapping):
        raise PlannerInputError(f'{prefix}turning ratios must be a mapping, got {ratios!r}')
    unknown = sorted(set(ratios) - set(expected), key=str)
    if unknown:
        raise PlannerInputError(f'{prefix}unknown {what} {unknown}, expected {list(expected)}')
    missing = [k for k in expected if k not in ratios]
    if missing:
        raise PlannerInputError(f'{prefix}turning ratios miss {what} {missing}')


def validate_movement_ratios(
    ratios: Mapping[str, float],
    *,
    intersection: int | None = None,
    approach: str | None = None,
    tolerance: float = RATIO_TOLERANCE,
) -> dict:
    """Validate one approach's turning ratios and return them as ``{'l', 't', 'r'}`` floats.

    Args:
        ratios: mapping movement -> ratio [-] with exactly the keys of :data:`MOVEMENTS`.
        intersection: 1-based intersection number, used in error messages only.
        approach: approach name, used in error messages only.
        tolerance: allowed ``|sum - 1|``.

    Raises:
        PlannerInputError: a movement is missing or unknown, a ratio is negative, NaN or
            infinite, or the ratios do not sum to 1 within ``tolerance``.
    """
    prefix = _where(intersection, approach)
    _check_keys(ratios, MOVEMENTS, 'movement(s)', prefix)
    checked = {m: _check_value(ratios[m], f'turning ratio {m!r}', prefix) for m in MOVEMENTS}
    total = sum(checked.values())
    if abs(total - 1.0) > tolerance:
        raise PlannerInputError(
            f'{prefix}turning ratios sum to {total:.6g}, expected 1 '
            f'(tolerance {tolerance:g})')
    return checked


def validate_turning_ratios(
    ratios: Mapping[str, Mapping[str, float]],
    *,
    intersection: int | None = None,
    tolerance: float = RATIO_TOLERANCE,
) -> dict:
    """Validate one intersection's turning ratios; return ``{approach: {movement: float}}``.

    Args:
        ratios: mapping approach -> movement -> ratio [-], with every approach of
            :data:`APPROACHES` (see :func:`validate_movement_ratios` for each one).
        intersection: 1-based intersection number, used in error messages only.
        tolerance: allowed ``|sum - 1|`` per approach.

    Raises:
        PlannerInputError: an approach is missing or unknown, or one approach's ratios are
            invalid; the message names the intersection and the approach.
    """
    prefix = _where(intersection)
    _check_keys(ratios, APPROACHES, 'approach(es)', prefix)
    return {
        a: validate_movement_ratios(
            ratios[a], intersection=intersection, approach=a, tolerance=tolerance)
        for a in APPROACHES
    }


def turning_ratios_from_means(mu_l: float, mu_t: float, mu_r: float) -> dict:
    """Estimate one approach's turning ratios from mean movement flows.

    The paper's estimate ``y_m = mu_m / (mu_l + mu_t + mu_r)`` (section "Simulation
    Network and Parameters").

    Args:
        mu_l, mu_t, mu_r: mean left, through and right flows [veh/h], finite and >= 0.

    Returns:
        ``{'l': y_l, 't': y_t, 'r': y_r}``, summing to 1.

    Raises:
        PlannerInputError: a mean is negative, NaN or infinite, or all three are zero.
    """
    means = {m: _check_value(mu, f'mean {m!r} flow', '')
             for m, mu in zip(MOVEMENTS, (mu_l, mu_t, mu_r))}
    total = sum(means.values())
    if total <= 0.0:
        raise PlannerInputError('mean movement flows are all zero; turning ratios undefined')
    return {m: mu / total for m, mu in means.items()}


# --------------------------------------------------------------------------------------
# Demand estimation, eq. (estdemand)
# --------------------------------------------------------------------------------------

def estimate_demands(
    *,
    demand_e_veh_h: Sequence[float],
    demand_w_veh_h: Sequence[float],
    demand_s_north_end_veh_h: float,
    demand_n_south_end_veh_h: float,
    turning_ratios: Sequence[Mapping[str, Mapping[str, float]]],
    offramp_mean_veh_h: Sequence[float] | None = None,
    tolerance: float = RATIO_TOLERANCE,
) -> tuple[ApproachDemands, ...]:
    """Estimate the approach demands of every intersection of the corridor (eq. estdemand).

    With k = 1..K (index 0..K-1 of the sequences)::

        d~W_k = d^W_k + s_k                      (s_k: mean off-ramp flow beside k)
        d~E_k = d^E_k
        d~S_1 = d^S_1,  d~S_k = yWl_{k-1} d~W_{k-1} + yEr_{k-1} d~E_{k-1} + ySt_{k-1} d~S_{k-1}
        d~N_K = d^N_K,  d~N_k = yWr_{k+1} d~W_{k+1} + yEl_{k+1} d~E_{k+1} + yNt_{k+1} d~N_{k+1}

    As in the paper, all links are assumed unsaturated: the estimate is what arrives, not
    what a queue lets through.

    Args:
        demand_e_veh_h: external eastbound entrance demand d^E_k of each intersection
            [veh/h] (west legs), length K.
        demand_w_veh_h: external westbound entrance demand d^W_k of each intersection
            [veh/h] (east legs, not counting the off-ramp), length K.
        demand_s_north_end_veh_h: southbound entrance demand d^S_1 at the north end [veh/h].
        demand_n_south_end_veh_h: northbound entrance demand d^N_K at the south end [veh/h].
        turning_ratios: per intersection, mapping approach -> movement -> ratio [-].
        offramp_mean_veh_h: historical mean off-ramp flow of the freeway section beside each
            intersection [veh/h], 0 where there is no off-ramp; None means no off-ramps.
        tolerance: allowed ``|sum - 1|`` of each approach's turning ratios.

    Returns:
        One :class:`ApproachDemands` per intersection, north (k = 1) to south (k = K).

    Raises:
        PlannerInputError: a demand or flow is missing, negative, NaN or infinite, the
            sequences' lengths disagree, or a turning ratio is invalid; the message names
            the intersection (1-based) and the approach.
    """
    ratios_in = _check_sequence(turning_ratios, 'turning_ratios')
    n = len(ratios_in)
    if n == 0:
        raise PlannerInputError('the corridor needs at least one intersection')
    ratios = [validate_turning_ratios(r, intersection=k + 1, tolerance=tolerance)
              for k, r in enumerate(ratios_in)]
    d_e = [_check_value(v, 'entrance demand', _where(k + 1, 'E'))
           for k, v in enumerate(_check_sequence(demand_e_veh_h, 'demand_e_veh_h', n))]
    d_w = [_check_value(v, 'entrance demand', _where(k + 1, 'W'))
           for k, v in enumerate(_check_sequence(demand_w_veh_h, 'demand_w_veh_h', n))]
    if offramp_mean_veh_h is None:
        offramp = [0.0] * n
    else:
        offramp = [_check_value(v, 'mean off-ramp flow', _where(k + 1, 'W'))
                   for k, v in enumerate(
                       _check_sequence(offramp_mean_veh_h, 'offramp_mean_veh_h', n))]
    d_s1 = _check_value(demand_s_north_end_veh_h, 'north-end entrance demand', _where(1, 'S'))
    d_nk = _check_value(demand_n_south_end_veh_h, 'south-end entrance demand', _where(n, 'N'))

    est_w = [d_w[k] + offramp[k] for k in range(n)]
    est_e = list(d_e)
    est_s = [0.0] * n
    est_s[0] = d_s1
    for k in range(1, n):
        up = ratios[k - 1]
        est_s[k] = (up['W']['l'] * est_w[k - 1] + up['E']['r'] * est_e[k - 1]
                    + up['S']['t'] * est_s[k - 1])
    est_n = [0.0] * n
    est_n[n - 1] = d_nk
    for k in range(n - 2, -1, -1):
        down = ratios[k + 1]
        est_n[k] = (down['W']['r'] * est_w[k + 1] + down['E']['l'] * est_e[k + 1]
                    + down['N']['t'] * est_n[k + 1])
    return tuple(ApproachDemands(est_e[k], est_s[k], est_w[k], est_n[k]) for k in range(n))


# --------------------------------------------------------------------------------------
# Flow ratios, eq. (calcflowratio)
# --------------------------------------------------------------------------------------

def flow_ratios(
    demands: ApproachDemands,
    turning_ratios: Mapping[str, Mapping[str, float]],
    *,
    saturation_flow_veh_h: float = SATURATION_FLOW_VEH_H,
    intersection: int | None = None,
    tolerance: float = RATIO_TOLERANCE,
    left_phase: str = 'paper',
) -> tuple[float, ...]:
    """Return the flow ratios (Y1, ..., Y5) [-] of the five phases (eq. calcflowratio).

    With qs the saturation flow of every approach::

        Y1 = d~S / qs
        Y2 = (yS,r + yS,t) d~S / qs + (yN,r + yN,t) d~N / qs
        Y3 = d~N / qs
        Y4 = (yW,r + yW,t) d~W / qs + (yE,r + yE,t) d~E / qs
        Y5 = yW,l d~W / qs + yE,l d~E / qs

    Their sum Y is the degree of saturation of the intersection.

    ``left_phase='per_lane'`` (not the paper's) sizes phase 5 by its critical lane: each
    left turn has one of the approach's :data:`APPROACH_LANES` lanes, and the two lefts run
    side by side, so ``Y5 = max(yW,l d~W, yE,l d~E) / (qs / 4)`` (docs/SIGNALS.md, "Why the
    curve is flat").

    Args:
        demands: estimated approach demands [veh/h].
        turning_ratios: mapping approach -> movement -> ratio [-].
        saturation_flow_veh_h: saturation flow qs of one approach [veh/h], > 0.
        intersection: 1-based intersection number, used in error messages only.
        tolerance: allowed ``|sum - 1|`` of each approach's turning ratios.

    Raises:
        PlannerInputError: invalid turning ratios or saturation flow.
    """
    qs = _check_value(saturation_flow_veh_h, 'saturation flow', _where(intersection),
                      allow_zero=False)
    if left_phase not in LEFT_PHASE_RULES:
        raise PlannerInputError(f'left_phase must be one of {LEFT_PHASE_RULES}, got '
                                f'{left_phase!r}')
    y = validate_turning_ratios(turning_ratios, intersection=intersection, tolerance=tolerance)
    d = demands
    return (
        d['S'] / qs,
        (y['S']['r'] + y['S']['t']) * d['S'] / qs + (y['N']['r'] + y['N']['t']) * d['N'] / qs,
        d['N'] / qs,
        (y['W']['r'] + y['W']['t']) * d['W'] / qs + (y['E']['r'] + y['E']['t']) * d['E'] / qs,
        (y['W']['l'] * d['W'] / qs + y['E']['l'] * d['E'] / qs) if left_phase == 'paper'
        else max(y['W']['l'] * d['W'], y['E']['l'] * d['E']) / (qs / APPROACH_LANES),
    )


# --------------------------------------------------------------------------------------
# Cycle length, eq. (modifiedwebstermodel)
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class CycleModel:
    """Modified Webster cycle model ``Tc = alpha1 ln(Tl / (1 - Y)) + alpha2`` [s].

    Attributes:
        alpha1: slope [s].
        alpha2: intercept [s].
        lost_time_s: lost time per cycle Tl [s], > 0.
        name: label for logs and reports.
    """

    alpha1: float
    alpha2: float
    lost_time_s: float = LOST_TIME_S
    name: str = 'custom'

    def __post_init__(self):
        for attr in ('alpha1', 'alpha2'):
            value = getattr(self, attr)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) \
                    or not math.isfinite(value):
                raise PlannerInputError(f'cycle model {attr} must be finite, got {value!r}')
            object.__setattr__(self, attr, float(value))
        object.__setattr__(self, 'lost_time_s', _check_value(
            self.lost_time_s, 'cycle model lost time', '', allow_zero=False))

    def raw_cycle_s(self, y_total: float) -> float:
        """Return the unsnapped cycle [s] for a flow ratio sum ``0 <= y_total < 1``.

        Raises:
            PlannerInputError: ``y_total`` is outside [0, 1) or not finite (the formula has
                no value there; :func:`select_cycle_s` handles those cases).
        """
        y_total = _check_value(y_total, 'flow ratio sum Y', '')
        if y_total >= 1.0:
            raise PlannerInputError(f'flow ratio sum Y = {y_total:g} >= 1: no cycle defined')
        return self.alpha1 * math.log(self.lost_time_s / (1.0 - y_total)) + self.alpha2


PAPER_CYCLE_MODEL = CycleModel(alpha1=136.8, alpha2=-357.7, lost_time_s=LOST_TIME_S,
                               name='yuan-ioannou-vissim')
"""The paper's VISSIM calibration: alpha1 = 136.8 s, alpha2 = -357.7 s, Tl = 16 s."""


def _normalise_cycle_options(options_s: Sequence[float]) -> tuple[float, ...]:
    """Return the cycle options as a sorted tuple of distinct positive finite floats."""
    values = _check_sequence(options_s, 'cycle options')
    if not values:
        raise PlannerInputError('the cycle options must not be empty')
    return tuple(sorted({_check_value(v, 'cycle option', '', allow_zero=False)
                         for v in values}))


def snap_cycle_s(cycle_s: float, options_s: Sequence[float] = CYCLE_OPTIONS_S) -> float:
    """Return the option closest to ``cycle_s`` [s] (paper: nearest of {40, ..., 180} s).

    A value midway between two options (within 1e-9 s) takes the larger one, as in the
    paper; a value below the smallest or above the largest option clamps to it.

    Raises:
        PlannerInputError: ``cycle_s`` is NaN, or the options are empty or invalid.
    """
    options = _normalise_cycle_options(options_s)
    if cycle_s is None or not isinstance(cycle_s, numbers.Real) or math.isnan(cycle_s):
        raise PlannerInputError(f'cannot snap cycle {cycle_s!r}')
    if cycle_s <= options[0]:
        return options[0]
    if cycle_s >= options[-1]:
        return options[-1]
    i = bisect.bisect_right(options, cycle_s)
    lower, upper = options[i - 1], options[i]
    if (cycle_s - lower) < (upper - cycle_s) - _TIE_TOLERANCE_S:
        return lower
    return upper


def select_cycle_s(
    y_total: float,
    model: CycleModel = PAPER_CYCLE_MODEL,
    options_s: Sequence[float] = CYCLE_OPTIONS_S,
    *,
    intersection: int | None = None,
) -> float:
    """Return the cycle [s] to run for a flow ratio sum ``y_total`` [-].

    * ``0 < Y < 1``: the model's cycle snapped by :func:`snap_cycle_s`;
    * ``Y >= 1`` (oversaturated; the formula has no value): the largest option, with a
      warning on the ``arterial_ros.planner`` logger;
    * ``Y == 0`` (no demand): the smallest option, with a warning.

    Raises:
        PlannerInputError: ``y_total`` is negative, NaN or infinite.
    """
    options = _normalise_cycle_options(options_s)
    y_total = _check_value(y_total, 'flow ratio sum Y', _where(intersection))
    if y_total >= 1.0:
        logger.warning(
            '%sflow ratio sum Y = %.4g >= 1 (oversaturated); using the maximum cycle %g s '
            'with greens proportional to the flow ratios', _where(intersection), y_total,
            options[-1])
        return options[-1]
    if y_total == 0.0:
        logger.warning(
            '%sno demand (Y = 0); using the minimum cycle %g s with equal greens',
            _where(intersection), options[0])
        return options[0]
    return snap_cycle_s(model.raw_cycle_s(y_total), options)


# --------------------------------------------------------------------------------------
# Greens
# --------------------------------------------------------------------------------------

def split_greens_s(
    cycle_s: float,
    phase_flow_ratios: Sequence[float],
    *,
    lost_time_s: float = LOST_TIME_S,
    min_green_s: float = 0.0,
) -> tuple[float, ...]:
    """Split the effective green ``Tc - Tl`` [s] over the phases in proportion to Yj.

    ``Tg,j = (Tc - Tl) Yj / Y`` (paper). The greens always sum to ``Tc - Tl``:

    * if every Yj is 0 (no demand) the greens are equal;
    * with ``min_green_s > 0``, a phase whose share falls below it gets exactly
      ``min_green_s`` and the time this costs is taken from the other phases in proportion
      to their Yj (repeated until no phase is below the minimum).

    Args:
        cycle_s: cycle Tc [s].
        phase_flow_ratios: flow ratios Yj [-], finite and >= 0 (any number of phases).
        lost_time_s: lost time per cycle Tl [s].
        min_green_s: minimum green per phase [s] (default 0: the paper has none).

    Raises:
        PlannerInputError: a flow ratio is negative or not finite, ``cycle_s <= lost_time_s``,
            or the minimum greens do not fit in ``Tc - Tl``.
    """
    ratios = [_check_value(y, f'flow ratio Y{j + 1}', '')
              for j, y in enumerate(_check_sequence(phase_flow_ratios, 'flow ratios'))]
    if not ratios:
        raise PlannerInputError('at least one phase is needed')
    cycle_s = _check_value(cycle_s, 'cycle', '', allow_zero=False)
    lost_time_s = _check_value(lost_time_s, 'lost time', '')
    min_green_s = _check_value(min_green_s, 'minimum green', '')
    effective_s = cycle_s - lost_time_s
    if effective_s <= 0.0:
        raise PlannerInputError(
            f'cycle {cycle_s:g} s must exceed the lost time {lost_time_s:g} s')
    n = len(ratios)
    if n * min_green_s > effective_s + 1e-9:
        raise PlannerInputError(
            f'{n} minimum greens of {min_green_s:g} s do not fit in Tc - Tl = '
            f'{effective_s:g} s')
    if sum(ratios) == 0.0:
        return tuple([effective_s / n] * n)

    greens = [0.0] * n
    free = set(range(n))
    budget_s = effective_s
    while True:
        weight = sum(ratios[j] for j in free)
        share = {j: (budget_s * ratios[j] / weight if weight > 0.0 else budget_s / len(free))
                 for j in free}
        short = [j for j in free if share[j] < min_green_s]
        if not short:
            for j in free:
                greens[j] = share[j]
            return tuple(greens)
        for j in short:
            greens[j] = min_green_s
            free.discard(j)
            budget_s -= min_green_s
        if not free:
            return tuple(greens)


def round_greens_s(greens_s: Sequence[float], step_s: float = GREEN_STEP_S) -> tuple[float, ...]:
    """Round greens [s] to multiples of ``step_s`` keeping their sum (largest remainder).

    Each green is first floored to the grid; the steps still missing to reach the original
    sum go one each to the greens with the largest remainders (ties: lowest phase number).
    A green already on the grid (to 1e-9 of a step) stays as it is, so greens at a minimum
    green that lies on the grid never drop below it.

    Args:
        greens_s: greens [s], finite and >= 0.
        step_s: grid [s], > 0 (default 0.5 s, the SUMO step).

    Raises:
        PlannerInputError: the sum of the greens is not a multiple of ``step_s``.
    """
    step_s = _check_value(step_s, 'green step', '', allow_zero=False)
    values = [_check_value(g, f'green of phase {j + 1}', '')
              for j, g in enumerate(_check_sequence(greens_s, 'greens'))]
    steps = [g / step_s for g in values]
    total_steps = sum(steps)
    target = round(total_steps)
    if abs(total_steps - target) > 1e-6:
        raise PlannerInputError(
            f'sum of greens {sum(values):g} s is not a multiple of the step {step_s:g} s')
    units = [math.floor(x + _GRID_TOLERANCE) for x in steps]
    remainders = [x - u for x, u in zip(steps, units)]
    missing = target - sum(units)
    # Largest remainder first; ties go to the lowest phase number.
    order = sorted(range(len(units)), key=lambda j: (-remainders[j], j))
    for j in order[:max(missing, 0)]:
        units[j] += 1
    # Floating-point excess (only when greens sit within 1e-9 of the grid): give it back.
    for j in reversed(order):
        if missing >= 0:
            break
        if units[j] > 0:
            units[j] -= 1
            missing += 1
    return tuple(u * step_s for u in units)


def dominant_phase(greens_s: Sequence[float]) -> int:
    """Return the 1-based number of the phase with the longest green (ties: lowest number).

    This is the paper's n_p, the dominant phase of the next cycle, an FTC state variable.
    """
    values = _check_sequence(greens_s, 'greens')
    if not values:
        raise PlannerInputError('at least one phase is needed')
    return int(np.argmax(np.asarray(values, dtype=float))) + 1  # argmax: first maximum


# --------------------------------------------------------------------------------------
# Plans
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class PlannerConfig:
    """Frozen parameters of the signal planner.

    Attributes:
        cycle_model: cycle model (lost time included), default :data:`PAPER_CYCLE_MODEL`.
        saturation_flow_veh_h: saturation flow of one approach [veh/h] (paper: 7200).
        cycle_options_s: allowed cycles [s] (paper: 40, 50, ..., 180); stored sorted.
        green_step_s: grid of the greens [s] (default 0.5 s, the SUMO step); None keeps
            the exact proportional greens.
        min_green_s: minimum green per phase [s] (default 0, as in the paper); must lie on
            the ``green_step_s`` grid.
        ratio_tolerance: allowed ``|sum - 1|`` of each approach's turning ratios.
        left_phase: phase 5's flow ratio rule, 'paper' or 'per_lane' (:func:`flow_ratios`).
    """

    cycle_model: CycleModel = PAPER_CYCLE_MODEL
    saturation_flow_veh_h: float = SATURATION_FLOW_VEH_H
    cycle_options_s: tuple[float, ...] = CYCLE_OPTIONS_S
    green_step_s: float | None = GREEN_STEP_S
    min_green_s: float = 0.0
    ratio_tolerance: float = RATIO_TOLERANCE
    left_phase: str = 'paper'

    def __post_init__(self):
        if not isinstance(self.cycle_model, CycleModel):
            raise PlannerInputError(f'cycle_model must be a CycleModel, got {self.cycle_model!r}')
        set_ = object.__setattr__
        set_(self, 'saturation_flow_veh_h', _check_value(
            self.saturation_flow_veh_h, 'saturation flow', '', allow_zero=False))
        options = _normalise_cycle_options(self.cycle_options_s)
        set_(self, 'cycle_options_s', options)
        set_(self, 'min_green_s', _check_value(self.min_green_s, 'minimum green', ''))
        set_(self, 'ratio_tolerance', _check_value(self.ratio_tolerance, 'ratio tolerance', ''))
        if self.left_phase not in LEFT_PHASE_RULES:
            raise PlannerInputError(f'left_phase must be one of {LEFT_PHASE_RULES}, got '
                                    f'{self.left_phase!r}')
        lost_s = self.cycle_model.lost_time_s
        if N_PHASES * self.min_green_s > options[0] - lost_s + 1e-9:
            raise PlannerInputError(
                f'{N_PHASES} minimum greens of {self.min_green_s:g} s do not fit in the '
                f'shortest cycle {options[0]:g} s minus the lost time {lost_s:g} s')
        if self.green_step_s is not None:
            step = _check_value(self.green_step_s, 'green step', '', allow_zero=False)
            set_(self, 'green_step_s', step)
            for label, value in [(f'cycle option {c:g} s minus the lost time', c - lost_s)
                                 for c in options] + [('minimum green', self.min_green_s)]:
                if abs(value / step - round(value / step)) > 1e-6:
                    raise PlannerInputError(
                        f'{label} ({value:g} s) is not a multiple of the green step '
                        f'{step:g} s')


DEFAULT_CONFIG = PlannerConfig()
"""The paper's planner: its cycle model, qs = 7200 veh/h, greens on the 0.5 s grid."""


def plan_intersection(
    demands: ApproachDemands,
    turning_ratios: Mapping[str, Mapping[str, float]],
    config: PlannerConfig = DEFAULT_CONFIG,
    *,
    intersection: int | None = None,
) -> SignalPlan:
    """Plan one intersection from its estimated approach demands.

    Flow ratios (eq. calcflowratio) -> cycle (:func:`select_cycle_s`; Y >= 1 gives the
    maximum cycle and Y = 0 the minimum, each with a warning) -> greens
    (:func:`split_greens_s`, then :func:`round_greens_s` if ``config.green_step_s``) ->
    dominant phase of the greens that will run. Offset 0 s. Never returns NaN.

    Args:
        demands: estimated approach demands [veh/h].
        turning_ratios: mapping approach -> movement -> ratio [-].
        config: planner parameters.
        intersection: 1-based intersection number, used in messages only.

    Raises:
        PlannerInputError: invalid turning ratios (the message names the approach).
    """
    if not isinstance(demands, ApproachDemands):
        demands = ApproachDemands.from_mapping(demands, intersection)
    ratios = flow_ratios(demands, turning_ratios,
                         saturation_flow_veh_h=config.saturation_flow_veh_h,
                         intersection=intersection, tolerance=config.ratio_tolerance,
                         left_phase=config.left_phase)
    y_total = float(sum(ratios))
    cycle_s = select_cycle_s(y_total, config.cycle_model, config.cycle_options_s,
                             intersection=intersection)
    greens = split_greens_s(cycle_s, ratios, lost_time_s=config.cycle_model.lost_time_s,
                            min_green_s=config.min_green_s)
    if config.green_step_s is not None:
        greens = round_greens_s(greens, config.green_step_s)
    return SignalPlan(cycle_s=cycle_s, greens_s=tuple(greens),
                      dominant_phase=dominant_phase(greens), flow_ratios=tuple(ratios),
                      y_total=y_total)


def plan_corridor(
    *,
    demand_e_veh_h: Sequence[float],
    demand_w_veh_h: Sequence[float],
    demand_s_north_end_veh_h: float,
    demand_n_south_end_veh_h: float,
    turning_ratios: Sequence[Mapping[str, Mapping[str, float]]],
    offramp_mean_veh_h: Sequence[float] | None = None,
    config: PlannerConfig = DEFAULT_CONFIG,
) -> tuple[SignalPlan, ...]:
    """Plan every intersection of the corridor: :func:`estimate_demands` then
    :func:`plan_intersection` for each k. Arguments as in those two functions.

    Returns:
        One :class:`SignalPlan` per intersection, north (k = 1) to south (k = K).
    """
    turning_ratios = _check_sequence(turning_ratios, 'turning_ratios')
    demands = estimate_demands(
        demand_e_veh_h=demand_e_veh_h, demand_w_veh_h=demand_w_veh_h,
        demand_s_north_end_veh_h=demand_s_north_end_veh_h,
        demand_n_south_end_veh_h=demand_n_south_end_veh_h,
        turning_ratios=turning_ratios, offramp_mean_veh_h=offramp_mean_veh_h,
        tolerance=config.ratio_tolerance)
    return tuple(plan_intersection(d, r, config, intersection=k + 1)
                 for k, (d, r) in enumerate(zip(demands, turning_ratios)))
