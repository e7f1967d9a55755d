"""Benchmark: a corridor scenario through the three ROS nodes in lockstep vs in process.

Side by side in one run, with the same scenario, seed and controller (the shipped
coordinated Q-learning agent, greedy):

1. in process: ``sim_ros.runner.run`` (one Python process, no ROS);
2. through ROS: ``ftc_ros.ros.bringup.bring_up`` - the simulator, signal-planner and agent
   nodes as three processes talking over DDS in lockstep (no recorder).

It prints both wall times, their ratio (target <= 1.25) and whether the metrics are
identical (they must be: lockstep is deterministic).  The ROS wall time includes starting
the three processes.

    .venv/bin/python benchmarks/bench_ros_lockstep.py [--scenario moderate] [--seed 1]
"""
from __future__ import annotations

import argparse
import os
import time

from ftc_ros.registry import load_coordinated
from ftc_ros.ros.bringup import bring_up
from sim_ros.runner import run_scenario


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scenario', default='moderate')
    p.add_argument('--seed', type=int, default=1)
    args = p.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    t0 = time.perf_counter()
    local = run_scenario(args.scenario, args.seed, load_coordinated())
    wall_local = time.perf_counter() - t0
    t0 = time.perf_counter()
    ros = bring_up(args.scenario, args.seed)
    wall_ros = time.perf_counter() - t0
    m = local.metrics
    same = (ros['travel_time_min'], ros['stops'], ros['co2_g_veh_km'], ros['trips'],
            ros['onramp_queue_m'], ros['arterial_queue_m']) == \
        (m.travel_time_min, m.stops, m.co2_g_per_veh_km, m.vehicles, m.onramp_queue_m,
         m.arterial_queue_m)
    print(f'scenario {args.scenario}, seed {args.seed}, {local.plan.scenario.duration_s / 60:g}'
          f' simulated min, controller ql_coordinated')
    print('| path | wall (s) | T_t (min) | N_v | fail-safe cycles |')
    print('|---|---:|---:|---:|---:|')
    print(f'| in process | {wall_local:.1f} | {m.travel_time_min:.3f} | {m.vehicles} | - |')
    print(f"| ROS lockstep (3 nodes) | {wall_ros:.1f} | {ros['travel_time_min']:.3f} | "
          f"{ros['trips']:.0f} | {ros['failsafe_cycles']:.0f} |")
    print(f'ratio ROS / in process: {wall_ros / wall_local:.3f} (target <= 1.25); '
          f'metrics identical: {same}')
    print(f"inside the simulator node: {ros['wall_simulating_s']:.1f} s simulating, "
          f"{ros['wall_waiting_s']:.1f} s waiting for plans and commands")
    return 0 if same else 1


if __name__ == '__main__':
    raise SystemExit(main())
