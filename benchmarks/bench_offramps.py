"""Benchmark: do the off-ramps deliver their demand, and does their queue stay on the ramp?

    .venv/bin/python benchmarks/bench_offramps.py [--scenario moderate --scenario high]
                                                  [--seeds 1 2] [--workers 2]

No freeway control, the shipped signal planner. Over the measurement window [warm-up, end
of demand), per off-ramp: its demand (the vehicles bound for it scheduled to enter in the
window, veh/h), what entered the ramp (its loops, veh/h) and the share, the ramp's mean
queue (m), and the share of control cycles whose mean queue filled 90 % of the ramp (a
queue backing onto the freeway). Then the run's T_t, TTS, w_a and vehicles waiting to enter.
Results: docs/CORRIDOR.md.
"""
from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
import multiprocessing
from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ftc_contracts.control import NoControl  # noqa: E402
from sim_ros.network import load_network  # noqa: E402
from sim_ros.runner import RunSetup, run  # noqa: E402
from sim_ros.scenario import load_scenarios, realise  # noqa: E402

FULL_SHARE = 0.9


def one(job: tuple[str, int]) -> dict:
    scenario, seed = job
    book = load_scenarios()
    plan = realise(book.get(scenario), seed)
    net = load_network(plan.scenario.network)
    result = run(RunSetup(plan, book, net=net), NoControl())
    sc = plan.scenario
    window_h = (sc.duration_s - sc.warmup_s) / 3600.0
    period_h = book.settings.control_period_s / 3600.0
    ramp_m = net.spec.freeway.offramp_m
    ramps = {}
    for sec in net.layout.sections:
        if not sec.offramp:
            continue
        i = sec.index
        demand = sum(1 for p in result.passages if p.offramp == i
                     and sc.warmup_s <= p.scheduled_s < sc.duration_s) / window_h
        cycles = [c[i - 1] for c in result.section_log
                  if sc.warmup_s < c[i - 1].time_s <= sc.duration_s]
        entered = sum(r.offramp_flow_veh_h * period_h for r in cycles) / window_h
        ramps[i] = dict(demand=demand, entered=entered,
                        queue=sum(r.offramp_queue_m for r in cycles) / len(cycles),
                        full=sum(r.offramp_queue_m >= FULL_SHARE * ramp_m for r in cycles)
                        / len(cycles))
    m = result.metrics
    return dict(scenario=scenario, seed=seed, ramps=ramps, tt=m.travel_time_min,
                tts=m.tts_veh_h, wa=m.arterial_queue_m, waiting=result.pending_at_end,
                teleports=m.teleports)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scenario', action='append')
    p.add_argument('--seeds', type=int, nargs='+', default=[1, 2])
    p.add_argument('--workers', type=int, default=2)
    args = p.parse_args(argv)
    jobs = [(s, seed) for s in (args.scenario or ['moderate', 'high']) for seed in args.seeds]
    with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context('spawn')) \
            as pool:
        rows = list(pool.map(one, jobs))
    print('| scenario | seed | off-ramp | demand (veh/h) | entered (veh/h) | share | '
          'mean queue (m) | cycles with a full ramp |')
    print('|---|---:|---:|---:|---:|---:|---:|---:|')
    for r in rows:
        for i, q in r['ramps'].items():
            share = q['entered'] / q['demand'] if q['demand'] else float('nan')
            print(f"| {r['scenario']} | {r['seed']} | {i} | {q['demand']:.0f} | "
                  f"{q['entered']:.0f} | {share:.0%} | {q['queue']:.0f} | {q['full']:.0%} |")
    print()
    print('| scenario | seed | all off-ramps: share | T_t (min) | TTS (veh-h) | w_a (m) | '
          'waiting at the end | teleports |')
    print('|---|---:|---:|---:|---:|---:|---:|---:|')
    for r in rows:
        dem = sum(q['demand'] for q in r['ramps'].values())
        ent = sum(q['entered'] for q in r['ramps'].values())
        print(f"| {r['scenario']} | {r['seed']} | {ent / dem:.0%} | {r['tt']:.2f} | "
              f"{r['tts']:.0f} | {r['wa']:.1f} | {r['waiting']} | {r['teleports']} |")
    return 0


if __name__ == '__main__':
    sys.exit(main())
