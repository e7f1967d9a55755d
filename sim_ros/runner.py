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
    """A controller's answer for the next cycle: per-section commands by section index, and
    the corridor-wide ones (None = unchanged)."""

    sections: dict[int, SectionCommand] = field(default_factory=dict)
    incident_lc_advice: bool | None = None
    #: limit v0 of the upstream VSL zone, km/h, over its last ``upstream_length_m`` (L0, m;
    #: None: the whole zone)
    upstream_speed_kmh: float | None = None
    upstream_length_m: float | None = None


@dataclass(frozen=True)
class ControlledSection:
    """A freeway section as a controller sees it (lengths m)."""

    index: int
    length_m: float
    lanes: int              # mainline lanes, without auxiliary lanes
    has_onramp: bool
    has_offramp: bool
    intersection: int       # the intersection beside it (1-based)


@dataclass(frozen=True)
class ControlLayout:
    """What a controller is told when a run starts: its sections, the warm-up (s; the
    decisions taken in it are not learnt) and the run's seed.

    The in-process runner builds it from the network (:meth:`of_run`); the agent node from
    the layout and scenario topics.  Controllers read nothing else of the run.
    """

    sections: tuple[ControlledSection, ...]
    warmup_s: float = 0.0
    seed: int = 0

    @classmethod
    def of_run(cls, sim: Simulation, plan: RunPlan) -> 'ControlLayout':
        return cls(tuple(ControlledSection(s.index, float(s.length_m), int(s.lanes),
                                           s.onramp is not None, s.offramp is not None,
                                           int(s.intersection))
                         for s in sim.layout.sections),
                   float(plan.scenario.warmup_s), int(plan.seed))


class Controller(Protocol):
    name: str

    def reset(self, layout: ControlLayout) -> None: ...

    def act(self, time_s: float, sections: list[SectionReading],
            intersections: list[IntersectionReading],
            signals: tuple[IntersectionSignalState, ...]) -> Commands: ...


class NoControl:
    """No freeway control: VSL, LC advice and ramp metering all inactive."""

    name = 'none'

    def reset(self, layout: ControlLayout) -> None:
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
        sim.set_upstream_speed_limit(commands.upstream_speed_kmh, commands.upstream_length_m)


def cycle_model(settings: SimulationSettings):
    """The cycle model the settings name: the paper's preset or one of our SUMO
    calibrations (:func:`arterial_ros.calibration.cycle_model_by_name`)."""
    if settings.cycle_model == 'paper':
        return PAPER_CYCLE_MODEL
    from arterial_ros.calibration import cycle_model_by_name
    return cycle_model_by_name(settings.cycle_model)


def signal_control(plan: RunPlan, book: ScenarioBook, net: BuiltNetwork,
                   table: DemandTable | None = None) -> SignalControl | None:
    """The run's signal planner, or None for fixed plans."""
    s = book.settings
    if s.signal_control != 'planner' or not net.layout.intersections:
        return None
    config = PlannerConfig(cycle_model=cycle_model(s), left_phase=s.left_phase_ratio)
    planner = build_planner(net, table or load_demand_table(), plan.demand_factor, config)
    return SignalControl(planner, s.signal_planning_period_s)


def prepare_run(plan: RunPlan, book: ScenarioBook, run_dir: Path, *,
                net: BuiltNetwork | None = None, demand: DemandTable | None = None,
                tripinfo_file: Path | None = None) -> Simulation:
    """Build the network (cached), draw the run's demand, write its routes: a Simulation.

    ``demand`` is the demand table (default: the shipped ``demand.yaml``)."""
    net = net or load_network(plan.scenario.network)
    table = demand or load_demand_table()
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


