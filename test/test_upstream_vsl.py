"""Unit tests of ftc_ros.agent.upstream_vsl: v0 (eq:v0_VSLcommand) and the L0 bound (eq:l0_bound)."""
import dataclasses
import math

from helpers import agent_yaml
import pytest

from ftc_ros.agent.upstream_vsl import (BottleneckCase, bottleneck_throughput_veh_h,
                                        l0_lower_bound_km, snap_to_vsl_grid,
                                        upstream_speed_limit_kmh)

# w = 20 km/h, rho_j = 600 veh/km -> w rho_j = 12000 veh/h
FD = dict(free_flow_speed_kmh=100.0, backward_wave_speed_kmh=20.0, jam_density_veh_km=600.0)


def test_v0_no_bottleneck_is_free_flow_speed():
    assert upstream_speed_limit_kmh(BottleneckCase.NONE, free_flow_speed_kmh=100.0) == 100.0


def test_v0_bottleneck_without_capacity_drop():
    # 20 * 10000 / (12000 - 10000) = 100 km/h
    v0 = upstream_speed_limit_kmh(BottleneckCase.NO_CAPACITY_DROP,
                                  bottleneck_capacity_veh_h=10000.0, **FD)
    assert v0 == pytest.approx(100.0)
    # 20 * 8000 / (12000 - 8000) = 40 km/h
    assert upstream_speed_limit_kmh(BottleneckCase.NO_CAPACITY_DROP,
                                    bottleneck_capacity_veh_h=8000.0, **FD) \
        == pytest.approx(40.0)


def test_v0_bottleneck_with_capacity_drop():
    # (1 - 0.1) * 10000 = 9000; 20 * 9000 / (12000 - 9000) = 60 km/h
    v0 = upstream_speed_limit_kmh(BottleneckCase.CAPACITY_DROP,
                                  bottleneck_capacity_veh_h=10000.0, capacity_drop_factor=0.1,
                                  **FD)
    assert v0 == pytest.approx(60.0)
    # (1 - 0.05) * 10000 = 9500; 20 * 9500 / 2500 = 76 km/h
    v0 = upstream_speed_limit_kmh(BottleneckCase.CAPACITY_DROP,
                                  bottleneck_capacity_veh_h=10000.0, capacity_drop_factor=0.05,
                                  **FD)
    assert v0 == pytest.approx(76.0)
    assert bottleneck_throughput_veh_h(BottleneckCase.CAPACITY_DROP, 10000.0, 0.05) \
        == pytest.approx(9500.0)


def test_v0_is_the_limit_whose_max_flow_equals_the_throughput():
    # max flow of v0 on a triangular FD: v0 w rho_j / (v0 + w)
    for c_b in (5000.0, 7000.0, 9000.0, 11000.0):
        v0 = upstream_speed_limit_kmh(BottleneckCase.NO_CAPACITY_DROP,
                                      bottleneck_capacity_veh_h=c_b, **FD)
        assert v0 * 20.0 * 600.0 / (v0 + 20.0) == pytest.approx(c_b)


def test_v0_errors():
    # w rho_j = 12000 = C_b -> no finite speed limit
    with pytest.raises(ValueError, match='must exceed'):
        upstream_speed_limit_kmh(BottleneckCase.NO_CAPACITY_DROP,
                                 bottleneck_capacity_veh_h=12000.0, **FD)
    with pytest.raises(ValueError, match='must exceed'):
        upstream_speed_limit_kmh(BottleneckCase.NO_CAPACITY_DROP,
                                 bottleneck_capacity_veh_h=13000.0, **FD)
    with pytest.raises(ValueError, match='capacity_drop_factor'):
        upstream_speed_limit_kmh(BottleneckCase.CAPACITY_DROP,
                                 bottleneck_capacity_veh_h=10000.0, **FD)
    for eps0 in (0.0, 1.0, -0.1, math.nan):
        with pytest.raises(ValueError, match='capacity_drop_factor'):
            upstream_speed_limit_kmh(BottleneckCase.CAPACITY_DROP,
                                     bottleneck_capacity_veh_h=10000.0,
                                     capacity_drop_factor=eps0, **FD)
    with pytest.raises(ValueError, match='backward_wave_speed_kmh'):
        upstream_speed_limit_kmh(BottleneckCase.NO_CAPACITY_DROP, free_flow_speed_kmh=100.0,
                                 jam_density_veh_km=600.0, bottleneck_capacity_veh_h=1.0)
    with pytest.raises(ValueError, match='case'):
        upstream_speed_limit_kmh('none', free_flow_speed_kmh=100.0)


