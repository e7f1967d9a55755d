"""Tests of ftc_ros.baselines.feedback: laws against hand-computed steps, controllers on
readings."""
import dataclasses
import math

from helpers import control_layout
import pytest

from ftc_contracts.control import Commands
from ftc_contracts.readings import SectionReading
from ftc_ros.baselines.feedback import (ZHANG_DELTA1_VEH_KM_LANE, ZHANG_DELTA2_VEH_KM_LANE,
                                        ZHANG_LAMBDA_KMH, AlineaController, FeedbackConfig,
                                        FeedbackController, alinea_rate_veh_h,
                                        bottleneck_discharge_veh_h, desired_inflow_veh_h,
                                        incident_lc_advice, next_speed_limit_kmh,
                                        queue_override_rate_veh_h, queue_vehicles,
                                        ramp_arrivals_veh_h, rate_for_red_veh_h, recovering,
                                        red_time_s, snap_to_grid_kmh, speed_for_flow_kmh,
                                        target_density_veh_km)

# ALINEA set-point 16.5 %; the VSL constants are the library defaults.
CONFIG = FeedbackConfig(critical_density_veh_km_lane=22.0, occupancy_setpoint_percent=16.5)
# Round VSL constants for hand computation, 5 lanes: rho_c = 24 x 5 = 120 veh/km,
# C_b = 10000 veh/h (6000 with a lane closed), v_f = 100 km/h (so v_f rho reaches C_b at
# 100 veh/km), eps0 = 0.1, lambda = 50 km/h, delta1 = 4 x 5 = 20 veh/km, delta2 = 1 x 5 =
# 5 veh/km, w rho_j = 20 x 120 x 5 = 12000 veh/h.
ROUND = FeedbackConfig(critical_density_veh_km_lane=24.0, occupancy_setpoint_percent=16.5,
                       vsl_gain_kmh=50.0, vsl_delta1_veh_km_lane=4.0,
                       vsl_delta2_veh_km_lane=1.0, capacity_no_incident_veh_h=10000.0,
                       capacity_incident_veh_h=6000.0, capacity_drop_factor=0.1,
                       free_flow_speed_kmh=100.0, backward_wave_speed_kmh=20.0,
                       jam_density_veh_km_lane=120.0)


def reading(index=1, *, time_s=630.0, density=80.0, occupancy=10.0, onramp=600.0, queue=0.0,
            closed=0, limit=100.0):
    return SectionReading(index=index, time_s=time_s, density_veh_km=density,
                          inflow_veh_h=6000.0, outflow_veh_h=6000.0, onramp_flow_veh_h=onramp,
                          offramp_flow_veh_h=300.0, onramp_queue_m=queue, closed_lanes=closed,
                          travel_times_s=(60.0,), speed_limit_kmh=limit, length_m=1600.0,
                          merge_occupancy_pct=occupancy)


# -- constants and config ---------------------------------------------------------------------

def test_zhang_constants_converted_and_per_lane():
    # 70 mi/h x 1.609344; 20 and 5 veh/mi over the example's 3 lanes, in veh/km/lane.
    assert ZHANG_LAMBDA_KMH == pytest.approx(112.654, abs=1e-3)
    assert ZHANG_DELTA1_VEH_KM_LANE == pytest.approx(20 / 1.609344 / 3)
    assert ZHANG_DELTA1_VEH_KM_LANE == pytest.approx(4.142, abs=1e-3)
    assert ZHANG_DELTA2_VEH_KM_LANE == pytest.approx(1.036, abs=1e-3)
    assert CONFIG.vsl_gain_kmh == ZHANG_LAMBDA_KMH


def test_bottleneck_capacity_by_closed_lanes():
    assert ROUND.bottleneck_capacity_veh_h(0) == 10000.0
    assert ROUND.bottleneck_capacity_veh_h(1) == 6000.0


@pytest.mark.parametrize('kw', [dict(critical_density_veh_km_lane=0.0),
                                dict(rate_min_veh_h=1800.0),
                                dict(occupancy_setpoint_percent=120.0),
                                dict(capacity_drop_factor=1.0),
                                dict(vsl_delta2_veh_km_lane=5.0),
                                dict(critical_density_veh_km_lane=150.0)])
def test_config_rejects_bad_values(kw):
    with pytest.raises(ValueError):
        dataclasses.replace(CONFIG, **kw)


# -- ALINEA ---------------------------------------------------------------------------------

