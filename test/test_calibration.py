"""The cycle-model calibration runner: design, seeds, cohort measures, output, loader.

The pure tests need no SUMO; the ``requires_sumo`` ones run a quick calibration (3 points x
3 cycles x 1 rep of 5 simulated minutes, in this process) and a few 2-minute runs with one
and with two worker processes.
"""
from collections import Counter
import dataclasses
import math

import numpy as np
import pytest
import yaml

from arterial_ros.calibration import (CalibrationSettings, CohortMeasure, VehicleRecord,
                                      build_specs, cohort_measure, draw_departures,
                                      movement_flows_veh_h, plan_greens_s, run_seeds, run_specs,
                                      sample_design, strata_edges, stratum_quotas)
from arterial_ros.calibration.cli import main
from arterial_ros.calibration_math import CalibrationInputError, isolated_y_total
from arterial_ros.cycle_models import cycle_model_by_name, load_cycle_model
from arterial_ros.planner import APPROACHES, PAPER_CYCLE_MODEL, CycleModel
from ftc_contracts.config import ConfigError, config_path, load_yaml
from sim_ros.demand import load_demand_table, mean_turning_ratios

RATIOS = mean_turning_ratios(load_demand_table())[1]


# -- Design and seeds (pure) ---------------------------------------------------------------

def test_design_is_deterministic_and_respects_the_strata():
    a = sample_design(16, 1, RATIOS, max_y=0.95, y_strata=(0.5, 0.65, 0.8))
    assert a == sample_design(16, 1, RATIOS, max_y=0.95, y_strata=(0.5, 0.65, 0.8))
    assert a != sample_design(16, 2, RATIOS, max_y=0.95, y_strata=(0.5, 0.65, 0.8))
    assert [p.index for p in a.points] == list(range(16))
    assert a.y_edges == (0.0, 0.5, 0.65, 0.8, 0.95)
    strata = Counter(sum(p.y_total >= e for e in a.y_edges[1:-1]) for p in a.points)
    assert strata == {0: 4, 1: 4, 2: 4, 3: 4}
    assert a.n_candidates == 16 + a.n_over_max_y + a.n_stratum_full
    assert 0 < a.n_over_1 <= a.n_over_max_y
    for p in a.points:
        assert p.y_total == pytest.approx(isolated_y_total(p.demands_veh_h, RATIOS))
        assert p.y_total == pytest.approx(sum(p.phase_ratios))
        assert set(p.demands_veh_h) == set(APPROACHES)


def test_plain_rejection_design_is_a_prefix_of_a_larger_one():
    small = sample_design(5, 3, RATIOS, max_y=0.95)
    large = sample_design(9, 3, RATIOS, max_y=0.95)
    assert small.points == large.points[:5]
    assert small.n_stratum_full == 0
    assert all(p.y_total < 0.95 for p in large.points)


def test_design_input_errors():
    with pytest.raises(CalibrationInputError, match='increase strictly'):
        strata_edges(0.95, (0.6, 0.5))
    with pytest.raises(CalibrationInputError, match='increase strictly'):
        strata_edges(0.7, (0.8,))
    with pytest.raises(CalibrationInputError, match='n_points'):
        sample_design(0, 1, RATIOS)
    with pytest.raises(CalibrationInputError, match='strata'):
        sample_design(2, 1, RATIOS, max_y=0.3)      # no point of the grid has Y < 0.32
    assert stratum_quotas(10, 4) == (3, 3, 2, 2)


def test_run_seeds_depend_on_point_and_rep_only():
    assert run_seeds(1, 0, 0) == run_seeds(1, 0, 0)
    seeds = {run_seeds(s, p, r) for s in (1, 2) for p in range(4) for r in range(2)}
    assert len(seeds) == 16
    assert all(0 <= x < 2 ** 31 for pair in seeds for x in pair)


def test_specs_share_arrivals_across_cycles():
    settings = CalibrationSettings(n_points=2, reps=2, cycles_s=(40, 60, 180))
    design = sample_design(2, settings.seed, RATIOS)
    specs = build_specs(settings, design, RATIOS)
    assert len(specs) == settings.n_runs == 12
    assert len({s.key for s in specs}) == 12
    for (p, r) in [(0, 0), (0, 1), (1, 0)]:
        group = [s for s in specs if (s.point, s.rep) == (p, r)]
        assert {(s.arrival_seed, s.sumo_seed) for s in group} == {run_seeds(1, p, r)}
    for s in specs:
        assert sum(s.greens_s) == pytest.approx(s.cycle_s - 16.0)


