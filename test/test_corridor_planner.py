"""The corridor signal planner: counts -> entrance demands -> plans, and its use in a run."""
import pytest

from arterial_ros.corridor_planner import (CorridorSignalPlanner, EntranceDemands,
                                           entrance_demands_from_counts)
from arterial_ros.planner import plan_corridor

RATIOS = {'E': {'l': 0.2, 't': 0.6, 'r': 0.2}, 'S': {'l': 0.1, 't': 0.8, 'r': 0.1},
          'W': {'l': 0.25, 't': 0.5, 'r': 0.25}, 'N': {'l': 0.1, 't': 0.8, 'r': 0.1}}


def test_entrance_demands_take_the_offramp_traffic_out_of_the_westbound_count():
    counts = [{'E': 400, 'S': 600, 'W': 700, 'N': 550},
              {'E': 300, 'S': 650, 'W': 350, 'N': 500}]
    d = entrance_demands_from_counts(counts, offramp_flow_veh_h=[400, 0],
                                     offramp_west_share=[0.75, 0])
    # 700 - 400 * 0.75 = 400 at k = 1; no off-ramp at k = 2
    assert d.west_veh_h == (400, 350)
    assert d.east_veh_h == (400, 300)
    assert d.north_end_veh_h == 600   # southbound count at k = 1
    assert d.south_end_veh_h == 500   # northbound count at k = K
    # never negative
    d = entrance_demands_from_counts([{'E': 0, 'S': 0, 'W': 100, 'N': 0}], [400], [1.0])
    assert d.west_veh_h == (0.0,)


def test_planner_plans_from_the_period_mean_and_matches_plan_corridor():
    hist = EntranceDemands((400, 300), (300, 350), 600, 500)
    p = CorridorSignalPlanner([RATIOS, RATIOS], [300, 0], [0.75, 0], hist)
    expected = plan_corridor(demand_e_veh_h=(400, 300), demand_w_veh_h=(300, 350),
                             demand_s_north_end_veh_h=600, demand_n_south_end_veh_h=500,
                             turning_ratios=[RATIOS, RATIOS], offramp_mean_veh_h=[300, 0])
    assert [s.plan for s in p.state] == list(expected)
    # estimated W demand of k = 1 adds s-bar: 300 + 300
    assert p.state[0].estimated['W'] == pytest.approx(600)
    # no counts yet: replanning keeps the plans
    assert p.replan() == p.state
    # two cycles of counts: the mean is used (E at k=1: (200 + 600) / 2 = 400 -> unchanged)
    p.observe([{'E': 200, 'S': 800, 'W': 500, 'N': 500},
               {'E': 300, 'S': 650, 'W': 350, 'N': 500}], [400, 0])
    p.observe([{'E': 600, 'S': 800, 'W': 500, 'N': 500},
               {'E': 300, 'S': 650, 'W': 350, 'N': 500}], [400, 0])
    state = p.replan()
    assert state[0].estimated['E'] == pytest.approx(400)
    assert state[0].estimated['S'] == pytest.approx(800)
    # W: 500 - 400 * 0.75 = 200 input, plus s-bar 300
    assert state[0].estimated['W'] == pytest.approx(500)
    for s in state:
        assert sum(s.plan.greens_s) == pytest.approx(s.plan.cycle_s - 16.0)
        assert 1 <= s.plan.dominant_phase <= 5


@pytest.mark.requires_sumo
def test_the_program_sumo_runs_is_the_planned_one(single_section_net):
    """A run with the planner: at the end, SUMO runs exactly the planner's last plan (set at
    300 s, it starts when the running plan's cycle, at most 180 s, has ended)."""
    import dataclasses

    from sim_ros.runner import RunHooks, RunSetup, run
    from sim_ros.scenario import load_scenarios, realise
    from sim_ros.sumo_seam import signal_phases

    book = load_scenarios()
    assert book.settings.signal_control == 'planner'
    seen = {}

    def on_cycle(sim, sections, inters):
        seen['program'] = sim.signal_program(1)
        seen['links'] = sim.layout.intersections[0].links

    plan = realise(dataclasses.replace(book.get('smoke'), duration_s=510, warmup_s=0), 1)
    result = run(RunSetup(plan, book, net=single_section_net), _NoControl(),
                 RunHooks(on_cycle=on_cycle))
    # replanned at t = 0 and t = 300 s
    assert [t for t, _ in result.signal_log] == [0.0, 300.0]
    last = result.signal_log[-1][1][0].plan
    s = book.settings
    assert seen['program'] == signal_phases(seen['links'], list(last.greens_s), s.yellow_s,
                                            s.all_red_s)
    assert sum(d for d, _ in seen['program']) == pytest.approx(last.cycle_s)


class _NoControl:
    name = 'none'

    def reset(self, layout):
        pass

    def act(self, time_s, sections, intersections, signals):
        from ftc_contracts.control import Commands
        assert len(signals) == 1 and 1 <= signals[0].plan.dominant_phase <= 5
        return Commands()


@pytest.mark.parametrize('rule, factor, ys, cycles', [
    ('per_lane', 1.0, (0.53, 0.64), (120, 160)), ('paper', 1.0, (0.51, 0.58), (120, 140)),
    ('per_lane', 1.4, (0.74, 0.90), (180, 180))])
def test_the_corridors_first_plans_are_those_docs_corridor_states(corridor_net, rule, factor,
                                                                   ys, cycles):
    # docs/CORRIDOR.md, "Signals": the plans from the table's mean demands, with the paper's
    # cycle model, at the moderate and the high level
    from arterial_ros.cycle_models import cycle_model_by_name
    from arterial_ros.planner import PlannerConfig
    from sim_ros.demand import load_demand_table
    from sim_ros.signal_control import build_planner
    config = PlannerConfig(cycle_model=cycle_model_by_name('paper'), left_phase=rule)
    plans = [s.plan for s in build_planner(corridor_net.spec, load_demand_table(), factor,
                                           config).state]
    assert len(plans) == 7
    assert (round(min(p.y_total for p in plans), 2), round(max(p.y_total for p in plans), 2)) \
        == ys
    assert (min(p.cycle_s for p in plans), max(p.cycle_s for p in plans)) == cycles


def test_the_westbound_estimate_may_add_only_the_west_turning_off_ramp_share(corridor_net):
    # the paper's d~W = d^W + s-bar adds the whole off-ramp mean; 25-32 % of it turns east
    # at the corridor's terminals (docs/SIGNALS.md): simulation.offramp_estimate west_share
    from arterial_ros.cycle_models import cycle_model_by_name
    from arterial_ros.planner import PlannerConfig
    from sim_ros.demand import load_demand_table
    from sim_ros.signal_control import build_planner
    config = PlannerConfig(cycle_model=cycle_model_by_name('paper'))
    table = load_demand_table()
    whole, west = ([s.estimated.westbound_veh_h for s in build_planner(
        corridor_net.spec, table, 1.0, config, offramp_west_only=only).state]
        for only in (False, True))
    excess = [w - v for w, v in zip(whole, west)]
    off = table.terminals[1]['offramp']
    sbar = table.offramp_mean_veh_h[0]
    assert excess[0] == pytest.approx(sbar * off['east'][0] / (off['west'][0] + off['east'][0]))
    assert all(100 <= e <= 140 for e in excess[:6]) and excess[6] == 0.0   # no off-ramp at 7
