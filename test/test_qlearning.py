"""Unit tests of ftc_ros.agent.qlearning: learning rate, exploration, updates, convergence."""
import numpy as np
import pytest

from ftc_ros.agent.mdp import N_ACTIONS, DiscretisationSpec, available_actions
from ftc_ros.agent.qlearning import (QAgent, QTable, Transition, exploration_probability,
                                     learning_rate)

SPEC = DiscretisationSpec(include_arterial=False)
S = (2, 0, 3, 1)
S2 = (3, 5, 0, 0)
S3 = (4, 6, 1, 0)
ALL = tuple(range(N_ACTIONS))


def new_agent(seed=0, gamma=0.8, spec=SPEC):
    return QAgent(QTable(spec, gamma=gamma), rng=np.random.default_rng(seed))


# -- Pure functions ---------------------------------------------------------------------

def test_learning_rate_hand_computed():
    assert learning_rate(0, 0.8) == 1.0                               # first update
    assert learning_rate(1, 0.8) == pytest.approx((1 / 1.2) ** 0.8)  # 0.864281
    assert learning_rate(1, 0.8) == pytest.approx(0.8642810744)
    assert learning_rate(5, 0.8) == pytest.approx(0.5743491775)      # (1/2)^0.8
    assert learning_rate(10, 0.9) == pytest.approx(0.5743491775)     # 1 + 10 * 0.1 = 2
    assert learning_rate(3, 0.0) == pytest.approx(0.3298769777)      # (1/4)^0.8
    rates = [learning_rate(n, 0.8) for n in range(50)]
    assert all(b < a for a, b in zip(rates, rates[1:]))
    for bad_n, bad_gamma in ((-1, 0.8), (1.5, 0.8), (1, 1.0), (1, -0.1)):
        with pytest.raises(ValueError):
            learning_rate(bad_n, bad_gamma)


def test_exploration_probability_hand_computed():
    assert exploration_probability(0, 48) == 1.0
    assert exploration_probability(12, 3) == pytest.approx(0.5)      # 1 / (1 + 12/12)
    assert exploration_probability(36, 3) == pytest.approx(0.25)     # 1 / (1 + 3)
    assert exploration_probability(192, 48) == pytest.approx(0.5)    # 1 / (1 + 192/192)
    # 1 / (1 + 1000/12) = 0.0119 < 0.05 -> floor
    assert exploration_probability(1000, 3) == 0.05
    with pytest.raises(ValueError):
        exploration_probability(0, 0)
    with pytest.raises(ValueError):
        exploration_probability(-1, 3)


# -- Update -----------------------------------------------------------------------------

def test_update_hand_computed_and_counts_before():
    agent = new_agent()
    # first visit: n = 0 -> eta = 1; next state unvisited -> max Q = 0; target = 0.5
    assert agent.update(S, 5, 0.5, S2, ALL) == pytest.approx(0.5)
    assert agent.table.q_values(S)[5] == pytest.approx(0.5)
    assert agent.table.visits(S)[5] == 1
    assert agent.table.state_visits(S) == 1
    # second visit: n = 1 -> eta = (1/1.2)^0.8 = 0.864281; delta = 0.864281 * (1 - 0.5)
    assert agent.update(S, 5, 1.0, S2, ALL) == pytest.approx(0.4321405372)
    assert agent.table.q_values(S)[5] == pytest.approx(0.9321405372)
    # third visit, reward 0: n = 2 -> eta = (1/1.4)^0.8 = 0.764007; signed, negative
    assert agent.update(S, 5, 0.0, S2, ALL) == pytest.approx(-0.764007411 * 0.9321405372)
    assert agent.table.visits(S)[5] == 3
    assert agent.table.visits(S).sum() == 3


def test_update_bootstraps_over_next_available_only():
    agent = new_agent()
    agent.update(S2, 3, 0.4, S3, ALL)                  # Q(S2, 3) = 0.4
    # target = 0.1 + 0.8 * max(Q(S2, 0), Q(S2, 3)) = 0.1 + 0.32 = 0.42, eta = 1
    assert agent.update(S, 7, 0.1, S2, (0, 3)) == pytest.approx(0.42)
    # action 3 not available in S2: max over {0, 1} is 0 -> target 0.1
    assert agent.update(S, 8, 0.1, S2, (0, 1)) == pytest.approx(0.1)


def test_update_on_self_loop_uses_value_before_update():
    agent = new_agent()
    agent.update(S, 0, 0.5, S3, ALL)                   # Q(S, 0) = 0.5
    # target = 0.2 + 0.8 * 0.5 = 0.6; eta(1) = 0.864281 -> delta = 0.864281 * 0.1
    assert agent.update(S, 0, 0.2, S, ALL) == pytest.approx(0.08642810744)


