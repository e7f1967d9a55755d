"""Tests of ftc_ros.agent.controller (hand-made readings, and one short SUMO run that
checks n_p) and ftc_ros.agent.config."""
import dataclasses

from helpers import agent_yaml, control_layout, paper_agent_yaml
import numpy as np
import pytest

from arterial_ros.planner import ApproachDemands, SignalPlan
from ftc_contracts.config import config_path
from ftc_contracts.control import SectionCommand
from ftc_contracts.readings import IntersectionReading, SectionReading
from ftc_contracts.signals import IntersectionSignalState
from ftc_ros.agent.config import AgentConfig, ConfigError, load_agent_config
from ftc_ros.agent.controller import (QLearningController, build_observation, section_reward,
                                      snap_speed_limit_kmh)
from ftc_ros.agent.mdp import (DiscretisationSpec, SectionObservation, action_index,
                               available_actions, desired_density, reward)
from ftc_ros.agent.qlearning import QAgent, QTable
from ftc_ros.baselines.feedback import AlineaController, FeedbackController
from ftc_ros.baselines.feedback_config import load_fallback, load_feedback_config
from ftc_ros.registry import CONTROLLERS, load_coordinated

CONFIG = AgentConfig()


def reading(index=1, *, time_s=330.0, density=40.0, inflow=6000.0, outflow=5800.0,
            onramp=600.0, offramp=300.0, queue=20.0, closed=0, tts=(60.0, 64.0, 68.0),
            limit=100.0, length_m=1600.0, arrivals=650.0):
    return SectionReading(index=index, time_s=time_s, density_veh_km=density,
                          inflow_veh_h=inflow, outflow_veh_h=outflow,
                          onramp_flow_veh_h=onramp, offramp_flow_veh_h=offramp,
                          onramp_queue_m=queue, closed_lanes=closed, travel_times_s=tts,
                          speed_limit_kmh=limit, length_m=length_m,
                          onramp_arrivals_veh_h=arrivals)


def intersection(index=1, green_ahead=()):
    """An intersection reading with the greens (s) of phases 1..5 over the next cycle."""
    return IntersectionReading(index=index, time_s=330.0, counts_veh_h={}, queue_m={},
                               green_ahead_s=tuple(green_ahead))


def signal(index=1, greens=(12.0, 30.0, 12.0, 16.0, 8.0), demands=(420.0, 130.0, 760.0, 90.0)):
    plan = SignalPlan(cycle_s=94.0, greens_s=tuple(greens),
                      dominant_phase=int(np.argmax(greens)) + 1,
                      flow_ratios=(0.1,) * 5, y_total=0.5)
    return IntersectionSignalState(index=index, plan=plan, estimated=ApproachDemands(*demands))


def controller(seed=0, *, learning=False, learn_online=False, sections=((1, True, 1),),
               warmup_s=0.0, spec=None, table=None):
    table = table if table is not None else QTable(spec or DiscretisationSpec(), gamma=0.8)
    ctl = QLearningController(QAgent(table, np.random.default_rng(seed)), CONFIG,
                              learning=learning, learn_online=learn_online)
    ctl.reset(control_layout(*[(i, on, 5, k) for i, on, k in sections], warmup_s=warmup_s))
    return ctl


# -- Observation ------------------------------------------------------------------------

def test_observation_from_reading_and_signal_state():
    obs = build_observation(reading(), signal())
    assert obs == SectionObservation(
        density_veh_km=40.0, net_flow_veh_h=6000.0 - 5800.0 + 600.0 - 300.0,
        demand_e_veh_h=420.0, demand_s_veh_h=130.0, demand_w_veh_h=760.0,
        demand_n_veh_h=90.0, onramp_queue_m=20.0, closed_lanes=0, dominant_phase=2)
    # density 40 -> bin 2, net 500 -> 5, queue 20 -> 0, n_c 0, phase 2 -> 1,
    # demands 420 -> 4, 130 -> 1, 760 -> 8, 90 -> 1
    assert DiscretisationSpec().discretise(obs) == (2, 5, 0, 0, 1, 4, 1, 8, 1)


def test_observation_without_signal_only_for_the_uncoordinated_spec():
    obs = build_observation(reading(closed=2), None)
    assert obs.dominant_phase is None and obs.closed_lanes == 1
    assert DiscretisationSpec(include_arterial=False).discretise(obs) == (2, 5, 0, 1)
    ctl = controller()
    with pytest.raises(ValueError, match='no signal state for intersection 1'):
        ctl.act(30.0, [reading()], (), ())


def test_n_p_is_the_phase_with_the_most_green_in_the_next_cycle():
    plan_phase = signal().plan.dominant_phase                  # phase 2: 30 s of the plan
    assert plan_phase == 2
    for greens, n_p in (((0.0, 21.0, 6.0, 0.0, 0.0), 2),       # rest of 2, start of 3
                        ((0.0, 0.0, 12.0, 15.0, 0.0), 4),      # end of 3, most of 4
                        ((5.0, 0.0, 0.0, 8.0, 8.0), 4),        # tie 4-5: the lower phase
                        ((12.0, 12.0, 0.0, 0.0, 0.0), 1)):     # tie 1-2
        obs = build_observation(reading(), signal(), intersection(green_ahead=greens))
        assert obs.dominant_phase == n_p
    # unknown greens (a source that does not report them): the plan's dominant phase
    assert build_observation(reading(), signal(), intersection()).dominant_phase == 2
    assert build_observation(reading(), signal()).dominant_phase == 2