@pytest.mark.parametrize('speed, rounding, expected', [
    (76.0, 'down', 70.0),
    (76.0, 'nearest', 80.0),
    (75.0, 'nearest', 80.0),     # halves go up
    (74.9, 'nearest', 70.0),
    (70.0, 'down', 70.0),
    (64.29, 'down', 60.0),
    (45.0, 'down', 60.0),        # clamp to 60
    (23.1, 'nearest', 60.0),
    (130.0, 'down', 100.0),      # clamp to 100
    (100.0, 'nearest', 100.0),
])
def test_snap_to_vsl_grid(speed, rounding, expected):
    assert snap_to_vsl_grid(speed, rounding=rounding) == expected


def test_snap_errors():
    with pytest.raises(ValueError):
        snap_to_vsl_grid(math.nan)
    with pytest.raises(ValueError, match='rounding'):
        snap_to_vsl_grid(70.0, rounding='up')


L0_ARGS = dict(free_flow_speed_kmh=100.0, mean_density_veh_km=90.0,
               bottleneck_capacity_veh_h=8000.0, capacity_drop_factor=0.1,
               upstream_speed_limit_kmh=60.0, upstream_density_veh_km=80.0,
               bottleneck_distance_km=2.0)


def test_l0_bound_hand_computed():
    # (1 - 0.1) * 8000 = 7200; numerator (100 * 90 - 7200) * 60 * 2 = 1800 * 120 = 216000
    # denominator (7200 - 60 * 80) * 100 = 2400 * 100 = 240000 -> L0 > 0.9 km
    assert l0_lower_bound_km(**L0_ARGS) == pytest.approx(0.9)


def test_l0_bound_negative_when_segment_flow_below_dropped_capacity():
    # (100 * 60 - 7200) * 120 / 240000 = -1200 * 120 / 240000 = -0.6 km
    args = dict(L0_ARGS, mean_density_veh_km=60.0)
    assert l0_lower_bound_km(**args) == pytest.approx(-0.6)


def test_l0_bound_does_not_exist_when_denominator_not_positive():
    # v0 rho_0 = 60 * 120 = 7200 = (1 - eps0) C_b -> denominator 0
    with pytest.raises(ValueError, match='no L0 bound'):
        l0_lower_bound_km(**dict(L0_ARGS, upstream_density_veh_km=120.0))
    with pytest.raises(ValueError, match='no L0 bound'):
        l0_lower_bound_km(**dict(L0_ARGS, upstream_density_veh_km=150.0))
    with pytest.raises(ValueError, match='capacity_drop_factor'):
        l0_lower_bound_km(**dict(L0_ARGS, capacity_drop_factor=1.0))
    with pytest.raises(ValueError, match='bottleneck_distance_km'):
        l0_lower_bound_km(**dict(L0_ARGS, bottleneck_distance_km=-1.0))


# -- the upstream sign in runs: bottleneck case, v0 per cycle, L0 once ---------------------
from types import SimpleNamespace  # noqa: E402

from ftc_ros.agent.config import load_agent_config  # noqa: E402
from ftc_ros.agent.upstream_vsl import UpstreamVsl  # noqa: E402
from ftc_ros.agent.upstream_vsl import UpstreamVslConfig, bottleneck_case, stretch_to_lane_drop


def _reading(density, closed=0, inflow=6000.0, length=1600.0):
    return SimpleNamespace(density_veh_km=density, closed_lanes=closed, inflow_veh_h=inflow,
                           length_m=length)


def _sign(activation='closed_lane'):
    # explicit constants (the hand-worked figures below), not the shipped ones
    config = UpstreamVslConfig(enabled=True, backward_wave_speed_kmh=19.9,
                               jam_density_veh_km_lane=133.3,
                               critical_density_veh_km_lane=28.4, lane_drop_offset_m=550.0,
                               activation=activation)
    return UpstreamVsl(config, free_flow_speed_kmh=100.0,
                       capacity_no_incident_veh_h=10250.0, capacity_incident_veh_h=5900.0,
                       capacity_drop_factor=0.07)


