"""Baselines wired into runs: config/feedback.yaml, the controller registry, the queue
override on a real (short) SUMO run."""

from helpers import control_layout
import pytest

from ftc_contracts.config import ConfigError
from ftc_ros.baselines.feedback import (KM_PER_MILE, AlineaController, FeedbackConfig,
                                        FeedbackController)
from ftc_ros.baselines.feedback_config import load_feedback_config
from ftc_ros.registry import CONTROLLERS
from sim_ros.runner import RunSetup, run


def test_shipped_feedback_config():
    c = load_feedback_config()
    # The measured value (docs/BASELINES.md); o_set is its occupancy at 7.5 m per vehicle.
    assert 20.0 < c.critical_density_veh_km_lane < 40.0
    assert c.setpoint_percent() == pytest.approx(0.75 * c.critical_density_veh_km_lane)
    assert c.alinea_gain_veh_h_per_percent == 70.0
    assert c.vsl_gain_kmh == pytest.approx(70 * KM_PER_MILE)
    assert c.vsl_band_veh_km == pytest.approx(20 / KM_PER_MILE)
    assert c.vsl_margin_veh_km == pytest.approx(5 / KM_PER_MILE)
    assert c.queue_override and c.queue_max_m == 400.0


def _write(tmp_path, text):
    p = tmp_path / 'feedback.yaml'
    p.write_text(text)
    return p


GOOD = """feedback:
  critical_density_veh_km_lane: 28.4
  alinea: {gain_veh_h_per_percent: 70, occupancy_setpoint_percent: null,
           rate_min_veh_h: 400, rate_max_veh_h: 1800, snap_red: true}
  queue_override: {enabled: true, queue_max_m: 400, jam_spacing_m: 7.5}
  vsl: {lambda_mi_h: 70, delta1_veh_mi: 20, delta2_veh_mi: 5, density: downstream}
"""


@pytest.mark.parametrize('old,new,key', [
    ('critical_density_veh_km_lane: 28.4', 'critical_density_veh_km_lane: 0',
     'feedback.critical_density_veh_km_lane'),
    ('gain_veh_h_per_percent: 70', 'gain_veh_h_per_percnt: 70', 'feedback.alinea'),
    ('density: downstream', 'density: upstream', 'feedback.vsl.density'),
    ('rate_min_veh_h: 400', 'rate_min_veh_h: 1900', 'feedback.alinea.rate_min_veh_h'),
    ('enabled: true', 'enabled: 1', 'feedback.queue_override.enabled'),
])
def test_bad_feedback_config_names_file_and_key(tmp_path, old, new, key):
    load_feedback_config(_write(tmp_path, GOOD))
    path = _write(tmp_path, GOOD.replace(old, new))
    with pytest.raises(ConfigError, match=key.replace('.', r'\.')) as err:
        load_feedback_config(path)
    assert str(path) in str(err.value)


def test_registry_has_the_five_controllers():
    assert set(CONTROLLERS) == {'none', 'feedback', 'ql_uncoordinated', 'ql_coordinated',
                                'alinea'}
    assert isinstance(CONTROLLERS['feedback'](), FeedbackController)
    alinea = CONTROLLERS['alinea']()
    assert isinstance(alinea, AlineaController) and alinea.name == 'alinea'


@pytest.mark.requires_sumo
@pytest.mark.slow
def test_queue_override_caps_the_onramp_queue(make_plan, book, single_section_net):
    """ALINEA held at its floor (set-point 0.5 %): the ramp queue grows past w_max without
    the override and stays near it with the override (w_max = 100 m for a short run)."""
    plan = make_plan(1, duration_s=900, warmup_s=60, factor=1.6)
    w_max = 100.0
    peaks = {}
    for override in (False, True):
        cfg = FeedbackConfig(28.4, occupancy_setpoint_percent=0.5, queue_override=override,
                             queue_max_m=w_max)
        c = AlineaController(cfg)
        result = run(RunSetup(plan, book, net=single_section_net), c)
        queues = [cycle[0].onramp_queue_m for cycle in result.section_log]
        peaks[override] = max(queues)
        if not override:
            assert c.rate_veh_h(1) == cfg.rate_min_veh_h     # ALINEA alone stays at 400
    assert peaks[False] > 2.0 * w_max
    # Cycle-mean readings and a one-cycle-ahead law: a burst may overshoot w_max a little.
    assert peaks[True] < 1.5 * w_max


def _reading(index, density, limit=100.0):
    from ftc_contracts.readings import SectionReading
    return SectionReading(index=index, time_s=630.0, density_veh_km=density,
                          inflow_veh_h=6000.0, outflow_veh_h=6000.0, onramp_flow_veh_h=600.0,
                          offramp_flow_veh_h=300.0, onramp_queue_m=0.0, closed_lanes=0,
                          travel_times_s=(60.0,), speed_limit_kmh=limit, length_m=1600.0)


def test_shipped_constants_hand_computed_steps():
    """The shipped config, by hand: k_c 28.0 x 5 lanes = rho* 140 veh/km, delta2 3.107."""
    cfg = load_feedback_config()
    c = FeedbackController(cfg)
    c.reset(control_layout((1, True, 5), (2, False, 5)))
    rho_star = 5 * cfg.critical_density_veh_km_lane
    # Section 2 two veh/km above rho* - delta2: v_des = 100 - 112.654 x 2 / 12.427 = 81.9
    # -> grid 80, at most -10 a cycle: 90 then 80.  Section 1 (density 150 / 5 lanes x 7.5 m
    # = 22.5 % occupancy): ALINEA r = 1800 + 70 (21.0 - 22.5) = 1695 veh/h -> red 0 (off).
    seq = [_reading(1, 150.0), _reading(2, rho_star - cfg.vsl_margin_veh_km + 2.0)]
    out = c.act(630.0, seq)
    assert out.sections[1].speed_limit_kmh == 90.0
    assert c.rate_veh_h(1) == pytest.approx(1800.0 + 70.0 * (cfg.setpoint_percent() - 22.5))
    assert c.rate_veh_h(1) == pytest.approx(1695.0)
    assert out.sections[1].ramp_red_s == 0.0
    out = c.act(660.0, seq)
    assert out.sections[1].speed_limit_kmh == 80.0
    assert c.act(690.0, seq).sections[1].speed_limit_kmh == 80.0
