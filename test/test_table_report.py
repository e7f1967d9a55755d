"""Tests of ftc_ros.agent.table_report and ``inspect_table`` (hand-made tables)."""
import numpy as np

from ftc_ros.agent.mdp import DiscretisationSpec, SectionObservation, action_index
from ftc_ros.agent.qlearning import QAgent, QTable
from ftc_ros.agent.qtable_io import save_qtable
from ftc_ros.agent.table_report import format_summary, summarise
from ftc_ros.training.cli import inspect_main

SPEC = DiscretisationSpec(include_arterial=False)


def state(density):
    return SPEC.discretise(SectionObservation(density_veh_km=density, net_flow_veh_h=0.0,
                                              onramp_queue_m=0.0, closed_lanes=0,
                                              dominant_phase=None, demand_e_veh_h=None,
                                              demand_s_veh_h=None, demand_w_veh_h=None,
                                              demand_n_veh_h=None))


def table():
    t = QTable(SPEC, gamma=0.8)
    agent = QAgent(t, np.random.default_rng(0))
    free, queued = state(41.0), state(190.0)
    red = action_index(0, 3.0, False)
    agent.update(free, red, 0.8, free, (0,))        # Q = 0.8, greedy: the red
    agent.update(free, red, 0.8, free, (0,))        # tried twice
    agent.update(queued, red, 0.0, queued, (0,))    # R = 0 in the queue: Q = 0
    agent.update(queued, 0, 0.0, queued, (0,))
    return t


def test_summary_counts_the_evidence_and_the_zero_values_by_density_bin():
    s = summarise(table())
    assert (s.states, s.pairs) == (2, 3)
    assert s.pairs_by_visits == {1: 2, 2: 1} and s.states_by_tried == {1: 1, 2: 1}
    free, queued = s.by_density
    assert (free.density_veh_km, free.states, free.pairs) == (40.0, 1, 1)
    assert free.mean_q == 0.8 and free.zero_q_share == 0.0 and free.greedy_hold_share == 0.0
    assert queued.density_veh_km == 150.0                 # the top bin: 190 is nearest 150
    assert (queued.pairs, queued.mean_q, queued.zero_q_share) == (2, 0.0, 1.0)
    assert queued.greedy_hold_share == 1.0                # all Q = 0: greedy holds
    text = format_summary(s)
    assert 'pairs by times tried: 1: 2, 2: 1' in text
    assert '| 150 | 1 | 2 | 0.000 | 100 % | 100 % |' in text


def test_an_empty_table_has_no_rows():
    s = summarise(QTable(SPEC, gamma=0.8))
    assert (s.states, s.pairs, s.by_density) == (0, 0, ())
    assert 'pairs by times tried: none' in format_summary(s)


def test_inspect_table_prints_a_saved_table_and_names_a_bad_file(tmp_path, capsys):
    path = tmp_path / 'q.npz'
    save_qtable(path, table())
    assert inspect_main(['--table', str(path)]) == 0
    assert '| 40 | 1 | 1 | 0.800 | 0 % | 0 % |' in capsys.readouterr().out
    bad = tmp_path / 'bad.npz'
    bad.write_bytes(b'not a table')
    assert inspect_main(['--table', str(bad)]) == 2
    assert str(bad) in capsys.readouterr().err
