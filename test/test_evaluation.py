"""Tests of the evaluation harness (ftc_eval): statistics, tables, bad input, a tiny real
evaluation with figures, the cache, and crash tolerance."""
import csv
import io
import json
import math
import os
import re
from pathlib import Path

import pytest

from ftc_contracts.config import ConfigError
from ftc_contracts.control import NoControl
from helpers import Crashy, paper_agent_yaml
from ftc_eval import report
from ftc_eval.cli import main, parse_seeds
from ftc_eval.harness import (EvaluationError, RunSpec, common_digests, controller_inputs,
                              evaluate, grid, records_read, run_key)
from sim_ros.scenario import load_scenarios

# -- pure -----------------------------------------------------------------------------------

def test_parse_seeds():
    assert parse_seeds('1-10') == list(range(1, 11))
    assert parse_seeds('1,3,5-6') == [1, 3, 5, 6]
    assert parse_seeds('2,2') == [2]
    for bad in ('', '5-1', 'x', '-1', '1,,2', '1,'):
        with pytest.raises(ValueError):
            parse_seeds(bad)
    with pytest.raises(ValueError, match="seeds must be >= 0, got '-5'"):
        parse_seeds('-5')
    with pytest.raises(ValueError, match="'1-x' is not a seed range"):
        parse_seeds('1-x')
    with pytest.raises(ValueError, match="'abc' is not a seed \\(an integer\\) or a range"):
        parse_seeds('1,abc')
    for beyond in ('2147483648', '1-3000000000'):      # SUMO's seeds; no huge list made
        with pytest.raises(ValueError, match="SUMO's seeds are below 2\\*\\*31"):
            parse_seeds(beyond)


def test_run_key_ignores_an_unset_optional_setting_and_follows_a_set_one():
    import dataclasses

    from ftc_eval.harness import _without_unset, run_key
    from sim_ros.scenario import QueueMemoryConfig, load_scenarios

    assert _without_unset({'a': 1, 'b': None, 'c': {'d': None, 'e': [None]}}) == \
        {'a': 1, 'c': {'e': [None]}}
    book = load_scenarios()
    spec = RunSpec('moderate', 'none', 1)
    key = run_key(spec, book, {}, {})
    assert key == run_key(spec, book, {}, {})          # deterministic
    # The shipped drivers remember queues; without the memory (None, unset) or with another
    # one the runs are others.
    assert book.settings.vehicle.queue_memory is not None
    for memory in (None, QueueMemoryConfig(1.5)):
        vehicle = dataclasses.replace(book.settings.vehicle, queue_memory=memory)
        other = dataclasses.replace(book, settings=dataclasses.replace(book.settings,
                                                                       vehicle=vehicle))
        assert run_key(spec, other, {}, {}) != key


def test_an_agent_that_falls_back_on_the_law_keys_its_runs_on_feedback_yaml(monkeypatch):
    import dataclasses

    from ftc_eval import harness
    shipped = harness.load_agent_config()
    plain = harness.controller_inputs('ql_coordinated')
    assert 'agent.yaml' in plain and 'qtable.npz' in plain
    expected = 'feedback.yaml' in plain   # the shipped config may already fall back
    assert expected == (shipped.fallback == 'feedback')
    for fallback, listed in (('none', False), ('feedback', True), ('alinea', True)):
        monkeypatch.setattr(harness, 'load_agent_config', lambda *a, f=fallback, **k:
                            dataclasses.replace(shipped, fallback=f))
        for name in ('ql_coordinated', 'ql_uncoordinated'):
            assert ('feedback.yaml' in harness.controller_inputs(name)) == listed
    assert 'feedback.yaml' not in harness.controller_inputs('none')


def test_the_laws_runs_are_keyed_on_the_constants_they_read_from_agent_yaml(tmp_path):
    # the feedback law and ALINEA read C_b, eps0, v_f, w and rho_j from agent.yaml: a change
    # there must move their keys (it did not: their runs were keyed on feedback.yaml alone),
    # a change to the agents' part of the file must not
    from helpers import agent_yaml
    from ftc_eval import harness
    shipped = harness.law_constants_digest()
    for name in ('feedback', 'alinea'):
        assert harness.controller_inputs(name)["agent.yaml (the laws' constants)"] == shipped
    drop = agent_yaml(tmp_path / 'drop.yaml', agent=dict(capacity_drop_factor=0.08))
    gamma = agent_yaml(tmp_path / 'gamma.yaml', agent=dict(gamma=0.5))
    assert harness.law_constants_digest(drop) != shipped
    assert harness.law_constants_digest(gamma) == shipped


def test_an_agent_config_variant_keys_both_agents_on_its_bytes_under_agent_yaml(tmp_path):
    from ftc_contracts.config import config_path
    from ftc_eval import harness
    shipped = config_path('agent.yaml').read_text(encoding='utf-8')
    same, other = tmp_path / 'same.yaml', tmp_path / 'other.yaml'
    same.write_text(shipped, encoding='utf-8')
    paper_agent_yaml(other)          # the paper's deployment: no fallback law
    for name in ('ql_coordinated', 'ql_uncoordinated'):
        plain = harness.controller_inputs(name)
        assert harness.controller_inputs(name, same) == plain   # the shipped runs, reused
        assert 'feedback.yaml' in plain                         # the shipped law
        varied = harness.controller_inputs(name, other)
        assert varied['agent.yaml'] != plain['agent.yaml'] and 'feedback.yaml' not in varied
    assert harness.controller_inputs('feedback', other) == harness.controller_inputs('feedback')
    registry = harness.with_configs(other)
    assert registry['ql_coordinated']().fallback is None
    assert registry['ql_uncoordinated']().fallback is None
    assert harness.with_configs(same)['ql_coordinated']().fallback is not None
    assert registry['none'] is harness.CONTROLLERS['none']


