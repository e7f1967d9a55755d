"""A corridor of one's own: a scenarios file that names its networks file and its demand.

The example of ``config/examples/own_corridor`` (a 4-lane freeway with 3 sections beside 4
intersections) runs with every command that takes ``--scenarios-file``, and no shipped file
is edited (docs/CORRIDOR.md, "Your own corridor").
"""
from __future__ import annotations

import csv
import json
import shutil

import pytest
import yaml

from ftc_contracts.config import ConfigError, config_path
from ftc_eval.harness import common_digests, file_digest
from ftc_eval.report import PAPER_NOTE, markdown, summarise
from ftc_ros.registry import CONTROLLERS
from sim_ros.cli import build_networks_main, main as run_scenario_main
from sim_ros.network import load_network, load_network_spec
from sim_ros.runner import RunSetup, run
from sim_ros.scenario import load_scenarios, realise

EXAMPLE = config_path('examples/own_corridor/scenarios.yaml')
NETWORKS = EXAMPLE.parent / 'networks.yaml'


def test_the_example_keeps_the_shipped_simulation_vehicle_and_incident_model():
    ours = yaml.safe_load(EXAMPLE.read_text())
    shipped = yaml.safe_load(config_path('scenarios.yaml').read_text())
    for block in ('simulation', 'vehicle', 'incident_model'):
        assert ours[block] == shipped[block], block


def test_a_scenarios_file_takes_its_networks_from_the_file_it_names():
    book = load_scenarios(EXAMPLE)
    assert book.networks_file == NETWORKS.resolve()
    assert load_scenarios().networks_file is None
    spec = load_network_spec(book.get('peak').network, book.networks_file)
    assert (len(spec.sections), spec.n_intersections, spec.freeway.lanes) == (3, 4, 4)
    assert [s.onramp for s in spec.sections] == [True, True, False]
    # the run key hashes the book's networks file in place of the shipped one
    digests = common_digests(EXAMPLE, book)
    assert digests['networks.yaml'] == file_digest(NETWORKS)
    assert digests['networks.yaml'] != common_digests()['networks.yaml']


def _example_copy(tmp_path, **changes):
    folder = tmp_path / 'mine'
    shutil.copytree(EXAMPLE.parent, folder)
    data = yaml.safe_load((folder / 'scenarios.yaml').read_text())
    for key, value in changes.items():
        if key == 'network':
            data['scenarios']['quick']['network'] = value
        else:
            data[key] = value
    path = folder / 'scenarios.yaml'
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_a_missing_networks_file_or_an_unknown_network_names_the_file_and_key(tmp_path):
    path = _example_copy(tmp_path, networks_file='nope.yaml')
    with pytest.raises(ConfigError) as e:
        load_scenarios(path)
    assert f'{path}: networks_file: no such file' in str(e.value)
    assert str(path.parent / 'nope.yaml') in str(e.value)
    path = _example_copy(tmp_path / 'b', network='corridor')
    with pytest.raises(ConfigError) as e:
        load_scenarios(path)
    text = str(e.value)
    assert f'{path}: scenarios.quick.network: unknown network' in text
    assert "unknown network 'corridor'" in text and str(path.parent / 'networks.yaml') in text
    assert 'known: three_sections' in text


def test_a_corridor_of_ones_own_is_checked_when_read_not_in_every_run(tmp_path):
    # a scenario with no demand_source would run on the shipped corridor's demand
    path = _example_copy(tmp_path / 'a')
    data = yaml.safe_load(path.read_text())
    del data['scenarios']['quick']['demand_source']
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(ConfigError, match=f'{path}: scenarios.quick: a scenario on a '
                                          'networks file of its own needs a demand_source'):
        load_scenarios(path)
    # a network that cannot be built is refused when the scenarios file is read
    path = _example_copy(tmp_path / 'b')
    networks = path.parent / 'networks.yaml'
    networks.write_text(networks.read_text().replace('[1300, 1700, 1500]', '[1300]'))
    with pytest.raises(ConfigError, match=f'{networks}: networks.three_sections.sections: 3 '
                                          r'sections need at least 3 intersections \(got 2\)'):
        load_scenarios(path)