def test_act_takes_n_p_from_the_intersection_readings_within_one_plan():
    ctl = controller(learning=True, sections=((1, True, 1), (2, True, 2)))
    plans = (signal(1), signal(2))                              # the same plan every cycle
    ahead = [(0.0, 21.0, 6.0, 0.0, 0.0), (0.0, 0.0, 12.0, 15.0, 0.0),
             (20.0, 0.0, 0.0, 0.0, 7.0), (0.0, 0.0, 0.0, 0.0, 0.0)]
    for j, greens in enumerate(ahead):
        ctl.act(30.0 * (j + 1), [reading(1), reading(2)],
                [intersection(1, greens), intersection(2)], plans)
    # the states of the 4 cycles, per section; entry 4 is the index of n_p (phase 1 -> 0)
    first, second = ctl.transitions[0::2], ctl.transitions[1::2]
    n_p = [[tr.state[4] for tr in trs] + [trs[-1].next_state[4]] for trs in (first, second)]
    # section 1 from its greens: phases 2, 4, 1, then all-zero greens (unknown): the
    # plan's 2; section 2 has no greens ahead: the plan's 2 throughout
    assert n_p == [[1, 3, 0, 1], [1, 1, 1, 1]]


def test_act_uses_the_intersection_beside_the_section():
    ctl = controller(sections=((1, True, 1), (2, False, 2)), learning=True)
    ctl.act(30.0, [reading(1), reading(2, density=90.0)], (), (signal(1), signal(2, greens=(
        40.0, 10.0, 10.0, 10.0, 8.0))))
    ctl.act(60.0, [reading(1), reading(2, density=90.0)], (), (signal(1), signal(2, greens=(
        40.0, 10.0, 10.0, 10.0, 8.0))))
    assert [t.state[4] for t in ctl.transitions] == [1, 0]   # phase 2 beside 1, phase 1 beside 2
    assert ctl.transitions[1].state[0] == 7                   # 90 veh/km


# -- Commands ---------------------------------------------------------------------------

def test_incident_lc_advice_follows_closed_lanes():
    ctl = controller(sections=((1, True, 1), (2, True, 2)))
    sig = (signal(1), signal(2))
    assert ctl.act(30.0, [reading(1), reading(2)], (), sig).incident_lc_advice is False
    on = ctl.act(60.0, [reading(1), reading(2, closed=1)], (), sig)
    assert on.incident_lc_advice is True
    assert ctl.act(90.0, [reading(1), reading(2, closed=1)], (), sig).incident_lc_advice
    assert ctl.act(120.0, [reading(1), reading(2)], (), sig).incident_lc_advice is False


def test_the_upstream_sign_is_commanded_by_default():
    ctl = controller(sections=((1, True, 1), (2, True, 2)))
    sig = (signal(1), signal(2))
    cmd = ctl.act(30.0, [reading(1), reading(2)], (), sig)
    assert (cmd.upstream_speed_kmh, cmd.upstream_length_m) == (100.0, None)   # no bottleneck
    # a closed lane that does not queue (90 veh/km, below 28.1 x 5 = 140.5): no bottleneck
    cmd = ctl.act(60.0, [reading(1, density=80.0), reading(2, density=90.0, closed=1)], (), sig)
    assert (cmd.upstream_speed_kmh, cmd.upstream_length_m) == (100.0, None)
    cmd = ctl.act(90.0, [reading(1, density=80.0), reading(2, density=150.0, closed=1)], (), sig)
    # it queues: v0 clamps to 60 km/h, reached 10 km/h per cycle; L_b = 1.6 + 0.55 km,
    # rho_bar = (1600 * 80 + 550 * 150) / 2150, rho_0 = 6000 / 100 = 60 veh/km
    rho_bar = (1600 * 80 + 550 * 150) / 2150
    bound_km = (100 * rho_bar - 0.95 * 6350) * 60 * 2.15 / ((0.95 * 6350 - 60 * 60) * 100)
    assert cmd.upstream_speed_kmh == 90.0
    assert cmd.upstream_length_m == pytest.approx(1.1 * bound_km * 1000)
    off = dataclasses.replace(CONFIG, upstream_vsl=dataclasses.replace(CONFIG.upstream_vsl,
                                                                       enabled=False))
    ctl = QLearningController(ctl.agent, off)
    ctl.reset(control_layout((1, True)))
    assert ctl.act(30.0, [reading(1)], (), (signal(1),)).upstream_speed_kmh is None


def test_no_ramp_command_without_onramp_and_greedy_untrained_holds():
    ctl = controller(sections=((1, False, 1), (2, True, 2)))
    cmd = ctl.act(30.0, [reading(1), reading(2)], (), (signal(1), signal(2)))
    assert cmd.sections[1].ramp_red_s is None and cmd.sections[1].lc_advice is None
    # untrained greedy: action 0 = hold, meter off, no LC advice
    assert cmd.sections[2].ramp_red_s == 0.0 and cmd.sections[2].lc_advice is False
    assert cmd.sections[1].speed_limit_kmh == cmd.sections[2].speed_limit_kmh == 100.0