def test_a_feedback_config_variant_keys_and_drives_the_laws_and_the_agents_fallback(
        tmp_path):
    from ftc_contracts.config import config_path
    from ftc_eval import harness
    from helpers import agent_yaml
    shipped = config_path('feedback.yaml').read_text(encoding='utf-8')
    same, other = tmp_path / 'same.yaml', tmp_path / 'other.yaml'
    same.write_text(shipped, encoding='utf-8')
    other.write_text(shipped.replace('critical_density_veh_km_lane: 28.1',
                                     'critical_density_veh_km_lane: 25.5'), encoding='utf-8')
    for name in ('feedback', 'alinea', 'ql_coordinated', 'ql_uncoordinated'):
        plain = harness.controller_inputs(name)
        assert harness.controller_inputs(name, None, same) == plain  # the shipped runs
        varied = harness.controller_inputs(name, None, other)
        assert varied['feedback.yaml'] != plain['feedback.yaml']
        assert {k: v for k, v in varied.items() if k != 'feedback.yaml'} == \
            {k: v for k, v in plain.items() if k != 'feedback.yaml'}
    registry = harness.with_configs(None, other)
    assert registry['feedback']().config.critical_density_veh_km_lane == 25.5
    assert registry['alinea']().config.critical_density_veh_km_lane == 25.5
    assert registry['ql_coordinated']().fallback.config.critical_density_veh_km_lane == 25.5
    assert registry['ql_uncoordinated']().fallback.config.critical_density_veh_km_lane == 25.5
    assert harness.CONTROLLERS['feedback']().config.critical_density_veh_km_lane == 28.1
    # the laws read the capacity drop of the agent config they are given
    drop = agent_yaml(tmp_path / 'drop.yaml', agent=dict(capacity_drop_factor=0.08))
    assert harness.with_configs(drop)['feedback']().config.capacity_drop_factor == 0.08
    assert harness.controller_inputs('feedback', drop) != harness.controller_inputs('feedback')
    bad = tmp_path / 'bad.yaml'
    bad.write_text(shipped.replace('critical_density_veh_km_lane: 28.1',
                                   'critical_density_veh_km_lane: -1'), encoding='utf-8')
    with pytest.raises(ConfigError, match=str(bad)):
        harness.with_configs(None, bad)


def test_a_broken_agent_config_variant_is_refused_before_any_run(tmp_path, capsys):
    bad = tmp_path / 'agent.yaml'
    bad.write_text('agent: [1, 2\n', encoding='utf-8')
    assert main(['--agent-config', str(bad), '--scenario', 'moderate', '--controller', 'none',
                 '--seeds', '1', '--out', str(tmp_path / 'out'), '--no-progress']) == 2
    assert str(bad) in capsys.readouterr().err
    assert not (tmp_path / 'out').exists()


def test_a_stored_incomplete_cohort_of_the_old_metrics_is_run_again():
    from ftc_eval.harness import METRICS_VERSION, usable

    def record(**kw):
        return dict(status='ok', key='k', metrics=dict(unfinished=kw.pop('unfinished')), **kw)
    assert usable(record(unfinished=0), 'k')         # complete: the same under both
    assert not usable(record(unfinished=3), 'k')     # its TTS left out the waiting ones
    assert usable(record(unfinished=3, metrics_version=METRICS_VERSION), 'k')
    assert not usable(record(unfinished=0), 'other')
    assert not usable(dict(record(unfinished=0), status='failed'), 'k')
    # an old record is made again as such, not named damaged for the metrics it predates
    from ftc_eval.harness import damage
    old = dict(status='ok', key='k', metrics=dict(tts_veh_h=1.0, travel_time_min=9.0))
    assert damage(old, 'k') is None and not usable(old, 'k')
    assert 'metrics.delay_veh_h' in damage(dict(old, metrics_version=METRICS_VERSION), 'k')


def test_bar_lines_by_hand():
    def rec(scenario, controller, seed, tts, tt):
        return dict(status='ok', scenario=scenario, controller=controller, seed=seed,
                    metrics=dict(tts_veh_h=tts, travel_time_min=tt))
    records = []
    for seed, base in ((1, 100.0), (2, 200.0), (3, 300.0)):
        records += [rec('high', 'none', seed, base, 10.0),
                    # -10 %, -9 %, -11 %: the interval lies below 0
                    rec('high', 'ql_coordinated', seed, base * (0.9 + (seed - 2) * -0.01), 9.0),
                    rec('high', 'feedback', seed, base * 0.95, 8.5),   # better T_t
                    rec('high', 'ql_uncoordinated', seed, base * 0.95, 9.5),
                    rec('moderate', 'none', seed, base, 10.0),
                    rec('moderate', 'ql_coordinated', seed, base * 1.02, 10.0)]
    records.append(rec('high', 'ql_coordinated', 4, 1.0, 1.0))   # no none: not paired
    lines = report.bar_lines(records)
    rows = {tuple(c.strip() for c in line.split('|')[1:3]): line.split('|')[3:-1]
            for line in lines if line.startswith('| high') or line.startswith('| moderate')}
    n, tts, tt, verdict = (c.strip() for c in rows[('high', 'none')])
    assert n == '3' and tts.startswith('-10.0 ± ') and tt == '-10.0 ± 0.0' and verdict == 'yes'
    # ci of (-9, -10, -11) %: s = 1, t(0.975, 2) = 4.303 -> 2.5
    assert tts == '-10.0 ± 2.5'
    assert [c.strip() for c in rows[('high', 'feedback')]] == ['3', '-5.3 ± 2.6', '+5.9 ± 0.0',
                                                              'no']
    assert rows[('high', 'ql_uncoordinated')][-1].strip() == 'yes'
    assert [c.strip() for c in rows[('moderate', 'none')]] == ['3', '+2.0 ± 0.0', '+0.0 ± 0.0',
                                                              'no']
    assert ('moderate', 'feedback') not in rows
    # the header names the gain scenarios that ran
    assert 'the interval lies below 0 in high and the mean' in lines[0]
    assert report.bar_lines([rec('high', 'none', 1, 1.0, 1.0)]) == []
    # high_recurrent is held to the bar as high is
    runs = (('none', 10.0), ('ql_coordinated', 9.0))
    recurrent = report.bar_lines([rec('high_recurrent', c, seed, v * seed, v * seed)
                                  for seed in (1, 2) for c, v in runs])
    assert 'below 0 in high_recurrent and' in recurrent[0]
    assert recurrent[-1].split('|')[-2].strip() == 'yes'
    # a rival that did not run gets no row
    alone = report.bar_lines([rec('high', 'none', 1, 1.0, 1.0),
                              rec('high', 'ql_coordinated', 1, 0.9, 0.9)])
    assert [line.split('|')[2].strip() for line in alone if line.startswith('| high')] == \
        ['none']
    # one seed has no interval: the gain line is not judged (the main job's said "no" to a
    # 10 % gain)
    assert alone[-1].split('|')[-2].strip() == 'n/a (1 seed: no interval)'


