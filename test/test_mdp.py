"""Unit tests of ftc_ros.agent.mdp: binning, observation checks, action sets, VSL, reward."""
import json
import math

import pytest

from ftc_ros.agent import mdp
from ftc_ros.agent.mdp import (ACTIONS, CONTROL_CYCLE_S, N_ACTIONS, DiscretisationSpec,
                               ObservationError, SectionObservation, action_index, apply_vsl,
                               available_actions, desired_density, dominant_phase_ahead,
                               nearest_bin, reward)


def make_obs(**overrides):
    values = dict(density_veh_km=42.0, net_flow_veh_h=-30.0, demand_e_veh_h=1234.0,
                  demand_s_veh_h=50.0, demand_w_veh_h=0.0, demand_n_veh_h=4100.0,
                  onramp_queue_m=130.0, closed_lanes=1, dominant_phase=3)
    values.update(overrides)
    return SectionObservation(**values)


# -- Constants and the spec -------------------------------------------------------------

def test_control_cycle_and_default_bins_are_the_papers():
    assert CONTROL_CYCLE_S == 30.0
    spec = DiscretisationSpec()
    assert spec.density_bins_veh_km == tuple(float(v) for v in range(20, 151, 10))
    assert len(spec.density_bins_veh_km) == 14
    assert spec.net_flow_bins_veh_h == tuple(float(v) for v in range(0, 4001, 100))
    assert len(spec.demand_bins_veh_h) == 41
    assert spec.onramp_queue_bins_m == tuple(float(v) for v in range(0, 501, 50))
    assert spec.include_arterial is True
    assert spec.state_length == 9
    assert DiscretisationSpec(include_arterial=False).state_length == 4
    # 14 densities * 41 net flows * 11 queues * 2 closed-lane values = 12628
    assert DiscretisationSpec(include_arterial=False).n_states == 12628
    # ... times 5 phases * 41^4 demands
    assert spec.n_states == 12628 * 5 * 41 ** 4


def test_spec_dict_round_trip_through_json():
    for spec in (DiscretisationSpec(), DiscretisationSpec(include_arterial=False),
                 DiscretisationSpec(density_bins_veh_km=(10, 20, 45.5))):
        again = DiscretisationSpec.from_dict(json.loads(json.dumps(spec.to_dict())))
        assert again == spec


def test_spec_from_dict_refuses_missing_and_unknown_keys():
    data = DiscretisationSpec().to_dict()
    data['extra'] = 1
    with pytest.raises(ValueError, match='extra'):
        DiscretisationSpec.from_dict(data)
    data = DiscretisationSpec().to_dict()
    del data['include_arterial']
    with pytest.raises(ValueError, match='include_arterial'):
        DiscretisationSpec.from_dict(data)


def test_spec_refuses_bad_bins():
    with pytest.raises(ValueError, match='strictly increasing'):
        DiscretisationSpec(density_bins_veh_km=(20, 20, 30))
    with pytest.raises(ValueError, match='non-empty'):
        DiscretisationSpec(onramp_queue_bins_m=())
    with pytest.raises(ValueError, match='include_arterial'):
        DiscretisationSpec(include_arterial=1)


# -- Binning ----------------------------------------------------------------------------

@pytest.mark.parametrize('value, expected', [
    (20.0, 0),      # on a bin
    (24.9, 0),      # nearer 20
    (25.0, 1),      # midway 20/30 -> upper bin 30
    (25.1, 1),
    (5.0, 0),       # below the first bin -> clamp to 20
    (0.0, 0),
    (144.9, 12),    # nearer 140
    (145.0, 13),    # midway -> 150
    (1000.0, 13),   # beyond the last bin -> clamp to 150
])
def test_density_binning_nearest_with_clamping(value, expected):
    assert nearest_bin(value, DiscretisationSpec().density_bins_veh_km) == expected


@pytest.mark.parametrize('value, expected', [
    (-500.0, 0),    # negative net flow clamps to the 0 veh/h bin
    (49.9, 0),
    (50.0, 1),      # midway 0/100 -> 100
    (149.9, 1),
    (150.0, 2),
    (3999.0, 40),
    (99999.0, 40),  # clamp to 4000
])
def test_flow_binning(value, expected):
    assert nearest_bin(value, DiscretisationSpec().net_flow_bins_veh_h) == expected


def test_single_bin_and_non_uniform_bins():
    assert nearest_bin(123.0, (5.0,)) == 0
    bins = (0.0, 10.0, 100.0)
    assert nearest_bin(54.9, bins) == 1   # midpoint 55
    assert nearest_bin(55.0, bins) == 2


