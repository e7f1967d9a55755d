"""Run one scenario with one freeway controller, in process, and compute the paper's metrics.

A controller (:class:`ftc_contracts.control.Controller`) sees the readings of every control
cycle and answers with :class:`~ftc_contracts.control.Commands`. The runner applies them
through the seam, starts and clears the incident, and records the readings. A run is
described by one value, :class:`RunSetup`; :class:`RunHooks` observe it. Units: time s.
"""
from __future__ import annotations

from collections.abc import Callable
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
import shutil
import tempfile
import weakref

import numpy as np

from arterial_ros.cycle_models import cycle_model_by_name
from arterial_ros.planner import PlannerConfig
from ftc_contracts.config import ConfigError
from ftc_contracts.control import (Commands, ControlLayout, ControlledSection, Controller,
                                   NoControl, check_controllable)
from ftc_contracts.readings import IntersectionReading, SectionReading

from .demand import (DemandTable, build_routes, check_table_covers, draw_demand, draw_profile,
                     load_demand_table, write_profile_routes, write_routes)
from .field_data.table import load_source
from .metrics import Cohort, RunMetrics, queue_series, run_metrics
from .network import BuiltNetwork, NetworkSpec, load_network
from .scenario import RunPlan, ScenarioBook, load_scenarios, realise
from .signal_control import SignalControl, build_planner
from .sumo_seam import Passage, Simulation, SpeedField


@dataclass(frozen=True)
class RunSetup:
    """What one run is made of: the plan, its book and where its inputs and outputs are.

    Attributes:
        plan: The realised scenario (seed, demand level, incident).
        book: The scenario book (simulation settings).
        net: The network; None builds (or reuses from the cache) the scenario's network.
        demand: The demand table; None reads the scenario's demand source (the book's
            :attr:`~sim_ros.scenario.ScenarioBook.demand_sources`), or the shipped
            ``demand.yaml`` when it has none.
        tripinfo_file: If given, SUMO writes its tripinfo output (with emissions) there.
        sumo_log_file: If given, SUMO writes its messages there, warnings included
            (teleports and their reasons, collisions, emergency braking).
        measure: False runs without the metrics' records (trips, passages, the speed
            field): the readings and the controller's view are the same, the metrics empty
            (training).  Without the passages there is no cool-down either: the run ends
            with the demand period, once no vehicle waits to enter.
    """

    plan: RunPlan
    book: ScenarioBook
    net: BuiltNetwork | None = None
    demand: DemandTable | None = None
    tripinfo_file: Path | None = None
    sumo_log_file: Path | None = None
    measure: bool = True

    def network(self) -> BuiltNetwork:
        """The run's network (:attr:`net`, or the scenario's, built or cached)."""
        if self.net is not None:
            return self.net
        return load_network(self.plan.scenario.network, path=self.book.networks_file)

    def demand_table(self) -> DemandTable:
        """The run's demand table (:attr:`demand`, the scenario's source, or the shipped
        one)."""
        if self.demand is not None:
            return self.demand
        source = self.book.demand_sources.get(self.plan.scenario.name)
        if source is None:
            return load_demand_table()
        return load_source(source, self.plan.scenario.network,
                           networks_file=self.book.networks_file).table


@dataclass(frozen=True)
class RunHooks:
    """Observers of a run, called by :func:`run`.

    Attributes:
        progress: ``progress(time_s, duration_s)`` after every control cycle.
        on_cycle: ``on_cycle(sim, sections, intersections)`` after every cycle's readings
            and signal planning, before the controller acts.
        on_commands: ``on_commands(time_s, sections, commands)`` after the controller has
            answered the cycle's readings, before its commands are applied.
    """

    progress: Callable[[float, float], None] | None = None
    on_cycle: Callable[[Simulation, list, list], None] | None = None
    on_commands: Callable[[float, list, Commands], None] | None = None


def control_layout(sim: Simulation, plan: RunPlan) -> ControlLayout:
    """What a controller is told of the run when it starts (from the built network)."""
    return ControlLayout(tuple(ControlledSection(s.index, float(s.length_m), int(s.lanes),
                                                 s.onramp is not None, s.offramp is not None,
                                                 int(s.intersection))
                               for s in sim.layout.sections),
                         float(plan.scenario.warmup_s), int(plan.seed))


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
    #: every vehicle's passage (the complete-cohort metrics' input)
    passages: list[Passage] = field(default_factory=list)
    #: mean speed per freeway edge per minute (the time-space diagram)
    speed_field: SpeedField | None = None
    end_s: float = 0.0              #: when the run ended, s
    #: the on-ramp and approach queues per control cycle (:func:`sim_ros.metrics.queue_series`)
    queue_series: dict = field(default_factory=dict)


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


