"""Benchmark: how much one action moves the agent's reward, against the reward's noise (not a test).

    .venv/bin/python benchmarks/bench_action_effect.py [--seeds 2 3 ...] [--minutes 10 15 20]
                                                       [--by-incident] [--workers 2]

Q-learning ranks the actions of a state by the rewards that follow them. How many visits
that takes depends on two things: how much an action changes the reward (the signal), and
how much the reward varies between visits of the same state-action pair (the noise,
sigma). ``bench_convergence_budget.py`` measured the noise; this script measures the
signal, with common random numbers:

* a branch point is a training episode (``training`` scenario, the plan of ``--seeds``,
  the agent exploring on an empty table as training does) and a control cycle, minute
  ``--minutes`` after the start;
* from it, one branch per compared action (``--actions``, action indices of
  ``ftc_ros.agent.mdp.ACTIONS``; hold, 0, is always one of them), forked off the episode
  at the cycle (``sim_ros.branching``), so with the same traffic and the same exploration
  up to it; that action at the cycle and hold after it (the limit kept, meter off, no
  advice), or with ``--sustain`` its meter and advice kept on;
* the script checks that every branch of a point saw the same states and rewards up to
  the cycle (it stops if they did not: the branches would not be paired);
* D_K(a) = sum over the next K cycles of gamma^j (R_j(a) - R_j(hold)), for each horizon
  of ``--horizons`` (K = 1: the reward of the transition itself).

Both the paper's reward and the reward without its clip at 0
(``agent.reward_clip_at_zero: false``) are computed from the same runs: the clip changes
no action (exploration depends on the visits only). For each it prints, per action, the
mean of D_K over the branch points with its 95 % interval, the standard deviation of D_K,
how many points had D_1 = 0 exactly, and the visits per action that ranking the action
against hold at 95 % would take:

* from independent visits, 2 (1.96 sigma / |mean D_1|)^2, sigma the reward noise between
  visits estimated as ``bench_convergence_budget.py`` does, std(R[t+1] - R[t]) / sqrt(2)
  over the hold branches' cycles;
* from paired visits (the same traffic for both actions), (1.96 sd(D_1) / |mean D_1|)^2.

Both are indicative: they treat the points as visits of one state, and the effect of an
action differs between states.

What the action does to the traffic itself, whatever the reward says: the change of the
network's vehicle-hours over the next K cycles, action - hold, from the vehicles under way
or waiting to enter at the end of each cycle (times 30 s). Results: docs/BENCHMARKS.md.
"""
from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
import dataclasses
import math
import multiprocessing
from pathlib import Path
import sys
from typing import Sequence

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ftc_contracts.control import CONTROL_CYCLE_S as CYCLE_S  # noqa: E402
from ftc_eval.report import mean_ci  # noqa: E402
from ftc_ros.agent.config import load_agent_config  # noqa: E402
from ftc_ros.agent.controller import QLearningController, section_reward  # noqa: E402
from ftc_ros.agent.mdp import ACTIONS, action_index  # noqa: E402
from ftc_ros.agent.qlearning import QAgent, QTable  # noqa: E402
from ftc_ros.training.seeds import exploration_rng  # noqa: E402
from sim_ros.branching import Branches  # noqa: E402
from sim_ros.network import load_network  # noqa: E402
from sim_ros.runner import RunHooks, RunSetup, run  # noqa: E402
from sim_ros.scenario import load_scenarios, realise  # noqa: E402

#: hold; VSL -10 km/h; VSL +10 km/h; ramp red 3 s and 6 s (720 and 400 veh/h); LC advice
#: at the merge
DEFAULT_ACTIONS = (0, 16, 32, 10, 14, 1)
#: plans of the training scenario at 1.2-1.6 x demand (``realise``); 2, 4, 18, 20, 24 and 26
#: have the incident
DEFAULT_SEEDS = (2, 3, 4, 5, 7, 10, 12, 14, 16, 17, 18, 19, 20, 22, 24, 26)


