"""Benchmark (not a test): the Ray backend's overhead against local worker processes.

Runs the same evaluation grid through ``ftc_eval.harness.evaluate`` on both backends, side
by side in one call, each time into a fresh, empty cache (so every run really runs): on
``--workers`` local processes and as Ray tasks on a local Ray instance of as many CPUs
(started and shut down by the pass, so its wall time includes Ray's start), local first.
With ``--rounds N`` it makes N passes on each, the order alternating.  Prints every pass's
wall time, the ratio of the summed times (target: Ray at most 1.05x the local wall time),
the per-round ratios of the wall time and of the time in the runs as 95 % t intervals, and
whether the records are the same.  With ``--idle-s S`` it also measures the CPU that
an idle local Ray instance takes (the machine's busy cores over S s, from /proc/stat,
without and with Ray started).  With ``--episodes N`` it also trains N episodes on both
backends and prints the training episodes per core-hour.

    .venv/bin/python benchmarks/bench_backends.py                     # 8 corridor runs
    .venv/bin/python benchmarks/bench_backends.py --rounds 2          # twice each, alternating
    .venv/bin/python benchmarks/bench_backends.py --scenario smoke --controller none \
        --seeds 1-4 --duration 600 --warmup 120                      # 4 short runs
    .venv/bin/python benchmarks/bench_backends.py --episodes 4        # and training
    .venv/bin/python benchmarks/bench_backends.py --scenario smoke --controller none \
        --seeds 1 --duration 120 --warmup 60 --idle-s 60             # an idle Ray's CPU

The default grid is 2 scenarios x 2 controllers x 2 seeds = 8 runs of 20 simulated minutes.
The cores must be free for the figures to mean anything.
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import shutil
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from eval_grid import add_grid_arguments, grid_specs, run_times_s  # noqa: E402
from ftc_eval.harness import evaluate  # noqa: E402
from ftc_ros.agent.config import load_agent_config  # noqa: E402
from ftc_ros.backends import BACKENDS, Backend  # noqa: E402
from ftc_ros.training.coordinated import train  # noqa: E402
from ftc_ros.training.loop import TrainingOptions  # noqa: E402
from wall_split import add_rounds_argument, alternating, ratio_interval  # noqa: E402


def _without_wall_time(records) -> str:
    """The records less their wall times, as canonical JSON: equal texts are equal records
    (a metric of a run with no finished trip is NaN, and NaN == NaN is False)."""
    return json.dumps([{k: v for k, v in r.items() if k != 'wall_s'} for r in records],
                      sort_keys=True)


def _busy_cores(seconds: float) -> float:
    """The machine's busy CPU over the next ``seconds`` (wall s), in cores, from /proc/stat
    (Linux): what every process but the idle loop took while this one sleeps."""
    def jiffies() -> tuple[int, int]:
        with open('/proc/stat') as f:
            fields = [int(x) for x in f.readline().split()[1:]]
        idle = fields[3] + fields[4]          # idle, iowait
        return sum(fields[:8]) - idle, sum(fields[:8])
    busy0, total0 = jiffies()
    time.sleep(seconds)
    busy1, total1 = jiffies()
    return (busy1 - busy0) / (total1 - total0) * (os.cpu_count() or 1)


def idle_ray_load(workers: int, seconds: float) -> tuple[float, float]:
    """(busy cores with nothing running, with a local Ray instance of ``workers`` CPUs
    started and idle), each over ``seconds``: what Ray's own processes take from the runs."""
    from ftc_ros.backends import ray_tasks
    before = _busy_cores(seconds)
    with ray_tasks(Backend('ray'), workers):
        time.sleep(5.0)                       # let the start settle
        with_ray = _busy_cores(seconds)
    return before, with_ray


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_grid_arguments(p)
    p.add_argument('--workers', type=int, default=2, help='processes, or Ray tasks in flight')
    p.add_argument('--episodes', type=int, default=0,
                   help='training episodes per backend (0: no training figure)')
    p.add_argument('--train-seed', type=int, default=1)
    add_rounds_argument(p, 'evaluation passes per backend (local first)')
    p.add_argument('--idle-s', type=float, default=0.0,
                   help='also measure, over this many wall s each, the busy CPU with nothing '
                        'running and with an idle local Ray instance (0: not measured)')
    args = p.parse_args(argv)
    specs = grid_specs(args)
    print(f'{len(specs)} runs, {args.duration:.0f} simulated s each, {args.workers} workers, '
          f'{os.cpu_count()} CPUs; load average before: {os.getloadavg()}')
    walls, records = {name: [] for name in BACKENDS}, {}
    in_runs = {name: [] for name in BACKENDS}
    for r, name in alternating(BACKENDS, args.rounds):
        cache = Path(tempfile.mkdtemp(prefix=f'ftc-bench-backend-{name}-'))
        try:
            t0 = time.perf_counter()
            result = evaluate(specs, workers=args.workers, cache_dir=cache, use_cache=False,
                              backend=Backend(name))
            walls[name].append(time.perf_counter() - t0)
        finally:
            shutil.rmtree(cache, ignore_errors=True)
        records.setdefault(name, set()).add(_without_wall_time(result.records))
        runs_s = sum(run_times_s(result.records))
        in_runs[name].append(runs_s)
        print(f'round {r}, evaluate, {name}: {walls[name][-1]:.1f} s wall, {result.ran} runs '
              f'({runs_s:.1f} s in the runs), {len(result.failed)} failed', flush=True)
    ratio = sum(walls['ray']) / sum(walls['local'])
    per_round = ', '.join(f'{ray / local:.3f}x' for ray, local in zip(walls['ray'],
                                                                        walls['local']))
    same = len(set().union(*records.values())) == 1
    print(f'evaluate, Ray over local, {args.rounds} round(s): {ratio:.3f}x summed '
          f'(target <= 1.05x; per round {per_round}); records the same: {same}')
    print(f'per round, Ray over local: wall {ratio_interval(walls["ray"], walls["local"])}; '
          f'time in the runs {ratio_interval(in_runs["ray"], in_runs["local"])}')
    if args.idle_s > 0:
        before, with_ray = idle_ray_load(args.workers, args.idle_s)
        ray_cores = with_ray - before
        print(f'busy CPU over {args.idle_s:g} s: {before:.3f} cores with nothing running, '
              f'{with_ray:.3f} with a local Ray instance of {args.workers} CPUs idle '
              f'(Ray: {ray_cores:+.3f} cores, {100 * ray_cores / args.workers:+.1f} % '
              f'of {args.workers})')
    if args.episodes > 0:
        config = load_agent_config()
        tables = {}
        for name in BACKENDS:
            t0 = time.perf_counter()
            result = train(config, TrainingOptions(args.episodes, args.train_seed, args.workers,
                                                   backend=Backend(name)))
            wall = time.perf_counter() - t0
            tables[name] = [a.tobytes() for a in result.table.to_arrays()]
            per_core_h = args.episodes / (wall * args.workers / 3600.0)
            print(f'train, {name}: {args.episodes} episodes ({config.scenario}) in '
                  f'{wall:.1f} s wall on {args.workers} workers: '
                  f'{per_core_h:.0f} episodes per core-hour')
        print(f'train: tables the same: {tables["ray"] == tables["local"]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
