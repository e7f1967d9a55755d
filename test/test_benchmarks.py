"""The benchmark scripts stay runnable, and their shared ordering and split are right.

The benchmarks are not tests (their figures are in docs/BENCHMARKS.md); this checks that
each script still starts and answers ``--help`` without running anything, and the pure
helpers of ``benchmarks/wall_split.py``.
"""
import argparse
from pathlib import Path
import re
import subprocess
import sys

import numpy as np
import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / 'benchmarks'
sys.path.insert(0, str(BENCHMARKS))

from wall_split import (  # noqa: E402
    add_rounds_argument, alternating, list_schedule_s, ratio_interval, round_order,
    split_line)


def _scripts() -> list[str]:
    return sorted(p.name for p in BENCHMARKS.glob('*.py')
                  if "if __name__ == '__main__':" in p.read_text())


@pytest.mark.parametrize('script', _scripts())
def test_every_benchmark_answers_help_without_running(script, tmp_path):
    # in an empty folder: the usage at once, exit 0, nothing written
    out = subprocess.run([sys.executable, str(BENCHMARKS / script), '--help'], cwd=tmp_path,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.lower().startswith('usage')
    assert list(tmp_path.iterdir()) == []


def test_the_side_by_side_benchmarks_take_rounds():
    for script in ('bench_evaluation.py', 'bench_training.py', 'bench_ros_lockstep.py',
                   'bench_backends.py', 'bench_seam.py', 'bench_subscription_cost.py',
                   'bench_corridor_length.py'):
        assert 'add_rounds_argument(' in (BENCHMARKS / script).read_text(), script


def test_alternating_reverses_the_order_every_other_round():
    assert round_order(('a', 'b', 'c'), 1) == ('a', 'b', 'c')
    assert round_order(('a', 'b', 'c'), 2) == ('c', 'b', 'a')
    order = list(alternating(('a', 'b', 'c'), 4))
    assert [r for r, _ in order] == [1] * 3 + [2] * 3 + [3] * 3 + [4] * 3
    assert ''.join(k for _, k in order) == 'abccbaabccba'
    # over an even number of rounds each kind's mean position is the same, so a steady
    # drift of the machine's speed adds the same to every kind's summed time
    positions = {k: [i for i, (_, kk) in enumerate(order) if kk == k] for k in 'abc'}
    means = {k: sum(v) / len(v) for k, v in positions.items()}
    assert means['a'] == means['b'] == means['c'] == 5.5
    # an odd number does not balance it: the first kind sits earlier than the last
    odd = [k for _, k in alternating(('a', 'b', 'c'), 3)]
    mean = {k: sum(i for i, kk in enumerate(odd) if kk == k) / 3 for k in 'abc'}
    assert mean['a'] < mean['b'] < mean['c']


def test_rounds_argument_is_at_least_one():
    p = argparse.ArgumentParser()
    add_rounds_argument(p, 'passes')
    assert p.parse_args([]).rounds == 1
    assert p.parse_args(['--rounds', '3']).rounds == 3
    with pytest.raises(SystemExit):
        p.parse_args(['--rounds', '0'])


def test_list_schedule_and_split():
    # 2 workers take 4, 3, 2, 1 s in order: one runs 4 then 1, the other 3 then 2
    assert list_schedule_s([4, 3, 2, 1], 2) == 5
    assert list_schedule_s([4, 3, 2, 1], 1) == 10
    assert list_schedule_s([1, 1, 6], 2) == 7      # the long task last is the tail
    # 1 worker: 10 s of tasks in 10.5 s; 2 workers: the same tasks 10 % slower (11 s),
    # scheduled in 6 s (even split 5.5), in 6.3 s wall
    line = split_line(10.5, [[4, 3, 2, 1]], 6.3, [[4.4, 3.3, 2.2, 1.1]])
    numbers = [float(x) for x in re.findall(r'(\d+\.\d+)x?', line)]
    total, contention, tail, overhead = numbers[:4]
    assert contention == pytest.approx(1.1)
    assert tail == pytest.approx(5.5 / 5.5, abs=1e-3)   # 4.4+1.1 and 3.3+2.2: no tail
    assert overhead == pytest.approx(6.3 / 5.5, abs=1e-3)
    assert total == pytest.approx(contention * tail * overhead, abs=2e-3)


def test_ratio_interval_of_per_round_ratios():
    # ratios 1.1, 0.9, 1.0: mean 1.0, s = 0.1, half-width t(0.975, 2) 0.1 / sqrt(3) = 0.248
    line = ratio_interval([110.0, 90.0, 50.0], [100.0, 100.0, 50.0])
    assert line.startswith('1.000x ± 0.248 (3 rounds')
    assert ratio_interval([12.0], [10.0]) == '1.200x (1 round, no interval)'
    with pytest.raises(ValueError, match='one denominator per numerator'):
        ratio_interval([1.0, 2.0], [1.0])
    with pytest.raises(ValueError):
        ratio_interval([], [])


def test_the_branch_agent_explores_as_training_until_its_branch_then_holds():

    from bench_action_effect import BranchAgent, discounted
    from ftc_ros.agent.config import load_agent_config
    from ftc_ros.agent.qlearning import QAgent, QTable
    config = load_agent_config()
    spec = config.spec()
    state = tuple(0 for _ in spec.state_fields)
    available = tuple(range(48))
    plain = QAgent(QTable(spec, config.gamma, config.tolerance), np.random.default_rng(7))
    forced = BranchAgent(QTable(spec, config.gamma, config.tolerance),
                         np.random.default_rng(7), at=3, action=14)
    before = [plain.act(state, available) for _ in range(3)]
    assert [forced.act(state, available) for _ in range(3)] == before
    assert forced.act(state, available) == 14
    assert [forced.act(state, available) for _ in range(4)] == [0, 0, 0, 0]
    assert not forced.unavailable
    # an action the section does not have at the branch (a +10 km/h step at 100 km/h)
    # holds, and says so
    lone = BranchAgent(QTable(spec, config.gamma, config.tolerance),
                       np.random.default_rng(7), at=0, action=32)
    assert lone.act(state, (0, 16)) == 0 and lone.unavailable
    # sustained: the meter and the advice stay on, the limit is not stepped again
    kept = BranchAgent(QTable(spec, config.gamma, config.tolerance),
                       np.random.default_rng(7), at=0, action=16 + 14 + 1, sustain=True)
    assert [kept.act(state, available) for _ in range(3)] == [31, 15, 15]
    # gamma-discounted sums over the horizon; NaN past the run's end or with no reward
    assert discounted([1.0, 0.5, 0.25], 1, 2, 0.8) == 0.5 + 0.8 * 0.25
    assert np.isnan(discounted([1.0, 0.5], 1, 2, 0.8))
    assert np.isnan(discounted([1.0, None, 0.5], 0, 2, 0.8))


@pytest.mark.requires_sumo
def test_the_branches_of_a_point_see_the_same_traffic_until_the_branch():
    # common random numbers: the same seed gives the same states and rewards before the
    # branch whatever is done at it (branches forked at minute 6 of one training episode)
    from bench_action_effect import seed_branches
    hold, red = seed_branches((2, [360.0], [0, 14], 30.0, None, False))
    assert (hold['at'], hold['action'], red['at'], red['action']) == (2, 0, 2, 14)
    assert len(hold['states']) == len(red['states']) >= 3
    assert red['states'][:3] == hold['states'][:3]
    for variant in ('paper', 'unclipped'):
        assert red['rewards'][variant][:2] == hold['rewards'][variant][:2]
        assert all(r is not None and np.isfinite(r) for r in hold['rewards'][variant])
    assert hold['rewards']['paper'] == [max(0.0, r) for r in hold['rewards']['unclipped']]
    # the vehicles in the system, cycle by cycle, agree up to the branch too
    assert red['in_system'][:3] == hold['in_system'][:3] and min(hold['in_system']) > 0


def test_the_released_limit_sets_one_section_for_its_cycles_only():
    from bench_release import Released
    from ftc_contracts.control import Commands, SectionCommand

    class Law:
        name = 'law'

        def reset(self, layout):
            self.layout = layout

        def act(self, time_s, sections, intersections=(), signals=()):
            return Commands(sections={1: SectionCommand(80.0, 3.0, True),
                                      2: SectionCommand(60.0, None, None)},
                            upstream_speed_kmh=90.0)

    wrapped = Released(Law(), sections=(2,), field='speed_limit_kmh', value=100.0,
                       start_s=900.0, end_s=960.0)
    assert wrapped.name == 'law'
    assert wrapped.act(870.0, []).sections[2].speed_limit_kmh == 60.0
    for t in (900.0, 930.0):
        c = wrapped.act(t, [])
        assert c.sections[2] == SectionCommand(100.0, None, None)
        assert c.sections[1] == SectionCommand(80.0, 3.0, True)
        assert c.upstream_speed_kmh == 90.0
    assert wrapped.act(960.0, []).sections[2].speed_limit_kmh == 60.0
    # a meter released: its red set to 0 s, the limit and the advice kept
    meter = Released(Law(), (1,), 'ramp_red_s', 0.0, 0.0, 1e9).act(900.0, [])
    assert meter.sections[1] == SectionCommand(80.0, 0.0, True)
    # the base run sets nothing; a section the controller did not command is an error, and
    # so is a field that is not a command
    base = Released(Law(), (), 'speed_limit_kmh', 100.0, 0.0, 1e9).act(900.0, [])
    assert base.sections[2].speed_limit_kmh == 60.0
    with pytest.raises(ValueError, match='no section 5'):
        Released(Law(), (1, 5), 'speed_limit_kmh', 100.0, 0.0, 1e9).act(900.0, [])
    with pytest.raises(ValueError, match="'lc_advice'"):
        Released(Law(), (1,), 'lc_advice', 1.0, 0.0, 1e9)
    # a branch forked off the base picks its sections from the commands at its first cycle
    seen = []
    picked = Released(Law(), (), 'speed_limit_kmh', 100.0, 900.0, 960.0,
                      pick=lambda c: seen.append(sorted(c.sections)) or [2])
    assert picked.act(870.0, []).sections[2].speed_limit_kmh == 60.0 and not seen
    assert picked.act(900.0, []).sections[2].speed_limit_kmh == 100.0
    assert picked.act(930.0, []).sections[2].speed_limit_kmh == 100.0
    assert seen == [[1, 2]] and picked.sections == (2,)
    nothing = Released(Law(), (), 'speed_limit_kmh', 100.0, 900.0, 960.0, pick=lambda c: [])
    assert nothing.act(900.0, []).sections[2].speed_limit_kmh == 60.0
    assert nothing.sections == ()
    # the upstream sign released: v0 set, the sections' commands kept
    sign = Released(Law(), (), 'upstream_speed_kmh', 100.0, 900.0, 960.0,
                    pick=lambda c: [1] if c.upstream_speed_kmh < 100.0 else [])
    assert sign.act(870.0, []).upstream_speed_kmh == 90.0
    released = sign.act(900.0, [])
    assert released.upstream_speed_kmh == 100.0 and sign.sections == (1,)
    assert released.sections == Law().act(900.0, []).sections
    assert sign.act(960.0, []).upstream_speed_kmh == 90.0
    assert Released(Law(), (), 'upstream_speed_kmh', 100.0, 0.0, 1e9).act(
        900.0, []).upstream_speed_kmh == 90.0


def test_the_base_holds_a_section_where_its_limit_is_low_or_its_meter_red():
    from bench_release import controlled
    cycle = dict(limit={1: 100.0, 2: 60.0, 3: 80.0, 4: None},
                 red={1: 2.0, 2: None, 3: 0.0, 4: None})
    assert controlled(cycle, 'limit', 100.0) == [2, 3]
    assert controlled(cycle, 'limit', 80.0) == [2]
    assert controlled(cycle, 'meter', 100.0) == [1]
    # the sign: held below the release, and then its own reward is the first section's
    assert controlled(cycle, 'sign', 100.0) == []
    assert controlled(dict(cycle, sign=90.0), 'sign', 100.0) == [1]
    assert controlled(dict(cycle, sign=100.0), 'sign', 100.0) == []
    assert controlled(dict(cycle, sign=None), 'sign', 100.0) == []


def test_the_upstream_limit_differences_by_scope():
    from bench_release import point_differences, scoped

    def cycle(rewards, n):
        return dict(paper=rewards, unclipped={i: r - 1.0 for i, r in rewards.items()},
                    in_system=n)

    order = [1, 2, 3]
    base = dict(cycles=[cycle({1: 0.1, 2: 0.2, 3: 0.3}, 100),
                        cycle({1: 0.5, 2: 0.0, 3: 0.4}, 120),
                        cycle({1: 0.5, 2: 0.1, 3: 0.4}, 110)])
    rel = dict(cycles=[cycle({1: 0.1, 2: 0.2, 3: 0.3}, 100),
                       cycle({1: 0.5, 2: 0.2, 3: 0.1}, 130),
                       cycle({1: 0.4, 2: 0.2, 3: 0.1}, 100)])
    c = base['cycles'][1]
    assert scoped(c, 'paper', (2,), 'own', order) == 0.0
    assert scoped(c, 'paper', (2,), 'downstream', order) == 0.4
    assert scoped(c, 'paper', (2,), 'upstream', order) == 0.5
    assert scoped(c, 'paper', (3,), 'downstream', order) is None   # none after the last
    assert scoped(dict(paper={1: None, 2: 0.1, 3: 0.2}), 'paper', (2,), 'upstream', order) \
        is None
    # a set of sections: its own is their sum, around it what lies outside all of them
    assert scoped(c, 'paper', (1, 2), 'own', order) == 0.5
    assert scoped(c, 'paper', (1, 2), 'downstream', order) == 0.4
    assert scoped(c, 'paper', (1, 2), 'upstream', order) is None
    d = point_differences(base, rel, 0, (2,), order, [1, 2], gamma=0.5)
    assert d['paper', 'own'][1] == pytest.approx(-0.2)
    assert d['paper', 'own'][2] == pytest.approx(-0.2 + 0.5 * -0.1)
    assert d['paper', 'downstream'][2] == pytest.approx(0.3 + 0.5 * 0.3)
    assert d['unclipped', 'upstream'][2] == pytest.approx(0.0 + 0.5 * 0.1)
    # veh-h over K cycles of 30 s: (120 - 130) and (120 + 110 - 130 - 100) vehicles
    assert d['network'][1] == pytest.approx(-10 * 30 / 3600)
    assert d['network'][2] == pytest.approx(0.0)
    assert np.isnan(point_differences(base, rel, 0, (2,), order, [3], 0.5)['network'][3])
    assert np.isnan(point_differences(base, rel, 0, (1,), order, [1], 0.5)['paper', 'upstream'][1])


@pytest.mark.requires_sumo
def test_a_release_branch_is_forked_off_its_base_and_releases_the_held_limit():
    # the feedback law on the smoke run holds its section at 100 km/h, below the 120 km/h
    # release: the branch forked at 240 s raises it for 2 cycles and ends 3 cycles later
    from bench_release import Task, seed_runs
    base, rels = seed_runs(Task('smoke', 3, 'feedback', None, (240.0,), 'limit', 120.0,
                                cycles=2, horizons=(1, 2)))
    (rel,) = rels
    assert rel['sections'] == (1,) and rel['start_s'] == 240.0 and base['sections'] == ()
    times = [c['time_s'] for c in rel['cycles']]
    assert times == [c['time_s'] for c in base['cycles']] and times[-1] == 330.0
    at = times.index(240.0)
    for b, r in zip(base['cycles'][:at + 1], rel['cycles'][:at + 1]):
        assert (b['density'], b['in_system'], b['paper']) == (r['density'], r['in_system'],
                                                             r['paper'])
    assert [c['limit'][1] for c in base['cycles'][at:]] == [100.0] * 4
    assert [c['limit'][1] for c in rel['cycles'][at:]] == [120.0, 120.0, 100.0, 100.0]
    assert any(b['density'] != r['density'] for b, r in zip(base['cycles'][at + 1:],
                                                             rel['cycles'][at + 1:]))


class _SignFrom240:
    """A runner controller for the smoke run: every section at 100 km/h with no red, the
    upstream sign at 40 km/h from 240 s (100 km/h before)."""

    name = 'sign'

    def reset(self, layout):
        pass

    def act(self, time_s, sections, intersections=(), signals=()):
        from ftc_contracts.control import Commands, SectionCommand
        return Commands(sections={r.index: SectionCommand(100.0, 0.0, False)
                                  for r in sections},
                        upstream_speed_kmh=40.0 if time_s >= 240.0 else 100.0)


@pytest.mark.requires_sumo
def test_a_sign_release_branch_raises_the_upstream_sign_and_only_where_it_is_held(
        monkeypatch):
    # a controller that holds the upstream sign at 40 km/h from 240 s on the smoke run: a
    # branch at 210 s finds nothing held and is dropped; the one at 240 s raises the sign
    # to 100 km/h for 2 cycles, every section's command kept
    import bench_release
    monkeypatch.setitem(bench_release.CONTROLLERS, 'sign', _SignFrom240)
    base, rels = bench_release.seed_runs(bench_release.Task(
        'smoke', 3, 'sign', None, (210.0, 240.0), 'sign', cycles=2, horizons=(1, 4)))
    (rel,) = rels
    assert rel['start_s'] == 240.0 and rel['sections'] == (1,)
    at = [c['time_s'] for c in base['cycles']].index(240.0)
    assert [c['sign'] for c in base['cycles'][at:]] == [40.0] * 6
    assert [c['sign'] for c in rel['cycles'][at:]] == [100.0, 100.0] + [40.0] * 4
    assert all(b['limit'] == r['limit'] and b['red'] == r['red']
               for b, r in zip(base['cycles'], rel['cycles']))
    assert base['cycles'][:at] == rel['cycles'][:at]   # readings and commands alike
    assert base['cycles'][at]['density'] == rel['cycles'][at]['density']
    assert any(b['density'] != r['density'] for b, r in zip(base['cycles'][at + 1:],
                                                             rel['cycles'][at + 1:]))


@pytest.mark.requires_sumo
def test_onset_branches_run_to_the_end_and_give_the_whole_run_s_change(monkeypatch):
    # the sign held at 40 km/h from 240 s: with onsets only 240 s is a branch point (at
    # 270 s the base held it the cycle before); to the run's end (600 s, the smoke run has
    # no cooldown), not the horizon's, the base and the branch give their TTS and T_t, and
    # the release changes them
    import bench_release
    monkeypatch.setitem(bench_release.CONTROLLERS, 'sign', _SignFrom240)
    base, rels = bench_release.seed_runs(bench_release.Task(
        'smoke', 3, 'sign', None, (240.0, 270.0), 'sign', cycles=4, horizons=(1,),
        onsets=True, to_end=True))
    (rel,) = rels
    assert rel['start_s'] == 240.0
    assert base['cycles'][-1]['time_s'] == rel['cycles'][-1]['time_s'] == 600.0
    # the sections at their critical density (28.1 veh/km/lane), cycle by cycle
    critical = [c['critical'] for c in base['cycles']]
    assert all(c == ([1] if d[1] >= 28.1 * 5 else []) for c, d in zip(
        critical, (c['density'] for c in base['cycles'])))
    change = bench_release._run_change(base, rel)
    assert np.isfinite(change['tts_veh_h']) and change['tts_veh_h'] != 0.0
    assert change['travel_time_min'] == base['travel_time_min'] - rel['travel_time_min']
    assert change['unfinished'] == rel['unfinished'] >= 0
    # runs cut at the horizon give no whole-run change
    assert np.isnan(bench_release._run_change({}, rel)['tts_veh_h'])


def test_a_branch_time_must_be_a_control_cycle_after_the_warm_up(capsys):
    import argparse
    from bench_action_effect import branch_times
    parser = argparse.ArgumentParser(prog='bench')
    assert branch_times(parser, [10, 15.5], 300.0) == [600.0, 930.0]
    for bad in (15.2, 4):
        with pytest.raises(SystemExit):
            branch_times(parser, [10, bad], 300.0)
        assert f'--minutes {bad:g}: not a control cycle' in capsys.readouterr().err