class BranchAgent(QAgent):
    """The training agent up to the ``at``-th decision (0-based), ``action`` there, hold after.

    Before the branch it draws exactly as :class:`QAgent` does, so every branch of one
    seed explores the same way up to it. ``unavailable`` is set when ``action`` was not
    available at the branch (a +10 km/h step at 100 km/h). With ``sustain`` the action's
    meter and advice stay on after the branch (its limit is held, not stepped again)."""

    def __init__(self, table: QTable, rng, at: int, action: int, sustain: bool = False):
        super().__init__(table, rng)
        self.calls, self.unavailable, self.sustain = 0, False, sustain
        self.branch_at(at, action)

    def branch_at(self, at: int, action: int) -> None:
        """Take ``action`` at decision ``at`` (0-based), and hold (or sustain) after it."""
        self.at, self.action = at, action
        act = ACTIONS[action]
        self.after = action_index(0, act.red_s, act.lc_on) if self.sustain else 0

    def act(self, state, available) -> int:
        j, self.calls = self.calls, self.calls + 1
        if j < self.at:
            return super().act(state, available)
        if j == self.at:
            if self.action not in available:
                self.unavailable = True
                return 0
            return self.action
        return self.after if self.after in available else 0


def seed_branches(task: tuple) -> list[dict]:
    """The branches of one seed: (seed, branch times s, actions, horizon s, agent config,
    sustain) -> for each time and action, in that order, the states of the branch's
    transitions and their rewards, with the paper's reward and without its clip at 0 (the
    same runs: the clip changes no action).

    One training episode of the seed runs, exploring as training does; at each branch
    time one branch per action is forked off it (:mod:`sim_ros.branching`), so every
    branch of a point continues the same traffic exactly. A branch takes its action there,
    holds (or sustains) after it, and ends a cycle after ``horizon`` s (the readings that
    give the reward of the last decision in it)."""
    seed, times_s, actions, horizon_s, config_path, sustain = task
    config = load_agent_config(config_path)
    unclipped = dataclasses.replace(config, reward_clip_at_zero=False)
    book = load_scenarios()
    scenario = book.get(config.scenario)
    plan = realise(scenario, seed)
    plan = dataclasses.replace(plan, scenario=dataclasses.replace(
        plan.scenario,
        duration_s=min(plan.scenario.duration_s, max(times_s) + horizon_s + CYCLE_S)))
    agent = BranchAgent(QTable(config.spec(), config.gamma, config.tolerance),
                        exploration_rng(seed), at=sys.maxsize, action=0, sustain=sustain)
    controller = QLearningController(agent, config, learning=True, learn_online=False)
    readings: list = []   # the section's reading of every cycle from the warm-up's end
    in_system: list[int] = []   # vehicles under way or waiting to enter, at those cycles
    stop: dict = {}   # in a branch: where it ends, s

    def result() -> dict:
        at = agent.at
        # decision j is taken on readings[j]; its reward is that of readings[j + 1]
        paper = [section_reward(r, config) for r in readings[1:]]
        if [x for x in paper if x is not None] != [float(t.reward)
                                                   for t in controller.transitions]:
            raise RuntimeError(f'seed {seed}: the rewards from the readings are not the '
                               'agent\'s')
        return dict(seed=seed, at=at, action=agent.action, unavailable=agent.unavailable,
                    demand_factor=plan.demand_factor, incident=plan.incident is not None,
                    states=[tuple(t.state) for t in controller.transitions],
                    density=float(readings[at].density_veh_km), in_system=list(in_system),
                    rewards={'paper': paper,
                             'unclipped': [section_reward(r, unclipped)
                                           for r in readings[1:]]})

    def on_cycle(sim, sections, intersections) -> None:
        t = float(sim.time_s)
        if t + 1e-9 >= scenario.warmup_s:
            readings.append(sections[0])
            in_system.append(vehicles_in_system(sim))
        if branches.in_branch or not any(abs(t - x) < 1e-6 for x in times_s):
            return
        at = len(readings) - 1   # the decision on this cycle's readings
        if agent.calls != at:
            raise RuntimeError(f'seed {seed}: {agent.calls} decisions before the one on '
                               f'readings {at}')
        for a in actions:
            if branches.split():
                agent.branch_at(at, a)
                stop['s'] = t + horizon_s + CYCLE_S
                return

    def on_commands(time_s, sections, commands) -> None:
        if branches.in_branch and time_s + 1e-9 >= stop['s']:
            branches.finish(result())

    with Branches() as branches:
        run(RunSetup(plan, book, net=load_network(scenario.network)), controller,
            RunHooks(on_cycle=on_cycle, on_commands=on_commands))
    return branches.results


def vehicles_in_system(sim) -> int:
    """The vehicles under way (every passage not yet arrived) or waiting to enter."""
    return sum(1 for v in sim.passages if math.isnan(v.arrive_s)) + sim.pending_vehicles()