def test_field_data_on_a_networks_file_of_ones_own_need_their_base(tmp_path):
    path = _example_copy(tmp_path)
    data = yaml.safe_load(path.read_text())
    data['scenarios']['quick']['demand_source'] = {'counts': 'counts.csv',
                                                   'start_time': '07:00', 'end_time': '08:00'}
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    # a file named that is not there: refused by scenario and key, before its content
    with pytest.raises(ConfigError, match=f'{path}: scenarios.quick.demand_source.counts: '
                                          f'{path.parent / "counts.csv"}: no such file'):
        load_scenarios(path)
    (path.parent / 'counts.csv').write_text('')
    with pytest.raises(ConfigError, match=f'{path}: scenarios.quick.demand_source: field data '
                                          'on a networks file of its own need a base'):
        load_scenarios(path)


def test_evaluate_refuses_demand_that_does_not_fit_the_network_before_any_run(tmp_path):
    # an on-ramp flow at intersection 3, whose section has no on-ramp: it would vanish
    from ftc_eval.harness import EvaluationError, RunSpec, evaluate
    path = _example_copy(tmp_path)
    demand = path.parent / 'demand.yaml'
    demand.write_text(demand.read_text().replace(
        '{intersection: 3, eastbound: {east: [240, 30]},',
        '{intersection: 3, eastbound: {onramp: [300, 30], east: [240, 30]},'))
    with pytest.raises(EvaluationError, match=r'--scenario quick: .*demand.yaml: '
                                              r'ramp_terminal: intersection 3: '
                                              r'eastbound.onramp: section 3 has no on-ramp'):
        evaluate([RunSpec('quick', 'none', 1)], cache_dir=tmp_path / 'cache',
                 scenarios_file=path)
    assert not (tmp_path / 'cache').exists() or not any((tmp_path / 'cache').iterdir())


def test_build_networks_builds_the_networks_of_a_file_of_ones_own(capsys):
    assert build_networks_main(['--networks-file', str(NETWORKS)]) == 0
    out = capsys.readouterr().out
    assert out.startswith('three_sections: ') and '(3 sections, 4 intersections)' in out
    assert build_networks_main(['--networks-file', str(NETWORKS), 'corridor']) == 2
    assert "unknown network 'corridor'" in capsys.readouterr().err


@pytest.mark.requires_sumo
def test_a_run_of_the_example_has_its_sections_lanes_and_demand(tmp_path, capsys):
    book = load_scenarios(EXAMPLE)
    plan = realise(book.get('quick'), 2)
    setup = RunSetup(plan, book)
    net = setup.network()
    assert len(net.layout.sections) == 3
    assert {s.lanes for s in net.layout.sections} == {4}
    table = setup.demand_table()
    assert table.offramp_mean_veh_h == (400, 420, 450)
    assert table.freeway_input == (5200, 200) and sorted(table.intersections) == [1, 2, 3, 4]
    result = run(setup, CONTROLLERS['feedback']())
    assert [len(cycle) for cycle in result.section_log] == [3] * len(result.section_log)
    assert result.metrics.vehicles > 0 and result.metrics.travel_time_min > 0
    # the command line gives the same run
    out = tmp_path / 'run.json'
    assert run_scenario_main(['--scenarios-file', str(EXAMPLE), '--scenario', 'quick',
                              '--controller', 'feedback', '--seed', '2',
                              '--json', str(out)]) == 0
    printed = json.loads(out.read_text())
    assert printed[0]['travel_time_min'] == result.metrics.travel_time_min
    # its tables have no paper rows, nor the note on how they compare
    records = [dict(scenario='quick', controller='feedback', seed=2, status='ok',
                    metrics=result.metrics.as_dict())]
    tables = markdown(summarise(records))
    assert '### quick' in tables and PAPER_NOTE not in tables and 'Paper, Table' not in tables
    named = markdown(summarise([dict(records[0], scenario='high_incident')]))
    assert PAPER_NOTE in named and 'Paper, Table V' in named