def test_update_rejects_bad_arguments_and_leaves_table_alone():
    agent = new_agent()
    for args in [((0, 0, 0), 0, 0.1, S2, ALL),      # wrong length
                 (S, 48, 0.1, S2, ALL),             # action out of range
                 (S, 0, float('nan'), S2, ALL),     # reward not finite
                 (S, 0, 0.1, S2, ()),               # no next actions
                 (S, 0, 0.1, S2, (1, 1)),           # duplicates
                 (S, 0, 0.1, (0, 0, 0, 2), ALL)]:   # closed_lanes index 2
        with pytest.raises(ValueError):
            agent.update(*args)
    assert len(agent.table) == 0


# -- Acting -----------------------------------------------------------------------------

def test_greedy_ties_go_to_lowest_index_and_respect_available():
    agent = new_agent()
    assert agent.greedy(S, (32, 16, 0)) == 0          # unvisited: all Q = 0
    assert agent.greedy(S, (32, 16)) == 16
    agent.update(S, 20, 0.3, S2, ALL)
    agent.update(S, 30, 0.3, S2, ALL)
    agent.update(S, 40, 0.2, S2, ALL)
    assert agent.greedy(S, ALL) == 20                  # tie 20/30 -> 20
    assert agent.greedy(S, (30, 40)) == 30
    assert agent.greedy(S, (40, 1)) == 40              # 0.2 > 0


def test_greedy_with_min_visits_chooses_only_among_actions_tried_that_often():
    agent = new_agent()
    agent.update(S, 20, 0.1, S2, ALL)                  # one visit: plain greedy replays it
    assert agent.greedy(S, ALL) == 20
    assert agent.greedy(S, ALL, 0) == 20   # 0: plain greedy
    assert agent.greedy(S, ALL, 2) == 0    # not known: hold
    assert agent.greedy(S2, ALL, 2) == 0   # unvisited state: hold
    for _ in range(2):
        agent.update(S, 30, 0.05, S2, ALL)
    agent.update(S, 40, 0.9, S2, ALL)                  # the best Q, but a single try
    assert agent.greedy(S, ALL) == 40
    assert agent.greedy(S, ALL, 2) == 30   # the one known action
    assert agent.greedy(S, (0, 20, 40), 2) == 0
    assert agent.table.visits(S)[[20, 30, 40]].tolist() == [1, 2, 1]   # read only
    with pytest.raises(ValueError, match='min_visits'):
        agent.greedy(S, ALL, -1)


def test_known_says_whether_greedy_has_evidence_for_the_state():
    agent = new_agent()
    assert not agent.known(S, ALL)                     # unvisited state
    agent.update(S, 20, 0.1, S2, ALL)
    assert agent.known(S, ALL) and agent.known(S, ALL, 0)   # 0 counts as 1: a try at all
    assert not agent.known(S, ALL, 2)
    assert not agent.known(S, (0, 30))                 # tried, but not available now
    agent.update(S, 20, 0.1, S2, ALL)
    assert agent.known(S, ALL, 2) and not agent.known(S, ALL, 3)
    with pytest.raises(ValueError, match='min_visits'):
        agent.known(S, ALL, -1)


def test_act_explores_only_available_and_does_not_touch_the_table():
    agent = new_agent(seed=3)
    avail = available_actions(False, 60)               # (0, 32)
    seen = {agent.act(S, avail) for _ in range(200)}   # n(x) = 0 -> always random
    assert seen == set(avail)
    assert len(agent.table) == 0


def test_act_exploits_after_many_visits():
    agent = new_agent(seed=4)
    for _ in range(2000):
        agent.update(S, 17, 1.0, S2, ALL)
    # n(x) = 2000, N_a = 48 -> delta = 1 / (1 + 2000/192) = 0.0876
    assert agent.exploration(S, ALL) == pytest.approx(1 / (1 + 2000 / 192))
    picks = [agent.act(S, ALL) for _ in range(2000)]
    share = picks.count(17) / len(picks)
    # expected 1 - 0.0876 + 0.0876 / 48 = 0.914
    assert 0.88 < share < 0.95


def test_same_seed_same_calls_give_identical_tables():
    def run(seed):
        agent = new_agent(seed=seed, spec=DiscretisationSpec())
        states = [(i % 14, (3 * i) % 41, i % 11, i % 2, i % 5, i % 41, 2, 3, 4)
                  for i in range(8)]
        actions = []
        for step in range(600):
            s, s2 = states[step % 8], states[(step * 5 + 1) % 8]
            avail = available_actions(step % 3 != 0, 60 + 10 * (step % 5))
            a = agent.act(s, avail)
            actions.append(a)
            r = ((step * 7) % 10) / 10.0
            agent.update(s, a, r, s2, available_actions(True, 80))
        return actions, agent.table.to_arrays()

    actions_a, arrays_a = run(123)
    actions_b, arrays_b = run(123)
    assert actions_a == actions_b
    for x, y in zip(arrays_a, arrays_b):
        assert x.dtype == y.dtype
        np.testing.assert_array_equal(x, y)
    actions_c, _ = run(124)
    assert actions_c != actions_a


