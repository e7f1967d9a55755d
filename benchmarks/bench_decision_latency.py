"""Benchmark: the agent's decision latency per control cycle vs one cycle of simulation.

One corridor run with the shipped coordinated agent (greedy), timed side by side in one
process: for every control cycle, the wall time of ``controller.act`` (all 6 sections:
observation, discretisation, table look-up, commands) and of the cycle's simulation
(``Episode.step``: 30 s of SUMO, the readings).  Target: the decision takes at most 1 % of
the simulation of one cycle.

    .venv/bin/python benchmarks/bench_decision_latency.py [--scenario moderate] [--seed 1]
"""
from __future__ import annotations

import argparse
import statistics
import time

from ftc_ros.registry import load_coordinated
from sim_ros.runner import Episode, RunSetup, apply_commands, control_layout, signal_control
from sim_ros.scenario import load_scenarios, realise


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scenario', default='moderate')
    p.add_argument('--seed', type=int, default=1)
    args = p.parse_args()
    book = load_scenarios()
    plan = realise(book.get(args.scenario), args.seed)
    controller = load_coordinated()
    decide, simulate = [], []
    setup = RunSetup(plan, book)
    with Episode(setup) as ep:
        signals = signal_control(setup, ep.sim.net.spec)
        signals.start(ep.sim)
        controller.reset(control_layout(ep.sim, plan))
        while not ep.done:
            t0 = time.perf_counter()
            sections, inters = ep.step()
            t1 = time.perf_counter()
            signals.step(ep.sim, sections, inters)
            t2 = time.perf_counter()
            commands = controller.act(ep.sim.time_s, sections, inters, signals.state)
            t3 = time.perf_counter()
            apply_commands(ep.sim, commands)
            simulate.append(t1 - t0)
            if ep.sim.time_s > plan.scenario.warmup_s:   # the agent acts after warm-up
                decide.append(t3 - t2)
    n = len(ep.sim.layout.sections)
    d_ms, s_ms = statistics.mean(decide) * 1e3, statistics.mean(simulate) * 1e3
    print(f'scenario {args.scenario}, seed {args.seed}: {len(simulate)} cycles, '
          f'{len(decide)} with decisions, {n} sections')
    print('| per control cycle | mean (ms) | max (ms) |')
    print('|---|---:|---:|')
    print(f'| decision, all {n} sections | {d_ms:.3f} | {max(decide) * 1e3:.3f} |')
    print(f'| simulation of the cycle | {s_ms:.1f} | {max(simulate) * 1e3:.1f} |')
    print(f'decision / simulation: {d_ms / s_ms:.4%} (target <= 1 %)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
