"""Benchmark: what the limits, meters and upstream sign a controller holds earn.

Their gain for the section that holds them, the sections downstream and the network, on
the corridor (not a test).

    .venv/bin/python benchmarks/bench_release.py [--scenario high_incident]
        [--seeds 1 2 ...] [--minutes 15 20] [--release limit|meter|sign] [--cycles 10]
        [--horizons 1 4 10 20] [--controller ql_coordinated] [--together] [--onsets]
        [--to-end] [--workers 2]

The feedback law, and the shipped agent that takes its command over an incident, lower the
limits of the sections upstream of the incident's queue and meter their on-ramps.
Q-learning can learn such a command only if the reward of the section that gives it ranks
it above the release (the top limit, no red). The agent's reward (``section_reward``) is the
section's own, so a command whose gain shows downstream, or in the network, is charged to
its section alone. This script measures, with common random numbers, which reward sees the
gain, and whether there is one:

* a run of ``--controller`` on the ``--scenario`` plan of each seed gives the base (its
  limits, meters and advice as deployed);
* a branch point is a seed and a control cycle, minute ``--minutes``; each section whose
  base command there is held (``--release limit``: a limit below ``--release-kmh``, 100
  km/h, the top of the VSL grid; ``--release meter``: a ramp red above 0 s) gives one
  branch, the same run with that command released (the limit at ``--release-kmh``, the
  red at 0 s) for ``--cycles`` cycles from the point, every other command the
  controller's; with ``--together``, one branch per point that releases all of them at
  once (the law's limits or meters as a whole), its own reward the sum of theirs;
  ``--release sign``: one branch per point where the upstream sign is below
  ``--release-kmh``, the sign at ``--release-kmh`` (its zone's length kept), its own
  reward that of the first section, the one its zone feeds (none upstream);
* ``--onsets``: a branch only where the held command is new (the base did not hold it at
  the cycle before); ``--to-end``: the base and its branches go on to the run's end (the
  demand and the cooldown, until every vehicle of the window is out), and each branch's
  change of the whole run's TTS and T_t is printed;
* a branch is forked off its base run at the point (``sim_ros.branching``), so the two
  share the traffic up to it exactly, with no replay of the run (the script checks the
  readings and stops if they differ);
* D_K = sum over the next K cycles of gamma^j (R_j(base) - R_j(release)), for the
  section's own reward, the sum of the rewards of the sections downstream of it, and of
  those upstream; for the paper's reward and for the one without its clip at 0 (the same
  runs). D_K > 0: the reward ranks the held command above its release.
* the network's vehicle-hours over the next K cycles, base - release, from the vehicles
  under way or waiting to enter at the end of each cycle (times 30 s): < 0, the held
  command saves time.

Results: docs/BENCHMARKS.md, "What the law's commands over the incident earn" and
"What the sign's steps at the merges earn".
"""
from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
import dataclasses
import math
import multiprocessing
from pathlib import Path
import sys
from typing import Callable, Sequence

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench_action_effect import (branch_times, discounted,  # noqa: E402
                                 vehicle_hours_change, vehicles_in_system)
from ftc_contracts.control import CONTROL_CYCLE_S as CYCLE_S, Commands  # noqa: E402
from ftc_eval.report import mean_ci  # noqa: E402
from ftc_ros.agent.config import load_agent_config  # noqa: E402
from ftc_ros.agent.controller import section_reward  # noqa: E402
from ftc_ros.agent.mdp import SPEED_LIMIT_MAX_KMH  # noqa: E402
from ftc_ros.registry import CONTROLLERS  # noqa: E402
from sim_ros.branching import Branches  # noqa: E402
from sim_ros.network import load_network  # noqa: E402
from sim_ros.runner import RunHooks, RunSetup, run  # noqa: E402
from sim_ros.scenario import load_scenarios, realise  # noqa: E402

#: the parts of the network whose rewards a released command may move, as printed
SCOPES = ('own', 'downstream', 'upstream')

