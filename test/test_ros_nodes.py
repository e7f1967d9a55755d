"""The ROS 2 nodes on real SUMO: lockstep identity, faults, bags, learning from bags.

In-process tests run the nodes in one executor on a private ``rclpy`` Context; the
multi-process test starts them as separate processes (``bringup``) talking over DDS.  DDS
is isolated by ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a ``ROS_DOMAIN_ID`` unique to
the test run (test/conftest.py claims one, and the two after it, unless it is set).  The
scenario is ``smoke``: the single-section network, 10 simulated minutes, 20 cycles.
"""
from __future__ import annotations

from pathlib import Path
import shutil
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from ftc_contracts.ros import interfaces as itf  # noqa: E402

pytestmark = pytest.mark.requires_sumo

SCENARIO, SEED = 'smoke', 3


@pytest.fixture
def context():
    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def params(**kw):
    return [Parameter(k, value=v) for k, v in kw.items()]


def spin_until(executor, done, timeout_s=120.0):
    end = time.monotonic() + timeout_s
    while not done():
        assert time.monotonic() < end, 'timed out'
        executor.spin_once(timeout_sec=0.05)


def start(ctx, nodes):
    ex = SingleThreadedExecutor(context=ctx)
    for n in nodes:
        ex.add_node(n)
    return ex


def run_to_end(ctx, nodes, sim):
    """Spin ``nodes`` until the simulator has finished, a second more, then destroy them."""
    ex = start(ctx, nodes)
    spin_until(ex, lambda: sim.finished)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    for n in nodes:
        n.destroy_node()


@pytest.fixture(scope='module')
def in_process():
    """The smoke run in process with the shipped coordinated agent (greedy)."""
    from ftc_ros.agent.controller import load_controller
    from sim_ros.runner import run_scenario
    return run_scenario(SCENARIO, SEED, load_controller())


def sim_node(ctx, **kw):
    from sim_ros.sim_node import SimNode
    return SimNode(context=ctx, parameter_overrides=params(scenario=SCENARIO, seed=SEED, **kw))


def planner_node(ctx):
    from arterial_ros.planner_node import PlannerNode
    return PlannerNode(context=ctx, parameter_overrides=params(scenario=SCENARIO, seed=SEED,
                                                               use_sim_time=True))


def agent_node(ctx, **kw):
    from ftc_ros.ros.agent_node import AgentNode
    return AgentNode(context=ctx, parameter_overrides=params(use_sim_time=True, **kw))


def test_lockstep_gives_the_in_process_run_and_records_a_readable_sqlite3_bag(
        context, in_process, tmp_path):
    from ftc_ros.ros.recorder_node import RecorderNode
    bag = tmp_path / 'bag'
    recorder = RecorderNode(context=context, parameter_overrides=params(
        bag_path=str(bag), storage='sqlite3', use_sim_time=True))
    nodes = [recorder, planner_node(context), agent_node(context),
             sim_node(context, wait_for_subscribers=3)]
    sim = nodes[-1]
    run_to_end(context, nodes, sim)
    assert sim.inbox.failsafe_cycles == 0 and sim.inbox.rejected == 0
    assert sim.result.metrics == in_process.metrics       # bit for bit, densities included
    assert [[r.speed_limit_kmh for r in c] for c in sim.result.section_log] == \
        [[r.speed_limit_kmh for r in c] for c in in_process.section_log]
    # the bag, read back with rosbags' own reader and typestore (not our bag module)
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        assert (bag / 'metadata.yaml').read_text().count('storage_identifier: sqlite3') == 1
        conns = [c for c in reader.connections if c.topic == '/' + itf.SECTION_STATE.name]
        times = {}
        for conn, _, raw in reader.messages(connections=conns):
            msg = store.deserialize_cdr(raw, conn.msgtype)
            k = len(itf.SECTION_STATE.layout.fields)
            assert msg.layout.dim[1].label == itf.SECTION_STATE.layout.fields_label
            times[msg.data[1]] = msg.data[2]                  # time_s -> density
    assert times == {c[0].time_s: c[0].density_veh_km for c in in_process.section_log}
    assert k == 18


def test_each_node_makes_exactly_the_topics_of_its_row_in_the_interface(context, tmp_path):
    # itf.NODES is the nodes' --help and docs/INTERFACES.md's node table; the nodes make
    # their publishers and subscriptions in their own code, so this is where they could part
    from ftc_ros.ros.recorder_node import RecorderNode
    made = {'sim': sim_node(context), 'agent': agent_node(context),
            'signal_planner': planner_node(context),
            'recorder': RecorderNode(context=context, parameter_overrides=params(
                bag_path=str(tmp_path / 'bag'), use_sim_time=True))}
    try:
        for executable, node in made.items():
            row = itf.NODES[executable]
            assert node.get_name() == row.node
            ours = {t.name.lstrip('/') for t in itf.TOPICS}
            pubs = {p.topic_name.lstrip('/') for p in node.publishers} & ours
            subs = {s.topic_name.lstrip('/') for s in node.subscriptions} & ours
            assert pubs == {t.name.lstrip('/') for t in row.publishes}, executable
            expected = {t.name.lstrip('/') for t in row.subscribes}
            if node.get_parameter('use_sim_time').value:   # rclpy's time source
                expected.add('clock')
            assert subs == expected, executable
    finally:
        for node in made.values():
            node.destroy_node()


def test_lockstep_with_an_exploring_agent_gives_its_in_process_run_every_actuator_used(
        context, in_process):
    # the shipped agent holds on smoke (no evidence, no incident), so the lockstep test
    # above sends 100 km/h and nothing else: an exploring agent drives every actuator
    # through the topics, limits, reds and merge advice, from the same exploration seed
    import dataclasses

    from ftc_ros.agent.config import load_agent_config
    from ftc_ros.agent.controller import QLearningController
    from ftc_ros.agent.qlearning import QAgent
    from ftc_ros.agent.qtable_io import load_qtable
    from ftc_ros.baselines.feedback_config import load_fallback
    from sim_ros.runner import RunHooks, run_scenario
    config = dataclasses.replace(load_agent_config(), coordinated=True)
    table = load_qtable(config.resolved_table_path(), expected_spec=config.spec()).table
    controller = QLearningController(QAgent(table, np.random.default_rng(11)), config,
                                     learning=True, fallback=load_fallback(config))
    sent = []
    alone = run_scenario(SCENARIO, SEED, controller, hooks=RunHooks(
        on_commands=lambda t, sections, commands: sent.append(commands)))
    used = [c for commands in sent for c in commands.sections.values()]
    assert any(c.speed_limit_kmh is not None and c.speed_limit_kmh < 100 for c in used)
    assert any(c.ramp_red_s for c in used) and any(c.lc_advice for c in used)
    nodes = [planner_node(context), agent_node(context, explore=True, exploration_seed=11),
             sim_node(context, wait_for_subscribers=2)]
    sim = nodes[-1]
    run_to_end(context, nodes, sim)
    assert sim.inbox.failsafe_cycles == 0 and sim.inbox.rejected == 0
    assert sim.result.metrics == alone.metrics           # bit for bit
    assert [[r.speed_limit_kmh for r in c] for c in sim.result.section_log] == \
        [[r.speed_limit_kmh for r in c] for c in alone.section_log]
    assert sim.result.metrics != in_process.metrics      # not the holding agent's run