def test_exploring_sections_without_onramp_never_meter():
    ctl = controller(seed=3, learning=True, sections=((1, False, 1),))
    for t in range(60):
        cmd = ctl.act(30.0 * (t + 1), [reading(1)], (), (signal(1),))
        assert cmd.sections[1].ramp_red_s is None and cmd.sections[1].lc_advice is None
    assert {tr.action for tr in ctl.transitions} <= set(available_actions(False, 80.0))


def test_vsl_stays_in_range_and_moves_at_most_10_per_cycle():
    ctl = controller(seed=7, learning=True)
    limits = [100.0]
    seen_red = set()
    for t in range(300):
        cmd = ctl.act(30.0 * (t + 1), [reading(limit=limits[-1])], (), (signal(),))
        limits.append(cmd.sections[1].speed_limit_kmh)
        seen_red.add(cmd.sections[1].ramp_red_s)
    steps = np.diff(limits)
    assert min(limits) >= 60.0 and max(limits) <= 100.0
    assert np.all(np.abs(steps) <= 10.0)
    assert {60.0, 100.0} <= set(limits)   # the random walk reaches both bounds
    assert len(seen_red) > 3              # exploration uses the meter


def test_snap_speed_limit():
    assert snap_speed_limit_kmh(100.0) == 100.0
    assert snap_speed_limit_kmh(120.0) == 100.0
    assert snap_speed_limit_kmh(72.0) == 70.0
    assert snap_speed_limit_kmh(30.0) == 60.0


def test_greedy_follows_the_table():
    spec = DiscretisationSpec()
    table = QTable(spec, gamma=0.8)
    ctl = controller(table=table)
    state = spec.discretise(build_observation(reading(), signal()))
    best = action_index(-10, 3.0, True)
    QAgent(table, np.random.default_rng(0)).update(state, best, 1.0, state, (0,))
    cmd = ctl.act(30.0, [reading()], (), (signal(),))
    assert cmd.sections[1].speed_limit_kmh == 90.0
    assert cmd.sections[1].ramp_red_s == 3.0 and cmd.sections[1].lc_advice is True
    assert ctl.transitions == []   # not learning: nothing recorded


def test_deployment_on_evidence_holds_where_the_table_tried_an_action_too_rarely(tmp_path):
    spec = DiscretisationSpec()
    table = QTable(spec, gamma=0.8)
    state = spec.discretise(build_observation(reading(), signal()))
    once = action_index(-10, 3.0, True)
    QAgent(table, np.random.default_rng(0)).update(state, once, 0.2, state, (0,))
    path = paper_agent_yaml(tmp_path / 'agent.yaml', agent=dict(deploy_min_visits=2))
    config = load_agent_config(path)
    assert config.deploy_min_visits == 2 and CONFIG.deploy_min_visits == 0
    for cfg, limit, red, advice in ((CONFIG, 90.0, 3.0, True), (config, 100.0, 0.0, False)):
        ctl = QLearningController(QAgent(table, np.random.default_rng(0)), cfg)
        ctl.reset(control_layout((1, True, 5, 1)))
        section = ctl.act(30.0, [reading()], (), (signal(),)).sections[1]
        assert (section.speed_limit_kmh, section.ramp_red_s, section.lc_advice) == \
            (limit, red, advice)
    agent_yaml(path, agent=dict(deploy_min_visits=-1))
    with pytest.raises(ConfigError, match=r'agent\.yaml: agent\.deploy_min_visits:'):
        load_agent_config(path)


# -- Reward and transitions -------------------------------------------------------------

def test_reward_recorded_matches_mdp_reward_by_hand():
    ctl = controller(seed=1, learning=True)
    first = reading(time_s=30.0)
    second = reading(time_s=60.0, density=70.0, inflow=6500.0, onramp=700.0, queue=120.0,
                     tts=(58.0, 70.0))
    limit = ctl.act(30.0, [first], (), (signal(),)).sections[1].speed_limit_kmh
    ctl.act(60.0, [second], (), (signal(),))
    assert len(ctl.transitions) == 1
    tr = ctl.transitions[0]
    # d = q_i + the on-ramp's arrivals: 6500 + 650 (not its metered flow, 700)
    rho_star = min(6500.0 + 650.0, 0.95 * 9950.0) / 100.0             # 71.5 veh/km
    by_hand = max(0.0, (1 - 120.0 / 300.0) * min(1.0, 3600 * 1.6 / (64.0 * 100.0))
                  - (70.0 / rho_star - 1) ** 2)
    assert tr.reward == pytest.approx(by_hand)
    assert tr.reward == pytest.approx(reward(70.0, 120.0, 64.0, 1.6, 100.0, rho_star, 300.0))
    spec = DiscretisationSpec()
    assert tr.state == spec.discretise(build_observation(first, signal()))
    assert tr.next_state == spec.discretise(build_observation(second, signal()))
    assert tr.next_available == available_actions(True, limit)
    assert ctl.rewards == [tr.reward]


def test_incident_capacity_and_no_crossing():
    r = reading(closed=1, inflow=7000.0, onramp=500.0, density=60.0, tts=())
    assert section_reward(r, CONFIG) == 0.0                     # no travel time -> R = 0
    r = dataclasses.replace(r, travel_times_s=(70.0,))
    rho_star = desired_density(7650.0, 6350.0, 100.0)         # 0.95 * 6350 / 100 = 60.325
    assert rho_star == pytest.approx(60.325)
    assert section_reward(r, CONFIG) == pytest.approx(
        reward(60.0, 20.0, 70.0, 1.6, 100.0, rho_star, 300.0))
    assert section_reward(reading(inflow=0.0, onramp=0.0, arrivals=0.0), CONFIG) is None


