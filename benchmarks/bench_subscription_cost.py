"""Benchmark: what the per-vehicle CO2 subscription costs the seam.

Runs 20 minutes of ``moderate_incident`` (seed 1, no control) through the seam as shipped
and with ``vehicle.subscribe`` patched out (so E is not computed). The difference is the
subscription's share of the seam's cost.  With ``--rounds N`` it runs each N times, the
order alternating, and the ratio is that of the summed times.

    .venv/bin/python benchmarks/bench_subscription_cost.py [--rounds 3]
"""
import argparse
import contextlib
import dataclasses
from pathlib import Path
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))

from ftc_contracts.control import NoControl  # noqa: E402
from sim_ros.runner import RunSetup, run  # noqa: E402
from sim_ros.scenario import load_scenarios, realise  # noqa: E402
from sim_ros.sumo_seam.trips import TripRecorder  # noqa: E402
from wall_split import add_rounds_argument, alternating  # noqa: E402


@contextlib.contextmanager
def subscriptions(on: bool):
    """As shipped (``on``), or with the trips' ``vehicle.subscribe`` calls made no-ops."""
    if on:
        yield
        return
    original = TripRecorder._track_trips

    def without_subscriptions(self, ls, now):
        real = ls.vehicle.subscribe
        ls.vehicle.subscribe = lambda *args: None
        try:
            original(self, ls, now)
        finally:
            ls.vehicle.subscribe = real

    TripRecorder._track_trips = without_subscriptions
    try:
        yield
    finally:
        TripRecorder._track_trips = original


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--minutes', type=float, default=20.0, help='simulated minutes (default 20)')
    add_rounds_argument(p, 'runs each way (with the subscriptions first)')
    args = p.parse_args(argv)
    book = load_scenarios()
    scenario = book.get('moderate_incident')
    if args.minutes * 60.0 <= scenario.warmup_s:
        p.error(f'--minutes must exceed the warm-up ({scenario.warmup_s / 60:g} min), '
                f'got {args.minutes:g}')
    plan = realise(dataclasses.replace(scenario, duration_s=args.minutes * 60.0), args.seed)
    walls = {True: [], False: []}
    for r, on in alternating((True, False), args.rounds):
        with subscriptions(on):
            t0 = time.perf_counter()
            run(RunSetup(plan, book), NoControl())
            walls[on].append(time.perf_counter() - t0)
        print(f'round {r}: {walls[on][-1]:.1f} s {"with" if on else "without"} the CO2 '
              f'subscriptions', flush=True)
    with_subs, without = sum(walls[True]), sum(walls[False])
    print(f'{args.minutes:g} min moderate_incident, seed {args.seed}, {args.rounds} '
          f'round(s): {with_subs:.1f} s with the CO2 subscriptions, {without:.1f} s without '
          f'({with_subs / without:.2f}x)')


if __name__ == '__main__':
    main()
