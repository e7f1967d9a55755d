"""One SUMO run: :class:`Simulation`, the only module of the project that imports libsumo.

libsumo is one simulation per process and not thread-safe: step it from one thread, run
parallel work in separate processes.  One :class:`Simulation` at a time holds this
process's libsumo, from :meth:`Simulation.start` to :meth:`Simulation.close`; starting a
second raises :class:`SumoBusyError` (libsumo itself would replace the first's run under
it).  A started simulation that is garbage-collected without ``close()`` is closed then,
so a dropped one does not hold libsumo.  :class:`Simulation` starts and closes SUMO, steps it
(:meth:`Simulation.advance`), returns the cycle's readings, and drives the actuators (VSL,
ramp meters, LC advice, the incident, signal plans); its parts (trips, sensors, LC advice,
queue memory) each own their state and get the libsumo handle passed in.

Units: time s, speed km/h (m/s only inside), length m, flow veh/h, density veh/km. See
docs/INTERFACES.md and docs/CORRIDOR.md.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import math
from pathlib import Path
import shutil
import tempfile
import weakref

from ftc_contracts.readings import IntersectionReading, SectionReading

from ..network import BuiltNetwork, find_binary
from ..scenario import SimulationSettings
from .lc_advice import LcAdvice
from .ledger import Ledger, Passage
from .programs import (INCIDENT_ROUTE, incident_blockers, labelled_signal_phases, lane_counts,
                       meter_phases, write_additional)
from .queue_memory import QueueMemory
from .sensors import IntersectionSensors, SectionSensors, TravelTimes
from .signal_switch import SignalSwitch
from .speeds import EdgeSpeeds, SpeedField
from .trips import Trip, TripRecorder


class SimulationError(RuntimeError):
    """SUMO could not start or failed while running."""


class SumoBusyError(SimulationError):
    """Another :class:`Simulation` of this process holds libsumo (one per process)."""


#: SUMO's seeds are in [0, SEED_LIMIT) (its ``--seed`` is a signed 32-bit integer).
SEED_LIMIT = 2 ** 31


def seed_problem(seed: int) -> str | None:
    """Why ``seed`` cannot seed SUMO (``"must be in [0, 2**31) (SUMO's seeds), got S"``), or
    None: the one wording of every tool that takes a seed."""
    if 0 <= seed < SEED_LIMIT:
        return None
    return f"must be in [0, 2**31) (SUMO's seeds), got {seed}"

#: The Simulation that holds this process's libsumo, as a weak reference (None: free).
_holder: weakref.ref | None = None


def running_simulation() -> Simulation | None:
    """The started, not yet closed :class:`Simulation` of this process, or None."""
    sim = _holder() if _holder is not None else None
    return sim if sim is not None and sim._sumo is not None else None


def _libsumo():
    try:
        import libsumo
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise SimulationError('libsumo is not installed (pip install libsumo)') from exc
    return libsumo


#: The SUMO the project pins (requirements.txt, requirements-ros.txt) and that made the
#: committed records (docs/results). A run key does not hold SUMO's version.
PINNED_SUMO = '1.28.0'


def sumo_version() -> str:
    """The version of the installed eclipse-sumo wheel, or 'unknown' (a label only)."""
    try:
        from importlib.metadata import version
        return version('eclipse-sumo')
    except Exception:  # noqa: BLE001 - only a label in the output
        return 'unknown'


def sumo_available() -> bool:
    """True when libsumo imports and the sumo binary is found."""
    try:
        _libsumo()
        find_binary('sumo')
    except Exception:  # noqa: BLE001
        return False
    return True


@dataclass
class _SectionControl:
    """The actuators' settings in force on a section."""
    speed_limit_kmh: float
    red_s: float = 0.0


