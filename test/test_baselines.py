"""Baselines wired into runs: config/feedback.yaml, the controller registry, the queue
override on a real (short) SUMO run, the measurement of the ALINEA set-point."""

from helpers import control_layout
import pytest

from ftc_contracts.config import ConfigError, config_path
from ftc_contracts.readings import SectionReading
from ftc_ros.agent.config import load_agent_config
from ftc_ros.baselines.feedback import (KM_PER_MILE, AlineaController, FeedbackConfig,
                                        FeedbackController)
from ftc_ros.baselines.feedback_config import load_feedback_config
from ftc_ros.registry import CONTROLLERS
from sim_ros.fundamental_diagram import (FdSeries, binned_occupancy, critical_occupancy,
                                         critical_point)
from sim_ros.runner import RunSetup, run


def test_shipped_feedback_config():
    c = load_feedback_config()
    # The measured values (docs/BASELINES.md, measure_fd): the critical density, and the
    # merge detectors' critical occupancy as ALINEA's set-point.
    assert 20.0 < c.critical_density_veh_km_lane < 40.0
    assert 5.0 < c.occupancy_setpoint_percent < 25.0
    assert c.alinea_gain_veh_h_per_percent == 70.0
    # Zhang's constants: lambda converted, delta1 and delta2 per lane of his 3-lane example.
    assert c.vsl_gain_kmh == pytest.approx(70 * KM_PER_MILE)
    assert c.vsl_delta1_veh_km_lane == pytest.approx(20 / KM_PER_MILE / 3)
    assert c.vsl_delta2_veh_km_lane == pytest.approx(5 / KM_PER_MILE / 3)
    # C_b, eps0, w and rho_j are config/agent.yaml's, not copies.
    agent = load_agent_config()
    assert c.capacity_no_incident_veh_h == agent.capacity_no_incident_veh_h
    assert c.capacity_incident_veh_h == agent.capacity_incident_veh_h
    assert c.capacity_drop_factor == agent.capacity_drop_factor
    assert c.backward_wave_speed_kmh == agent.upstream_vsl.backward_wave_speed_kmh
    assert c.jam_density_veh_km_lane == agent.upstream_vsl.jam_density_veh_km_lane
    assert c.queue_override and c.queue_max_m == 400.0


def test_feedback_config_takes_the_agent_file(tmp_path):
    agent = tmp_path / 'agent.yaml'
    text = config_path('agent.yaml').read_text()
    agent.write_text(text.replace('incident: 6350', 'incident: 5000')
                     .replace('capacity_drop_factor: 0.05', 'capacity_drop_factor: 0.1'))
    c = load_feedback_config(agent_path=agent)
    assert c.capacity_incident_veh_h == 5000.0 and c.capacity_drop_factor == 0.1


def _write(tmp_path, text):
    p = tmp_path / 'feedback.yaml'
    p.write_text(text)
    return p


GOOD = """feedback:
  critical_density_veh_km_lane: 28.4
  alinea: {gain_veh_h_per_percent: 70, occupancy_setpoint_percent: 14.3,
           rate_min_veh_h: 400, rate_max_veh_h: 1800, snap_red: true}
  queue_override: {enabled: true, queue_max_m: 400, jam_spacing_m: 7.5}
  vsl: {lambda_mi_h: 70, delta1_veh_mi: 20, delta2_veh_mi: 5, example_lanes: 3}
"""