def test_discretise_full_observation():
    spec = DiscretisationSpec()
    state = spec.discretise(make_obs())
    # density 42 -> 40 (idx 2); net flow -30 -> 0 (idx 0); queue 130 -> 150 (midpoint 125,
    # idx 3); closed lanes 1 (idx 1); phase 3 (idx 2); dE 1234 -> 1200 (idx 12);
    # dS 50 midway -> 100 (idx 1); dW 0 (idx 0); dN 4100 -> clamp 4000 (idx 40).
    assert state == (2, 0, 3, 1, 2, 12, 1, 0, 40)
    assert all(type(v) is int for v in state)
    assert spec.check_state(state) == state
    decoded = spec.decode_state(state)
    assert decoded['density_veh_km'] == 40.0
    assert decoded['onramp_queue_m'] == 150.0
    assert decoded['dominant_phase'] == 3.0
    assert decoded['demand_n_veh_h'] == 4000.0


def test_discretise_uncoordinated_drops_arterial_entries():
    spec = DiscretisationSpec(include_arterial=False)
    assert spec.discretise(make_obs()) == (2, 0, 3, 1)
    obs = make_obs(demand_e_veh_h=None, demand_s_veh_h=None, demand_w_veh_h=None,
                   demand_n_veh_h=None, dominant_phase=None)
    assert spec.discretise(obs) == (2, 0, 3, 1)
    assert spec.state_fields == ('density_veh_km', 'net_flow_veh_h', 'onramp_queue_m',
                                 'closed_lanes')


def test_discretise_coordinated_refuses_missing_arterial_value():
    with pytest.raises(ObservationError, match='dominant_phase') as info:
        DiscretisationSpec().discretise(make_obs(dominant_phase=None))
    assert info.value.field == 'dominant_phase'
    with pytest.raises(ObservationError, match='demand_w_veh_h'):
        DiscretisationSpec().discretise(make_obs(demand_w_veh_h=None))


def test_check_state_refuses_bad_tuples():
    spec = DiscretisationSpec(include_arterial=False)
    with pytest.raises(ValueError, match='expects 4'):
        spec.check_state((0, 0, 0))
    with pytest.raises(ValueError, match='density_veh_km'):
        spec.check_state((14, 0, 0, 0))
    with pytest.raises(ValueError, match='closed_lanes'):
        spec.check_state((0, 0, 0, -1))
    with pytest.raises(ValueError):
        spec.check_state((0.5, 0, 0, 0))


@pytest.mark.parametrize('field, value', [
    ('density_veh_km', math.nan),
    ('density_veh_km', -1.0),
    ('density_veh_km', math.inf),
    ('net_flow_veh_h', math.nan),
    ('net_flow_veh_h', -math.inf),
    ('demand_e_veh_h', -5.0),
    ('demand_s_veh_h', math.nan),
    ('demand_w_veh_h', math.inf),
    ('demand_n_veh_h', -0.1),
    ('onramp_queue_m', -1.0),
    ('onramp_queue_m', math.nan),
    ('closed_lanes', 2),
    ('closed_lanes', -1),
    ('closed_lanes', 0.5),
    ('closed_lanes', None),
    ('dominant_phase', 0),
    ('dominant_phase', 6),
    ('dominant_phase', 2.5),
    ('density_veh_km', '40'),
    ('density_veh_km', None),
])
def test_bad_observation_raises_naming_the_field(field, value):
    with pytest.raises(ObservationError, match=field) as info:
        make_obs(**{field: value})
    assert info.value.field == field
    assert isinstance(info.value, ValueError)


def test_negative_net_flow_is_a_valid_observation():
    assert make_obs(net_flow_veh_h=-2500.0).net_flow_veh_h == -2500.0


@pytest.mark.parametrize('greens, phase', [
    ((0.0, 21.0, 6.0, 0.0, 0.0), 2),
    ((0.0, 0.0, 0.0, 3.0, 24.0), 5),
    ((8.0, 0.0, 0.0, 8.0, 8.0), 1),                 # ties: the lowest phase
    ((0.0, 12.0, 12.0 + 1e-9, 0.0, 0.0), 2),        # equal up to float noise: a tie
    ((0.0, 12.0, 12.001, 0.0, 0.0), 3),
    ((), None),                                     # not known
    ((0.0, 0.0, 0.0, 0.0, 0.0), None),              # no green known ahead
])
def test_dominant_phase_ahead_is_the_phase_with_most_green(greens, phase):
    assert dominant_phase_ahead(greens) == phase


