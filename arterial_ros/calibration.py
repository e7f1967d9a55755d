"""Simulation-based calibration of the cycle length model (``calibrate_signals``).

Subsection "Cycle Length Model" of Yuan & Ioannou: on the isolated five-phase intersection
(network ``isolated_intersection``), simulate every cycle of {40, 50, ..., 180} s at each
demand point, score each cycle by ``P = 0.4 Tt/Tt0 + 0.3 F/F0 + 0.3 E/E0`` against the
Tc = 60 s base of the same point and repetition, keep the best cycle of each point and fit
``Tc = alpha1 ln(Tl / (1 - Y)) + alpha2`` by least squares. The arithmetic (design, Y, P,
best cycle, fit) lives in :mod:`arterial_ros.calibration_design`; this module runs SUMO
through the simulator seam (:class:`sim_ros.sumo_seam.Simulation`), one simulation per
worker process, and writes ``config/cycle_model.yaml`` and the figure.

Choices (see docs/SIGNALS.md for the reasons):

* **Design.** Candidates come from successive 17-point Latin hypercubes over the paper's
  grid {400, ..., 2000} veh/h per approach (block b seeded from (seed, b)). A candidate whose
  Y >= ``max_y`` (default 0.95) is rejected before it is simulated; the others are accepted
  while their Y stratum (default [0, 0.5), [0.5, 0.65), [0.65, 0.8), [0.8, 0.95)) lacks its
  share of the ``n_points``. Points with Y >= 1 that are simulated anyway (``max_y > 1``)
  are reported and left out of the fit, where ``ln(Tl / (1 - Y))`` is undefined.
* **Demand.** Approach demand times the mean turning ratios of intersection 1 of
  ``config/demand.yaml``; every vehicle is written with its own departure time, drawn as a
  Poisson process per route from a generator seeded by (seed, point, rep). All cycles of
  one (point, rep) see the same arrivals and the same SUMO seed (common random numbers), so
  that P compares the cycles, not the noise.
* **Measured cohort.** The vehicles scheduled to depart in ``[warmup_s, duration_s)``.
  Arrivals stop at ``duration_s`` and the simulation goes on until every cohort vehicle has
  arrived (the cohort's travel times do not depend on vehicles behind it), at most
  ``drain_max_s`` more. Tt is measured from the *scheduled* departure, so time spent
  waiting to enter the network counts. A cohort vehicle still in the network at the cap
  counts with its time, fuel and CO2 so far; one that never entered counts with its waiting
  time and no fuel or CO2. Such censored vehicles are counted in the output.
* **Best cycle.** Per point, the cycle with the lowest P averaged over the repetitions
  (each P relative to the 60 s base of its own repetition); ties go to the shorter cycle.
* **No teleports.** The runs switch SUMO's teleporting off (:data:`TIME_TO_TELEPORT_S`):
  a jammed vehicle waits and counts, instead of jumping past the queue with an invalid
  fuel and CO2 reading.

Units: demand veh/h, time s, fuel and CO2 mg per vehicle (SUMO's HBEFA4 outputs).

    calibrate_signals [--points N] [--reps R] [--seed S] [--workers W] [--duration-s T]
                      [--warmup-s T] [--drain-max-s T] [--max-y Y] [--y-strata Y ...]
                      [--cycles S ...] [--quick] [--out config/cycle_model.yaml]
                      [--plot docs/figures/cycle_model.png] [--no-progress]
"""
from __future__ import annotations

import argparse
import bisect
import dataclasses
from dataclasses import dataclass
import math
import multiprocessing
import os
from pathlib import Path
import shlex
import shutil
import sys
import tempfile
import time
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from arterial_ros.calibration_design import (
    BASE_CYCLE_S,
    CYCLE_OPTIONS_S,
    DEMAND_LEVELS_VEH_H,
    PERFORMANCE_WEIGHTS,
    CalibrationInputError,
    CycleFit,
    best_cycle,
    fit_cycle_model,
    latin_hypercube_design,
    performance_index,
)
from arterial_ros.planner import (
    APPROACHES,
    LOST_TIME_S,
    MOVEMENTS,
    PAPER_CYCLE_MODEL,
    ApproachDemands,
    CycleModel,
    flow_ratios,
    round_greens_s,
    split_greens_s,
)
from sim_ros.config import ConfigError, config_path, load_yaml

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
DEFAULT_OUT = 'config/cycle_model.yaml'
DEFAULT_PLOT = 'docs/figures/cycle_model.png'

QUICK = {'points': 3, 'reps': 1, 'cycles_s': (40, 60, 120), 'duration_s': 300.0,
         'warmup_s': 60.0, 'drain_max_s': 300.0}
"""``--quick``: a smoke-sized calibration (3 points x 3 cycles x 1 rep of 5 minutes)."""

MAX_CANDIDATE_BLOCKS = 1000
"""Give up sampling the design after this many blocks (max_y too low to accept enough)."""

LANE_SATURATION_VEH_H = 1800.0
"""Saturation flow of one lane [veh/h] (paper: 1800 veh/h/lane); for :func:`left_lane_x`."""

EFFECTIVE_GREEN_EXTRA_S = 1.0
"""Effective minus displayed green of a phase [s]: 3 s yellow used, 2 s start-up lost."""

TIME_TO_TELEPORT_S = -1.0
"""SUMO ``--time-to-teleport`` of the calibration runs: off (see calibration_sim_settings)."""