@pytest.mark.parametrize('old,new,key', [
    ('critical_density_veh_km_lane: 28.4', 'critical_density_veh_km_lane: 0',
     'feedback.critical_density_veh_km_lane'),
    ('gain_veh_h_per_percent: 70', 'gain_veh_h_per_percnt: 70', 'feedback.alinea'),
    ('occupancy_setpoint_percent: 14.3', 'occupancy_setpoint_percent: null',
     'feedback.alinea.occupancy_setpoint_percent'),
    ('occupancy_setpoint_percent: 14.3', 'occupancy_setpoint_percent: 0',
     'feedback.alinea.occupancy_setpoint_percent'),
    ('example_lanes: 3', 'example_lanes: 0', 'feedback.vsl.example_lanes'),
    ('delta2_veh_mi: 5', 'delta2_veh_mi: 25', 'feedback.vsl.delta2_veh_mi'),
    ('example_lanes: 3', 'example_lanes: 3, density: own', 'feedback.vsl'),
    ('rate_min_veh_h: 400', 'rate_min_veh_h: 1900', 'feedback.alinea.rate_min_veh_h'),
    ('enabled: true', 'enabled: 1', 'feedback.queue_override.enabled'),
    # named by the file's key, not the law's field (FeedbackConfig.vsl_gain_kmh)
    ('lambda_mi_h: 70', 'lambda_mi_h: 0', 'feedback.vsl.lambda_mi_h: must be > 0'),
    ('gain_veh_h_per_percent: 70', 'gain_veh_h_per_percent: 0',
     'feedback.alinea.gain_veh_h_per_percent: must be > 0'),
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


def _reading(index, density, occupancy=0.0, limit=100.0):
    return SectionReading(index=index, time_s=630.0, density_veh_km=density,
                          inflow_veh_h=6000.0, outflow_veh_h=6000.0, onramp_flow_veh_h=600.0,
                          offramp_flow_veh_h=300.0, onramp_queue_m=0.0, closed_lanes=0,
                          travel_times_s=(60.0,), speed_limit_kmh=limit, length_m=1600.0,
                          merge_occupancy_pct=occupancy)


def test_shipped_constants_hand_computed_steps():
    """The shipped config by hand, section 2 (5 lanes, ramps 600 on, 300 off) regulated by
    section 1's limit: rho_c = 28.1 x 5 = 140.5 veh/km, C_b = 9900 veh/h, v_f = 100 km/h
    (v_f rho reaches C_b at 99 veh/km), eps0 = 0.05, lambda = 112.654 km/h, delta1 =
    4.1425 x 5 = 20.712, delta2 = 5.178 veh/km, w rho_j = 19.4 x 133.3 x 5 = 12930 veh/h."""
    cfg = load_feedback_config()
    assert cfg.critical_density_veh_km_lane == 28.1 and cfg.capacity_no_incident_veh_h == 9900
    assert cfg.free_flow_speed_kmh == 100 and cfg.capacity_drop_factor == 0.05
    c = FeedbackController(cfg)
    c.reset(control_layout((1, True, 5), (2, False, 5)))

    def desired(controller, cycle):
        return controller.desired_speed_kmh(cycle[0], {r.index: r for r in cycle})

    # Section 2 at 150 veh/km, above rho_c: the drop (0.95 x 9900 = 9405 veh/h) and the
    # recovery: q = 9405 - 300 - 112.654 (9.5 + 20.712) = 5701.5 veh/h; from section 1's
    # 150 veh/km 38.0 km/h (the capacity form, 19.4 x 5701.5 / (12930 - 5701.5) = 15.3, is
    # lower) -> the 60 floor, at -10 a cycle.  Section 1's merge detectors at 16.3 %:
    # ALINEA r = 1800 + 70 (14.3 - 16.3) = 1660 veh/h, snapped to the nearest rate, 1800: off.
    congested = [_reading(1, 150.0, occupancy=16.3), _reading(2, 150.0)]
    assert desired(c, congested) == pytest.approx(38.01, abs=0.01)
    out = c.act(630.0, congested)
    assert out.sections[1].speed_limit_kmh == 90.0
    assert c.rate_veh_h(1) == pytest.approx(1660.0)
    assert out.sections[1].ramp_red_s == 0.0
    assert [c.act(t, congested).sections[1].speed_limit_kmh for t in (660, 690, 720, 750)] \
        == [80.0, 70.0, 60.0, 60.0]
    # At 138 veh/km (below rho_c, above rho_c - delta2 = 135.3) it is still recovering:
    # q_2 = C_b = 9900 (the plateau), q = 9900 - 300 - 112.654 (-2.5 + 20.712) = 7548 veh/h;
    # / 100 veh/km = 75.5 km/h -> 80, one step up from 60.
    band = [_reading(1, 100.0), _reading(2, 138.0)]
    assert desired(c, band) == pytest.approx(75.48, abs=0.01)
    assert c.in_recovery(2)
    assert c.act(780.0, band).sections[1].speed_limit_kmh == 70.0
    # A controller that never saw the congestion regulates there: 9900 - 300 + 281.6 =
    # 9882 veh/h; / 100 = 98.8 km/h -> 100.
    fresh = FeedbackController(cfg)
    fresh.reset(control_layout((1, True, 5), (2, False, 5)))
    assert desired(fresh, band) == pytest.approx(98.82, abs=0.01)
    # At 130 veh/km the recovery ends: 9900 - 300 + 112.654 x 10.5 = 10783 veh/h, 107.8
    # km/h: the limit climbs back at +10 a cycle.
    light = [_reading(1, 100.0), _reading(2, 130.0)]
    assert c.act(810.0, light).sections[1].speed_limit_kmh == 80.0
    assert not c.in_recovery(2)


def _series(flow, occupancy, outflow=None):
    n = len(flow)
    return FdSeries('merge', 1, 5, [20.0 + i for i in range(n)], list(flow), list(occupancy),
                    list(outflow if outflow is not None else flow))


def test_critical_occupancy_over_the_best_flow_window():
    # Minutes 2-6 carry the best 5-minute flow (2000 veh/h/lane); their densities 22-26
    # average 24 and their occupancies 12, 13, 14, 15, 16 average 14 %: the set-point is
    # measured over the window that defines the critical density.
    flow = [1000, 1500, 2000, 2000, 2000, 2000, 2000, 1200, 1100]
    occupancy = [5, 8, 12, 13, 14, 15, 16, 25, 30]
    s = _series(flow, occupancy)
    assert critical_point(s) == pytest.approx((24.0, 2000.0))
    assert critical_occupancy(s) == pytest.approx(14.0)
    # The occupancy-vs-flow relation: 2 % bins of the flow past the merge detectors.
    rows = binned_occupancy([_series([1000, 1400, 1600], [5.0, 5.5, 13.0],
                                     outflow=[900, 1300, 1700])])
    assert rows == [(5.0, 1100.0, 2), (13.0, 1700.0, 1)]
