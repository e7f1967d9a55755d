"""Messages held by cycle (ftc_contracts.ros.cycles), as the agent and the planner join
their topics."""
from ftc_contracts.ros.cycles import ByCycle


def test_a_cycle_is_held_until_taken_and_earlier_ones_dropped():
    held = ByCycle()
    held.put(60.0, 'b')
    held.put(30.0, 'a')                     # out of order: both held
    assert held.times() == [30.0, 60.0] and 30.0 in held
    assert held.pop(60.0) == 'b' and held.pop(60.0, 'none') == 'none'
    held.put(90.0, 'c')
    held.drop_before(90.0)
    assert held.times() == [90.0] and len(held) == 1


def test_a_latest_only_topic_keeps_its_last_cycle_and_answers_later_ones_with_it():
    plans = ByCycle()
    plans.put(0.0, 'plan at 0', latest_only=True)
    plans.put(300.0, 'plan at 300', latest_only=True)
    assert plans.times() == [300.0]
    assert plans.latest_at(300.0) == 'plan at 300'
    assert plans.latest_at(330.0) == 'plan at 300'          # the plan in force
    assert plans.latest_at(270.0, ()) == ()                  # none for an earlier cycle