DRAIN_STEP_S = 30.0
"""Simulated time between two checks of whether the measured cohort has all arrived [s]."""

CYCLE_MODEL_NAME = 'sumo-calibrated'
"""Name of the :class:`CycleModel` that :func:`load_cycle_model` returns."""

MODEL_FILE = 'cycle_model.yaml'
"""File name of the fitted model in ``config/``."""

PER_LANE_MODEL_FILE = 'cycle_model_per_lane.yaml'
"""File name in ``config/`` of the model fitted with phase 5 sized by its critical lane
(``calibrate_signals --left-phase per_lane``; docs/SIGNALS.md)."""

_SEED_DESIGN, _SEED_RUN, _SEED_SUMO = 0xD5, 0xA7, 0x5E  # stream tags of the derived seeds
_ROOT = Path(__file__).resolve().parent.parent  # repository root (source checkout)


# --------------------------------------------------------------------------------------
# Settings and design (pure)
# --------------------------------------------------------------------------------------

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
    cycles_s: Tuple[int, ...] = CYCLE_OPTIONS_S
    duration_s: float = DEFAULT_DURATION_S
    warmup_s: float = DEFAULT_WARMUP_S
    drain_max_s: float = DEFAULT_DRAIN_MAX_S
    max_y: float = DEFAULT_MAX_Y
    y_strata: Tuple[float, ...] = DEFAULT_Y_STRATA
    levels_veh_h: Tuple[int, ...] = DEMAND_LEVELS_VEH_H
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
    demands_veh_h: Dict[str, int]
    phase_ratios: Tuple[float, ...]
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

    points: Tuple[DesignPoint, ...]
    n_candidates: int
    n_over_max_y: int
    n_over_1: int
    n_stratum_full: int
    y_edges: Tuple[float, ...]


def _derived_seed(*key: int) -> int:
    """A 31-bit seed derived from the integers ``key`` (numpy SeedSequence)."""
    return int(np.random.SeedSequence([int(k) for k in key]).generate_state(1)[0] >> 1)


def strata_edges(max_y: float, y_strata: Sequence[float] = ()) -> Tuple[float, ...]:
    """Edges ``(0, *y_strata, max_y)`` of the Y strata [-]; checked strictly increasing."""
    edges = (0.0, *(float(e) for e in y_strata), float(max_y))
    if any(not math.isfinite(e) for e in edges) or any(
            b <= a for a, b in zip(edges, edges[1:])):
        raise CalibrationInputError(
            f'Y strata edges must increase strictly from 0 to max_y, got {list(edges)}')
    return edges


def stratum_quotas(n_points: int, n_strata: int) -> Tuple[int, ...]:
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
    points: List[DesignPoint] = []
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


def run_seeds(design_seed: int, point: int, rep: int) -> Tuple[int, int]:
    """Return (arrival seed, SUMO seed) of every run of (point, rep).

    Both depend on (design seed, point, rep) only, not on the cycle nor on the worker that
    runs it: all cycles of one (point, rep) share their arrivals and their SUMO seed
    (common random numbers), and results do not depend on the number of workers.
    """
    return (_derived_seed(design_seed, _SEED_RUN, point, rep),
            _derived_seed(design_seed, _SEED_SUMO, point, rep))


def plan_greens_s(cycle_s: float, phase_ratios: Sequence[float],
                  lost_time_s: float = LOST_TIME_S, step_s: float = 0.5) -> Tuple[float, ...]:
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
                         ) -> Dict[str, Dict[str, float]]:
    """Movement flows ``approach -> movement -> veh/h`` = approach demand x turning ratio."""
    return {d: {m: float(demands_veh_h[d]) * float(turning_ratios[d][m]) for m in MOVEMENTS}
            for d in APPROACHES}


def draw_departures(rates_veh_h: Sequence[float], end_s: float,
                    rng: np.random.Generator) -> List[Tuple[float, int]]:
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


# --------------------------------------------------------------------------------------
# Cohort measures (pure)
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class VehicleRecord:
    """What the seam saw of one cohort vehicle (any unit consistent across runs)."""

    depart_s: float            # actual insertion [s]
    arrive_s: float            # NaN while under way
    fuel_mg: float
    co2_mg: float


@dataclass(frozen=True)
class CohortMeasure:
    """Averages over the measured cohort of one run.

    Attributes:
        n_vehicles: cohort size (scheduled departures in [warm-up, duration)).
        n_in_network: cohort vehicles still driving when the run ended (censored).
        n_not_entered: cohort vehicles still waiting to enter when the run ended (censored).
        tt_s: mean travel time [s], from the scheduled departure.
        fuel_mg: mean fuel [mg/veh].
        co2_mg: mean CO2 [mg/veh].
        entry_delay_s: mean wait between scheduled and actual departure [s].
    """

    n_vehicles: int
    n_in_network: int
    n_not_entered: int
    tt_s: float
    fuel_mg: float
    co2_mg: float
    entry_delay_s: float