def test_demand_of_rho_star_does_not_follow_the_meter():
    # 40 veh/km on a section with q_i = 3000 veh/h and 600 veh/h joining the on-ramp:
    # d = 3600 veh/h, rho* = 36 veh/km, whatever the meter lets onto the freeway
    base = reading(inflow=3000.0, arrivals=600.0, queue=0.0, tts=(57.6,))
    by_hand = 1.0 - (40.0 / 36.0 - 1.0) ** 2                   # L / (T_t v_f) = 1
    for metered in (600.0, 400.0, 0.0):
        r = dataclasses.replace(base, onramp_flow_veh_h=metered)
        assert section_reward(r, CONFIG) == pytest.approx(by_hand)
    # vehicles queued upstream of the meter still count: no arrivals, no mainline flow
    # -> no demand, even with the meter emptying its queue
    assert section_reward(dataclasses.replace(base, inflow_veh_h=0.0, onramp_arrivals_veh_h=0.0),
                          CONFIG) is None


def test_warmup_and_learn_online():
    ctl = controller(learning=True, learn_online=True, warmup_s=60.0)
    for t in (30.0, 60.0, 90.0, 120.0):
        ctl.act(t, [reading(time_s=t)], (), (signal(),))
    assert len(ctl.transitions) == 2          # decisions at 60 and 90 s
    assert len(ctl.agent.table) >= 1          # applied online
    ctl.reset(control_layout((1, True)))
    assert ctl.transitions == [] and ctl.rewards == []
    with pytest.raises(ValueError, match='learn_online'):
        QLearningController(ctl.agent, CONFIG, learn_online=True)


def test_controller_name():
    assert controller().name == 'ql_coordinated'
    assert controller(spec=DiscretisationSpec(include_arterial=False)).name == \
        'ql_uncoordinated'


# -- Config -----------------------------------------------------------------------------

def test_shipped_agent_config():
    cfg = load_agent_config()
    assert cfg.gamma == 0.8 and cfg.free_flow_speed_kmh == 100.0
    assert cfg.tolerance == 0.01 and cfg.window == 3
    assert cfg.capacity_incident_veh_h < cfg.capacity_no_incident_veh_h
    assert 0 < cfg.capacity_drop_factor < 1
    assert cfg.bottleneck_capacity_veh_h(1) == cfg.capacity_incident_veh_h
    assert cfg.spec() == DiscretisationSpec()
    # the code's defaults are the paper's agent; the shipped file deploys on evidence and
    # runs the feedback law over an incident episode, the sign for the merges only
    paper = AgentConfig()
    assert (paper.deploy_min_visits, paper.fallback, paper.fallback_scope,
            paper.upstream_vsl.during_incident) == (0, 'none', 'always', True)
    assert dataclasses.replace(cfg, path='') == dataclasses.replace(
        paper, deploy_min_visits=3, fallback='feedback', fallback_scope='incident',
        upstream_vsl=dataclasses.replace(paper.upstream_vsl, during_incident=False))
    # config/agent_paper.yaml: the shipped file without its deployment keys
    paper_file = load_agent_config(config_path('agent_paper.yaml'))
    assert dataclasses.replace(paper_file, path='') == paper
    shipped = config_path('agent.yaml').read_text(encoding='utf-8').splitlines()
    deployment = ('  deploy_min_visits:', '  fallback:', '  fallback_scope:',
                  '  during_incident:')
    assert [line for line in shipped if not line.startswith(deployment)] == \
        config_path('agent_paper.yaml').read_text(encoding='utf-8').splitlines()


def test_agent_config_errors_name_file_and_key(tmp_path):
    text = open(load_agent_config().path, encoding='utf-8').read()
    bad = tmp_path / 'agent.yaml'
    bad.write_text(text.replace('gamma: 0.8', 'gamma: 1.2'))
    with pytest.raises(ConfigError, match=r'agent\.yaml: agent\.gamma:'):
        load_agent_config(bad)
    bad.write_text(text.replace('  window: 3', '  window: 3\n  windwo: 4'))
    with pytest.raises(ConfigError, match=r"convergence: unknown key\(s\) 'windwo'"):
        load_agent_config(bad)
    bad.write_text(text.replace('    incident: 6350\n', ''))
    with pytest.raises(ConfigError, match=r'agent\.bottleneck_capacity_veh_h\.incident: '
                                          r'missing'):
        load_agent_config(bad)
    agent_yaml(bad, agent=dict(fallback='hold'))
    with pytest.raises(ConfigError, match=r"agent\.yaml: agent\.fallback: 'hold' is not one"):
        load_agent_config(bad)