def test_greens_follow_the_flow_ratios_on_the_half_second_grid():
    ratios = (0.1, 0.2, 0.1, 0.15, 0.05)
    for cycle in (40, 60, 110, 180):
        greens = plan_greens_s(cycle, ratios)
        assert sum(greens) == pytest.approx(cycle - 16.0)
        assert all(abs(g * 2 - round(g * 2)) < 1e-9 for g in greens)
        exact = [(cycle - 16.0) * y / sum(ratios) for y in ratios]
        assert all(abs(g - e) <= 0.5 for g, e in zip(greens, exact))


def test_movement_flows():
    flows = movement_flows_veh_h({'E': 1000, 'S': 500, 'W': 800, 'N': 400}, RATIOS)
    assert sum(flows['E'].values()) == pytest.approx(1000)
    assert flows['W']['l'] == pytest.approx(800 * RATIOS['W']['l'])


def test_departures_are_seeded_poisson_and_sorted():
    rates = [720.0, 0.0, 360.0]
    a = draw_departures(rates, 3600.0, np.random.default_rng(5))
    assert a == draw_departures(rates, 3600.0, np.random.default_rng(5))
    assert a != draw_departures(rates, 3600.0, np.random.default_rng(6))
    assert [t for t, _ in a] == sorted(t for t, _ in a)
    assert all(0.0 <= t < 3600.0 for t, _ in a)
    counts = Counter(r for _, r in a)
    assert 1 not in counts
    assert abs(counts[0] - 720) < 5 * math.sqrt(720)
    assert abs(counts[2] - 360) < 5 * math.sqrt(360)


def test_settings_validation():
    with pytest.raises(CalibrationInputError, match='base cycle 60'):
        CalibrationSettings(cycles_s=(40, 50))
    with pytest.raises(CalibrationInputError, match='warmup_s < duration_s'):
        CalibrationSettings(duration_s=300.0, warmup_s=300.0)
    with pytest.raises(CalibrationInputError, match='reps'):
        CalibrationSettings(reps=0)
    assert CalibrationSettings(cycles_s=(120, 60, 60)).cycles_s == (60, 120)


# -- Cohort measure (pure) -----------------------------------------------------------------

def test_cohort_measure_counts_unfinished_vehicles_with_their_time_so_far():
    scheduled = {'a': 100.0, 'b': 200.0, 'c': 300.0, 'd': 400.0}
    finished = {'a': VehicleRecord(100.5, 250.0, 90.0, 300.0),
                'x': VehicleRecord(0.0, 50.0, 1e9, 1e9)}           # not in the cohort
    under_way = {'b': VehicleRecord(230.0, math.nan, 60.0, 200.0),
                 'c': VehicleRecord(310.0, math.nan, 30.0, 100.0)}
    m = cohort_measure(scheduled, finished, under_way, end_s=500.0)
    assert (m.n_vehicles, m.n_in_network, m.n_not_entered) == (4, 2, 1)
    assert m.tt_s == pytest.approx((150.0 + 300.0 + 200.0 + 100.0) / 4)   # d: waited 100 s
    assert m.fuel_mg == pytest.approx((90.0 + 60.0 + 30.0) / 4)
    assert m.co2_mg == pytest.approx((300.0 + 200.0 + 100.0) / 4)
    assert m.entry_delay_s == pytest.approx((0.5 + 30.0 + 10.0 + 100.0) / 4)
    with pytest.raises(CalibrationInputError, match='cohort is empty'):
        cohort_measure({}, finished, under_way, 500.0)


# -- The fitted model file -----------------------------------------------------------------