def cohort_measure(scheduled_s: Mapping[str, float], finished: Mapping[str, VehicleRecord],
                   under_way: Mapping[str, VehicleRecord], end_s: float) -> CohortMeasure:
    """Average travel time, fuel and CO2 over the cohort, censored vehicles included.

    * finished: ``arrive - scheduled``, and its fuel and CO2;
    * still in the network at ``end_s``: ``end_s - scheduled``, fuel and CO2 so far;
    * not yet entered: ``end_s - scheduled``, no fuel, no CO2 (it was not simulated).

    Args:
        scheduled_s: cohort vehicle id -> scheduled departure [s].
        finished: id -> record of vehicles that arrived (others are ignored).
        under_way: id -> record of vehicles still in the network.
        end_s: time the run ended [s].

    Raises:
        CalibrationInputError: the cohort is empty.
    """
    if not scheduled_s:
        raise CalibrationInputError('the measured cohort is empty (no departures between '
                                    'the warm-up and the end of the arrivals)')
    tt = fuel = co2 = delay = 0.0
    n_open = n_out = 0
    for vid, t0 in scheduled_s.items():
        rec = finished.get(vid)
        if rec is not None:
            tt += rec.arrive_s - t0
        else:
            rec = under_way.get(vid)
            tt += end_s - t0
            if rec is None:
                n_out += 1
                delay += end_s - t0
                continue
            n_open += 1
        fuel += rec.fuel_mg
        co2 += rec.co2_mg
        delay += max(0.0, rec.depart_s - t0)
    n = len(scheduled_s)
    return CohortMeasure(n, n_open, n_out, tt / n, fuel / n, co2 / n, delay / n)


# --------------------------------------------------------------------------------------
# Runs (through the seam, in worker processes)
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RunSpec:
    """One simulation: a design point at one cycle, one repetition."""

    point: int
    rep: int
    cycle_s: int
    flows_veh_h: Dict[str, Dict[str, float]]
    greens_s: Tuple[float, ...]
    arrival_seed: int
    sumo_seed: int
    duration_s: float
    warmup_s: float
    drain_max_s: float

    @property
    def key(self) -> Tuple[int, int, int]:
        return (self.point, self.rep, self.cycle_s)


@dataclass(frozen=True)
class RunResult:
    """A run's cohort measure, when it ended [s] and its wall time [s]."""

    spec_key: Tuple[int, int, int]
    measure: CohortMeasure
    end_s: float
    wall_s: float


_WORKER: dict = {}  # per process: the built network and the settings, loaded once


def calibration_sim_settings(settings):
    """The shipped simulation settings with teleporting switched off.

    A vehicle that stands still for ``time_to_teleport_s`` (300 s) would otherwise jump
    past the queue, hiding the cost of a cycle that jams the approach; and while it jumps
    SUMO reports its fuel and CO2 as an invalid value (-2^30 mg/s), which the seam adds up.
    """
    return dataclasses.replace(settings, time_to_teleport_s=TIME_TO_TELEPORT_S)


def _worker_context():
    """The network and the simulation settings of this process (loaded on first use)."""
    if not _WORKER:
        from sim_ros.network import load_network
        from sim_ros.scenario import load_scenarios
        _WORKER['net'] = load_network(NETWORK)
        _WORKER['settings'] = calibration_sim_settings(load_scenarios().settings)
    return _WORKER['net'], _WORKER['settings']


def _write_vehicles(path: Path, routes, departures, vtype_xml: str) -> Dict[str, float]:
    """Write one ``<vehicle>`` per departure; return vehicle id -> scheduled time [s].

    Same attributes as :func:`sim_ros.demand.write_routes` (insertion on the best lane at
    the maximum speed), but explicit departures, so that the scheduled time is known.
    """
    lines = ['<routes>', vtype_xml]
    for r in routes:
        lines.append(f'  <route id="r_{r.flow_id}" edges="{" ".join(r.edges)}"/>')
    scheduled = {}
    counts = [0] * len(routes)
    for t, r in departures:
        vid = f'{routes[r].flow_id}.{counts[r]}'
        counts[r] += 1
        scheduled[vid] = t
        lines.append(f'  <vehicle id="{vid}" type="car" route="r_{routes[r].flow_id}" '
                     f'depart="{t:.2f}" departLane="best" departSpeed="max"/>')
    lines.append('</routes>')
    path.write_text('\n'.join(lines) + '\n')
    return scheduled


def simulate(spec: RunSpec) -> RunResult:
    """Run one (point, cycle, rep) in SUMO through the seam and measure its cohort."""
    from sim_ros.demand import DrawnDemand, build_routes
    from sim_ros.sumo_seam import Simulation, SimulationError

    t_wall = time.perf_counter()
    net, settings = _worker_context()
    drawn = DrawnDemand(freeway_input_veh_h=0.0, offramp_mean_veh_h=(), terminals={},
                        intersections={INTERSECTION: spec.flows_veh_h})
    routes = build_routes(net.layout, net.spec, drawn)
    rng = np.random.default_rng(spec.arrival_seed)
    departures = draw_departures([r.rate_veh_h for r in routes], spec.duration_s, rng)
    run_dir = Path(tempfile.mkdtemp(prefix='calib-run-'))
    try:
        routes_file = run_dir / 'vehicles.rou.xml'
        scheduled = _write_vehicles(routes_file, routes, departures,
                                    settings.vehicle.vtype_xml())
        cohort = {v: t for v, t in scheduled.items()
                  if spec.warmup_s <= t < spec.duration_s}
        sim = Simulation(net, settings, routes_file, seed=spec.sumo_seed,
                         warmup_s=spec.warmup_s, run_dir=run_dir, track='all')
        with sim:
            sim.set_signal_plan(INTERSECTION, float(spec.cycle_s), list(spec.greens_s))
            sim.advance(spec.duration_s)
            deadline = spec.duration_s + spec.drain_max_s
            while sim.time_s < deadline - 1e-9:
                if not any(t.vehicle in cohort for t in sim.open_trips()) \
                        and sim.pending_vehicles() == 0:
                    break
                sim.advance(min(DRAIN_STEP_S, deadline - sim.time_s))
            end_s = sim.time_s
            finished = {t.vehicle: VehicleRecord(t.depart_s, t.arrive_s, t.fuel_mg, t.co2_mg)
                        for t in sim.trips if t.vehicle in cohort}
            open_ = {t.vehicle: VehicleRecord(t.depart_s, t.arrive_s, t.fuel_mg, t.co2_mg)
                     for t in sim.open_trips() if t.vehicle in cohort}
        bad = sorted(v for v, rec in {**finished, **open_}.items()
                     if not (rec.fuel_mg >= 0.0 and rec.co2_mg >= 0.0))
        if bad:
            raise SimulationError(
                f'run (point {spec.point}, rep {spec.rep}, cycle {spec.cycle_s} s): the seam '
                f'reported negative or NaN fuel/CO2 for {len(bad)} vehicle(s), e.g. {bad[:3]}')
        measure = cohort_measure(cohort, finished, open_, end_s)
    finally:
        shutil.rmtree(run_dir, ignore_errors=True)
    return RunResult(spec.key, measure, end_s, time.perf_counter() - t_wall)