#: what a branch releases: the command field it sets (a SectionCommand's, or the upstream
#: sign's in Commands)
FIELDS = {'limit': 'speed_limit_kmh', 'meter': 'ramp_red_s', 'sign': 'upstream_speed_kmh'}

#: the corridor-wide field: the upstream sign's limit, km/h
SIGN = FIELDS['sign']


class Released:
    """A runner controller: ``inner``'s commands, with the command ``field`` of each section
    of ``sections`` set to ``value`` at the cycles answered in [start_s, end_s) (s).

    Args:
        inner: The controller whose commands are kept otherwise.
        sections: Section indices whose commands are set; empty sets none (the base run).
            For the upstream sign, any section sets the sign (they name the sections whose
            rewards count as its own).
        field: 'speed_limit_kmh' (``value`` in km/h), 'ramp_red_s' (s) or
            'upstream_speed_kmh' (the upstream sign's v0, km/h; its L0 is kept).
        value: The command there.
        start_s, end_s: The times of the readings whose answers carry it, s.
        pick: If given, ``sections`` is chosen at the first cycle of the window:
            ``pick(commands)`` of ``inner``'s :class:`Commands` there; empty: nothing is
            set.
    """

    def __init__(self, inner, sections: Sequence[int], field: str, value: float,
                 start_s: float, end_s: float,
                 pick: Callable[[Commands], Sequence[int]] | None = None):
        if field not in FIELDS.values():
            raise ValueError(f'field {field!r} is none of {sorted(FIELDS.values())}')
        self.inner, self.sections = inner, tuple(sections)
        self.field, self.value = field, float(value)
        self.start_s, self.end_s = float(start_s), float(end_s)
        self.pick = pick
        self.name = inner.name

    def reset(self, layout) -> None:
        self.lanes = {c.index: c.lanes for c in layout.sections}   # mainline lanes
        self.inner.reset(layout)

    def act(self, time_s: float, sections, intersections=(), signals=()) -> Commands:
        commands = self.inner.act(time_s, sections, intersections, signals)
        if not self.start_s - 1e-9 <= time_s < self.end_s - 1e-9:
            return commands
        if self.pick is not None:
            self.sections, self.pick = tuple(self.pick(commands)), None
        if self.field == SIGN:
            if not self.sections:
                return commands
            return dataclasses.replace(commands, upstream_speed_kmh=self.value)
        by = dict(commands.sections)
        for i in self.sections:
            if i not in by:
                raise ValueError(f'the controller commanded no section {i} at {time_s:.0f} s')
            by[i] = dataclasses.replace(by[i], **{self.field: self.value})
        return dataclasses.replace(commands, sections=by)


@dataclasses.dataclass(frozen=True)
class Task:
    """One seed's base run and its branches.

    Attributes:
        scenario, seed, controller: The run (a scenario of the corridor, a registered
            controller).
        config: The agent config file (None: ``config/agent.yaml``).
        times_s: The branch points, s (control cycles after the warm-up).
        release: 'limit', 'meter' or 'sign'.
        release_kmh: What a released limit or sign is set to, km/h.
        together: One branch per point that releases every held section at once.
        cycles: Cycles for which a branch keeps its released command.
        horizons: The cycles K of the differences; a branch ends ``max(horizons) + 1``
            cycles after its point (and the runs at the last point's end).
        onsets: Branch only where the held command is new: the base did not hold it at the
            cycle before.
        to_end: The runs and branches go on to the run's end (the demand and the cooldown,
            every vehicle of the window out), and each gives its TTS and T_t.
    """

    scenario: str
    seed: int
    controller: str
    config: str | None
    times_s: tuple[float, ...]
    release: str
    release_kmh: float = SPEED_LIMIT_MAX_KMH
    together: bool = False
    cycles: int = 10
    horizons: tuple[int, ...] = (1, 4, 10, 20)
    onsets: bool = False
    to_end: bool = False


