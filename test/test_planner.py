"""Unit tests of the pure arterial signal planner (no SUMO, no rclpy)."""

import logging
import math

import pytest

from arterial_ros.planner import (APPROACHES, CYCLE_OPTIONS_S, DEFAULT_CONFIG, MOVEMENTS,
                                  PAPER_CYCLE_MODEL, ApproachDemands, CycleModel, PlannerConfig,
                                  PlannerInputError, SignalPlan, dominant_phase, estimate_demands,
                                  flow_ratios, plan_corridor, plan_intersection, round_greens_s,
                                  select_cycle_s, snap_cycle_s, split_greens_s,
                                  turning_ratios_from_means, validate_turning_ratios)

LOGGER = 'arterial_ros.planner'


def ratios(e=(0.2, 0.5, 0.3), s=(0.1, 0.8, 0.1), w=(0.4, 0.4, 0.2), n=(0.1, 0.7, 0.2)):
    """Build one intersection's turning ratios from (l, t, r) triples."""
    return {a: dict(zip(MOVEMENTS, v)) for a, v in zip(APPROACHES, (e, s, w, n))}


# Flow-ratio example: S l/t/r = .25/.5/.25, N = .5/.4/.1, W = .25/.5/.25, E = .5/.4/.1.
FLOW_RATIOS_EXAMPLE = ratios(e=(0.5, 0.4, 0.1), s=(0.25, 0.5, 0.25), w=(0.25, 0.5, 0.25),
                             n=(0.5, 0.4, 0.1))


# ------------------------------------------------------------------------------ constants

def test_constants():
    assert APPROACHES == ('E', 'S', 'W', 'N')
    assert MOVEMENTS == ('l', 't', 'r')
    assert CYCLE_OPTIONS_S == tuple(float(c) for c in range(40, 181, 10))
    assert (PAPER_CYCLE_MODEL.alpha1, PAPER_CYCLE_MODEL.alpha2) == (136.8, -357.7)
    assert PAPER_CYCLE_MODEL.lost_time_s == 16.0


# ------------------------------------------------------------------------ turning ratios

def test_turning_ratios_from_means():
    # mu = 100, 300, 100 veh/h -> 100/500, 300/500, 100/500.
    y = turning_ratios_from_means(100.0, 300.0, 100.0)
    assert y == pytest.approx({'l': 0.2, 't': 0.6, 'r': 0.2})
    assert sum(y.values()) == pytest.approx(1.0)


@pytest.mark.parametrize('means', [(0, 0, 0), (-1, 2, 3), (math.nan, 1, 1), (1, math.inf, 1)])
def test_turning_ratios_from_means_rejects_bad_means(means):
    with pytest.raises(PlannerInputError):
        turning_ratios_from_means(*means)


def test_ratio_sum_error_names_intersection_and_approach():
    bad = ratios(w=(0.33, 0.4, 0.2))  # sums to 0.93
    with pytest.raises(PlannerInputError) as err:
        validate_turning_ratios(bad, intersection=3)
    assert str(err.value) == ("intersection 3, approach 'W': turning ratios sum to 0.93, "
                              "expected 1 (tolerance 0.001)")


def test_ratio_tolerance_accepts_three_decimals():
    # 0.333 + 0.333 + 0.333 = 0.999: within the 1e-3 default tolerance.
    validate_turning_ratios(ratios(e=(0.333, 0.333, 0.333)), intersection=1)
    with pytest.raises(PlannerInputError, match="approach 'E'"):
        validate_turning_ratios(ratios(e=(0.333, 0.333, 0.332)), intersection=1)


@pytest.mark.parametrize('approach, bad, fragment', [
    ('N', {'l': 0.3, 't': 0.7}, "miss movement(s) ['r']"),
    ('S', {'l': -0.1, 't': 0.9, 'r': 0.2}, "turning ratio 'l' must be >= 0"),
    ('E', {'l': math.nan, 't': 0.9, 'r': 0.1}, "turning ratio 'l' must be finite"),
    ('W', {'l': None, 't': 0.9, 'r': 0.1}, "turning ratio 'l' is missing"),
    ('W', {'l': 0.1, 't': 0.8, 'r': 0.1, 'u': 0.0}, 'unknown movement'),
])
def test_bad_ratio_errors_name_approach(approach, bad, fragment):
    r = ratios()
    r[approach] = bad
    with pytest.raises(PlannerInputError) as err:
        validate_turning_ratios(r, intersection=2)
    assert str(err.value).startswith(f"intersection 2, approach '{approach}': ")
    assert fragment in str(err.value)