def discounted(rewards: Sequence[float], start: int, k: int, gamma: float) -> float:
    """sum_{j < k} gamma^j rewards[start + j] (NaN if the run ended before, or a cycle
    had no reward)."""
    if start + k > len(rewards) or any(r is None for r in rewards[start:start + k]):
        return math.nan
    return float(sum(gamma ** j * rewards[start + j] for j in range(k)))


def vehicle_hours_change(counts: Sequence[int], reference: Sequence[int], start: int,
                         k: int) -> float:
    """The network's vehicle-hours over cycles start .. start + k - 1 of ``counts`` less
    those of ``reference`` (vehicles in the system at the end of each 30 s cycle), veh-h;
    NaN if either run ended before."""
    if start + k > min(len(counts), len(reference)):
        return math.nan
    return CYCLE_S / 3600.0 * (sum(counts[start:start + k]) - sum(reference[start:start + k]))


def _sd(values: Sequence[float]) -> float:
    xs = [v for v in values if math.isfinite(v)]
    return float(np.std(xs, ddof=1)) if len(xs) > 1 else math.nan


def report(points: dict, actions: Sequence[int], horizons: Sequence[int], gamma: float,
           variant: str, title: str = 'all branch points') -> None:
    """Print the table of one reward variant ('paper' or 'unclipped') over ``points``."""
    # the reward noise between visits, estimated as bench_convergence_budget.py does: the
    # cycle-to-cycle differences of the hold branches (exploring up to the branch)
    steps = [d for by in points.values() for d in np.diff(
        [x for x in by[0]['rewards'][variant] if x is not None])]
    sigma = float(np.std(steps) / math.sqrt(2.0))
    diffs = {a: {k: [] for k in horizons} for a in actions[1:]}
    for (seed, at), by_action in points.items():
        hold = by_action[0]['rewards'][variant]
        for a in actions[1:]:
            r = by_action[a]
            if r['unavailable']:
                continue
            for k in horizons:
                diffs[a][k].append(discounted(r['rewards'][variant], at, k, gamma)
                                   - discounted(hold, at, k, gamma))
    print(f'\n{variant} reward, {title}: noise between visits sigma = {sigma:.3f} (from '
          f'{len(steps)} cycle-to-cycle differences of the hold branches)')
    head = ' | '.join(f'D_{k}: mean ± 95 % | sd(D_{k})' for k in horizons)
    print(f'\n| action | points | {head} | D_{horizons[0]} = 0 | visits, independent | '
          'visits, paired |')
    print('|---|---:|' + '---:|---:|' * len(horizons) + '---:|---:|---:|')
    for a in actions[1:]:
        label = _label(a)
        cells = []
        for k in horizons:
            m, h, _ = mean_ci(diffs[a][k])
            cells.append(f'{m:+.4f} ± {h:.4f} | {_sd(diffs[a][k]):.4f}')
        d1 = [d for d in diffs[a][horizons[0]] if math.isfinite(d)]
        m1 = float(np.mean(d1)) if d1 else math.nan
        zero = sum(1 for d in d1 if d == 0.0)
        indep = 2 * (1.96 * sigma / abs(m1)) ** 2 if m1 else math.inf
        paired = (1.96 * _sd(d1) / abs(m1)) ** 2 if m1 else math.inf
        print(f'| {label} | {len(d1)} | {" | ".join(cells)} | {zero} | {indep:,.0f} | '
              f'{paired:,.0f} |')


def report_network(points: dict, actions: Sequence[int], horizons: Sequence[int],
                   title: str = 'all branch points') -> None:
    """Print the change of the network's vehicle-hours over the next K cycles, per action."""
    print(f'\nthe network\'s vehicle-hours over the next K cycles, action - hold (veh-h), '
          f'{title}:')
    print('\n| action | points | ' + ' | '.join(f'K = {k}: mean ± 95 %' for k in horizons)
          + ' |')
    print('|---|---:|' + '---:|' * len(horizons))
    for a in actions[1:]:
        cells, n = [], 0
        for k in horizons:
            d = [vehicle_hours_change(by[a]['in_system'], by[0]['in_system'], at + 1, k)
                 for (_, at), by in points.items()
                 if not by[a]['unavailable'] and len(by[0]['in_system']) > at + k]
            m, h, n = mean_ci(d)
            cells.append(f'{m:+.2f} ± {h:.2f}')
        print(f'| {_label(a)} | {n} | ' + ' | '.join(cells) + ' |')


def _label(a: int) -> str:
    act = ACTIONS[a]
    return (f'{a}: VSL {act.vsl_change_kmh:+d}, red {act.red_s:g} s, '
            f'LC {"on" if act.lc_on else "off"}')


