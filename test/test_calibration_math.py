"""Unit tests of the cycle-model calibration helpers (no SUMO)."""

from collections import Counter
import math

import numpy as np
import pytest

from arterial_ros.calibration_math import (BASE_CYCLE_S, CYCLE_OPTIONS_S, DEMAND_LEVELS_VEH_H,
                                             CalibrationInputError, CycleFit, best_cycle,
                                             fit_cycle_model, isolated_y_total,
                                             latin_hypercube_design, performance_index)
from arterial_ros.planner import APPROACHES, PAPER_CYCLE_MODEL, CycleModel


def test_grids():
    assert len(DEMAND_LEVELS_VEH_H) == 17
    assert DEMAND_LEVELS_VEH_H[0] == 400 and DEMAND_LEVELS_VEH_H[-1] == 2000
    assert CYCLE_OPTIONS_S == (40, 50, 60, 70, 80, 90, 100, 110, 120, 130, 140, 150, 160,
                               170, 180)
    assert BASE_CYCLE_S in CYCLE_OPTIONS_S


# ------------------------------------------------------------------------ Latin hypercube

def test_latin_hypercube_deterministic_for_seed():
    assert latin_hypercube_design(34, seed=7) == latin_hypercube_design(34, seed=7)
    assert latin_hypercube_design(34, seed=7) != latin_hypercube_design(34, seed=8)