def test_missing_approach():
    r = ratios()
    del r['N']
    with pytest.raises(PlannerInputError, match=r"intersection 4: .*approach\(es\) \['N'\]"):
        validate_turning_ratios(r, intersection=4)


# ----------------------------------------------------------------------- demand recursion

def corridor_example():
    """Three intersections; 2's W and N ratios differ so the k-1 / k+1 indexing shows."""
    r1 = ratios()                                         # E .2/.5/.3 S .1/.8/.1
    r2 = ratios(w=(0.5, 0.3, 0.2), n=(0.2, 0.6, 0.2))     # W .4/.4/.2 N .1/.7/.2 elsewhere
    r3 = ratios()
    return dict(demand_e_veh_h=[300.0, 200.0, 100.0], demand_w_veh_h=[500.0, 400.0, 0.0],
                demand_s_north_end_veh_h=600.0, demand_n_south_end_veh_h=800.0,
                offramp_mean_veh_h=[100.0, 0.0, 200.0], turning_ratios=[r1, r2, r3])


def test_demand_recursion_three_intersections():
    d = estimate_demands(**corridor_example())
    # d~W = d^W + s:  500+100 = 600, 400+0 = 400, 0+200 = 200;  d~E = d^E.
    assert [x['W'] for x in d] == pytest.approx([600.0, 400.0, 200.0])
    assert [x['E'] for x in d] == pytest.approx([300.0, 200.0, 100.0])
    # d~S_1 = 600
    # d~S_2 = yWl_1 600 + yEr_1 300 + ySt_1 600 = .4*600 + .3*300 + .8*600 = 240+90+480 = 810
    # d~S_3 = yWl_2 400 + yEr_2 200 + ySt_2 810 = .5*400 + .3*200 + .8*810 = 200+60+648 = 908
    assert [x['S'] for x in d] == pytest.approx([600.0, 810.0, 908.0])
    # d~N_3 = 800
    # d~N_2 = yWr_3 200 + yEl_3 100 + yNt_3 800 = .2*200 + .2*100 + .7*800 = 40+20+560 = 620
    # d~N_1 = yWr_2 400 + yEl_2 200 + yNt_2 620 = .2*400 + .2*200 + .6*620 = 80+40+372 = 492
    assert [x['N'] for x in d] == pytest.approx([492.0, 620.0, 800.0])
    assert d[1] == ApproachDemands(200.0, 810.0, 400.0, 620.0)
    assert d[1].as_tuple() == pytest.approx((200.0, 810.0, 400.0, 620.0))


def test_demand_recursion_single_intersection_and_no_offramps():
    d = estimate_demands(demand_e_veh_h=[100], demand_w_veh_h=[200],
                         demand_s_north_end_veh_h=300, demand_n_south_end_veh_h=400,
                         turning_ratios=[ratios()])
    assert d == (ApproachDemands(100.0, 300.0, 200.0, 400.0),)


@pytest.mark.parametrize('key, value, fragment', [
    ('demand_e_veh_h', [300.0, -5.0, 100.0], "intersection 2, approach 'E': "),
    ('demand_w_veh_h', [500.0, 400.0, math.nan], "intersection 3, approach 'W': "),
    ('demand_w_veh_h', [None, 400.0, 0.0], "intersection 1, approach 'W': entrance demand is "
                                           'missing'),
    ('offramp_mean_veh_h', [math.inf, 0.0, 0.0], "intersection 1, approach 'W': mean off-ramp"),
    ('demand_s_north_end_veh_h', -1.0, "intersection 1, approach 'S': "),
    ('demand_n_south_end_veh_h', None, "intersection 3, approach 'N': "),
    ('demand_e_veh_h', [300.0, 200.0], 'demand_e_veh_h has 2 entries, expected 3'),
])
def test_bad_demands_name_intersection_and_approach(key, value, fragment):
    kwargs = corridor_example()
    kwargs[key] = value
    with pytest.raises(PlannerInputError) as err:
        estimate_demands(**kwargs)
    assert fragment in str(err.value)


def test_bad_ratio_in_corridor_names_intersection():
    kwargs = corridor_example()
    kwargs['turning_ratios'][2]['S'] = {'l': 0.1, 't': 0.8, 'r': 0.2}  # sums to 1.1
    with pytest.raises(PlannerInputError, match=r"^intersection 3, approach 'S': .* 1\.1,"):
        estimate_demands(**kwargs)