def branch_times(parser: argparse.ArgumentParser, minutes: Sequence[float],
                 warmup_s: float) -> list[float]:
    """The branch times of ``--minutes``, s; a parser error for one that is not a control
    cycle after the warm-up."""
    for m in minutes:
        j = (60.0 * m - warmup_s) / CYCLE_S
        if j < 0 or abs(j - round(j)) > 1e-9:
            parser.error(f'--minutes {m:g}: not a control cycle after the warm-up (every '
                         f'{CYCLE_S:g} s from {warmup_s / 60.0:g} min)')
    return [60.0 * m for m in minutes]


def main(argv: Sequence[str] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--seeds', type=int, nargs='+', default=list(DEFAULT_SEEDS),
                   help='plans of the training scenario (demand level and incident drawn '
                   'from each; the defaults: 1.2-1.6 x demand, 6 of them with the incident)')
    p.add_argument('--minutes', type=float, nargs='+', default=[10.0, 15.0, 20.0],
                   help='branch cycles, minutes from the start (the warm-up ends at 5)')
    p.add_argument('--actions', type=int, nargs='+', default=list(DEFAULT_ACTIONS),
                   help='action indices compared with hold (0)')
    p.add_argument('--horizons', type=int, nargs='+', default=[1, 4, 10],
                   help='cycles K of the discounted reward difference D_K')
    p.add_argument('--config', default=None,
                   help='agent config (default config/agent.yaml)')
    p.add_argument('--sustain', action='store_true',
                   help="after the branch keep the action's meter and advice on (its limit "
                   'held), instead of hold')
    p.add_argument('--by-incident', action='store_true',
                   help='also a table for the points with and without the incident')
    p.add_argument('--workers', type=int, default=2)
    args = p.parse_args(argv)
    config = load_agent_config(args.config)
    book = load_scenarios()
    scenario = book.get(config.scenario)
    load_network(scenario.network)   # build once, before the workers
    actions = [0] + [a for a in args.actions if a != 0]
    times_s = branch_times(p, args.minutes, scenario.warmup_s)
    ctx = multiprocessing.get_context('fork')
    with ProcessPoolExecutor(args.workers, mp_context=ctx) as pool:
        results = [r for rs in pool.map(seed_branches, [
            (seed, times_s, actions, max(args.horizons) * CYCLE_S, args.config, args.sustain)
            for seed in args.seeds]) for r in rs]
    points: dict[tuple[int, int], dict[int, dict]] = {}
    for r in results:
        points.setdefault((r['seed'], r['at']), {})[r['action']] = r
    for (seed, at), by_action in points.items():
        hold = by_action[0]
        for a, r in by_action.items():
            if r['states'][:at + 1] != hold['states'][:at + 1] \
                    or r['rewards']['paper'][:at] != hold['rewards']['paper'][:at]:
                raise SystemExit(f'seed {seed}, decision {at}: action {a} did not see the '
                                 'same traffic before the branch; the runs are not paired')
    after = "the action's meter and advice kept on" if args.sustain else 'hold'
    print(f'{len(points)} branch points ({len(args.seeds)} seeds x minutes '
          f'{", ".join(f"{m:g}" for m in args.minutes)}), {len(results)} branches, every '
          f'branch of a point the same up to it; gamma = {config.gamma}; after the branch: '
          f'{after}')
    print('\n| seed | decision | demand | incident | density at the branch (veh/km) | '
          'R after hold | R after hold, unclipped |')
    print('|---:|---:|---:|---|---:|---:|---:|')
    for (seed, at), by_action in sorted(points.items()):
        h = by_action[0]
        print(f'| {seed} | {at} | {h["demand_factor"]} | {"yes" if h["incident"] else "no"} | '
              f'{h["density"]:.0f} | {h["rewards"]["paper"][at]:.3f} | '
              f'{h["rewards"]["unclipped"][at]:.3f} |')
    groups = [('all branch points', points)]
    if args.by_incident:
        groups += [(f'the points {label}', {key: by for key, by in points.items()
                                            if by[0]['incident'] == flag})
                   for label, flag in (('with the incident', True),
                                       ('without an incident', False))]
    for variant in ('paper', 'unclipped'):
        for title, group in groups:
            if group:
                report(group, actions, args.horizons, config.gamma, variant, title)
    for title, group in groups:
        if group:
            report_network(group, actions, args.horizons, title)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