def seed_runs(task: Task) -> tuple[dict, list[dict]]:
    """The base run of one seed and its branches: the base and the releases. Each is, per
    cycle from the warm-up's end, each section's reading (density), commands (limit, red,
    sign) and rewards, and the vehicles in the system; with ``to_end``, also the run's
    TTS (veh-h), T_t (min) and unfinished vehicles.

    A branch is forked off the base at its cycle (:mod:`sim_ros.branching`), so it continues
    the base's traffic exactly; it releases one held section (``together``: all of them)
    for ``cycles`` cycles and ends ``max(horizons) + 1`` cycles after its point (with
    ``to_end``, at the run's end)."""
    release, release_kmh, together, n_cycles, horizons, times_s = (
        task.release, task.release_kmh, task.together, task.cycles, task.horizons,
        task.times_s)
    config = load_agent_config(task.config)
    unclipped = dataclasses.replace(config, reward_clip_at_zero=False)
    critical_veh_km_lane = config.upstream_vsl.critical_density_veh_km_lane
    book = load_scenarios()
    scenario = book.get(task.scenario)
    length_s = math.inf if task.to_end else (max(horizons) + 1) * CYCLE_S
    plan = realise(scenario, task.seed)
    if not task.to_end:
        plan = dataclasses.replace(plan, scenario=dataclasses.replace(
            plan.scenario, duration_s=min(plan.scenario.duration_s, max(times_s) + length_s),
            cooldown_max_s=0))
    field = FIELDS[release]
    value = 0.0 if release == 'meter' else release_kmh
    controller = Released(CONTROLLERS[task.controller](), (), field, value, 0.0, 0.0)
    one = together or release == 'sign'   # one branch per point
    cycles: list[dict] = []
    issued: dict[float, Commands] = {}
    branch: dict = {}   # in a branch: its point and end, s

    def result(ended=None) -> dict:
        for c in cycles:
            c.update(_commanded(issued.get(c['time_s'], Commands())))
        out = dict(seed=task.seed, sections=controller.sections,
                   start_s=branch.get('start_s', 0.0), cycles=cycles)
        if ended is not None:
            m = ended.metrics
            out.update(tts_veh_h=m.tts_veh_h, travel_time_min=m.travel_time_min,
                       unfinished=m.unfinished)
        return out

    def held_in(commands: Commands) -> list[int]:
        c = _commanded(commands)
        return _held(c['limit'], c['red'], c['sign'], release, release_kmh)

    def picker(k: int, time_s: float):
        def pick(commands: Commands) -> tuple[int, ...]:
            held = held_in(commands)
            if task.onsets:
                before = held_in(issued.get(time_s - CYCLE_S, Commands()))
                held = [i for i in held if i not in before]
            return tuple(held) if one else tuple(held[k:k + 1])
        return pick

    def on_cycle(sim, sections, intersections) -> None:
        if sim.time_s + 1e-9 >= scenario.warmup_s:
            cycles.append(dict(
                time_s=float(sim.time_s),
                density={r.index: float(r.density_veh_km) for r in sections},
                paper={r.index: section_reward(r, config) for r in sections},
                unclipped={r.index: section_reward(r, unclipped) for r in sections},
                in_system=vehicles_in_system(sim),
                critical=[r.index for r in sections if r.density_veh_km + 1e-9
                          >= critical_veh_km_lane * controller.lanes[r.index]]))
        t = float(sim.time_s)
        if branches.in_branch or not any(abs(t - x) < 1e-6 for x in times_s):
            return
        for k in range(1 if one else len(sections)):
            if branches.split():
                controller.start_s, controller.end_s = t, t + n_cycles * CYCLE_S
                controller.pick = picker(k, t)
                branch.update(start_s=t, stop_s=t + length_s)
                return

    def on_commands(time_s, sections, commands) -> None:
        issued[float(time_s)] = commands
        if branches.in_branch and not controller.sections:
            branches.finish(None)   # nothing held to release: no branch
        if branches.in_branch and time_s + 1e-9 >= branch['stop_s']:
            branches.finish(result())

    with Branches() as branches:
        ended = run(RunSetup(plan, book, net=load_network(scenario.network)), controller,
                    RunHooks(on_cycle=on_cycle, on_commands=on_commands))
        if branches.in_branch:
            branches.finish(result(ended))   # to_end: the branch ran to the run's end
    return result(ended if task.to_end else None), [r for r in branches.results
                                                     if r is not None]