def test_alinea_increments():
    # 70 veh/h per % x (16.5 - 18.5) % = -140 veh/h; and +140 below the set-point.
    assert alinea_rate_veh_h(1000.0, 18.5, 16.5) == pytest.approx(860.0)
    assert alinea_rate_veh_h(1000.0, 14.5, 16.5) == pytest.approx(1140.0)
    assert alinea_rate_veh_h(1000.0, 16.5, 16.5) == pytest.approx(1000.0)


def test_alinea_clamps():
    assert alinea_rate_veh_h(1750.0, 14.5, 16.5) == 1800.0
    assert alinea_rate_veh_h(450.0, 18.5, 16.5) == 400.0
    assert alinea_rate_veh_h(1000.0, 30.0, 16.5, 70.0, 500.0, 1500.0) == 500.0


# -- queue override ----------------------------------------------------------------------------

def test_queue_vehicles_and_arrivals():
    assert queue_vehicles(300.0) == pytest.approx(40.0)
    assert queue_vehicles(-1.0) == 0.0
    # 600 veh/h left the meter and the queue grew 36 -> 40 veh in 30 s: +480 veh/h arrived.
    assert ramp_arrivals_veh_h(600.0, 40.0, 36.0, 30.0) == pytest.approx(1080.0)
    assert ramp_arrivals_veh_h(600.0, 40.0, None, 30.0) == 600.0
    assert ramp_arrivals_veh_h(100.0, 0.0, 40.0, 30.0) == 0.0


def test_queue_override_rate():
    w_max = 400.0 / 7.5
    # 40 veh queued: 13.33 veh of room = 1600 veh/h over 30 s, demand 900 -> -700 (inactive).
    assert queue_override_rate_veh_h(40.0, w_max, 900.0, 30.0) == pytest.approx(-700.0)
    # 52 veh queued: 1.33 veh of room = 160 veh/h -> r_w = 740 veh/h.
    assert queue_override_rate_veh_h(52.0, w_max, 900.0, 30.0) == pytest.approx(740.0)
    # Full: r_w = d.
    assert queue_override_rate_veh_h(w_max, w_max, 900.0, 30.0) == pytest.approx(900.0)


# -- rate -> red ---------------------------------------------------------------------------

@pytest.mark.parametrize('rate,red', [(400.0, 6.0), (514.0, 3600 / 514 - 3), (900.0, 1.0),
                                      (1800.0, 0.0), (2500.0, 0.0), (1300.0, 0.0),
                                      (300.0, 6.0), (720.0, 2.0)])
def test_red_time_continuous(rate, red):
    assert red_time_s(rate) == pytest.approx(red)


@pytest.mark.parametrize('rate,red', [(400.0, 6.0), (514.0, 4.0), (900.0, 1.0), (1800.0, 0.0),
                                      (450.0, 6.0), (480.0, 4.0), (1100.0, 0.5),
                                      (1500.0, 0.0), (650.0, 3.0)])
def test_red_time_snapped_to_paper_set(rate, red):
    assert red_time_s(rate, snap=True) == red


@pytest.mark.parametrize('red', [0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0])
def test_rate_for_red_is_the_inverse_of_the_snapped_red(red):
    # the paper's table: 1800, 1029, 900, 800, 720, 600, 514, 400 veh/h
    assert red_time_s(rate_for_red_veh_h(red), snap=True) == red
    assert rate_for_red_veh_h(3.0) == 600.0 and rate_for_red_veh_h(0.0) == 1800.0


def test_red_time_rejects_non_positive_rate():
    with pytest.raises(ValueError):
        red_time_s(0.0)


# -- VSL: the pure laws ------------------------------------------------------------------------

def test_bottleneck_discharge_with_capacity_drop():
    # min(v_f rho, C_b) up to rho_c = 120 veh/km: 100 x 60 = 6000; the C_b = 10000 veh/h
    # plateau from 100 to 120 veh/km;
    assert bottleneck_discharge_veh_h(60.0, 120.0, 10000.0, 0.1, 100.0) == pytest.approx(6000.0)
    assert bottleneck_discharge_veh_h(110.0, 120.0, 10000.0, 0.1, 100.0) == 10000.0
    assert bottleneck_discharge_veh_h(120.0, 120.0, 10000.0, 0.1, 100.0) == 10000.0
    # beyond rho_c the capacity has dropped: (1 - 0.1) x 10000.
    assert bottleneck_discharge_veh_h(120.5, 120.0, 10000.0, 0.1, 100.0) == pytest.approx(9000.0)
    assert bottleneck_discharge_veh_h(300.0, 120.0, 10000.0, 0.1, 100.0) == pytest.approx(9000.0)
    # Zhang's triangular case, rho_c = C_b / v_f = 100: v_f rho up to it, then the drop.
    assert bottleneck_discharge_veh_h(99.0, 100.0, 10000.0, 0.1, 100.0) == pytest.approx(9900.0)
    assert bottleneck_discharge_veh_h(101.0, 100.0, 10000.0, 0.1, 100.0) == pytest.approx(9000.0)