def test_load_cycle_model_round_trip_and_errors(tmp_path):
    path = tmp_path / 'cycle_model.yaml'
    path.write_text('alpha1: 50.5\nalpha2: -120.0\nlost_time_s: 16\nr_squared: 0.5\n')
    model = load_cycle_model(path)
    assert isinstance(model, CycleModel)
    assert (model.alpha1, model.alpha2, model.lost_time_s) == (50.5, -120.0, 16.0)
    assert cycle_model_by_name('calibrated', path) == model
    assert cycle_model_by_name('paper') is PAPER_CYCLE_MODEL
    with pytest.raises(ConfigError, match='unknown cycle model'):
        cycle_model_by_name('webster')
    with pytest.raises(ConfigError, match='cannot read'):
        load_cycle_model(tmp_path / 'missing.yaml')
    cases = {'alpha2: -120.0\nlost_time_s: 16\n': r'alpha1: missing required key',
             'alpha1: 1\nalpha2: abc\nlost_time_s: 16\n': r'alpha2: expected a number',
             'alpha1: 1\nalpha2: 2\nlost_time_s: 0\n': r'lost_time_s: must be > 0',
             'alpha1: .nan\nalpha2: 2\nlost_time_s: 16\n': r'alpha1: expected a finite',
             'alpha1: -3.5\nalpha2: 2\nlost_time_s: 16\n': r'alpha1: must be >= 0 .*-3.5'}
    for text, message in cases.items():
        path.write_text(text)
        with pytest.raises(ConfigError, match=message) as err:
            load_cycle_model(path)
        assert str(path) in str(err.value)


def test_the_shipped_models_load():
    # the fits docs/SIGNALS.md reports: alpha1 = 7.6 s, alpha2 = 54.5 s (the paper's
    # phase-5 rule), and 23.6 s, -19.2 s (phase 5 sized by its critical lane)
    model = load_cycle_model()
    assert (round(model.alpha1, 1), round(model.alpha2, 1), model.lost_time_s) == \
        (7.6, 54.5, 16.0)
    # Tc at Y = 0.5: 7.591 ln(16 / 0.5) + 54.538 = 80.85 s (the table's 81 s)
    assert model.raw_cycle_s(0.5) == pytest.approx(80.85, abs=0.01)
    per_lane = cycle_model_by_name('calibrated_per_lane')
    assert (round(per_lane.alpha1, 1), round(per_lane.alpha2, 1), per_lane.lost_time_s) == \
        (23.6, -19.2, 16.0)
    assert load_yaml(config_path('cycle_model_per_lane.yaml')).section('design').string(
        'left_phase_ratio') == 'per_lane'
    # the runs find it by the settings' name
    from sim_ros.scenario import load_scenarios
    settings = dataclasses.replace(load_scenarios().settings, cycle_model='calibrated_per_lane',
                                   left_phase_ratio='per_lane')
    assert cycle_model_by_name(settings.cycle_model) == per_lane


def test_outputs_that_cannot_be_written_are_refused_before_the_calibration_runs(tmp_path,
                                                                                 capsys):
    for flag in ('--out', '--plot'):
        assert main(['--quick', '--no-progress', flag, str(tmp_path)]) == 2
        err = capsys.readouterr().err
        assert err == f'calibrate_signals: error: {flag} {tmp_path}: is a folder, not a file\n'
    # one that another calibration writes: the fit and the plot would come from two runs
    from ftc_contracts.files import hold_file
    model = tmp_path / 'cycle_model.yaml'
    with hold_file(model, '--out', 'another calibrate_signals'):
        assert main(['--quick', '--no-progress', '--out', str(model)]) == 2
    assert f'--out: {model} is held by another calibrate_signals' in capsys.readouterr().err
    assert not model.exists()


# -- Real SUMO runs ------------------------------------------------------------------------