def test_state_bins_section_sets_the_spec_and_names_a_bad_key(tmp_path):
    text = open(load_agent_config().path, encoding='utf-8').read()
    path = tmp_path / 'agent.yaml'
    path.write_text(text + '\nstate_bins:\n  net_flow_veh_h: [0, 4000, 500]\n'
                    '  demand_veh_h: [0, 3000, 1000]\n')
    spec = load_agent_config(path).spec()
    assert spec.net_flow_bins_veh_h == (0, 500, 1000, 1500, 2000, 2500, 3000, 3500, 4000)
    assert spec.demand_bins_veh_h == (0, 1000, 2000, 3000)
    assert spec.density_bins_veh_km == DiscretisationSpec().density_bins_veh_km  # absent key
    assert spec != DiscretisationSpec() and spec.include_arterial
    for body, message in (('  net_flow_veh_h: [0, 4000, 300]', r'not a multiple of the step'),
                          ('  net_flow_veh_h: [0, 4000]', r'expected 3 values'),
                          ('  density_veh_km: [50, 20, 10]', r'needs first < last'),
                          # a typo of a range: it hung, building the grid, at 5 GB
                          ('  density_veh_km: [20, 1.0e+12, 20]', r'5e\+10 bins; at most 1000'),
                          ('  density_veh_km: [20, 200, 1.0e-9]', r'bins; at most 1000'),
                          ('  flow_veh_h: [0, 4000, 500]', r"unknown key\(s\) 'flow_veh_h'")):
        path.write_text(text + '\nstate_bins:\n' + body + '\n')
        with pytest.raises(ConfigError, match=r'agent\.yaml: state_bins'):
            load_agent_config(path)
        with pytest.raises(ConfigError, match=message):
            load_agent_config(path)


def test_load_controller_reads_a_saved_table_and_refuses_a_missing_or_mismatched_one(tmp_path):
    from ftc_ros.agent.config import load_agent_config
    from ftc_ros.agent.controller import load_controller
    from ftc_ros.agent.qlearning import QTable
    from ftc_ros.agent.qtable_io import QTableError, save_qtable

    config = load_agent_config()
    path = tmp_path / 'q.npz'
    save_qtable(path, QTable(config.spec(), gamma=config.gamma), {'episodes': 0})
    controller = load_controller(path)
    assert controller.name == 'ql_coordinated' and not controller.learning
    with pytest.raises(FileNotFoundError, match='no such Q-table'):
        load_controller(tmp_path / 'missing.npz')
    with pytest.raises(QTableError):  # a coordinated table is not an uncoordinated one
        load_controller(path, coordinated=False)


# -- n_p in a real run ------------------------------------------------------------------

class _Spy:
    """Passes the runner's calls to a controller and keeps their arguments."""

    def __init__(self, inner):
        self.inner, self.name, self.calls = inner, inner.name, []

    def reset(self, layout):
        self.inner.reset(layout)

    def act(self, time_s, sections, intersections, signals):
        self.calls.append((time_s, sections, intersections, signals))
        return self.inner.act(time_s, sections, intersections, signals)


@pytest.mark.requires_sumo
def test_n_p_varies_within_one_signal_plan_in_sumo(book, make_plan, single_section_net):
    """5 simulated minutes of the single-section network: the runner hands the agent the
    intersection readings, and n_p, the phase with the most green in the next 30 s, takes
    several values while one planner's plan is in force (the first replan comes at 300 s;
    the plan's own dominant phase stays 2).  Seen: 2, 3, 4, 5, 2, 2, 4, 5, 1."""
    from sim_ros.runner import RunSetup, run

    spy = _Spy(controller(learning=True))
    run(RunSetup(make_plan(network='single_section', duration_s=300, warmup_s=0), book,
                 net=single_section_net), spy)
    within = [c for c in spy.calls if c[0] < 300.0 - 1e-9]
    assert len(within) == 9                                        # cycles at 30..270 s
    assert all(len(inters) == 1 and len(inters[0].green_ahead_s) == 5
               for _, _, inters, _ in within)
    assert len({sig[0].plan for _, _, _, sig in within}) == 1     # one plan throughout
    obs = [build_observation(secs[0], sig[0], inters[0]) for _, secs, inters, sig in within]
    n_p = [o.dominant_phase for o in obs]
    assert len(set(n_p)) >= 2, n_p
    # and the agent's own states carry them (entry 4: the index of n_p)
    assert len({tr.state[4] for tr in spy.inner.transitions}) >= 2


# -- The feedback law as the fallback -----------------------------------------------------

def _fallback_config(tmp_path, law='feedback', **agent_keys):
    """The paper's deployment falling back on ``law`` always, with ``agent_keys`` set."""
    return load_agent_config(paper_agent_yaml(tmp_path / 'agent.yaml',
                                              agent=dict(fallback=law, **agent_keys)))


def _dense_readings(time_s, occupancy=30.0):
    """Section 1 (on-ramp, merge occupancy above ALINEA's set-point) upstream of a section 2
    that is queued, so the law lowers 1's limit and meters its ramp."""
    return [dataclasses.replace(reading(1, time_s=time_s, density=60.0),
                                merge_occupancy_pct=occupancy),
            reading(2, time_s=time_s, density=200.0, onramp=0.0, arrivals=0.0, queue=0.0)]


