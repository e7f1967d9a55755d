"""Sample the fundamental diagram of a freeway section and read off its critical point.

The feedback baselines (:mod:`ftc_ros.baselines.feedback`) need the density per lane at
which a section carries its capacity, and ALINEA the occupancy of the detectors just
downstream of the on-ramp merge at that moment.  :func:`sample` runs a test bed (``merge``
or ``incident``) on the single-section network through the simulator seam, one point a
minute (:class:`FdSeries`); :func:`critical_point` takes the mean density, and
:func:`critical_occupancy` the mean merge occupancy, of the merge bed's best 5-minute flow
window; :func:`binned`, :func:`binned_occupancy` and :func:`plot` summarise.  Units: density
veh/km/lane, flow veh/h/lane, occupancy %.  See docs/BASELINES.md ("The critical density").

    measure_fd --seeds 1 [--png docs/figures/fundamental_diagram.png] [--json fd.json]
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import dataclasses
from dataclasses import dataclass
import math
from pathlib import Path
import sys

from ftc_contracts.config import ConfigError
from ftc_contracts.console import error
from ftc_contracts.files import (FIGURE_FILE, JSON_FILE, check_output_file, json_text,
                                 write_text_atomic)
from ftc_contracts.processes import stops_on_ctrl_c

from .capacity import (BED_NETWORK, add_network_arguments, bed_rate_scale, bed_spec,
                       check_runs, ramp_bed_cycles)
from .network import load_network
from .scenario import load_scenarios

#: bed -> (start veh/h, max veh/h, on-ramp veh/h, incident)
BEDS = {'merge': (3000.0, 11000.0, 1500.0, False),
        'incident': (3000.0, 9000.0, 0.0, True)}
#: Minutes for the first vehicles to cross the section; not used.
FILL_MIN = 3
#: Window of the capacity / critical-density estimate, min.
WINDOW_MIN = 5


@dataclass(frozen=True)
class FdSeries:
    """Per-minute points of one bed and seed.

    ``flow_veh_h_lane`` is the section's flow (the mean of the flows into and out of it);
    ``outflow_veh_h_lane`` the mainline flow at its end, which is the flow past the merge
    detectors (no ramp lies between them); ``merge_occupancy_pct`` those detectors'
    occupancy over the minute (``SectionReading.merge_occupancy_pct``, 0 without an
    on-ramp).
    """

    bed: str
    seed: int
    lanes: int
    density_veh_km_lane: list[float]
    flow_veh_h_lane: list[float]
    merge_occupancy_pct: list[float]
    outflow_veh_h_lane: list[float]


def sample(bed: str, seed: int, *, duration_s: float = 2400.0,
           ramp_veh_h_per_min: float = 250.0, network: str = BED_NETWORK,
           networks_file: Path | None = None,
           scenarios_file: Path | None = None) -> FdSeries:
    """Run bed ``bed`` with ``seed`` for ``duration_s`` s on ``network`` (of
    ``networks_file``; default the shipped single section), with the driver model of
    ``scenarios_file`` (default the shipped one); its per-minute FD points."""
    start, top, onramp, incident = BEDS[bed]
    spec = bed_spec(network, networks_file, incident=incident)
    scale = bed_rate_scale(spec)
    net = load_network(network, path=networks_file)
    book = load_scenarios(scenarios_file)
    settings = dataclasses.replace(book.settings, control_period_s=60.0)
    density, flow, occupancy, outflow = [], [], [], []
    for sim, r in ramp_bed_cycles(settings, seed, duration_s, start_veh_h=start * scale,
                                  max_veh_h=top * scale, onramp_veh_h=onramp,
                                  incident=incident, ramp_veh_h_per_min=ramp_veh_h_per_min,
                                  net=net):
        lanes = sim.layout.sections[0].lanes
        q_in = r.inflow_veh_h + r.onramp_flow_veh_h
        q_out = r.outflow_veh_h + r.offramp_flow_veh_h
        density.append(r.density_veh_km / lanes)
        flow.append(0.5 * (q_in + q_out) / lanes)
        occupancy.append(r.merge_occupancy_pct)
        outflow.append(r.outflow_veh_h / lanes)
    return FdSeries(bed, seed, lanes, density[FILL_MIN:], flow[FILL_MIN:],
                    occupancy[FILL_MIN:], outflow[FILL_MIN:])


def best_window(series: FdSeries, window: int = WINDOW_MIN) -> int:
    """Index of the first minute of the ``window`` consecutive minutes of highest flow."""
    n = len(series.flow_veh_h_lane)
    if n < window:
        raise ValueError(f'{series.bed} seed {series.seed}: {n} points, need {window}')
    return max(range(n - window + 1),
               key=lambda a: sum(series.flow_veh_h_lane[a:a + window]))


def critical_point(series: FdSeries, window: int = WINDOW_MIN) -> tuple[float, float]:
    """(critical density veh/km/lane, capacity veh/h/lane): the best ``window``-min flow."""
    best = best_window(series, window)
    k = sum(series.density_veh_km_lane[best:best + window]) / window
    q = sum(series.flow_veh_h_lane[best:best + window]) / window
    return k, q


#: A bed broke down when the flow of the minutes after its best window is this much below
#: the window's (the capacity drop of a queue at the merge; at least a window of them).
BREAKDOWN_DROP = 0.05


def broke_down(series: FdSeries, window: int = WINDOW_MIN) -> bool:
    """Whether the bed passed its capacity: ``window`` minutes or more followed its best
    flow, at a mean flow :data:`BREAKDOWN_DROP` below it.  A bed that did not (a run too
    short for its demand ramp to reach capacity) gives a point of its free-flow branch,
    not the critical one."""
    best = best_window(series, window)
    after = series.flow_veh_h_lane[best + window:]
    q = sum(series.flow_veh_h_lane[best:best + window]) / window
    return len(after) >= window and sum(after) / len(after) <= (1 - BREAKDOWN_DROP) * q


def critical_occupancy(series: FdSeries, window: int = WINDOW_MIN) -> float:
    """Critical occupancy, %: the mean merge-detector occupancy over the window of
    :func:`critical_point` (the same best ``window``-min flow)."""
    best = best_window(series, window)
    return sum(series.merge_occupancy_pct[best:best + window]) / window


def binned(series: Sequence[FdSeries], width_veh_km: float = 2.0
           ) -> list[tuple[float, float, int]]:
    """(bin centre veh/km/lane, mean flow veh/h/lane, points) over all series, in bins
    ``width_veh_km`` veh/km/lane wide."""
    bins: dict[int, list[float]] = {}
    for s in series:
        for k, q in zip(s.density_veh_km_lane, s.flow_veh_h_lane):
            bins.setdefault(int(math.floor(k / width_veh_km)), []).append(q)
    return [((b + 0.5) * width_veh_km, sum(v) / len(v), len(v)) for b, v in sorted(bins.items())]


def binned_occupancy(series: Sequence[FdSeries], width_pct: float = 2.0
                     ) -> list[tuple[float, float, int]]:
    """(bin centre %, mean flow past the merge detectors veh/h/lane, points) over all
    series: the occupancy-vs-flow relation of ALINEA's detectors."""
    bins: dict[int, list[float]] = {}
    for s in series:
        for o, q in zip(s.merge_occupancy_pct, s.outflow_veh_h_lane):
            bins.setdefault(int(math.floor(o / width_pct)), []).append(q)
    return [((b + 0.5) * width_pct, sum(v) / len(v), len(v)) for b, v in sorted(bins.items())]