def test_recovery_switching_hysteresis():
    # rho_c = 100, delta2 = 5: enter above 100, leave below 95.
    assert recovering(False, 101.0, 100.0, 5.0) is True
    assert recovering(False, 99.0, 100.0, 5.0) is False      # never congested: regulate
    assert recovering(True, 97.0, 100.0, 5.0) is True        # 95 <= 97 <= 100: keep on
    assert recovering(True, 94.0, 100.0, 5.0) is False       # below rho_c - delta2: off


def test_desired_inflow():
    # q = q_b - (r_b - s_b) - lambda (rho_b - rho* + delta1 [recovery]):
    # 6000 - 300 - 50 (60 - 100) = 7700 veh/h;
    assert desired_inflow_veh_h(6000.0, 300.0, 60.0, 100.0, gain_kmh=50.0,
                                delta1_veh_km=20.0, recovery=False) == pytest.approx(7700.0)
    # recovering at 110 veh/km: 9000 - 300 - 50 (10 + 20) = 7200 veh/h.
    assert desired_inflow_veh_h(9000.0, 300.0, 110.0, 100.0, gain_kmh=50.0,
                                delta1_veh_km=20.0, recovery=True) == pytest.approx(7200.0)


def test_speed_for_flow_free_flow_and_queued():
    # w = 20 km/h, rho_j = 600 veh/km: w rho_j = 12000 veh/h.
    kw = dict(backward_wave_speed_kmh=20.0, jam_density_veh_km=600.0)
    # Free flow: 9200 veh/h at 100 veh/km needs 92 km/h (the capacity at 92 km/h,
    # 92 x 20 x 600 / 112 = 9857 veh/h, is not binding: w q / (w rho_j - q) = 65.7 km/h).
    assert speed_for_flow_kmh(9200.0, 100.0, **kw) == pytest.approx(92.0)
    # Queued section (300 veh/km): q / rho = 30 km/h but the capacity binds:
    # v0 = w q / (w rho_j - q) = 20 x 9000 / 3000 = 60 km/h.
    assert speed_for_flow_kmh(9000.0, 300.0, **kw) == pytest.approx(60.0)
    # Nothing to pass: 0; no finite limit holds the flow: inf.
    assert speed_for_flow_kmh(-100.0, 100.0, **kw) == 0.0
    assert speed_for_flow_kmh(5000.0, 0.0, **kw) == math.inf
    assert speed_for_flow_kmh(12000.0, 100.0, **kw) == math.inf


def test_snap_to_grid():
    assert snap_to_grid_kmh(84.9) == 80.0
    assert snap_to_grid_kmh(85.0) == 90.0
    assert snap_to_grid_kmh(-20.0) == 60.0
    assert snap_to_grid_kmh(130.0) == 100.0
    assert snap_to_grid_kmh(math.inf) == 100.0
    assert snap_to_grid_kmh(float('nan')) == 100.0


def test_next_speed_limit_rate_limited():
    assert next_speed_limit_kmh(100.0, 0.0) == 90.0      # -10 per cycle
    assert next_speed_limit_kmh(90.0, 0.0) == 80.0
    assert next_speed_limit_kmh(60.0, 0.0) == 60.0       # floor
    assert next_speed_limit_kmh(60.0, 100.0) == 70.0     # +10 per cycle
    assert next_speed_limit_kmh(80.0, 83.0) == 80.0      # within half a step: hold
    assert next_speed_limit_kmh(80.0, 76.0) == 80.0
    assert next_speed_limit_kmh(80.0, 74.0) == 70.0
    assert next_speed_limit_kmh(93.0, 100.0) == 100.0    # previous put on the grid first


def test_target_density_open_lanes():
    assert target_density_veh_km(22.0, 5, 0) == 110.0
    assert target_density_veh_km(22.0, 5, 1) == 88.0


def test_incident_lc_advice():
    assert incident_lc_advice([reading(1), reading(2, closed=1)]) is True
    assert incident_lc_advice([reading(1), reading(2)]) is False
    assert incident_lc_advice([]) is False