def test_approach_demands_rejects_negative_and_reads_by_name():
    with pytest.raises(PlannerInputError, match="approach 'N'"):
        ApproachDemands(1.0, 2.0, 3.0, -4.0)
    d = ApproachDemands.from_mapping({'E': 1, 'S': 2, 'W': 3, 'N': 4})
    assert d.as_dict() == {'E': 1.0, 'S': 2.0, 'W': 3.0, 'N': 4.0}
    with pytest.raises(PlannerInputError, match="intersection 5, approach 'S': demand is miss"):
        ApproachDemands.from_mapping({'E': 1, 'W': 3, 'N': 4}, intersection=5)
    with pytest.raises(KeyError):
        d['X']
    with pytest.raises(PlannerInputError, match='intersection 2: demands must be a mapping'):
        plan_intersection(None, ratios(), intersection=2)
    plan = plan_intersection({'E': 400, 'S': 800, 'W': 1200, 'N': 400}, FLOW_RATIOS_EXAMPLE)
    assert plan.cycle_s == 120.0


# ---------------------------------------------------------------------------- flow ratios

def test_flow_ratios_hand_worked():
    d = ApproachDemands(720.0, 1440.0, 2160.0, 720.0)  # E, S, W, N [veh/h]; qs = 7200
    y = flow_ratios(d, FLOW_RATIOS_EXAMPLE)
    # Y1 = 1440/7200 = 0.2
    # Y2 = (.25+.5) 1440/7200 + (.1+.4) 720/7200 = .15 + .05 = 0.2
    # Y3 = 720/7200 = 0.1
    # Y4 = (.25+.5) 2160/7200 + (.1+.4) 720/7200 = .225 + .05 = 0.275
    # Y5 = .25 * 2160/7200 + .5 * 720/7200 = .075 + .05 = 0.125;  Y = 0.9
    assert y == pytest.approx((0.2, 0.2, 0.1, 0.275, 0.125))
    assert sum(y) == pytest.approx(0.9)


def test_flow_ratios_saturation_flow_parameter():
    d = ApproachDemands(720.0, 1440.0, 2160.0, 720.0)
    y = flow_ratios(d, FLOW_RATIOS_EXAMPLE, saturation_flow_veh_h=3600.0)
    assert y == pytest.approx((0.4, 0.4, 0.2, 0.55, 0.25))
    with pytest.raises(PlannerInputError):
        flow_ratios(d, FLOW_RATIOS_EXAMPLE, saturation_flow_veh_h=0.0)


# --------------------------------------------------------------------------------- cycle

@pytest.mark.parametrize('y_total, raw_s, snapped_s', [
    (0.1, 36.0035, 40.0),    # 136.8 ln(16/0.9) - 357.7 = 136.8*2.87795 - 357.7
    (0.3, 70.3833, 70.0),    # 136.8 ln(22.857) - 357.7 = 136.8*3.12926 - 357.7
    (0.5, 116.4127, 120.0),  # 136.8 ln(32) - 357.7 = 136.8*3.46574 - 357.7
    (0.6, 146.9387, 150.0),  # 136.8 ln(40) - 357.7 = 136.8*3.68888 - 357.7
    (0.7, 186.2936, 180.0),  # 136.8 ln(53.333) - 357.7 = 136.8*3.97656 - 357.7 -> clamp
])
def test_paper_cycle_formula(y_total, raw_s, snapped_s):
    assert PAPER_CYCLE_MODEL.raw_cycle_s(y_total) == pytest.approx(raw_s, abs=1e-3)
    assert select_cycle_s(y_total) == snapped_s


def test_raw_cycle_undefined_at_or_above_one():
    with pytest.raises(PlannerInputError):
        PAPER_CYCLE_MODEL.raw_cycle_s(1.0)


@pytest.mark.parametrize('cycle_s, expected_s', [
    (45.0, 50.0),     # exactly midway: the larger
    (44.9, 40.0),
    (45.1, 50.0),
    (115.0, 120.0),   # midway
    (116.41, 120.0),
    (175.0, 180.0),   # midway
    (200.0, 180.0),   # clamp high
    (10.0, 40.0),     # clamp low
    (-math.inf, 40.0),
    (math.inf, 180.0),
    (60.0, 60.0),
])
def test_snap_cycle(cycle_s, expected_s):
    assert snap_cycle_s(cycle_s) == expected_s