class FakeAgent(Node):
    """Answers each state with a scripted command, some of them invalid."""

    def __init__(self, script, **kw):
        super().__init__('fake_agent', **kw)
        from std_msgs.msg import Float64MultiArray
        self.msg_cls = Float64MultiArray
        self.script = script
        self.n = 0
        self.sec = self.create_publisher(Float64MultiArray, itf.SECTION_COMMANDS.name,
                                         itf.qos_profile(itf.SECTION_COMMANDS))
        self.cor = self.create_publisher(Float64MultiArray, itf.CORRIDOR_COMMANDS.name,
                                         itf.qos_profile(itf.CORRIDOR_COMMANDS))
        self.create_subscription(Float64MultiArray, itf.SECTION_STATE.name, self.on_state,
                                 itf.qos_profile(itf.SECTION_STATE))
        self.answered = set()

    def on_state(self, msg):
        t = msg.data[1]
        if t in self.answered:
            return
        self.answered.add(t)
        kind, value = self.script[min(self.n, len(self.script) - 1)]
        self.n += 1
        self.cor.publish(itf.CORRIDOR_COMMANDS.layout.to_msg(
            [dict(time_s=t, upstream_speed_limit_kmh=100.0, upstream_zone_length_m=0.0,
                  incident_lc_advice=0.0)]))
        row = [1.0, t, value, 0.0, 0.0]
        msg = itf.SECTION_COMMANDS.layout.to_msg([dict(zip(itf.SECTION_COMMANDS.layout.fields,
                                                           [1.0, t, 100.0, 0.0, 0.0]))])
        if kind == 'rows2':
            msg.layout.dim[0].size = 2
            msg.data = row + [2.0, t, value, 0.0, 0.0]
        else:
            msg.data = row                                       # NaN goes through as is
        self.sec.publish(msg)


def test_bad_commands_are_rejected_counted_and_the_last_valid_stays(context):
    script = [('ok', 90.0), ('ok', float('nan')), ('ok', 130.0), ('rows2', 80.0),
              ('ok', 60.0), ('ok', 80.0)]
    fake = FakeAgent(script, context=context)
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    levels = []          # (sim time s, WARN or OK) of every /diagnostics status
    fake.create_subscription(
        DiagnosticArray, itf.DIAGNOSTICS.name,
        lambda m: levels.append((m.header.stamp.sec, 'WARN' if m.status[0].level
                                 == DiagnosticStatus.WARN else 'OK')),
        itf.qos_profile(itf.DIAGNOSTICS))
    sim = sim_node(context, wait_for_subscribers=2, command_timeout_s=5.0)
    nodes = [planner_node(context), fake, sim]
    ex = start(context, nodes)
    spin_until(ex, lambda: sim.finished)
    spin_until(ex, lambda: len(levels) > len(sim.result.section_log), timeout_s=5.0)
    for n in nodes:
        n.destroy_node()
    # WARN in the status after each cycle whose command was refused, OK again after
    by_time = dict(levels)
    assert [by_time[t] for t in sorted(by_time)][:6] == ['OK', 'OK', 'WARN', 'WARN', 'WARN',
                                                         'OK']
    limits = [c[0].speed_limit_kmh for c in sim.result.section_log]
    # cycle 1 runs before any command; then 90; NaN, 130 and two rows are rejected (90
    # stays); 60 is cut to 80 by the +-10 km/h rule; 80 holds
    assert limits[:7] == [100.0, 90.0, 90.0, 90.0, 90.0, 80.0, 80.0]
    box = sim.inbox
    assert box.rejected == 3 and box.rate_limited == 1 and box.failsafe_cycles == 0
    # the last rejected message is the one with two rows for the layout's one section
    assert box.last_error == ("ftc/commands/sections field 'section': sections [1, 2] do not "
                              "match the layout's [1]")


def feed_planner(planner, t: float) -> float:
    """One cycle's section and intersection state at time ``t`` (s) to ``planner``; the
    ``planned_at_s`` of its answer."""
    sec = dict.fromkeys(itf.SECTION_STATE.layout.fields, 0.0)
    sec.update(section=1.0, time_s=t, speed_limit_kmh=100.0, length_m=1000.0,
               offramp_flow_veh_h=300.0)
    inter = dict.fromkeys(itf.INTERSECTION_STATE.layout.fields, 0.0)
    inter.update(intersection=1.0, time_s=t, count_E_veh_h=400.0, count_S_veh_h=300.0,
                 count_W_veh_h=400.0, count_N_veh_h=300.0,
                 **{f'green_ahead_{g}_s': -1.0 for g in range(1, 6)})
    planner._on_sections(itf.SECTION_STATE.layout.to_msg([sec]))
    planner._on_intersections(itf.INTERSECTION_STATE.layout.to_msg([inter]))
    return planner._last_rows[0]['planned_at_s']