class Episode:
    """One scenario run, cycle by cycle, over the seam: the loop every driver shares.

    The in-process :func:`run` and the ROS simulator node both drive an episode the same
    way, so that a seed gives the same run through either:

    1. :meth:`open` builds the network (cached), draws the demand and starts SUMO;
    2. each :meth:`step` starts or clears the incident when its time has come, advances one
       control cycle (``control_period_s``, s) and returns that cycle's readings;
    3. between steps the driver applies signal plans and freeway commands;
    4. :meth:`result` computes the paper's metrics; :meth:`close` stops SUMO and removes
       the run's files.
    """

    def __init__(self, plan: RunPlan, book: ScenarioBook | None = None, *,
                 net: BuiltNetwork | None = None, demand: DemandTable | None = None,
                 tripinfo_file: Path | None = None):
        self.plan = plan
        self.book = book or load_scenarios()
        self._net = net
        self._demand = demand
        self._tripinfo_file = tripinfo_file
        self.sim: Simulation | None = None
        self.section_log: list[list[SectionReading]] = []
        self.intersection_log: list[list[IntersectionReading]] = []
        self._run_dir: Path | None = None
        self._started = self._cleared = False

    def open(self) -> 'Episode':
        self._run_dir = Path(tempfile.mkdtemp(prefix='ftc-run-'))
        try:
            self.sim = prepare_run(self.plan, self.book, self._run_dir, net=self._net,
                                   demand=self._demand, tripinfo_file=self._tripinfo_file)
            self.sim.start()
        except BaseException:
            self.close()
            raise
        return self

    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()
        if self._run_dir is not None:
            shutil.rmtree(self._run_dir, ignore_errors=True)
            self._run_dir = None

    def __enter__(self) -> 'Episode':
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def time_s(self) -> float:
        return self.sim.time_s

    @property
    def done(self) -> bool:
        """True once the scenario's duration has been simulated."""
        return self.sim.time_s + 1e-9 >= self.plan.scenario.duration_s

    def step(self) -> tuple[list[SectionReading], list[IntersectionReading]]:
        """Simulate one control cycle; its section and intersection readings (also logged)."""
        sim, sc, incident = self.sim, self.plan.scenario, self.plan.incident
        t = sim.time_s
        if incident and not self._started and t + 1e-9 >= incident.start_s:
            sim.block_incident_lane()
            self._started = True
        if incident and self._started and not self._cleared and t + 1e-9 >= incident.end_s:
            sim.clear_incident()
            self._cleared = True
        sim.advance(min(self.book.settings.control_period_s, sc.duration_s - t))
        sections, inters = sim.read_sections(), sim.read_intersections()
        self.section_log.append(sections)
        self.intersection_log.append(inters)
        return sections, inters

    def result(self, controller: str, signal_log: list | None = None) -> RunResult:
        """The run's metrics and logs (call at the end, before :meth:`close`)."""
        sim = self.sim
        onramps = {s.index for s in sim.layout.sections if s.onramp}
        metrics = run_metrics(list(sim.trips), self.section_log, self.intersection_log,
                              self.plan.scenario.warmup_s, onramps)
        return RunResult(self.plan, controller, metrics, self.section_log,
                         self.intersection_log, sim.peak_vehicles, sim.pending_vehicles(),
                         list(signal_log or []))


def run(plan: RunPlan, controller: Controller, *, book: ScenarioBook | None = None,
        net: BuiltNetwork | None = None, demand: DemandTable | None = None,
        tripinfo_file: Path | None = None,
        progress: Callable[[float, float], None] | None = None,
        on_cycle: Callable[[Simulation, list, list], None] | None = None) -> RunResult:
    """Run ``plan`` with ``controller``; returns the metrics and the per-cycle readings.

    ``net`` and ``demand`` replace the scenario's network and the shipped demand table."""
    book = book or load_scenarios()
    with Episode(plan, book, net=net, demand=demand, tripinfo_file=tripinfo_file) as episode:
        sim = episode.sim
        signals = signal_control(plan, book, sim.net, demand)
        if signals is not None:
            signals.start(sim)
        controller.reset(ControlLayout.of_run(sim, plan))
        while not episode.done:
            sections, inters = episode.step()
            if signals is not None:
                signals.step(sim, sections, inters)
            if on_cycle is not None:
                on_cycle(sim, sections, inters)
            state = signals.state if signals is not None else ()
            apply_commands(sim, controller.act(sim.time_s, sections, inters, state))
            if progress is not None:
                progress(sim.time_s, plan.scenario.duration_s)
        return episode.result(controller.name, signals.log if signals is not None else [])


def run_scenario(name: str, seed: int, controller: Controller | None = None, **kw) -> RunResult:
    """Convenience: run scenario ``name`` from ``scenarios.yaml`` with ``seed``."""
    book = kw.pop('book', None) or load_scenarios()
    plan = realise(book.get(name), seed)
    return run(plan, controller or NoControl(), book=book, **kw)
