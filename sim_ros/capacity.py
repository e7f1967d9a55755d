"""Measure pre-queue capacity, queue discharge flow and capacity drop of our bottlenecks.

Two test beds on the single-section network, through the simulator seam (:func:`measure`,
on the cycles of :func:`ramp_bed_cycles`): ``incident`` (the incident lane blocked from the
start, no ramp traffic) and ``merge`` (no incident, a fixed on-ramp demand, the mainline
vehicles inserted along the entry edge); the mainline demand ramps up until breakdown.
Pre-queue capacity = the best 5-minute flow before breakdown, discharge = the mean flow
from 5 minutes after it, drop = 1 - discharge / pre-queue capacity.  The 5-minute maximum
biases the drop up by a few percent (it picks a lucky window), so the report gives the
per-seed numbers.  Units: flow veh/h, speed km/h, time min.  See docs/CAPACITY.md.

    measure_capacity --seeds 1 2 3 [--bed incident merge] [--json series.json]
"""
from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
import math
from pathlib import Path
import shutil
import sys
import tempfile
from typing import NamedTuple

from ftc_contracts.config import ConfigError, config_path
from ftc_contracts.files import JSON_FILE, check_output_file, json_text, write_text_atomic
from ftc_contracts.processes import stops_on_ctrl_c

from .network import load_network
from .network.build import build_network
from .network.spec import LANE_DROPS, ONRAMP_MERGES, load_network_spec
from .scenario import QueueMemoryConfig, VehicleModel, check_vehicle_fields, load_scenarios
from .sumo_seam import Simulation, seed_problem


@dataclass(frozen=True)
class BedResult:
    """One bed's run: ``breakdown_min`` the minute from the start at which the first of
    three cycles below the breakdown speed began (the beds run 60 s cycles; None without a
    breakdown); the capacities in veh/h; ``drop`` = 1 - discharge / pre-queue capacity, a
    fraction (0.1 = 10 %); ``flows_veh_h`` and ``speeds_kmh`` one value per minute."""

    bed: str
    seed: int
    breakdown_min: float | None
    pre_queue_capacity_veh_h: float
    discharge_veh_h: float
    drop: float
    lanes_downstream: int
    upstream_speed_after_kmh: float
    flows_veh_h: list[float]
    speeds_kmh: list[float]


#: where the mainline vehicles of a bed enter their first edge (SUMO ``departPos``)
DEPART_POSITIONS = ('base', 'free')


