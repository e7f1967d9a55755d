"""Profile: where the seam's run of one scenario spends its time (cProfile).

The same run as ``bench_seam.py``'s seam run (no control, the network's fixed signal plans,
no drivers' queue memory), under ``cProfile``.  It prints the share of SUMO's own stepping
(``simulation_step``, which includes the subscriptions' evaluation inside SUMO), of reading
the subscriptions back, and of the seam's Python work, then the top functions by own time.
Shares under a profiler, not timings: the profiler slows the Python side a little.

    .venv/bin/python benchmarks/profile_seam.py [--scenario high_incident] [--seed 1] [--top 15]
"""
from __future__ import annotations

import argparse
import cProfile
import pstats

from bench_seam import comparison_books      # this folder, on sys.path as the script's
from ftc_contracts.control import NoControl
from sim_ros.network import load_network
from sim_ros.runner import RunSetup, run
from sim_ros.scenario import realise


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scenario', default='high_incident')
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--top', type=int, default=15, help='functions listed by own time')
    args = p.parse_args(argv)
    _, book = comparison_books()
    sc = book.get(args.scenario)
    plan = realise(sc, args.seed)
    net = load_network(sc.network)
    profiler = cProfile.Profile()
    profiler.enable()
    result = run(RunSetup(plan, book, net=net), NoControl())
    profiler.disable()
    stats = pstats.Stats(profiler)
    total = stats.total_tt
    own = {f[2]: v[2] for f, v in stats.stats.items()}     # function name -> own time, s
    step = own.get('<built-in method libsumo._libsumo.simulation_step>', 0.0)
    reads = own.get('<built-in method libsumo._libsumo.vehicle_getAllSubscriptionResults>',
                    0.0)
    print(f'{args.scenario}, seed {args.seed}: {result.end_s / 60:.1f} simulated min, peak '
          f'{result.peak_vehicles} vehicles, {total:.1f} s under the profiler')
    print('| part | s | share |')
    print('|---|---:|---:|')
    for name, s in (('SUMO stepping (simulation_step)', step),
                    ('reading the subscriptions (getAllSubscriptionResults)', reads),
                    ('the rest (the seam in Python, other libsumo calls)',
                     total - step - reads)):
        print(f'| {name} | {s:.1f} | {100 * s / total:.1f} % |')
    print()
    stats.sort_stats('tottime').print_stats(args.top)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