def test_fallback_gives_the_feedback_law_s_commands_where_the_table_has_no_evidence(tmp_path):
    config = _fallback_config(tmp_path)
    assert config.fallback == 'feedback' and CONFIG.fallback == 'none'
    assert load_fallback(CONFIG) is None
    layout = control_layout((1, True, 5, 1), (2, False, 5, 2))
    ctl = QLearningController(QAgent(QTable(DiscretisationSpec(), gamma=0.8),
                                     np.random.default_rng(0)), config,
                              fallback=load_fallback(config))
    twin = FeedbackController(load_feedback_config())
    ctl.reset(layout)
    twin.reset(layout)
    signals = (signal(1), signal(2))
    reds = []
    # 3 % above the set-point: ALINEA's rate falls 210 veh/h a cycle, below the 1,800 and
    # 1,029 veh/h of the snapped reds 0 and 0.5 s, so the law keeps its own rate between
    for k in range(1, 9):
        t = 30.0 * k
        got = ctl.act(t, _dense_readings(t, 17.3), (), signals)
        want = twin.act(t, _dense_readings(t, 17.3))
        assert got.sections == want.sections
        assert got.incident_lc_advice == want.incident_lc_advice
        assert got.upstream_speed_kmh is not None     # the agent's own sign stays on
        reds.append(got.sections[1].ramp_red_s)
    # the law acted: section 1 came down 10 km/h a cycle and its ramp came to be metered
    assert got.sections[1].speed_limit_kmh == 60.0
    assert reds[0] == 0.0 and reds[-1] > 0


def test_fallback_keeps_the_table_s_choice_where_it_has_evidence_and_the_law_follows_it(
        tmp_path):
    config = _fallback_config(tmp_path)
    spec = DiscretisationSpec()
    table = QTable(spec, gamma=0.8)
    first = _dense_readings(30.0)
    state = spec.discretise(build_observation(first[0], signal(1)))
    hold = action_index(0, 0.0, False)
    QAgent(table, np.random.default_rng(0)).update(state, hold, 0.5, state, (0,))
    law = load_fallback(config)
    ctl = QLearningController(QAgent(table, np.random.default_rng(0)), config, fallback=law)
    ctl.reset(control_layout((1, True, 5, 1), (2, False, 5, 2)))
    got = ctl.act(30.0, first, (), (signal(1), signal(2))).sections
    # section 1's state is in the table: its hold, not the law's 90 km/h and metering
    assert (got[1].speed_limit_kmh, got[1].ramp_red_s, got[1].lc_advice) == \
        (100.0, 0.0, False)
    assert got[2].speed_limit_kmh == 100.0            # last section: the law's top limit
    # bumpless: the law's memory is what section 1 was given, meter off (its top rate)
    assert law.rate_veh_h(1) == law.config.rate_max_veh_h
    light = [dataclasses.replace(first[0], density_veh_km=20.0, time_s=60.0), first[1]]
    assert ctl.act(60.0, light, (), (signal(1), signal(2))).sections[1].speed_limit_kmh \
        == 90.0                                       # one 10 km/h step from the 100 held


def test_the_alinea_fallback_takes_the_meters_alone_and_the_table_keeps_the_limits(tmp_path):
    config = _fallback_config(tmp_path, law='alinea')
    law = load_fallback(config)
    assert type(law) is AlineaController
    layout = control_layout((1, True, 5, 1), (2, False, 5, 2))
    ctl = QLearningController(QAgent(QTable(DiscretisationSpec(), gamma=0.8),
                                     np.random.default_rng(0)), config, fallback=law)
    twin = AlineaController(load_feedback_config())
    ctl.reset(layout)
    twin.reset(layout)
    reds = []
    for k in range(1, 9):
        t = 30.0 * k
        got = ctl.act(t, _dense_readings(t, 17.3), (), (signal(1), signal(2))).sections
        want = twin.act(t, _dense_readings(t, 17.3)).sections
        assert got[1].ramp_red_s == want[1].ramp_red_s
        # the empty table holds: the limits stay at 100 km/h and the advice off, where the
        # feedback law would have brought section 1 down to 60 km/h (the test above)
        assert (got[1].speed_limit_kmh, got[1].lc_advice) == (100.0, False)
        assert got[2].speed_limit_kmh == 100.0 and got[2].ramp_red_s is None
        reds.append(got[1].ramp_red_s)
    assert reds[0] == 0.0 and reds[-1] > 0


def test_with_fallback_scope_incident_the_law_acts_over_the_incident_until_it_releases(
        tmp_path):
    config = _fallback_config(tmp_path, fallback_scope='incident')
    assert config.fallback_scope == 'incident' and CONFIG.fallback_scope == 'always'
    layout = control_layout((1, True, 5, 1), (2, False, 5, 2))
    ctl = QLearningController(QAgent(QTable(DiscretisationSpec(), gamma=0.8),
                                     np.random.default_rng(0)), config,
                              fallback=load_fallback(config))
    twin = FeedbackController(load_feedback_config())   # told what ctl gave, as ctl's law
    ctl.reset(layout)
    twin.reset(layout)
    signals = (signal(1), signal(2))

    def step(t, readings):
        got = ctl.act(t, readings, (), signals).sections
        want = twin.act(t, readings).sections
        for i, command in got.items():
            twin.follow(i, command)
        return got, want

    def closed(readings, lanes=1):
        return [readings[0], dataclasses.replace(readings[1], closed_lanes=lanes)]

    # a queue with no lane closed: the empty table holds, the law is not taken
    got, want = step(30.0, _dense_readings(30.0))
    assert (got[1].speed_limit_kmh, got[1].ramp_red_s) == (100.0, 0.0)
    assert want[1].speed_limit_kmh == 90.0
    # the lane closes: the law's commands, and while its queue stays after it reopens
    for t, readings in [(60.0, closed(_dense_readings(60.0))),
                        (90.0, closed(_dense_readings(90.0))),
                        (120.0, _dense_readings(120.0))]:
        got, want = step(t, readings)
        assert got == want
    assert got[1].speed_limit_kmh == 70.0 and got[1].ramp_red_s > 0
    # the queue clears: section 1 keeps the law until the law itself releases it (its
    # limit back up 10 km/h a cycle, its meter off)
    t, released_at = 120.0, None
    while released_at is None:
        t += 30.0
        light = [dataclasses.replace(reading(1, time_s=t, density=20.0),
                                     merge_occupancy_pct=5.0),
                 reading(2, time_s=t, density=20.0, onramp=0.0, arrivals=0.0, queue=0.0)]
        got, want = step(t, light)
        assert got == want
        if want[1].speed_limit_kmh == 100.0 and not want[1].ramp_red_s:
            released_at = t
    assert released_at == 210.0                       # 70 -> 100 km/h in 3 cycles
    # released: a new queue with no lane closed is the table's again
    got, want = step(t + 30.0, _dense_readings(t + 30.0))
    assert (got[1].speed_limit_kmh, got[1].ramp_red_s) == (100.0, 0.0)
    assert want[1].speed_limit_kmh == 90.0