def test_entry_lines_count_the_time_before_the_upstream_zone():
    def rec(controller, seed, tt, mainline_tts, unfinished=0):
        return dict(status='ok', scenario='high', controller=controller, seed=seed,
                    metrics=dict(tts_veh_h=100.0, travel_time_min=tt, vehicles=50,
                                 unfinished=unfinished,
                                 tts_by_class_veh_h=dict(mainline=mainline_tts, onramp=1.0)))
    # none: T_e = 60 x 10 / 50 = 12 min (2 min before the zone); the agent's T_t is 10 %
    # lower, but its T_e 12.6 min is 5 % higher: 1.6 min more before the zone
    records = [r for seed in (1, 2) for r in (rec('none', seed, 10.0, 10.0),
                                               rec('ql_coordinated', seed, 9.0, 10.5))]
    assert report.metric_value(records[0]['metrics'], report.ENTRY_KEY) == pytest.approx(12.0)
    lines = report.entry_lines(records)
    assert lines[2].startswith('| scenario | against | seeds | T_t (%) | T_e (%)')
    cells = [c.strip() for c in lines[-1].split('|')[1:-1]]
    assert cells == ['high', 'none', '2', '-10.0 ± 0.0', '+5.0 ± 0.0', '+1.60 ± 0.00']
    # an unfinished trip leaves the mainline class and N_v apart: no T_e for that run
    records.append(rec('none', 3, 10.0, 10.0, unfinished=4))
    records.append(rec('ql_coordinated', 3, 9.0, 10.5))
    assert math.isnan(report.metric_value(records[-2]['metrics'], report.ENTRY_KEY))
    cells = [c.strip() for c in report.entry_lines(records)[-1].split('|')[1:-1]]
    assert cells[2] == '2' and cells[3].startswith('-10.0 ± ')
    assert report.entry_lines([rec('none', 1, 10.0, 10.0)]) == []


def test_mean_ci_hand_computed():
    m, ci, n = report.mean_ci([1.0, 2.0, 3.0])
    # s = 1, t(0.975, 2) = 4.303: 4.303 / sqrt(3)
    assert (m, n) == (2.0, 3) and ci == pytest.approx(4.303 / math.sqrt(3))
    m, ci, n = report.mean_ci([5.0, float('nan')])
    assert (m, n) == (5.0, 1) and math.isnan(ci)
    assert report.t975(1) == 12.706 and report.t975(40) == pytest.approx(2.021, abs=2e-3)
    assert report.t975(120) == pytest.approx(1.980, abs=1e-3)


def test_pct_change():
    assert report.pct_change(9.0, 10.0) == pytest.approx(-10.0)
    assert math.isnan(report.pct_change(1.0, 0.0))


def _record(scenario, controller, seed, tt):
    return dict(status='ok', scenario=scenario, controller=controller, seed=seed,
                metrics=dict(travel_time_min=tt, stops=1.0, co2_g_per_veh_km=200.0,
                             onramp_queue_m=0.0, arterial_queue_m=10.0, vehicles=100))


def test_no_percentage_against_a_reference_that_shows_as_zero():
    recs = [_record('high', 'none', 1, 12.0), _record('high', 'alinea', 1, 12.0)]
    recs[0]['metrics']['onramp_queue_m'] = 0.004     # shows as 0.0 m
    recs[1]['metrics']['onramp_queue_m'] = 9.0
    s = report.summarise(recs)
    assert s['high']['alinea']['onramp_queue_m']['pct_vs_none'] > 1000  # kept in the JSON
    row = next(l for l in report.markdown(s).splitlines() if l.startswith('| alinea |'))
    assert '| 9.0 |' in row and '| 10.0 (+0 %) |' in row   # w_o without %, w_a with it
    # the plots show what the tables show
    w_o, w_a = s['high']['alinea']['onramp_queue_m'], s['high']['alinea']['arterial_queue_m']
    assert math.isnan(report.shown_pct(w_o, s['high']['none']['onramp_queue_m'], 1))
    assert report.shown_pct(w_a, s['high']['none']['arterial_queue_m'], 1) == 0.0



def test_the_cohort_table_says_how_an_unfinished_vehicle_counts_when_there_is_one():
    heading = 'Every vehicle of the measurement window counted'
    recs = [_record('quick', 'none', 1, 12.0)]
    recs[0]['metrics'].update(tts_veh_h=100.0, unfinished=0)
    line = next(x for x in report.markdown(report.summarise(recs)).splitlines()
                if x.startswith(heading))
    assert line.endswith('(the complete cohort; TTS and delay in veh-h):')
    recs[0]['metrics']['unfinished'] = 807      # a run that ended before they left
    line = next(x for x in report.markdown(report.summarise(recs)).splitlines()
                if x.startswith(heading))
    assert "counts until the run's end: a longer cooldown_max_s lets each finish" in line

