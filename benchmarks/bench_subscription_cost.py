"""Benchmark: what the per-vehicle CO2 subscription costs the seam.

Runs 20 minutes of ``moderate_incident`` (seed 1, no control) twice through the seam: as
shipped, and with ``vehicle.subscribe`` patched out (so E is not computed). The difference
is the subscription's share of the seam's cost.

    .venv/bin/python benchmarks/bench_subscription_cost.py
"""
import argparse
import dataclasses
import time

from ftc_contracts.control import NoControl
from sim_ros.runner import RunSetup, run
from sim_ros.scenario import load_scenarios, realise
from sim_ros.sumo_seam.trips import TripRecorder


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--minutes', type=float, default=20.0, help='simulated minutes (default 20)')
    args = p.parse_args(argv)
    book = load_scenarios()
    scenario = book.get('moderate_incident')
    if args.minutes * 60.0 <= scenario.warmup_s:
        p.error(f'--minutes must exceed the warm-up ({scenario.warmup_s / 60:g} min), '
                f'got {args.minutes:g}')
    plan = realise(dataclasses.replace(scenario, duration_s=args.minutes * 60.0), args.seed)
    t0 = time.perf_counter()
    run(RunSetup(plan, book), NoControl())
    with_subs = time.perf_counter() - t0
    original = TripRecorder._track_trips

    def without_subscriptions(self, ls, now):
        real = ls.vehicle.subscribe
        ls.vehicle.subscribe = lambda *args: None
        try:
            original(self, ls, now)
        finally:
            ls.vehicle.subscribe = real

    TripRecorder._track_trips = without_subscriptions
    t0 = time.perf_counter()
    run(RunSetup(plan, book), NoControl())
    without = time.perf_counter() - t0
    TripRecorder._track_trips = original
    print(f'{args.minutes:g} min moderate_incident, seed {args.seed}: {with_subs:.1f} s with '
          f'the CO2 subscriptions, '
          f'{without:.1f} s without ({with_subs / without:.2f}x)')


if __name__ == '__main__':
    main()