def test_a_section_the_layout_does_not_know_is_refused():
    ctl = controller()
    with pytest.raises(ValueError, match='section 7 is not in the layout'):
        ctl.act(630.0, [reading(7)], (), (signal(1),))


def test_an_unknown_fallback_scope_is_refused_with_its_key(tmp_path):
    with pytest.raises(ConfigError, match='fallback_scope'):
        _fallback_config(tmp_path, fallback_scope='sometimes')


def test_alinea_follows_the_red_a_section_was_given():
    law = AlineaController(load_feedback_config())
    law.reset(control_layout((1, True, 5, 1), (2, False, 5, 2)))
    law.act(30.0, _dense_readings(30.0, 40.0))
    own = law.rate_veh_h(1)
    assert own < law.config.rate_max_veh_h            # far above the set-point: it meters
    law.follow(1, SectionCommand(ramp_red_s=0.0))     # the table turned the meter off
    assert law.rate_veh_h(1) == law.config.rate_max_veh_h
    law.act(60.0, _dense_readings(60.0, 40.0))
    red = law._issued[1].ramp_red_s
    rate = law.rate_veh_h(1)
    law.follow(1, SectionCommand(ramp_red_s=red))     # its own red: its own rate is kept
    assert law.rate_veh_h(1) == rate
    law.follow(2, SectionCommand(ramp_red_s=2.0))     # no on-ramp: nothing to follow


def test_the_reward_clip_is_a_config_key(tmp_path):
    config = _fallback_config(tmp_path, reward_clip_at_zero='false')
    assert CONFIG.reward_clip_at_zero and not config.reward_clip_at_zero
    queued = reading(density=230.0, inflow=6000.0, arrivals=650.0)
    assert section_reward(queued, CONFIG) == 0.0
    assert section_reward(queued, config) < -1.0


def test_the_registry_s_agent_falls_back_as_its_config_says(tmp_path):
    shipped = load_coordinated()
    assert (shipped.fallback is None) == (shipped.config.fallback == 'none')
    ctl = load_coordinated(_fallback_config(tmp_path).path)
    assert isinstance(ctl.fallback, FeedbackController)
    assert CONTROLLERS['ql_coordinated']().config.fallback == load_agent_config().fallback


def test_the_shipped_table_is_what_the_docs_say_and_never_acts_on_its_own():
    # README / docs/AGENT.md, "The shipped table": the paper's bins, 20 episodes of the
    # single-section training scenario from seed 1, 929 states, and no pair tried three
    # times, so that the shipped deployment (deploy_min_visits: 3) never takes its choice
    from ftc_ros.agent.config import load_agent_config, load_state_bin_presets
    from ftc_ros.agent.qtable_io import load_qtable
    config = load_agent_config()
    loaded = load_qtable(config.resolved_table_path(), expected_spec=config.spec())
    meta = loaded.metadata
    assert config.state_bins == load_state_bin_presets()['paper']
    assert (meta['episodes'], meta['seed'], meta['scenario']['name']) == (20, 1, 'training')
    states = list(loaded.table.states())
    assert len(states) == meta['convergence']['states_visited'] == 929
    most = max(int(loaded.table.visits(s).max()) for s in states)
    assert most < config.deploy_min_visits == 3


@pytest.mark.requires_sumo
@pytest.mark.slow
def test_the_shipped_agent_runs_the_feedback_law_over_an_incident_in_a_real_run(
        corridor_net):
    # README and docs/AGENT.md: where its table has no evidence, the shipped agent takes
    # the feedback law's command over an incident episode (the law acts upstream of the
    # incident's section, so on the corridor), and the incident's LC advice is on while
    # the lane is closed: high_incident's first 15 minutes, the lane closed from minute 5
    from sim_ros.runner import RunHooks, RunSetup, run
    from sim_ros.scenario import IncidentSpec, load_scenarios, realise
    book = load_scenarios()
    scenario = dataclasses.replace(book.get('high_incident'), duration_s=900.0,
                                   warmup_s=300.0, incident=IncidentSpec(300.0, 900.0),
                                   cooldown_max_s=0.0)

    def commands_of(name):
        sent = {}
        run(RunSetup(realise(scenario, 1), book, net=corridor_net), CONTROLLERS[name](),
            RunHooks(on_commands=lambda t, sections, c: sent.__setitem__(t, c)))
        return sent
    agent, law = commands_of('ql_coordinated'), commands_of('feedback')
    closed = [t for t in agent if 300.0 < t <= 900.0]
    assert len(closed) == 20
    assert all(agent[t].incident_lc_advice for t in closed)
    assert [agent[t].sections for t in closed] == [law[t].sections for t in closed]
    # the law acts there (the sections upstream of the incident get limits below 100 km/h)
    limited = [t for t in closed if any(c.speed_limit_kmh < 100
                                        for c in agent[t].sections.values())]
    assert len(limited) >= 5