def test_summary_tables_csv_json():
    recs = [_record('high', 'none', 1, 12.0), _record('high', 'none', 2, 14.0),
            _record('high', 'feedback', 1, 11.0), _record('high', 'feedback', 2, 12.0),
            dict(status='failed', scenario='high', controller='feedback', seed=3)]
    s = report.summarise(recs)
    fb = s['high']['feedback']
    assert fb['seeds'] == [1, 2]
    assert fb['travel_time_min']['mean'] == 11.5
    assert fb['travel_time_min']['pct_vs_none'] == pytest.approx(100 * (11.5 - 13) / 13)
    assert fb['travel_time_min']['ci95'] == pytest.approx(12.706 * math.sqrt(0.5) / math.sqrt(2))
    md = report.markdown(s)
    assert '| feedback | 2 | 11.50 ± 6.35 (-12 %) |' in md
    assert 'Paper, Table IV' in md and '| feedback | 11.7 (-3 %) |' in md
    assert 'VISSIM' in md and 'SUMO' in md
    rows = list(csv.DictReader(io.StringIO(report.csv_text(s))))
    tt = [r for r in rows if r['controller'] == 'feedback' and r['metric'] == 'travel_time_min']
    assert float(tt[0]['mean']) == 11.5 and float(tt[0]['paper']) == 11.7
    data = json.loads(report.json_text(s, dict(command='x')))
    assert data['results']['high']['none']['travel_time_min']['pct_vs_none'] == 0.0
    assert data['paper']['high']['ql_coordinated']['travel_time_min'] == 11.3


def test_paired_differences_use_the_seeds_both_controllers_ran():
    # none: 12, 14, 20 (seeds 1-3); alinea: 12.5, 14.5 on seeds 1-2 (seed 3 failed)
    recs = [_record('high', 'none', 1, 12.0), _record('high', 'none', 2, 14.0),
            _record('high', 'none', 3, 20.0), _record('high', 'alinea', 1, 12.5),
            _record('high', 'alinea', 2, 14.5),
            dict(status='failed', scenario='high', controller='alinea', seed=3)]
    s = report.summarise(recs)
    pair = s['high']['alinea']['travel_time_min']['paired_vs_none']
    # the differences are 0.5 and 0.5: no spread, so a zero half-width over 2 seeds
    assert (pair['mean'], pair['ci95'], pair['n']) == (0.5, 0.0, 2)
    # unpaired, the same runs look like a 13 % cut (13.5 against 15.33 min)
    assert s['high']['alinea']['travel_time_min']['pct_vs_none'] < -10
    md = report.markdown(s)
    assert 'Paired by seed' in md
    assert '| alinea | 2 | +0.50 ± 0.00 | +0.00 ± 0.00 |' in md
    rows = list(csv.DictReader(io.StringIO(report.csv_text(s))))
    tt = {r['controller']: r for r in rows if r['metric'] == 'travel_time_min'}
    assert float(tt['alinea']['paired_diff_vs_none']) == 0.5
    assert tt['none']['paired_diff_vs_none'] == ''
    # without a no-control row there is nothing to pair with
    alone = report.summarise(recs[3:5])
    assert 'paired_vs_none' not in alone['high']['alinea']['travel_time_min']
    assert 'Paired by seed' not in report.markdown(alone)


def test_the_tables_show_the_vehicles_left_waiting_to_enter():
    recs = [_record('high', 'none', 1, 12.0), _record('high', 'none', 2, 14.0)]
    recs[0]['pending_at_end'], recs[1]['pending_at_end'] = 0, 30
    s = report.summarise(recs)
    assert s['high']['none']['pending_at_end']['mean'] == 15.0
    md = report.markdown(s)
    assert '| N_v | waiting |' in md and '| 100 | 15 |' in md
    rows = list(csv.DictReader(io.StringIO(report.csv_text(s))))
    assert [float(r['mean']) for r in rows if r['metric'] == 'pending_at_end'] == [15.0]


def test_the_demand_window_queues_are_shown_only_where_every_record_holds_its_series():
    def series(ramp_m):
        # ramp 1: 99 m in the warm-up (to 600 s), ramp_m and then 2 ramp_m in the demand
        # window (the last cycle ends at its end, 2400 s), 0 in the cool-down
        return dict(onramp={'1': [[600.0, 99.0], [630.0, ramp_m], [2400.0, 2 * ramp_m],
                                  [2430.0, 0.0]]},
                    approach={'1N': [[600.0, 99.0], [630.0, 4.0], [2430.0, 0.0]]})

    recs = [_record('high', 'none', 1, 12.0), _record('high', 'alinea', 1, 12.0),
            _record('moderate', 'none', 1, 10.0)]          # made before the series were kept
    for r, ramp_m in zip(recs, (10.0, 30.0)):
        r.update(warmup_s_used=600.0, duration_s_used=2400.0, queue_series=series(ramp_m))
    s = report.summarise(recs)
    assert s['high']['alinea']['onramp_queue_demand_m']['mean'] == 45.0   # (30 + 60) / 2
    assert s['high']['none']['arterial_queue_demand_m']['mean'] == 4.0
    assert 'onramp_queue_demand_m' not in s['moderate']['none']
    md = report.markdown(s)
    high, moderate = md.split('### high')[1].split('### moderate')
    assert '| w_a (m) | w_o demand (m) | w_a demand (m) | N_v |' in high
    assert '| 0.0 | 10.0 (+0 %) | 45.0 (+200 %) | 4.0 (+0 %) | 100 |' in high
    assert 'demand (m)' not in moderate                    # per scenario
    assert 'w_o demand and w_a demand only up to the end of the demand' in md
    rows = list(csv.DictReader(io.StringIO(report.csv_text(s))))
    assert [float(r['mean']) for r in rows if r['metric'] == 'onramp_queue_demand_m'] == [
        15.0, 45.0]
    del recs[1]['queue_series']          # one record of the scenario without its series
    s = report.summarise(recs)
    md = report.markdown(s)
    assert 'demand (m)' not in md and 'w_o demand and' not in md
    assert 'onramp_queue_demand_m' not in report.csv_text(s)
    assert 'onramp_queue_demand_m' not in report.json_text(s, {})


# -- bad input: errors before any run --------------------------------------------------------

def _missing_table():
    from ftc_ros.baselines.uncoordinated import load_uncoordinated
    return load_uncoordinated(os.devnull + '_no_such_folder')


