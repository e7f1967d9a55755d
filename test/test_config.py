"""Unit tests of the config readers: every broken file raises ConfigError naming file and key.

Broken copies of the shipped YAML files are written into tmp_path (loaded with PyYAML,
mutated, dumped), so the tests follow the shipped files as they evolve.
"""
import json
import re

import pytest
import yaml

from ftc_contracts.config import ConfigError, Section, config_path, load_yaml
from ftc_ros.agent.config import load_agent_config
from sim_ros.demand import check_table_covers, load_demand_table
from sim_ros.network import load_network_spec
from sim_ros.scenario import load_scenarios


def shipped(name: str) -> dict:
    """The shipped file as plain data (a JSON round trip drops YAML's shared anchors)."""
    return json.loads(json.dumps(yaml.safe_load(config_path(name).read_text())))


def write(tmp_path, name: str, data) -> str:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


def set_key(data: dict, dotted: str, value) -> None:
    """Set ``a.b[2].c`` in nested data; ``value`` DELETE removes the key."""
    parts = [p for p in re.split(r'\.|\[(\d+)\]', dotted) if p]
    node = data
    for p in parts[:-1]:
        node = node[int(p)] if p.isdigit() else node[p]
    last = int(parts[-1]) if parts[-1].isdigit() else parts[-1]
    if value is DELETE:
        del node[last]
    else:
        node[last] = value


DELETE = object()

LOADERS = {
    'scenarios.yaml': load_scenarios,
    'networks.yaml': lambda path: load_network_spec('single_section', path),
    'demand.yaml': load_demand_table,
    'agent.yaml': load_agent_config,
}


def expect_error(loader, path, *fragments):
    with pytest.raises(ConfigError) as info:
        loader(path)
    message = str(info.value)
    assert message.startswith(f'{path}: '), message
    for f in fragments:
        assert f in message, f'{f!r} not in {message!r}'
    return message


# -- The shipped files ------------------------------------------------------------------

def test_shipped_files_load():
    book = load_scenarios()
    assert {'moderate', 'moderate_incident', 'high', 'high_incident', 'training',
            'smoke'} <= set(book.scenarios)
    s = book.settings
    assert s.step_length_s == 0.5 and s.control_period_s == 30
    assert s.lost_time_s == 5 * 3 + 1 == 16
    plan = s.default_signal_plan
    assert sum(plan.greens_s) + s.lost_time_s == plan.cycle_s == 90
    smoke = book.get('smoke')
    assert (smoke.network, smoke.duration_s, smoke.warmup_s, smoke.demand_factors,
            smoke.incident) == ('single_section', 600, 120, (1.0,), None)
    assert book.get('training').demand_factors == (0.8, 1.0, 1.2, 1.4, 1.6)
    table = load_demand_table()
    assert sorted(table.intersections) == list(range(1, 8))
    assert sorted(table.terminals) == list(range(1, 7))
    assert table.freeway_input == (6600, 250)
    assert table.intersections[1]['S']['t'] == (485, 60)
    for name in ('corridor', 'single_section', 'isolated_intersection'):
        assert load_network_spec(name).name == name


# -- Whole-file errors ------------------------------------------------------------------

@pytest.mark.parametrize('name', sorted(LOADERS))
def test_malformed_yaml_names_the_file(tmp_path, name):
    path = tmp_path / name
    path.write_text('scenarios: {smoke: [1, 2\n  bad: : indentation\n')
    message = expect_error(LOADERS[name], str(path), 'malformed YAML', 'line 2, column ')
    assert '\n' not in message                 # one line, not PyYAML's excerpt of the text


@pytest.mark.parametrize('name', sorted(LOADERS))
def test_a_key_given_twice_names_the_file_the_key_and_its_line(tmp_path, name):
    path = tmp_path / name
    text = config_path(name).read_text(encoding='utf-8')
    first = next(line for line in text.splitlines() if line and line[0] not in ' #')
    key = first.split(':')[0]
    path.write_text(f'{text}{key}: 1\n', encoding='utf-8')   # a top-level key again
    expect_error(LOADERS[name], str(path), 'malformed YAML', f"key '{key}' is given twice",
                 f'line {len(text.splitlines()) + 1}')


