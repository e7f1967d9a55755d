"""The ROS interface, pure: layouts round-trip, bad messages and commands are named."""
from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from ftc_contracts.control import Commands, SectionCommand
from ftc_contracts.readings import IntersectionReading, SectionReading
from ftc_contracts.ros import codec
from ftc_contracts.ros import interfaces as itf


def as_msg(dims, data, offset=0):
    """A stand-in message with the Float64MultiArray shape (any object with these works)."""
    return SimpleNamespace(layout=SimpleNamespace(
        dim=[SimpleNamespace(label=lb, size=sz, stride=st) for lb, sz, st in dims],
        data_offset=offset), data=list(data))


def reading(index=1, time_s=150.0, times=(40.0, 44.0), limit=90.0):
    return SectionReading(index=index, time_s=time_s, density_veh_km=55.5, inflow_veh_h=6100,
                          outflow_veh_h=5900, onramp_flow_veh_h=700, offramp_flow_veh_h=400,
                          onramp_queue_m=35.0, closed_lanes=0, travel_times_s=times,
                          speed_limit_kmh=limit, length_m=1600.0)


SECTIONS = [codec.SectionInfo(1, 1600.0, 5, True, True, 1),
            codec.SectionInfo(2, 1500.0, 5, False, True, 2)]


def test_every_topic_is_defined_once_with_a_qos_kind():
    names = [t.name for t in itf.TOPICS]
    assert len(names) == len(set(names))
    assert itf.BY_NAME['/clock'].msg_type == 'rosgraph_msgs/msg/Clock'
    assert {t.qos for t in itf.TOPICS} == {itf.STATE, itf.LATCHED, itf.CLOCK_QOS}
    assert itf.SIGNAL_PLAN.qos == itf.LATCHED and itf.SECTION_COMMANDS.qos == itf.STATE
    for t in itf.TOPICS:
        if t.layout is not None:
            assert len(set(t.layout.fields)) == len(t.layout.fields), t.name


def test_table_layout_labels_and_strides():
    dims, data = itf.SECTION_COMMANDS.layout.encode(
        [dict(section=1, time_s=30, speed_limit_kmh=90, ramp_red_s=2, lc_advice=1),
         dict(section=2, time_s=30, speed_limit_kmh=100, ramp_red_s=0, lc_advice=0)])
    assert dims == [('section', 2, 10),
                    ('fields:section,time_s,speed_limit_kmh,ramp_red_s,lc_advice', 5, 5)]
    assert data == [1, 30, 90, 2, 1, 2, 30, 100, 0, 0]
    rows = itf.SECTION_COMMANDS.layout.decode(as_msg(dims, data))
    assert rows[1] == dict(section=2, time_s=30, speed_limit_kmh=100, ramp_red_s=0,
                           lc_advice=0)


def test_decode_rejects_nan_wrong_length_and_wrong_labels_naming_them():
    lay = itf.SECTION_COMMANDS.layout
    dims, data = lay.encode([dict(section=1, time_s=30, speed_limit_kmh=90, ramp_red_s=2,
                                  lc_advice=1)])
    bad = list(data)
    bad[2] = math.nan
    with pytest.raises(itf.InterfaceError, match=r"/x row 0 field 'speed_limit_kmh'"):
        lay.decode(as_msg(dims, bad), '/x')
    with pytest.raises(itf.InterfaceError, match='4 values for 1 row'):
        lay.decode(as_msg(dims, data[:4]), '/x')
    with pytest.raises(itf.InterfaceError, match='field dim label'):
        lay.decode(as_msg([dims[0], ('fields:a,b', 5, 5)], data), '/x')
    with pytest.raises(itf.InterfaceError, match='layout dim'):
        lay.decode(as_msg(dims[1:], data), '/x')
    with pytest.raises(ValueError, match='not finite'):
        lay.encode([dict(section=1, time_s=30, speed_limit_kmh=math.inf, ramp_red_s=2,
                         lc_advice=1)])