@pytest.mark.parametrize('scenario,controller,registry,match', [
    ('moderate', 'bogus', None, "unknown controller 'bogus'"),
    ('nowhere', 'none', None, "unknown scenario 'nowhere'"),
    ('moderate', 'ql_uncoordinated', {'none': NoControl, 'ql_uncoordinated': _missing_table},
     'qtable_uncoordinated_vsl.npz'),
])
def test_bad_input_fails_before_any_run(tmp_path, scenario, controller, registry, match):
    with pytest.raises(EvaluationError, match=match):
        evaluate(grid([scenario], ['none', controller], [1]), cache_dir=tmp_path,
                 registry=registry)
    assert not any(tmp_path.iterdir())


def test_cli_bad_input_exit_2(tmp_path, capsys):
    assert main(['--controller', 'bogus', '--seeds', '1', '--out', str(tmp_path / 'o'),
                 '--cache-dir', str(tmp_path / 'c')]) == 2
    assert 'bogus' in capsys.readouterr().err
    assert main(['--seeds', '3-1', '--out', str(tmp_path / 'o')]) == 2
    broken = tmp_path / 'broken.yaml'
    broken.write_text('simulation: [1\n')
    assert main(['--scenarios-file', str(broken), '--seeds', '1',
                 '--out', str(tmp_path / 'o')]) == 2
    assert f'{broken}: malformed YAML' in capsys.readouterr().err
    for flags, what in ((['--duration-override', '-5'], '--duration-override must be'),
                        (['--warmup-override', 'nan'], '--warmup-override must be'),
                        (['--warmup-override', '900'], 'smoke: a warm-up of 900 s is not below'),
                        (['--duration-override', '100'], 'smoke: a warm-up of 120 s is not'),
                        (['--section', '0'], "--section 0: the scenarios' networks have "
                                             'smoke 1 sections'),
                        # a section no network has ran everything, then plotted nothing
                        (['--section', '99'], "--section 99: the scenarios' networks")):
        assert main(['--scenario', 'smoke', '--seeds', '1', '--out', str(tmp_path / 'o'),
                     '--cache-dir', str(tmp_path / 'c')] + flags) == 2
        assert what in capsys.readouterr().err
    afile = tmp_path / 'afile'
    afile.write_text('')
    for flag in ('--out', '--cache-dir'):
        assert main(['--scenario', 'smoke', '--seeds', '1', '--out', str(tmp_path / 'o'),
                     '--cache-dir', str(tmp_path / 'c'), flag, str(afile)]) == 2
        assert f'{flag} {afile} cannot be made' in capsys.readouterr().err
    assert not (tmp_path / 'o').exists() and not (tmp_path / 'c').exists()


# -- real SUMO --------------------------------------------------------------------------------

