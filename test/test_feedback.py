"""Tests of ftc_ros.baselines.feedback: laws against hand-computed steps, controllers on readings."""
import dataclasses

from helpers import control_layout
import pytest

from ftc_contracts.control import Commands
from ftc_contracts.readings import SectionReading
from ftc_ros.baselines.feedback import (ZHANG_DELTA1_VEH_KM, ZHANG_DELTA2_VEH_KM, ZHANG_LAMBDA_KMH,
                                        AlineaController, FeedbackConfig, FeedbackController,
                                        alinea_rate_veh_h, incident_lc_advice,
                                        next_speed_limit_kmh, occupancy_percent,
                                        queue_override_rate_veh_h, queue_vehicles,
                                        ramp_arrivals_veh_h, red_time_s, snap_to_grid_kmh,
                                        target_density_veh_km, vsl_target_kmh)

# Critical density 22 veh/km/lane: o_set = 22 x 7.5 m / 1000 x 100 = 16.5 %.
CONFIG = FeedbackConfig(critical_density_veh_km_lane=22.0)
# Round VSL constants for hand computation: slope 100 / 10 = 10 km/h per veh/km.
ROUND = FeedbackConfig(critical_density_veh_km_lane=22.0, vsl_gain_kmh=100.0,
                       vsl_band_veh_km=10.0, vsl_margin_veh_km=5.0)


def reading(index=1, *, time_s=630.0, density=80.0, onramp=600.0, queue=0.0, closed=0,
            limit=100.0):
    return SectionReading(index=index, time_s=time_s, density_veh_km=density,
                          inflow_veh_h=6000.0, outflow_veh_h=6000.0, onramp_flow_veh_h=onramp,
                          offramp_flow_veh_h=300.0, onramp_queue_m=queue, closed_lanes=closed,
                          travel_times_s=(60.0,), speed_limit_kmh=limit, length_m=1600.0)


# -- constants and occupancy ----------------------------------------------------------------

def test_zhang_constants_converted():
    assert ZHANG_LAMBDA_KMH == pytest.approx(112.654, abs=1e-3)
    assert ZHANG_DELTA1_VEH_KM == pytest.approx(12.427, abs=1e-3)
    assert ZHANG_DELTA2_VEH_KM == pytest.approx(3.107, abs=1e-3)
    assert CONFIG.vsl_gain_kmh == ZHANG_LAMBDA_KMH


def test_occupancy_percent():
    assert occupancy_percent(110.0, 5) == pytest.approx(16.5)      # 22/lane x 7.5 m
    assert occupancy_percent(110.0, 5, 5.0, 0.0) == pytest.approx(11.0)  # point loop
    assert occupancy_percent(1000 / 7.5, 1) == pytest.approx(100.0)  # jam density
    with pytest.raises(ValueError):
        occupancy_percent(10.0, 0)


def test_setpoint_from_critical_density_or_config():
    assert CONFIG.setpoint_percent() == pytest.approx(16.5)
    assert FeedbackConfig(22.0, occupancy_setpoint_percent=18.0).setpoint_percent() == 18.0


@pytest.mark.parametrize('kw', [dict(critical_density_veh_km_lane=0.0),
                                dict(critical_density_veh_km_lane=22.0, rate_min_veh_h=1800.0),
                                dict(critical_density_veh_km_lane=22.0, vsl_density='up'),
                                dict(critical_density_veh_km_lane=22.0,
                                     occupancy_setpoint_percent=120.0)])
def test_config_rejects_bad_values(kw):
    with pytest.raises(ValueError):
        FeedbackConfig(**kw)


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


def test_red_time_rejects_non_positive_rate():
    with pytest.raises(ValueError):
        red_time_s(0.0)


# -- VSL ------------------------------------------------------------------------------------