def test_bottleneck_case_from_readings():
    assert bottleneck_case([100.0, 141.0], [5, 5], [0, 0], 28.4) is BottleneckCase.NONE
    assert bottleneck_case([100.0, 142.0], [5, 5], [0, 0], 28.4) is \
        BottleneckCase.NO_CAPACITY_DROP
    # critical: 28.4 x 5 = 142 veh/km
    assert bottleneck_case([10.0, 10.0], [5, 5], [0, 1], 28.4,
                           activation='closed_lane') is BottleneckCase.CAPACITY_DROP
    # 'queue' (the default): a closed lane below the critical density does not queue
    assert bottleneck_case([10.0, 10.0], [5, 5], [0, 1], 28.4) is BottleneckCase.NONE
    assert bottleneck_case([10.0, 142.0], [5, 5], [0, 1], 28.4) is \
        BottleneckCase.CAPACITY_DROP                     # the incident's section queues
    assert bottleneck_case([142.0, 10.0, 10.0], [5] * 3, [0, 1, 0], 28.4) is \
        BottleneckCase.CAPACITY_DROP                     # its queue reached upstream
    # only a section downstream of the incident is active: a bottleneck without drop
    assert bottleneck_case([10.0, 10.0, 142.0], [5] * 3, [0, 1, 0], 28.4) is \
        BottleneckCase.NO_CAPACITY_DROP
    with pytest.raises(ValueError, match='activation'):
        bottleneck_case([10.0], [5], [1], 28.4, activation='always')


def test_spillback_activation_waits_for_the_queue_to_leave_the_incident_section():
    spill = dict(activation='spillback')
    # the incident's own section at the critical density: the queue has not spilled back,
    # and that section is no bottleneck of its own
    assert bottleneck_case([10.0, 142.0, 10.0], [5] * 3, [0, 1, 0], 28.4, **spill) is \
        BottleneckCase.NONE
    # a section downstream of it still is
    assert bottleneck_case([10.0, 142.0, 142.0], [5] * 3, [0, 1, 0], 28.4, **spill) is \
        BottleneckCase.NO_CAPACITY_DROP
    assert bottleneck_case([10.0, 142.0, 10.0], [5] * 3, [0, 1, 0], 28.4) is \
        BottleneckCase.CAPACITY_DROP                     # 'queue' acts on it
    # the section upstream reaches it: the incident is the bottleneck
    assert bottleneck_case([142.0, 150.0, 10.0], [5] * 3, [0, 1, 0], 28.4, **spill) is \
        BottleneckCase.CAPACITY_DROP
    # below the critical density nowhere: none
    assert bottleneck_case([10.0, 100.0], [5, 5], [0, 1], 28.4, **spill) is \
        BottleneckCase.NONE
    # the incident in the first section (the single-section network): its own section
    assert bottleneck_case([142.0], [5], [1], 28.4, **spill) is BottleneckCase.CAPACITY_DROP
    assert bottleneck_case([141.0], [5], [1], 28.4, **spill) is BottleneckCase.NONE


def test_upstream_sign_v0_follows_the_case_at_10_kmh_per_cycle():
    sign = _sign()
    assert sign.step([_reading(50.0), _reading(60.0)], [5, 5]) == (100.0, None)
    # merge bottleneck: w C_b / (w rho_j - C_b) = 19.9 * 10250 / (19.9 * 666.5 - 10250)
    # = 67.6 km/h, snapped down to 60; reached 10 km/h per cycle
    seen = [sign.step([_reading(50.0), _reading(150.0)], [5, 5])[0] for _ in range(5)]
    assert seen == [90.0, 80.0, 70.0, 60.0, 60.0]
    assert sign.case is BottleneckCase.NO_CAPACITY_DROP
    assert [sign.step([_reading(50.0), _reading(60.0)], [5, 5])[0] for _ in range(2)] == \
        [70.0, 80.0]


def test_stretch_to_lane_drop():
    # 1600 m at 80 veh/km, then 550 m of the incident section at 90 veh/km
    l_b, rho_bar = stretch_to_lane_drop([1600.0, 1600.0], [80.0, 90.0], 550.0)
    assert l_b == pytest.approx(2.15)
    assert rho_bar == pytest.approx((1600 * 80 + 550 * 90) / 2150)   # 82.56 veh/km
    # the drop at the start of section 1: L_b = 0, rho_bar that section's density
    assert stretch_to_lane_drop([1600.0], [70.0], 0.0) == (0.0, 70.0)
    # an offset beyond the section ends with it
    assert stretch_to_lane_drop([1000.0], [70.0], 1500.0) == (pytest.approx(1.0), 70.0)