def test_snap_cycle_custom_options_and_nan():
    assert snap_cycle_s(75.0, (100, 50)) == 100.0  # unsorted options; midway -> larger
    assert snap_cycle_s(74.0, (100, 50)) == 50.0
    with pytest.raises(PlannerInputError):
        snap_cycle_s(math.nan)
    with pytest.raises(PlannerInputError):
        snap_cycle_s(60.0, ())


def test_cycle_model_validation():
    model = CycleModel(100.0, -200.0, name='test')
    assert model.lost_time_s == 16.0
    # 100 ln(16/0.5) - 200 = 100*3.46574 - 200 = 146.57
    assert model.raw_cycle_s(0.5) == pytest.approx(146.574, abs=1e-3)
    with pytest.raises(PlannerInputError):
        CycleModel(math.nan, 0.0)
    with pytest.raises(PlannerInputError):
        CycleModel(1.0, 0.0, lost_time_s=0.0)


# -------------------------------------------------------------------------------- greens

def test_split_greens_proportional_and_sum():
    y = (0.2, 0.2, 0.1, 0.275, 0.125)  # Y = 0.9
    g = split_greens_s(120.0, y)
    # (120 - 16) Yj / 0.9 = 104/0.9 * Yj
    assert g == pytest.approx(tuple(104.0 / 0.9 * yj for yj in y))
    assert sum(g) == pytest.approx(104.0)


def test_split_greens_min_green_takes_from_others():
    # 24 s over Y = (.4, .3, .2, .1, 0): 9.6, 7.2, 4.8, 2.4, 0 -> phases 4, 5 below 3 s.
    # They get 3 s each; the other 18 s go by .4 : .3 : .2 -> 8, 6, 4.
    g = split_greens_s(40.0, (0.4, 0.3, 0.2, 0.1, 0.0), min_green_s=3.0)
    assert g == pytest.approx((8.0, 6.0, 4.0, 3.0, 3.0))
    assert sum(g) == pytest.approx(24.0)
    with pytest.raises(PlannerInputError, match='do not fit'):
        split_greens_s(40.0, (0.4, 0.3, 0.2, 0.1, 0.0), min_green_s=5.0)  # 25 s > 24 s


def test_split_greens_no_demand_is_equal():
    assert split_greens_s(40.0, (0.0,) * 5) == pytest.approx((4.8,) * 5)  # 24 s / 5


def test_round_greens_largest_remainder():
    # 208 Yj for Y = (1/9, 1/9, 1/18, 11/72, 5/72): 23.111, 23.111, 11.556, 31.778, 14.444.
    # Floors on 0.5 s: 23.0, 23.0, 11.5, 31.5, 14.0 = 103 s; 2 steps missing.
    # Remainders in steps: .222, .222, .111, .556, .889 -> phases 5 and 4 get +0.5 s.
    greens = (208 / 9, 208 / 9, 208 / 18, 208 * 11 / 72, 208 * 5 / 72)
    assert sum(greens) == pytest.approx(104.0)
    assert round_greens_s(greens) == (23.0, 23.0, 11.5, 32.0, 14.5)


def test_round_greens_ties_and_grid():
    # 4.8 s each -> floors 4.5 (22.5 s); 3 steps missing, equal remainders -> phases 1..3.
    assert round_greens_s((4.8,) * 5) == (5.0, 5.0, 5.0, 4.5, 4.5)
    with pytest.raises(PlannerInputError, match='not a multiple'):
        round_greens_s((1.0, 1.2), 0.5)


@pytest.mark.parametrize('y_scale', [0.37, 0.5, 0.81, 0.999, 1.7])
def test_rounded_plan_greens_on_grid_and_sum(y_scale):
    d = ApproachDemands(*(v * y_scale / 0.9 for v in (720.0, 1440.0, 2160.0, 720.0)))
    plan = plan_intersection(d, FLOW_RATIOS_EXAMPLE)
    assert math.fsum(plan.greens_s) == plan.cycle_s - 16.0
    assert all(g * 2 == round(g * 2) for g in plan.greens_s)
    assert all(g >= 0 for g in plan.greens_s)


def test_dominant_phase_ties_lowest():
    assert dominant_phase((10.0, 30.0, 5.0, 30.0, 1.0)) == 2
    assert dominant_phase((5.0,) * 5) == 1
    assert dominant_phase((1.0, 2.0, 3.0, 4.0, 5.0)) == 5


# --------------------------------------------------------------------------------- plans