def run_specs(specs: Sequence[RunSpec], workers: int,
              progress: Optional[Callable[[RunResult], None]] = None
              ) -> Dict[Tuple[int, int, int], RunResult]:
    """Run every spec, ``workers`` SUMO processes at a time; results keyed by spec key.

    ``workers == 1`` runs in this process (one simulation at a time); more use a 'spawn'
    pool (libsumo holds one simulation per process). Each result depends on its spec only.
    """
    results = {}
    if workers <= 1:
        for spec in specs:
            res = simulate(spec)
            results[res.spec_key] = res
            if progress is not None:
                progress(res)
        return results
    ctx = multiprocessing.get_context('spawn')
    with ctx.Pool(processes=workers, initializer=_worker_context) as pool:
        for res in pool.imap_unordered(simulate, specs, chunksize=1):
            results[res.spec_key] = res
            if progress is not None:
                progress(res)
    return results


# --------------------------------------------------------------------------------------
# Calibration
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class PointResult:
    """Scores of one design point.

    Attributes:
        point: the design point.
        p_by_rep: per repetition, cycle [s] -> P [-] (against that rep's 60 s base).
        mean_p: cycle [s] -> P averaged over the repetitions [-].
        best_cycle_s: the cycle with the lowest mean P [s].
        in_fit: False when Y >= 1 (no regressor).
        censored_share: cycle [s] -> share of the cohort still in the network or not yet
            entered when the run ended, averaged over the repetitions [-].
    """

    point: DesignPoint
    p_by_rep: Tuple[Dict[int, float], ...]
    mean_p: Dict[int, float]
    best_cycle_s: int
    in_fit: bool
    censored_share: Dict[int, float]


@dataclass(frozen=True)
class CalibrationResult:
    """Everything a calibration produced."""

    settings: CalibrationSettings
    turning_ratios: Dict[str, Dict[str, float]]
    design: Design
    points: Tuple[PointResult, ...]
    runs: Dict[Tuple[int, int, int], RunResult]
    fit: CycleFit
    lost_time_s: float
    wall_s: float
    workers: int = 1
    green_step_s: float = 0.5
    command: str = ''
    sumo_version: str = ''
    demand_source: str = ''

    @property
    def censored_vehicles(self) -> Tuple[int, int, int]:
        """(cohort vehicles in all runs, still in the network at the end, never entered)."""
        ms = [r.measure for r in self.runs.values()]
        return (sum(m.n_vehicles for m in ms), sum(m.n_in_network for m in ms),
                sum(m.n_not_entered for m in ms))


def build_specs(settings: CalibrationSettings, design: Design,
                turning_ratios: Mapping[str, Mapping[str, float]],
                lost_time_s: float = LOST_TIME_S, green_step_s: float = 0.5
                ) -> List[RunSpec]:
    """Every run of the calibration, in (point, rep, cycle) order, greens of the planner."""
    specs = []
    for p in design.points:
        flows = movement_flows_veh_h(p.demands_veh_h, turning_ratios)
        for rep in range(settings.reps):
            arrival_seed, sumo_seed = run_seeds(settings.seed, p.index, rep)
            for cycle in settings.cycles_s:
                specs.append(RunSpec(
                    point=p.index, rep=rep, cycle_s=cycle, flows_veh_h=flows,
                    greens_s=plan_greens_s(cycle, p.phase_ratios, lost_time_s, green_step_s),
                    arrival_seed=arrival_seed, sumo_seed=sumo_seed,
                    duration_s=settings.duration_s, warmup_s=settings.warmup_s,
                    drain_max_s=settings.drain_max_s))
    return specs


