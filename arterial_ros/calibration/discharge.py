"""Queue discharge at a green: saturation headway and start-up lost time, measured in SUMO.

The cycle model trades the lost time of each phase against its delay; how much a longer
cycle saves depends on that lost time. :func:`measure_discharge` runs the calibration
intersection (:data:`.design.NETWORK`) with its east-west through lanes oversaturated
under a fixed plan, logs every vehicle's stop-line crossing (the seam's instant loops,
``Simulation(stop_line_log=...)``) and measures, as the Highway Capacity Manual does
(HCM 6th ed., ch. 31, "Saturation flow rate" field measurement):

* h_i, the headway of queue position i: the first vehicle's from the start of the green,
  each next one's from the vehicle before it, each taken when the vehicle's rear bumper
  leaves the loop 0.5 m before the stop line (the HCM takes the rear axle over the line);
* the saturation headway h_s: the mean h_i of positions 5 and later, and the saturation
  flow 3600 / h_s;
* the start-up lost time l1 = sum over i = 1..4 of (h_i - h_s);
* the yellow used: the vehicles that cross during the yellow times h_s; the clearance
  lost time is l2 = yellow - the yellow used.

Over the 5-phase plan this gives the lost time per cycle, L = 5 (l1 + l2) + the all-red,
and with it Webster's optimum cycle C0 = (1.5 L + 5) / (1 - Y) (Webster, 1958), the model
the paper modifies; ``measure_discharge`` prints both beside the planner's Tl.

The calibration's left-lane degree of saturation (``left x``) takes the effective green as
the green + 1 s (:data:`.design.EFFECTIVE_GREEN_EXTRA_S`: l1 = 2 s, the 3 s yellow used);
the measured ``yellow used - l1`` is what that constant stands for.

A lane's green counts only if its queue was still discharging at the end of the green (a
vehicle crossed in its last :data:`SATURATED_TAIL_S`): then every crossing of it came from
the queue. ``measure_discharge --help`` for the command. Units: s, veh/h.
"""
from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
import dataclasses
from dataclasses import dataclass
import math
from pathlib import Path
import shutil
import sys
import tempfile

import numpy as np

from arterial_ros.calibration.design import (EFFECTIVE_GREEN_EXTRA_S, INTERSECTION, NETWORK,
                                             draw_departures)
from arterial_ros.calibration.runs import TIME_TO_TELEPORT_S, write_vehicles
from ftc_contracts.config import ConfigError
from ftc_contracts.console import error
from ftc_contracts.files import JSON_FILE, check_output_file, json_text, write_text_atomic
from ftc_contracts.processes import stops_on_ctrl_c
from sim_ros.demand import DrawnDemand, build_routes
from sim_ros.network import load_network
from sim_ros.scenario import SimulationSettings, load_scenarios
from sim_ros.sumo_seam import (Simulation, SimulationError, labelled_signal_phases,
                               read_stop_line_crossings, seed_problem)

#: The plan phase that serves the east-west through movements (``PHASE_MOVEMENTS``).
THROUGH_PHASE = 4
#: The approaches whose through lanes are measured.
MEASURED_APPROACHES = ('W', 'E')
#: A lane's green counts only if a vehicle crossed in its last this many seconds [s].
SATURATED_TAIL_S = 3.0
#: Queue positions from which the headways are the saturation headway (HCM: the 5th on).
FIRST_SATURATED_POSITION = 5

DEFAULT_THROUGH_GREEN_S = 40.0
DEFAULT_OTHER_GREEN_S = 6.0
DEFAULT_DEMAND_VEH_H = 2400.0
DEFAULT_DURATION_S = 1500.0
DEFAULT_WARMUP_S = 300.0


class DischargeInputError(ValueError):
    """A bad argument of the measurement (names the option)."""


@dataclass(frozen=True)
class Green:
    """One green of the measured phase [s]: its start, end and the end of its yellow."""

    start_s: float
    end_s: float
    yellow_end_s: float