def _ramp_routes(path: Path, layout, vtype_xml: str, *, start_veh_h: float,
                 ramp_veh_h_per_min: float, max_veh_h: float, onramp_veh_h: float,
                 duration_s: float, depart_pos: str = 'base') -> None:
    sec = layout.sections[0]
    main = layout.mainline_edges()
    lines = ['<routes>', vtype_xml,
             f'  <route id="main" edges="{" ".join(main)}"/>']
    tail = sec.edges[sec.edges.index(sec.merge_edge):] + [layout.exit_edge]
    lines.append(f'  <route id="ramp" edges="{sec.onramp} {sec.onramp_meter_edge} '
                 f'{" ".join(tail)}"/>')
    for minute in range(int(duration_s // 60)):
        rate = min(max_veh_h, start_veh_h + ramp_veh_h_per_min * minute)
        b, e = minute * 60, (minute + 1) * 60
        lines.append(f'  <flow id="m{minute}" route="main" type="car" begin="{b}" end="{e}" '
                     f'period="exp({rate / 3600:.6f})" departLane="best" departSpeed="max" '
                     f'departPos="{depart_pos}"/>')
        if onramp_veh_h > 0:
            lines.append(f'  <flow id="r{minute}" route="ramp" type="car" begin="{b}" '
                         f'end="{e}" period="exp({onramp_veh_h / 3600:.6f})" '
                         f'departLane="best" departSpeed="max"/>')
    lines.append('</routes>')
    path.write_text('\n'.join(lines) + '\n')


class Bed(NamedTuple):
    start_veh_h: float      # mainline demand at the start of the ramp, veh/h
    max_veh_h: float        # top of the mainline demand ramp, veh/h
    onramp_veh_h: float     # fixed on-ramp demand, veh/h
    incident: bool          # the incident lane is blocked from the start
    upstream_edge: str      # where the breakdown speed is read
    depart_pos: str         # where mainline vehicles enter the first edge (DEPART_POSITIONS)


BEDS = {
    'incident': Bed(5000.0, 10500.0, 0.0, True, 'fw_up1', 'base'),
    'merge': Bed(6500.0, 10000.0, 1500.0, False, 'fw_up1', 'free'),
}


#: The network the beds run on unless told otherwise: the shipped training section.
BED_NETWORK = 'single_section'


#: Minutes for the first vehicles to reach the counting point; not part of any window.
FILL_MIN = 5


def ramp_bed_cycles(settings, seed: int, duration_s: float, *, start_veh_h: float,
                    max_veh_h: float, onramp_veh_h: float, incident: bool,
                    ramp_veh_h_per_min: float, depart_pos: str = 'base',
                    lc_advice: bool = False, net=None):
    """Run a ramp bed on the single-section network; yield (simulation, section reading)
    after every control cycle.

    The mainline demand ramps from ``start_veh_h`` up by ``ramp_veh_h_per_min`` each minute
    to ``max_veh_h`` (veh/h), with ``onramp_veh_h`` on the on-ramp; ``incident`` blocks the
    incident lane from the start (``lc_advice``: with the incident's LC advice on, the
    drivers told of the closure from d_LC ahead); mainline vehicles enter their first edge at
    ``depart_pos`` (SUMO ``departPos``, one of DEPART_POSITIONS).  ``net``: a built variant
    of the single section (default: the shipped one).  The run's files are removed at the
    end.
    """
    net = load_network('single_section') if net is None else net
    run_dir = Path(tempfile.mkdtemp(prefix='ftc-bed-'))
    try:
        routes = run_dir / 'ramp.rou.xml'
        _ramp_routes(routes, net.layout, settings.vehicle.vtype_xml(), start_veh_h=start_veh_h,
                     ramp_veh_h_per_min=ramp_veh_h_per_min, max_veh_h=max_veh_h,
                     onramp_veh_h=onramp_veh_h, duration_s=duration_s,
                     depart_pos=depart_pos)
        with Simulation(net, settings, routes, seed=seed, run_dir=run_dir) as sim:
            if incident:
                sim.block_incident_lane()
                sim.set_incident_lc_advice(lc_advice)
            while sim.time_s + 1e-9 < duration_s:
                sim.advance()
                yield sim, sim.read_sections()[0]
    finally:
        shutil.rmtree(run_dir, ignore_errors=True)


@dataclass(frozen=True)
class BedOptions:
    """How a capacity bed runs; None keeps the bed's or the shipped model's value.

    Attributes:
        duration_s: Simulated time, s.
        ramp_veh_h_per_min: How fast the mainline demand rises, veh/h per minute.
        breakdown_speed_kmh: Upstream speed below which (3 minutes running) the bottleneck
            has broken down, km/h.
        rubbernecking_kmh: The incident model's rubbernecking speed, km/h.
        blockage: The incident model's blockage ('stopped_vehicles' or 'closed_lane').
        lookahead_m: The drivers' strategic look-ahead, m.
        onramp_veh_h: The bed's on-ramp demand, veh/h.
        max_veh_h: The bed's top mainline demand, veh/h.
        depart_pos: Where its mainline vehicles enter ('base' or 'free').
        vehicle: Fields of the driver model (``VehicleModel``; e.g. ``accel``, m/s^2).
        queue_memory: (tau factor, hold s[, jam speed km/h]): the drivers' memory of the
            queue (:class:`sim_ros.scenario.QueueMemoryConfig`).
        lc_advice: The incident bed with the incident's LC advice on (as every freeway
            controller gives it).
        lane_drop: The incident bed on a network whose incident lane ends at the site, at
            a junction of this SUMO type (``sim_ros.network.spec.LANE_DROPS``), in place of
            the blockage (so no rubbernecking and no LC advice).
        onramp_merge: How the single section's acceleration lane ends
            (``sim_ros.network.spec.ONRAMP_MERGES``); None: as shipped (forced).
    """

    duration_s: float = 3600.0
    ramp_veh_h_per_min: float = 100.0
    breakdown_speed_kmh: float = 60.0
    rubbernecking_kmh: float | None = None
    blockage: str | None = None
    lookahead_m: float | None = None
    onramp_veh_h: float | None = None
    max_veh_h: float | None = None
    depart_pos: str | None = None
    vehicle: dict[str, object] | None = None
    queue_memory: tuple[float, ...] | None = None
    lc_advice: bool = False
    lane_drop: str | None = None
    onramp_merge: str | None = None
    network: str = BED_NETWORK
    networks_file: Path | None = None
    scenarios_file: Path | None = None


def bed_spec(network: str = BED_NETWORK, networks_file: Path | None = None, *,
             incident: bool = False):
    """The spec of a bed network: one freeway section with an on-ramp (and, for the
    ``incident`` bed, the incident site it blocks). Errors name the network and its file."""
    spec = load_network_spec(network, networks_file)
    where = f'{networks_file or config_path("networks.yaml")}: networks.{network}'
    if len(spec.sections) != 1 or not spec.sections[0].onramp:
        raise ConfigError(f'{where}: a bed needs one freeway section with an on-ramp, got '
                          f'{len(spec.sections)} section(s)')
    if incident and spec.incident is None:
        raise ConfigError(f'{where}: the incident bed needs an incident site')
    return spec


def bed_rate_scale(spec) -> float:
    """The beds' mainline demands are for 5 lanes; another section scales them by its lanes
    (so the ramp still starts below its capacity and ends above it)."""
    return spec.freeway.lanes / 5.0


def add_network_arguments(p: argparse.ArgumentParser) -> None:
    """``--network`` and ``--networks-file``: the bed's network (measure_capacity,
    measure_fd)."""
    p.add_argument('--network', default=BED_NETWORK,
                   help=f'the bed: a single-section network (default {BED_NETWORK}); the '
                        'mainline demands scale with its lanes / 5')
    p.add_argument('--networks-file', type=Path, default=None, metavar='FILE',
                   help='the networks file of --network (default: the shipped '
                        'config/networks.yaml; a corridor of your own: docs/CORRIDOR.md)')
    p.add_argument('--scenarios-file', type=Path, default=None, metavar='FILE',
                   help='a scenarios.yaml whose driver model, incident model and step the '
                        'beds use (default: the shipped one)')


def _bed_network(lane_drop: str | None, onramp_merge: str | None,
                 network: str = BED_NETWORK, networks_file: Path | None = None):
    """The bed's network built with ``lane_drop`` and ``onramp_merge``; None when nothing is
    set (the shipped single section)."""
    if (lane_drop is None and onramp_merge is None and network == BED_NETWORK
            and networks_file is None):
        return None
    spec = bed_spec(network, networks_file)
    if lane_drop is not None:
        spec = dataclasses.replace(spec, incident=dataclasses.replace(
            spec.incident, lane_drop=lane_drop))
    if onramp_merge is not None:
        spec = dataclasses.replace(spec, freeway=dataclasses.replace(
            spec.freeway, onramp_merge=onramp_merge))
    return build_network(spec)


def measure(bed: str, seed: int, options: BedOptions = BedOptions()) -> BedResult:
    """Run bed ``bed`` with ``seed`` and ``options``: its pre-queue capacity, discharge and
    capacity drop."""
    o = options
    book = load_scenarios(o.scenarios_file)
    settings = dataclasses.replace(book.settings, control_period_s=60.0)
    vehicle = dict(o.vehicle or {})
    if o.queue_memory is not None:
        vehicle['queue_memory'] = QueueMemoryConfig(*o.queue_memory)
    if vehicle:
        settings = dataclasses.replace(settings, vehicle=dataclasses.replace(
            settings.vehicle, **vehicle))
    if o.rubbernecking_kmh is not None:
        settings = dataclasses.replace(settings, incident_model=dataclasses.replace(
            settings.incident_model, rubbernecking_speed_kmh=o.rubbernecking_kmh))
    if o.lookahead_m is not None:
        settings = dataclasses.replace(settings, vehicle=dataclasses.replace(
            settings.vehicle, lc_strategic_lookahead_m=o.lookahead_m))
    if o.blockage is not None:
        settings = dataclasses.replace(settings, incident_model=dataclasses.replace(
            settings.incident_model, blockage=o.blockage))
    start, top, onramp, incident, upstream, pos = BEDS[bed]
    scale = bed_rate_scale(bed_spec(o.network, o.networks_file, incident=bed == 'incident'))
    start *= scale
    onramp = onramp if o.onramp_veh_h is None else o.onramp_veh_h
    top = top * scale if o.max_veh_h is None else o.max_veh_h
    pos = pos if o.depart_pos is None else o.depart_pos
    if o.lane_drop is not None:
        if bed != 'incident':
            raise ValueError(f'a lane drop replaces the incident, not the {bed!r} bed')
        incident = False
    net = _bed_network(o.lane_drop, o.onramp_merge, o.network, o.networks_file)
    flows, speeds = [], []
    for sim, sec in ramp_bed_cycles(settings, seed, o.duration_s, start_veh_h=start,
                                    max_veh_h=top, onramp_veh_h=onramp, incident=incident,
                                    ramp_veh_h_per_min=o.ramp_veh_h_per_min, depart_pos=pos,
                                    lc_advice=o.lc_advice, net=net):
        flows.append(sec.outflow_veh_h)
        speeds.append(sim.mean_speed_kmh(upstream))
        lanes = sim.layout.sections[0].lanes
    breakdown = None
    for m in range(FILL_MIN, len(speeds) - 3):
        if all(v < o.breakdown_speed_kmh for v in speeds[m:m + 3]):
            breakdown = m
            break
    end_pre = breakdown if breakdown is not None else len(flows)
    windows = [sum(flows[a:a + 5]) / 5
               for a in range(FILL_MIN, max(FILL_MIN + 1, end_pre - 4))]
    pre = max(windows) if windows else math.nan
    if breakdown is not None and breakdown + 5 < len(flows):
        after = flows[breakdown + 5:]
        discharge = sum(after) / len(after)
        v_after = sum(speeds[breakdown + 5:]) / len(after)
    else:
        discharge, v_after = math.nan, math.nan
    drop = 1.0 - discharge / pre if math.isfinite(discharge) else math.nan
    return BedResult(bed, seed, breakdown, pre, discharge, drop, lanes, v_after, flows, speeds)


def markdown(results: list[BedResult], command: str) -> str:
    lines = ['| bed | seed | breakdown (min) | pre-queue capacity (veh/h) | per lane | '
             'discharge (veh/h) | drop | upstream speed in queue (km/h) |',
             '|---|---:|---:|---:|---:|---:|---:|---:|']
    for r in results:
        lanes = r.lanes_downstream - (1 if r.bed == 'incident' else 0)
        breakdown = 'none' if r.breakdown_min is None else r.breakdown_min
        lines.append(f'| {r.bed} | {r.seed} | {breakdown} | '
                     f'{r.pre_queue_capacity_veh_h:.0f} | '
                     f'{r.pre_queue_capacity_veh_h / lanes:.0f} '
                     f'({lanes} lanes) | {r.discharge_veh_h:.0f} | {100 * r.drop:.1f} % | '
                     f'{r.upstream_speed_after_kmh:.0f} |')
    for bed in sorted({r.bed for r in results}):
        drops = [r.drop for r in results if r.bed == bed and math.isfinite(r.drop)]
        if drops:
            lines.append(f'\n{bed}: mean drop {100 * sum(drops) / len(drops):.1f} % over '
                         f'{len(drops)} seeds (min {100 * min(drops):.1f} %, '
                         f'max {100 * max(drops):.1f} %)')
    return f'Command: `{command}`\n\n' + '\n'.join(lines) + '\n'


#: The shortest run that gives a per-minute series to measure, s.
MIN_DURATION_S = 60.0


def check_runs(parser: argparse.ArgumentParser, seeds: list[int], duration_s: float,
               *, min_duration_s: float = MIN_DURATION_S, **positive: float | None) -> None:
    """Refuse (a parser error naming the option) seeds outside SUMO's range, a duration
    below ``min_duration_s`` (s) or not finite, and any of ``positive`` (option name with
    ``_`` for ``-`` -> value; None: not given) that is not a finite number > 0."""
    for s in seeds:
        if seed_problem(s):
            parser.error(f'--seeds {seed_problem(s)}')
    if not (math.isfinite(duration_s) and duration_s >= min_duration_s):
        parser.error(f'--duration must be a number of seconds >= {min_duration_s:g}, got '
                     f'{duration_s}')
    for name, value in positive.items():
        if value is not None and not (math.isfinite(value) and value > 0):
            parser.error(f'--{name.replace("_", "-")} must be a number > 0, got {value}')


def vehicle_overrides(items: list[str], parser: argparse.ArgumentParser) -> dict:
    """``FIELD=VALUE`` strings as typed overrides of the scalar ``VehicleModel`` fields
    (queue memory has its own option); a bad one is a parser error that names it."""
    types = {f.name: f.type for f in dataclasses.fields(VehicleModel)
             if f.type in ('str', 'float', str, float)}
    out: dict[str, object] = {}
    for item in items:
        name, sep, text = item.partition('=')
        if not sep or name not in types:
            parser.error(f'--vehicle {item!r}: expected FIELD=VALUE with FIELD one of '
                         f'{", ".join(types)}')
        if types[name] in ('str', str):
            out[name] = text
            continue
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            parser.error(f'--vehicle {item!r}: {name} needs a finite number')
        out[name] = value
    try:    # the ranges scenarios.yaml's vehicle: is read with
        check_vehicle_fields(load_scenarios().settings.vehicle, out, '--vehicle')
    except ConfigError as exc:
        parser.error(str(exc))
    return out


@stops_on_ctrl_c('measure_capacity')
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog='measure_capacity', description=__doc__.splitlines()[0],
                                allow_abbrev=False)   # --scenario is not --scenarios-file
    p.add_argument('--seeds', type=int, nargs='+', default=[1, 2, 3])
    p.add_argument('--bed', nargs='+', choices=sorted(BEDS), default=sorted(BEDS))
    p.add_argument('--duration', type=float, default=3600.0, help='s per run')
    p.add_argument('--json', type=Path, help='write the per-minute series here')
    p.add_argument('--rubbernecking-kmh', type=float,
                   help='override the incident model\'s rubbernecking speed')
    p.add_argument('--blockage', choices=('stopped_vehicles', 'closed_lane'),
                   help='override the incident model\'s blockage')
    p.add_argument('--lookahead-m', type=float,
                   help='override the drivers\' strategic look-ahead (m)')
    p.add_argument('--onramp-veh-h', type=float,
                   help='override the bed\'s on-ramp demand (veh/h; merge: 1500)')
    p.add_argument('--max-veh-h', type=float,
                   help='override the top of the mainline demand ramp (veh/h)')
    p.add_argument('--depart-pos', choices=DEPART_POSITIONS,
                   help='where mainline vehicles enter the entry edge (SUMO departPos; '
                        'incident bed: base, merge bed: free)')
    p.add_argument('--vehicle', action='append', default=[], metavar='FIELD=VALUE',
                   help='override a field of the driver model (config/scenarios.yaml '
                        'vehicle:, e.g. accel=1.5); repeatable')
    memory_group = p.add_mutually_exclusive_group()
    memory_group.add_argument('--queue-memory', type=float, metavar='TAU_FACTOR',
                              help='drivers leave a queue with tau x this factor (>= 1; '
                                   'replaces config/scenarios.yaml vehicle.queue_memory)')
    memory_group.add_argument('--no-queue-memory', action='store_true',
                              help='plain Krauss drivers: switch the configured queue '
                                   'memory off')
    p.add_argument('--memory-hold-s', type=float, default=None,
                   help='with --queue-memory: how long the longer time gap lasts after the '
                        'queue, s (default 60)')
    p.add_argument('--memory-jam-kmh', type=float, default=None,
                   help='with --queue-memory: below this speed a driver is in a queue, km/h '
                        '(default 30)')
    p.add_argument('--lc-advice', action='store_true',
                   help="incident bed: the incident's LC advice on (drivers told of the "
                        "closure from d_LC = 800 m ahead), as every freeway controller gives it")
    p.add_argument('--lane-drop', choices=LANE_DROPS,
                   help='incident bed: the incident lane ends at the site in the network, at '
                        'a junction of this SUMO type, in place of the blockage (no '
                        'rubbernecking, no LC advice)')
    p.add_argument('--onramp-merge', choices=ONRAMP_MERGES,
                   help='how the acceleration lane ends (default: forced, as shipped; '
                        'zipper: it joins the right lane at a SUMO zipper node)')
    add_network_arguments(p)
    args = p.parse_args(argv)
    try:
        bed_spec(args.network, args.networks_file, incident='incident' in args.bed)
        load_scenarios(args.scenarios_file)
    except ConfigError as exc:
        p.error(str(exc))
    if args.lane_drop and (args.bed != ['incident'] or args.blockage or args.lc_advice
                           or args.rubbernecking_kmh is not None):
        p.error('--lane-drop takes --bed incident only, without --blockage, --lc-advice or '
                '--rubbernecking-kmh (the lane ends; nothing blocks it)')
    check_runs(p, args.seeds, args.duration, rubbernecking_kmh=args.rubbernecking_kmh,
               lookahead_m=args.lookahead_m, max_veh_h=args.max_veh_h)
    if args.onramp_veh_h is not None and not (math.isfinite(args.onramp_veh_h)
                                              and args.onramp_veh_h >= 0):
        p.error(f'--onramp-veh-h must be a number >= 0, got {args.onramp_veh_h}')
    vehicle = vehicle_overrides(args.vehicle, p)
    # both memory options replace the driver model's vehicle.queue_memory
    if args.no_queue_memory:
        vehicle['queue_memory'] = None
    if args.queue_memory is None:
        given = [f for f, v in (('--memory-hold-s', args.memory_hold_s),
                                ('--memory-jam-kmh', args.memory_jam_kmh)) if v is not None]
        if given:
            p.error(f'{", ".join(given)}: only with --queue-memory, which is not given')
    else:
        args.memory_hold_s = 60.0 if args.memory_hold_s is None else args.memory_hold_s
        args.memory_jam_kmh = 30.0 if args.memory_jam_kmh is None else args.memory_jam_kmh
        if not (math.isfinite(args.queue_memory) and args.queue_memory >= 1
                and math.isfinite(args.memory_hold_s) and args.memory_hold_s >= 0
                and math.isfinite(args.memory_jam_kmh) and args.memory_jam_kmh > 0):
            p.error('--queue-memory needs a factor >= 1, --memory-hold-s >= 0 and '
                    '--memory-jam-kmh > 0')
        vehicle['queue_memory'] = QueueMemoryConfig(args.queue_memory, args.memory_hold_s,
                                              args.memory_jam_kmh)
    options = BedOptions(duration_s=args.duration, rubbernecking_kmh=args.rubbernecking_kmh,
                         blockage=args.blockage, lookahead_m=args.lookahead_m,
                         onramp_veh_h=args.onramp_veh_h, max_veh_h=args.max_veh_h,
                         depart_pos=args.depart_pos, vehicle=vehicle, lc_advice=args.lc_advice,
                         lane_drop=args.lane_drop, onramp_merge=args.onramp_merge,
                         network=args.network, networks_file=args.networks_file,
                         scenarios_file=args.scenarios_file)
    if args.json:
        try:   # before the runs, so that none is lost to a missing folder or a folder
            check_output_file(args.json, f'--json {args.json}', JSON_FILE)   # in its place
        except ConfigError as exc:
            p.error(str(exc))
    results = [measure(b, s, options) for b in args.bed for s in args.seeds]
    cmd = 'measure_capacity ' + ' '.join(argv if argv is not None else sys.argv[1:])
    print(markdown(results, cmd.strip()))
    if args.json:
        write_text_atomic(args.json, json_text([dataclasses.asdict(r) for r in results]))
    return 0


if __name__ == '__main__':
    sys.exit(main())