def score_points(settings: CalibrationSettings, design: Design,
                 runs: Mapping[Tuple[int, int, int], RunResult]) -> Tuple[PointResult, ...]:
    """P of every run against the 60 s base of its (point, rep); best cycle per point."""
    out = []
    for p in design.points:
        by_rep = []
        for rep in range(settings.reps):
            base = runs[(p.index, rep, BASE_CYCLE_S)].measure
            by_rep.append({
                c: performance_index(m.tt_s, m.fuel_mg, m.co2_mg,
                                     base.tt_s, base.fuel_mg, base.co2_mg)
                for c in settings.cycles_s
                for m in (runs[(p.index, rep, c)].measure,)})
        mean_p = {c: float(np.mean([r[c] for r in by_rep])) for c in settings.cycles_s}
        censored = {c: float(np.mean([
            (m.n_in_network + m.n_not_entered) / m.n_vehicles
            for rep in range(settings.reps) for m in (runs[(p.index, rep, c)].measure,)]))
            for c in settings.cycles_s}
        out.append(PointResult(p, tuple(by_rep), mean_p, int(best_cycle(mean_p)),
                               in_fit=p.y_total < 1.0, censored_share=censored))
    return tuple(out)


def _versions() -> str:
    try:
        from importlib.metadata import version
        return version('eclipse-sumo')
    except Exception:  # noqa: BLE001 - only a label in the output
        return 'unknown'


def calibrate(settings: CalibrationSettings, *, workers: int = DEFAULT_WORKERS,
              demand_path: Optional[Path] = None, progress: bool = False,
              command: str = '') -> CalibrationResult:
    """Sample the design, simulate every run, score, fit. See the module docstring.

    Args:
        settings: what to simulate.
        workers: SUMO processes at a time (1: in this process).
        demand_path: demand table for the turning ratios (default config/demand.yaml).
        progress: show a tqdm bar over the runs on stderr.
        command: the command line, recorded in the result.

    Raises:
        CalibrationInputError: the design cannot be drawn or fewer than 2 distinct Y < 1.
        ConfigError, NetworkBuildError, SimulationError: from the config and the seam.
    """
    from sim_ros.demand import load_demand_table, mean_turning_ratios
    from sim_ros.network import load_network
    from sim_ros.scenario import load_scenarios

    t0 = time.perf_counter()
    table = load_demand_table(demand_path)
    if INTERSECTION not in table.intersections:
        raise ConfigError(f'{table.source}: intersections: no row for intersection '
                          f'{INTERSECTION}')
    ratios = mean_turning_ratios(table)[INTERSECTION]
    sim_settings = load_scenarios().settings
    lost_time_s = sim_settings.lost_time_s
    design = sample_design(settings.n_points, settings.seed, ratios, max_y=settings.max_y,
                           y_strata=settings.y_strata, levels_veh_h=settings.levels_veh_h,
                           left_phase=settings.left_phase)
    load_network(NETWORK)  # build (or check) the cache once, before the workers read it
    specs = build_specs(settings, design, ratios, lost_time_s, sim_settings.step_length_s)

    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(specs), unit='run', desc='calibrate_signals', file=sys.stderr,
                   dynamic_ncols=True)
    try:
        runs = run_specs(specs, workers, (lambda _res: bar.update(1)) if bar else None)
    finally:
        if bar is not None:
            bar.close()

    points = score_points(settings, design, runs)
    fitted = [r for r in points if r.in_fit]
    fit = fit_cycle_model([r.point.y_total for r in fitted],
                          [r.best_cycle_s for r in fitted], lost_time_s)
    return CalibrationResult(
        settings=settings, turning_ratios=ratios, design=design, points=points, runs=runs,
        fit=fit, lost_time_s=lost_time_s, wall_s=time.perf_counter() - t0,
        workers=max(1, workers), green_step_s=sim_settings.step_length_s, command=command,
        sumo_version=_versions(), demand_source=str(table.source))


# --------------------------------------------------------------------------------------
# Output: YAML, loader, figure, summary
# --------------------------------------------------------------------------------------

def _r(value: float, digits: int = 4) -> float:
    return float(round(float(value), digits))


def result_document(result: CalibrationResult) -> dict:
    """The content of ``cycle_model.yaml`` (plain data, for yaml.safe_dump)."""
    s, d, fit = result.settings, result.design, result.fit
    n_veh, n_open, n_out = result.censored_vehicles
    return {
        'alpha1': fit.alpha1,
        'alpha2': fit.alpha2,
        'lost_time_s': fit.lost_time_s,
        'r_squared': fit.r_squared,
        'n_points': fit.n_points,
        'paper': {'alpha1': PAPER_CYCLE_MODEL.alpha1, 'alpha2': PAPER_CYCLE_MODEL.alpha2,
                  'lost_time_s': PAPER_CYCLE_MODEL.lost_time_s,
                  'source': 'Yuan & Ioannou, VISSIM 10'},
        'command': result.command,
        'design': {
            'kind': ('latin_hypercube_candidates_stratified_by_y' if s.y_strata
                     else 'latin_hypercube_candidates_with_rejection'),
            'network': NETWORK,
            'seed': s.seed,
            'n_points': s.n_points,
            'reps': s.reps,
            'demand_levels_veh_h': list(s.levels_veh_h),
            'left_phase_ratio': s.left_phase,
            'max_y': s.max_y,
            'y_strata_edges': list(d.y_edges),
            'candidates_drawn': d.n_candidates,
            'candidates_rejected_y_over_max': d.n_over_max_y,
            'candidates_rejected_y_over_1': d.n_over_1,
            'candidates_rejected_stratum_full': d.n_stratum_full,
            'points_y_over_1_excluded_from_fit': sum(not p.in_fit for p in result.points),
            'cycles_s': list(s.cycles_s),
            'base_cycle_s': BASE_CYCLE_S,
            'weights': list(PERFORMANCE_WEIGHTS),
            'duration_s': s.duration_s,
            'warmup_s': s.warmup_s,
            'drain_max_s': s.drain_max_s,
            'time_to_teleport_s': TIME_TO_TELEPORT_S,
            'best_cycle': 'lowest P averaged over the reps',
            'saturation_flow_veh_h': 7200.0,
            'sumo_version': result.sumo_version,
            'runs': len(result.runs),
            'cohort_vehicles': n_veh,
            'censored_in_network': n_open,
            'censored_not_entered': n_out,
            'wall_s': _r(result.wall_s, 1),
        },
        'turning_ratios': {
            'source': f'{_relative(result.demand_source)}: intersection {INTERSECTION}, '
                      'mean flows',
            **{a: {m: _r(result.turning_ratios[a][m]) for m in MOVEMENTS}
               for a in APPROACHES}},
        'points': [{
            'index': r.point.index,
            'demands_veh_h': dict(r.point.demands_veh_h),
            'y_total': _r(r.point.y_total),
            'best_cycle_s': r.best_cycle_s,
            'in_fit': r.in_fit,
            'censored_share_at_best': _r(r.censored_share[r.best_cycle_s]),
            'left_lane_x_at_best': _r(_left_x(result, r)),
            'mean_p': {c: _r(v) for c, v in r.mean_p.items()},
        } for r in result.points],
    }