def test_vsl_target():
    # rho* 110, margin 5: starts lowering at 105; 10 km/h per veh/km.
    assert vsl_target_kmh(100.0, 110.0, gain_kmh=100, band_veh_km=10, margin_veh_km=5) == 100
    assert vsl_target_kmh(107.0, 110.0, gain_kmh=100, band_veh_km=10, margin_veh_km=5) == 80
    assert vsl_target_kmh(115.0, 110.0, gain_kmh=100, band_veh_km=10, margin_veh_km=5) == 0
    # Zhang's constants: 1 veh/km above rho* - delta2 lowers by lambda / delta1 = 9.06 km/h.
    v = vsl_target_kmh(110.0 - ZHANG_DELTA2_VEH_KM + 1.0, 110.0)
    assert v == pytest.approx(100.0 - 70.0 / 20.0 * 1.609344 ** 2)


def test_snap_to_grid():
    assert snap_to_grid_kmh(84.9) == 80.0
    assert snap_to_grid_kmh(85.0) == 90.0
    assert snap_to_grid_kmh(-20.0) == 60.0
    assert snap_to_grid_kmh(130.0) == 100.0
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


def test_alinea_controller_steps_and_clamps():
    c = alinea(dataclasses.replace(CONFIG, snap_red=False))
    assert c.name == 'alinea'
    # Density 110 (o = 16.5 %, on the set-point): r stays at 1800, meter off.
    out = c.act(630.0, [reading(1, density=110.0), reading(2, density=110.0)])
    assert set(out.sections) == {1}
    assert out.sections[1].ramp_red_s == 0.0
    assert out.sections[1].speed_limit_kmh is None and out.sections[1].lc_advice is None
    assert out.incident_lc_advice is None
    # Density 150: o = 22.5 %, 6 points above: -420 veh/h per cycle.
    out = c.act(660.0, [reading(1, density=150.0), reading(2)])
    assert c.rate_veh_h(1) == pytest.approx(1380.0)
    assert out.sections[1].ramp_red_s == 0.0            # 1380 > 1200: still off
    c.act(690.0, [reading(1, density=150.0), reading(2)])
    assert c.rate_veh_h(1) == pytest.approx(960.0)
    c.act(720.0, [reading(1, density=150.0), reading(2)])
    assert c.rate_veh_h(1) == pytest.approx(540.0)
    out = c.act(750.0, [reading(1, density=150.0), reading(2)])
    assert c.rate_veh_h(1) == 400.0                      # clamped
    assert out.sections[1].ramp_red_s == pytest.approx(6.0)
    # Below the set-point the rate climbs back: o = 11 % -> +385 veh/h.
    c.act(780.0, [reading(1, density=80.0 - 6.666666666666667), reading(2)])
    assert c.rate_veh_h(1) == pytest.approx(400.0 + 70 * (16.5 - 11.0))


def test_queue_override_engages_and_caps():
    c = alinea()
    # Heavy mainline drives ALINEA to the floor.
    for t in (630.0, 660.0, 690.0, 720.0, 750.0):
        c.act(t, [reading(1, density=150.0, onramp=400.0, queue=300.0), reading(2)])
    assert c.rate_veh_h(1) == 400.0
    # The queue grows 300 -> 390 m (40 -> 52 veh) while 400 veh/h left: d = 400 + 12 x 120
    # = 1840 veh/h; room 1.33 veh = 160 veh/h -> r_w = 1680 veh/h overrides ALINEA's 400.
    out = c.act(780.0, [reading(1, density=150.0, onramp=400.0, queue=390.0), reading(2)])
    assert c.rate_veh_h(1) == pytest.approx(1680.0)
    assert out.sections[1].ramp_red_s == 0.0            # snapped to the nearest: 1800
    # Queue at the storage and still growing fast: r_w above 1800 is capped at r_max.
    # d = 1700 + 1.33 x 120 = 1860 veh/h, r_w = 1860 - 0.
    c.act(810.0, [reading(1, density=150.0, onramp=1700.0, queue=400.0), reading(2)])
    assert c.rate_veh_h(1) == 1800.0
    # Queue gone: ALINEA takes over again from the last commanded rate (anti-windup).
    c.act(840.0, [reading(1, density=150.0, onramp=1000.0, queue=0.0), reading(2)])
    assert c.rate_veh_h(1) == pytest.approx(1800.0 - 420.0)


