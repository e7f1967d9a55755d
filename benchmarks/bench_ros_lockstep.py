"""Benchmark: a corridor scenario through the three ROS nodes in lockstep vs in process.

Side by side in one run, with the same scenario, seed and controller (the shipped
coordinated Q-learning agent, greedy):

1. in process: ``sim_ros.runner.run`` (one Python process, no ROS);
2. through ROS: ``ftc_ros.ros.bringup.bring_up`` - the simulator, signal-planner and agent
   nodes as three processes talking over DDS in lockstep (no recorder).

It prints both wall times, their ratio (target <= 1.25) and whether the metrics are
identical (they must be: lockstep is deterministic).  The ROS wall time includes starting
the three processes.  With ``--rounds N`` it runs the pair N times, the order alternating
(in process first, then ROS first, ...), so that what the first run of the call pays (a cold
file cache, the first imports) falls on each path in turn; the ratio is then that of the
summed wall times.

    .venv/bin/python benchmarks/bench_ros_lockstep.py [--scenario moderate] [--seed 1] \
        [--rounds 1]
"""
from __future__ import annotations

import argparse
import os
import time

from ftc_ros.registry import load_coordinated
from ftc_ros.ros.bringup import bring_up
from sim_ros.runner import run_scenario
from wall_split import add_rounds_argument, round_order


def _same(ros: dict, m) -> bool:
    """The ROS run's metrics equal the in-process run's."""
    return (ros['travel_time_min'], ros['stops'], ros['co2_g_veh_km'], ros['trips'],
            ros['onramp_queue_m'], ros['arterial_queue_m']) == \
        (m.travel_time_min, m.stops, m.co2_g_per_veh_km, m.vehicles, m.onramp_queue_m,
         m.arterial_queue_m)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scenario', default='moderate')
    p.add_argument('--seed', type=int, default=1)
    add_rounds_argument(p, 'pairs of runs (in process first)')
    args = p.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

    def in_process():
        t0 = time.perf_counter()
        result = run_scenario(args.scenario, args.seed, load_coordinated())
        return result, time.perf_counter() - t0

    def through_ros():
        t0 = time.perf_counter()
        ros = bring_up(args.scenario, args.seed)
        return ros, time.perf_counter() - t0

    walls = {'local': [], 'ros': []}
    same = True
    print(f'scenario {args.scenario}, seed {args.seed}, controller ql_coordinated, '
          f'{args.rounds} round(s)')
    print('| round | first | path | wall (s) | T_t (min) | N_v | fail-safe cycles | '
          'simulating / waiting in the simulator node (s) |')
    print('|---:|---|---|---:|---:|---:|---:|---|')
    for r in range(1, args.rounds + 1):
        order = round_order(('local', 'ros'), r)
        got = {path: in_process() if path == 'local' else through_ros() for path in order}
        (local, wall_local), (ros, wall_ros) = got['local'], got['ros']
        first = 'in process' if order[0] == 'local' else 'ROS'
        walls['local'].append(wall_local)
        walls['ros'].append(wall_ros)
        m = local.metrics
        same = same and _same(ros, m)
        print(f'| {r} | {first} | in process | {wall_local:.1f} | {m.travel_time_min:.3f} | '
              f'{m.vehicles} | - | - |')
        print(f"| {r} | {first} | ROS lockstep (3 nodes) | {wall_ros:.1f} | "
              f"{ros['travel_time_min']:.3f} | {ros['trips']:.0f} | "
              f"{ros['failsafe_cycles']:.0f} | {ros['wall_simulating_s']:.1f} / "
              f"{ros['wall_waiting_s']:.1f} |", flush=True)
    ratio = sum(walls['ros']) / sum(walls['local'])
    print(f'ratio ROS / in process: {ratio:.3f} (target <= 1.25; summed over '
          f'{args.rounds} round(s)); metrics identical: {same}')
    return 0 if same else 1


if __name__ == '__main__':
    raise SystemExit(main())