def test_evaluate_without_scenarios_on_a_file_of_ones_own_says_to_give_them(tmp_path,
                                                                             capsys):
    from ftc_eval.cli import main
    assert main(['--scenarios-file', str(EXAMPLE), '--seeds', '1',
                 '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert 'does not have the default scenarios' in err and 'give --scenario' in err
    assert 'peak, peak_incident, quick' in err
    assert not (tmp_path / 'out').exists()


@pytest.mark.slow
@pytest.mark.requires_sumo
def test_the_example_runs_through_the_ros_nodes_as_in_process(tmp_path):
    pytest.importorskip('rclpy')
    from ftc_ros.ros.bringup import BringupOptions, bring_up
    book = load_scenarios(EXAMPLE)
    alone = run(RunSetup(realise(book.get('quick'), 1), book), CONTROLLERS['feedback']())
    out = bring_up('quick', 1, BringupOptions(controller='feedback', scenarios_file=EXAMPLE,
                                              log_dir=tmp_path / 'logs', timeout_s=300))
    assert all(code == 0 for code in out['return_codes'].values()), out
    assert out['failsafe_cycles'] == 0
    assert (out['travel_time_min'], out['trips']) == (alone.metrics.travel_time_min,
                                                      alone.metrics.vehicles)
    assert load_network('three_sections', path=NETWORKS).net_file.is_file()


def test_import_demand_reads_the_network_of_a_file_of_ones_own(tmp_path, capsys):
    from datetime import datetime, timedelta
    from sim_ros.demand import load_demand_table
    from sim_ros.field_data.cli import main as import_demand
    from sim_ros.field_data.turning_counts import TurningCount, write_turning_counts
    day = datetime(2019, 4, 2)
    counts = [TurningCount(k, d, m, day + timedelta(hours=7, minutes=15 * i), 30 + k)
              for k in range(1, 5) for d in 'ESWN' for m in 'ltr' for i in range(4)]
    csv = tmp_path / 'counts.csv'
    write_turning_counts(csv, counts)
    out = tmp_path / 'imported.yaml'
    args = ['--counts', str(csv), '--network', 'three_sections', '--base',
            str(EXAMPLE.parent / 'demand.yaml'), '--start', '07:00', '--end', '08:00',
            '--out', str(out)]
    assert import_demand(args) == 2       # not a network of the shipped file
    assert "unknown network 'three_sections'" in capsys.readouterr().err
    no_base = [a for a in args if a != '--base' and not a.endswith('demand.yaml')]
    assert import_demand(no_base + ['--networks-file', str(NETWORKS)]) == 2
    assert '--networks-file: give --base' in capsys.readouterr().err
    assert import_demand(args + ['--networks-file', str(NETWORKS)]) == 0
    table = load_demand_table(out)
    assert sorted(table.intersections) == [1, 2, 3, 4]
    assert table.intersections[4]['N']['t'][0] == pytest.approx(34 * 4)   # 15-min counts
    assert table.offramp_mean_veh_h == (400, 420, 450)     # the base table's


def test_the_beds_refuse_a_network_that_is_not_one_section_naming_it(capsys):
    from sim_ros.capacity import main as measure_capacity
    from sim_ros.fundamental_diagram import main as measure_fd
    for command in (measure_capacity, measure_fd):
        with pytest.raises(SystemExit) as done:
            command(['--network', 'three_sections', '--networks-file', str(NETWORKS)])
        assert done.value.code == 2
        err = capsys.readouterr().err
        assert f'{NETWORKS}: networks.three_sections: a bed needs one freeway section' in err


@pytest.mark.requires_sumo
def test_the_fundamental_diagram_of_ones_own_section_is_measured_on_its_lanes():
    from sim_ros.fundamental_diagram import critical_point, sample
    ours = sample('merge', 1, duration_s=1800, network='one_section', networks_file=NETWORKS)
    assert ours.lanes == 4
    density, flow = critical_point(ours)
    # a 4-lane section of the shipped geometry: its critical point is the shipped section's
    # order (docs/BASELINES.md: 26.6-29.6 veh/km/lane at 2,023-2,062 veh/h/lane)
    assert 20 < density < 35 and 1700 < flow < 2300


@pytest.mark.requires_sumo
def test_train_agent_learns_on_the_single_section_of_ones_own_file(tmp_path, capsys):
    from ftc_ros.agent.qtable_io import load_qtable
    from ftc_ros.training.cli import main as train_agent
    out = tmp_path / 'q.npz'
    assert train_agent(['--scenarios-file', str(EXAMPLE), '--episodes', '1', '--workers', '1',
                        '--out', str(out), '--no-progress']) == 0
    assert 'train_agent: 1 episodes' in capsys.readouterr().out
    loaded = load_qtable(out)
    assert loaded.metadata['episodes'] == 1 and len(list(loaded.table.states())) > 0
    assert 'one_section' in str(loaded.metadata.get('scenario'))
    assert loaded.metadata['scenarios_file'] == str(EXAMPLE)
    assert loaded.metadata['networks_file'] == str(NETWORKS.resolve())


@pytest.mark.requires_sumo
def test_a_demand_file_edited_during_an_evaluation_leaves_the_later_runs_uncached(tmp_path):
    from ftc_eval.harness import RunSpec, evaluate
    path = _example_copy(tmp_path)
    demand = path.parent / 'demand.yaml'
    edited = []

    def edit(record):
        if not edited:
            demand.write_text(demand.read_text().replace('[5200, 200]', '[5600, 200]'))
            edited.append(record['seed'])
    specs = [RunSpec('quick', 'none', seed, duration_s=240, warmup_s=60) for seed in (1, 2)]
    result = evaluate(specs, cache_dir=tmp_path / 'cache', scenarios_file=path,
                      on_record=edit)
    first, second = sorted(result.records, key=lambda r: r['seed'] != edited[0])
    assert first['status'] == 'ok'
    assert second['status'] == 'failed' and 'demand.yaml changed during the evaluation' in \
        second['error']
    assert len(list((tmp_path / 'cache').glob('*.json'))) == 1


@pytest.mark.requires_sumo
def test_the_beds_drive_with_the_driver_model_of_the_scenarios_file_given(tmp_path):
    from sim_ros.fundamental_diagram import sample
    calm = tmp_path / 'scenarios.yaml'
    calm.write_text(config_path('scenarios.yaml').read_text().replace('  sigma: 0.5',
                                                                       '  sigma: 0.2'))
    shipped = sample('merge', 1, duration_s=600)
    assert sample('merge', 1, duration_s=600, scenarios_file=config_path('scenarios.yaml')) \
        == shipped
    assert sample('merge', 1, duration_s=600, scenarios_file=calm).flow_veh_h_lane != \
        shipped.flow_veh_h_lane


def test_the_examples_controller_configs_differ_from_the_shipped_in_the_measured_values():
    def without(data, *paths):
        for path in paths:
            *head, last = path.split('.')
            node = data
            for key in head:
                node = node[key]
            del node[last]
        return data
    agent_keys = ('agent.bottleneck_capacity_veh_h', 'agent.capacity_drop_factor')
    law_keys = ('feedback.critical_density_veh_km_lane',
                'feedback.alinea.occupancy_setpoint_percent')
    for name, keys in (('agent.yaml', agent_keys), ('feedback.yaml', law_keys)):
        ours = yaml.safe_load((EXAMPLE.parent / name).read_text())
        shipped = yaml.safe_load(config_path(name).read_text())
        assert without(ours, *keys) == without(shipped, *keys), name
    from ftc_ros.registry import with_configs
    law = with_configs(EXAMPLE.parent / 'agent.yaml', EXAMPLE.parent / 'feedback.yaml')
    config = law['feedback']().config
    assert (config.critical_density_veh_km_lane, config.occupancy_setpoint_percent,
            config.capacity_no_incident_veh_h, config.capacity_incident_veh_h,
            config.capacity_drop_factor) == (25.8, 12.9, 7600, 4900, 0.09)


@pytest.mark.requires_sumo
def test_a_corridor_of_ones_own_is_never_set_beside_the_papers_tables(tmp_path, capsys):
    # its scenario may be called high_incident: it is still not the paper's I-710
    from ftc_eval.cli import main
    path = tmp_path / 'mine' / 'scenarios.yaml'
    shutil.copytree(EXAMPLE.parent, path.parent)
    data = yaml.safe_load(path.read_text())
    data['scenarios'] = {'high_incident': dict(data['scenarios']['peak_incident'],
                                               duration_s=300, warmup_s=60,
                                               incident={'start_s': 60, 'end_s': 240})}
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    out = tmp_path / 'out'
    assert main(['--scenarios-file', str(path), '--scenario', 'high_incident',
                 '--controller', 'none', '--seeds', '1', '--cache-dir', str(tmp_path / 'c'),
                 '--agent-config', str(path.parent / 'agent.yaml'),
                 '--out', str(out), '--no-progress']) == 0
    text = (out / 'results.md').read_text()
    assert '### high_incident' in text and 'Paper, Table' not in text
    assert PAPER_NOTE not in text and 'The bar for' not in text
    saved = json.loads((out / 'results.json').read_text())
    assert saved['paper'] == {} and saved['note'] == ''
    rows = list(csv.DictReader((out / 'results.csv').open()))
    assert rows and all(r['paper'] == '' and r['paper_pct_vs_none'] == '' for r in rows)
    assert saved['meta']['agent_config'] == str(path.parent / 'agent.yaml')
    assert (out / 'density_high_incident.png').is_file()   # of section 2, its incident's
    assert 'no density plot' not in capsys.readouterr().err


def test_an_incident_on_a_network_with_no_incident_site_is_refused_when_read(tmp_path):
    # it failed only when the run reached the incident's start
    for name in ('scenarios.yaml', 'demand.yaml'):
        shutil.copy(EXAMPLE.parent / name, tmp_path / name)
    nets = (EXAMPLE.parent / 'networks.yaml').read_text()
    lines = [line for line in nets.splitlines() if 'incident: {section: 2' in line]
    assert len(lines) == 1
    (tmp_path / 'networks.yaml').write_text(nets.replace(lines[0] + '\n', ''))
    with pytest.raises(ConfigError, match=r"scenarios\.peak_incident\.incident: network "
                                          r"'three_sections' has no incident site"):
        load_scenarios(tmp_path / 'scenarios.yaml')


def test_a_controller_on_ones_own_corridor_without_its_configs_is_warned_of(tmp_path):
    from ftc_ros.registry import shipped_constants
    path = _example_copy(tmp_path)
    nets = load_scenarios(path).networks_file
    said = shipped_constants(nets, ['none', 'feedback'])
    assert said.startswith(f'the scenarios run on {nets}, and without '
                           '--agent-config (') and '--feedback-config (' in said
    assert '--agent-config' not in shipped_constants(nets, ['alinea'], agent_config='a.yaml')
    assert shipped_constants(nets, ['feedback'], 'a.yaml', 'f.yaml') is None
    assert shipped_constants(nets, ['none']) is None          # reads no constants
    assert shipped_constants(None, ['feedback']) is None      # the shipped corridor