@pytest.mark.requires_sumo
@pytest.mark.slow
def test_tiny_evaluation_tables_png_and_cache(tmp_path, capsys, monkeypatch, corridor_net):
    out, cache = tmp_path / 'out', tmp_path / 'cache'
    args = ['--scenario', 'moderate', '--controller', 'none', '--controller', 'alinea',
            '--seeds', '1-2', '--duration-override', '720', '--warmup-override', '0',
            '--workers', '2', '--out', str(out), '--cache-dir', str(cache), '--no-progress']
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert '| none | 2 |' in printed and '| alinea | 2 |' in printed
    for name in ('results.md', 'results.csv', 'results.json', 'runs.json',
                 'density_moderate.png', 'improvements.png'):
        assert (out / name).stat().st_size > 0
    assert (out / 'density_moderate.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    data = json.loads((out / 'results.json').read_text())
    tt = data['results']['moderate']['none']['travel_time_min']
    ran = json.loads((out / 'runs.json').read_text())
    a, b = (r['metrics']['travel_time_min'] for r in ran if r['controller'] == 'none')
    # the mean of the two runs, and t(0.975, 1) s / sqrt(2) with s = |a - b| / sqrt(2)
    assert tt['n'] == 2 and tt['mean'] == pytest.approx((a + b) / 2)
    assert tt['ci95'] == pytest.approx(12.7062 * abs(a - b) / 2, rel=1e-4)
    rows = list(csv.DictReader(io.StringIO((out / 'results.csv').read_text())))
    assert {r['controller'] for r in rows} == {'none', 'alinea'}
    runs = json.loads((out / 'runs.json').read_text())
    assert sorted((r['controller'], r['seed']) for r in runs) == [
        ('alinea', 1), ('alinea', 2), ('none', 1), ('none', 2)]
    assert all(r['status'] == 'ok' and '4' in r['density_series'] for r in runs)
    for r in runs:     # the record's queue series give its w_o and w_a (after the warm-up)
        after = lambda s: [q for t, q in s if t > r['warmup_s_used']]   # noqa: E731
        ramps = [after(s) for s in r['queue_series']['onramp'].values()]
        approaches = [after(s) for s in r['queue_series']['approach'].values()]
        assert len(ramps) == 5 and len(approaches) == 28
        assert r['metrics']['onramp_queue_m'] == pytest.approx(
            sum(sum(q) / len(q) for q in ramps) / len(ramps), abs=1e-3)
        assert r['metrics']['arterial_queue_m'] == pytest.approx(
            sum(sum(q) / len(q) for q in approaches) / len(approaches), abs=1e-3)
    assert len(list(cache.glob('*.json'))) == 4
    umask = os.umask(0o022)
    os.umask(umask)
    assert {(out / n).stat().st_mode & 0o777 for n in ('results.md', 'runs.json')} == \
        {0o666 & ~umask}                                 # not mkstemp's 0600
    assert {p.stat().st_mode & 0o777 for p in cache.glob('*.json')} == {0o666 & ~umask}
    # Resumable: a second call runs nothing and gives the same records.
    again = evaluate(grid(['moderate'], ['none', 'alinea'], [1, 2], duration_s=720,
                          warmup_s=0), cache_dir=cache)
    assert (again.ran, again.cached) == (0, 4)
    assert [r['metrics'] for r in again.records] == [r['metrics'] for r in runs]
    # Read-only records (a folder of scenario folders, like docs/results): found there,
    # not run, and nothing written to them; new runs go to the cache.
    shelf = tmp_path / 'shelf'
    (shelf / 'moderate').mkdir(parents=True)
    for path in cache.glob('*.json'):
        path.rename(shelf / 'moderate' / path.name)
    empty = tmp_path / 'empty'
    read = evaluate(grid(['moderate'], ['none', 'alinea'], [1, 2], duration_s=720,
                         warmup_s=0), cache_dir=empty, records=[shelf])
    assert (read.ran, read.cached) == (0, 4) and not empty.exists()
    assert [r['metrics'] for r in read.records] == [r['metrics'] for r in runs]
    assert main(['--scenario', 'moderate', '--controller', 'none', '--seeds', '1',
                 '--out', str(tmp_path / 'out_bad'), '--no-progress',
                 '--records', str(tmp_path / 'nowhere')]) == 2
    assert '--records' in capsys.readouterr().err
    for path in (shelf / 'moderate').glob('*.json'):
        path.rename(cache / path.name)
    # Another scenarios.yaml (here drivers with a longer time gap): its own keys, a new
    # run, other results; the file is named in the results' metadata.
    import yaml

    from ftc_contracts.config import config_path
    data = yaml.safe_load(config_path('scenarios.yaml').read_text())
    data['vehicle']['tau'] = 1.3
    other = tmp_path / 'scenarios_tau.yaml'
    other.write_text(yaml.safe_dump(data))
    out2 = tmp_path / 'out2'
    assert main(['--scenario', 'moderate', '--controller', 'none', '--seeds', '1',
                 '--duration-override', '720', '--warmup-override', '0', '--out', str(out2),
                 '--cache-dir', str(cache), '--no-progress',
                 '--scenarios-file', str(other)]) == 0
    meta = json.loads((out2 / 'results.json').read_text())['meta']
    assert (meta['ran'], meta['cached'], meta['scenarios_file']) == (1, 0, str(other))
    run2 = json.loads((out2 / 'runs.json').read_text())[0]
    shipped_run = next(r for r in runs if (r['controller'], r['seed']) == ('none', 1))
    assert run2['key'] != shipped_run['key'] and run2['metrics'] != shipped_run['metrics']
    # An evaluation into the same folder whose every run fails leaves it as it was.
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    import functools

    import ftc_eval.cli
    monkeypatch.setattr(ftc_eval.cli, 'evaluate', functools.partial(evaluate,
                                                                     registry=REGISTRY))
    assert main(['--scenario', 'moderate', '--controller', 'crashy', '--seeds', '2',
                 '--duration-override', '60', '--warmup-override', '0', '--out', str(out),
                 '--cache-dir', str(cache), '--no-progress']) == 1
    err = capsys.readouterr().err
    assert 'boom in seed 2' in err and f'no run succeeded; {out} is left as it was' in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    monkeypatch.undo()
    # One that succeeds there with fewer figures removes the earlier ones (they would mix).
    assert main(['--scenario', 'moderate', '--controller', 'alinea', '--seeds', '1',
                 '--duration-override', '720', '--warmup-override', '0', '--out', str(out),
                 '--cache-dir', str(cache), '--no-progress']) == 0
    err = capsys.readouterr().err
    assert f'removed 1 figure(s) of an earlier evaluation in {out}' in err
    assert not (out / 'time_space_moderate_none.png').exists()


REGISTRY = {'none': NoControl, 'crashy': Crashy}


def test_a_calibrated_cycle_model_is_part_of_the_run_key_and_checked_after_each_run(
        tmp_path, monkeypatch):
    # calibrate_signals rewrites config/cycle_model.yaml, which a scenario with
    # `cycle_model: calibrated` reads: runs made with another model were cached under the
    # same key, and later evaluations got them, with no warning
    import dataclasses

    from ftc_contracts.config import config_path
    from ftc_eval import harness
    book = load_scenarios()
    calibrated = dataclasses.replace(book, settings=dataclasses.replace(
        book.settings, cycle_model='calibrated'))
    model = tmp_path / 'cycle_model.yaml'
    model.write_text(config_path('cycle_model.yaml').read_text())
    monkeypatch.setattr(harness, 'cycle_model_file',
                        lambda name: None if name == 'paper' else model)
    spec = RunSpec('moderate', 'none', 1)
    common = common_digests(None, calibrated)
    key = run_key(spec, calibrated, {}, common)
    record = dict(status='ok', key=key, controller='none')
    assert harness.unchanged_files(record, common, common_digests(None, calibrated)) is record
    model.write_text(model.read_text() + '\n# refitted\n')
    assert run_key(spec, calibrated, {}, common_digests(None, calibrated)) != key
    failed = harness.unchanged_files(record, common, common_digests(None, calibrated))
    assert failed['status'] == 'failed' and 'cycle_model.yaml changed' in failed['error']
    # the paper's model reads no file: the keys of its runs (docs/results) are unchanged
    assert common_digests(None, book) == common_digests()


def test_a_second_evaluation_into_the_same_folder_is_refused(tmp_path, capsys):
    # the default --out is ./evaluation: two evaluations from one folder mixed their tables
    # and removed each other's figures; the folder held through another spelling (a
    # symlink) is the same folder
    from ftc_contracts.files import hold_file
    out = tmp_path / 'evaluation'
    (tmp_path / 'same').symlink_to(out)
    with hold_file(tmp_path / 'same', '--out', 'another evaluate', folder=True):
        assert main(['--scenario', 'smoke', '--controller', 'none', '--seeds', '1', '--out',
                     str(out), '--cache-dir', str(tmp_path / 'c'), '--no-progress']) == 2
    assert f'--out: {out} is held by another evaluate' in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / 'c').exists()


@pytest.mark.parametrize('args, what', [
    ((-1,), 'seed must be in [0, 2**31)'),
    ((2 ** 31,), 'seed must be in [0, 2**31)'),
    ((1, math.nan), '--duration-override must be'),
    ((1, 0.5), '--duration-override must be'),
    ((1, 720.0, -1.0), '--warmup-override must be'),
    ((1, None, math.inf), '--warmup-override must be'),
])
def test_a_runspec_no_run_could_use_is_refused(args, what):
    with pytest.raises(EvaluationError, match=re.escape(what)):
        RunSpec('moderate', 'none', *args)