@dataclass(frozen=True)
class DischargeMeasure:
    """What the discharges of the counted lane-greens give (times s, flow veh/h).

    Attributes:
        lane_greens: lane-greens counted (queue still discharging at the end of the green).
        lane_greens_skipped: lane-greens of the window whose queue ran out first.
        headways_s: mean headway by queue position 1, 2, ... (positions that every counted
            lane-green reached).
        saturation_headway_s: h_s, the mean headway of positions 5 and later.
        saturation_flow_veh_h: 3600 / h_s, per lane.
        startup_lost_s: l1 = sum of (h_i - h_s) over positions 1-4.
        yellow_used_s: mean vehicles crossing in the yellow x h_s.
        yellow_s: the yellow's length.
    """

    lane_greens: int
    lane_greens_skipped: int
    headways_s: tuple[float, ...]
    saturation_headway_s: float
    saturation_flow_veh_h: float
    startup_lost_s: float
    yellow_used_s: float
    yellow_s: float

    @property
    def clearance_lost_s(self) -> float:
        """l2 = yellow - the yellow used [s]."""
        return self.yellow_s - self.yellow_used_s

    @property
    def effective_green_extra_s(self) -> float:
        """Effective minus displayed green [s]: the yellow used - l1."""
        return self.yellow_used_s - self.startup_lost_s


#: Flow ratio sums at which ``measure_discharge`` prints Webster's optimum cycle.
WEBSTER_Y = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)


def cycle_lost_time_s(m: DischargeMeasure, all_red_s: float, phases: int = 5) -> float:
    """L = phases x (l1 + l2) + the all-red [s]: the lost time per cycle of a plan whose
    phases all discharge as measured."""
    return phases * (m.startup_lost_s + m.clearance_lost_s) + all_red_s


def webster_cycle_s(lost_time_s: float, y_total: float) -> float:
    """Webster's optimum cycle C0 = (1.5 L + 5) / (1 - Y) [s], for 0 <= Y < 1."""
    if not 0.0 <= y_total < 1.0:
        raise DischargeInputError(f'Y must lie in [0, 1), got {y_total}')
    return (1.5 * lost_time_s + 5.0) / (1.0 - y_total)


def phase_greens(phases: Sequence[tuple[float, str, int]], phase: int, start_s: float,
                 end_s: float) -> list[Green]:
    """The greens of plan phase ``phase`` of a program that starts at t = 0 and repeats,
    whose green starts lie in ``[start_s, end_s)``; ``phases`` as
    :func:`sim_ros.sumo_seam.labelled_signal_phases` gives them (a phase's yellow is the
    unlabelled phase right after it)."""
    cycle = sum(d for d, _, _ in phases)
    if cycle <= 0:
        raise DischargeInputError('the plan has no duration')
    offset, green_s, yellow_s = None, 0.0, 0.0
    t = 0.0
    for j, (dur, _, label) in enumerate(phases):
        if label == phase:
            offset, green_s = t, dur
            nxt = phases[j + 1] if j + 1 < len(phases) else None
            yellow_s = nxt[0] if nxt is not None and nxt[2] == 0 else 0.0
        t += dur
    if offset is None:
        raise DischargeInputError(f'the plan has no phase {phase}')
    out, k = [], 0
    while offset + k * cycle < end_s:
        s = offset + k * cycle
        if s >= start_s:
            out.append(Green(s, s + green_s, s + green_s + yellow_s))
        k += 1
    return out


def discharge_measure(crossings: Mapping[object, Sequence[float]], greens: Sequence[Green]
                      ) -> DischargeMeasure:
    """Headways, h_s, l1 and the yellow used from each lane's crossing times [s] and the
    greens of the phase that serves those lanes (module docstring)."""
    if not greens:
        raise DischargeInputError('no green to measure')
    yellow = greens[0].yellow_end_s - greens[0].end_s
    per_green: list[list[float]] = []
    in_yellow: list[int] = []
    skipped = 0
    for times in crossings.values():
        t = np.asarray(sorted(times), dtype=float)
        for g in greens:
            green = t[(t >= g.start_s) & (t < g.end_s)]
            if green.size == 0 or green[-1] < g.end_s - SATURATED_TAIL_S:
                skipped += 1
                continue
            per_green.append(list(np.diff(np.concatenate(([g.start_s], green)))))
            in_yellow.append(int(np.count_nonzero((t >= g.end_s) & (t < g.yellow_end_s))))
    if not per_green:
        raise DischargeInputError(f'no lane-green was saturated to its end ({skipped} '
                                  f'skipped): raise the demand or shorten the green')
    reach = min(len(h) for h in per_green)
    if reach < FIRST_SATURATED_POSITION:
        raise DischargeInputError(f'a counted green discharged only {reach} vehicles; '
                                  f'h_s needs {FIRST_SATURATED_POSITION} or more')
    headways = tuple(float(np.mean([h[i] for h in per_green])) for i in range(reach))
    h_s = float(np.mean([x for h in per_green for x in h[FIRST_SATURATED_POSITION - 1:]]))
    l1 = float(sum(h - h_s for h in headways[:FIRST_SATURATED_POSITION - 1]))
    return DischargeMeasure(
        lane_greens=len(per_green), lane_greens_skipped=skipped, headways_s=headways,
        saturation_headway_s=h_s, saturation_flow_veh_h=3600.0 / h_s, startup_lost_s=l1,
        yellow_used_s=float(np.mean(in_yellow)) * h_s, yellow_s=yellow)


