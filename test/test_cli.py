"""The run_scenario and build_networks command lines."""
import csv
import hashlib
import json

import pytest
import yaml

from ftc_contracts.config import config_path
from sim_ros.cli import build_networks_main, main

METRIC_KEYS = ('travel_time_min', 'stops', 'co2_g_per_veh_km', 'onramp_queue_m',
               'arterial_queue_m')
METRIC_HEADERS = ('T_t (min)', 'stops', 'E (g/veh/km)', 'w_o (m)', 'w_a (m)')


def test_unknown_scenario(capsys):
    assert main(['--scenario', 'nope']) == 2
    err = capsys.readouterr().err
    assert err.startswith('run_scenario: error: ')
    assert str(config_path('scenarios.yaml')) in err
    assert "unknown scenario 'nope'" in err and 'smoke' in err


def test_unknown_controller(capsys):
    assert main(['--scenario', 'smoke', '--controller', 'nope']) == 2
    err = capsys.readouterr().err
    assert "--controller: unknown controller 'nope'" in err
    assert 'known: none' in err


def test_broken_scenarios_file(tmp_path, capsys):
    data = yaml.safe_load(config_path('scenarios.yaml').read_text())
    data['scenarios']['smoke']['duraton_s'] = 60
    path = tmp_path / 'scenarios.yaml'
    path.write_text(yaml.safe_dump(data))
    assert main(['--scenario', 'smoke', '--scenarios-file', str(path)]) == 2
    err = capsys.readouterr().err
    assert f'{path}: scenarios.smoke: unknown key' in err and 'duraton_s' in err


@pytest.mark.parametrize('flag, name', [('--agent-config', 'agent.yaml'),
                                        ('--feedback-config', 'feedback.yaml')])
def test_a_config_file_is_refused_for_no_control(capsys, flag, name):
    assert main(['--scenario', 'smoke', flag, str(config_path(name))]) == 2
    assert capsys.readouterr().err == (f'run_scenario: error: {flag} applies to feedback, alinea, '
                                       'ql_coordinated, ql_uncoordinated, not to '
                                       '--controller none\n')


def test_a_missing_config_file_is_named_with_its_option(tmp_path, capsys):
    for flag in ('--agent-config', '--feedback-config'):
        with pytest.raises(SystemExit) as done:
            main(['--scenario', 'smoke', '--controller', 'feedback', flag,
                  str(tmp_path / 'nope.yaml')])
        assert done.value.code == 2
        assert f'argument {flag}: {tmp_path / "nope.yaml"}: no such file' in \
            capsys.readouterr().err