def test_with_queue_activation_the_sign_waits_for_the_incident_to_queue():
    sign = _sign('queue')
    # the lane is closed, but its section is below the critical density: no bottleneck
    assert sign.step([_reading(80.0), _reading(90.0, closed=1)], [5, 5]) == (100.0, None)
    assert sign.case is BottleneckCase.NONE
    # it queues: v0 sized for the incident, and L0 placed now, on this cycle's densities
    v, l0 = sign.step([_reading(80.0), _reading(150.0, closed=1)], [5, 5])
    rho_bar = (1600 * 80 + 550 * 150) / 2150
    bound = (100 * rho_bar - 5487) * 60 * 2.15 / ((5487 - 60 * 60) * 100)
    assert sign.case is BottleneckCase.CAPACITY_DROP
    assert v == 90.0 and l0 == pytest.approx(1.1 * bound * 1000, rel=1e-5)
    # the queue clears while the lane is still closed: the sign goes back up, L0 stays
    assert sign.step([_reading(80.0), _reading(90.0, closed=1)], [5, 5]) == (100.0, l0)


def test_upstream_sign_l0_is_placed_once_at_the_incident():
    sign = _sign()
    v, l0 = sign.step([_reading(80.0), _reading(90.0, closed=1)], [5, 5])
    # v0 for (1 - 0.07) 5900 = 5487 veh/h is 14.0 km/h -> 60 (the lowest limit); L_b =
    # 1.6 km + 550 m = 2.15 km to the lane drop, rho_bar = (1600 * 80 + 550 * 90) / 2150 =
    # 82.558 veh/km; L0 bound (100 * 82.558 - 5487) * 60 * 2.15 / ((5487 - 60 * 60) * 100)
    # = 1.8928 km; x 1.1
    bound = (100 * 82.558 - 5487) * 60 * 2.15 / ((5487 - 60 * 60) * 100)
    assert bound == pytest.approx(1.8928, abs=1e-4)
    assert v == 90.0 and l0 == pytest.approx(1.1 * bound * 1000, rel=1e-5)
    assert sign.step([_reading(10.0), _reading(10.0, closed=1)], [5, 5])[1] == l0
    assert sign.step([_reading(10.0), _reading(10.0)], [5, 5]) == (90.0, l0)


# -- the shipped constants on the corridor: sections 1-4, the incident 550 m into section 4

CORRIDOR_M = (1546.715, 1653.385, 1600.05, 1600.05)   # networks.yaml: spacing x 1.0667


def _corridor(densities, inflow):
    return [_reading(d, closed=int(j == 3), inflow=inflow, length=length)
            for j, (d, length) in enumerate(zip(densities, CORRIDOR_M))]


def _shipped_sign(**changes):
    config = load_agent_config()
    assert config.upstream_vsl.enabled and config.upstream_vsl.lane_drop_offset_m == 550.0
    assert config.upstream_vsl.activation == 'queue'
    # the figures below size the sign for the incident from its first cycle
    changes.setdefault('activation', 'closed_lane')
    return UpstreamVsl(dataclasses.replace(config.upstream_vsl, **changes),
                       free_flow_speed_kmh=config.free_flow_speed_kmh,
                       capacity_no_incident_veh_h=config.capacity_no_incident_veh_h,
                       capacity_incident_veh_h=config.capacity_incident_veh_h,
                       capacity_drop_factor=config.capacity_drop_factor)


def test_shipped_v0_clamps_to_the_papers_60_and_a_lower_minimum_reaches_it():
    # w rho_j = 19.7 * 5 * 133.3 = 13130.05 veh/h
    # merge: 19.7 * 9950 / (13130.05 - 9950) = 61.64 km/h; incident: (1 - 0.06) 5600 =
    # 5264 veh/h, 19.7 * 5264 / (13130.05 - 5264) = 13.18 km/h
    merge = 19.7 * 9950 / (13130.05 - 9950)
    incident = 19.7 * 5264 / (13130.05 - 5264)
    assert merge == pytest.approx(61.64, abs=0.01) and incident == pytest.approx(13.18, abs=0.01)
    assert upstream_speed_limit_kmh(
        BottleneckCase.CAPACITY_DROP, free_flow_speed_kmh=100.0, backward_wave_speed_kmh=19.7,
        jam_density_veh_km=5 * 133.3, bottleneck_capacity_veh_h=5600.0,
        capacity_drop_factor=0.06) == pytest.approx(incident)
    # the most a limit v passes is v w rho_j / (v + w): 9,885 veh/h at 60, 4,421 at 10
    assert 60 * 13130.05 / (60 + 19.7) == pytest.approx(9885, abs=1)
    assert 10 * 13130.05 / (10 + 19.7) == pytest.approx(4421, abs=1)
    for minimum, v_incident in ((60.0, 60.0), (10.0, 10.0)):
        sign = _shipped_sign(speed_min_kmh=minimum)
        seen = [sign.step(_corridor((60, 70, 80, 120), 5000.0), [5] * 4)[0] for _ in range(10)]
        assert seen[-1] == v_incident and sign.case is BottleneckCase.CAPACITY_DROP
        assert snap_to_vsl_grid(merge, min_kmh=minimum) == 60.0