@dataclass(frozen=True)
class DischargeRun:
    """One measurement run: the plan, the demand and the seeds (s, veh/h)."""

    through_green_s: float = DEFAULT_THROUGH_GREEN_S
    other_green_s: float = DEFAULT_OTHER_GREEN_S
    demand_veh_h: float = DEFAULT_DEMAND_VEH_H
    duration_s: float = DEFAULT_DURATION_S
    warmup_s: float = DEFAULT_WARMUP_S
    seed: int = 1

    def greens_s(self) -> list[float]:
        """The 5 greens: the through phase's, and ``other_green_s`` for the others."""
        return [self.through_green_s if j + 1 == THROUGH_PHASE else self.other_green_s
                for j in range(5)]


def measure_discharge(run: DischargeRun, settings: SimulationSettings | None = None
                      ) -> DischargeMeasure:
    """Run the calibration intersection with only east-west through demand, oversaturated,
    and measure its through lanes' discharge over the greens that start in
    ``[warmup_s, duration_s)``. ``settings``: the shipped ones by default (teleports off,
    as in the calibration)."""
    values = (run.through_green_s, run.other_green_s, run.demand_veh_h, run.warmup_s,
              run.duration_s)
    if not all(math.isfinite(v) for v in values):
        raise DischargeInputError('greens, demand, warm-up and duration must be finite '
                                  'numbers')
    if run.through_green_s <= 0 or run.other_green_s < 0 or run.demand_veh_h <= 0:
        raise DischargeInputError('greens and demand must be positive')
    if not 0 <= run.warmup_s < run.duration_s:
        raise DischargeInputError('need 0 <= warm-up < duration')
    settings = settings if settings is not None else load_scenarios().settings
    settings = dataclasses.replace(settings, time_to_teleport_s=TIME_TO_TELEPORT_S)
    net = load_network(NETWORK)
    flows = {d: {m: (run.demand_veh_h if d in MEASURED_APPROACHES and m == 't' else 0.0)
                 for m in ('l', 't', 'r')} for d in ('E', 'S', 'W', 'N')}
    drawn = DrawnDemand(freeway_input_veh_h=0.0, offramp_mean_veh_h=(), terminals={},
                        intersections={INTERSECTION: flows})
    routes = [r for r in build_routes(net.layout, net.spec, drawn) if r.rate_veh_h > 0]
    departures = draw_departures([r.rate_veh_h for r in routes], run.duration_s,
                                 np.random.default_rng(run.seed))
    greens = run.greens_s()
    cycle = sum(greens) + settings.lost_time_s
    run_dir = Path(tempfile.mkdtemp(prefix='discharge-run-'))
    try:
        routes_file = run_dir / 'vehicles.rou.xml'
        write_vehicles(routes_file, routes, departures, settings.vehicle.vtype_xml())
        log = run_dir / 'stop_line.xml'
        sim = Simulation(net, settings, routes_file, seed=run.seed, run_dir=run_dir,
                         track='none', stop_line_log=log)
        with sim:
            sim.set_signal_plan(INTERSECTION, cycle, greens)
            inter = net.layout.intersections[INTERSECTION - 1]
            phases = labelled_signal_phases(inter.links, greens, settings.yellow_s,
                                            settings.all_red_s)
            sim.advance(run.duration_s + cycle)
        crossings = read_stop_line_crossings(log)
    finally:
        shutil.rmtree(run_dir, ignore_errors=True)
    through_lanes = {key: times for key, times in crossings.items()
                     if key[1] in MEASURED_APPROACHES}
    return discharge_measure(through_lanes,
                             phase_greens(phases, THROUGH_PHASE, run.warmup_s, run.duration_s))