# -- controllers ------------------------------------------------------------------------------

def alinea(config=CONFIG, sections=((1, True, 5), (2, False, 5)), warmup_s=0.0):
    c = AlineaController(config)
    c.reset(control_layout(*sections, warmup_s=warmup_s))
    return c


def test_alinea_feeds_back_the_merge_occupancy_not_the_section_density():
    # The section is nearly empty (10 veh/km over 5 lanes, 1.5 % as a 7.5 m occupancy) but
    # the detectors downstream of the merge read 20.5 %: ALINEA must meter, by
    # 70 x (16.5 - 20.5) = -280 veh/h.
    c = alinea(dataclasses.replace(CONFIG, snap_red=False))
    c.act(630.0, [reading(1, density=10.0, occupancy=20.5), reading(2)])
    assert c.rate_veh_h(1) == pytest.approx(1800.0 - 280.0)
    # And the other way round: a dense section (150 veh/km, 22.5 % as a 7.5 m occupancy)
    # with free-flowing merge detectors (12.5 %) lets the rate rise, +280 veh/h.
    c.act(660.0, [reading(1, density=150.0, occupancy=12.5), reading(2)])
    assert c.rate_veh_h(1) == pytest.approx(1800.0)
    c.act(690.0, [reading(1, density=150.0, occupancy=20.5), reading(2)])
    c.act(720.0, [reading(1, density=150.0, occupancy=12.5), reading(2)])
    assert c.rate_veh_h(1) == pytest.approx(1800.0 - 280.0 + 280.0)


def test_alinea_controller_steps_and_clamps():
    c = alinea(dataclasses.replace(CONFIG, snap_red=False))
    assert c.name == 'alinea'
    # On the set-point (16.5 %): r stays at 1800, meter off.
    out = c.act(630.0, [reading(1, occupancy=16.5), reading(2, occupancy=30.0)])
    assert set(out.sections) == {1}
    assert out.sections[1].ramp_red_s == 0.0
    assert out.sections[1].speed_limit_kmh is None and out.sections[1].lc_advice is None
    assert out.incident_lc_advice is None
    # 22.5 %, 6 points above: -420 veh/h per cycle.
    out = c.act(660.0, [reading(1, occupancy=22.5), reading(2)])
    assert c.rate_veh_h(1) == pytest.approx(1380.0)
    assert out.sections[1].ramp_red_s == 0.0            # 1380 > 1200: still off
    c.act(690.0, [reading(1, occupancy=22.5), reading(2)])
    assert c.rate_veh_h(1) == pytest.approx(960.0)
    c.act(720.0, [reading(1, occupancy=22.5), reading(2)])
    assert c.rate_veh_h(1) == pytest.approx(540.0)
    out = c.act(750.0, [reading(1, occupancy=22.5), reading(2)])
    assert c.rate_veh_h(1) == 400.0                      # clamped
    assert out.sections[1].ramp_red_s == pytest.approx(6.0)
    # Below the set-point the rate climbs back: 11 % -> +385 veh/h.
    c.act(780.0, [reading(1, occupancy=11.0), reading(2)])
    assert c.rate_veh_h(1) == pytest.approx(400.0 + 70 * (16.5 - 11.0))


def test_queue_override_engages_and_caps():
    c = alinea()
    # Heavy mainline drives ALINEA to the floor.
    for t in (630.0, 660.0, 690.0, 720.0, 750.0):
        c.act(t, [reading(1, occupancy=22.5, onramp=400.0, queue=300.0), reading(2)])
    assert c.rate_veh_h(1) == 400.0
    # The queue grows 300 -> 390 m (40 -> 52 veh) while 400 veh/h left: d = 400 + 12 x 120
    # = 1840 veh/h; room 1.33 veh = 160 veh/h -> r_w = 1680 veh/h overrides ALINEA's 400.
    out = c.act(780.0, [reading(1, occupancy=22.5, onramp=400.0, queue=390.0), reading(2)])
    assert c.rate_veh_h(1) == pytest.approx(1680.0)
    assert out.sections[1].ramp_red_s == 0.0            # snapped to the nearest: 1800
    # Queue at the storage and still growing fast: r_w above 1800 is capped at r_max.
    # d = 1700 + 1.33 x 120 = 1860 veh/h, r_w = 1860 - 0.
    c.act(810.0, [reading(1, occupancy=22.5, onramp=1700.0, queue=400.0), reading(2)])
    assert c.rate_veh_h(1) == 1800.0
    # Queue gone: ALINEA takes over again from the last commanded rate (anti-windup).
    c.act(840.0, [reading(1, occupancy=22.5, onramp=1000.0, queue=0.0), reading(2)])
    assert c.rate_veh_h(1) == pytest.approx(1800.0 - 420.0)