def test_evaluate_refuses_a_warmup_not_below_the_duration_before_any_run(tmp_path):
    # moderate's own warm-up is 600 s: a 300 s duration leaves no cohort; nothing is run
    specs = [RunSpec('moderate', 'none', 1), RunSpec('moderate', 'none', 1, 300.0)]
    with pytest.raises(EvaluationError, match='moderate: a warm-up of 600 s is not below a '
                                              'duration of 300 s'):
        evaluate(specs, cache_dir=tmp_path / 'cache', registry=REGISTRY)
    assert not (tmp_path / 'cache').exists()


@pytest.mark.requires_sumo
@pytest.mark.slow
def test_crashing_runs_are_reported_with_seed_and_do_not_stop_the_rest(tmp_path,
                                                                       corridor_net):
    specs = [RunSpec('moderate', 'crashy', s, 60.0, 0.0) for s in (1, 2, 3)]
    result = evaluate(specs, workers=1, cache_dir=tmp_path, registry=REGISTRY)
    status = {r['seed']: r['status'] for r in result.records}
    assert status == {1: 'ok', 2: 'failed', 3: 'failed'}
    errors = {r['seed']: r['error'] for r in result.failed}
    assert 'boom in seed 2' in errors[2]
    assert 'worker process died' in errors[3]
    assert len(list(tmp_path.glob('*.json'))) == 1      # failed runs are not cached


@pytest.mark.requires_sumo
def test_a_run_whose_controller_files_changed_meanwhile_is_not_cached(tmp_path):
    # the agent config is rewritten after the first run's record (a table trained over the
    # shipped one during an evaluation is the same case): the second run may have read
    # either file, so it is reported failed and not cached under the first file's key
    from ftc_contracts.config import config_path
    variant = tmp_path / 'A.yaml'
    variant.write_text(config_path('agent.yaml').read_text(encoding='utf-8'),
                       encoding='utf-8')
    specs = [RunSpec('smoke', 'ql_coordinated', s, 120.0, 60.0) for s in (1, 2)]

    def rewrite(_record):
        with open(variant, 'a', encoding='utf-8') as f:
            f.write('# changed\n')
    result = evaluate(specs, workers=1, cache_dir=tmp_path / 'cache', agent_config=variant,
                      on_record=rewrite)
    first, second = result.records
    assert first['status'] == 'ok'
    assert second['status'] == 'failed'
    assert second['error'].startswith('agent.yaml changed during the evaluation')
    assert len(list((tmp_path / 'cache').glob('*.json'))) == 1


@pytest.mark.parametrize('scenario,controller', [('moderate', 'none'),
                                                 ('high_incident', 'ql_coordinated'),
                                                 ('high', 'feedback')])
def test_the_committed_records_are_the_keys_of_the_shipped_config(scenario, controller):
    # docs/results holds the records every table of docs/RESULTS.md is reprinted from
    # (`evaluate --records docs/results`): a change to the settings' dataclasses, the
    # config files or the controllers' inputs that moves the run keys would make that
    # command run everything again.
    records = Path(__file__).resolve().parent.parent / 'docs' / 'results'
    key = run_key(RunSpec(scenario, controller, 1), load_scenarios(),
                  controller_inputs(controller, None), common_digests())
    hit = records_read([records], key)
    assert hit is not None, f'no record {key} for {scenario}/{controller}/seed 1'
    assert hit['status'] == 'ok'


@pytest.mark.parametrize('change, says', [
    (lambda r: [], 'a JSON list, not a record'),
    (lambda r: dict(r, metrics=None), "it has no 'metrics' object"),
    (lambda r: dict(r, metrics=dict(r['metrics'], tts_veh_h=-1e9)),
     'metrics.tts_veh_h is -1000000000.0, not a finite number >= 0'),
    (lambda r: dict(r, metrics=dict(r['metrics'], stops='many')),
     "metrics.stops is 'many', not a number"),
    (lambda r: dict(r, seed=5), 'its seed is 5, where its key is the run of seed 1'),
])
def test_a_damaged_record_is_named_and_its_run_made_again(tmp_path, capsys, change, says):
    # evaluate --records raised AttributeError or TypeError on such a record, or reported
    # it as it stood (a negative TTS; seed 5 under seed 1's key)
    from ftc_eval.harness import records_read
    records = Path(__file__).resolve().parent.parent / 'docs' / 'results'
    spec = RunSpec('high', 'none', 1)
    key = run_key(spec, load_scenarios(), controller_inputs('none', None), common_digests())
    good = records_read([records], key, spec)
    (tmp_path / 'high').mkdir()
    path = tmp_path / 'high' / f'{key}.json'
    path.write_text(json.dumps(change(good)))
    assert records_read([tmp_path], key, spec) is None
    assert capsys.readouterr().err == (f'evaluate: warning: {path}: a damaged record, '
                                       f'{says}; its run is made again\n')


def test_a_seed_given_twice_is_run_and_counted_once():
    specs = grid(['high', 'high'], ['none', 'feedback', 'none'], [2, 1, 2])
    assert [(s.scenario, s.controller, s.seed) for s in specs] == [
        ('high', 'none', 2), ('high', 'feedback', 2), ('high', 'none', 1),
        ('high', 'feedback', 1)]
    recs = [_record('high', 'none', 1, 12.0), _record('high', 'none', 1, 14.0)]
    row = report.summarise(recs)['high']['none']
    assert row['seeds'] == [1] and row['travel_time_min']['mean'] == 14.0   # the last


def _children(pid: int, command: bytes = b'') -> set[int]:
    """The pids whose parent is ``pid`` and whose command line holds ``command`` (Linux
    /proc)."""
    out = set()
    for stat in Path('/proc').glob('[0-9]*/stat'):
        try:
            fields = stat.read_text().rsplit(')', 1)[1].split()
            if int(fields[1]) == pid and command in (stat.parent / 'cmdline').read_bytes():
                out.add(int(stat.parent.name))
        except OSError:
            continue
    return out