def _commanded(commands: Commands) -> dict:
    """A cycle's commands as recorded: limit (km/h) and red (s) by section, and the sign's
    limit (km/h; None: none)."""
    return dict(limit={i: x.speed_limit_kmh for i, x in commands.sections.items()},
                red={i: x.ramp_red_s for i, x in commands.sections.items()},
                sign=commands.upstream_speed_kmh)


def scoped(cycle: dict, variant: str, sections: Sequence[int], scope: str,
           order: Sequence[int]):
    """The reward of ``scope`` ('own', 'downstream', 'upstream') of ``sections`` in one
    cycle: the sum over them, or over the sections after the last / before the first of
    them in ``order`` (upstream to downstream); None where there is no such section (no
    section upstream of the first) or one had no reward."""
    first, last = min(order.index(i) for i in sections), max(order.index(i) for i in sections)
    members = {'own': list(sections), 'downstream': list(order[last + 1:]),
               'upstream': list(order[:first])}[scope]
    values = [cycle[variant][i] for i in members]
    if not values or any(v is None for v in values):
        return None
    return float(sum(values))


def point_differences(base: dict, rel: dict, at: int, sections: Sequence[int],
                      order: Sequence[int], horizons: Sequence[int], gamma: float) -> dict:
    """D_K (base - release) of each reward variant and scope, and the network's veh-h."""
    out = {}
    for variant in ('paper', 'unclipped'):
        for scope in SCOPES:
            b = [scoped(c, variant, sections, scope, order) for c in base['cycles']]
            r = [scoped(c, variant, sections, scope, order) for c in rel['cycles']]
            # decision `at` answers cycle `at`; its reward is that of cycle at + 1
            out[variant, scope] = {k: discounted(b, at + 1, k, gamma)
                                   - discounted(r, at + 1, k, gamma) for k in horizons}
    nb = [c['in_system'] for c in base['cycles']]
    nr = [c['in_system'] for c in rel['cycles']]
    out['network'] = {k: vehicle_hours_change(nb, nr, at + 1, k) for k in horizons}
    return out


def _cells(values: Sequence[float], digits: int) -> str:
    m, h, _ = mean_ci([v for v in values if math.isfinite(v)])
    return f'{m:+.{digits}f} ± {h:.{digits}f}'


def controlled(cycle: dict, release: str, release_kmh: float) -> list[int]:
    """The sections whose command ``release`` ('limit', 'meter', 'sign') the base holds at
    one cycle: a limit below ``release_kmh``, or a ramp red above 0 s; for the upstream
    sign below ``release_kmh``, the first section, the one its zone feeds."""
    return _held(cycle['limit'], cycle['red'], cycle.get('sign'), release, release_kmh)


def _held(limits: dict, reds: dict, sign: float | None, release: str,
          release_kmh: float) -> list[int]:
    """:func:`controlled` of the limits (km/h) and reds (s) by section and the sign's limit
    (km/h; None: none)."""
    if release == 'sign':
        return [min(limits)] if limits and sign is not None and sign < release_kmh - 1e-9 \
            else []
    if release == 'limit':
        return [i for i, v in sorted(limits.items()) if v is not None and v < release_kmh - 1e-9]
    return [i for i, v in sorted(reds.items()) if v is not None and v > 0.0]