def signal_control(setup: RunSetup, spec: NetworkSpec) -> SignalControl | None:
    """The run's signal planner for network ``spec`` (its description: no SUMO needed), or
    None for fixed plans."""
    s = setup.book.settings
    if s.signal_control != 'planner' or not spec.n_intersections:
        return None
    config = PlannerConfig(cycle_model=cycle_model_by_name(s.cycle_model),
                           left_phase=s.left_phase_ratio, min_green_s=s.min_green_s)
    planner = build_planner(spec, setup.demand_table(), setup.plan.demand_factor, config,
                            offramp_west_only=s.offramp_estimate == 'west_share')
    return SignalControl(planner, s.signal_planning_period_s)


def prepare_run(setup: RunSetup, run_dir: Path) -> Simulation:
    """Build the network (cached), draw the run's demand, write its routes: a Simulation."""
    plan, book = setup.plan, setup.book
    net = setup.network()
    table = setup.demand_table()
    check_table_covers(table, net.spec)
    rng = np.random.default_rng([plan.seed, 0xD3A4D])
    routes_file = run_dir / 'routes.rou.xml'
    vtypes, duration = book.settings.vehicle.vtype_xml(), plan.scenario.duration_s
    if table.profile is None:
        drawn = draw_demand(table, plan.demand_factor, rng)
        write_routes(routes_file, build_routes(net.layout, net.spec, drawn), vtypes, duration)
    else:  # time-varying: one set of flows per profile interval
        intervals = draw_profile(table, plan.demand_factor, rng, net.layout, net.spec, duration)
        write_profile_routes(routes_file, [(b, e, build_routes(net.layout, net.spec, d))
                                           for b, e, d in intervals], vtypes)
    return Simulation(net, book.settings, routes_file, seed=plan.seed,
                      warmup_s=plan.scenario.warmup_s, demand_end_s=plan.scenario.duration_s,
                      run_dir=run_dir, tripinfo_file=setup.tripinfo_file,
                      log_file=setup.sumo_log_file,
                      track='mainline' if setup.measure else 'none')