def test_shipped_l0_on_the_distance_to_the_lane_drop():
    # L_b = 1546.715 + 1653.385 + 1600.05 + 550 = 5350.15 m (not 6400.2, the end of section 4)
    # rho_bar = (1546.715 * 60 + 1653.385 * 70 + 1600.05 * 80 + 550 * 120) / 5350.15
    #         = 402543.85 / 5350.15 = 75.2397 veh/km; rho_0 = 5000 / 100 = 50 veh/km
    l_b, rho_bar = 5.35015, 402543.85 / 5350.15
    assert rho_bar == pytest.approx(75.2397, abs=1e-4)
    # (1 - eps0) C_b = 0.95 x 6350 = 6032.5 veh/h (the incident, informed)
    # v0 = 60: (100 * 75.2397 - 6032.5) * 60 * 5.35015 / ((6032.5 - 60 * 50) * 100)
    #        = 1.5788 km
    bound_60 = (100 * rho_bar - 6032.5) * 60 * l_b / ((6032.5 - 60 * 50) * 100)
    assert bound_60 == pytest.approx(1.5788, abs=1e-4)
    # v0 = 10: (7523.97 - 6032.5) * 10 * 5.35015 / ((6032.5 - 10 * 50) * 100) = 0.1442 km,
    # below l0_min_m = 500 m
    bound_10 = (100 * rho_bar - 6032.5) * 10 * l_b / ((6032.5 - 10 * 50) * 100)
    assert bound_10 == pytest.approx(0.1442, abs=1e-4)
    for minimum, l0 in ((60.0, 1.1 * bound_60 * 1000), (10.0, 500.0)):
        sign = _shipped_sign(speed_min_kmh=minimum)
        assert sign.step(_corridor((60, 70, 80, 120), 5000.0), [5] * 4)[1] == \
            pytest.approx(l0, rel=1e-6)


def test_an_unknown_activation_is_refused_with_its_key(tmp_path):
    from ftc_contracts.config import ConfigError
    text = open(load_agent_config().path, encoding='utf-8').read()
    assert 'activation: queue' in text
    bad = tmp_path / 'agent.yaml'
    bad.write_text(text.replace('activation: queue', 'activation: sometimes'))
    with pytest.raises(ConfigError, match='activation'):
        load_agent_config(bad)
    old = tmp_path / 'old.yaml'                 # a config without the key: 'queue'
    old.write_text(text.replace('  activation: queue\n', ''))
    assert load_agent_config(old).upstream_vsl.activation == 'queue'
    paper = tmp_path / 'paper.yaml'
    paper.write_text(text.replace('activation: queue', 'activation: closed_lane'))
    assert load_agent_config(paper).upstream_vsl.activation == 'closed_lane'


# -- the incident episode, and a sign that leaves the incident to the sections -----------

def test_an_incident_episode_lasts_from_the_closure_until_its_queue_has_cleared():
    from ftc_ros.agent.upstream_vsl import incident_persists

    def on(was, densities, closed):
        return incident_persists(was, densities, [5] * len(densities), closed, 28.1)
    # a queue at a merge with no lane closed is no incident (5 x 28.1 = 140.5 veh/km)
    assert not on(False, [150.0, 60.0], [0, 0])
    assert on(False, [60.0, 60.0], [0, 1])              # the closure starts it
    assert on(True, [60.0, 141.0], [0, 0])              # reopened, its queue still there
    assert on(True, [60.0, 140.5], [0, 0])              # at the critical density
    assert not on(True, [60.0, 140.0], [0, 0])          # below it everywhere: over
    # lanes count: 4 lanes are critical at 112.4 veh/km
    assert incident_persists(True, [115.0], [4], [0], 28.1)