# -- Transitions and frozen copies ------------------------------------------------------

def test_apply_transitions_matches_sequential_updates():
    transitions = [Transition(S, 1, 0.5, S2, ALL), Transition(list(S2), 2, 0.25, S, [0, 1]),
                   Transition(S, 1, 0.75, S2, ALL), Transition(S, 0, 1.0, S, (0,))]
    a, b = new_agent(), new_agent()
    deltas = a.apply_transitions(transitions)
    expected = [b.update(t.state, t.action, t.reward, t.next_state, t.next_available)
                for t in transitions]
    assert deltas == expected
    for x, y in zip(a.table.to_arrays(), b.table.to_arrays()):
        np.testing.assert_array_equal(x, y)
    assert transitions[1].state == S2 and transitions[1].next_available == (0, 1)
    assert hash(transitions[1])


def test_apply_transitions_validates_all_before_applying():
    agent = new_agent()
    good = Transition(S, 1, 0.5, S2, ALL)
    bad = Transition(S, 99, 0.5, S2, ALL)
    with pytest.raises(ValueError):
        agent.apply_transitions([good, bad])
    assert len(agent.table) == 0


def test_workers_on_a_frozen_copy_then_ordered_merge():
    learner = new_agent()
    learner.update(S, 0, 0.5, S2, ALL)
    frozen = learner.table.copy()
    worker = QAgent(frozen, rng=np.random.default_rng(9))
    collected = []
    for step in range(20):
        a = worker.act(S, ALL)
        collected.append(Transition(S, a, 0.1 * (step % 3), S2, ALL))
    assert len(frozen) == 1 and frozen.state_visits(S) == 1       # acting does not learn
    learner.apply_transitions(collected)
    assert learner.table.state_visits(S) == 21
    assert frozen.state_visits(S) == 1                            # the copy is independent


# -- Convergence ------------------------------------------------------------------------

def test_convergence_report_on_hand_driven_sequence():
    agent = new_agent()
    # pair (S, 0): reward 0, next unvisited -> target 0 = Q -> delta 0 three times -> streak 3
    for _ in range(3):
        assert agent.update(S, 0, 0.0, S3, ALL) == 0.0
    # pair (S, 1): delta 1 (big, streak 0), then 0, 0 -> streak 2
    assert agent.update(S, 1, 1.0, S3, ALL) == 1.0
    assert agent.update(S, 1, 1.0, S3, ALL) == 0.0
    assert agent.update(S, 1, 1.0, S3, ALL) == 0.0
    # pair (S, 2): one small update -> fewer than window visits
    agent.update(S, 2, 0.0, S3, ALL)
    report = agent.convergence_report(window=3)
    assert (report.states_visited, report.pairs_visited, report.pairs_converged) == (1, 3, 1)
    assert report.share_converged == pytest.approx(1 / 3)
    assert report.tolerance == 0.01 and report.window == 3
    # a third small update of (S, 1) -> converged
    agent.update(S, 1, 1.0, S3, ALL)
    assert agent.convergence_report().pairs_converged == 2
    # reward 0 on (S, 1): eta(4) = (1/1.8)^0.8 = 0.624859, delta = -0.624859 -> reset
    assert agent.update(S, 1, 0.0, S3, ALL) == pytest.approx(-0.6248589517)
    assert agent.convergence_report().pairs_converged == 1
    # window 1: (S, 0) streak 3 and (S, 2) streak 1 count, (S, 1) streak 0 does not
    assert agent.convergence_report(window=1).pairs_converged == 2
    assert agent.convergence_report().as_dict()['pairs_visited'] == 3


def test_convergence_uses_strict_tolerance():
    agent = QAgent(QTable(SPEC, gamma=0.8, tolerance=0.25), rng=np.random.default_rng(0))
    agent.update(S, 0, 0.25, S3, ALL)    # delta = 0.25, not < 0.25 -> streak 0
    agent.update(S, 0, 0.25, S3, ALL)    # delta 0 -> streak 1
    assert agent.convergence_report(window=1).pairs_converged == 1
    assert agent.convergence_report(window=2).pairs_converged == 0


def test_empty_table_report():
    report = new_agent().convergence_report()
    assert (report.pairs_visited, report.pairs_converged, report.share_converged) == (0, 0, 0.0)