@pytest.mark.parametrize('n_points', [17, 51])
def test_latin_hypercube_balanced_levels(n_points):
    design = latin_hypercube_design(n_points, seed=1)
    assert len(design) == n_points
    for approach in APPROACHES:
        counts = Counter(point[approach] for point in design)
        assert set(counts) == set(DEMAND_LEVELS_VEH_H)          # every level covered
        assert set(counts.values()) == {n_points // 17}         # equally often


def test_latin_hypercube_partial_and_grid_only():
    design = latin_hypercube_design(40, seed=3)  # 40 = 2 * 17 + 6
    for point in design:
        assert set(point) == set(APPROACHES)
        assert all(v in DEMAND_LEVELS_VEH_H and isinstance(v, int) for v in point.values())
    for approach in APPROACHES:
        counts = Counter(point[approach] for point in design)
        assert set(counts) == set(DEMAND_LEVELS_VEH_H)
        assert set(counts.values()) <= {2, 3} and sum(counts.values()) == 40


def test_latin_hypercube_columns_are_shuffled_independently():
    design = latin_hypercube_design(17, seed=0)
    columns = [tuple(p[a] for p in design) for a in APPROACHES]
    assert len(set(columns)) > 1


@pytest.mark.parametrize('n_points, seed', [(0, 1), (-3, 1), (2.5, 1), (10, -1), (10, None)])
def test_latin_hypercube_rejects_bad_arguments(n_points, seed):
    with pytest.raises(CalibrationInputError):
        latin_hypercube_design(n_points, seed)


def test_isolated_y_total():
    ratios = {a: {'l': 0.25, 't': 0.5, 'r': 0.25} for a in APPROACHES}
    # 720 veh/h everywhere, qs 7200: Y1 = .1, Y2 = .75*.1*2 = .15, Y3 = .1, Y4 = .15,
    # Y5 = .25*.1*2 = .05;  Y = .55
    y = isolated_y_total({a: 720 for a in APPROACHES}, ratios)
    assert y == pytest.approx(0.55)


# ---------------------------------------------------------------------- performance index

def test_performance_index_hand_worked():
    # 0.4 * 120/100 + 0.3 * 90/100 + 0.3 * 250/200 = 0.48 + 0.27 + 0.375 = 1.125
    assert performance_index(120, 90, 250, 100, 100, 200) == pytest.approx(1.125)
    # Base case against itself: 0.4 + 0.3 + 0.3 = 1
    assert performance_index(80, 5, 9, 80, 5, 9) == pytest.approx(1.0)
    assert performance_index(120, 90, 250, 100, 100, 200, weights=(1, 0, 0)) == \
        pytest.approx(1.2)


@pytest.mark.parametrize('base', [(0, 1, 1), (1, math.nan, 1), (1, 1, math.inf), (1, 1, -2)])
def test_performance_index_rejects_bad_base(base):
    with pytest.raises(CalibrationInputError, match='base'):
        performance_index(1, 1, 1, *base)


def test_performance_index_rejects_bad_results_and_weights():
    with pytest.raises(CalibrationInputError):
        performance_index(math.nan, 1, 1, 1, 1, 1)
    with pytest.raises(CalibrationInputError):
        performance_index(1, 1, 1, 1, 1, 1, weights=(0.5, 0.5))


def test_best_cycle_lowest_and_ties_shortest():
    assert best_cycle({40: 1.2, 60: 1.0, 80: 0.93, 100: 0.97}) == 80
    assert best_cycle({120: 0.9, 70: 0.9, 90: 1.0}) == 70
    with pytest.raises(CalibrationInputError):
        best_cycle({})
    with pytest.raises(CalibrationInputError, match='cycle 60'):
        best_cycle({40: 1.0, 60: math.nan})


# ----------------------------------------------------------------------------- regression

def test_fit_recovers_known_parameters():
    ys = np.linspace(0.05, 0.9, 12)
    cycles = [PAPER_CYCLE_MODEL.raw_cycle_s(y) for y in ys]
    fit = fit_cycle_model(ys, cycles)
    assert isinstance(fit, CycleFit)
    assert fit.alpha1 == pytest.approx(136.8, abs=1e-9)
    assert fit.alpha2 == pytest.approx(-357.7, abs=1e-9)
    assert fit.r_squared == pytest.approx(1.0)
    assert fit.n_points == 12
    model = fit.cycle_model('test')
    assert isinstance(model, CycleModel) and model.name == 'test'
    assert model.raw_cycle_s(0.5) == pytest.approx(116.4127, abs=1e-3)


def test_fit_two_points_by_hand():
    # Tl = 16: Y = 0 -> x = ln 16; Y = 0.5 -> x = ln 32 = ln 16 + ln 2.
    # Cycles 50 and 50 + 100 ln 2 -> alpha1 = 100, alpha2 = 50 - 100 ln 16.
    fit = fit_cycle_model([0.0, 0.5], [50.0, 50.0 + 100.0 * math.log(2.0)])
    assert fit.alpha1 == pytest.approx(100.0)
    assert fit.alpha2 == pytest.approx(50.0 - 100.0 * math.log(16.0))


def test_fit_r_squared_with_noise():
    # Choose x = ln(16 / (1 - Y)) directly: Y = 1 - 16 / e^x.
    xs = np.array([3.0, 3.2, 3.4, 3.6])
    ys = 1.0 - 16.0 / np.exp(xs)
    cycles = [60.0, 90.0, 100.0, 150.0]
    fit = fit_cycle_model(ys, cycles)
    # OLS on (x, T): mean x = 3.3, mean T = 100; Sxy = (-.3)(-40) + (-.1)(-10) + (.1)(0)
    # + (.3)(50) = 12 + 1 + 0 + 15 = 28; Sxx = .09 + .01 + .01 + .09 = 0.2
    # alpha1 = 140, alpha2 = 100 - 140 * 3.3 = -362
    # fitted: 58, 86, 114, 142; SSres = 4 + 16 + 196 + 64 = 280; SStot = 1600+100+0+2500
    # = 4200; R^2 = 1 - 280/4200 = 0.93333
    assert fit.alpha1 == pytest.approx(140.0)
    assert fit.alpha2 == pytest.approx(-362.0)
    assert fit.r_squared == pytest.approx(1.0 - 280.0 / 4200.0)


def test_fit_constant_cycles():
    fit = fit_cycle_model([0.2, 0.4, 0.6], [90.0, 90.0, 90.0])
    assert fit.alpha1 == pytest.approx(0.0, abs=1e-9)
    assert fit.alpha2 == pytest.approx(90.0)
    assert fit.r_squared == 1.0


@pytest.mark.parametrize('ys, cycles, fragment', [
    ([0.2, 1.0], [60, 180], 'outside'),
    ([0.2, 1.3], [60, 180], 'outside'),
    ([-0.1, 0.3], [60, 80], 'outside'),
    ([0.4, 0.4, 0.4], [60, 70, 80], 'distinct'),
    ([0.4], [60], 'distinct'),
    ([0.2, 0.4], [60], 'equal lengths'),
    ([0.2, math.nan], [60, 70], 'finite'),
])
def test_fit_rejects_bad_points(ys, cycles, fragment):
    with pytest.raises(CalibrationInputError, match=fragment):
        fit_cycle_model(ys, cycles)
