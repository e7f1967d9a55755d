"""Tests of ftc_ros.baselines.uncoordinated: the three sub-agents without arterial state."""
import dataclasses

from helpers import control_layout
import numpy as np
import pytest

from ftc_contracts.readings import SectionReading
from ftc_ros.agent.config import AgentConfig
from ftc_ros.agent.mdp import ACTIONS, DiscretisationSpec, action_index
from ftc_ros.agent.qlearning import QAgent, QTable
from ftc_ros.agent.qtable_io import load_qtable
from ftc_ros.baselines.feedback import AlineaController, FeedbackController
from ftc_ros.baselines.feedback_config import load_feedback_config
from ftc_ros.baselines.uncoordinated import (SUB_AGENTS, UncoordinatedController, compose,
                                             load_uncoordinated, sub_actions, table_paths)
from ftc_ros.training.loop import TrainingOptions
from ftc_ros.training.uncoordinated import train_uncoordinated
from sim_ros.scenario import IncidentSpec

SPEC = DiscretisationSpec(include_arterial=False)
CONFIG = AgentConfig(coordinated=False)


def reading(index=1, density=80.0, queue=0.0, limit=100.0):
    return SectionReading(index=index, time_s=630.0, density_veh_km=density,
                          inflow_veh_h=6000.0, outflow_veh_h=6000.0, onramp_flow_veh_h=600.0,
                          offramp_flow_veh_h=300.0, onramp_queue_m=queue, closed_lanes=0,
                          travel_times_s=(60.0,), speed_limit_kmh=limit, length_m=1600.0)


def agents(tables=None):
    tables = tables or {k: QTable(SPEC, 0.8) for k in SUB_AGENTS}
    return {k: QAgent(t, np.random.default_rng(0)) for k, t in tables.items()}


def test_each_sub_agent_has_one_action_variable():
    vsl = sub_actions('vsl', True, 80.0)
    rm = sub_actions('rm', True, 80.0)
    lc = sub_actions('lc', True, 80.0)
    assert [ACTIONS[a].vsl_change_kmh for a in vsl] == [0, -10, 10]
    assert all(ACTIONS[a].red_s == 0 and not ACTIONS[a].lc_on for a in vsl)
    assert [ACTIONS[a].red_s for a in rm] == [0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0]
    assert all(ACTIONS[a].vsl_change_kmh == 0 and not ACTIONS[a].lc_on for a in rm)
    assert [ACTIONS[a].lc_on for a in lc] == [False, True]
    assert sub_actions('vsl', True, 100.0) == (0, 16)            # no +10 at the top
    assert sub_actions('rm', False, 80.0) == (0,) and sub_actions('lc', False, 80.0) == (0,)
    with pytest.raises(ValueError):
        sub_actions('joint', True, 80.0)


def test_compose():
    assert compose(action_index(-10, 0.0, False), action_index(0, 3.0, False),
                   action_index(0, 0.0, True)) == action_index(-10, 3.0, True)


def test_state_lacks_arterial_variables_and_signals_are_ignored():
    c = UncoordinatedController(agents(), CONFIG)
    assert c.spec.state_fields == ('density_veh_km', 'net_flow_veh_h', 'onramp_queue_m',
                                   'closed_lanes')
    assert len(DiscretisationSpec().state_fields) == 9   # the coordinated one has n_p, d x 4
    c.reset(control_layout((1, True)))
    assert len(c.state(reading())) == 4
    # Train the RM agent's table to prefer red 6 s in this state; signals make no difference.
    s = c.state(reading())
    red6 = action_index(0, 6.0, False)
    c.agents['rm'].update(s, red6, 1.0, s, sub_actions('rm', True, 100.0))
    assert c.act(630.0, [reading()], (), ()).sections[1].ramp_red_s == 6.0
    c.reset(control_layout((1, True)))
    bogus = (object(),)  # never read: an uncoordinated agent does not look at the arterial
    out = c.act(630.0, [reading()], bogus, bogus)
    assert out.sections[1].ramp_red_s == 6.0 and out.sections[1].speed_limit_kmh == 100.0
    assert out.sections[1].lc_advice is False


def _falling_back(name, law, scope='always'):
    """Agents falling back on ``law`` (``agent.fallback: name``, ``fallback_scope: scope``),
    and readings of a section 1 (on-ramp, merge occupancy 30 %) upstream of a queued
    section 2."""
    config = dataclasses.replace(CONFIG, fallback=name, fallback_scope=scope)
    c = UncoordinatedController(agents(), config, fallback=law)
    c.reset(control_layout((1, True), (2, False)))
    ahead = [dataclasses.replace(reading(1, density=60.0), merge_occupancy_pct=30.0),
             reading(2, density=200.0)]
    return c, ahead