def test_a_sign_kept_off_the_incident_shows_v_f_over_the_episode_and_acts_at_merges():
    sign = _sign('closed_lane')
    sign.config = dataclasses.replace(sign.config, during_incident=False)
    queued = [_reading(150.0), _reading(150.0, closed=1)]
    # over the episode the sign shows v_f and places no L0, even with the lane closed
    assert sign.step(queued, [5, 5], incident_episode=True) == (100.0, None)
    assert sign.case is BottleneckCase.NONE
    # without the episode flag the same readings are the incident's case, with its L0:
    # L_b = 1.6 km + 550 m = 2.15 km, rho_bar = 150 veh/km, bound (100 * 150 - 5487) * 60 *
    # 2.15 / ((5487 - 60 * 60) * 100) = 6.5033 km, x 1.1
    bound = (100 * 150 - 5487) * 60 * 2.15 / ((5487 - 60 * 60) * 100)
    assert bound == pytest.approx(6.5033, abs=1e-4)
    assert sign.step(queued, [5, 5])[1] == pytest.approx(1.1 * bound * 1000, rel=1e-5)
    # after it, a merge bottleneck brings the sign down as with the paper's sign
    sign.reset()
    merge = [_reading(50.0), _reading(150.0)]
    assert [sign.step(merge, [5, 5])[0] for _ in range(2)] == [90.0, 80.0]


def test_during_incident_is_read_from_the_upstream_vsl_section(tmp_path):
    from ftc_contracts.config import ConfigError
    # the shipped sign leaves the incident to the feedback law; the paper's sign (the
    # code's default) acts over it too
    assert load_agent_config().upstream_vsl.during_incident is False
    assert UpstreamVslConfig().during_incident is True
    on = agent_yaml(tmp_path / 'on.yaml', upstream_vsl=dict(during_incident='true'))
    assert load_agent_config(on).upstream_vsl.during_incident is True
    bad = agent_yaml(tmp_path / 'bad.yaml', upstream_vsl=dict(during_incident='sometimes'))
    with pytest.raises(ConfigError, match=r'upstream_vsl\.during_incident'):
        load_agent_config(bad)


def test_confirm_cycles_holds_the_sign_until_a_bottleneck_is_read_that_many_cycles(tmp_path):
    from ftc_contracts.config import ConfigError
    merge = [_reading(50.0), _reading(150.0)]     # 150 >= 5 x 28.1: a merge bottleneck
    free = [_reading(50.0), _reading(100.0)]
    paper = _sign('queue')
    assert paper.config.confirm_cycles == 1
    assert paper.step(merge, [5, 5])[0] == 90.0   # the paper's: on the first cycle
    debounced = _sign('queue')
    debounced.config = dataclasses.replace(debounced.config, confirm_cycles=2)
    # one cycle at the critical density, then free: the sign never moves
    assert [debounced.step(r, [5, 5])[0] for r in (merge, free, merge)] == [100.0] * 3
    assert debounced.case is BottleneckCase.NONE
    # read a second cycle in a row, it acts, one step a cycle as always
    assert [debounced.step(merge, [5, 5])[0] for _ in range(2)] == [90.0, 80.0]
    assert debounced.case is BottleneckCase.NO_CAPACITY_DROP
    debounced.reset()                             # a new run starts the count again
    assert debounced.step(merge, [5, 5])[0] == 100.0
    # read from the upstream_vsl section; absent: 1; below 1 refused with its key
    assert load_agent_config().upstream_vsl.confirm_cycles == 1
    two = agent_yaml(tmp_path / 'two.yaml', upstream_vsl=dict(confirm_cycles=2))
    assert load_agent_config(two).upstream_vsl.confirm_cycles == 2
    bad = agent_yaml(tmp_path / 'bad.yaml', upstream_vsl=dict(confirm_cycles=0))
    with pytest.raises(ConfigError, match=r'upstream_vsl\.confirm_cycles'):
        load_agent_config(bad)