@pytest.mark.requires_sumo
def test_quick_calibration_writes_a_loadable_model(tmp_path, capsys):
    out, plot = tmp_path / 'cycle_model.yaml', tmp_path / 'cycle_model.png'
    rc = main(['--quick', '--workers', '1', '--no-progress', '--out', str(out),
               '--plot', str(plot)])
    printed = capsys.readouterr().out
    assert rc == 0
    assert 'fit over 3 points' in printed and 'paper (VISSIM)' in printed
    doc = yaml.safe_load(out.read_text())
    assert math.isfinite(doc['alpha1']) and math.isfinite(doc['alpha2'])
    assert doc['n_points'] == 3 and doc['design']['runs'] == 9
    assert doc['command'].startswith('calibrate_signals --quick')
    assert set(doc['turning_ratios']) == {'source', *APPROACHES}
    assert doc['paper'] == {'alpha1': 136.8, 'alpha2': -357.7, 'lost_time_s': 16.0,
                            'source': 'Yuan & Ioannou, VISSIM 10'}
    for point in doc['points']:
        assert point['best_cycle_s'] in (40, 60, 120)
        assert point['mean_p'][60] == 1.0
        assert point['y_total'] < 0.95
    model = load_cycle_model(out)
    assert (model.alpha1, model.alpha2) == (doc['alpha1'], doc['alpha2'])
    assert plot.stat().st_size > 10_000


@pytest.mark.requires_sumo
def test_a_fit_with_a_negative_slope_writes_no_model(tmp_path, capsys, monkeypatch):
    from arterial_ros.calibration import cli

    def calibrate(*args, **kwargs):      # the quick calibration's runs, its slope turned over
        result = real(*args, **kwargs)
        return dataclasses.replace(result, fit=dataclasses.replace(result.fit, alpha1=-2.0))

    real = cli.calibrate
    monkeypatch.setattr(cli, 'calibrate', calibrate)
    out, plot = tmp_path / 'cycle_model.yaml', tmp_path / 'cycle_model.png'
    assert main(['--quick', '--workers', '1', '--no-progress', '--out', str(out),
                 '--plot', str(plot)]) == 1
    err = capsys.readouterr().err
    assert "alpha1 = -2.00 s is negative" in err and 'no model written' in err
    assert not out.exists() and plot.stat().st_size > 10_000   # the figure shows why
    # a checkout's defaults: its model and its figure stay the shipped model's
    checkout = tmp_path / 'checkout'
    (checkout / 'config').mkdir(parents=True)
    (checkout / 'docs' / 'figures').mkdir(parents=True)
    (checkout / 'package.xml').write_text('<package/>')
    shipped = config_path('cycle_model.yaml').read_bytes()
    (checkout / 'config' / 'cycle_model.yaml').write_bytes(shipped)
    monkeypatch.setattr(cli, 'REPO_ROOT', checkout)
    quick = ['--points', '3', '--reps', '1', '--cycles', '40', '60', '120', '--duration-s',
             '300', '--warmup-s', '60', '--drain-max-s', '300']       # --quick's sizes
    assert main([*quick, '--workers', '1', '--no-progress']) == 1
    err = capsys.readouterr().err
    assert 'no model written (--plot FILE draws the fit)' in err
    assert (checkout / 'config' / 'cycle_model.yaml').read_bytes() == shipped
    assert not (checkout / 'docs' / 'figures' / 'cycle_model.png').exists()


@pytest.mark.requires_sumo
def test_runs_do_not_depend_on_the_number_of_workers():
    settings = CalibrationSettings(n_points=1, reps=1, cycles_s=(40, 60), duration_s=240.0,
                                   warmup_s=60.0, drain_max_s=0.0)
    design = sample_design(1, 4, RATIOS, max_y=0.95, y_strata=(0.8,))
    specs = build_specs(settings, design, RATIOS)
    one = run_specs(specs, workers=1)
    two = run_specs(specs, workers=2)
    assert set(one) == set(two) == {s.key for s in specs}
    for key in one:
        assert one[key].measure == two[key].measure
        assert isinstance(one[key].measure, CohortMeasure)
        assert one[key].end_s == 240.0                    # no run-out: drain_max_s = 0
        assert one[key].measure.n_in_network > 0          # so some cohort vehicles are censored
    assert one[(0, 0, 40)].measure != one[(0, 0, 60)].measure


def test_an_installed_package_is_not_written_into_by_default(tmp_path, monkeypatch, capsys):
    # installed (colcon, pip), the default outputs were site-packages/config/... beside
    # the package, which then shadowed the installed share/ftc_ros/config
    import arterial_ros.calibration.cli as cli
    monkeypatch.setattr(cli, 'REPO_ROOT', tmp_path)          # an install: no checkout here
    assert main(['--workers', '1']) == 2
    assert 'give --out and --plot' in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
