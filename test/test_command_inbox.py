"""The simulator's receiving rules (sim_ros.command_inbox), without ROS or SUMO: what a
cycle applies of the commands and plans that came for it, in which order."""
import logging

import pytest

from ftc_contracts.ros import codec
from ftc_contracts.ros import interfaces as itf
from sim_ros.command_inbox import CommandInbox, health

#: two sections of 1.6 km, 5 lanes; section 1 has an on-ramp and intersection 1 beside it
LAYOUT = [dict(section=1.0, length_m=1600.0, lanes=5.0, has_onramp=1.0, has_offramp=1.0,
               intersection=1.0),
          dict(section=2.0, length_m=1600.0, lanes=5.0, has_onramp=0.0, has_offramp=0.0,
               intersection=0.0)]


class Clock:
    """The simulation time the inbox reads, s."""
    now_s = 600.0


def inbox(lockstep=True, min_green_s=4.0):
    clock = Clock()

    def check_plan(index, cycle_s, greens):
        if index != 1:
            raise ValueError(f'intersection {index}: the network has intersections 1..1')
        if min(g for g in greens if g > 0) < min_green_s:
            raise ValueError(f'a green below the minimum {min_green_s:g} s')
    box = CommandInbox(codec.sections_from_rows(LAYOUT), 100.0, lambda: clock.now_s,
                       check_plan, lockstep=lockstep, logger=logging.getLogger('test'))
    return box, clock


def sections_msg(t, limits=(90.0, 90.0), red=(2.0, 0.0)):
    return itf.SECTION_COMMANDS.layout.to_msg([
        dict(section=float(i), time_s=t, speed_limit_kmh=v, ramp_red_s=r, lc_advice=0.0)
        for i, (v, r) in enumerate(zip(limits, red), 1)])


def corridor_msg(t, upstream=100.0):
    return itf.CORRIDOR_COMMANDS.layout.to_msg([dict(
        time_s=t, upstream_speed_limit_kmh=upstream, upstream_zone_length_m=0.0,
        incident_lc_advice=0.0)])


def plan_msg(t, planned_at, greens=(20.0, 30.0, 20.0, 30.0, 0.0), intersection=1.0):
    row = dict.fromkeys(itf.SIGNAL_PLAN.layout.fields, 0.0)
    row.update(intersection=intersection, time_s=t, planned_at_s=planned_at,
               cycle_s=sum(greens) + 20.0, dominant_phase=2.0,
               **{f'green_{j}_s': g for j, g in enumerate(greens, 1)})
    return itf.SIGNAL_PLAN.layout.to_msg([row])


def test_a_cycle_applies_both_halves_and_takes_them_as_in_force():
    box, clock = inbox()
    assert not box.has_commands()
    box.on_sections(sections_msg(clock.now_s))
    assert not box.has_commands()                       # the corridor half is missing
    box.on_corridor(corridor_msg(clock.now_s, upstream=90.0))
    assert box.has_commands()
    checked = box.take_commands(failsafe=False)
    assert [box.applied[i].speed_limit_kmh for i in (1, 2)] == [90.0, 90.0]
    assert box.applied[1].ramp_red_s == 2.0 and box.upstream_kmh == 90.0
    assert checked.applied == box.applied
    assert not box.has_commands()                       # taken: the next cycle starts empty
    assert box.faults() == (0, 0, 0, 0) and box.status() == (False, 'running', box.status()[2])


def test_a_limit_beyond_the_step_is_cut_and_counted():
    box, clock = inbox()
    box.on_sections(sections_msg(clock.now_s, limits=(60.0, 100.0)))
    box.on_corridor(corridor_msg(clock.now_s))
    box.take_commands(failsafe=False)
    assert box.applied[1].speed_limit_kmh == 90.0 and box.rate_limited == 1


def test_a_malformed_or_out_of_range_command_after_a_valid_one_does_not_replace_it():
    box, clock = inbox()
    box.on_sections(sections_msg(clock.now_s))
    broken = sections_msg(clock.now_s)
    broken.data = list(broken.data)[:-1]                 # one value short
    box.on_sections(broken)
    assert box.rejected == 1
    box.on_sections(sections_msg(clock.now_s, limits=(200.0, 90.0)))
    assert box.rejected == 2 and "'speed_limit_kmh'" in box.last_error
    box.on_corridor(corridor_msg(clock.now_s))
    box.on_corridor(corridor_msg(clock.now_s, upstream=20.0))
    assert box.rejected == 3
    box.take_commands(failsafe=False)                   # the valid ones of the cycle apply
    assert box.applied[1].speed_limit_kmh == 90.0 and box.upstream_kmh == 100.0


def test_a_rejected_half_alone_keeps_the_last_valid_commands():
    box, clock = inbox()
    msg = sections_msg(clock.now_s)
    msg.data[2] = float('nan')                          # section 1's limit (to_msg refuses it)
    box.on_sections(msg)
    box.on_corridor(corridor_msg(clock.now_s))
    assert box.has_commands() and box.rejected == 1     # the cycle is answered
    assert box.take_commands(failsafe=False) is None
    assert box.applied[1].speed_limit_kmh == 100.0 and box.failsafe_cycles == 0
    warn, message, counters = box.status()
    assert warn and "'speed_limit_kmh'" in message
    assert dict(counters)['rejected_commands'] == 1
    assert box.status() == (False, f'running (last fault: {message})', counters)