@pytest.mark.parametrize('greens', [(10.0, 20.0), (1.0, 2.0, 3.0, 4.0, 5.0, 6.0),
                                    (1.0, -2.0, 3.0, 4.0, 5.0), (1.0, math.nan, 3.0, 4.0, 5.0)])
def test_dominant_phase_ahead_refuses_bad_greens(greens):
    with pytest.raises(ObservationError, match='dominant_phase'):
        dominant_phase_ahead(greens)


# -- Actions ----------------------------------------------------------------------------

def test_action_list_layout():
    assert N_ACTIONS == 48 == 3 * 8 * 2
    assert [a.index for a in ACTIONS] == list(range(48))
    assert len({(a.vsl_change_kmh, a.red_s, a.lc_on) for a in ACTIONS}) == 48
    # index 0 is "no control": hold, meter off, no LC advice
    assert (ACTIONS[0].vsl_change_kmh, ACTIONS[0].red_s, ACTIONS[0].lc_on) == (0, 0.0, False)
    assert ACTIONS[16].vsl_change_kmh == -10 and ACTIONS[32].vsl_change_kmh == 10
    for a in ACTIONS:
        assert action_index(a.vsl_change_kmh, a.red_s, a.lc_on) == a.index
    with pytest.raises(ValueError):
        action_index(20, 0.0, False)
    with pytest.raises(ValueError):
        action_index(0, 2.5, False)


def test_ramp_rates_match_red_times():
    assert mdp.RM_RED_S == (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0)
    assert mdp.RM_RATES_VEH_H == (1800, 1029, 900, 800, 720, 600, 514, 400)
    # one vehicle per green: 3600 / (3 + red), e.g. red 0.5 s -> 3600 / 3.5 = 1028.6 -> 1029
    for red, rate in zip(mdp.RM_RED_S[1:], mdp.RM_RATES_VEH_H[1:]):
        assert round(3600.0 / (mdp.RM_GREEN_S + red)) == rate
    assert ACTIONS[action_index(0, 0.0, False)].ramp_rate_veh_h == 1800
    assert not ACTIONS[action_index(0, 0.0, False)].meter_on
    assert ACTIONS[action_index(0, 6.0, True)].ramp_rate_veh_h == 400
    assert ACTIONS[action_index(0, 6.0, True)].meter_on


def test_available_action_set_sizes():
    for v in (70, 80, 90):
        assert len(available_actions(True, v)) == 48
        assert available_actions(False, v) == (0, 16, 32)   # hold, -10, +10
    for v in (60, 100):
        assert len(available_actions(True, v)) == 32
    assert available_actions(False, 60) == (0, 32)          # hold, +10
    assert available_actions(False, 100) == (0, 16)         # hold, -10
    for a in available_actions(False, 80):
        assert ACTIONS[a].red_s == 0.0 and not ACTIONS[a].lc_on


def test_available_actions_have_no_duplicate_outcomes():
    for has_onramp in (True, False):
        for v in range(60, 101, 10):
            outcomes = [(apply_vsl(v, a), ACTIONS[a].red_s, ACTIONS[a].lc_on)
                        for a in available_actions(has_onramp, v)]
            assert len(outcomes) == len(set(outcomes))


def test_vsl_constraints_hold_for_every_limit_and_action():
    for v in range(60, 101, 10):
        reachable = set()
        for a in range(N_ACTIONS):
            new = apply_vsl(v, a)
            assert new == apply_vsl(float(v), ACTIONS[a])
            assert abs(new - v) <= 10.0
            assert 60.0 <= new <= 100.0
            assert new % 10 == 0
            reachable.add(new)
        # the paper's A(v) = {max(60, v - 10), v, min(100, v + 10)}
        assert reachable == {max(60, v - 10), v, min(100, v + 10)}


def test_vsl_rejects_off_grid_limits_and_bad_indices():
    for bad in (65, 50, 110, 120, math.nan, math.inf, True):
        with pytest.raises(ValueError):
            apply_vsl(bad, 0)
        with pytest.raises(ValueError):
            available_actions(True, bad)
    for bad in (-1, 48, 1.0):
        with pytest.raises(ValueError):
            apply_vsl(80, bad)


# -- Reward -----------------------------------------------------------------------------