@pytest.mark.parametrize('name', sorted(LOADERS))
@pytest.mark.parametrize('text', ['', '# only a comment\n'])
def test_empty_file_names_the_file(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    expect_error(LOADERS[name], str(path), 'empty')


@pytest.mark.parametrize('name', sorted(LOADERS))
def test_a_list_at_top_level_is_refused(tmp_path, name):
    expect_error(LOADERS[name], write(tmp_path, name, [1, 2]), '<top level>',
                 'expected a mapping')


def test_missing_file_names_the_file(tmp_path):
    missing = tmp_path / 'nope.yaml'
    with pytest.raises(ConfigError, match=re.escape(str(missing)) + ': cannot read'):
        load_yaml(missing)


# -- Key errors: (file, dotted key to change, new value, key named, message fragment) ---

CASES = [
    # missing keys
    ('scenarios.yaml', 'scenarios.smoke.duration_s', DELETE, 'scenarios.smoke.duration_s',
     'missing required key'),
    ('scenarios.yaml', 'simulation', DELETE, 'simulation', 'missing required key'),
    ('networks.yaml', 'networks.single_section.freeway.lanes', DELETE,
     'networks.single_section.freeway.lanes', 'missing required key'),
    ('demand.yaml', 'freeway.input_veh_h', DELETE, 'freeway.input_veh_h',
     'missing required key'),
    ('demand.yaml', 'intersections[0].S', DELETE, 'intersections[0].S',
     'missing required key'),
    # wrong types
    ('scenarios.yaml', 'simulation.step_length_s', 'fast', 'simulation.step_length_s',
     "expected a number, got 'fast'"),
    ('scenarios.yaml', 'simulation.step_length_s', True, 'simulation.step_length_s',
     'expected a number, got True'),
    ('scenarios.yaml', 'scenarios.smoke.network', 3, 'scenarios.smoke.network',
     'expected a string'),
    ('scenarios.yaml', 'vehicle.car_following', 'Wiedemann', 'vehicle.car_following',
     "'Wiedemann' is not one of Krauss, IDM, EIDM"),
    ('scenarios.yaml', 'scenarios.smoke', [1, 2], 'scenarios.smoke', 'expected a mapping'),
    ('networks.yaml', 'networks.single_section.sections', {'onramp': True},
     'networks.single_section.sections', 'expected a list'),
    ('networks.yaml', 'networks.single_section.sections[0].onramp', 'yes',
     'networks.single_section.sections[0].onramp', 'expected true or false'),
    ('networks.yaml', 'networks.single_section.freeway.lanes', 4.5,
     'networks.single_section.freeway.lanes', 'expected an integer'),
    ('demand.yaml', 'intersections[2].S.t', [540], 'intersections[2].S.t',
     'expected 2 values, got 1'),
    ('demand.yaml', 'intersections[2].S.t', 540, 'intersections[2].S.t',
     'expected a list of numbers'),
    ('demand.yaml', 'ramp_terminal[0].eastbound.onramp', [275, 'x'],
     'ramp_terminal[0].eastbound.onramp[1]', "expected a number, got 'x'"),
    ('demand.yaml', 'freeway.input_veh_h', ['1e9', 200], 'freeway.input_veh_h[0]',
     "got '1e9' (YAML reads an exponent without a point and a sign as text"),
    # out of range
    ('demand.yaml', 'freeway.input_veh_h', [1.0e9, 200], 'freeway.input_veh_h[0]',
     'above the maximum 30000'),
    ('demand.yaml', 'intersections[2].S.t', [5.4e5, 10], 'intersections[2].S.t[0]',
     'above the maximum 30000'),
    ('demand.yaml', 'freeway.offramp_mean_veh_h', [1e6] * 6, 'freeway.offramp_mean_veh_h[0]',
     'above the maximum 30000'),
    ('scenarios.yaml', 'scenarios.high.demand_factor', 40, 'scenarios.high.demand_factor',
     'above the maximum 5'),
    ('scenarios.yaml', 'simulation.step_length_s', 5, 'simulation.step_length_s',
     '5 is above the maximum 1.0'),
    ('scenarios.yaml', 'simulation.control_period_s', 30.2, 'simulation.control_period_s',
     'multiple of step_length_s'),
    ('scenarios.yaml', 'simulation.default_signal_plan.greens_s', [12, 26, 12, 16, 9],
     'simulation.default_signal_plan.greens_s', 'must equal the cycle'),
    ('scenarios.yaml', 'scenarios.smoke.warmup_s', 900, 'scenarios.smoke.warmup_s',
     'must be below duration_s (600 s), got 900'),
    ('scenarios.yaml', 'scenarios.high.cooldown_max_s', -60, 'scenarios.high.cooldown_max_s',
     'below the minimum 0'),
    ('scenarios.yaml', 'scenarios.high.cooldown_max_s', 'long', 'scenarios.high.cooldown_max_s',
     'expected a number'),
    ('scenarios.yaml', 'scenarios.high.duration_s', 0, 'scenarios.high.duration_s',
     'below the minimum 1'),
    ('scenarios.yaml', 'scenarios.high.demand_factor', -1, 'scenarios.high.demand_factor',
     'below the minimum 0'),
    ('networks.yaml', 'networks.single_section.freeway.offramp_terminal', 'roundabout',
     'networks.single_section.freeway.offramp_terminal', 'not one of yield, free_right'),
    ('scenarios.yaml', 'scenarios.training.incident.probability', 1.5,
     'scenarios.training.incident.probability', 'above the maximum 1'),
    ('scenarios.yaml', 'scenarios.smoke.demand_factor', [], 'scenarios.smoke.demand_factor',
     'at least one value'),
    ('scenarios.yaml', 'vehicle.sigma', float('nan'), 'vehicle.sigma', 'finite'),
    ('scenarios.yaml', 'vehicle.startup_delay_s', -1, 'vehicle.startup_delay_s',
     'below the minimum 0'),
    ('networks.yaml', 'networks.single_section.freeway.onramp_storage_m', 250,
     'networks.single_section.freeway.onramp_storage_m', 'below the minimum 300'),
    ('networks.yaml', 'networks.single_section.arterial.approach_lanes', 3,
     'networks.single_section.arterial.approach_lanes', 'below the minimum 4'),
    ('networks.yaml', 'networks.single_section.incident.lane', 5,
     'networks.single_section.incident.lane', 'above the maximum 4'),
    ('networks.yaml', 'networks.single_section.incident.offset_after_diverge_m', 640,
     'networks.single_section.incident.offset_after_diverge_m', 'end 20 m before'),
    ('networks.yaml', 'networks.single_section.incident.lane_drop', 'merge',
     'networks.single_section.incident.lane_drop', "'merge' is not one of priority, zipper"),
    ('networks.yaml', 'networks.single_section.freeway.onramp_merge', 'zip',
     'networks.single_section.freeway.onramp_merge', "'zip' is not one of forced, zipper"),
    pytest.param(
        'networks.yaml', 'networks.single_section.section_lengths_m', [1000],
        'networks.single_section.section_lengths_m', 'shorter than its interchange'),
    ('demand.yaml', 'intersections[2].S.t', [-5, 10], 'intersections[2].S.t[0]',
     '-5 is below the minimum 0'),
    ('agent.yaml', 'upstream_vsl.speed_min_kmh', 65, 'upstream_vsl.speed_min_kmh',
     'not a multiple of 10 km/h'),
    ('agent.yaml', 'upstream_vsl.speed_min_kmh', 0, 'upstream_vsl.speed_min_kmh',
     'below the minimum 10'),
    ('agent.yaml', 'upstream_vsl.speed_min_kmh', 110, 'upstream_vsl.speed_min_kmh',
     'above the maximum 100'),
    ('agent.yaml', 'upstream_vsl.speed_min_kmh', 'low', 'upstream_vsl.speed_min_kmh',
     "expected a number, got 'low'"),
    ('agent.yaml', 'upstream_vsl.speed_min_kmh', DELETE, 'upstream_vsl.speed_min_kmh',
     'missing required key'),
    ('agent.yaml', 'upstream_vsl.lane_drop_offset_m', -10, 'upstream_vsl.lane_drop_offset_m',
     'below the minimum 0'),
    ('agent.yaml', 'upstream_vsl.enabled', 'yes', 'upstream_vsl.enabled',
     'expected true or false'),
    # unknown keys (typos)
    ('scenarios.yaml', 'scenarios.smoke.duraton_s', 600, 'scenarios.smoke',
     "unknown key(s) 'duraton_s'"),
    ('scenarios.yaml', 'simulation.step_lenght_s', 0.5, 'simulation',
     "unknown key(s) 'step_lenght_s'"),
    ('scenarios.yaml', 'vehicle.acel', 2.6, 'vehicle', "unknown key(s) 'acel'"),
    ('scenarios.yaml', 'vehicle.queue_memory', {'tau_factor': 0.8},
     'vehicle.queue_memory.tau_factor', 'below the minimum 1'),
    ('scenarios.yaml', 'vehicle.queue_memory', {'tau_factor': 1.2, 'hold': 60},
     'vehicle.queue_memory', "unknown key(s) 'hold'"),
    ('scenarios.yaml', 'vehicle.queue_memory', {'hold_s': 60},
     'vehicle.queue_memory.tau_factor', 'missing required key'),
    ('networks.yaml', 'networks.single_section.freeway.lane', 5,
     'networks.single_section.freeway', "unknown key(s) 'lane'"),
    ('networks.yaml', 'networks.single_section.incidnet', {}, 'networks.single_section',
     "unknown key(s) 'incidnet'"),
    ('demand.yaml', 'freeway.input_veh_hr', [1, 1], 'freeway', "unknown key(s) 'input_veh_hr'"),
    ('demand.yaml', 'intersections[1].S.u', [1, 1], 'intersections[1].S', "unknown key(s) 'u'"),
    ('demand.yaml', 'ramp_terminal[0].eastbound.west', [1, 1], 'ramp_terminal[0].eastbound',
     "unknown key(s) 'west'"),
    ('agent.yaml', 'upstream_vsl.speed_minimum_kmh', 10, 'upstream_vsl',
     "unknown key(s) 'speed_minimum_kmh'"),
    ('networks.yaml', 'networks.single_section.sections[0].onramp_lanes', 2,
     'networks.single_section.sections[0]', "unknown key(s) 'onramp_lanes'"),
    ('scenarios.yaml', 'simulation.default_signal_plan.offset_s', 30,
     'simulation.default_signal_plan', "unknown key(s) 'offset_s'"),
]


def _case_id(case) -> str:
    values = case.values if hasattr(case, 'values') else case
    value = 'del' if values[2] is DELETE else values[2]
    return f'{values[0]}:{values[1]}={value}'


@pytest.mark.parametrize('name, key, value, named, fragment', CASES,
                         ids=[_case_id(c) for c in CASES])
def test_broken_key_raises_config_error_naming_file_and_key(tmp_path, name, key, value,
                                                            named, fragment):
    data = shipped(name)
    set_key(data, key, value)
    path = write(tmp_path, name, data)
    message = expect_error(LOADERS[name], path, fragment)
    assert message.startswith(f'{path}: {named}: '), message


def test_unknown_scenario_names_file_and_scenario(tmp_path):
    path = write(tmp_path, 'scenarios.yaml', shipped('scenarios.yaml'))
    book = load_scenarios(path)
    with pytest.raises(ConfigError) as info:
        book.get('smokey')
    message = str(info.value)
    assert message.startswith(f'{path}: scenarios: unknown scenario ')
    assert "'smokey'" in message and 'smoke' in message.split('known:')[1]


def test_unknown_network_names_file_and_network(tmp_path):
    path = write(tmp_path, 'networks.yaml', shipped('networks.yaml'))
    with pytest.raises(ConfigError) as info:
        load_network_spec('corridro', path)
    message = str(info.value)
    assert message.startswith(f'{path}: networks: unknown network ')
    assert "'corridro'" in message and 'corridor' in message.split('known:')[1]


def test_demand_table_that_misses_an_intersection_is_refused(tmp_path):
    data = shipped('demand.yaml')
    data['intersections'] = data['intersections'][:6]
    path = write(tmp_path, 'demand.yaml', data)
    table = load_demand_table(path)   # the file alone is fine ...
    check_table_covers(table, load_network_spec('single_section'))
    with pytest.raises(ConfigError, match=re.escape(f'{path}: intersections: no row for '
                                                    'intersection 7')):
        check_table_covers(table, load_network_spec('corridor'))   # ... not for 7 signals



@pytest.mark.parametrize('rows', ['intersections', 'ramp_terminal'])
def test_a_demand_row_given_twice_is_refused(tmp_path, rows):
    # the later row replaced the first without a word
    data = shipped('demand.yaml')
    data[rows].append(dict(data[rows][0]))
    path = write(tmp_path, 'demand.yaml', data)
    n = len(data[rows]) - 1
    with pytest.raises(ConfigError, match=re.escape(f'{path}: {rows}[{n}].intersection: '
                                                    'intersection 1 given twice')):
        load_demand_table(path)

# -- Section, directly ------------------------------------------------------------------

def test_section_paths_and_defaults():
    s = Section({'a': {'b': [{'c': 1}]}, 'n': 3}, 'f.yaml')
    inner = s.section('a').sections('b')[0]
    assert inner.key == 'a.b[0]'
    assert inner.integer('c') == 1
    assert inner.number('missing', 2.5) == 2.5
    assert s.integer('n', min=0, max=3) == 3
    with pytest.raises(ConfigError, match=r'^f\.yaml: a\.b\[0\]\.d: missing required key$'):
        inner.number('d')
    with pytest.raises(ConfigError, match=r'^f\.yaml: n: 3 is above the maximum 2$'):
        s.integer('n', max=2)


def test_queue_memory_is_shipped_and_off_without_its_block(tmp_path):
    from sim_ros.scenario import QueueMemoryConfig

    # the shipped file
    assert load_scenarios().settings.vehicle.queue_memory == QueueMemoryConfig(1.2, 60.0, 30.0)
    data = shipped('scenarios.yaml')
    del data['vehicle']['queue_memory']
    assert load_scenarios(write(tmp_path, 'scenarios.yaml', data)).settings.vehicle \
        .queue_memory is None
    data['vehicle']['queue_memory'] = {'tau_factor': 1.5}       # hold and jam speed default
    book = load_scenarios(write(tmp_path, 'scenarios.yaml', data))
    assert book.settings.vehicle.queue_memory == QueueMemoryConfig(1.5, 60.0, 30.0)


def test_a_calibrated_cycle_model_needs_the_left_phase_rule_it_was_fitted_with(tmp_path):
    data = shipped('scenarios.yaml')
    for model, rule in (('calibrated_per_lane', 'paper'), ('calibrated', 'per_lane')):
        data['simulation'].update(cycle_model=model, left_phase_ratio=rule)
        with pytest.raises(ConfigError, match=r"simulation\.cycle_model: .*fitted with "
                                              r"left_phase_ratio") as info:
            load_scenarios(write(tmp_path, 'scenarios.yaml', data))
        assert 'scenarios.yaml' in str(info.value)
    for model, rule in (('calibrated_per_lane', 'per_lane'), ('paper', 'per_lane'),
                        ('calibrated', 'paper')):
        data['simulation'].update(cycle_model=model, left_phase_ratio=rule)
        settings = load_scenarios(write(tmp_path, 'scenarios.yaml', data)).settings
        assert (settings.cycle_model, settings.left_phase_ratio) == (model, rule)


def test_the_westbound_offramp_estimate_is_the_papers_unless_told(tmp_path):
    data = shipped('scenarios.yaml')
    assert load_scenarios().settings.offramp_estimate is None        # unset: the paper's
    for given, read in (('paper', None), ('west_share', 'west_share')):
        data['simulation']['offramp_estimate'] = given
        assert load_scenarios(write(tmp_path, 'scenarios.yaml', data)).settings \
            .offramp_estimate == read
    data['simulation']['offramp_estimate'] = 'east'
    with pytest.raises(ConfigError, match=r"simulation\.offramp_estimate"):
        load_scenarios(write(tmp_path, 'scenarios.yaml', data))


def test_a_file_that_is_not_utf8_names_the_file(tmp_path):
    bad = tmp_path / 'scenarios.yaml'
    bad.write_bytes(b'simulation:\n  step_length_s: 0.5 \xff\xfe\n')
    expect_error(load_scenarios, bad, 'not UTF-8 text')


def test_agent_sign_settings_match_the_networks():
    """The upstream sign is on, at the paper's lowest limit, and its lane drop (L_b) is
    where the networks' blocked stretch starts: the deceleration lane plus the incident's
    offset after the diverge, in the incident section."""
    up = load_agent_config().upstream_vsl
    assert up.enabled and up.speed_min_kmh == 60.0
    for name in ('corridor', 'single_section'):
        spec = load_network_spec(name)
        assert up.lane_drop_offset_m == \
            spec.freeway.deceleration_lane_m + spec.incident.offset_after_diverge_m, name


def test_an_unknown_key_that_yaml_reads_as_a_number_is_named_too():
    # `7: 1` beside `bogus: 2` raised a TypeError (sorting an int with a str)
    with pytest.raises(ConfigError, match=r"agent\.yaml: upstream_vsl: unknown key\(s\) "
                                          r"7, 'bogus'"):
        Section({7: 1, 'bogus': 2, 'enabled': True}, 'agent.yaml',
                'upstream_vsl').reject_unknown({'enabled'})


def test_an_installed_package_finds_its_config_in_its_environment_s_share(tmp_path,
                                                                        monkeypatch):
    # `pip install .` (not -e) put the files in <prefix>/share/ftc_ros/config, where
    # config_path did not look without the ament index: every load failed
    import sys

    import ftc_contracts.config as config
    shared = tmp_path / 'share' / 'ftc_ros' / 'config' / 'agent.yaml'
    shared.parent.mkdir(parents=True)
    shared.write_text('x: 1\n')
    monkeypatch.setattr(config, 'CONFIG_DIR', tmp_path / 'site-packages' / 'config')
    monkeypatch.setattr(sys, 'prefix', str(tmp_path))
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    assert config.config_path('agent.yaml') == shared
    assert config.config_path('other.yaml') == tmp_path / 'site-packages' / 'config' / \
        'other.yaml'                                   # not there: named where it was sought
