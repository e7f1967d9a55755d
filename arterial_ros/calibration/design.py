"""Settings and demand design of the cycle model calibration (pure: no SUMO, no sim_ros).

What one calibration simulates (:class:`CalibrationSettings`), the demand points it
simulates (:func:`sample_design`: Latin hypercube blocks, Y strata), the seeds of every run
(:func:`run_seeds`, common random numbers across the cycles of a point and repetition),
the greens and movement flows of a point, and the Poisson departures of a run
(:func:`draw_departures`).  The paper's arithmetic (grids, Latin hypercube, P, best cycle,
fit) lives in :mod:`arterial_ros.calibration_math`.

Units: demand and flows veh/h, times and greens s, flow ratios Y dimensionless.  See
docs/SIGNALS.md for the choices.
"""
from __future__ import annotations

import bisect
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math

import numpy as np

from arterial_ros.calibration_math import (BASE_CYCLE_S, CYCLE_OPTIONS_S, DEMAND_LEVELS_VEH_H,
                                             CalibrationInputError, latin_hypercube_design)
from arterial_ros.planner import (APPROACHES, LOST_TIME_S, MOVEMENTS, ApproachDemands, flow_ratios,
                                  round_greens_s, split_greens_s)

NETWORK = 'isolated_intersection'
"""The calibration network (networks.yaml): one intersection J1, four entrance approaches."""

INTERSECTION = 1
"""Row of ``config/demand.yaml`` whose mean turning ratios the calibration uses."""

DEFAULT_POINTS = 20
DEFAULT_REPS = 2
DEFAULT_SEED = 1
DEFAULT_WORKERS = 2
DEFAULT_DURATION_S = 1500.0
DEFAULT_WARMUP_S = 300.0
DEFAULT_DRAIN_MAX_S = 600.0
DEFAULT_MAX_Y = 0.95
DEFAULT_Y_STRATA = (0.5, 0.65, 0.8)

MAX_CANDIDATE_BLOCKS = 1000
"""Give up sampling the design after this many blocks (max_y too low to accept enough)."""

LANE_SATURATION_VEH_H = 1800.0
"""Saturation flow of one lane [veh/h] (paper: 1800 veh/h/lane); for :func:`left_lane_x`."""

EFFECTIVE_GREEN_EXTRA_S = 1.0
"""Effective minus displayed green of a phase [s]: 3 s yellow used, 2 s start-up lost."""

_SEED_DESIGN, _SEED_RUN, _SEED_SUMO = 0xD5, 0xA7, 0x5E  # stream tags of the derived seeds