def main(argv: Sequence[str] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scenario', default='high_incident', help='a scenario of the corridor')
    p.add_argument('--seeds', type=int, nargs='+', default=[1, 2, 3, 4, 5, 6])
    p.add_argument('--minutes', type=float, nargs='+', default=[15.0, 20.0],
                   help='branch cycles, minutes from the start')
    p.add_argument('--cycles', type=int, default=10,
                   help='cycles for which the branch keeps its released command')
    p.add_argument('--horizons', type=int, nargs='+', default=[1, 4, 10, 20],
                   help='cycles K of the differences')
    p.add_argument('--release', choices=sorted(FIELDS), default='limit',
                   help="what a branch releases: a limit (set to --release-kmh), a meter "
                   '(its red set to 0 s) or the upstream sign (set to --release-kmh)')
    p.add_argument('--release-kmh', type=float, default=SPEED_LIMIT_MAX_KMH,
                   help='the limit a released limit or sign is set to, km/h')
    p.add_argument('--controller', default='ql_coordinated', choices=sorted(CONTROLLERS))
    p.add_argument('--config', default=None, help='agent config (default config/agent.yaml)')
    p.add_argument('--together', action='store_true',
                   help='one branch per point that releases every section at once, '
                   'instead of one branch per section (the sign is one branch anyway)')
    p.add_argument('--onsets', action='store_true',
                   help='branch only where the held command is new (not held at the cycle '
                   'before)')
    p.add_argument('--to-end', action='store_true',
                   help="run the base and the branches to the run's end, every vehicle of "
                   "the window out, and give each branch's change of the run's TTS and T_t")
    p.add_argument('--workers', type=int, default=2)
    args = p.parse_args(argv)
    config = load_agent_config(args.config)
    book = load_scenarios()
    scenario = book.get(args.scenario)
    load_network(scenario.network)   # build once, before the workers
    times_s = branch_times(p, args.minutes, scenario.warmup_s)
    ctx = multiprocessing.get_context('fork')
    with ProcessPoolExecutor(args.workers, mp_context=ctx) as pool:
        runs = list(pool.map(seed_runs, [
            Task(args.scenario, s, args.controller, args.config, tuple(times_s), args.release,
                 args.release_kmh, args.together, args.cycles, tuple(args.horizons),
                 args.onsets, args.to_end) for s in args.seeds]))
    bases = {base['seed']: base for base, _ in runs}
    releases = [rel for _, rels in runs for rel in rels]
    order = sorted(bases[args.seeds[0]]['cycles'][0]['density'])
    rows = []
    for rel in releases:
        base = bases[rel['seed']]
        at = next(j for j, c in enumerate(base['cycles'])
                  if abs(c['time_s'] - rel['start_s']) < 1e-6)
        same = all(b['density'] == r['density'] for b, r in zip(base['cycles'][:at + 1],
                                                                rel['cycles'][:at + 1]))
        if not same:
            raise SystemExit(f'seed {rel["seed"]}, {rel["start_s"]:.0f} s: the branch did not '
                             'see the base\'s traffic before the point; the runs are not paired')
        group, c = rel['sections'], base['cycles'][at]
        rows.append(dict(seed=rel['seed'], at=at, sections=group,
                         limits=[c['limit'][i] for i in group],
                         reds=[c['red'][i] for i in group], sign=c['sign'],
                         densities=[c['density'][i] for i in group],
                         critical=c['critical'], run=_run_change(base, rel),
                         d=point_differences(base, rel, at, group, order, args.horizons,
                                             config.gamma)))
    held = {'limit': f'a limit below {args.release_kmh:g} km/h, set to it',
            'meter': 'a ramp red above 0 s, set to 0 s',
            'sign': f'the upstream sign below {args.release_kmh:g} km/h, set to it'
            }[args.release]
    what = ('the sign, its own reward that of the first section' if args.release == 'sign'
            else 'all the sections at once' if args.together else 'one section each')
    if args.onsets:
        what += ', only where the base\'s command is new'
    print(f'{args.scenario}, {args.controller}: {len(bases)} base runs, {len(rows)} branches '
          f'({what} where the base held {held}, for {args.cycles} cycles), every branch the '
          f'same as its base up to its point; gamma = {config.gamma}; sections upstream to '
          f'downstream: {order}')
    sign = args.release == 'sign'
    print('\n| seed | minute | sections | limits (km/h) | reds (s) | densities (veh/km) |'
          + (' sign (km/h) | at the critical density |' if sign else '')
          + (' TTS base - released (veh-h) | T_t base - released (min) |' if args.to_end
             else ''))
    print('|---:|---:|---|---|---|---|' + ('---:|---|' if sign else '')
          + ('---:|---:|' if args.to_end else ''))
    for r in rows:
        minute = (bases[r['seed']]['cycles'][r['at']]['time_s']) / 60.0
        print(f'| {r["seed"]} | {minute:g} | {", ".join(map(str, r["sections"]))} | '
              f'{", ".join(f"{v:g}" for v in r["limits"])} | '
              f'{", ".join("-" if v is None else f"{v:g}" for v in r["reds"])} | '
              f'{", ".join(f"{v:.0f}" for v in r["densities"])} |'
              + (f' {r["sign"]:g} | {", ".join(map(str, r["critical"])) or "-"} |'
                 if sign else '')
              + (f' {r["run"]["tts_veh_h"]:+.1f} | {r["run"]["travel_time_min"]:+.2f} |'
                 if args.to_end else ''))
    head = ' | '.join(f'K = {k}' for k in args.horizons)
    for variant in ('paper', 'unclipped'):
        print(f'\n{variant} reward, D_K = base - released (> 0: the reward ranks the base\'s '
              f'{args.release} above its release), mean ± 95 % over the branches:')
        print(f'\n| rewards of | branches | {head} | D_1 = 0 |')
        print('|---|---:|' + '---:|' * len(args.horizons) + '---:|')
        for scope in SCOPES:
            ks = [[r['d'][variant, scope][k] for r in rows] for k in args.horizons]
            first = [d for d in ks[0] if math.isfinite(d)]
            zero = sum(1 for d in first if d == 0.0)
            print(f'| {scope} | {len(first)} | ' + ' | '.join(_cells(v, 4) for v in ks)
                  + f' | {zero} |')
    print(f'\nthe network\'s vehicle-hours over the next K cycles, base - released (< 0: the '
          f'base\'s {args.release} saves time):')
    print(f'\n| branches | {head} |')
    print('|---:|' + '---:|' * len(args.horizons))
    print(f'| {len(rows)} | ' + ' | '.join(
        _cells([r['d']['network'][k] for r in rows], 2) for k in args.horizons) + ' |')
    if args.to_end:
        left = sum(r['run']['unfinished'] for r in rows) + sum(
            b['unfinished'] for b in bases.values())
        print(f"\nthe whole run, base - released (< 0: the base's {args.release} saves time; "
              f'{left} vehicles of the window unfinished in the base runs and the branches):')
        print('\n| branches | n | TTS (veh-h) | T_t (min) | lower TTS with the base\'s command |')
        print('|---|---:|---:|---:|---:|')
        # rows are in time order within a seed: a seed's first row is its first branch
        first = [r['seed'] != q['seed'] for q, r in zip([{'seed': None}] + rows, rows)]
        groups = [('all', rows),
                  ("each seed's first", [r for r, f in zip(rows, first) if f]),
                  ('the later ones', [r for r, f in zip(rows, first) if not f])]
        if sign:   # where the sign's bottleneck lay: its own section, or downstream only
            groups += [(f'section {order[0]} at the critical density',
                        [r for r in rows if order[0] in r['critical']]),
                       ('only sections downstream of it',
                        [r for r in rows if r['critical'] and order[0] not in r['critical']])]
        for name, group in groups:
            tts = [r['run']['tts_veh_h'] for r in group]
            print(f'| {name} | {len(group)} | {_cells(tts, 1)} | '
                  f'{_cells([r["run"]["travel_time_min"] for r in group], 2)} | '
                  f'{sum(1 for v in tts if v < 0)} of {len(tts)} |')
    return 0


def _run_change(base: dict, rel: dict) -> dict:
    """Base - release of the whole run's TTS (veh-h) and T_t (min), and the release's
    unfinished vehicles; NaN where the runs did not go on to their end."""
    keys = ('tts_veh_h', 'travel_time_min')
    if not all(k in base and k in rel for k in keys):
        return dict(tts_veh_h=math.nan, travel_time_min=math.nan, unfinished=0)
    return dict({k: base[k] - rel[k] for k in keys}, unfinished=rel['unfinished'])


if __name__ == '__main__':
    raise SystemExit(main())