def test_a_relative_table_path_that_is_missing_says_where_it_was_looked_for(tmp_path,
                                                                          capsys):
    # a user's agent.yaml with `table_path: runs/t1.npz` is read in the package folder
    from ftc_ros.agent.controller import load_controller
    mine = tmp_path / 'agent.yaml'
    mine.write_text(config_path('agent.yaml').read_text().replace(
        'table_path: data/qtable.npz', 'table_path: runs/t1.npz'))
    says = r"training.table_path 'runs/t1.npz' is relative, so it is read in the package"
    with pytest.raises(FileNotFoundError, match=says):
        load_controller(config_path=mine)
    # every reader of the config's table says so: learn_from_bags, inspect_table, the node
    from ftc_ros.ros.bags import learn_from_bags
    with pytest.raises(FileNotFoundError, match=says):
        learn_from_bags([tmp_path / 'nobag'], tmp_path / 'q.npz', config_path=mine)
    from ftc_ros.training.cli import inspect_main
    assert inspect_main(['--config', str(mine)]) == 2
    assert 'relative, so it is read in the package' in capsys.readouterr().err
    from ftc_ros.ros.agent_node import AgentNodeConfig, PARAMETERS, build_controller
    node = AgentNodeConfig(**dict({k: v for k, v, _ in PARAMETERS}, agent_config=str(mine)))
    with pytest.raises(FileNotFoundError, match=says):
        build_controller(node)


def test_train_agent_says_when_workers_outnumber_a_batch(capsys):
    # a batch's episodes run on one frozen table: 64 workers ran 4 episodes at a time, silently
    from ftc_ros.agent.config import load_agent_config
    from ftc_ros.training.cli import _warn_idle_workers
    config = load_agent_config()
    _warn_idle_workers(config.batch_episodes, config, None)
    assert capsys.readouterr().err == ''
    _warn_idle_workers(64, config, None)
    err = capsys.readouterr().err
    assert err.startswith(f'train_agent: warning: --workers 64: at most training.batch_episodes = '
                          f'{config.batch_episodes} episodes run at once') and err.count('\n') == 1


def test_a_run_whose_settings_the_controllers_constants_contradict_is_refused():
    from ftc_contracts.control import check_controllable
    check_controllable(30.0, 3.0, 100.0)                  # the shipped settings
    for args, says in (((60.0, 3.0, 100.0), 'simulation.control_period_s 60: the controllers '
                                            'are built for 30'),
                       ((30.0, 2.0, 100.0), 'simulation.meter_green_s 2: '),
                       ((30.0, 3.0, 80.0), 'the freeway speed_limit_kmh 80: the controllers '
                                           'are built for 100')):
        with pytest.raises(ValueError, match=says):
            check_controllable(*args)


@pytest.mark.requires_sumo
def test_a_controlled_run_on_a_cycle_of_another_length_is_refused(book, single_section_net):
    from ftc_contracts.control import NoControl
    from sim_ros.runner import RunSetup, run
    from sim_ros.scenario import realise
    other = dataclasses.replace(book, settings=dataclasses.replace(book.settings,
                                                                   control_period_s=60.0))
    plan = realise(dataclasses.replace(book.get('smoke'), duration_s=240.0), 1)
    with pytest.raises(ConfigError, match='--controller feedback: simulation.control_period_s '
                                          '60: the controllers are built for 30'):
        run(RunSetup(plan, other, net=single_section_net), CONTROLLERS['feedback']())
    assert run(RunSetup(plan, other, net=single_section_net), NoControl()).metrics  # none runs


def test_evaluate_and_bringup_refuse_a_cycle_of_another_length_before_any_run(tmp_path,
                                                                               capsys):
    import yaml

    from ftc_eval.cli import main as evaluate
    from ftc_ros.ros.bringup import BringupOptions, bring_up
    shipped = yaml.safe_load(config_path('scenarios.yaml').read_text())
    shipped['simulation']['control_period_s'] = 60
    mine = tmp_path / 'scenarios.yaml'
    mine.write_text(yaml.safe_dump(shipped, sort_keys=False))
    assert evaluate(['--scenarios-file', str(mine), '--scenario', 'smoke', '--controller',
                     'none', '--controller', 'feedback', '--seeds', '1', '--out',
                     str(tmp_path / 'out'), '--cache-dir', str(tmp_path / 'c')]) == 2
    assert ('--scenario smoke: simulation.control_period_s 60: the controllers are built '
            'for 30') in capsys.readouterr().err
    assert not (tmp_path / 'c').exists()                 # not one run
    with pytest.raises(ConfigError, match='--controller feedback: simulation.control_period_s'):
        bring_up('smoke', 1, BringupOptions(controller='feedback', scenarios_file=mine,
                                            log_dir=tmp_path / 'logs'))