def test_plan_intersection_hand_worked():
    # Flow-ratio example scaled by 5/9: E, S, W, N = 400, 800, 1200, 400 veh/h -> Y = 0.5.
    d = ApproachDemands(400.0, 800.0, 1200.0, 400.0)
    plan = plan_intersection(d, FLOW_RATIOS_EXAMPLE)
    assert isinstance(plan, SignalPlan)
    assert plan.y_total == pytest.approx(0.5)
    assert plan.flow_ratios == pytest.approx((1 / 9, 1 / 9, 1 / 18, 11 / 72, 5 / 72))
    assert plan.cycle_s == 120.0  # 116.41 s snapped
    assert plan.greens_s == (23.0, 23.0, 11.5, 32.0, 14.5)  # see test_round_greens_...
    assert plan.dominant_phase == 4
    assert plan.offset_s == 0.0


def test_plan_intersection_unrounded():
    config = PlannerConfig(green_step_s=None)
    plan = plan_intersection(ApproachDemands(400.0, 800.0, 1200.0, 400.0),
                             FLOW_RATIOS_EXAMPLE, config)
    assert plan.greens_s == pytest.approx(
        (208 / 9, 208 / 9, 208 / 18, 208 * 11 / 72, 208 * 5 / 72))


def test_oversaturated_plan_is_finite_and_warns(caplog):
    # Flow-ratio example x 2: Y = 1.8.
    d = ApproachDemands(1440.0, 2880.0, 4320.0, 1440.0)
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        plan = plan_intersection(d, FLOW_RATIOS_EXAMPLE, intersection=6)
    assert plan.y_total == pytest.approx(1.8)
    assert plan.cycle_s == 180.0
    assert math.fsum(plan.greens_s) == 164.0
    # 164 * Yj / Y = 164 * (.4, .4, .2, .55, .25) / 1.8 = 36.44, 36.44, 18.22, 50.11, 22.78
    assert plan.greens_s == pytest.approx((36.44, 36.44, 18.22, 50.11, 22.78), abs=0.5)
    assert all(math.isfinite(g) for g in plan.greens_s)
    assert plan.dominant_phase == 4
    assert any(r.levelno == logging.WARNING and r.name == LOGGER
               and 'oversaturated' in r.getMessage() and 'intersection 6' in r.getMessage()
               for r in caplog.records)


def test_exactly_saturated_uses_max_cycle(caplog):
    # Y = 1 exactly: S only, 7200 veh/h, all turning left -> Y1 = 1, Y2 = (0 + 0) ... = 0.
    r = ratios(s=(1.0, 0.0, 0.0))
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        plan = plan_intersection(ApproachDemands(0.0, 7200.0, 0.0, 0.0), r)
    assert plan.y_total == 1.0
    assert plan.cycle_s == 180.0
    assert plan.greens_s == (164.0, 0.0, 0.0, 0.0, 0.0)
    assert plan.dominant_phase == 1
    assert 'oversaturated' in caplog.text


def test_no_demand_plan_is_finite_and_warns(caplog):
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        plan = plan_intersection(ApproachDemands(0.0, 0.0, 0.0, 0.0), ratios())
    assert plan.y_total == 0.0
    assert plan.cycle_s == 40.0
    assert plan.flow_ratios == (0.0,) * 5
    assert plan.greens_s == (5.0, 5.0, 5.0, 4.5, 4.5)  # 4.8 s each on the 0.5 s grid
    assert plan.dominant_phase == 1
    assert any(r.levelno == logging.WARNING and 'no demand' in r.getMessage()
               for r in caplog.records)


def test_min_green_config():
    config = PlannerConfig(min_green_s=4.0)
    # Only W through traffic, 3600 veh/h: Y4 = 3600/7200 = 0.5, the other Yj = 0.
    r = ratios(w=(0.0, 1.0, 0.0))
    plan = plan_intersection(ApproachDemands(0.0, 0.0, 3600.0, 0.0), r, config)
    # Y = Y4 = 0.5 -> 120 s; 104 s - 4 * 4 s = 88 s for phase 4.
    assert plan.cycle_s == 120.0
    assert plan.greens_s == (4.0, 4.0, 4.0, 88.0, 4.0)
    with pytest.raises(PlannerInputError, match='do not fit'):
        PlannerConfig(min_green_s=5.0)   # 5 * 5 s > 40 s - 16 s
    with pytest.raises(PlannerInputError, match='not a multiple'):
        PlannerConfig(min_green_s=2.2)