def test_queue_override_off():
    c = alinea(dataclasses.replace(CONFIG, queue_override=False))
    for t in (630.0, 660.0, 690.0, 720.0, 750.0, 780.0):
        c.act(t, [reading(1, occupancy=22.5, onramp=400.0, queue=400.0), reading(2)])
    assert c.rate_veh_h(1) == 400.0


def test_alinea_controller_warmup_and_unknown_section():
    c = alinea(warmup_s=600.0)
    assert c.act(300.0, [reading(1, occupancy=22.5), reading(2)]).sections == {}
    assert c.rate_veh_h(1) == 1800.0                    # no update during the warm-up
    with pytest.raises(ValueError):
        c.act(630.0, [reading(7)])


def feedback(config=ROUND, sections=((1, True, 5), (2, True, 5), (3, False, 5))):
    c = FeedbackController(config)
    c.reset(control_layout(*sections))
    return c


def test_feedback_desired_speeds_hand_computed():
    """ROUND, 5 lanes: rho_c = 120 veh/km, C_b = 10000 veh/h, v_f = 100 km/h, lambda = 50,
    delta1 = 20, delta2 = 5, w rho_j = 12000 veh/h; section 2's ramps: 600 on, 300 off (net
    300); section 1's limit regulates section 2."""
    c = feedback()

    def desired(rho_1, rho_2):
        seq = [reading(1, density=rho_1), reading(2, density=rho_2), reading(3)]
        return c.desired_speed_kmh(seq[0], {r.index: r for r in seq})

    # Light, rho_2 = 60: q_2 = 100 x 60 = 6000; q = 6000 - 300 - 50 (60 - 120) = 8700 veh/h;
    # from rho_1 = 100: 8700 / 100 = 87 km/h (the capacity form, 20 x 8700 / 3300 = 52.7,
    # does not bind).
    assert desired(100.0, 60.0) == pytest.approx(87.0)
    assert not c.in_recovery(2)
    # On the plateau, rho_2 = 114: q_2 = min(11400, 10000) = 10000; q = 10000 - 300 -
    # 50 (-6) = 10000 veh/h; from rho_1 = 80: 125 km/h (above the grid: 100).
    assert desired(80.0, 114.0) == pytest.approx(125.0)
    # From a denser section 1 (125 veh/km) q / rho = 80 km/h, but the capacity at the limit
    # binds: 20 x 10000 / (12000 - 10000) = 100 km/h.
    assert desired(125.0, 114.0) == pytest.approx(100.0)
    # Congested, rho_2 = 130 > rho_c: the capacity has dropped to 9000 veh/h and the law
    # recovers towards rho_c - delta1 = 100: 9000 - 300 - 50 (10 + 20) = 7200; / 100 = 72.
    assert desired(100.0, 130.0) == pytest.approx(72.0)
    assert c.in_recovery(2)
    # Still recovering at 117 (>= rho_c - delta2 = 115): q_2 = 10000,
    # 10000 - 300 - 50 (-3 + 20) = 8850 veh/h; / 100 = 88.5 km/h.
    assert desired(100.0, 117.0) == pytest.approx(88.5)
    assert c.in_recovery(2)
    # Below 115 the recovery ends: rho_2 = 114, q = 10000 veh/h as above; / 100 = 100.
    assert desired(100.0, 114.0) == pytest.approx(100.0)
    assert not c.in_recovery(2)
    # A queue in section 1 (300 veh/km) with rho_2 = 118: q = 10000 - 300 + 100 = 9800;
    # 9800 / 300 = 32.7 km/h, but the capacity binds: 20 x 9800 / (12000 - 9800) = 89.1.
    assert desired(300.0, 118.0) == pytest.approx(20 * 9800 / 2200)