def test_a_feedback_config_of_ones_own_runs_the_law_with_it(tmp_path, capsys):
    shipped = config_path('feedback.yaml').read_text(encoding='utf-8')
    bad = tmp_path / 'bad.yaml'
    bad.write_text(shipped.replace('critical_density_veh_km_lane: 28.1',
                                   'critical_density_veh_km_lane: nope'), encoding='utf-8')
    assert main(['--scenario', 'smoke', '--controller', 'feedback',
                 '--feedback-config', str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and 'critical_density_veh_km_lane' in err
    low = tmp_path / 'low.yaml'        # a set-point at which ALINEA meters on smoke
    low.write_text(shipped.replace('occupancy_setpoint_percent: 14.3',
                                   'occupancy_setpoint_percent: 3.0'), encoding='utf-8')
    metrics = {}
    for name, extra in (('shipped', []), ('low', ['--feedback-config', str(low)])):
        out = tmp_path / f'{name}.json'
        assert main(['--scenario', 'smoke', '--controller', 'alinea', '--seed', '3',
                     '--json', str(out)] + extra) == 0
        metrics[name] = json.loads(out.read_text())[0]
    assert metrics['shipped']['onramp_queue_m'] == 0.0 < metrics['low']['onramp_queue_m']


@pytest.mark.parametrize('controller', ['none', 'ql_uncoordinated'])
def test_an_output_folder_that_cannot_be_made_is_refused_before_any_run(tmp_path, capsys,
                                                                         controller):
    # a file where the folder should be; with the uncoordinated agent, its --agent-config
    # is taken (the refusal is the folder's)
    (tmp_path / 'file').write_text('')
    extra = ['--agent-config', str(config_path('agent.yaml'))] if controller != 'none' else []
    assert main(['--scenario', 'smoke', '--controller', controller, *extra,
                 '--json', str(tmp_path / 'file' / 'x.json')]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f'run_scenario: error: --json {tmp_path / "file" / "x.json"}: its '
                          'folder cannot be made')
    assert '# smoke, seed' not in err       # no run was made, so none is lost
    assert main(['--scenario', 'smoke', '--json', str(tmp_path)]) == 2     # a folder
    assert capsys.readouterr().err == (f'run_scenario: error: --json {tmp_path}: is a folder, not '
                                        'a file\n')


def test_a_seed_beyond_sumos_range_is_refused_by_name(capsys):
    with pytest.raises(SystemExit):
        main(['--scenario', 'smoke', '--seed', str(2**31)])
    assert "--seed must be in [0, 2**31)" in capsys.readouterr().err


@pytest.mark.requires_sumo
def test_smoke_run_prints_the_table_and_writes_json(tmp_path, capsys):
    out_file = tmp_path / 'metrics.json'
    assert main(['--scenario', 'smoke', '--json', str(out_file)]) == 0
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    assert lines[0].startswith('Scenario smoke: ')
    header, sep, row = lines[1:4]
    assert [c.strip() for c in header.strip('|').split('|')] == \
        ['run', *METRIC_HEADERS, 'N_v']
    assert sep.startswith('|---|')
    cells = [c.strip() for c in row.strip('|').split('|')]
    assert cells[0] == 'none / seed 1'
    assert all(float(c) >= 0 for c in cells[1:])
    assert '# smoke, seed 1:' in captured.err
    (record,) = json.loads(out_file.read_text())
    assert set(METRIC_KEYS) | {'vehicles', 'scenario', 'controller', 'seed'} <= set(record)
    assert 'density_series' not in record
    assert (record['scenario'], record['controller'], record['seed'],
            record['demand_factor'], record['incident']) == ('smoke', 'none', 1, 1.0, False)
    assert record['vehicles'] > 300 and record['vehicles'] == int(cells[6])
    assert record['travel_time_min'] == pytest.approx(float(cells[1]), abs=0.005)
    # free flow on the single-section freeway: 0.6 + 1.0 + 1.6 + 0.6 km at ~100 km/h, 2.3 min
    assert 2.0 < record['travel_time_min'] < 3.5
    # the JSON holds the printed table's values, to the printed digits
    for key, cell in zip(METRIC_KEYS, cells[1:6]):
        digits = len(cell.split('.')[1]) if '.' in cell else 0
        assert f'{record[key]:.{digits}f}' == cell, key
    # free flow, no control: hardly a stop, and a plausible emission rate for a petrol car
    assert record['stops'] < 0.1 and 100 < record['co2_g_per_veh_km'] < 300


@pytest.mark.requires_sumo
def test_cycle_log_has_a_row_per_cycle_with_the_readings_and_commands(tmp_path, capsys):
    assert main(['--scenario', 'smoke', '--controller', 'ql_coordinated',
                 '--cycle-log', str(tmp_path)]) == 0
    err = capsys.readouterr().err
    path = tmp_path / 'cycles_smoke_ql_coordinated_s1.csv'
    assert f'# control cycles: {path}' in err
    with path.open() as f:
        rows = list(csv.DictReader(f))
    times = [float(r['t_s']) for r in rows]
    # one row per 30 s cycle, from the first cycle's end to the run's end
    assert times[0] == 30.0 and all(b - a == 30.0 for a, b in zip(times, times[1:]))
    sections = sorted({int(k.split('_')[1]) for k in rows[0] if k.startswith('density_')})
    assert sections == list(range(1, len(sections) + 1)) and len(sections) >= 1
    warmup_s = 120.0                   # config/scenarios.yaml: smoke
    for r in rows:
        assert all(float(r[f'density_{i}_veh_km']) >= 0 for i in sections)
        if float(r['t_s']) < warmup_s:  # the agent leaves everything as it is
            assert r['upstream_speed_kmh'] == '' and r['speed_limit_1_kmh'] == ''
            continue
        # then it commands the upstream sign and every section: the shipped agent holds
        # on smoke (no evidence in its table, no incident, no merge bottleneck)
        assert float(r['upstream_speed_kmh']) == 100
        for i in sections:
            assert float(r[f'speed_limit_{i}_kmh']) == 100
            assert float(r[f'ramp_red_{i}_s']) == 0 and r[f'lc_advice_{i}'] == '0'
    # the readings are the run's own, cycle by cycle (the same run in process)
    from ftc_ros.registry import CONTROLLERS
    from sim_ros.runner import run_scenario
    alone = run_scenario('smoke', 1, CONTROLLERS['ql_coordinated']())
    assert [r['t_s'] for r in rows] == [f'{c[0].time_s:g}' for c in alone.section_log]
    assert [[r[f'density_{i}_veh_km'] for i in sections] for r in rows] == \
        [[f'{s.density_veh_km:.1f}' for s in c] for c in alone.section_log]
    assert max(float(r['density_1_veh_km']) for r in rows) > 0


def test_build_networks(capsys):
    assert build_networks_main(['isolated_intersection']) == 0
    out = capsys.readouterr().out
    assert out.startswith('isolated_intersection: ')
    assert '(0 sections, 1 intersections)' in out
    assert build_networks_main(['nope']) == 2
    assert "unknown network 'nope'" in capsys.readouterr().err


def _console_scripts() -> list[str]:
    import re
    from pathlib import Path
    text = (Path(__file__).resolve().parent.parent / 'setup.py').read_text()
    return re.findall(r"'(\w+) = [\w.]+:\w+'", text)


@pytest.mark.parametrize('script', _console_scripts())
def test_every_console_script_answers_help_without_starting(script, tmp_path):
    # run in an empty folder: --help must print its usage, exit 0 at once and write nothing
    import subprocess
    import sys
    from pathlib import Path
    exe = Path(sys.executable).with_name(script)
    out = subprocess.run([str(exe), '--help'], cwd=tmp_path, capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    assert 'usage' in out.stdout.lower()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.requires_sumo
def test_the_time_space_field_is_free_flow_in_smoke_and_slow_at_a_closed_lane(tmp_path,
                                                                           capsys):
    # the speed field behind every time-space diagram: about the limit in free flow, and
    # a crawl on the incident's edge while its lane is closed under heavy demand
    import dataclasses
    import math

    from ftc_contracts.control import NoControl
    from sim_ros.runner import RunSetup, run
    from sim_ros.scenario import IncidentSpec, load_scenarios, realise
    assert main(['--scenario', 'smoke', '--time-space', str(tmp_path)]) == 0
    png = tmp_path / 'time_space_smoke_none_s1.png'
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    book = load_scenarios()
    free = run(RunSetup(realise(book.get('smoke'), 1), book), NoControl()).speed_field
    late = [v for row in free.speed_kmh[2:] for v in row if not math.isnan(v)]
    assert len(late) > 50 and 80 <= min(late) and max(late) <= 110
    # the lane closed from minute 2.5 to 7.5 at 1.8 x the demand: a queue stands on the
    # edge before the incident's stretch and grows back; past it the traffic is free
    jammed = dataclasses.replace(book.get('smoke'), incident=IncidentSpec(150.0, 450.0),
                                 demand_factors=(1.8,))
    field = run(RunSetup(realise(jammed, 2), book), NoControl()).speed_field

    def speeds(edge, minutes):
        return [field.speed_kmh[b][field.edges.index(edge)] for b in minutes]
    assert max(speeds('s1_mid_a', range(4, 8))) < 25          # the queue
    assert max(speeds('s1_dec', range(5, 8))) < 40            # grown back upstream
    assert min(speeds('s1_down', range(4, 8))) > 70           # free past the incident
    assert min(speeds('s1_mid_a', range(1, 2))) > 80          # before the closure


def test_runs_on_other_config_files_write_outputs_of_their_own_names(tmp_path):
    shipped = config_path('feedback.yaml').read_text(encoding='utf-8')
    low = tmp_path / 'low.yaml'
    low.write_text(shipped.replace('occupancy_setpoint_percent: 14.3',
                                   'occupancy_setpoint_percent: 3.0'), encoding='utf-8')
    logs = tmp_path / 'cycles'
    for extra in ([], ['--feedback-config', str(low)]):
        assert main(['--scenario', 'smoke', '--controller', 'alinea', '--seed', '3',
                     '--cycle-log', str(logs)] + extra) == 0
    digest = hashlib.sha256(low.read_bytes()).hexdigest()[:8]
    names = sorted(p.name for p in logs.iterdir())
    assert names == [f'cycles_smoke_alinea_low-{digest}_s3.csv', 'cycles_smoke_alinea_s3.csv']
    assert (logs / names[0]).read_text() != (logs / names[1]).read_text()   # it metered


def test_run_scenario_never_writes_its_json_over_a_file_that_is_not_json(tmp_path, capsys):
    from sim_ros.cli import main
    demand = tmp_path / 'demand.yaml'
    demand.write_text('freeway: {}\n')
    assert main(['--scenario', 'smoke', '--json', str(demand)]) == 2
    assert (f'--json {demand}: exists and is not a JSON file (it is kept'
            in capsys.readouterr().err)
    assert demand.read_text() == 'freeway: {}\n'


def test_runs_of_two_corridors_write_outputs_of_their_own_names(tmp_path):
    # two scenarios files of one name (two corridors' scenarios.yaml): one corridor's
    # time-space diagram and cycle log replaced the other's
    from sim_ros.cli import run_label
    a, b = tmp_path / 'a' / 'scenarios.yaml', tmp_path / 'b' / 'scenarios.yaml'
    for path, lanes in ((a, 3), (b, 4)):
        path.parent.mkdir()
        path.write_text(f'# lanes {lanes}\n')
    names = {run_label('quick', 'feedback', p, None, None) for p in (a, b)}
    assert len(names) == 2 and all(n.startswith('quick_feedback_scenarios-') for n in names)
    assert run_label('quick', 'feedback', None, None, None) == 'quick_feedback'