@dataclass(frozen=True)
class CalibrationSettings:
    """What one calibration simulates; recorded in the output YAML.

    Attributes:
        n_points: demand points wanted (accepted ones, Y < ``max_y``).
        reps: repetitions of every (point, cycle).
        seed: design seed; every run's seeds derive from it (see :func:`run_seeds`).
        cycles_s: cycles simulated [s]; must contain :data:`BASE_CYCLE_S` (60 s).
        duration_s: end of the arrivals [s].
        warmup_s: start of the measured cohort's departures [s].
        drain_max_s: at most this long [s] after ``duration_s`` to let the cohort arrive.
        max_y: candidates with Y >= max_y are rejected before simulation.
        y_strata: inner edges of the Y strata that share the points (see
            :func:`sample_design`); empty: plain rejection of Y >= max_y.
        levels_veh_h: demand levels per approach [veh/h].
        left_phase: phase 5's flow-ratio rule, 'paper' or 'per_lane' (both the Y of the
            regression and the splits; :func:`arterial_ros.planner.flow_ratios`).
    """

    n_points: int = DEFAULT_POINTS
    reps: int = DEFAULT_REPS
    seed: int = DEFAULT_SEED
    cycles_s: tuple[int, ...] = CYCLE_OPTIONS_S
    duration_s: float = DEFAULT_DURATION_S
    warmup_s: float = DEFAULT_WARMUP_S
    drain_max_s: float = DEFAULT_DRAIN_MAX_S
    max_y: float = DEFAULT_MAX_Y
    y_strata: tuple[float, ...] = DEFAULT_Y_STRATA
    levels_veh_h: tuple[int, ...] = DEMAND_LEVELS_VEH_H
    left_phase: str = 'paper'

    def __post_init__(self):
        for name in ('n_points', 'reps'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise CalibrationInputError(f'{name} must be an integer >= 1, got {value!r}')
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise CalibrationInputError(f'seed must be an integer >= 0, got {self.seed!r}')
        cycles = tuple(sorted({int(c) for c in self.cycles_s}))
        if BASE_CYCLE_S not in cycles:
            raise CalibrationInputError(
                f'the cycles {list(cycles)} must include the base cycle {BASE_CYCLE_S} s')
        if cycles[0] <= LOST_TIME_S:
            raise CalibrationInputError(
                f'cycle {cycles[0]} s does not exceed the lost time {LOST_TIME_S:g} s')
        object.__setattr__(self, 'cycles_s', cycles)
        if not 0.0 <= self.warmup_s < self.duration_s:
            raise CalibrationInputError(
                f'need 0 <= warmup_s < duration_s, got {self.warmup_s:g} and '
                f'{self.duration_s:g} s')
        if self.drain_max_s < 0.0:
            raise CalibrationInputError(f'drain_max_s must be >= 0, got {self.drain_max_s:g}')
        if not self.max_y > 0.0:
            raise CalibrationInputError(f'max_y must be > 0, got {self.max_y:g}')
        object.__setattr__(self, 'y_strata', tuple(float(e) for e in self.y_strata))
        strata_edges(self.max_y, self.y_strata)

    @property
    def n_runs(self) -> int:
        """Number of simulations: points x cycles x reps."""
        return self.n_points * len(self.cycles_s) * self.reps


@dataclass(frozen=True)
class DesignPoint:
    """One demand point of the design.

    Attributes:
        index: 0-based position in the design (part of every run's seed).
        demands_veh_h: approach demands ``{'E', 'S', 'W', 'N'}`` [veh/h].
        phase_ratios: flow ratios Y1..Y5 [-] (eq. calcflowratio).
        y_total: their sum Y [-].
    """

    index: int
    demands_veh_h: dict[str, int]
    phase_ratios: tuple[float, ...]
    y_total: float


@dataclass(frozen=True)
class Design:
    """The sampled design and what the rejection threw away.

    Attributes:
        points: the accepted points, in the order they were accepted.
        n_candidates: candidates drawn (accepted + rejected).
        n_over_max_y: rejected because Y >= max_y.
        n_over_1: of those, how many had Y >= 1 (oversaturated: no regressor).
        n_stratum_full: rejected because their Y stratum already had its points.
        y_edges: edges of the Y strata [-], from 0 to max_y.
    """

    points: tuple[DesignPoint, ...]
    n_candidates: int
    n_over_max_y: int
    n_over_1: int
    n_stratum_full: int
    y_edges: tuple[float, ...]


def _derived_seed(*key: int) -> int:
    """A 31-bit seed derived from the integers ``key`` (numpy SeedSequence)."""
    return int(np.random.SeedSequence([int(k) for k in key]).generate_state(1)[0] >> 1)


def strata_edges(max_y: float, y_strata: Sequence[float] = ()) -> tuple[float, ...]:
    """Edges ``(0, *y_strata, max_y)`` of the Y strata [-]; checked strictly increasing."""
    edges = (0.0, *(float(e) for e in y_strata), float(max_y))
    if any(not math.isfinite(e) for e in edges) or any(
            b <= a for a, b in zip(edges, edges[1:])):
        raise CalibrationInputError(
            f'Y strata edges must increase strictly from 0 to max_y, got {list(edges)}')
    return edges


def stratum_quotas(n_points: int, n_strata: int) -> tuple[int, ...]:
    """Points per stratum: as equal as possible, the remainder to the lowest strata."""
    full, rest = divmod(n_points, n_strata)
    return tuple(full + (1 if i < rest else 0) for i in range(n_strata))


def sample_design(
    n_points: int,
    seed: int,
    turning_ratios: Mapping[str, Mapping[str, float]],
    *,
    max_y: float = DEFAULT_MAX_Y,
    y_strata: Sequence[float] = (),
    levels_veh_h: Sequence[int] = DEMAND_LEVELS_VEH_H,
    left_phase: str = 'paper',
) -> Design:
    """Draw the design: Latin hypercube candidates, accepted by Y stratum, Y < ``max_y``.

    Candidates come from blocks b = 0, 1, ...: block b is :func:`latin_hypercube_design` of
    ``len(levels_veh_h)`` points seeded from (seed, b), so each block holds every level
    once per approach. A candidate is rejected if Y >= ``max_y``; otherwise it is accepted
    if its stratum ``[edge_i, edge_i+1)`` of :func:`strata_edges` still lacks points
    (quotas of :func:`stratum_quotas`). Without ``y_strata`` this is the plain rejection of
    Y >= ``max_y`` and the design for N points is a prefix of the one for N + 1.

    Plain Latin hypercube samples of four approaches put Y near the middle of its range
    (with the shipped ratios about 47 % of candidates have Y < 0.95 but under 1 % have
    Y < 0.5); the strata spread the accepted points over Y, which the regression on
    ``ln(Tl / (1 - Y))`` needs.

    Args:
        n_points: points wanted, >= 1.
        seed: design seed, >= 0.
        turning_ratios: mapping approach -> movement -> ratio [-].
        max_y: rejection threshold on Y [-], > 0.
        y_strata: inner edges of the Y strata [-], increasing, in (0, max_y).
        levels_veh_h: demand levels per approach [veh/h].

    Raises:
        CalibrationInputError: invalid arguments, or ``MAX_CANDIDATE_BLOCKS`` blocks did not
            fill every stratum.
    """
    if isinstance(n_points, bool) or not isinstance(n_points, int) or n_points < 1:
        raise CalibrationInputError(f'n_points must be an integer >= 1, got {n_points!r}')
    edges = strata_edges(max_y, y_strata)
    quotas = list(stratum_quotas(n_points, len(edges) - 1))
    levels = list(levels_veh_h)
    points: list[DesignPoint] = []
    n_candidates = n_over_max = n_over_1 = n_full = 0
    for block in range(MAX_CANDIDATE_BLOCKS):
        for demands in latin_hypercube_design(len(levels), _derived_seed(
                seed, _SEED_DESIGN, block), levels):
            n_candidates += 1
            ratios = flow_ratios(ApproachDemands.from_mapping(demands), turning_ratios,
                                 left_phase=left_phase)
            y_total = float(sum(ratios))
            if y_total >= max_y:
                n_over_max += 1
                n_over_1 += y_total >= 1.0
                continue
            stratum = bisect.bisect_right(edges, y_total) - 1
            if quotas[stratum] == 0:
                n_full += 1
                continue
            quotas[stratum] -= 1
            points.append(DesignPoint(len(points), dict(demands), tuple(ratios), y_total))
            if len(points) == n_points:
                return Design(tuple(points), n_candidates, n_over_max, n_over_1, n_full,
                              edges)
    raise CalibrationInputError(
        f'{MAX_CANDIDATE_BLOCKS} Latin hypercube blocks gave only {len(points)} of '
        f'{n_points} points in the Y strata {list(edges)}')


def run_seeds(design_seed: int, point: int, rep: int) -> tuple[int, int]:
    """Return (arrival seed, SUMO seed) of every run of (point, rep).

    Both depend on (design seed, point, rep) only, not on the cycle nor on the worker that
    runs it: all cycles of one (point, rep) share their arrivals and their SUMO seed
    (common random numbers), and results do not depend on the number of workers.
    """
    return (_derived_seed(design_seed, _SEED_RUN, point, rep),
            _derived_seed(design_seed, _SEED_SUMO, point, rep))


def plan_greens_s(cycle_s: float, phase_ratios: Sequence[float],
                  lost_time_s: float = LOST_TIME_S, step_s: float = 0.5) -> tuple[float, ...]:
    """Greens [s] of phases 1..5: ``(Tc - Tl) Yj / Y`` rounded to ``step_s``, sum Tc - Tl."""
    return round_greens_s(split_greens_s(cycle_s, phase_ratios, lost_time_s=lost_time_s),
                          step_s)


def left_lane_x(demands_veh_h: Mapping[str, float],
                turning_ratios: Mapping[str, Mapping[str, float]],
                greens_s: Sequence[float], cycle_s: float) -> float:
    """Estimated degree of saturation [-] of the busier east-west left-turn lane.

    ``max(yWl dW, yEl dE) / (LANE_SATURATION_VEH_H (g5 + EFFECTIVE_GREEN_EXTRA_S) / Tc)``:
    phase 5 serves each left turn on one lane, while eq. calcflowratio sizes its green by
    ``(yWl dW + yEl dE) / 7200`` as if four lanes carried them. A diagnostic of the report,
    not part of the calibration.
    """
    flow = max(float(demands_veh_h[a]) * float(turning_ratios[a]['l']) for a in ('W', 'E'))
    capacity = LANE_SATURATION_VEH_H * (greens_s[4] + EFFECTIVE_GREEN_EXTRA_S) / cycle_s
    return flow / capacity


def movement_flows_veh_h(demands_veh_h: Mapping[str, float],
                         turning_ratios: Mapping[str, Mapping[str, float]]
                         ) -> dict[str, dict[str, float]]:
    """Movement flows ``approach -> movement -> veh/h`` = approach demand x turning ratio."""
    return {d: {m: float(demands_veh_h[d]) * float(turning_ratios[d][m]) for m in MOVEMENTS}
            for d in APPROACHES}


def draw_departures(rates_veh_h: Sequence[float], end_s: float,
                    rng: np.random.Generator) -> list[tuple[float, int]]:
    """Poisson departures over ``[0, end_s)``: sorted ``(time s, route index)`` pairs.

    Times are rounded to 0.01 s (as written in the route file). Route r's departures are
    drawn as a Poisson process of rate ``rates_veh_h[r]``, routes in order.
    """
    out = []
    for r, rate in enumerate(rates_veh_h):
        if rate <= 0.0:
            continue
        mean_gap_s = 3600.0 / rate
        n_max = int(end_s / mean_gap_s + 10.0 * math.sqrt(end_s / mean_gap_s) + 20)
        while True:
            times = np.cumsum(rng.exponential(mean_gap_s, size=n_max))
            if times[-1] >= end_s:
                break
            n_max *= 2  # practically never: the first draw covers end_s by 10 sd
        out.extend((round(float(t), 2), r) for t in times[times < end_s])
    out.sort()
    return out