_HEADER = """\
# Fitted cycle length model Tc = alpha1 ln(Tl / (1 - Y)) + alpha2 (Yuan & Ioannou,
# eq. modifiedwebstermodel), calibrated in SUMO on the isolated intersection.
# Written by calibrate_signals (arterial_ros/calibration.py); do not edit by hand: rerun
# the command below. Read by arterial_ros.calibration.load_cycle_model. See docs/SIGNALS.md.
"""


def write_cycle_model(path: Path, result: CalibrationResult) -> None:
    """Write ``result`` as YAML (see :func:`result_document`) to ``path``."""
    import yaml

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = yaml.safe_dump(result_document(result), sort_keys=False, width=95,
                          default_flow_style=None)
    path.write_text(_HEADER + text, encoding='utf-8')


def load_cycle_model(path: Optional[Path] = None) -> CycleModel:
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
    alpha2 = top.number('alpha2')
    lost = top.number('lost_time_s', min=0.0)
    if lost <= 0.0:
        raise top.error(f'must be > 0, got {lost!r}', 'lost_time_s')
    return CycleModel(alpha1=alpha1, alpha2=alpha2, lost_time_s=lost, name=CYCLE_MODEL_NAME)


def cycle_model_by_name(name: str, path: Optional[Path] = None) -> CycleModel:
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


def model_cycles_s(model: CycleModel, y_values: Sequence[float],
                   lo_s: float = CYCLE_OPTIONS_S[0], hi_s: float = CYCLE_OPTIONS_S[-1]
                   ) -> List[float]:
    """Raw model cycles [s] at each Y, clamped to [lo_s, hi_s] (for the comparison table)."""
    return [min(hi_s, max(lo_s, model.raw_cycle_s(y))) for y in y_values]