def test_fallback_replaces_what_each_sub_agent_without_evidence_decides():
    law = FeedbackController(load_feedback_config())
    c, ahead = _falling_back('feedback', law)
    s = c.state(ahead[0])
    red6 = action_index(0, 6.0, False)
    c.agents['rm'].update(s, red6, 1.0, s, sub_actions('rm', True, 100.0))
    out = c.act(630.0, ahead).sections[1]
    # the RM agent knows the state (red 6 s); the VSL and LC agents do not: the law's 90
    # km/h (a 10 km/h step towards its queued section 2) and its merge advice off
    assert (out.ramp_red_s, out.speed_limit_kmh, out.lc_advice) == (6.0, 90.0, False)
    assert law.rate_veh_h(1) == 400.0                  # the law follows the 6 s red


def test_the_alinea_fallback_replaces_only_the_rm_agent_s_red():
    law = AlineaController(load_feedback_config())
    c, ahead = _falling_back('alinea', law)
    out = c.act(630.0, ahead).sections
    # no sub-agent knows the state: ALINEA's red (30 % occupancy, above its 14.3 % set-point),
    # and the VSL and LC agents' hold, where the feedback law would give 90 km/h
    assert out[1].ramp_red_s > 0 and law.rate_veh_h(1) < law.config.rate_max_veh_h
    assert (out[1].speed_limit_kmh, out[1].lc_advice) == (100.0, False)
    assert out[2].speed_limit_kmh == 100.0 and out[2].ramp_red_s is None


def test_with_fallback_scope_incident_the_sub_agents_fall_back_only_over_an_incident():
    law = FeedbackController(load_feedback_config())
    c, ahead = _falling_back('feedback', law, scope='incident')
    out = c.act(630.0, ahead).sections[1]
    # no lane closed: every sub-agent's hold, though none of them knows the state
    assert (out.ramp_red_s, out.speed_limit_kmh) == (0.0, 100.0)
    closed = [ahead[0], dataclasses.replace(ahead[1], closed_lanes=1)]
    out = c.act(660.0, closed).sections[1]
    # a lane closed: the law's limit (from the 100 km/h it followed) and its meter
    assert out.speed_limit_kmh == 90.0 and out.ramp_red_s > 0


def test_rejects_arterial_tables_and_missing_agents():
    with pytest.raises(ValueError, match='arterial'):
        UncoordinatedController(agents({k: QTable(DiscretisationSpec(), 0.8)
                                        for k in SUB_AGENTS}), CONFIG)
    with pytest.raises(ValueError):
        UncoordinatedController({'vsl': agents()['vsl']}, CONFIG)


def test_missing_tables_named(tmp_path):
    with pytest.raises(FileNotFoundError, match='qtable_uncoordinated_vsl.npz'):
        load_uncoordinated(tmp_path)


def test_learning_records_per_sub_agent():
    c = UncoordinatedController(agents(), CONFIG, learning=True)
    c.reset(control_layout((1, True), (2, False), warmup_s=600.0))
    assert c.act(300.0, [reading(1), reading(2)]).sections == {}
    c.act(630.0, [reading(1), reading(2)])
    c.act(660.0, [reading(1), reading(2)])
    assert len(c.transitions['vsl']) == 2                  # both sections
    assert len(c.transitions['rm']) == 1 and len(c.transitions['lc']) == 1  # on-ramp only
    rm = c.transitions['rm'][0]
    assert ACTIONS[rm.action].vsl_change_kmh == 0 and not ACTIONS[rm.action].lc_on


@pytest.mark.requires_sumo
@pytest.mark.slow
def test_short_real_training_writes_three_tables(book, single_section_net, tmp_path):
    cfg = dataclasses.replace(CONFIG, batch_episodes=2)
    scenario = dataclasses.replace(book.get('training'), duration_s=240.0, warmup_s=60.0,
                                   incident=IncidentSpec(90.0, 210.0, 0.5))
    tables, meta = train_uncoordinated(cfg, TrainingOptions(2, 1, scenario=scenario, book=book,
                                                            out=tmp_path))
    assert meta['episodes'] == 2
    for kind, path in table_paths(tmp_path).items():
        loaded = load_qtable(path, expected_spec=SPEC)
        assert loaded.metadata['sub_agent'] == kind
        assert len(loaded.table) > 0
    c = load_uncoordinated(tmp_path)
    assert c.name == 'ql_uncoordinated'
