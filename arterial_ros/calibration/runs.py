"""The SUMO side of the cycle model calibration: one run per (point, cycle, rep).

A :class:`RunSpec` is simulated on the isolated intersection (:data:`NETWORK`) through the
simulator seam (:class:`sim_ros.sumo_seam.Simulation`), one simulation per worker process,
and measured over its cohort (:mod:`arterial_ros.calibration.cohort`). Each result depends
on its spec only, not on the worker that ran it.

* **No teleports.** The runs switch SUMO's teleporting off (:data:`TIME_TO_TELEPORT_S`):
  a jammed vehicle waits and counts, instead of jumping past the queue with an invalid
  fuel and CO2 reading.

Units: flows veh/h, times and greens s, fuel and CO2 mg per vehicle. See docs/SIGNALS.md.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
import concurrent.futures as cf
import dataclasses
from dataclasses import dataclass
from pathlib import Path
import shutil
import tempfile
import time

import numpy as np

from arterial_ros.calibration.cohort import CohortMeasure, VehicleRecord, cohort_measure
from arterial_ros.calibration.design import INTERSECTION, NETWORK, draw_departures
from ftc_contracts.processes import spawn_pool
from sim_ros.demand import DrawnDemand, build_routes
from sim_ros.network import BuiltNetwork, load_network
from sim_ros.scenario import SimulationSettings, load_scenarios
from sim_ros.sumo_seam import Simulation, SimulationError

TIME_TO_TELEPORT_S = -1.0
"""SUMO ``--time-to-teleport`` of the calibration runs: off (see calibration_sim_settings)."""

DRAIN_STEP_S = 30.0
"""Simulated time between two checks of whether the measured cohort has all arrived [s]."""


@dataclass(frozen=True)
class RunSpec:
    """One simulation: a design point at one cycle, one repetition."""

    point: int
    rep: int
    cycle_s: int
    flows_veh_h: dict[str, dict[str, float]]
    greens_s: tuple[float, ...]
    arrival_seed: int
    sumo_seed: int
    duration_s: float
    warmup_s: float
    drain_max_s: float

    @property
    def key(self) -> tuple[int, int, int]:
        return (self.point, self.rep, self.cycle_s)


@dataclass(frozen=True)
class RunResult:
    """A run's cohort measure, when it ended [s] and its wall time [s]."""

    spec_key: tuple[int, int, int]
    measure: CohortMeasure
    end_s: float
    wall_s: float


def calibration_sim_settings(settings: SimulationSettings) -> SimulationSettings:
    """The shipped simulation settings with teleporting switched off.

    A vehicle that stands still for ``time_to_teleport_s`` (300 s) would otherwise jump
    past the queue, hiding the cost of a cycle that jams the approach; and while it jumps
    SUMO reports its fuel and CO2 as an invalid value (-2^30 mg/s), which the seam adds up.
    """
    return dataclasses.replace(settings, time_to_teleport_s=TIME_TO_TELEPORT_S)


@dataclass(frozen=True)
class WorkerContext:
    """What every run of one process shares: the built network and the settings."""

    net: BuiltNetwork
    settings: SimulationSettings


_worker_cache: WorkerContext | None = None
"""The per-process cache of :func:`worker_context`: ``None`` until the first call.

Filled in each worker process by the initialiser of the 'spawn' pool of :func:`run_specs`,
and in this process by the first :func:`simulate` of ``workers == 1``; it then stays for
the life of the process (the network and the settings do not change during a calibration).
"""


def worker_context() -> WorkerContext:
    """The network and the simulation settings of this process (loaded on first use).

    Also the initialiser of the worker pool of :func:`run_specs`, so that every worker
    loads them once, before its first run.
    """
    global _worker_cache
    if _worker_cache is None:
        _worker_cache = WorkerContext(
            net=load_network(NETWORK),
            settings=calibration_sim_settings(load_scenarios().settings))
    return _worker_cache


def write_vehicles(path: Path, routes, departures, vtype_xml: str) -> dict[str, float]:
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
    t_wall = time.perf_counter()
    context = worker_context()
    net, settings = context.net, context.settings
    drawn = DrawnDemand(freeway_input_veh_h=0.0, offramp_mean_veh_h=(), terminals={},
                        intersections={INTERSECTION: spec.flows_veh_h})
    routes = build_routes(net.layout, net.spec, drawn)
    rng = np.random.default_rng(spec.arrival_seed)
    departures = draw_departures([r.rate_veh_h for r in routes], spec.duration_s, rng)
    run_dir = Path(tempfile.mkdtemp(prefix='calib-run-'))
    try:
        routes_file = run_dir / 'vehicles.rou.xml'
        scheduled = write_vehicles(routes_file, routes, departures,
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
              progress: Callable[[RunResult], None] | None = None
              ) -> dict[tuple[int, int, int], RunResult]:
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
    with spawn_pool(workers, worker_context,
                    lost='a calibration worker process died (killed, or a SUMO crash)') as pool:
        for fut in cf.as_completed([pool.submit(simulate, spec) for spec in specs]):
            res = fut.result()
            results[res.spec_key] = res
            if progress is not None:
                progress(res)
    return results

