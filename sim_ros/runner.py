"""Run one scenario with one freeway controller, in process, and compute the paper's metrics.

A controller sees the readings of every control cycle and answers with one
:class:`SectionCommand` per section (None leaves an actuator as it is). The runner applies
the commands through the seam, starts and clears the incident, and records the readings.
"""
from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Protocol

import numpy as np

from arterial_ros.corridor_planner import IntersectionSignalState
from arterial_ros.planner import PAPER_CYCLE_MODEL, PlannerConfig

from .demand import DemandTable, build_routes, check_table_covers, draw_demand, \
    load_demand_table, write_routes
from .metrics import RunMetrics, run_metrics
from .network import BuiltNetwork, load_network
from .scenario import RunPlan, ScenarioBook, SimulationSettings, load_scenarios, realise
from .signal_control import SignalControl, build_planner
from .sumo_seam import IntersectionReading, SectionReading, Simulation


@dataclass(frozen=True)
class SectionCommand:
    """Commands for one freeway section for the next control cycle (None = unchanged)."""

    speed_limit_kmh: float | None = None
    ramp_red_s: float | None = None
    lc_advice: bool | None = None


@dataclass(frozen=True)
class Commands:
    sections: dict[int, SectionCommand] = field(default_factory=dict)
    incident_lc_advice: bool | None = None
    upstream_speed_kmh: float | None = None


class Controller(Protocol):
    name: str

    def reset(self, sim: Simulation, plan: RunPlan) -> None: ...

    def act(self, time_s: float, sections: list[SectionReading],
            intersections: list[IntersectionReading],
            signals: tuple[IntersectionSignalState, ...]) -> Commands: ...


class NoControl:
    """No freeway control: VSL, LC advice and ramp metering all inactive."""

    name = 'none'

    def reset(self, sim: Simulation, plan: RunPlan) -> None:
        pass

    def act(self, time_s, sections, intersections, signals) -> Commands:
        return Commands()


@dataclass
class RunResult:
    plan: RunPlan
    controller: str
    metrics: RunMetrics
    section_log: list[list[SectionReading]]
    intersection_log: list[list[IntersectionReading]]
    peak_vehicles: int
    pending_at_end: int
    #: (time s, plans and estimated demands) each time the signal planner replanned
    signal_log: list = field(default_factory=list)


def apply_commands(sim: Simulation, commands: Commands) -> None:
    for index, c in commands.sections.items():
        if c.speed_limit_kmh is not None:
            sim.set_speed_limit(index, c.speed_limit_kmh)
        if c.ramp_red_s is not None:
            sim.set_ramp_red(index, c.ramp_red_s)
        if c.lc_advice is not None:
            sim.set_lc_advice(index, c.lc_advice)
    if commands.incident_lc_advice is not None:
        sim.set_incident_lc_advice(commands.incident_lc_advice)
    if commands.upstream_speed_kmh is not None:
        sim.set_upstream_speed_limit(commands.upstream_speed_kmh)


def cycle_model(settings: SimulationSettings):
    """The cycle model the settings name: the paper's preset or our SUMO calibration."""
    if settings.cycle_model == 'paper':
        return PAPER_CYCLE_MODEL
    from arterial_ros.calibration import load_cycle_model
    return load_cycle_model()


def signal_control(plan: RunPlan, book: ScenarioBook, net: BuiltNetwork,
                   table: DemandTable | None = None) -> SignalControl | None:
    """The run's signal planner, or None for fixed plans."""
    s = book.settings
    if s.signal_control != 'planner' or not net.layout.intersections:
        return None
    config = PlannerConfig(cycle_model=cycle_model(s))
    planner = build_planner(net, table or load_demand_table(), plan.demand_factor, config)
    return SignalControl(planner, s.signal_planning_period_s)


def prepare_run(plan: RunPlan, book: ScenarioBook, run_dir: Path, *,
                net: BuiltNetwork | None = None, demand_path: Path | None = None,
                tripinfo_file: Path | None = None) -> Simulation:
    """Build the network (cached), draw the run's demand, write its routes: a Simulation."""
    net = net or load_network(plan.scenario.network)
    table = load_demand_table(demand_path)
    check_table_covers(table, net.spec)
    rng = np.random.default_rng([plan.seed, 0xD3A4D])
    drawn = draw_demand(table, plan.demand_factor, rng)
    routes = build_routes(net.layout, net.spec, drawn)
    routes_file = run_dir / 'routes.rou.xml'
    write_routes(routes_file, routes, book.settings.vehicle.vtype_xml(),
                 plan.scenario.duration_s)
    return Simulation(net, book.settings, routes_file, seed=plan.seed,
                      warmup_s=plan.scenario.warmup_s, run_dir=run_dir,
                      tripinfo_file=tripinfo_file)


def run(plan: RunPlan, controller: Controller, *, book: ScenarioBook | None = None,
        net: BuiltNetwork | None = None, tripinfo_file: Path | None = None,
        progress: Callable[[float, float], None] | None = None,
        on_cycle: Callable[[Simulation, list, list], None] | None = None) -> RunResult:
    """Run ``plan`` with ``controller``; returns the metrics and the per-cycle readings."""
    book = book or load_scenarios()
    run_dir = Path(tempfile.mkdtemp(prefix='ftc-run-'))
    try:
        sim = prepare_run(plan, book, run_dir, net=net, tripinfo_file=tripinfo_file)
        section_log: list[list[SectionReading]] = []
        inter_log: list[list[IntersectionReading]] = []
        sc = plan.scenario
        signals = signal_control(plan, book, sim.net)
        with sim:
            if signals is not None:
                signals.start(sim)
            controller.reset(sim, plan)
            incident = plan.incident
            started = cleared = False
            period = book.settings.control_period_s
            while sim.time_s + 1e-9 < sc.duration_s:
                t = sim.time_s
                if incident and not started and t + 1e-9 >= incident.start_s:
                    sim.block_incident_lane()
                    started = True
                if incident and started and not cleared and t + 1e-9 >= incident.end_s:
                    sim.clear_incident()
                    cleared = True
                sim.advance(min(period, sc.duration_s - t))
                sections = sim.read_sections()
                inters = sim.read_intersections()
                section_log.append(sections)
                inter_log.append(inters)
                if signals is not None:
                    signals.step(sim, sections, inters)
                if on_cycle is not None:
                    on_cycle(sim, sections, inters)
                state = signals.state if signals is not None else ()
                apply_commands(sim, controller.act(sim.time_s, sections, inters, state))
                if progress is not None:
                    progress(sim.time_s, sc.duration_s)
            pending = sim.pending_vehicles()
            trips = list(sim.trips)
            onramps = {s.index for s in sim.layout.sections if s.onramp}
            peak = sim.peak_vehicles
        metrics = run_metrics(trips, section_log, inter_log, sc.warmup_s, onramps)
        return RunResult(plan, controller.name, metrics, section_log, inter_log, peak, pending,
                         signals.log if signals is not None else [])
    finally:
        shutil.rmtree(run_dir, ignore_errors=True)


def run_scenario(name: str, seed: int, controller: Controller | None = None, **kw) -> RunResult:
    """Convenience: run scenario ``name`` from ``scenarios.yaml`` with ``seed``."""
    book = kw.pop('book', None) or load_scenarios()
    plan = realise(book.get(name), seed)
    return run(plan, controller or NoControl(), book=book, **kw)