def _evaluation_in_its_runs(tmp_path, **popen):
    """An ``evaluate`` of 2 corridor runs on 2 workers, started, its workers in their runs:
    (the process, its workers' pids)."""
    import subprocess
    import sys
    import time
    evaluate = Path(sys.executable).with_name('evaluate')
    popen.setdefault('stderr', subprocess.DEVNULL)
    proc = subprocess.Popen([str(evaluate), '--scenario', 'moderate', '--controller', 'none',
                             '--seeds', '1-2', '--workers', '2', '--no-cache', '--no-progress',
                             '--out', str(tmp_path / 'out'), '--cache-dir', str(tmp_path / 'c')],
                            stdout=subprocess.DEVNULL, **popen)
    deadline = time.monotonic() + 60
    workers: set[int] = set()
    while len(workers) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
        workers = _children(proc.pid, b'spawn_main')   # not the resource tracker
    assert len(workers) >= 2, 'the workers never started'
    time.sleep(3.0)                    # the workers in their runs
    return proc, workers


@pytest.mark.requires_sumo
@pytest.mark.skipif(not Path('/proc/self/stat').exists(), reason='needs Linux /proc')
def test_an_evaluation_killed_by_sigterm_leaves_no_worker_running(tmp_path, corridor_net):
    # `kill PID`, `timeout` or a scheduler signals the parent alone: its workers must not
    # simulate on (they did: each ran its corridor run to the end, a minute or more, on
    # cores thought free)
    import signal
    import time
    proc, workers = _evaluation_in_its_runs(tmp_path)
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=30)

    def running() -> set[int]:
        out = set()
        for pid in workers:
            try:
                state = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
            except OSError:
                continue
            if state != 'Z':
                out.add(pid)
        return out
    deadline = time.monotonic() + 10
    while running() and time.monotonic() < deadline:
        time.sleep(0.2)
    alive = running()
    for pid in alive:                  # not left to the rest of the suite
        os.kill(pid, signal.SIGKILL)
    assert not alive, f'workers {sorted(alive)} outlived their evaluation'


@pytest.mark.requires_sumo
@pytest.mark.skipif(not Path('/proc/self/stat').exists(), reason='needs Linux /proc')
def test_ctrl_c_ends_an_evaluation_and_its_workers_with_one_line(tmp_path, corridor_net):
    # the terminal signals the whole process group: the parent and each worker printed a
    # KeyboardInterrupt traceback
    import signal
    import subprocess
    # as from a terminal: SIGINT at its default (a suite run as a background job ignores
    # it, and a process that inherits that ignores Ctrl-C, as it should)
    proc, _ = _evaluation_in_its_runs(
        tmp_path, stderr=subprocess.PIPE, text=True, start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert 'Traceback' not in err and err.strip().splitlines()[-1] == (
        'evaluate: interrupted; the runs that had finished are cached, and the same command '
        'goes on from them')


def test_a_console_script_stopped_by_ctrl_c_says_so_in_one_line(capsys):
    from ftc_contracts.processes import stops_on_ctrl_c

    @stops_on_ctrl_c('tool', '; its table is saved')
    def main(argv=None):
        """The tool."""
        raise KeyboardInterrupt
    assert main([]) == 130 and main.__doc__ == 'The tool.'
    assert capsys.readouterr().err == 'tool: interrupted; its table is saved\n'


def test_the_tables_and_the_bar_of_docs_results_are_those_of_the_committed_records():
    # docs/RESULTS.md quotes `evaluate --seeds 1-10` as printed; its records are committed
    # (docs/results). Summarised again, the 200 runs of the shipped configuration give every
    # row of its tables, of the bar and of the T_e table, digit for digit.
    from ftc_eval.harness import DEFAULT_CONTROLLERS, DEFAULT_SCENARIOS
    root = Path(__file__).resolve().parent.parent
    book, common = load_scenarios(), common_digests()
    inputs = {c: controller_inputs(c, None) for c in DEFAULT_CONTROLLERS}
    records = []
    for seed in range(1, 11):
        for scenario in DEFAULT_SCENARIOS:
            for controller in DEFAULT_CONTROLLERS:
                hit = records_read([root / 'docs' / 'results'], run_key(
                    RunSpec(scenario, controller, seed), book, inputs[controller], common))
                assert hit is not None, (scenario, controller, seed)
                records.append(hit)
    doc = (root / 'docs' / 'RESULTS.md').read_text()
    tables = report.markdown(report.summarise(records), descriptions={
        s: book.get(s).description for s in DEFAULT_SCENARIOS})
    rows = [line for line in tables.splitlines() if line.startswith('|')]
    rows += report.bar_lines(records)[2:] + report.entry_lines(records)[2:]
    assert len(rows) > 150
    assert [row for row in rows if row not in doc] == []


def test_evaluate_writes_over_no_file_of_its_names_that_it_did_not_write(tmp_path, capsys):
    # `--out .` replaced a results.json of the user's own, after hours of runs
    from ftc_eval.cli import OUTPUTS, main
    out = tmp_path / 'mine'
    out.mkdir()
    (out / 'results.json').write_text('{"my": "notes"}')
    assert main(['--scenario', 'smoke', '--controller', 'none', '--seeds', '1',
                 '--out', str(out), '--cache-dir', str(tmp_path / 'c'), '--no-progress']) == 2
    assert (f"--out {out}: results.json: exists and is not an evaluation's results.json (it "
            'is kept') in capsys.readouterr().err
    assert (out / 'results.json').read_text() == '{"my": "notes"}'
    assert not (tmp_path / 'c').exists()                  # refused before any run
    earlier = {'results.md': 'Command: `evaluate` at revision x\n',
               'results.csv': 'scenario,controller,metric,mean\n',
               'results.json': '{"meta": {}, "note": "", "results": {}, "paper": {}}',
               'runs.json': '[]'}
    for name, text in earlier.items():                    # an earlier evaluation's: replaced
        (out / name).write_text(text)
        assert OUTPUTS[name].test(out / name), name