def test_queue_override_off():
    c = alinea(dataclasses.replace(CONFIG, queue_override=False))
    for t in (630.0, 660.0, 690.0, 720.0, 750.0, 780.0):
        c.act(t, [reading(1, density=150.0, onramp=400.0, queue=400.0), reading(2)])
    assert c.rate_veh_h(1) == 400.0


def test_alinea_controller_warmup_and_unknown_section():
    c = alinea(warmup_s=600.0)
    assert c.act(300.0, [reading(1, density=150.0), reading(2)]).sections == {}
    assert c.rate_veh_h(1) == 1800.0                    # no update during the warm-up
    with pytest.raises(ValueError):
        c.act(630.0, [reading(7)])


def feedback(config=ROUND, sections=((1, True, 5), (2, True, 5), (3, False, 5))):
    c = FeedbackController(config)
    c.reset(control_layout(*sections))
    return c


def test_feedback_controller_vsl_lowers_and_restores():
    c = feedback()
    assert c.name == 'feedback'
    # Section 2 (downstream of 1) at 107 veh/km: v_des(1) = 100 - 10 x 2 = 80 -> 90, 80.
    seq = [reading(1, density=100.0), reading(2, density=107.0), reading(3, density=50.0)]
    out = c.act(630.0, seq)
    assert out.sections[1].speed_limit_kmh == 90.0
    assert out.sections[2].speed_limit_kmh == 100.0      # section 3 is light
    assert out.sections[3].speed_limit_kmh == 100.0      # last: its own density
    out = c.act(660.0, seq)
    assert out.sections[1].speed_limit_kmh == 80.0
    out = c.act(690.0, seq)
    assert out.sections[1].speed_limit_kmh == 80.0      # at the law's value: holds
    # Density falls below rho* - delta2 = 105: restored at +10 per cycle.
    light = [reading(1, density=100.0), reading(2, density=90.0), reading(3, density=50.0)]
    assert c.act(720.0, light).sections[1].speed_limit_kmh == 90.0
    assert c.act(750.0, light).sections[1].speed_limit_kmh == 100.0
    assert c.act(780.0, light).sections[1].speed_limit_kmh == 100.0


def test_feedback_controller_incident():
    c = feedback()
    # Section 2 has a closed lane: rho* = 22 x 4 = 88, margin 5 -> lowering from 83;
    # density 90 -> v_des(1) = 100 - 10 x 7 = 30 -> 60 floor, but only -10 per cycle.
    seq = [reading(1, density=60.0), reading(2, density=90.0, closed=1),
           reading(3, density=50.0)]
    out = c.act(630.0, seq)
    assert out.incident_lc_advice is True
    assert out.sections[1].speed_limit_kmh == 90.0
    assert [c.act(t, seq).sections[1].speed_limit_kmh for t in (660, 690, 720, 750)] == \
        [80.0, 70.0, 60.0, 60.0]
    clear = [reading(1, density=60.0), reading(2, density=90.0), reading(3, density=50.0)]
    out = c.act(780.0, clear)
    assert out.incident_lc_advice is False
    assert out.sections[1].speed_limit_kmh == 70.0      # 90 < 105: restoring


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


def test_feedback_controller_own_density_option():
    c = feedback(dataclasses.replace(ROUND, vsl_density='own'))
    seq = [reading(1, density=107.0), reading(2, density=50.0), reading(3, density=50.0)]
    out = c.act(630.0, seq)
    assert out.sections[1].speed_limit_kmh == 90.0
    assert out.sections[2].speed_limit_kmh == 100.0


def test_feedback_controller_warmup_and_reset():
    c = FeedbackController(ROUND)
    c.reset(control_layout((1, True, 5), warmup_s=600.0))
    assert c.act(300.0, [reading(1, density=150.0)]) == Commands()
    out = c.act(630.0, [reading(1, density=150.0)])
    assert out.sections[1].speed_limit_kmh == 90.0
    c.reset(control_layout((1, True, 5)))                 # forgets the limit and the rate
    out = c.act(630.0, [reading(1, density=150.0, limit=100.0)])
    assert out.sections[1].speed_limit_kmh == 90.0
    assert c.rate_veh_h(1) == pytest.approx(1800.0 - 70 * (22.5 - 16.5))


