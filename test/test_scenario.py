"""Scenarios as data: realising a scenario with a seed (pure, no SUMO)."""
from collections import Counter
import dataclasses

import pytest

from sim_ros.scenario import IncidentSpec, RunPlan, realise


def test_realise_is_deterministic_per_seed(book):
    training = book.get('training')
    for seed in range(20):
        assert realise(training, seed) == realise(training, seed)
    plans = [realise(training, seed) for seed in range(20)]
    assert len({(p.demand_factor, p.incident is not None) for p in plans}) > 1
    assert all(isinstance(p, RunPlan) and p.seed == s for s, p in enumerate(plans))


def test_training_draws_the_incident_one_time_in_five_and_every_factor(book):
    training = book.get('training')
    assert training.incident.probability == 0.2
    plans = [realise(training, seed) for seed in range(500)]
    share = sum(p.incident is not None for p in plans) / len(plans)
    assert 0.14 <= share <= 0.26
    factors = Counter(p.demand_factor for p in plans)
    assert set(factors) == {0.8, 1.0, 1.2, 1.4, 1.6}
    assert min(factors.values()) >= 60       # ~100 each
    for p in plans:
        if p.incident is not None:
            assert p.incident == training.incident
            assert (p.incident.start_s, p.incident.end_s) == (300, 1500)


@pytest.mark.parametrize('name', ['moderate_incident', 'high_incident'])
def test_fixed_scenarios_keep_their_incident(book, name):
    sc = book.get(name)
    assert sc.incident == IncidentSpec(600, 1800, 1.0)
    for seed in range(50):
        plan = realise(sc, seed)
        assert plan.incident == sc.incident
        assert plan.demand_factor == sc.demand_factors[0]


@pytest.mark.parametrize('name, factor', [('moderate', 1.0), ('high', 1.4), ('smoke', 1.0)])
def test_scenarios_without_incident(book, name, factor):
    for seed in range(10):
        plan = realise(book.get(name), seed)
        assert plan.incident is None
        assert plan.demand_factor == factor


def test_incident_probability_zero_never_and_one_always(book):
    base = book.get('smoke')
    never = dataclasses.replace(base, incident=IncidentSpec(100, 200, 0.0))
    always = dataclasses.replace(base, incident=IncidentSpec(100, 200, 1.0))
    assert all(realise(never, s).incident is None for s in range(50))
    assert all(realise(always, s).incident is not None for s in range(50))


def test_corridor_scenarios_are_40_minutes_with_10_minute_warmup(book):
    for name in ('moderate', 'moderate_incident', 'high', 'high_recurrent', 'high_incident'):
        sc = book.get(name)
        assert (sc.network, sc.duration_s, sc.warmup_s) == ('corridor', 2400, 600)


@pytest.mark.parametrize('value, ok', [
    ('"normc(1,0.1,0.2,2)"', True), ('"norm(1, 0.1)"', True), ('1.1', True), ('"0.9"', True),
    ('"normc(1,0.1"', False), ('"normc(1,0.1,2,0.2)"', False), ('"norm(1,-0.1)"', False),
    ('"lognorm(1,2)"', False), ('"abc"', False), ('0', False), ('"nan"', False),
    ('true', False), ('"norm (1,0.1)"', False), ('" norm(1,0.1)"', False), ('"1 .1"', False),
    ('"normc(1,0.1,0.2,2) "', False)])
def test_a_speed_factor_sumo_would_misread_is_refused_naming_the_key(tmp_path, value, ok):
    # SUMO reads 'normc(1,0.1' without a word, and runs on something else
    from ftc_contracts.config import ConfigError, config_path
    from sim_ros.scenario import check_vehicle_fields, load_scenarios
    path = tmp_path / 'scenarios.yaml'
    path.write_text(config_path('scenarios.yaml').read_text().replace(
        'speed_factor: "normc(1,0.1,0.2,2)"', f'speed_factor: {value}'))
    if ok:
        load_scenarios(path)
        return
    with pytest.raises(ConfigError, match=f'{path}: vehicle.speed_factor: '):
        load_scenarios(path)
    base = load_scenarios().settings.vehicle
    with pytest.raises(ConfigError, match='--vehicle: vehicle.speed_factor: '):
        check_vehicle_fields(base, {'speed_factor': value.strip('"')}, '--vehicle')


@pytest.mark.parametrize('value, ok', [
    ('HBEFA4/PC_petrol_Euro-4', True), ('HBEFA3/PC_G_EU4', True), ('Zero', True),
    ('Energy', True), ('hbefa4/PC_petrol_Euro-4', False), ('HBEFA/PC_G_EU4', False),
    ('HBEFA4/', False), ('HBEFA4', False), ('PC_petrol_Euro-4', False)])
def test_an_emission_class_of_no_sumo_model_is_refused_naming_the_key(tmp_path, value, ok):
    from ftc_contracts.config import ConfigError, config_path
    from sim_ros.scenario import load_scenarios
    path = tmp_path / 'scenarios.yaml'
    text = config_path('scenarios.yaml').read_text()
    assert 'emission_class: HBEFA4/PC_petrol_Euro-4' in text
    path.write_text(text.replace('emission_class: HBEFA4/PC_petrol_Euro-4',
                                 f'emission_class: {value}'))
    if ok:
        assert load_scenarios(path).settings.vehicle.emission_class == value
        return
    with pytest.raises(ConfigError, match=f'{path}: vehicle.emission_class: .*HBEFA4'):
        load_scenarios(path)


def test_a_description_that_is_not_text_is_refused_naming_the_scenario(tmp_path):
    # a YAML list or number where the tables' title text goes
    from ftc_contracts.config import ConfigError, config_path
    from sim_ros.scenario import load_scenarios
    path = tmp_path / 'scenarios.yaml'
    text = config_path('scenarios.yaml').read_text()
    line = next(x for x in text.splitlines() if x.strip().startswith('description:'))
    path.write_text(text.replace(line, line.split('description:')[0] + 'description: [a, b]',
                                 1))
    with pytest.raises(ConfigError, match=rf'{path}: .*description: expected a string'):
        load_scenarios(path)