def test_config_validation():
    with pytest.raises(PlannerInputError, match='not a multiple'):
        PlannerConfig(cycle_options_s=(40.0, 55.3))
    with pytest.raises(PlannerInputError):
        PlannerConfig(cycle_options_s=(10.0, 60.0))  # 10 s < 16 s lost time
    with pytest.raises(PlannerInputError):
        PlannerConfig(saturation_flow_veh_h=-1.0)
    assert PlannerConfig(cycle_options_s=[180, 40, 60]).cycle_options_s == (40.0, 60.0, 180.0)
    assert DEFAULT_CONFIG.green_step_s == 0.5


def test_plan_corridor_matches_per_intersection_plans():
    kwargs = corridor_example()
    plans = plan_corridor(**kwargs)
    demands = estimate_demands(**kwargs)
    assert len(plans) == 3
    for k, (plan, d) in enumerate(zip(plans, demands)):
        assert plan == plan_intersection(d, kwargs['turning_ratios'][k])
        assert math.fsum(plan.greens_s) == plan.cycle_s - 16.0
        assert 1 <= plan.dominant_phase <= 5
    # Intersection 2: d~ = E 200, S 810, W 400, N 620 (see the recursion test).
    # Y1 = 810/7200 = .1125; Y2 = .9*810/7200 + .8*620/7200 = .10125 + .068889 = .170139
    # Y3 = 620/7200 = .086111; Y4 = .5*400/7200 + .8*200/7200 = .027778 + .022222 = .05
    # Y5 = .5*400/7200 + .2*200/7200 = .027778 + .005556 = .033333;  Y = .452083
    # Tc = 136.8 ln(16/.547917) - 357.7 = 136.8*3.37423 - 357.7 = 103.89 -> 100 s
    assert plans[1].y_total == pytest.approx(0.452083, abs=1e-6)
    assert plans[1].cycle_s == 100.0
    assert plans[1].dominant_phase == 2


def test_plan_corridor_bad_input_names_intersection():
    kwargs = corridor_example()
    kwargs['demand_e_veh_h'] = [300.0, 200.0, -1.0]
    with pytest.raises(PlannerInputError, match="intersection 3, approach 'E'"):
        plan_corridor(**kwargs)


def test_signal_plan_is_frozen():
    plan = plan_intersection(ApproachDemands(400.0, 800.0, 1200.0, 400.0), FLOW_RATIOS_EXAMPLE)
    with pytest.raises(AttributeError):
        plan.cycle_s = 60.0


def test_core_modules_import_no_ros_sumo_or_yaml():
    import ast
    from pathlib import Path

    import arterial_ros.calibration_math as calibration_math
    import arterial_ros.planner as planner

    for module in (planner, calibration_math):
        tree = ast.parse(Path(module.__file__).read_text())
        roots = {alias.name.split('.')[0] for node in ast.walk(tree)
                 if isinstance(node, ast.Import) for alias in node.names}
        roots |= {node.module.split('.')[0] for node in ast.walk(tree)
                  if isinstance(node, ast.ImportFrom) and node.module}
        assert not roots & {'rclpy', 'libsumo', 'traci', 'sumolib', 'yaml'}, module.__name__


def test_per_lane_left_phase_sizes_phase_5_by_its_critical_lane():
    from arterial_ros.planner import ApproachDemands, PlannerConfig, flow_ratios
    ratios = {d: {'l': 0.2, 't': 0.6, 'r': 0.2} for d in 'ESWN'}
    demands = ApproachDemands(eastbound_veh_h=900.0, southbound_veh_h=300.0,
                              westbound_veh_h=600.0, northbound_veh_h=300.0)
    paper = flow_ratios(demands, ratios)
    lane = flow_ratios(demands, ratios, left_phase='per_lane')
    assert paper[:4] == lane[:4]
    assert paper[4] == pytest.approx((0.2 * 600 + 0.2 * 900) / 7200)    # 0.0417
    assert lane[4] == pytest.approx(0.2 * 900 / 1800)                   # 0.1
    with pytest.raises(PlannerInputError, match='left_phase'):
        flow_ratios(demands, ratios, left_phase='lanes')
    with pytest.raises(PlannerInputError, match='left_phase'):
        PlannerConfig(left_phase='x')
    plan = plan_intersection(demands, ratios, PlannerConfig(left_phase='per_lane'))
    assert plan.flow_ratios[4] == pytest.approx(0.1)