def test_reward_hand_computed():
    # L = 1.6 km, v_f = 100 km/h -> free-flow time 3600 * 1.6 / 100 = 57.6 s.
    # T_t = 72 s -> L / (T_t v_f) = 57.6 / 72 = 0.8; queue 100 of 400 m -> 1 - 0.25 = 0.75;
    # first term 0.75 * 0.8 = 0.6; rho 40 vs rho* 50 -> (0.8 - 1)^2 = 0.04; R = 0.56.
    r = reward(40.0, 100.0, 72.0, 1.6, 100.0, 50.0, 400.0)
    assert r == pytest.approx(0.56, abs=1e-12)


def test_reward_ideal_is_one_and_ratio_is_clamped():
    # T_t = 50 s beats the 57.6 s free-flow time: ratio 1.152 -> clamped to 1; R = 1.
    assert reward(50.0, 0.0, 50.0, 1.6, 100.0, 50.0, 400.0) == pytest.approx(1.0)
    assert reward(50.0, 0.0, 57.6, 1.6, 100.0, 50.0, 400.0) == pytest.approx(1.0)


def test_reward_no_vehicle_crossed_is_zero():
    assert reward(50.0, 0.0, None, 1.6, 100.0, 50.0, 400.0) == 0.0


def test_reward_queue_beyond_reference_is_zero():
    # queue 500 > 400 m: first term clamped to 0 -> max{0, 0 - 0} = 0 even at rho = rho*
    assert reward(50.0, 500.0, 57.6, 1.6, 100.0, 50.0, 400.0) == 0.0
    assert reward(50.0, 400.0, 57.6, 1.6, 100.0, 50.0, 400.0) == 0.0


def test_reward_large_density_deviation_is_zero():
    # rho 100 vs rho* 50 -> (2 - 1)^2 = 1 > 0.6
    assert reward(100.0, 100.0, 72.0, 1.6, 100.0, 50.0, 400.0) == 0.0
    # rho 60 vs 50 -> 0.04; 0.6 - 0.04 = 0.56 (symmetric in the deviation)
    assert reward(60.0, 100.0, 72.0, 1.6, 100.0, 50.0, 400.0) == pytest.approx(0.56)


def test_reward_without_the_clip_ranks_queued_densities():
    # rho 190 and 230 vs rho* 94: both past 2 rho*, so the paper's R is 0 for both;
    # unclipped 0.6 - (190/94 - 1)^2 = -0.4459 and 0.6 - (230/94 - 1)^2 = -1.4934
    for rho in (190.0, 230.0):
        assert reward(rho, 100.0, 72.0, 1.6, 100.0, 94.0, 400.0) == 0.0
    thin = reward(190.0, 100.0, 72.0, 1.6, 100.0, 94.0, 400.0, clip_at_zero=False)
    thick = reward(230.0, 100.0, 72.0, 1.6, 100.0, 94.0, 400.0, clip_at_zero=False)
    assert thin == pytest.approx(0.6 - (190 / 94 - 1) ** 2) and thin > thick
    assert thick == pytest.approx(0.6 - (230 / 94 - 1) ** 2)
    # where the paper's R is positive the two agree
    assert reward(40.0, 100.0, 72.0, 1.6, 100.0, 50.0, 400.0, clip_at_zero=False) == \
        pytest.approx(0.56)


@pytest.mark.parametrize('index, bad', [
    (0, -1.0), (0, math.nan), (1, -1.0), (2, 0.0), (2, -3.0), (3, 0.0), (4, 0.0),
    (5, 0.0), (6, 0.0), (6, math.inf),
])
def test_reward_rejects_bad_arguments(index, bad):
    args = [40.0, 100.0, 72.0, 1.6, 100.0, 50.0, 400.0]
    args[index] = bad
    with pytest.raises(ValueError):
        reward(*args)


def test_desired_density():
    # min{4000, 0.95 * 6000 = 5700} / 100 = 40 veh/km
    assert desired_density(4000.0, 6000.0, 100.0) == pytest.approx(40.0)
    # min{7000, 5700} / 100 = 57 veh/km
    assert desired_density(7000.0, 6000.0, 100.0) == pytest.approx(57.0)
    assert desired_density(0.0, 6000.0, 100.0) == 0.0
    with pytest.raises(ValueError):
        desired_density(-1.0, 6000.0, 100.0)
    with pytest.raises(ValueError):
        desired_density(4000.0, 0.0, 100.0)
    with pytest.raises(ValueError):
        desired_density(4000.0, 6000.0, math.nan)