def test_section_state_round_trip_keeps_what_the_agent_uses():
    acts = {1: codec.Actuators(90.0, 2.0, True)}
    rows = codec.section_state_rows([reading()], acts)
    dims, data = itf.SECTION_STATE.layout.encode(rows)
    back, back_acts = codec.readings_from_rows(itf.SECTION_STATE.layout.decode(
        as_msg(dims, data)))
    r = back[0]
    assert r.travel_times_s == (42.0,)        # the mean, once
    assert r.net_flow_veh_h == reading().net_flow_veh_h
    assert (r.density_veh_km, r.onramp_queue_m, r.speed_limit_kmh) == (55.5, 35.0, 90.0)
    assert back_acts == acts
    empty, _ = codec.readings_from_rows(codec.section_state_rows([reading(times=())], {}))
    assert empty[0].travel_times_s == ()


def test_intersection_rows_round_trip():
    r = IntersectionReading(3, 60.0, dict(E=400.0, S=120.0, W=380.0, N=90.0),
                            dict(E=12.0, S=3.5, W=20.0, N=0.0))
    assert codec.intersections_from_rows(codec.intersection_rows([r])) == [r]


def test_plan_rows_round_trip_and_checks():
    from arterial_ros.planner import ApproachDemands, SignalPlan
    from ftc_contracts.signals import IntersectionSignalState
    st = IntersectionSignalState(1, SignalPlan(120.0, (20.0, 15.0, 20.0, 30.0, 19.0), 4,
                                               (0.1, 0.1, 0.1, 0.15, 0.05), 0.5),
                                 ApproachDemands(500.0, 200.0, 450.0, 180.0))
    rows = codec.plan_rows(300.0, 300.0, [st])
    t, planned, states = codec.signal_states_from_rows(rows)
    assert (t, planned, states) == (300.0, 300.0, (st,))
    rows[0]['dominant_phase'] = 7
    with pytest.raises(itf.InterfaceError, match="'dominant_phase'"):
        codec.signal_states_from_rows(rows)


def commands(sec1=(90.0, 2.0, 1.0), sec2=(100.0, 0.0, 0.0), up=100.0, inc=0.0):
    rows = [dict(section=i, time_s=30.0, speed_limit_kmh=v, ramp_red_s=r, lc_advice=lc)
            for i, (v, r, lc) in ((1, sec1), (2, sec2))]
    return rows, dict(time_s=30.0, upstream_speed_limit_kmh=up, upstream_zone_length_m=0.0,
                      incident_lc_advice=inc)


def check(rows, corridor, current=None):
    current = current or {1: codec.Actuators(100.0), 2: codec.Actuators(100.0)}
    return codec.check_commands(rows, corridor, SECTIONS, current, 100.0, 100.0)


def test_check_commands_applies_only_what_changes():
    out = check(*commands())
    assert out.commands.sections[1] == SectionCommand(90.0, 2.0, True)
    assert out.commands.sections[2] == SectionCommand(None, None, None)
    assert out.commands.upstream_speed_kmh == 100.0 and out.commands.upstream_length_m is None
    assert out.commands.incident_lc_advice is False
    assert out.applied[1] == codec.Actuators(90.0, 2.0, True) and out.notes == ()


def test_check_commands_enforces_the_vsl_rate_limit():
    out = check(*commands(sec1=(60.0, 0.0, 0.0)))
    assert out.commands.sections[1].speed_limit_kmh == 90.0
    assert 'cut to 90' in out.notes[0]


@pytest.mark.parametrize('kw, match', [
    (dict(sec1=(130.0, 0.0, 0.0)), r"section 1 field 'speed_limit_kmh'.*outside \[60, 100\]"),
    (dict(sec1=(90.0, 7.0, 0.0)), r"section 1 field 'ramp_red_s'"),
    (dict(sec1=(90.0, 0.0, 0.5)), r"section 1 field 'lc_advice'.*not 0 or 1"),
    (dict(sec2=(100.0, 1.0, 0.0)), r'section 2: section has no on-ramp'),
    (dict(up=20.0), r"commands/corridor field 'upstream_speed_limit_kmh'"),
])
def test_check_commands_rejects_out_of_range(kw, match):
    with pytest.raises(itf.InterfaceError, match=match):
        check(*commands(**kw))


def test_check_commands_rejects_wrong_length_and_duplicates():
    rows, corridor = commands()
    with pytest.raises(itf.InterfaceError, match='do not match the layout'):
        check(rows[:1], corridor)
    with pytest.raises(itf.InterfaceError, match='duplicate section 1'):
        check([rows[0], dict(rows[0])], corridor)