class Simulation:
    """One SUMO run over a built network.

    * :meth:`advance` - step to the end of the next control cycle;
    * :meth:`read_sections`, :meth:`read_intersections` - the last cycle's readings;
    * actuators :meth:`set_speed_limit` (km/h), :meth:`set_upstream_speed_limit`,
      :meth:`set_ramp_red` (s, fixed green), :meth:`set_lc_advice` (on/off per section),
      :meth:`set_incident_lc_advice`, :meth:`block_incident_lane` / :meth:`clear_incident`,
      :meth:`set_signal_plan` (cycle and the 5 greens, s);
    * driver behaviour :meth:`set_queue_memory` (a longer time gap after a queue);
    * :attr:`trips` - finished freeway mainline trips (every vehicle's with
      ``track='all'``, none with ``track='none'``), for the metrics.
    """

    def __init__(self, net: BuiltNetwork, settings: SimulationSettings, routes_file: Path,
                 *, seed: int, warmup_s: float = 0.0, demand_end_s: float = math.inf,
                 run_dir: Path | None = None, tripinfo_file: Path | None = None,
                 track: str = 'mainline', log_file: Path | None = None,
                 stop_line_log: Path | None = None):
        self.net = net
        self.layout = net.layout
        self.settings = settings
        self.routes_file = Path(routes_file)
        self.seed = int(seed)
        if seed_problem(self.seed):
            raise ValueError(f'seed {seed!r} {seed_problem(self.seed)}')
        self.warmup_s = float(warmup_s)
        self._sumo = None
        self._own_dir = run_dir is None
        self.run_dir = Path(run_dir) if run_dir else Path(tempfile.mkdtemp(prefix='ftc-run-'))
        # an own folder goes with close(), or with the object, or at the latest at exit
        self._remove_dir = (weakref.finalize(self, shutil.rmtree, str(self.run_dir), True)
                            if self._own_dir else None)
        self.tripinfo_file = tripinfo_file
        #: where SUMO writes its messages, warnings included; None: warnings off
        self.log_file = log_file
        if track not in ('mainline', 'all', 'none'):
            raise ValueError(f"track must be 'mainline', 'all' or 'none', got {track!r}")
        #: 'mainline': freeway mainline trips (the paper's metrics); 'all': every vehicle,
        #: with CO2, fuel and distance per trip (signal calibration); 'none': no trips, no
        #: passages, no speed field (training: the readings only)
        self.track = track
        lay = self.layout
        self._lanes = lane_counts(net.net_file)
        self._control = [_SectionControl(lay.freeway_speed_kmh) for _ in lay.sections]
        #: the upstream zone's (limit km/h, covered length m or None = all) in force
        self._upstream: tuple = (lay.freeway_speed_kmh, None)
        self._incident_active = False
        self._incident_vehicles: list[str] = []
        self._closed_lane: str | None = None
        self._allowed_before: list[str] = []
        # the parts, each with its step hook (called in this order by advance)
        self._lc_advice = LcAdvice(lay, self._lanes)
        self._queue_memory = QueueMemory(lay.mainline_edges())
        self._trip_recorder = TripRecorder(
            lay, track=track, warmup_s=self.warmup_s,
            on_arrival=[self._queue_memory.forget, self._lc_advice.forget])
        self._travel_times = TravelTimes(lay, on_exit=self._trip_recorder.reach_exit)
        self._section_sensors = SectionSensors(lay, self._lanes, self._travel_times)
        self._intersection_sensors = IntersectionSensors(lay, self._lanes)
        #: every vehicle of the run; the cohort: those scheduled in [warmup_s, demand_end_s)
        self._ledger = Ledger(lay, (self.warmup_s, float(demand_end_s)))
        self._edge_speeds = EdgeSpeeds(lay)
        self._signals = SignalSwitch('plan')
        #: where the approach lanes' instant loops write every stop-line crossing (None:
        #: no such loops); read it with :func:`.programs.read_stop_line_crossings`
        self.stop_line_log = stop_line_log
        self.additional_files = write_additional(lay, settings, self._lanes, self.run_dir,
                                                 stop_line_log)

    # -- set-up ---------------------------------------------------------------------------
    def command(self, binary: str = 'sumo') -> list[str]:
        """The SUMO command line of this run (also usable with the plain binary)."""
        s = self.settings
        cmd = [find_binary(binary), '-n', str(self.net.net_file), '-r', str(self.routes_file),
               '-a', ','.join(str(p) for p in self.additional_files),
               '--step-length', str(s.step_length_s), '--seed', str(self.seed),
               '--time-to-teleport', str(s.time_to_teleport_s), '--no-step-log', 'true',
               '--collision.action', 'warn',
               '--default.action-step-length', str(s.vehicle.action_step_length_s)]
        cmd += (['--no-warnings', 'true'] if self.log_file is None
                else ['--log', str(self.log_file)])
        if self.tripinfo_file is not None:
            cmd += ['--tripinfo-output', str(self.tripinfo_file),
                    '--device.emissions.probability', '1']
        return cmd

    def describe(self) -> str:
        """Network, seed and run folder, for messages."""
        return f'network {self.net.spec.name!r}, seed {self.seed}, in {self.run_dir}'

    def start(self) -> Simulation:
        """Start SUMO for this run.

        Raises:
            SumoBusyError: Another simulation of this process is running.
            SimulationError: This one is running already, or SUMO failed to start.
        """
        global _holder
        if self._sumo is not None:
            raise SimulationError(f'this simulation ({self.describe()}) is running already')
        other = running_simulation()
        if other is not None:
            raise SumoBusyError(
                f'another SUMO simulation ({other.describe()}) is running in this process, '
                'and libsumo runs one SUMO simulation per process: close() it first, or '
                'run this one in another process')
        ls = _libsumo()
        try:
            ls.start(self.command())
        except Exception as exc:
            raise SimulationError(f'SUMO failed to start: {exc}') from exc
        self._sumo = ls
        _holder = weakref.ref(self)
        self._dt = ls.simulation.getDeltaT()
        self._trip_recorder.start(ls, self._dt)
        self._ledger.start(ls, self._dt)
        self._edge_speeds.start(ls)
        self._lc_advice.start(ls)
        for sec in self.layout.sections:
            if sec.meter_tls:
                ls.trafficlight.setProgram(sec.meter_tls, 'meter')
        default = self.settings.default_signal_plan
        for inter in self.layout.intersections:
            ls.trafficlight.setProgram(inter.tls, 'plan')
        self._signals.start({inter.tls: self._plan_phases(inter, default.greens_s)
                             for inter in self.layout.intersections})
        memory = self.settings.vehicle.queue_memory
        if memory is not None:
            self.set_queue_memory(memory.tau_factor, memory.hold_s, memory.jam_speed_kmh)
        return self

    def close(self) -> None:
        """Stop SUMO (if running), free this process's libsumo and remove an own run
        folder (idempotent)."""
        global _holder
        if self._sumo is not None:
            try:
                self._sumo.close()
            finally:
                self._sumo = None
                if _holder is not None and _holder() is self:
                    _holder = None
        if self._remove_dir is not None:
            self._remove_dir()

    def __del__(self) -> None:
        if getattr(self, '_sumo', None) is not None:
            try:
                self.close()
            except Exception:   # at interpreter exit libsumo may be gone already
                pass

    def __enter__(self) -> Simulation:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    # -- time -----------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        return self._sumo.simulation.getTime()

    def advance(self, seconds: float | None = None) -> float:
        """Step SUMO for one control cycle (or ``seconds``); returns the new time, s."""
        ls = self._sumo
        seconds = self.settings.control_period_s if seconds is None else seconds
        n_steps = int(round(seconds / self._dt))
        sample_every = max(1, int(round(self.settings.sample_period_s / self._dt)))
        second_every = max(1, int(round(1.0 / self._dt)))
        trips, travel_times = self._trip_recorder, self._travel_times
        sections, intersections = self._section_sensors, self._intersection_sensors
        lc_advice, queue_memory = self._lc_advice, self._queue_memory
        ledger, edge_speeds, signals = self._ledger, self._edge_speeds, self._signals
        measure = self.track != 'none'
        for _ in range(n_steps):
            ls.simulationStep()
            now = ls.simulation.getTime()
            signals.on_step(ls)
            trips.on_step(ls, now)               # every step
            if measure:
                ledger.on_step(ls, now)
            travel_times.on_step(ls, now)
            step_no = int(round(now / self._dt))
            if step_no % sample_every == 0:      # every sample period
                sections.on_step(ls)
                intersections.on_step(ls)
            if step_no % second_every == 0:      # once a simulated second
                lc_advice.on_step(ls)
                queue_memory.on_step(ls, now)
                if measure:
                    edge_speeds.on_second(ls, now)
        return ls.simulation.getTime()

    # -- readings -------------------------------------------------------------------------
    def read_sections(self) -> list[SectionReading]:
        """Readings of every section over the last control cycle (resets the cycle sums)."""
        closed = self.layout.incident_section if self._incident_active else None
        return self._section_sensors.read(
            self._sumo, self.settings.control_period_s,
            [c.speed_limit_kmh for c in self._control], closed)

    def read_intersections(self) -> list[IntersectionReading]:
        """Approach counts (veh/h) and mean queues (m) over the last cycle (resets them),
        and each phase's green over the next cycle, s."""
        period = self.settings.control_period_s
        return [dataclasses.replace(r, green_ahead_s=self._signals.green_ahead_s(
                    self._sumo, inter.tls, period))
                for r, inter in zip(self._intersection_sensors.read(self._sumo, period),
                                    self.layout.intersections)]

    @property
    def trips(self) -> list[Trip]:
        """The finished tracked trips, in order of arrival."""
        return self._trip_recorder.trips

    @property
    def peak_vehicles(self) -> int:
        """The most vehicles in the network at once (the incident's blockers included)."""
        return self._trip_recorder.peak_vehicles

    @property
    def passages(self) -> list[Passage]:
        """Every vehicle inserted so far (the incident's blockers excepted); those under way
        with their delay so far."""
        self._ledger.update_open(self._sumo)
        return list(self._ledger.passages.values())

    @property
    def teleports(self) -> int:
        """Teleports SUMO has started so far."""
        return self._ledger.teleports

    def cohort_complete(self) -> bool:
        """True once every vehicle scheduled to enter in the measurement window has been
        inserted and has left (the window must have ended)."""
        return self._ledger.cohort_open == 0 and self.pending_vehicles() == 0

    def speed_field(self) -> SpeedField:
        """Mean speed per freeway mainline edge per minute so far."""
        return self._edge_speeds.speed_field()

    def open_trips(self) -> list[Trip]:
        """Tracked trips still under way (``arrive_s`` is NaN), e.g. at the end of a run."""
        return self._trip_recorder.open_trips()

    def mean_speed_kmh(self, edge: str) -> float:
        """Mean speed of the vehicles on ``edge`` in the last step (the limit if empty), km/h."""
        return self._sumo.edge.getLastStepMeanSpeed(edge) * 3.6

    def pending_vehicles(self) -> int:
        """Vehicles waiting to be inserted (an insertion backlog)."""
        return len(self._sumo.simulation.getPendingVehicles())

    def waiting_passages(self) -> list[Passage]:
        """The vehicles waiting to be inserted, as passages not begun (their wait so far
        their delay; :meth:`Ledger.waiting`)."""
        return self._ledger.waiting(self._sumo, self.time_s)

    # -- actuators ------------------------------------------------------------------------
    def _section(self, index: int):
        if not 1 <= index <= len(self.layout.sections):
            raise ValueError(f'no freeway section {index} (1..{len(self.layout.sections)})')
        return self.layout.sections[index - 1], self._control[index - 1]

    def set_speed_limit(self, section: int, speed_kmh: float) -> None:
        """Variable speed limit of a section's mainline edges, km/h (unchanged: no-op)."""
        if not math.isfinite(speed_kmh) or speed_kmh <= 0:
            raise ValueError(f'section {section}: speed limit {speed_kmh!r} km/h is invalid')
        sec, ctl = self._section(section)
        if float(speed_kmh) == ctl.speed_limit_kmh:
            return  # re-setting an unchanged limit in SUMO disturbs the traffic on it
        ctl.speed_limit_kmh = float(speed_kmh)
        for e in sec.edges:
            self._sumo.edge.setMaxSpeed(e, speed_kmh / 3.6)
        if self._incident_active and sec.incident_edge:
            self._apply_rubbernecking()

    def set_upstream_speed_limit(self, speed_kmh: float, length_m: float | None = None) -> None:
        """Speed limit v0 over the last ``length_m`` of the upstream zone (all of it: None),
        km/h and m; the same limit again is a no-op."""
        if not math.isfinite(speed_kmh) or speed_kmh <= 0:
            raise ValueError(f'upstream speed limit {speed_kmh!r} km/h is invalid')
        wanted = (float(speed_kmh), None if length_m is None else float(length_m))
        if wanted == self._upstream:
            return
        self._upstream = wanted
        edges = list(self.layout.upstream_edges)
        if length_m is not None:
            keep, total = [], 0.0
            for e in reversed(edges):
                if total >= length_m:
                    break
                keep.append(e)
                total += self._sumo.lane.getLength(f'{e}_0')
            edges = keep
        for e in self.layout.upstream_edges:
            v = speed_kmh if e in edges else self.layout.freeway_speed_kmh
            self._sumo.edge.setMaxSpeed(e, v / 3.6)

    def set_ramp_red(self, section: int, red_s: float) -> None:
        """Ramp-meter red time, s, with the fixed green (0 switches the meter off)."""
        if not math.isfinite(red_s) or red_s < 0:
            raise ValueError(f'section {section}: ramp red {red_s!r} s is invalid')
        sec, ctl = self._section(section)
        if not sec.meter_tls:
            raise ValueError(f'section {section} has no on-ramp meter')
        if red_s == ctl.red_s:
            return
        ctl.red_s = float(red_s)
        self._set_program(sec.meter_tls, 'meter',
                          meter_phases(red_s, self.settings.meter_green_s))

    def set_lc_advice(self, section: int, on: bool) -> None:
        """Lane-change advice upstream of the section's on-ramp merge (d_LC = 800 m): the
        right lane's through drivers are told it is closed at the merge and leave it early
        (:mod:`.lc_advice`)."""
        sec, _ = self._section(section)
        self._lc_advice.set_section(section - 1, bool(on) and sec.merge_edge is not None)

    def set_incident_lc_advice(self, on: bool) -> None:
        """Lane-change advice upstream of the incident (d_LC = 800 m), in force while the
        incident is on: a "lane closed ahead" sign that every lane's drivers see
        (:mod:`.lc_advice`)."""
        self._lc_advice.set_incident(bool(on))

    def set_signal_plan(self, intersection: int, cycle_s: float, greens_s: list[float]) -> None:
        """Run a 5-phase plan at intersection k: the greens plus the lost time = the cycle.

        Before the first step it starts at once; later it starts when the running plan
        begins its next cycle, so no green is cut short of its yellow (:mod:`.signal_switch`).
        """
        self.check_signal_plan(intersection, cycle_s, greens_s)
        inter = self.layout.intersections[intersection - 1]
        self._signals.request(self._sumo, inter.tls, self._plan_phases(inter, greens_s))

    def check_signal_plan(self, intersection: int, cycle_s: float,
                          greens_s: list[float], min_green_s: float = 0.0) -> None:
        """Raise ValueError where :meth:`set_signal_plan` would refuse the plan: an
        intersection that is not one of the network's 1..n, greens that are not 5 finite
        values >= 0 (s), or greens that do not sum to the cycle less the lost time (s); and
        a green below ``min_green_s`` (s; the simulator node passes the scenario's
        ``simulation.min_green_s`` for plans from outside: a phase without green holds its
        vehicles until SUMO teleports them)."""
        n = len(self.layout.intersections)
        if intersection != int(intersection) or not 1 <= intersection <= n:
            raise ValueError(f'intersection {intersection!r}: the network has '
                             f'intersections 1..{n}')
        s = self.settings
        if len(greens_s) != 5 or any(not math.isfinite(g) or g < 0 for g in greens_s):
            raise ValueError(f'intersection {intersection}: greens {greens_s!r} are invalid')
        short = [j for j, g in enumerate(greens_s, 1) if g < min_green_s - 1e-9]
        if short:
            raise ValueError(f'intersection {intersection}: green_{short[0]}_s '
                             f'{greens_s[short[0] - 1]:g} s is below the minimum green, '
                             f'simulation.min_green_s = {min_green_s:g} s')
        if abs(sum(greens_s) + s.lost_time_s - cycle_s) > 1e-6:
            raise ValueError(f'intersection {intersection}: greens sum to {sum(greens_s)} s, '
                             f'expected cycle {cycle_s} - lost time {s.lost_time_s} s')

    def _plan_phases(self, inter, greens_s) -> list[tuple[float, str, int]]:
        s = self.settings
        return labelled_signal_phases(inter.links, list(greens_s), s.yellow_s, s.all_red_s)

    def signal_program(self, intersection: int) -> list[tuple[float, str]]:
        """The (duration s, state) phases SUMO is running at intersection k."""
        tls = self.layout.intersections[intersection - 1].tls
        ls = self._sumo
        prog = ls.trafficlight.getProgram(tls)
        for logic in ls.trafficlight.getAllProgramLogics(tls):
            if logic.programID == prog:
                return [(p.duration, p.state) for p in logic.phases]
        raise SimulationError(f'no running program at {tls}')

    def _set_program(self, tls: str, program: str, phases: list[tuple[float, str]]) -> None:
        tl = self._sumo.trafficlight
        logic = tl.Logic(program, 0, 0, [tl.Phase(d, s) for d, s in phases])
        tl.setProgramLogic(tls, logic)
        tl.setProgram(tls, program)
        tl.setPhase(tls, 0)  # start the new program now, with its own phase timing
        # (the meter's green needs no yellow; the arterial plans go through SignalSwitch)

    # -- incident -------------------------------------------------------------------------
    def block_incident_lane(self) -> None:
        """Start the incident: block the network's incident lane over its short stretch."""
        lay = self.layout
        if lay.incident_section is None:
            raise ValueError(f'network {lay.name!r} has no incident site')
        ls = self._sumo
        edge, lane = lay.sections[lay.incident_section - 1].incident_edge, lay.incident_lane
        route, blockers = incident_blockers(lay, ls.lane.getLength(f'{edge}_{lane}'))
        if INCIDENT_ROUTE not in ls.route.getIDList():
            ls.route.add(INCIDENT_ROUTE, route)
        if self.settings.incident_model.blockage == 'closed_lane':
            self._closed_lane = f'{edge}_{lane}'
            self._allowed_before = ls.lane.getAllowed(self._closed_lane)
            ls.lane.setDisallowed(self._closed_lane, ['passenger'])
            blockers = []
        for vid, pos in blockers:
            ls.vehicle.add(vid, INCIDENT_ROUTE, typeID='car', departLane=str(lane),
                           departPos=f'{pos:.1f}', departSpeed='0')
            ls.vehicle.setStop(vid, edge, pos=pos, laneIndex=lane, duration=1e6)
            self._incident_vehicles.append(vid)
        self._incident_active = True
        self._apply_rubbernecking()
        self._lc_advice.open_incident_zone(ls, edge, lane)

    def clear_incident(self) -> None:
        """End the incident: remove the blockage and the rubbernecking slowdown."""
        ls = self._sumo
        for vid in self._incident_vehicles:
            if vid in ls.vehicle.getIDList() or vid in ls.simulation.getPendingVehicles():
                ls.vehicle.remove(vid)
        self._incident_vehicles = []
        if self._closed_lane is not None:
            ls.lane.setAllowed(self._closed_lane, self._allowed_before)
            self._closed_lane = None
        self._incident_active = False
        self._lc_advice.close_incident_zone()
        sec = self.layout.sections[self.layout.incident_section - 1]
        ctl = self._control[sec.index - 1]
        ls.edge.setMaxSpeed(sec.incident_edge, ctl.speed_limit_kmh / 3.6)

    def _apply_rubbernecking(self) -> None:
        ls = self._sumo
        sec = self.layout.sections[self.layout.incident_section - 1]
        ctl = self._control[sec.index - 1]
        v = min(ctl.speed_limit_kmh, self.settings.incident_model.rubbernecking_speed_kmh)
        for ln in range(ls.edge.getLaneNumber(sec.incident_edge)):
            if ln != self.layout.incident_lane:
                ls.lane.setMaxSpeed(f'{sec.incident_edge}_{ln}', v / 3.6)

    # -- driver behaviour -----------------------------------------------------------------
    def set_queue_memory(self, tau_factor: float, hold_s: float = 60.0,
                         jam_speed_kmh: float = 30.0) -> None:
        """Drivers who have been in a queue keep a longer time gap for a while.

        The memory effect of Treiber and Helbing (2003; SUMO's IDMM has it for the IDM): a
        mainline driver whose speed falls below ``jam_speed_kmh`` gets the vehicle type's
        tau x ``tau_factor``, and keeps it until ``hold_s`` after the last second spent
        below that speed. So a queue discharges with longer gaps than the flow that
        formed it: a capacity drop. Checked once a simulated second, on the mainline edges
        whose mean speed is below 2 x ``jam_speed_kmh``. ``tau_factor`` 1 turns it off.

        Args:
            tau_factor: Time-gap factor after a queue, >= 1.
            hold_s: How long the longer gap lasts after the driver leaves the queue, s.
            jam_speed_kmh: Below this speed a driver is in a queue, km/h.
        """
        self._queue_memory.set(self._sumo, tau_factor, hold_s, jam_speed_kmh)