def format_measure(m: DischargeMeasure, label: str = '') -> str:
    """The measure as the lines ``measure_discharge`` prints."""
    lines = [f'{label}lane-greens counted: {m.lane_greens} (skipped, queue ran out: '
             f'{m.lane_greens_skipped})',
             'mean headway by queue position (s): '
             + ', '.join(f'{h:.2f}' for h in m.headways_s[:10])
             + (' ...' if len(m.headways_s) > 10 else ''),
             f'saturation headway h_s = {m.saturation_headway_s:.3f} s '
             f'({m.saturation_flow_veh_h:.0f} veh/h/lane)',
             f'start-up lost time l1 = {m.startup_lost_s:.2f} s',
             f'yellow used = {m.yellow_used_s:.2f} s of {m.yellow_s:.1f} s '
             f'(clearance lost l2 = {m.clearance_lost_s:.2f} s)',
             f'effective - displayed green = {m.effective_green_extra_s:+.2f} s '
             f'(the calibration\'s left x takes {EFFECTIVE_GREEN_EXTRA_S:+.1f} s)']
    return '\n'.join(lines)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='measure_discharge', allow_abbrev=False,   # --scenario is not --scenarios-file
        description='Saturation headway, start-up lost time and the yellow used of the '
                    'calibration intersection\'s through lanes, measured in SUMO as the HCM '
                    'measures them (docs/SIGNALS.md, "Queue discharge").')
    p.add_argument('--seeds', type=int, nargs='+', default=[1], help='SUMO and arrival seeds')
    p.add_argument('--through-green', type=float, default=DEFAULT_THROUGH_GREEN_S,
                   help='green of the east-west through phase, s')
    p.add_argument('--other-green', type=float, default=DEFAULT_OTHER_GREEN_S,
                   help='green of each other phase, s')
    p.add_argument('--demand', type=float, default=DEFAULT_DEMAND_VEH_H,
                   help='through demand of each east-west approach, veh/h')
    p.add_argument('--duration', type=float, default=DEFAULT_DURATION_S,
                   help='end of the measured greens and of the arrivals, s')
    p.add_argument('--warmup', type=float, default=DEFAULT_WARMUP_S,
                   help='start of the measured greens, s')
    p.add_argument('--scenarios-file', type=Path, default=None,
                   help='a scenarios.yaml whose simulation and driver settings to use '
                        'instead of the shipped ones')
    p.add_argument('--json', type=Path, default=None, help='also write the measures here')
    return p


@stops_on_ctrl_c('measure_discharge')
def main(argv: list[str] | None = None) -> int:
    """``measure_discharge``: measure each seed, print the measures."""
    parser = _parser()
    args = parser.parse_args(argv)
    for seed in args.seeds:   # named now, not by the run's own check
        if seed_problem(seed):
            parser.error(f'--seeds {seed_problem(seed)}')
    try:
        if args.json is not None:   # its place first, so that nothing is run for nothing
            check_output_file(args.json, f'--json {args.json}', JSON_FILE)
        settings = load_scenarios(args.scenarios_file).settings \
            if args.scenarios_file is not None else load_scenarios().settings
        out = {}
        lost = []
        for seed in args.seeds:
            run = DischargeRun(args.through_green, args.other_green, args.demand,
                               args.duration, args.warmup, seed)
            m = measure_discharge(run, settings)
            print(format_measure(m, f'seed {seed}: '))
            lost.append(cycle_lost_time_s(m, settings.all_red_s))
            out[seed] = {**dataclasses.asdict(m), 'cycle_lost_time_s': lost[-1]}
    except (DischargeInputError, ConfigError, SimulationError, ValueError) as exc:
        error('measure_discharge', str(exc))
        return 2
    mean_lost = float(np.mean(lost))
    print(f'lost time per cycle L = 5 (l1 + l2) + all-red = {mean_lost:.1f} s over the '
          f'seeds (the planner\'s Tl: {settings.lost_time_s:g} s)')
    print('Webster C0 = (1.5 L + 5) / (1 - Y), s: '
          + ', '.join(f'Y {y:g}: {webster_cycle_s(mean_lost, y):.0f}' for y in WEBSTER_Y))
    if args.json is not None:
        try:
            write_text_atomic(args.json, json_text(out))
        except OSError as exc:     # the measures are printed above
            error('measure_discharge', f'--json {args.json}: {exc}')
            return 1
        print(f'wrote {args.json}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