class Episode:
    """One scenario run, cycle by cycle, over the seam: the loop every driver shares.

    The in-process :func:`run` and the ROS simulator node both drive an episode the same
    way, so that a seed gives the same run through either:

    1. :meth:`open` builds the network (cached), draws the demand and starts SUMO;
    2. each :meth:`step` starts or clears the incident when its time has come, advances one
       control cycle (``control_period_s``, s) and returns that cycle's readings; after the
       demand period the cool-down runs until the measurement window's vehicles have all
       left (at most ``cooldown_max_s``);
    3. between steps the driver applies signal plans and freeway commands;
    4. :meth:`result` computes the paper's metrics; :meth:`close` stops SUMO and removes
       the run's files.
    """

    def __init__(self, setup: RunSetup):
        self.setup = setup
        self.plan = setup.plan
        self.book = setup.book
        self.sim: Simulation | None = None
        self.section_log: list[list[SectionReading]] = []
        self.intersection_log: list[list[IntersectionReading]] = []
        self._run_dir: Path | None = None
        self._started = self._cleared = False

    def open(self) -> Episode:
        if self.setup.demand is None:   # read the demand (field data included) once a run
            self.setup = dataclasses.replace(self.setup, demand=self.setup.demand_table())
        self._run_dir = Path(tempfile.mkdtemp(prefix='ftc-run-'))
        # the folder goes with close(), or with the episode, or at the latest at exit
        self._remove_dir = weakref.finalize(self, shutil.rmtree, str(self._run_dir), True)
        try:
            self.sim = prepare_run(self.setup, self._run_dir)
            self.sim.start()
        except BaseException:
            self.close()
            raise
        return self

    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()
        if self._run_dir is not None:
            self._remove_dir()
            self._run_dir = None

    def __enter__(self) -> Episode:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def time_s(self) -> float:
        return self.sim.time_s

    @property
    def end_s(self) -> float:
        """The latest end of the run: the demand period plus the longest cool-down, s."""
        sc = self.plan.scenario
        return sc.duration_s + sc.cooldown_max_s

    @property
    def done(self) -> bool:
        """True once the demand period has been simulated and, with a cool-down, every
        vehicle of the measurement window has left (or the cool-down has run out).  A run
        without the metrics' records (``measure=False``) ends once no vehicle waits to
        enter, as it counts no passages."""
        t = self.sim.time_s + 1e-9
        if t < self.plan.scenario.duration_s:
            return False
        return t >= self.end_s or self.sim.cohort_complete()

    def step(self, tick: Callable[[float], None] | None = None, tick_s: float = 1.0
             ) -> tuple[list[SectionReading], list[IntersectionReading]]:
        """Simulate one control cycle; its section and intersection readings (also logged).

        With ``tick``, the cycle is simulated in pieces of ``tick_s`` (s) and
        ``tick(time_s)`` is called after each (the ROS node's ``/clock``); the run is the
        same.
        """
        sim, sc, incident = self.sim, self.plan.scenario, self.plan.incident
        t = sim.time_s
        if incident and not self._started and t + 1e-9 >= incident.start_s:
            sim.block_incident_lane()
            self._started = True
        if incident and self._started and not self._cleared and t + 1e-9 >= incident.end_s:
            sim.clear_incident()
            self._cleared = True
        end = sc.duration_s if t + 1e-9 < sc.duration_s else self.end_s
        cycle_end = t + min(self.book.settings.control_period_s, end - t)
        if tick is None or tick_s <= 0:
            sim.advance(cycle_end - t)
        else:
            while sim.time_s + 1e-9 < cycle_end:
                sim.advance(min(tick_s, cycle_end - sim.time_s))
                tick(sim.time_s)
        sections, inters = sim.read_sections(), sim.read_intersections()
        self.section_log.append(sections)
        self.intersection_log.append(inters)
        return sections, inters

    def result(self, controller: str, signal_log: list | None = None) -> RunResult:
        """The run's metrics and logs (call at the end, before :meth:`close`)."""
        sim, sc = self.sim, self.plan.scenario
        onramps = {s.index for s in sim.layout.sections if s.onramp}
        passages, pending = sim.passages, sim.pending_vehicles()
        cohort = Cohort((sc.warmup_s, sc.duration_s), passages, sim.time_s,
                        sim.waiting_passages(), sim.teleports)
        metrics = run_metrics(list(sim.trips), self.section_log, self.intersection_log,
                              cohort, onramps)
        return RunResult(self.plan, controller, metrics, self.section_log,
                         self.intersection_log, sim.peak_vehicles, pending,
                         list(signal_log or []), passages, sim.speed_field(), sim.time_s,
                         queue_series(self.section_log, self.intersection_log, onramps))


def run(setup: RunSetup, controller: Controller, hooks: RunHooks = RunHooks()) -> RunResult:
    """Run ``setup`` with ``controller``; returns the metrics and the per-cycle readings."""
    plan = setup.plan
    with Episode(setup) as episode:
        sim = episode.sim
        signals = signal_control(episode.setup, sim.net.spec)
        if signals is not None:
            signals.start(sim)
        if not isinstance(controller, NoControl):
            settings = episode.setup.book.settings
            try:
                check_controllable(settings.control_period_s, settings.meter_green_s,
                                   sim.layout.freeway_speed_kmh)
            except ValueError as exc:
                raise ConfigError(f'--controller {controller.name}: {exc}') from None
        controller.reset(control_layout(sim, plan))
        while not episode.done:
            sections, inters = episode.step()
            if signals is not None:
                signals.step(sim, sections, inters)
            if hooks.on_cycle is not None:
                hooks.on_cycle(sim, sections, inters)
            state = signals.state if signals is not None else ()
            commands = controller.act(sim.time_s, sections, inters, state)
            if hooks.on_commands is not None:
                hooks.on_commands(sim.time_s, sections, commands)
            apply_commands(sim, commands)
            if hooks.progress is not None:
                hooks.progress(sim.time_s, plan.scenario.duration_s)
        return episode.result(controller.name, signals.log if signals is not None else [])


def run_scenario(name: str, seed: int, controller: Controller | None = None, *,
                 book: ScenarioBook | None = None, hooks: RunHooks = RunHooks()) -> RunResult:
    """Convenience: run scenario ``name`` of ``book`` (default ``scenarios.yaml``) with
    ``seed`` and ``controller`` (default no control)."""
    book = book if book is not None else load_scenarios()
    return run(RunSetup(realise(book.get(name), seed), book), controller or NoControl(), hooks)