def test_the_planner_keeps_the_runs_schedule_follows_new_runs_and_refuses_others(context):
    from ftc_contracts.ros import codec
    from sim_ros.scenario import load_scenarios, realise
    period = 300.0                        # simulation.signal_planning_period_s
    early, late = planner_node(context), planner_node(context)
    assert early.signals.period_s == late.signals.period_s == period
    for k in range(1, 91):                # a run of 45 min; `late` (re)started at 30 min
        t = 30.0 * k
        feed_planner(early, t)
        if t >= 1800.0:
            assert feed_planner(late, t) == (t // period) * period * (t >= 2100.0)
    assert early.replans == 9 and late.replans == 3     # 300 ... 2700; 2100, 2400, 2700
    # a new run of the same scenario and seed: the planner starts afresh
    book = load_scenarios()
    plan = realise(book.get(SCENARIO), SEED)
    scenario_msg = itf.SCENARIO.layout.to_msg([codec.scenario_row(plan, book.settings, 100.0)])
    early._on_scenario(scenario_msg)
    assert early.answered_s == -1.0 and early._last_rows[0]['planned_at_s'] == 0.0
    assert feed_planner(early, 30.0) == 0.0 and early.answered_s == 30.0
    # a run of another seed is refused: no plans for it, until its own run comes back
    other = realise(book.get(SCENARIO), SEED + 1)
    early._on_scenario(itf.SCENARIO.layout.to_msg(
        [codec.scenario_row(other, book.settings, 100.0)]))
    assert early.refused_runs == 1
    feed_planner(early, 60.0)
    assert early.answered_s == 30.0       # 60 s not answered
    early._on_scenario(scenario_msg)
    assert feed_planner(early, 30.0) == 0.0 and early.answered_s == 30.0
    for n in (early, late):
        n.destroy_node()


def _for_missing_intersection(rows):
    # its second row names intersection 99: none of it applies, not even intersection 1's
    greens = [rows[0][f'green_{j}_s'] for j in range(1, 6)]
    other = [g + 1.0 for g in greens[:4]] + [greens[4] - 4.0]   # the same cycle
    rows[0].update({f'green_{j}_s': g for j, g in enumerate(other, 1)})
    return rows + [dict(rows[0], intersection=99.0)]


def _with_short_green(rows):
    # greens [0, ...] gave a program of yellow and all-red alone at that phase
    greens = [rows[0][f'green_{j}_s'] for j in range(1, 6)]
    short = [2.0] + [greens[1] + greens[0] - 2.0] + greens[2:]     # the same cycle
    rows[0].update({f'green_{j}_s': g for j, g in enumerate(short, 1)})
    return rows


@pytest.mark.parametrize('make, says', [
    (_for_missing_intersection, 'the network has intersections 1..1'),
    (_with_short_green, 'green_1_s 2 s is below the minimum green, simulation.min_green_s = 4'),
])
def test_a_bad_signal_plan_is_refused_whole_and_the_plans_in_force_stay(context, make, says):
    planner, sim = planner_node(context), sim_node(context)
    rows = [dict(r, planned_at_s=5.0) for r in planner._last_rows]
    assert [r['intersection'] for r in rows] == [1.0]       # the single section's one
    before = sim.episode.sim.signal_program(1)
    sim._on_plan(itf.SIGNAL_PLAN.layout.to_msg(make(rows)))
    sim._apply_plan()
    sim.episode.sim.advance()
    assert sim.inbox.rejected_plans == 1 and says in sim.inbox.last_error
    assert sim.episode.sim.signal_program(1) == before
    now = sim.episode.time_s   # the plans of this cycle, as the planner re-sends them

    def sent(planned_at, bad):
        fresh = [dict(r, planned_at_s=planned_at, time_s=now) for r in planner._last_rows]
        sim._on_plan(itf.SIGNAL_PLAN.layout.to_msg(make(fresh) if bad else fresh))
        assert sim.inbox.has_plan()
        sim._apply_plan()
    sent(5.0, bad=True)                                     # the bad plan re-sent
    assert sim.inbox.rejected_plans == 1                    # refused once, not every cycle
    # a bad plan under the planned_at of one already applied is checked all the same (it
    # was dropped unchecked, uncounted)
    sent(0.0, bad=False)
    assert sim.inbox.rejected_plans == 1
    sent(0.0, bad=True)
    assert sim.inbox.rejected_plans == 2 and says in sim.inbox.last_error
    # a bad plan after a valid new one of the same cycle (another publisher's) is refused
    # on arrival and the valid one applied (it took the valid one's place, unchecked)
    fresh = [dict(r, planned_at_s=7.0, time_s=now) for r in planner._last_rows]
    sim._on_plan(itf.SIGNAL_PLAN.layout.to_msg(fresh))
    sim._on_plan(itf.SIGNAL_PLAN.layout.to_msg(make([dict(r, planned_at_s=8.0)
                                                     for r in fresh])))
    assert sim.inbox.rejected_plans == 3
    sim._apply_plan()
    assert sim.inbox._plan_applied[0] == 7.0
    for n in (planner, sim):
        n.destroy_node()



def test_the_agent_ignores_a_plan_without_the_intersections_beside_its_sections(context):
    # it took one, then failed its cycle ("no signal state for intersection 1"): fail-safe
    from ftc_contracts.ros import codec
    planner, agent = planner_node(context), agent_node(context)
    agent.sections = codec.sections_from_rows([dict(
        section=1.0, length_m=1600.0, lanes=5.0, has_onramp=1.0, has_offramp=1.0,
        intersection=1.0)])
    agent._on_plan(itf.SIGNAL_PLAN.layout.to_msg([dict(r, intersection=2.0)
                                                  for r in planner._last_rows]))
    assert len(agent._plans) == 0
    agent._on_plan(itf.SIGNAL_PLAN.layout.to_msg([dict(r) for r in planner._last_rows]))
    assert [st.index for st in agent._plans.latest_at(0.0)] == [1]
    for n in (planner, agent):
        n.destroy_node()

def test_without_an_agent_the_simulator_runs_on_fail_safe(context):
    sim = sim_node(context, command_timeout_s=0.05, startup_timeout_s=2.0)
    nodes = [planner_node(context), sim]
    ex = start(context, nodes)
    spin_until(ex, lambda: sim.finished)
    for n in nodes:
        n.destroy_node()
    assert sim.inbox.failsafe_cycles == 19                 # every cycle after the first
    assert sim.result.metrics.vehicles > 0
    assert all(c[0].speed_limit_kmh == 100.0 for c in sim.result.section_log)


def test_a_run_whose_planner_refused_it_counts_its_cycles_without_a_plan(context):
    # a planner started for another seed refuses the run; the simulator ran on the plans in
    # force and said so only in warnings, its result showing nothing amiss
    from arterial_ros.planner_node import PlannerNode
    other = PlannerNode(context=context, parameter_overrides=params(
        scenario=SCENARIO, seed=SEED + 1, use_sim_time=True))
    sim = sim_node(context, command_timeout_s=0.05, startup_timeout_s=2.0,
                   wait_for_subscribers=2)
    nodes = [other, agent_node(context), sim]
    ex = start(context, nodes)
    spin_until(ex, lambda: sim.finished)
    for n in nodes:
        n.destroy_node()
    assert other.refused_runs == 1
    # every cycle after the first; the agent waits for the plan (sync_signal_plan), so its
    # commands do not come either
    assert sim.inbox.planless_cycles == 19 and sim.inbox.failsafe_cycles == 19


def test_a_killed_agent_leaves_the_simulator_on_fail_safe_and_a_restart_resumes(
        context, tmp_path):
    from ftc_ros.agent.qtable_io import load_qtable
    save = tmp_path / 'online.npz'
    agent = agent_node(context, learning=True, save_every_cycles=2, save_path=str(save))
    sim = sim_node(context, wait_for_subscribers=2, command_timeout_s=0.3)
    planner = planner_node(context)
    ex = start(context, [planner, agent, sim])
    spin_until(ex, lambda: agent.cycles >= 8)
    assert save.exists()
    saved = load_qtable(save).table
    ex.remove_node(agent)
    Node.destroy_node(agent)           # killed: no save at shutdown,
    agent._save_lock.close()           # and its process's files closed, its lock with them
    spin_until(ex, lambda: sim.inbox.failsafe_cycles >= 1)
    restarted = agent_node(context, learning=True, save_path=str(save))
    table = restarted.controller.agent.table
    assert len(table) == len(saved) > 0
    state = next(iter(saved.states()))
    assert np.array_equal(table.visits(state), saved.visits(state))
    ex.add_node(restarted)
    failsafe_at_restart = sim.inbox.failsafe_cycles
    spin_until(ex, lambda: sim.finished)
    for n in (planner, restarted, sim):
        n.destroy_node()
    assert restarted.cycles > 0
    assert sim.inbox.failsafe_cycles <= failsafe_at_restart + 1


@pytest.mark.slow
def test_bringup_runs_the_nodes_as_processes_records_and_the_bag_feeds_learning(
        in_process, tmp_path, capsys):
    from ftc_ros.agent.qtable_io import load_qtable
    from ftc_ros.ros.bags import BagError, bag_digest, learn_from_bags, read_bag
    from ftc_ros.ros.bringup import BringupOptions, bring_up
    bag = tmp_path / 'run'
    out = bring_up(SCENARIO, SEED, BringupOptions(record=bag, log_dir=tmp_path / 'logs',
                                                  timeout_s=300))
    assert all(code == 0 for code in out['return_codes'].values()), out
    m = in_process.metrics
    assert (out['travel_time_min'], out['stops'], out['co2_g_veh_km'], out['trips']) == \
        (m.travel_time_min, m.stops, m.co2_g_per_veh_km, m.vehicles)
    assert out['failsafe_cycles'] == 0
    run = read_bag(bag)
    assert run.metrics['travel_time_min'] == m.travel_time_min
    assert len([c for c in run.cycles if c.sections]) == 20
    from ftc_ros.ros.bag_tools import analyse_main
    assert analyse_main([str(bag), '--out', str(tmp_path / 'plots')]) == 0
    printed = capsys.readouterr().out
    assert '20 control cycles' in printed
    assert {p.name for p in (tmp_path / 'plots').glob('*.png')} >= {
        'density.png', 'speed_limit.png', 'time_space.png'}
    # the speed field of the bag is the run's own, minute by minute, edge by edge
    from ftc_ros.ros.bag_tools import speed_field_of
    field = speed_field_of(run)
    import math
    alone = in_process.speed_field
    assert len(field.speed_kmh) == len(alone.speed_kmh)
    assert field.start_m == alone.start_m
    assert all((math.isnan(a) and math.isnan(b)) or a == pytest.approx(b)
               for ra, rb in zip(field.speed_kmh, alone.speed_kmh) for a, b in zip(ra, rb))
    assert run.topics[itf.CLOCK_TOPIC.name] >= 20
    # the nodes held their first answers until the recorder had matched: nothing missed
    assert run.filled_plans == 0
    for topic in (itf.SIGNAL_PLAN, itf.SECTION_COMMANDS, itf.CORRIDOR_COMMANDS):
        assert run.topics[topic.name] >= 20, topic.name
    # the agent's reward of every state, the first one included (published before the
    # recorder had matched, it was lost)
    assert sorted(c.time_s for c in run.cycles if c.rewards) == \
        sorted(c.time_s for c in run.cycles if c.sections)
    # a truncated copy is an error, the good bag is still learnt
    broken = tmp_path / 'broken'
    shutil.copytree(bag, broken)
    mcap = next(broken.glob('*.mcap'))
    mcap.write_bytes(mcap.read_bytes()[:len(mcap.read_bytes()) // 3])
    with pytest.raises(BagError, match='broken'):
        read_bag(broken)
    new = tmp_path / 'learnt' / 'q.npz'     # a folder that does not exist yet
    report = learn_from_bags([broken, bag], new)
    assert 'error' in report['bags'][0] and report['bags'][1]['used'] == 16
    assert report['bags'][1]['skipped'] == {'decided before the warm-up ended': 3}
    from ftc_ros.agent.config import load_agent_config
    shipped = load_qtable(load_agent_config().resolved_table_path()).table
    learnt = load_qtable(new).table
    changed = [s for s in learnt.states()
               if s not in shipped or not np.array_equal(learnt.q_values(s),
                                                         shipped.q_values(s))]
    assert changed
    # the same bag given twice (another path to it) is learnt once: the same table
    twice = learn_from_bags([bag, tmp_path / '.' / 'run'], tmp_path / 'twice.npz')
    assert [b.get('used') for b in twice['bags']] == [16, None]
    assert twice['used'] == 16 and 'error' in twice['bags'][1]
    again = load_qtable(tmp_path / 'twice.npz').table
    assert sorted(again.states()) == sorted(learnt.states())
    assert all(np.array_equal(again.q_values(s), learnt.q_values(s))
               and np.array_equal(again.visits(s), learnt.visits(s)) for s in learnt.states())
    # nor learnt again into a table that lists it (a second call on it, as a loop over
    # runs/* would make)
    assert load_qtable(new).metadata['learned_from_bags'] == [str(bag.resolve())]
    assert load_qtable(new).metadata['learned_bag_digests'] == [bag_digest(bag)]
    # the config the updates were made under, not the training run's before them
    assert load_qtable(new).metadata['agent']['config_file'] == load_agent_config().path
    more = learn_from_bags([tmp_path / '.' / 'run'], tmp_path / 'more.npz', table_path=new)
    assert more['used'] == 0 and 'learnt into' in more['bags'][0]['error']
    assert not (tmp_path / 'more.npz').exists()
    # the same recording under another name is the same; another recording at its path
    # would not be (its files differ)
    shutil.copytree(bag, tmp_path / 'renamed')
    again = learn_from_bags([tmp_path / 'renamed'], tmp_path / 'more.npz', table_path=new)
    assert again['used'] == 0 and 'learnt into' in again['bags'][0]['error']


@pytest.mark.slow
def test_a_recorded_exploring_run_teaches_the_table_its_own_transitions_teach(tmp_path):
    # the bag feeds learning with what the agent saw and did: learning from the bag of an
    # exploring bring-up gives the table that its in-process twin's recorded transitions
    # give, applied to the same starting table, entry for entry
    import dataclasses

    from ftc_ros.agent.config import load_agent_config
    from ftc_ros.agent.controller import QLearningController
    from ftc_ros.agent.qlearning import QAgent
    from ftc_ros.agent.qtable_io import load_qtable
    from ftc_ros.baselines.feedback_config import load_fallback
    from ftc_ros.ros.bags import learn_from_bags
    from ftc_ros.ros.bringup import BringupOptions, bring_up
    from sim_ros.runner import run_scenario
    bag = tmp_path / 'run'
    out = bring_up(SCENARIO, SEED, BringupOptions(record=bag, explore=True,
                                                  exploration_seed=11, timeout_s=300))
    assert out['failsafe_cycles'] == 0
    report = learn_from_bags([bag], tmp_path / 'from_bag.npz')
    config = dataclasses.replace(load_agent_config(), coordinated=True)

    def shipped():
        return load_qtable(config.resolved_table_path(), expected_spec=config.spec()).table
    twin = QLearningController(QAgent(shipped(), np.random.default_rng(11)), config,
                               learning=True, fallback=load_fallback(config))
    alone = run_scenario(SCENARIO, SEED, twin)
    assert out['trips'] == alone.metrics.vehicles
    assert report['used'] == len(twin.transitions) > 10
    assert len({t.action for t in twin.transitions}) > 3          # it explored
    expected = shipped()
    QAgent(expected, np.random.default_rng(0)).apply_transitions(twin.transitions)
    learnt = load_qtable(tmp_path / 'from_bag.npz').table
    assert sorted(learnt.states()) == sorted(expected.states())
    for s in expected.states():
        np.testing.assert_array_equal(learnt.visits(s), expected.visits(s))
        np.testing.assert_allclose(learnt.q_values(s), expected.q_values(s), rtol=1e-12)


def test_the_subscriber_gate_opens_when_matched_or_at_the_timeout(context):
    from std_msgs.msg import Float64MultiArray

    from ftc_contracts.ros.node import SubscriberGate
    node = Node('gate_test', context=context)
    pub = node.create_publisher(Float64MultiArray, '/gate_test', 10)
    gate = SubscriberGate(node, [pub], 1, timeout_s=60.0)
    assert not gate.is_open()
    node.create_subscription(Float64MultiArray, '/gate_test', lambda _: None, 10)
    ex = start(context, [node])
    spin_until(ex, gate.is_open, timeout_s=10.0)
    assert pub.get_subscription_count() == 1
    waiting = SubscriberGate(node, [pub], 3, timeout_s=0.2)
    assert not waiting.is_open()
    time.sleep(0.25)
    assert waiting.is_open() and waiting.is_open()      # the timeout opens it for good
    assert SubscriberGate(node, [pub], 0, timeout_s=60.0).is_open()
    node.destroy_node()


def test_nodes_start_with_sigint_at_its_default_under_a_parent_that_ignores_it():
    # a background job of a script ignores SIGINT and a Ray worker blocks it, and both are
    # inherited across exec: bring-up's nodes must still stop cleanly on SIGINT
    import signal
    import subprocess
    import sys

    from ftc_ros.ros.bringup import _default_sigint
    probe = [sys.executable, '-c', 'import signal; print(signal.getsignal(signal.SIGINT), '
             'signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, []))']
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        inherited = subprocess.run(probe, capture_output=True, text=True).stdout.strip()
        reset = subprocess.run(probe, capture_output=True, text=True,
                               preexec_fn=_default_sigint).stdout.strip()
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
        signal.signal(signal.SIGINT, before)
    assert inherited == f'{int(signal.SIG_IGN)} True'     # ignored and blocked, as the parent
    assert reset == '<built-in function default_int_handler> False'


AGENT, SIM, RECORDER = 'ftc_ros.ros.agent_node', 'sim_ros.sim_node', 'ftc_ros.ros.recorder_node'


@pytest.mark.parametrize('module, args, says', [
    (AGENT, ['-p', 'controler:=nope'], "unknown parameter(s) 'controler' for node 'ftc_agent'"),
    (AGENT, ['-p', 'learning:=maybe'], "parameter 'learning': "),
    (AGENT, ['--params-file', 'no/such/params.yaml'], 'agent: error: the ROS arguments: '),
    (AGENT, ['-p', 'save_every_cycles:=0'], "parameter 'save_every_cycles' must be >= 1"),
    (AGENT, ['-p', 'exploration_seed:=-1'], "parameter 'exploration_seed' must be >= 0"),
    (AGENT, ['-p', 'learning:=true', '-p', 'save_path:=/dev/null/q.npz'],
     "parameter 'save_path': /dev/null/q.npz cannot be written"),
    (RECORDER, ['-p', 'bag_path:=/dev/null/bag'], "parameter 'bag_path': /dev/null/bag cannot"),
    # a /clock period below the step never advanced the simulation; a result file that
    # cannot be written was found only after the run, which it then lost
    (SIM, ['-p', 'scenario:=smoke', '-p', 'clock_period_s:=0.2'],
     "parameter 'clock_period_s' must be 0 or a multiple of the simulation step, 0.5 s"),
    (SIM, ['-p', 'scenario:=smoke', '-p', 'result_file:=/dev/null/r.json'],
     "parameter 'result_file': /dev/null/r.json: its folder cannot be made"),
    (SIM, ['-p', 'scenario:=smoke', '-p', 'seed:=-3'],
     "parameter 'seed' must be in [0, 2**31)"),
    # rclpy's own check of use_sim_time's type ended in a traceback, exit status 1
    (SIM, ['-p', 'scenario:=smoke', '-p', 'use_sim_time:=1'],
     "Trying to set parameter 'use_sim_time' to '1' of type 'INTEGER', expecting type 'BOOL'"),
])
def test_a_node_refuses_bad_parameters_with_one_line_naming_them(module, args, says):
    # a typo, a value of the wrong type or range, a params file rcl cannot read, a path
    # that cannot be written: exit status 2 and one error line, before anything starts
    import subprocess
    import sys
    done = subprocess.run([sys.executable, '-m', module, '--ros-args', *args],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, done.stdout + done.stderr
    assert says in done.stderr and 'Traceback' not in done.stdout + done.stderr


@pytest.mark.parametrize('module', [AGENT, SIM, RECORDER, 'arterial_ros.planner_node'])
def test_a_node_refuses_an_argument_outside_its_ros_args_before_it_starts(module, tmp_path):
    # `sim --scenario moderate` ran the default high_incident; the recorder left a bag
    import subprocess
    import sys
    done = subprocess.run([sys.executable, '-m', module, '--scenario', 'moderate',
                           '--ros-args', '-p', 'use_sim_time:=true', '--', '--after'],
                          capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert done.returncode == 2, done.stdout + done.stderr
    prog = {AGENT: 'agent', SIM: 'sim', RECORDER: 'recorder'}.get(module, 'signal_planner')
    assert done.stderr.startswith(f"{prog}: error: unexpected argument(s) '--scenario' 'moderate' "
                                  "'--after': a node takes its settings as ROS parameters")
    assert list(tmp_path.iterdir()) == []



@pytest.mark.parametrize('period', ['-1.0', '.inf', '.nan'])
def test_a_bad_flush_period_leaves_no_bag_behind(tmp_path, period):
    # the bag folder was made before the period was checked: the next run on its path was
    # refused ("exists"); an infinite period ended in a traceback
    import subprocess
    import sys
    bag = tmp_path / 'bag'
    done = subprocess.run([sys.executable, '-m', RECORDER, '--ros-args', '-p',
                           f'bag_path:={bag}', '-p', f'flush_period_s:={period}'],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "parameter 'flush_period_s'" in done.stderr
    assert 'Traceback' not in done.stdout + done.stderr and not bag.exists()


def test_a_nodes_parameters_are_read_only_once_it_runs(context):
    # read once at start: a `ros2 param set` was reported successful and did nothing
    sim = sim_node(context)
    result, = sim.set_parameters([Parameter('command_timeout_s', value=1.0)])
    assert not result.successful and 'read-only' in result.reason
    assert sim.get_parameter('command_timeout_s').value == 10.0
    sim.destroy_node()

def test_the_online_loop_refuses_a_count_below_1_before_making_any_folder(tmp_path, capsys):
    from ftc_ros.ros.online_learning import main
    for flag in ('--workers', '--max-iterations'):
        with pytest.raises(SystemExit) as exit_:
            main(['--out', str(tmp_path / 'loop'), '--scenario', SCENARIO, flag, '0'])
        assert exit_.value.code == 2
        assert f'{flag} must be >= 1, got 0' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(['--out', str(tmp_path / 'loop'), '--scenario', SCENARIO, '--base-domain', '999'])
    assert 'they must lie in 0-232' in capsys.readouterr().err
    assert not (tmp_path / 'loop').exists()


def test_the_online_loop_checks_its_table_by_the_name_given_and_never_swaps_it(tmp_path,
                                                                               capsys):
    # a garbage --table was copied first and then named as the loop's copy; a later run
    # with a good --table met the garbage copy again, its --table silently ignored
    import shutil

    from ftc_ros.agent.config import load_agent_config
    from ftc_ros.ros.online_learning import main
    garbage = tmp_path / 'garbage.npz'
    garbage.write_bytes(b'not a table')
    loop = tmp_path / 'loop'
    assert main(['--out', str(loop), '--scenario', SCENARIO, '--table', str(garbage)]) == 2
    assert capsys.readouterr().err.startswith(f'online_learning: error: --table {garbage}: not a '
                                              'Q-table file')
    assert not loop.exists()
    (loop / 'iter_0').mkdir(parents=True)
    shutil.copyfile(load_agent_config().resolved_table_path(), loop / 'iter_0' / 'table.npz')
    other = tmp_path / 'other.npz'
    shutil.copyfile(load_agent_config().resolved_table_path(), other)
    with other.open('ab') as f:
        f.write(b'\0')                       # the same table, other bytes: another file
    assert main(['--out', str(loop), '--scenario', SCENARIO, '--table', str(other)]) == 2
    assert 'its loop started from another table' in capsys.readouterr().err
    afile = tmp_path / 'afile'
    afile.write_text('')
    assert main(['--out', str(afile), '--scenario', SCENARIO]) == 2
    assert capsys.readouterr().err.startswith(f'online_learning: error: --out {afile} cannot be '
                                              'made')


def test_two_online_loops_never_share_a_folder_nor_one_loop_a_scenario(tmp_path, capsys):
    # they would share (and delete) each other's bags and logs, and swap their results
    from ftc_contracts.files import hold_file
    from ftc_ros.ros.online_learning import main
    loop = tmp_path / 'loop'
    with hold_file(loop / 'report.json', '--out', 'another online_learning'):
        assert main(['--out', str(loop), '--scenario', SCENARIO]) == 2
    assert 'is held by another online_learning' in capsys.readouterr().err
    assert not (loop / 'iter_0').exists()
    with pytest.raises(SystemExit):
        main(['--out', str(tmp_path / 'twice'), '--scenario', SCENARIO, '--scenario', SCENARIO,
              '--workers', '2'])
    assert f'--scenario {SCENARIO} given twice' in capsys.readouterr().err
    assert not (tmp_path / 'twice').exists()


def test_two_learning_agents_never_share_a_save_path(context, tmp_path):
    # they would save over each other and resume from each other's table: the second is
    # refused, naming the path, and the path is free again once the first is gone
    save = tmp_path / 'q.npz'
    first = agent_node(context, learning=True, save_path=str(save))
    with pytest.raises(ValueError, match=f"'save_path': {save} is held by another"):
        agent_node(context, learning=True, save_path=str(save))
    other = agent_node(context, learning=True, save_path=str(tmp_path / 'other.npz'))
    for n in (first, other):
        n.destroy_node()
    agent_node(context, learning=True, save_path=str(save)).destroy_node()
    assert save.is_file()


def test_the_online_loop_leaves_each_run_its_own_domain_unless_given_one(tmp_path,
                                                                          monkeypatch):
    # without --base-domain a run's ROS_DOMAIN_ID is unset, so bring-up takes a domain no
    # other run on the machine holds; with it, the run is in base + j
    import os

    from ftc_ros.ros import online_learning
    seen = []

    def bring_up(scenario, seed, options):
        seen.append(os.environ.get('ROS_DOMAIN_ID'))
        return dict(scenario=scenario, seed=seed, stops=0.0, co2_g_veh_km=0.0, trips=0,
                    failsafe_cycles=0, rejected_commands=0,
                    **dict.fromkeys(online_learning.WATCHED, 0.0))
    monkeypatch.setattr(online_learning, 'bring_up', bring_up)
    monkeypatch.setenv('ROS_DOMAIN_ID', '7')
    for domain in (None, 42):
        online_learning._run_one((SCENARIO, SEED, None, tmp_path / 'bag', tmp_path / 'logs',
                                  domain, False, 0, None, None, None))
    assert seen == [None, '42']


def test_a_bring_up_on_a_domain_or_log_folder_that_another_holds_is_refused(tmp_path,
                                                                           monkeypatch):
    # two bring-ups on one domain heard each other (a run of 11 s took 3 min, on fail-safe,
    # with other numbers); two on one --log-dir wrote one result.json, and both printed
    # the same run's metrics
    from ftc_contracts.config import ConfigError
    from ftc_contracts.files import hold_file
    from ftc_ros.ros.bringup import DOMAIN_IDS, BringupOptions, bring_up, run_domain
    monkeypatch.delenv('ROS_DOMAIN_ID')
    with run_domain() as held:                       # as another bring-up holds it
        assert held.domain in DOMAIN_IDS
        monkeypatch.setenv('ROS_DOMAIN_ID', str(held.domain))
        with pytest.raises(ConfigError, match=f'ROS_DOMAIN_ID={held.domain} is held by '
                                              'another bring-up'):
            bring_up(SCENARIO, SEED, BringupOptions(controller='none'))
        monkeypatch.delenv('ROS_DOMAIN_ID')
        with run_domain() as other:                  # without one, a free domain
            assert other.domain in DOMAIN_IDS and other.domain != held.domain
    logs = tmp_path / 'logs'
    logs.mkdir()
    (logs / 'result.json').write_text('{"an earlier run": 1}')
    with hold_file(logs / 'result.json', '--log-dir', 'another bring-up'):
        with pytest.raises(ConfigError, match='--log-dir: .* is held by another bring-up'):
            bring_up(SCENARIO, SEED, BringupOptions(controller='none', log_dir=logs))
    assert sorted(p.name for p in logs.iterdir()) == ['result.json', 'result.json.lock']


def test_a_bring_up_of_an_unknown_scenario_controller_or_table_makes_no_folder(tmp_path,
                                                                              monkeypatch):
    import tempfile

    from ftc_contracts.config import ConfigError
    from ftc_ros.ros.bringup import BringupOptions, bring_up
    monkeypatch.setattr(tempfile, 'tempdir', str(tmp_path))
    with pytest.raises(ConfigError, match="unknown scenario 'nope'"):
        bring_up('nope', 1, BringupOptions())
    # nor of a controller or a table the agent node would refuse once started
    with pytest.raises(ConfigError, match="unknown controller 'nope'"):
        bring_up(SCENARIO, 1, BringupOptions(controller='nope'))
    with pytest.raises(ConfigError, match='no such Q-table file'):
        bring_up(SCENARIO, 1, BringupOptions(table=tmp_path / 'missing.npz'))
    (tmp_path / 'garbage.npz').write_bytes(b'not a table')
    (tmp_path / 'bag').write_text('')
    for seed, options, says in (
            (1, BringupOptions(table=tmp_path / 'garbage.npz'), 'not a Q-table file'),
            (-4, BringupOptions(), r"--seed must be in \[0, 2\*\*31\)"),
            (1, BringupOptions(timeout_s=-1.0), '--timeout must be a number of seconds > 0'),
            (1, BringupOptions(record=tmp_path / 'bag'), 'exists; a bag is never overwritten'),
            # a save path without learning saved nothing, with exit 0; a folder was found
            # only by the agent node, every node started
            (1, BringupOptions(save_path=tmp_path / 'q.npz'), '--save-path is where a '
                                                               'learning agent saves'),
            (1, BringupOptions(learning=True, save_path=tmp_path),
             f'--save-path {tmp_path}: is a folder, not a file'),
            # refused for another option: the save path's folder is not made
            (1, BringupOptions(learning=True, save_path=tmp_path / 'new' / 'q.npz',
                               timeout_s=-1.0), '--timeout must be')):
        with pytest.raises(ConfigError, match=says):
            bring_up(SCENARIO, seed, options)
    assert sorted(p.name for p in tmp_path.iterdir()        # only the test's own files
                  if not p.name.startswith('ftc-ros-domain')) == ['bag', 'garbage.npz']


def test_online_loop_convergence_rule():
    from ftc_ros.ros.online_learning import converged
    h = [dict(travel_time_min=t, onramp_queue_m=q, arterial_queue_m=50.0)
         for t, q in ((10.0, 20.0), (9.0, 19.0), (8.95, 18.9), (8.94, 18.95))]
    assert not converged(h[:3], 0.01)       # 10 -> 9 is 10 %
    assert converged(h, 0.01)               # the last three within 1 % of each other
    assert not converged(h[:2], 0.01)


@pytest.mark.slow
def test_online_loop_deploys_records_learns_and_resumes(tmp_path):
    from ftc_ros.agent.qtable_io import load_qtable
    import os

    from ftc_ros.ros.online_learning import iterate
    domain = int(os.environ['ROS_DOMAIN_ID'])       # the session's own
    report = iterate(tmp_path, [SCENARIO], SEED, None, max_iterations=2, tolerance=0.01,
                     workers=1, base_domain=domain)
    assert [h['iteration'] for h in report['iterations']] == [0, 1]
    learnt = json_load(tmp_path / 'iter_0' / 'learning.json')
    assert learnt['used'] == 16 and learnt['bags'][0]['bag'].endswith('bag_smoke')
    t0 = load_qtable(tmp_path / 'iter_0' / 'table.npz').table
    t1 = load_qtable(tmp_path / 'iter_1' / 'table.npz').table
    assert sum(int(t1.visits(s).sum()) for s in t1.states()) == \
        sum(int(t0.visits(s).sum()) for s in t0.states()) + 16
    assert json_load(tmp_path / 'inputs.json') == dict.fromkeys(
        ('--scenarios-file', '--agent-config', '--feedback-config'), 'shipped')
    stamp = (tmp_path / 'iter_1' / 'runs.json').stat().st_mtime_ns
    again = iterate(tmp_path, [SCENARIO], SEED, None, max_iterations=2, tolerance=0.01,
                    workers=1, base_domain=domain)
    assert (tmp_path / 'iter_1' / 'runs.json').stat().st_mtime_ns == stamp   # resumed
    assert again['iterations'][1]['travel_time_min'] == \
        report['iterations'][1]['travel_time_min']


def test_an_online_loop_resumes_only_on_the_config_files_it_started_with(tmp_path):
    from ftc_contracts.config import ConfigError, config_path
    from ftc_ros.ros.online_learning import iterate
    import json
    shipped = dict.fromkeys(('--scenarios-file', '--agent-config', '--feedback-config'),
                            'shipped')
    (tmp_path / 'inputs.json').write_text(json.dumps(shipped))   # a loop of the shipped files
    mine = config_path('examples/own_corridor/scenarios.yaml')
    with pytest.raises(ConfigError, match='its loop ran on another --scenarios-file, '
                                          '--agent-config;'):
        iterate(tmp_path, ['quick'], 1, None, max_iterations=1, tolerance=0.01, workers=1,
                base_domain=None, scenarios_file=mine,
                agent_config=mine.parent / 'agent.yaml')
    assert not (tmp_path / 'iter_0' / 'runs.json').exists()
    assert json.loads((tmp_path / 'inputs.json').read_text()) == shipped


def json_load(path):
    import json
    return json.loads(Path(path).read_text())


@pytest.mark.parametrize('name', ['feedback', 'ql_uncoordinated'])
def test_the_agent_node_hosts_the_baselines_in_lockstep(context, name):
    from ftc_ros.registry import CONTROLLERS
    from sim_ros.runner import run_scenario
    expected = run_scenario(SCENARIO, SEED, CONTROLLERS[name]()).metrics
    assert hosted_run(context, controller=name) == expected


def hosted_run(context, **agent):
    """The metrics of the smoke run with the agent node on parameters ``agent``, in
    lockstep with the planner and the simulator (no fail-safe cycle, no rejected command)."""
    nodes = [planner_node(context), agent_node(context, **agent),
             sim_node(context, wait_for_subscribers=2)]
    sim = nodes[-1]
    ex = start(context, nodes)
    spin_until(ex, lambda: sim.finished)
    for n in nodes:
        n.destroy_node()
    assert sim.inbox.failsafe_cycles == 0 and sim.inbox.rejected == 0
    return sim.result.metrics


def test_the_agent_node_runs_a_law_with_the_feedback_config_it_is_given(context, tmp_path):
    from ftc_contracts.config import config_path
    from ftc_ros.registry import CONTROLLERS, with_configs
    from sim_ros.runner import run_scenario
    other = tmp_path / 'feedback.yaml'       # a set-point at which ALINEA meters on smoke
    other.write_text(config_path('feedback.yaml').read_text(encoding='utf-8').replace(
        'occupancy_setpoint_percent: 14.3', 'occupancy_setpoint_percent: 3.0'),
        encoding='utf-8')
    expected = run_scenario(SCENARIO, SEED, with_configs(None, other)['alinea']()).metrics
    assert expected != run_scenario(SCENARIO, SEED, CONTROLLERS['alinea']()).metrics
    assert hosted_run(context, controller='alinea', feedback_config=str(other)) == expected


def test_free_running_mode_runs_on_with_the_commands_that_arrived(context):
    nodes = [planner_node(context), agent_node(context),
             sim_node(context, mode='free_running', real_time_factor=100.0)]
    sim = nodes[-1]
    ex = start(context, nodes)
    t0 = time.monotonic()
    spin_until(ex, lambda: sim.finished)
    wall = time.monotonic() - t0
    for n in nodes:
        n.destroy_node()
    # 20 cycles of 30 s at 100x take at least 20 x 0.3 s; nothing waits for the agent. At
    # 0.3 s a cycle the agent answers most of them even on a loaded machine (at 600x, with
    # an evaluation running on both cores, it once answered only 9).
    assert wall >= 6.0
    assert sim.inbox.failsafe_cycles == 0 and sim.inbox.rejected == 0
    assert sim.result.metrics.vehicles > 0 and nodes[1].cycles >= 10


@pytest.mark.slow
def test_two_bring_ups_at_once_each_give_the_run_they_give_alone(monkeypatch):
    # without ROS_DOMAIN_ID each bring-up takes a domain of its own: neither hears the other
    from concurrent.futures import ThreadPoolExecutor

    from ftc_ros.ros.bringup import BringupOptions, bring_up
    from sim_ros.runner import run_scenario
    monkeypatch.delenv('ROS_DOMAIN_ID', raising=False)
    seeds = (1, 2)
    with ThreadPoolExecutor(2) as pool:
        runs = list(pool.map(lambda s: bring_up(SCENARIO, s, BringupOptions(
            controller='none', timeout_s=600)), seeds))
    assert runs[0]['ros_domain_id'] != runs[1]['ros_domain_id']
    for seed, out in zip(seeds, runs):
        alone = run_scenario(SCENARIO, seed).metrics
        assert (out['travel_time_min'], out['stops'], out['trips']) == \
            (alone.travel_time_min, alone.stops, alone.vehicles)
        assert out['failsafe_cycles'] == 0
        assert 'log_dir' not in out          # its temporary log folder was removed


def test_the_clock_ticks_inside_a_cycle_and_the_run_stays_the_same():
    """The simulator node's /clock every clock_period_s: the episode is simulated in pieces
    of that length, with the same readings as in one piece per cycle."""
    from sim_ros.runner import Episode, RunSetup
    from sim_ros.scenario import load_scenarios, realise

    book = load_scenarios()
    ticks = []
    with Episode(RunSetup(realise(book.get(SCENARIO), SEED), book)) as episode:
        first, _ = episode.step(ticks.append, 5.0)
        second, _ = episode.step()
    assert ticks == [5.0, 10.0, 15.0, 20.0, 25.0, 30.0]
    plain = []
    with Episode(RunSetup(realise(book.get(SCENARIO), SEED), book)) as episode:
        plain.append(episode.step()[0])
        plain.append(episode.step()[0])
    assert [first, second] == plain


def test_a_bring_up_in_a_namespace_runs_and_records_under_it(context, in_process, tmp_path):
    """The ftc/... topics are relative: nodes started in a namespace (``__ns``) talk under
    it, the bag records the resolved names, and the bag reader finds them."""
    from ftc_ros.ros.bags import read_bag
    from ftc_ros.ros.recorder_node import RecorderNode
    from rosbags.highlevel import AnyReader

    ns = dict(namespace='/run_a')
    bag = tmp_path / 'bag'
    recorder = RecorderNode(context=context, parameter_overrides=params(
        bag_path=str(bag), storage='sqlite3', use_sim_time=True), **ns)
    from arterial_ros.planner_node import PlannerNode
    from ftc_ros.ros.agent_node import AgentNode
    from sim_ros.sim_node import SimNode
    planner = PlannerNode(context=context, parameter_overrides=params(
        scenario=SCENARIO, seed=SEED, use_sim_time=True), **ns)
    agent = AgentNode(context=context, parameter_overrides=params(use_sim_time=True), **ns)
    sim = SimNode(context=context, parameter_overrides=params(
        scenario=SCENARIO, seed=SEED, wait_for_subscribers=3), **ns)
    run_to_end(context, [recorder, planner, agent, sim], sim)
    assert sim.inbox.failsafe_cycles == 0 and sim.result.metrics == in_process.metrics
    with AnyReader([bag]) as reader:
        names = {c.topic for c in reader.connections}
    assert '/run_a/ftc/sections/state' in names and '/clock' in names
    assert not any(n.startswith('/ftc/') for n in names)
    assert len([c for c in read_bag(bag).cycles if c.sections]) == len(in_process.section_log)


def children_of(parent: int, marker: bytes = b'') -> list[int]:
    """The pids of ``parent``'s child processes whose command line holds ``marker``."""
    import os
    out = []
    for pid in os.listdir('/proc'):
        try:
            with open(f'/proc/{pid}/stat') as f:
                ppid = int(f.read().rsplit(')', 1)[1].split()[1])
            with open(f'/proc/{pid}/cmdline', 'rb') as f:
                cmd = f.read()
        except (OSError, ValueError, IndexError):
            continue
        if ppid == parent and marker in cmd:
            out.append(int(pid))
    return out


def wait_until_running(logs, ended, timeout_s: float = 120.0) -> None:
    """Wait until bring-up's simulator logs its first cycle: every node it waits for (the
    recorder included) has matched, so what follows is recorded."""
    sim_log, end = logs / 'sim.log', time.monotonic() + timeout_s
    while not sim_log.exists() or ': running\n' not in sim_log.read_text():
        assert time.monotonic() < end and not ended(), 'the run never started'
        time.sleep(0.1)


@pytest.mark.slow
@pytest.mark.parametrize('how', ['SIGTERM', 'SIGKILL'])
def test_bringup_stopped_by_a_signal_leaves_no_node_running_and_a_readable_bag(tmp_path, how):
    """SIGTERM (timeout, CI, systemd) stops the nodes as Ctrl-C does; SIGKILL of bring-up
    itself leaves each node its parent-death SIGINT, so no node outlives it to join a
    later run in the same domain, and the recorder still closes its bag."""
    import signal
    import subprocess
    import sys

    from rosbags.rosbag2 import Reader

    logs, bag = tmp_path / 'logs', tmp_path / 'bag'
    proc = subprocess.Popen([sys.executable, '-m', 'ftc_ros.ros.bringup', '--scenario',
                             SCENARIO, '--seed', str(SEED), '--controller', 'none',
                             '--log-dir', str(logs), '--record', str(bag)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        wait_until_running(logs, lambda: proc.poll() is not None)
        time.sleep(3.0)                                   # some cycles into the run
        nodes = children_of(proc.pid, b'--ros-args')
        assert len(nodes) == 4                # recorder, planner, agent, simulator
        proc.send_signal(getattr(signal, how))
        rc = proc.wait(timeout=60)
        assert rc == (128 + signal.SIGTERM if how == 'SIGTERM' else -signal.SIGKILL)
        end = time.monotonic() + 30
        while any(_alive(pid) for pid in nodes):
            assert time.monotonic() < end, 'a node outlived bring-up'
            time.sleep(0.2)
    finally:
        if proc.poll() is None:
            proc.kill()
    with Reader(bag) as reader:                         # partial, but closed and readable
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert sum(counts.values()) > 0, (counts, (logs / 'recorder.log').read_text()[-2000:])


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie does not)."""
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


@pytest.mark.slow
def test_a_killed_agent_is_respawned_and_the_run_completes(tmp_path):
    """kill -9 of the agent mid-run: bringup restarts it, the simulator waits for it (and
    steps fail-safe if the restart outlasts its command timeout, 10 s of wall time), and
    the run completes: with the same result where it waited, to within 1 % where a
    fail-safe cycle came (its commands set every section's limit, meter and advice, which
    the agent here never sends, so its run need not be the uncontrolled one to the
    vehicle)."""
    import os
    import signal
    from concurrent.futures import ThreadPoolExecutor

    from ftc_ros.ros.bringup import BringupOptions, bring_up

    logs = tmp_path / 'logs'

    def agents():
        return children_of(os.getpid(), b'ftc_ros.ros.agent_node')

    with ThreadPoolExecutor(1) as pool:
        run = pool.submit(bring_up, SCENARIO, SEED, BringupOptions(
            log_dir=logs, timeout_s=600, controller='none'))
        wait_until_running(logs, run.done)
        time.sleep(1.0)                                  # a few cycles into the run
        (pid,) = agents()
        os.kill(pid, signal.SIGKILL)
        out = run.result(timeout=600)
    from sim_ros.runner import run_scenario
    alone = run_scenario(SCENARIO, SEED).metrics
    assert out['respawns'] == {'agent': 1}
    if out['failsafe_cycles'] == 0:     # the simulator waited for the restarted agent
        assert (out['travel_time_min'], out['stops'], out['trips']) == \
            (alone.travel_time_min, alone.stops, alone.vehicles)
    else:
        assert out['trips'] == pytest.approx(alone.vehicles, rel=0.01)
        assert out['travel_time_min'] == pytest.approx(alone.travel_time_min, rel=0.01)
    assert out['return_codes']['sim'] == 0
    assert 'respawn 1 of 3' in (logs / 'agent.log').read_text()


@pytest.mark.slow
def test_a_killed_recorder_leaves_the_run_its_result_and_a_bag_to_recover(tmp_path):
    """kill -9 of the recorder mid-run: the run goes on to its result (it stopped there),
    bringup says so, and recover_bag gets the cycles recorded up to a second before."""
    import os
    import signal
    from concurrent.futures import ThreadPoolExecutor

    from ftc_ros.ros.bag_recovery import recover_bag
    from ftc_ros.ros.bringup import BringupOptions, bring_up

    logs, bag = tmp_path / 'logs', tmp_path / 'bag'
    with ThreadPoolExecutor(1) as pool:
        run = pool.submit(bring_up, SCENARIO, SEED, BringupOptions(
            log_dir=logs, timeout_s=600, controller='none', record=bag))
        wait_until_running(logs, run.done)
        wait_for_flushes(bag, 2, run.done)               # some cycles in the file
        (pid,) = children_of(os.getpid(), b'ftc_ros.ros.recorder_node')
        os.kill(pid, signal.SIGKILL)
        out = run.result(timeout=600)
    assert out['recorder_exited'] == -9 and out['return_codes']['sim'] == 0
    from sim_ros.runner import run_scenario
    alone = run_scenario(SCENARIO, SEED).metrics
    assert (out['travel_time_min'], out['trips']) == (alone.travel_time_min, alone.vehicles)
    r = recover_bag(bag, tmp_path / 'recovered')
    assert r.topics.get('/ftc/layout') == 1 and r.topics.get('/ftc/sections/state', 0) >= 1


def wait_for_flushes(bag, flushes: int, stop, timeout_s: float = 120.0) -> None:
    """Until the recorder's file in ``bag`` has grown ``flushes`` times (it flushes once a
    second, flush_period_s), or ``stop()``."""
    end, sizes = time.monotonic() + timeout_s, set()
    while len(sizes) <= flushes and time.monotonic() < end and not stop():
        sizes |= {f.stat().st_size for f in bag.glob('*.mcap')} - {0}
        time.sleep(0.05)
    assert len(sizes) > flushes, f'the recorder flushed {len(sizes)} times'


def test_a_recorder_that_cannot_start_fails_the_bring_up_at_once(tmp_path):
    # a recorder that dies before it records (its bag cannot be made) is not one that
    # died in the run: the bring-up fails with its error, as before the run goes on
    from ftc_ros.ros.bringup import BringupOptions, bring_up
    (tmp_path / 'afile').write_text('')
    started = time.monotonic()
    with pytest.raises(RuntimeError, match=r"node recorder exited with \d+: .*bag_path"):
        bring_up(SCENARIO, SEED, BringupOptions(log_dir=tmp_path / 'logs', timeout_s=300,
                                                controller='none',
                                                record=tmp_path / 'afile' / 'bag'))
    assert time.monotonic() - started < 60      # not the simulator's startup timeout


def test_the_recorder_runs_on_sim_time_unless_told_otherwise(context, tmp_path):
    # without the params file its stamps were wall time, where the bag's are sim time
    from ftc_ros.ros.recorder_node import RecorderNode
    plain = RecorderNode(context=context, parameter_overrides=params(
        bag_path=str(tmp_path / 'a')))
    wall = RecorderNode(context=context, parameter_overrides=params(
        bag_path=str(tmp_path / 'b'), use_sim_time=False))
    assert plain.get_parameter('use_sim_time').value is True
    assert wall.get_parameter('use_sim_time').value is False
    for n in (plain, wall):
        n.destroy_node()


def test_a_run_in_which_no_trip_finishes_publishes_and_records_its_metrics_as_no_value(
        context, tmp_path):
    # 5 minutes with a 2-minute warm-up on the example corridor: no mainline trip of the
    # window has left when the run ends, so T_t, stops and E have no value (NaN in process)
    import json
    import math
    from ftc_contracts.config import config_path
    from ftc_ros.ros.bags import read_bag
    from ftc_ros.ros.recorder_node import RecorderNode
    from sim_ros.sim_node import SimNode
    example = config_path('examples') / 'own_corridor'
    for name in ('networks.yaml', 'demand.yaml'):
        shutil.copy(example / name, tmp_path / name)
    text = (example / 'scenarios.yaml').read_text()
    assert text.count('duration_s: 600\n    warmup_s: 120') == 1
    (tmp_path / 'scenarios.yaml').write_text(
        text.replace('duration_s: 600\n    warmup_s: 120', 'duration_s: 300\n    warmup_s: 120'))
    bag, result = tmp_path / 'bag', tmp_path / 'result.json'
    recorder = RecorderNode(context=context, parameter_overrides=params(
        bag_path=str(bag), use_sim_time=True))
    sim = SimNode(context=context, parameter_overrides=params(
        scenario='quick', seed=1, scenarios_file=str(tmp_path / 'scenarios.yaml'),
        command_timeout_s=0.05, startup_timeout_s=2.0, result_file=str(result)))
    run_to_end(context, [recorder, sim], sim)
    m = sim.result.metrics
    assert m.vehicles == 0 and math.isnan(m.travel_time_min) and math.isnan(m.stops)
    written = json.loads(result.read_text())      # standard JSON: null, not NaN
    assert (written['travel_time_min'], written['stops'], written['trips']) == (None, None, 0)
    assert written['arterial_queue_m'] == pytest.approx(m.arterial_queue_m)
    recorded = read_bag(bag).metrics
    assert math.isnan(recorded['travel_time_min']) and math.isnan(recorded['co2_g_veh_km'])
    assert recorded['trips'] == 0 and recorded['onramp_queue_m'] == m.onramp_queue_m