def plot(series: Sequence[FdSeries], critical: Sequence[tuple[float, float]], path: Path,
         network: str = BED_NETWORK):
    """Scatter of the points, the critical density marked; PNG at ``path``."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for s in series:
        ax.scatter(s.density_veh_km_lane, s.flow_veh_h_lane, s=10,
                   label=f'{s.bed} bed, seed {s.seed}')
    for k, q in critical:
        ax.axvline(k, color='k', lw=0.8, ls='--')
    if critical:
        k = sum(c[0] for c in critical) / len(critical)
        ax.set_title(f'Section fundamental diagram ({network}, SUMO); '
                     f'k_c = {k:.1f} veh/km/lane')
    ax.set_xlabel('section density per lane (veh/km/lane)')
    ax.set_ylabel('section flow per lane (veh/h/lane)')
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


@stops_on_ctrl_c('measure_fd')
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog='measure_fd', description=__doc__.splitlines()[0],
                                allow_abbrev=False)   # --scenario is not --scenarios-file
    p.add_argument('--seeds', type=int, nargs='+', default=[1])
    p.add_argument('--bed', nargs='+', choices=sorted(BEDS), default=['merge', 'incident'])
    p.add_argument('--duration', type=float, default=2400.0, help='s per run')
    p.add_argument('--png', type=Path, help='write the scatter plot here')
    p.add_argument('--json', type=Path, help='write the per-minute points here')
    add_network_arguments(p)
    args = p.parse_args(argv)
    # the first FILL_MIN minutes fill the bed; the best WINDOW_MIN-min flow needs as many more
    check_runs(p, args.seeds, args.duration, min_duration_s=60.0 * (FILL_MIN + WINDOW_MIN))
    try:
        for option, path, kind in (('--json', args.json, JSON_FILE),
                                   ('--png', args.png, FIGURE_FILE)):
            if path is not None:   # before the runs, so that none is lost to a missing folder
                check_output_file(path, f'{option} {path}', kind)
        bed_spec(args.network, args.networks_file, incident='incident' in args.bed)
        load_scenarios(args.scenarios_file)
    except ConfigError as exc:
        p.error(str(exc))
    series = [sample(b, s, duration_s=args.duration, network=args.network,
                     networks_file=args.networks_file, scenarios_file=args.scenarios_file)
              for b in args.bed for s in args.seeds]
    merge = [s for s in series if s.bed == 'merge']
    crit = [critical_point(s) for s in merge]
    occ = [critical_occupancy(s) for s in merge]
    cmd = 'measure_fd ' + ' '.join(argv if argv is not None else sys.argv[1:])
    print(f'Command: `{cmd.strip()}`\n')
    print('| density bin (veh/km/lane) | mean flow (veh/h/lane) | minutes |')
    print('|---:|---:|---:|')
    for centre, q, n in binned(series):
        print(f'| {centre:.0f} | {q:.0f} | {n} |')
    print()
    free = [s.seed for s in merge if not broke_down(s)]
    for s, (k, q) in zip(merge, crit):
        print(f'merge seed {s.seed}: critical density {k:.1f} veh/km/lane at '
              f'{q:.0f} veh/h/lane (best {WINDOW_MIN}-min flow, {s.lanes} lanes)'
              + (' NOT MEASURED: no breakdown' if s.seed in free else ''))
    if crit:
        k = sum(c[0] for c in crit) / len(crit)
        print(f'critical density (mean over {len(crit)} seeds): {k:.1f} veh/km/lane')
    if merge:
        print()
        print('| merge occupancy bin (%) | mean flow past the merge detectors (veh/h/lane) '
              '| minutes |')
        print('|---:|---:|---:|')
        for centre, q, n in binned_occupancy(merge):
            print(f'| {centre:.0f} | {q:.0f} | {n} |')
        print()
        for s, o in zip(merge, occ):
            print(f'merge seed {s.seed}: critical occupancy {o:.1f} % (merge detectors, '
                  f'same best {WINDOW_MIN}-min flow)'
                  + (' NOT MEASURED: no breakdown' if s.seed in free else ''))
        print(f'critical occupancy (mean over {len(occ)} seeds): '
              f'{sum(occ) / len(occ):.1f} %')
    if args.png:
        plot(series, crit, args.png, args.network)
    if args.json:
        write_text_atomic(args.json, json_text([dataclasses.asdict(s) for s in series]))
    if free:
        error('measure_fd',
              f'the merge bed did not break down on seed(s) '
              f'{", ".join(map(str, free))} (the flow did not fall {BREAKDOWN_DROP:.0%} '
              f'below its best {WINDOW_MIN} minutes for {WINDOW_MIN} minutes after them): '
              f'the critical density and occupancy above are points of the free-flow '
              f'branch; give a longer --duration (default 2400 s)')
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
