"""Scenarios as data: ``config/scenarios.yaml`` parsed into frozen dataclasses.

A :class:`Scenario` names its network, demand level, duration, warm-up and incident; a
:class:`SimulationSettings` holds the step, the control period, the driver model and how
incidents are met. Per run, :func:`realise` turns a scenario and a seed into a
:class:`RunPlan` (the demand level and the incident drawn when the scenario leaves them to
chance), so that the same seed always gives the same run. A scenario may take its demand
from field data (``demand_source``, :mod:`sim_ros.field_data`) instead of
``config/demand.yaml``; the book keeps those sources apart from the :class:`Scenario` values
(:attr:`ScenarioBook.demand_sources`). A book may take its networks from its own file
(``networks_file``, :attr:`ScenarioBook.networks_file`) instead of ``config/networks.yaml``:
a user's own corridor, with no shipped file edited (docs/CORRIDOR.md, "Your own corridor").
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
import math
from pathlib import Path
import re

import numpy as np

from ftc_contracts.config import ConfigError, Section, config_path, load_yaml

from .field_data.table import DemandSource, read_demand_source
from .network.spec import load_network_spec, network_names


@dataclass(frozen=True)
class QueueMemoryConfig:
    """Drivers who were in a queue keep a longer time gap for a while (the seam's
    :meth:`sim_ros.sumo_seam.Simulation.set_queue_memory`; docs/CAPACITY.md)."""
    tau_factor: float          # time-gap factor after a queue, >= 1
    hold_s: float = 60.0       # how long it lasts after the last second in the queue, s
    jam_speed_kmh: float = 30.0  # below this speed a driver is in a queue, km/h


@dataclass(frozen=True)
class VehicleModel:
    """The SUMO ``<vType>`` of every vehicle, in SUMO's units: accel and decel m/s^2, tau s
    (the desired time gap), length and min_gap m, the action step s; sigma is
    dimensionless, speed_factor the multiple of the speed limit, a number or a SUMO normal
    distribution."""

    car_following: str
    accel: float
    decel: float
    sigma: float
    tau: float
    length: float
    min_gap: float
    action_step_length_s: float
    speed_factor: str
    emission_class: str
    lane_change_model: str
    lc_strategic: float
    lc_cooperative: float
    lc_speed_gain: float
    lc_keep_right: float
    #: how far ahead drivers plan strategic lane changes (lane ends, exits), m
    lc_strategic_lookahead_m: float = 3000.0
    #: queue memory of the drivers, None = off (``vehicle.queue_memory`` in the YAML)
    queue_memory: QueueMemoryConfig | None = None
    #: SUMO's ``startupDelay``: how long a stopped driver waits before driving off, s;
    #: None (unset): SUMO's default 0, left out of the vType and of the run keys
    #: (docs/SIGNALS.md, "Queue discharge")
    startup_delay_s: float | None = None

    def vtype_xml(self, vtype_id: str = 'car') -> str:
        """The SUMO ``<vType>`` element for this model."""
        return (f'  <vType id="{vtype_id}" carFollowModel="{self.car_following}" '
                f'accel="{self.accel}" decel="{self.decel}" sigma="{self.sigma}" '
                f'tau="{self.tau}" length="{self.length}" minGap="{self.min_gap}" '
                f'actionStepLength="{self.action_step_length_s}" '
                f'speedFactor="{self.speed_factor}" emissionClass="{self.emission_class}" '
                f'laneChangeModel="{self.lane_change_model}" '
                f'lcStrategic="{self.lc_strategic}" lcCooperative="{self.lc_cooperative}" '
                f'lcSpeedGain="{self.lc_speed_gain}" lcKeepRight="{self.lc_keep_right}" '
                f'lcStrategicLookahead="{self.lc_strategic_lookahead_m}"'
                + (f' startupDelay="{self.startup_delay_s}"'
                   if self.startup_delay_s is not None else '')
                + '/>')


@dataclass(frozen=True)
class SignalPlanSpec:
    cycle_s: float
    greens_s: tuple[float, ...]


@dataclass(frozen=True)
class IncidentModel:
    rubbernecking_speed_kmh: float
    #: 'stopped_vehicles' (a crash scene drivers meet late) or 'closed_lane' (the lane is
    #: closed over the stretch, so drivers plan to leave it: a lane drop)
    blockage: str = 'stopped_vehicles'


@dataclass(frozen=True)
class SimulationSettings:
    step_length_s: float
    control_period_s: float
    time_to_teleport_s: float
    sample_period_s: float
    default_signal_plan: SignalPlanSpec
    signal_control: str            # 'planner' (the paper's responsive plans) or 'fixed'
    signal_planning_period_s: float
    cycle_model: str               # 'paper' (alpha1 136.8, alpha2 -357.7) or 'calibrated'
    yellow_s: float
    all_red_s: float
    meter_green_s: float
    vehicle: VehicleModel
    incident_model: IncidentModel
    #: phase 5's flow-ratio rule: 'paper' or 'per_lane' (arterial_ros.planner.flow_ratios)
    left_phase_ratio: str = 'paper'
    #: the planner's shortest green of a phase, s (0: the paper's none)
    min_green_s: float = 0.0
    #: what the planner's westbound estimate adds of the historical off-ramp mean: None
    #: (``paper``: all of it, d~W = d^W + s-bar) or 'west_share' (the share that turns west
    #: into the intersection); None keeps the run keys made before the setting existed
    offramp_estimate: str | None = None

    @property
    def lost_time_s(self) -> float:
        """Signal lost time per cycle: a yellow after each of the 5 phases plus the all-red."""
        return 5 * self.yellow_s + self.all_red_s


@dataclass(frozen=True)
class IncidentSpec:
    start_s: float
    end_s: float
    probability: float = 1.0


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    network: str
    demand_factors: tuple[float, ...]   # one value, or the choices drawn per run
    duration_s: float
    warmup_s: float
    incident: IncidentSpec | None
    #: after the demand period, the run goes on with no new demand until every vehicle of
    #: the measurement window [warmup_s, duration_s) has left, for at most this long, s;
    #: 0 ends the run with the demand period (docs/CORRIDOR.md, "Every vehicle counted")
    cooldown_max_s: float = 0.0


@dataclass(frozen=True)
class RunPlan:
    """One concrete run: a scenario realised with a seed."""

    scenario: Scenario
    seed: int
    demand_factor: float
    incident: IncidentSpec | None   # None when the scenario has none or the draw said no


def _read_vehicle(s: Section) -> VehicleModel:
    s.reject_unknown(set(VehicleModel.__dataclass_fields__))
    return VehicleModel(
        car_following=s.string('car_following', choices=('Krauss', 'IDM', 'EIDM')),
        accel=s.number('accel', min=0.1), decel=s.number('decel', min=0.1),
        sigma=s.number('sigma', min=0, max=1), tau=s.number('tau', min=0.1),
        length=s.number('length', min=1), min_gap=s.number('min_gap', min=0),
        action_step_length_s=s.number('action_step_length_s', min=0.1, max=2),
        speed_factor=_speed_factor(s), emission_class=_emission_class(s),
        lane_change_model=s.string('lane_change_model', choices=('LC2013',)),
        lc_strategic=s.number('lc_strategic', min=0),
        lc_cooperative=s.number('lc_cooperative', min=0, max=1),
        lc_speed_gain=s.number('lc_speed_gain', min=0),
        lc_keep_right=s.number('lc_keep_right', min=0),
        lc_strategic_lookahead_m=s.number('lc_strategic_lookahead_m', 3000.0, min=50),
        startup_delay_s=s.number('startup_delay_s', min=0, max=10)
        if 'startup_delay_s' in s else None,
        queue_memory=_read_queue_memory(s.section('queue_memory'))
        if 'queue_memory' in s else None)


#: The paper's four evaluation scenarios (its Tables II-V), by name in config/scenarios.yaml:
#: the default grid of ``evaluate`` and of the online loop.
PAPER_SCENARIOS = ('moderate', 'moderate_incident', 'high', 'high_incident')

#: SUMO's emission models (``emissionClass`` is ``<model>/<class>``, or a model alone for
#: ``Zero``, ``Energy`` and ``MMPEVEM``); the names are case-sensitive
_EMISSION_MODELS = ('HBEFA2', 'HBEFA3', 'HBEFA4', 'PHEMlight', 'PHEMlight5', 'MMPEVEM',
                    'Energy', 'Zero')


def _emission_class(s: Section) -> str:
    """``vehicle.emission_class``, its model checked (SUMO refuses an unknown class at its
    start, naming the class but not the key; the class within the model is left to it)."""
    text = s.string('emission_class')
    model, slash, name = text.partition('/')
    alone = ('Zero', 'zero', 'Energy', 'MMPEVEM')   # models SUMO takes without a class
    if not (model in _EMISSION_MODELS and name) and not (text in alone and not slash):
        raise s.error(f"expected '<model>/<class>' with the model one of "
                      f"{', '.join(_EMISSION_MODELS)} (SUMO's emissionClass, "
                      f"case-sensitive), got {text!r}", 'emission_class')
    return text


#: ``vehicle.speed_factor``: SUMO's ``speedFactor``, a number or a normal distribution
#: ``norm(mean,dev)`` / ``normc(mean,dev,min,max)`` (mean, min, max > 0; dev >= 0).
_SPEED_FACTOR_FORMS = {'norm': 2, 'normc': 4}


def _speed_factor(s: Section) -> str:
    """``vehicle.speed_factor``, checked (SUMO reads a malformed one without a word)."""
    raw = s.raw('speed_factor')
    text = repr(float(raw)) if isinstance(raw, (int, float)) and not isinstance(raw, bool) \
        else s.string('speed_factor')
    usage = ("expected a number > 0, 'norm(mean,dev)' or 'normc(mean,dev,min,max)' "
             f"(SUMO's speedFactor; spaces only inside the brackets), got {text!r}")
    if text != text.strip() or ' ' in text.split('(')[0]:   # SUMO refuses them
        raise s.error(usage, 'speed_factor')
    compact = text.replace(' ', '')
    try:
        value = float(compact)
    except ValueError:
        value = None
    if value is not None:
        if not (math.isfinite(value) and value > 0):
            raise s.error(usage, 'speed_factor')
        return text
    m = re.fullmatch(r'(normc?)\((.*)\)', compact)
    try:
        params = [float(x) for x in m.group(2).split(',')] if m else []
    except ValueError:
        params = []
    if not m or len(params) != _SPEED_FACTOR_FORMS[m.group(1)] \
            or not all(math.isfinite(x) for x in params) or params[0] <= 0 or params[1] < 0 \
            or (len(params) == 4 and not 0 < params[2] <= params[0] <= params[3]):
        raise s.error(usage, 'speed_factor')
    return text


def check_vehicle_fields(base: VehicleModel, changes: dict, what: str) -> None:
    """Check ``changes`` (VehicleModel field -> value) to ``base`` against the ranges
    ``scenarios.yaml``'s ``vehicle:`` is read with.

    Raises:
        ConfigError: ``'<what>: vehicle.<field>: ...'``.
    """
    data = {k: v for k, v in dataclasses.asdict(base).items()
            if v is not None and k != 'queue_memory'}
    data.update({k: v for k, v in changes.items() if k != 'queue_memory'})
    _read_vehicle(Section(data, what, 'vehicle'))


def _read_queue_memory(s: Section) -> QueueMemoryConfig:
    s.reject_unknown(set(QueueMemoryConfig.__dataclass_fields__))
    return QueueMemoryConfig(tau_factor=s.number('tau_factor', min=1),
                       hold_s=s.number('hold_s', 60.0, min=0),
                       jam_speed_kmh=s.number('jam_speed_kmh', 30.0, min=1))


#: ``simulation.cycle_model`` -> the phase-5 rule its coefficients were fitted with (None:
#: any; the paper's preset is a reference for either rule).  docs/SIGNALS.md.
_CYCLE_MODEL_LEFT_PHASE = {'paper': None, 'calibrated': 'paper', 'calibrated_per_lane': 'per_lane'}


def _read_settings(top: Section) -> SimulationSettings:
    sim = top.section('simulation')
    sim.reject_unknown({'step_length_s', 'control_period_s', 'time_to_teleport_s',
                        'sample_period_s', 'default_signal_plan', 'yellow_s', 'all_red_s',
                        'signal_control', 'signal_planning_period_s', 'cycle_model',
                        'meter_green_s', 'left_phase_ratio', 'min_green_s',
                        'offramp_estimate'})
    step = sim.number('step_length_s', min=0.05, max=1.0)
    period = sim.number('control_period_s', min=1)
    if abs(period / step - round(period / step)) > 1e-9:
        raise sim.error('must be a multiple of step_length_s', 'control_period_s')
    plan = sim.section('default_signal_plan')
    plan.reject_unknown({'cycle_s', 'greens_s'})
    greens = tuple(plan.numbers('greens_s', length=5, min=0))
    inc = top.section('incident_model')
    inc.reject_unknown({'rubbernecking_speed_kmh', 'blockage'})
    settings = SimulationSettings(
        step_length_s=step, control_period_s=period,
        time_to_teleport_s=sim.number('time_to_teleport_s', min=-1),
        sample_period_s=sim.number('sample_period_s', min=step),
        default_signal_plan=SignalPlanSpec(plan.number('cycle_s', min=20), greens),
        signal_control=sim.string('signal_control', choices=('planner', 'fixed')),
        signal_planning_period_s=sim.number('signal_planning_period_s', min=period),
        min_green_s=sim.number('min_green_s', 0.0, min=0, max=10),
        cycle_model=sim.string('cycle_model', choices=tuple(_CYCLE_MODEL_LEFT_PHASE)),
        left_phase_ratio=sim.string('left_phase_ratio', 'paper',
                                    choices=('paper', 'per_lane')),
        offramp_estimate=(None if sim.string('offramp_estimate', 'paper',
                                             choices=('paper', 'west_share')) == 'paper'
                          else 'west_share'),
        yellow_s=sim.number('yellow_s', min=0), all_red_s=sim.number('all_red_s', min=0),
        meter_green_s=sim.number('meter_green_s', min=step),
        vehicle=_read_vehicle(top.section('vehicle')),
        incident_model=IncidentModel(
            rubbernecking_speed_kmh=inc.number('rubbernecking_speed_kmh', min=5, max=130),
            blockage=inc.string('blockage', 'stopped_vehicles',
                                choices=('stopped_vehicles', 'closed_lane'))))
    total = sum(greens) + settings.lost_time_s
    if abs(total - settings.default_signal_plan.cycle_s) > 1e-6:
        raise plan.error(f'greens ({sum(greens)} s) plus the lost time '
                         f'({settings.lost_time_s} s) must equal the cycle', 'greens_s')
    fitted_with = _CYCLE_MODEL_LEFT_PHASE[settings.cycle_model]
    if fitted_with not in (None, settings.left_phase_ratio):
        raise sim.error(f'{settings.cycle_model!r} was fitted with left_phase_ratio '
                        f'{fitted_with!r}, but left_phase_ratio is '
                        f'{settings.left_phase_ratio!r}', 'cycle_model')
    return settings


def _read_scenario(name: str, s: Section) -> Scenario:
    s.reject_unknown({'description', 'network', 'demand_factor', 'duration_s', 'warmup_s',
                      'incident', 'cooldown_max_s', 'demand_source'})
    raw = s.raw('demand_factor')
    # the paper's levels are 1 and 1.4; 5 is far past any corridor's capacity
    factors = (tuple(s.numbers('demand_factor', min=0, max=5)) if isinstance(raw, list)
               else (s.number('demand_factor', min=0, max=5),))
    if not factors:
        raise s.error('needs at least one value', 'demand_factor')
    duration = s.number('duration_s', min=1)
    warmup = s.number('warmup_s', min=0)
    if warmup >= duration:
        raise s.error(f'must be below duration_s ({duration:g} s), got {warmup:g}', 'warmup_s')
    cooldown = s.number('cooldown_max_s', 0.0, min=0)
    incident = None
    if s.raw('incident', None) is not None:
        i = s.section('incident')
        i.reject_unknown({'start_s', 'end_s', 'probability'})
        start = i.number('start_s', min=0, max=duration)
        incident = IncidentSpec(start_s=start, end_s=i.number('end_s', min=start),
                                probability=i.number('probability', 1.0, min=0, max=1))
    return Scenario(name=name, description=s.string('description', ''),
                    network=s.string('network'), demand_factors=factors,
                    duration_s=duration, warmup_s=warmup, incident=incident,
                    cooldown_max_s=cooldown)


@dataclass(frozen=True)
class ScenarioBook:
    """Everything in ``scenarios.yaml``."""

    path: str
    settings: SimulationSettings
    scenarios: dict[str, Scenario]
    #: scenario name -> where its demand comes from (scenarios without one use
    #: ``config/demand.yaml``)
    demand_sources: dict[str, DemandSource] = field(default_factory=dict)
    #: the networks file the scenarios' networks come from (absolute); None: the shipped
    #: ``config/networks.yaml``
    networks_file: Path | None = None

    def check_names(self, names, *, defaulted: bool = False) -> None:
        """Refuse a name that is not one of :attr:`scenarios`; ``defaulted``: the names are
        a command's defaults (no ``--scenario`` given), and the message says to give one.

        Raises:
            ConfigError: Naming this file, the missing names and the known ones.
        """
        missing = [n for n in names if n not in self.scenarios]
        if missing and defaulted:
            raise ConfigError(f'{self.path}: does not have the default scenarios '
                              f'({", ".join(missing)}); give --scenario (its scenarios: '
                              f'{", ".join(self.scenarios)})')
        for name in missing:
            self.get(name)

    def get(self, name: str) -> Scenario:
        if name not in self.scenarios:
            raise ConfigError(f'{self.path}: scenarios: unknown scenario {name!r}; known: '
                              f'{", ".join(self.scenarios)}')
        return self.scenarios[name]


def load_scenarios(path: str | Path | None = None) -> ScenarioBook:
    """Read ``scenarios.yaml``; errors name the file and key."""
    path = Path(path) if path is not None else config_path('scenarios.yaml')
    top = load_yaml(path)
    top.reject_unknown({'simulation', 'vehicle', 'incident_model', 'scenarios',
                        'networks_file'})
    settings = _read_settings(top)
    scen = top.section('scenarios')
    book = {name: _read_scenario(name, scen.section(name)) for name in scen.keys()}
    sources = {name: read_demand_source(scen.section(name).section('demand_source'),
                                        path.parent)
               for name in scen.keys() if 'demand_source' in scen.section(name)}
    networks_file = None
    if 'networks_file' in top:
        networks_file = (path.parent / top.string('networks_file')).resolve()
        if not networks_file.is_file():
            raise top.error(f'no such file: {networks_file}', 'networks_file')
    known = network_names(networks_file)
    for name, scenario in book.items():
        if scenario.network not in known:
            raise scen.section(name).error(
                f'unknown network {scenario.network!r} in '
                f'{networks_file or config_path("networks.yaml")}; known: {", ".join(known)}',
                'network')
        if networks_file is not None and name not in sources:
            raise scen.section(name).error(
                'a scenario on a networks file of its own needs a demand_source (the shipped '
                "demand.yaml is the shipped corridor's); e.g. demand_source: {file: "
                'demand.yaml}')
        source = sources.get(name)
        if networks_file is not None and source.file is None and source.base is None:
            raise scen.section(name).section('demand_source').error(
                "field data on a networks file of its own need a base (the shipped "
                "demand.yaml is the shipped corridor's, and would fill what the field data "
                'do not give); e.g. base: demand.yaml')
    # each network's errors now, not in every run
    specs = {network: load_network_spec(network, networks_file)
             for network in {scenario.network for scenario in book.values()}}
    for name, scenario in book.items():
        if scenario.incident is not None and specs[scenario.network].incident is None:
            raise scen.section(name).error(
                f'network {scenario.network!r} has no incident site (its incident: key in '
                f'{networks_file or config_path("networks.yaml")})', 'incident')
    return ScenarioBook(str(path), settings, book, sources, networks_file)


def realise(scenario: Scenario, seed: int) -> RunPlan:
    """Draw what the scenario leaves to chance (demand level, incident) from ``seed``."""
    rng = np.random.default_rng([seed, 0x5CE7])
    factor = float(scenario.demand_factors[int(rng.integers(len(scenario.demand_factors)))])
    incident = scenario.incident
    if incident is not None and incident.probability < 1.0:
        if rng.random() >= incident.probability:
            incident = None
    return RunPlan(scenario=scenario, seed=int(seed), demand_factor=factor, incident=incident)