def plot_result(result: CalibrationResult, path: Path) -> None:
    """Data points with the fitted and the paper's curves, vs Y and vs ln(Tl / (1 - Y))."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fitted = result.fit.cycle_model(CYCLE_MODEL_NAME)
    tl = result.lost_time_s
    pts = [r for r in result.points if r.in_fit]
    y = np.array([r.point.y_total for r in pts])
    c = np.array([r.best_cycle_s for r in pts])
    y_grid = np.linspace(0.2, 0.97, 300)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.3))
    for ax, use_x in zip(axes, (False, True)):
        xs = np.log(tl / (1 - y)) if use_x else y
        xg = np.log(tl / (1 - y_grid)) if use_x else y_grid
        # Repeated (Y, cycle) pairs are drawn larger so that no point hides another.
        pairs, counts = np.unique(np.stack([xs, c], axis=1), axis=0, return_counts=True)
        ax.scatter(pairs[:, 0], pairs[:, 1], s=25 * counts, color='k', zorder=3,
                   label=f'best cycle of a demand point ({len(pts)})')
        ax.plot(xg, [fitted.raw_cycle_s(v) for v in y_grid], color='C0',
                label=f'SUMO fit: {result.fit.alpha1:.1f} ln(Tl/(1-Y)) '
                      f'{result.fit.alpha2:+.1f}, R² = {result.fit.r_squared:.2f}')
        ax.plot(xg, [PAPER_CYCLE_MODEL.raw_cycle_s(v) for v in y_grid], color='C3', ls='--',
                label=f'paper (VISSIM): {PAPER_CYCLE_MODEL.alpha1:.1f} ln(Tl/(1-Y)) '
                      f'{PAPER_CYCLE_MODEL.alpha2:+.1f}')
        for lim in (CYCLE_OPTIONS_S[0], CYCLE_OPTIONS_S[-1]):
            ax.axhline(lim, color='0.6', lw=0.8, ls=':')
        ax.set_ylim(0, 220)
        ax.set_xlabel('ln(Tl / (1 - Y))' if use_x else 'flow ratio sum Y [-]')
        ax.set_ylabel('cycle Tc [s]')
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc='upper left')
    s = result.settings
    fig.suptitle(f'Cycle length model, isolated intersection (SUMO {result.sumo_version}): '
                 f'{s.n_points} points x {len(s.cycles_s)} cycles x {s.reps} reps, '
                 f'arrivals {s.duration_s / 60:g} min ({s.warmup_s / 60:g} min warm-up), '
                 f'Tl = {tl:g} s', fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


COMPARE_Y = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
"""Y values of the printed model comparison."""


def format_summary(result: CalibrationResult) -> str:
    """The printed report: design, per-point best cycles, fit, comparison with the paper."""
    s, d, fit = result.settings, result.design, result.fit
    n_veh, n_open, n_out = result.censored_vehicles
    ratios = ', '.join(f'{a} ' + '/'.join(f'{result.turning_ratios[a][m]:.3f}'
                                          for m in MOVEMENTS) for a in APPROACHES)
    strata = ', '.join(f'[{lo:g}, {hi:g})' for lo, hi in zip(d.y_edges, d.y_edges[1:]))
    lines = [
        f'Cycle model calibration on {NETWORK} (SUMO {result.sumo_version})',
        f'design: seed {s.seed}, {s.n_points} points from Latin hypercube blocks over '
        f'{s.levels_veh_h[0]}-{s.levels_veh_h[-1]} veh/h, Y strata {strata}, '
        f'phase 5 ratio {s.left_phase!r}',
        f'  {d.n_candidates} candidates drawn: {len(d.points)} accepted, {d.n_over_max_y} '
        f'rejected with Y >= {s.max_y:g} ({d.n_over_1} of them Y >= 1), '
        f'{d.n_stratum_full} rejected as their stratum was full',
        f'runs: {len(result.runs)} = {s.n_points} points x {len(s.cycles_s)} cycles '
        f'x {s.reps} reps; cohort = departures in [{s.warmup_s:g}, {s.duration_s:g}) s, '
        f'run-out <= {s.drain_max_s:g} s',
        f'turning ratios l/t/r ({_relative(result.demand_source)}, intersection '
        f'{INTERSECTION}): {ratios}',
        f'cohort vehicles over all runs {n_veh}; still under way at the end: {n_open} in '
        f'the network, {n_out} not entered',
        '',
        '  pt     E     S     W     N      Y  best Tc  per rep  P(best)  P(40)  P(180)'
        '  cens(best)  left x',
    ]
    lo, hi = s.cycles_s[0], s.cycles_s[-1]
    for r in sorted(result.points, key=lambda r: (r.point.y_total, r.point.index)):
        dm = r.point.demands_veh_h
        flag = '' if r.in_fit else '  (Y >= 1: not fitted)'
        per_rep = '/'.join(str(best_cycle(p)) for p in r.p_by_rep)
        lines.append(
            f'  {r.point.index:2d}  {dm["E"]:4d}  {dm["S"]:4d}  {dm["W"]:4d}  {dm["N"]:4d}  '
            f'{r.point.y_total:5.3f}  {r.best_cycle_s:5d} s  {per_rep:>7s}  '
            f'{r.mean_p[r.best_cycle_s]:7.4f}'
            f'  {r.mean_p[lo]:5.3f}  {r.mean_p[hi]:6.3f}  '
            f'{100 * r.censored_share[r.best_cycle_s]:8.1f} %  '
            f'{_left_x(result, r):6.2f}{flag}')
    n_excl = sum(not r.in_fit for r in result.points)
    lines += [
        '  per rep: best cycle of each repetition; P(..): mean P at that cycle;',
        '  cens(best): share of the cohort still under way when its run ended (best cycle);',
        f'  left x: busier left-turn flow / ({LANE_SATURATION_VEH_H:g} veh/h x (phase-5 green '
        f'+ {EFFECTIVE_GREEN_EXTRA_S:g} s) / Tc)',
        '  at the best cycle, an estimate of that lane\'s degree of saturation',
        '',
        f'fit over {fit.n_points} points ({n_excl} with Y >= 1 excluded): '
        f'alpha1 = {fit.alpha1:.1f} s, alpha2 = {fit.alpha2:.1f} s, '
        f'R^2 = {fit.r_squared:.3f}',
        f'paper (VISSIM): alpha1 = {PAPER_CYCLE_MODEL.alpha1:.1f} s, '
        f'alpha2 = {PAPER_CYCLE_MODEL.alpha2:.1f} s',
        '',
        '  Y     ' + ''.join(f'{y:7.1f}' for y in COMPARE_Y),
        '  SUMO  ' + ''.join(f'{c:7.0f}' for c in model_cycles_s(
            fit.cycle_model(), COMPARE_Y)),
        '  paper ' + ''.join(f'{c:7.0f}' for c in model_cycles_s(
            PAPER_CYCLE_MODEL, COMPARE_Y)),
        '  (model cycle in s, clamped to 40-180 s, before snapping to the 10 s grid)',
        '',
        f'wall time {result.wall_s:.0f} s with {result.workers} worker(s)',
    ]
    return '\n'.join(lines)


def _left_x(result: CalibrationResult, r: PointResult) -> float:
    """:func:`left_lane_x` of point ``r`` at its best cycle."""
    greens = plan_greens_s(r.best_cycle_s, r.point.phase_ratios, result.lost_time_s,
                           result.green_step_s)
    return left_lane_x(r.point.demands_veh_h, result.turning_ratios, greens, r.best_cycle_s)


def _relative(path) -> str:
    """``path`` relative to the repository root when it lies below it."""
    try:
        return str(Path(path).resolve().relative_to(_ROOT))
    except ValueError:
        return str(path)


# --------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------

def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='calibrate_signals',
        description='Calibrate the cycle length model Tc = alpha1 ln(Tl/(1-Y)) + alpha2 in '
                    'SUMO on the isolated intersection (Yuan & Ioannou, "Cycle Length '
                    'Model"). See docs/SIGNALS.md.')
    p.add_argument('--points', type=int, help=f'demand points (default {DEFAULT_POINTS}; '
                   f'quick {QUICK["points"]})')
    p.add_argument('--reps', type=int, help=f'repetitions per point and cycle (default '
                   f'{DEFAULT_REPS}; quick {QUICK["reps"]})')
    p.add_argument('--seed', type=int, default=DEFAULT_SEED,
                   help=f'design seed (default {DEFAULT_SEED})')
    p.add_argument('--workers', type=int, default=DEFAULT_WORKERS,
                   help=f'SUMO processes at a time (default {DEFAULT_WORKERS})')
    p.add_argument('--duration-s', type=float, help=f'end of the arrivals, s (default '
                   f'{DEFAULT_DURATION_S:g}; quick {QUICK["duration_s"]:g})')
    p.add_argument('--warmup-s', type=float, help=f'start of the measured departures, s '
                   f'(default {DEFAULT_WARMUP_S:g}; quick {QUICK["warmup_s"]:g})')
    p.add_argument('--drain-max-s', type=float, help=f'longest run-out after the arrivals '
                   f'end, s (default {DEFAULT_DRAIN_MAX_S:g}; quick {QUICK["drain_max_s"]:g})')
    p.add_argument('--max-y', type=float, default=DEFAULT_MAX_Y,
                   help=f'reject design candidates with Y >= this (default {DEFAULT_MAX_Y})')
    p.add_argument('--y-strata', type=float, nargs='*', metavar='Y',
                   default=list(DEFAULT_Y_STRATA),
                   help='inner edges of the Y strata that share the points equally (default '
                        f'{" ".join(map(str, DEFAULT_Y_STRATA))}; none: plain rejection)')
    p.add_argument('--cycles', type=int, nargs='+', metavar='S',
                   help='cycles to simulate, s (default 40 50 ... 180; quick 40 60 120); '
                        f'must include {BASE_CYCLE_S}')
    p.add_argument('--left-phase', choices=('paper', 'per_lane'), default='paper',
                   help="phase 5's flow ratio: the paper's sum over the approach (default) "
                        'or its critical lane (docs/SIGNALS.md)')
    p.add_argument('--quick', action='store_true',
                   help='smoke-sized run (3 points x 3 cycles x 1 rep of 5 min); writes '
                        'files only where --out / --plot are given')
    p.add_argument('--out', type=Path, help=f'fitted model YAML (default {DEFAULT_OUT}; '
                   'none with --quick)')
    p.add_argument('--plot', type=Path, help=f'figure (default {DEFAULT_PLOT}; none with '
                   '--quick)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    return p


def settings_from_args(args: argparse.Namespace) -> CalibrationSettings:
    """Resolve the CLI options (``--quick`` changes the defaults) into settings."""
    quick = args.quick

    def pick(value, full, quick_value):
        return value if value is not None else (quick_value if quick else full)

    return CalibrationSettings(
        n_points=pick(args.points, DEFAULT_POINTS, QUICK['points']),
        reps=pick(args.reps, DEFAULT_REPS, QUICK['reps']),
        seed=args.seed,
        cycles_s=tuple(pick(args.cycles, CYCLE_OPTIONS_S, QUICK['cycles_s'])),
        duration_s=pick(args.duration_s, DEFAULT_DURATION_S, QUICK['duration_s']),
        warmup_s=pick(args.warmup_s, DEFAULT_WARMUP_S, QUICK['warmup_s']),
        drain_max_s=pick(args.drain_max_s, DEFAULT_DRAIN_MAX_S, QUICK['drain_max_s']),
        max_y=args.max_y, y_strata=tuple(args.y_strata), left_phase=args.left_phase)


def main(argv: Optional[List[str]] = None) -> int:
    """``calibrate_signals``: run the calibration, print the summary, write the outputs."""
    from sim_ros.network import NetworkBuildError
    from sim_ros.sumo_seam import SimulationError

    argv = list(sys.argv[1:] if argv is None else argv)
    args = _parser().parse_args(argv)
    out = args.out if args.out is not None or args.quick else _ROOT / DEFAULT_OUT
    plot = args.plot if args.plot is not None or args.quick else _ROOT / DEFAULT_PLOT
    try:
        if args.workers < 1:
            raise CalibrationInputError(f'--workers must be >= 1, got {args.workers}')
        settings = settings_from_args(args)
        result = calibrate(settings, workers=args.workers,
                           progress=not args.no_progress,
                           command=shlex.join(['calibrate_signals', *argv]))
    except (CalibrationInputError, ConfigError, NetworkBuildError, SimulationError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    print(format_summary(result))
    if out is not None:
        write_cycle_model(out, result)
        print(f'wrote {_shown(out)}')
    if plot is not None:
        plot_result(result, plot)
        print(f'wrote {_shown(plot)}')
    return 0


def _shown(path: Path) -> str:
    """``path`` relative to the working directory when it lies below it."""
    try:
        return str(Path(path).resolve().relative_to(Path(os.getcwd()).resolve()))
    except ValueError:
        return str(path)


if __name__ == '__main__':
    sys.exit(main())