def test_feedback_controller_vsl_lowers_and_restores():
    c = feedback()
    assert c.name == 'feedback'
    # Section 2 congested (130 veh/km): v_des(1) = 72 -> 70, at -10 per cycle.
    seq = [reading(1, density=100.0), reading(2, density=130.0), reading(3, density=50.0)]
    out = c.act(630.0, seq)
    assert out.sections[1].speed_limit_kmh == 90.0
    # Section 3 is light (50 veh/km; its readings' ramps net 300 veh/h): 5000 - 300 +
    # 50 x 70 = 8200 veh/h from section 2's 130 veh/km is 63.1 km/h -> 60, at -10 a cycle.
    assert out.sections[2].speed_limit_kmh == 90.0
    assert out.sections[3].speed_limit_kmh == 100.0      # last: nothing downstream
    assert [c.act(t, seq).sections[1].speed_limit_kmh for t in (660, 690, 720)] == \
        [80.0, 70.0, 70.0]
    assert c.act(750.0, seq).sections[2].speed_limit_kmh == 60.0
    # Section 2 at 117: still recovering (88.5 -> 90), then at 114 it regulates (100),
    # then light (60 veh/km, section 1 at 80): 108.75 -> 100 at +10 per cycle.
    assert c.act(780.0, [reading(1, density=100.0), reading(2, density=117.0),
                         reading(3, density=50.0)]).sections[1].speed_limit_kmh == 80.0
    assert c.act(810.0, [reading(1, density=100.0), reading(2, density=114.0),
                         reading(3, density=50.0)]).sections[1].speed_limit_kmh == 90.0
    light = [reading(1, density=80.0), reading(2, density=60.0), reading(3, density=50.0)]
    assert c.act(840.0, light).sections[1].speed_limit_kmh == 100.0
    assert c.act(870.0, light).sections[1].speed_limit_kmh == 100.0


def test_feedback_controller_incident():
    c = feedback()
    # Section 2 has a closed lane: 4 open lanes, rho_c = 96, C_b = 6000, delta1 = 16;
    # density 100 > 96: dropped to 5400 veh/h, 5400 - 300 - 50 (4 + 16) = 4100 veh/h,
    # from 95 veh/km 43.2 km/h -> the 60 floor, at -10 per cycle.
    seq = [reading(1, density=95.0), reading(2, density=100.0, closed=1),
           reading(3, density=50.0)]
    out = c.act(630.0, seq)
    assert out.incident_lc_advice is True
    assert c.in_recovery(2)
    assert out.sections[1].speed_limit_kmh == 90.0
    assert [c.act(t, seq).sections[1].speed_limit_kmh for t in (660, 690, 720, 750)] == \
        [80.0, 70.0, 60.0, 60.0]
    # Lane reopened at 100 veh/km (5 lanes, rho_c = 120): below 120 - 5, so the recovery
    # ends; 10000 - 300 + 50 x 20 = 10700 veh/h, / 95 = 113 km/h: restoring at +10 a cycle.
    clear = [reading(1, density=95.0), reading(2, density=100.0), reading(3, density=50.0)]
    out = c.act(780.0, clear)
    assert out.incident_lc_advice is False
    assert not c.in_recovery(2)
    assert out.sections[1].speed_limit_kmh == 70.0


def test_feedback_controller_commands_and_start_limit():
    c = feedback()
    # Starts from the reading's limit, put on the grid (73 -> 70), then +10.
    out = c.act(630.0, [reading(1, limit=73.0), reading(2, density=50.0),
                        reading(3, density=50.0, limit=100.0)])
    assert out.sections[1].speed_limit_kmh == 80.0
    # On-ramp sections: merge LC held off, a red time; no on-ramp: both None.
    assert out.sections[1].lc_advice is False and out.sections[1].ramp_red_s == 0.0
    assert out.sections[3].lc_advice is None and out.sections[3].ramp_red_s is None
    assert out.upstream_speed_kmh is None


def test_feedback_controller_warmup_and_reset():
    c = FeedbackController(ROUND)
    c.reset(control_layout((1, True, 5), (2, False, 5), warmup_s=600.0))
    congested = [reading(1, density=100.0, occupancy=22.5), reading(2, density=130.0)]
    assert c.act(300.0, congested) == Commands()
    assert not c.in_recovery(2)                           # nothing evaluated in the warm-up
    out = c.act(630.0, congested)
    assert out.sections[1].speed_limit_kmh == 90.0
    assert c.in_recovery(2)
    c.reset(control_layout((1, True, 5), (2, False, 5)))  # forgets limit, mode and rate
    assert not c.in_recovery(2)
    out = c.act(630.0, [reading(1, density=100.0, occupancy=22.5, limit=100.0),
                        reading(2, density=130.0)])
    assert out.sections[1].speed_limit_kmh == 90.0
    assert c.rate_veh_h(1) == pytest.approx(1800.0 - 70 * (22.5 - 16.5))