def test_rows_of_several_cycles_in_one_message_are_rejected_naming_the_field():
    box, clock = inbox()
    rows = [dict(section=1.0, time_s=clock.now_s, speed_limit_kmh=90.0, ramp_red_s=0.0,
                 lc_advice=0.0),
            dict(section=2.0, time_s=clock.now_s - 30.0, speed_limit_kmh=90.0,
                 ramp_red_s=0.0, lc_advice=0.0)]
    box.on_sections(itf.SECTION_COMMANDS.layout.to_msg(rows))
    assert box.rejected == 1
    assert "field 'time_s': rows of several cycles" in box.last_error


def test_lockstep_ignores_a_stale_command_and_free_running_takes_it():
    box, clock = inbox(lockstep=True)
    box.on_sections(sections_msg(clock.now_s - 30.0))
    box.on_corridor(corridor_msg(clock.now_s - 30.0))
    assert not box.has_commands() and box.stale == 2 and box.rejected == 0
    free, clock = inbox(lockstep=False)
    free.on_sections(sections_msg(clock.now_s - 30.0))
    free.on_corridor(corridor_msg(clock.now_s - 30.0))
    assert free.has_commands()


def test_the_failsafe_names_the_missing_half_and_releases_the_actuators_step_by_step():
    box, clock = inbox()
    box.on_sections(sections_msg(clock.now_s))
    box.on_corridor(corridor_msg(clock.now_s))
    box.take_commands(failsafe=False)
    clock.now_s += 30.0
    box.on_sections(sections_msg(clock.now_s, limits=(80.0, 80.0)))
    checked = box.take_commands(failsafe=True)          # the corridor half did not come
    assert box.failsafe_cycles == 1
    assert box.last_error == ('no ftc/commands/corridor for t = 630 s (a cycle needs '
                              'both): fail-safe')
    assert checked is not None
    assert [box.applied[i].speed_limit_kmh for i in (1, 2)] == [100.0, 100.0]
    assert box.applied[1].ramp_red_s == 0.0
    assert box.status()[0]                              # WARN for the cycle


@pytest.mark.parametrize('greens, says', [
    ((2.0, 48.0, 20.0, 30.0, 0.0), 'minimum'),
])
def test_a_bad_plan_is_refused_once_and_a_valid_one_of_the_cycle_stays(greens, says):
    box, clock = inbox()
    now = clock.now_s
    box.on_plan(plan_msg(now, 300.0))
    box.on_plan(plan_msg(now, 301.0, greens=greens))    # another publisher's bad plan
    assert box.rejected_plans == 1 and says in box.last_error
    states = box.take_plan()
    assert [st.index for st in states] == [1] and states[0].plan.greens_s[0] == 20.0
    box.on_plan(plan_msg(now, 300.0))                   # the plan in force, re-sent
    assert box.has_plan() and box.take_plan() is None   # answered, not applied again
    box.on_plan(plan_msg(now, 301.0, greens=greens))    # the bad one re-sent: not counted
    assert box.rejected_plans == 1 and box.has_plan() and box.take_plan() is None
    box.on_plan(plan_msg(now, 302.0, intersection=2.0))
    assert box.rejected_plans == 2 and 'intersections 1..1' in box.last_error


def test_a_plan_for_another_time_waits_in_lockstep_and_a_planless_cycle_is_counted():
    box, clock = inbox()
    box.on_plan(plan_msg(clock.now_s - 30.0, 300.0))
    assert not box.has_plan()
    box.no_plan()
    assert box.planless_cycles == 1 and box.faults() == (0, 0, 0, 1)


def test_an_undecodable_plan_is_refused_and_counted():
    box, clock = inbox()
    msg = plan_msg(clock.now_s, 300.0)
    msg.data = list(msg.data)[:-1]
    box.on_plan(msg)
    assert box.rejected_plans == 1 and not box.has_plan()


def test_the_final_status_keeps_the_last_cycle_s_level():
    box, clock = inbox()
    box.status()                                       # a cycle without a fault
    box.take_commands(failsafe=True)                   # the last cycle's fault
    assert box.status()[0]
    assert box.status(final=True)[0]                   # the run's end: still WARN
    assert not box.status()[0]                         # a later cycle would clear it


def test_diagnostics_warn_for_the_cycle_of_a_fault_and_clear_after_one_without():
    assert health((0, 0, 0, 0), (0, 0, 0, 0), '') == (False, 'running')
    assert health((0, 0, 0, 0), (0, 1, 0, 0), 'bad command') == (True, 'bad command')
    assert health((0, 1, 0, 0), (0, 1, 0, 0), 'bad command') == (
        False, 'running (last fault: bad command)')
    assert health((0, 1, 0, 0), (1, 1, 0, 0), 'no command') == (True, 'no command')
