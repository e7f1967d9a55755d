"""Benchmark: what the per-vehicle CO2 subscription costs the seam.

Runs ``--minutes`` (default 20) of ``moderate_incident`` (seed 1, no control) through the seam three ways:
as shipped (each mainline trip subscribed to its CO2 and speed), subscribed to the speed
only (the same Python per step, no CO2 computed by SUMO), and with ``vehicle.subscribe``
patched out (so neither E nor the queue-style stops are computed).  The differences split
the subscriptions' share of the seam's cost into SUMO's CO2 and the rest.  With
``--rounds N`` it runs each way N times, the order reversed every other round, and the
figures are those of the summed times (an even N cancels a steady drift of the machine).

    .venv/bin/python benchmarks/bench_subscription_cost.py [--minutes 30] [--rounds 4]
"""
import argparse
import contextlib
import dataclasses
import time

from ftc_contracts.control import NoControl
from sim_ros.runner import RunSetup, run
from sim_ros.scenario import load_scenarios, realise
from sim_ros.sumo_seam.trips import TripRecorder
from wall_split import add_rounds_argument, alternating


#: The passes: what the trips subscribe to per mainline vehicle.
SUBSCRIPTIONS = {
    'co2_speed': 'CO2 and speed (as shipped)',
    'speed': 'speed only (SUMO computes no CO2; the Python per step unchanged)',
    'none': 'nothing (vehicle.subscribe patched out: no E, no queue-style stops)',
}


@contextlib.contextmanager
def subscriptions(kind: str):
    """The trips' subscriptions as ``kind`` of :data:`SUBSCRIPTIONS` has them."""
    if kind == 'co2_speed':
        yield
        return
    original_start, original_track = TripRecorder.start, TripRecorder._track_trips

    def speed_only(self, ls, dt):
        original_start(self, ls, dt)
        # the CO2 slot reads the speed: the same per-step Python, no CO2 computed in SUMO
        self._vars = (ls.constants.VAR_SPEED,) * 2 + self._vars[2:]

    def without_subscriptions(self, ls, now):
        real = ls.vehicle.subscribe
        ls.vehicle.subscribe = lambda *args: None
        try:
            original_track(self, ls, now)
        finally:
            ls.vehicle.subscribe = real

    if kind == 'speed':
        TripRecorder.start = speed_only
    else:
        TripRecorder._track_trips = without_subscriptions
    try:
        yield
    finally:
        TripRecorder.start, TripRecorder._track_trips = original_start, original_track


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--minutes', type=float, default=20.0, help='simulated minutes (default 20)')
    add_rounds_argument(p, 'runs each way (as shipped first)')
    args = p.parse_args(argv)
    book = load_scenarios()
    scenario = book.get('moderate_incident')
    if args.minutes * 60.0 <= scenario.warmup_s:
        p.error(f'--minutes must exceed the warm-up ({scenario.warmup_s / 60:g} min), '
                f'got {args.minutes:g}')
    plan = realise(dataclasses.replace(scenario, duration_s=args.minutes * 60.0), args.seed)
    walls = {kind: [] for kind in SUBSCRIPTIONS}
    for r, kind in alternating(tuple(SUBSCRIPTIONS), args.rounds):
        with subscriptions(kind):
            t0 = time.perf_counter()
            run(RunSetup(plan, book), NoControl())
            walls[kind].append(time.perf_counter() - t0)
        print(f'round {r}: {walls[kind][-1]:.1f} s, subscribed to {SUBSCRIPTIONS[kind]}',
              flush=True)
    total = {kind: sum(w) for kind, w in walls.items()}
    print(f'{args.minutes:g} min moderate_incident, seed {args.seed}, {args.rounds} '
          f'round(s), summed: {total["co2_speed"]:.1f} s with the CO2 subscriptions, '
          f'{total["speed"]:.1f} s with speed only, {total["none"]:.1f} s without '
          f'({total["co2_speed"] / total["none"]:.2f}x; SUMO\'s CO2 '
          f'{total["co2_speed"] - total["speed"]:.1f} s, the rest of the subscriptions '
          f'{total["speed"] - total["none"]:.1f} s)')


if __name__ == '__main__':
    main()