def test_merge_reach_limits_the_merges_the_sign_acts_on_to_the_first_sections(tmp_path):
    from ftc_contracts.config import ConfigError
    # section 3 at 150 veh/km (>= 5 x 28.1): a merge bottleneck, for the paper's sign
    d, lanes, free = [50.0, 50.0, 150.0], [5, 5, 5], [0, 0, 0]
    assert bottleneck_case(d, lanes, free, 28.1) is BottleneckCase.NO_CAPACITY_DROP
    assert bottleneck_case(d, lanes, free, 28.1, merge_reach_sections=3) \
        is BottleneckCase.NO_CAPACITY_DROP
    # beyond the reach of a sign that counts the first one or two sections' merges
    for reach in (1, 2):
        assert bottleneck_case(d, lanes, free, 28.1, merge_reach_sections=reach) \
            is BottleneckCase.NONE
    assert bottleneck_case([150.0, 50.0, 50.0], lanes, free, 28.1,
                           merge_reach_sections=1) is BottleneckCase.NO_CAPACITY_DROP
    # the incident counts wherever it is: a closed lane in section 3 that queues
    assert bottleneck_case(d, lanes, [0, 0, 1], 28.1, merge_reach_sections=1) \
        is BottleneckCase.CAPACITY_DROP
    # the sign: the merge of section 2 moves it only with a reach of 2 or more
    near = [_reading(50.0), _reading(150.0)]
    one = _sign('queue')
    one.config = dataclasses.replace(one.config, merge_reach_sections=1)
    assert one.step(near, [5, 5])[0] == 100.0 and one.case is BottleneckCase.NONE
    two = _sign('queue')
    two.config = dataclasses.replace(two.config, merge_reach_sections=2)
    assert two.step(near, [5, 5])[0] == 90.0
    # read from the upstream_vsl section; absent: None (every section); below 1 refused
    assert load_agent_config().upstream_vsl.merge_reach_sections is None
    assert UpstreamVslConfig().merge_reach_sections is None
    path = agent_yaml(tmp_path / 'one.yaml', upstream_vsl=dict(merge_reach_sections=1))
    assert load_agent_config(path).upstream_vsl.merge_reach_sections == 1
    for bad in (0, 1.5, 'first'):
        path = agent_yaml(tmp_path / 'bad.yaml', upstream_vsl=dict(merge_reach_sections=bad))
        with pytest.raises(ConfigError, match=r'upstream_vsl\.merge_reach_sections'):
            load_agent_config(path)


def test_a_merge_density_below_critical_counts_a_merge_before_it_breaks_down(tmp_path):
    from ftc_contracts.config import ConfigError
    early = dict(merge_density_veh_km_lane=26.0)      # 26 x 5 = 130 veh/km
    # 135 veh/km: below the critical 142, above the merge density
    assert bottleneck_case([100.0, 135.0], [5, 5], [0, 0], 28.4) is BottleneckCase.NONE
    assert bottleneck_case([100.0, 135.0], [5, 5], [0, 0], 28.4, **early) is \
        BottleneckCase.NO_CAPACITY_DROP
    assert bottleneck_case([100.0, 129.0], [5, 5], [0, 0], 28.4, **early) is \
        BottleneckCase.NONE
    # the incident's case keeps the critical density: a closed lane at 135 does not queue
    assert bottleneck_case([10.0, 135.0], [5, 5], [0, 1], 28.4, **early) is \
        BottleneckCase.NO_CAPACITY_DROP
    assert bottleneck_case([10.0, 142.0], [5, 5], [0, 1], 28.4, **early) is \
        BottleneckCase.CAPACITY_DROP
    # spillback: the incident's own section is still no merge bottleneck
    assert bottleneck_case([10.0, 135.0], [5, 5], [0, 1], 28.4, activation='spillback',
                           **early) is BottleneckCase.NONE
    sign = _sign('queue')
    sign.config = dataclasses.replace(sign.config, **early)
    assert sign.step([_reading(50.0), _reading(135.0)], [5, 5])[0] == 90.0
    # read from the upstream_vsl section; absent: None (the critical density)
    assert load_agent_config().upstream_vsl.merge_density_veh_km_lane is None
    set_ = agent_yaml(tmp_path / 'm.yaml', upstream_vsl=dict(merge_density_veh_km_lane=26))
    assert load_agent_config(set_).upstream_vsl.merge_density_veh_km_lane == 26.0
    bad = agent_yaml(tmp_path / 'bad.yaml', upstream_vsl=dict(merge_density_veh_km_lane='x'))
    with pytest.raises(ConfigError, match=r'upstream_vsl\.merge_density_veh_km_lane'):
        load_agent_config(bad)