def test_failsafe_releases_limits_at_the_rate_limit_and_switches_off():
    current = {1: codec.Actuators(70.0, 3.0, True), 2: codec.Actuators(100.0)}
    out = codec.failsafe_commands(SECTIONS, current, 100.0, 80.0)
    assert out.applied[1] == codec.Actuators(80.0, 0.0, False)
    assert out.commands.sections[1] == SectionCommand(80.0, 0.0, False)
    assert out.upstream_kmh == 90.0 and out.incident_lc_advice is False


def test_command_rows_fill_unchanged_fields_from_the_settings_in_force():
    current = {1: codec.Actuators(80.0, 1.5, True), 2: codec.Actuators(90.0)}
    rows, corridor = codec.command_rows(
        60.0, Commands(sections={1: SectionCommand(speed_limit_kmh=70.0)}), SECTIONS,
        current, 100.0, 100.0)
    assert rows[0] == dict(section=1, time_s=60.0, speed_limit_kmh=70.0, ramp_red_s=1.5,
                           lc_advice=1.0)
    assert rows[1] == dict(section=2, time_s=60.0, speed_limit_kmh=90.0, ramp_red_s=0.0,
                           lc_advice=0.0)
    assert corridor == dict(time_s=60.0, upstream_speed_limit_kmh=100.0,
                            upstream_zone_length_m=0.0, incident_lc_advice=0.0)
    # what the agent sends, the simulator accepts and leaves unchanged
    out = codec.check_commands(rows, corridor, SECTIONS, current, 100.0, 100.0)
    assert out.commands.sections[2] == SectionCommand(None, None, None)


def test_interfaces_doc_holds_the_current_topic_table():
    from pathlib import Path
    doc = (Path(__file__).resolve().parent.parent / 'docs' / 'INTERFACES.md').read_text()
    assert itf.markdown_table() in doc, 'regenerate with python -m ftc_contracts.ros.interfaces'
    assert itf.nodes_markdown_table() in doc, \
        'regenerate with python -m ftc_contracts.ros.interfaces'


def test_missing_plans_in_a_bag_are_filled_with_the_plan_in_force():
    from ftc_ros.ros.bags import Cycle, fill_missing_plans
    a, b = ('plan A',), ('plan B',)
    cycles = [Cycle(30.0, sections=[1], signals=a, planned_at_s=0.0),
              Cycle(60.0, sections=[1]),                       # lost; A still in force
              Cycle(90.0, sections=[1], signals=a, planned_at_s=0.0),
              Cycle(120.0, sections=[1]),                      # lost; B made at 120
              Cycle(150.0, sections=[1], signals=b, planned_at_s=120.0),
              Cycle(180.0, sections=[1])]                      # lost, last: B
    assert fill_missing_plans(cycles) == 3
    assert [c.signals for c in cycles] == [a, a, a, b, b, b]
    assert cycles[3].planned_at_s == 120.0


def test_each_nodes_wait_counts_the_nodes_that_subscribe_to_what_it_waits_for():
    # bringup's counts, once hard-coded beside the table: the state's listeners are the
    # agent, the planner and the recorder; the commands' the simulator and the recorder;
    # the plans' the simulator, the agent and the recorder
    everything = ['sim', 'agent', 'signal_planner', 'recorder']
    assert {n: itf.listeners(n, everything) for n in itf.WAITS_FOR} == \
        {'sim': 3, 'agent': 2, 'signal_planner': 3}
    assert {n: itf.listeners(n, ['sim', 'agent']) for n in ('sim', 'agent')} == \
        {'sim': 1, 'agent': 1}


def test_a_runs_metrics_line_as_the_nodes_and_bringup_print_it():
    from ftc_contracts.ros import codec
    m = dict(travel_time_min=10.214, stops=0.123, co2_g_veh_km=182.34, onramp_queue_m=1.04,
             arterial_queue_m=20.6, trips=491.0, failsafe_cycles=2.0, rejected_commands=0.0)
    assert codec.metrics_line(m) == ('T_t 10.21 min, stops 0.12, E 182.3 g/veh/km, w_o 1.0 m, '
                                     'w_a 20.6 m, N_v 491; 2 fail-safe cycles, 0 rejected '
                                     'commands')
    # a metric with no value (no trip counted) reads nan, not -1
    row = dict(m, travel_time_min=codec.NO_VALUE)
    assert codec.metrics_line(codec.metrics_from_row(row)).startswith('T_t nan min')
