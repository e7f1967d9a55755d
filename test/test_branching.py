"""Branches of a running simulation (sim_ros/branching.py), on the real single section."""
from __future__ import annotations

import pytest

from ftc_contracts.control import NoControl
from sim_ros.branching import BranchError, Branches
from sim_ros.runner import RunHooks, RunSetup, run
from sim_ros.scenario import load_scenarios, realise

AT_S, STOP_S = 240.0, 360.0   # the split and the branch's end, s (smoke: 600 s, warm-up 120)


def _smoke_run(on_cycle) -> None:
    book = load_scenarios()
    run(RunSetup(realise(book.get('smoke'), 3), book, measure=False), NoControl(),
        RunHooks(on_cycle=on_cycle))


def _readings(sections) -> tuple:
    return tuple((r.density_veh_km, r.outflow_veh_h, r.inflow_veh_h, r.travel_times_s) for r in sections)


@pytest.mark.requires_sumo
def test_a_branch_continues_the_run_exactly_and_never_reaches_it():
    plain: dict[float, tuple] = {}
    _smoke_run(lambda sim, sections, _: plain.__setitem__(sim.time_s, _readings(sections)))

    run_seen: dict[float, tuple] = {}
    with Branches() as branches:
        seen: dict[float, tuple] = {}

        def on_cycle(sim, sections, _) -> None:
            seen[sim.time_s] = _readings(sections)
            if branches.in_branch and sim.time_s >= STOP_S - 1e-9:
                branches.finish(dict(seen))
            if abs(sim.time_s - AT_S) < 1e-9:
                if branches.split():
                    return                                  # the same traffic, untouched
                if branches.split():
                    sim.set_speed_limit(1, 40.0)            # this branch slows the section

        _smoke_run(on_cycle)
        run_seen = dict(seen)
    same, slowed = branches.results
    assert len(plain) >= 15 and run_seen == plain         # the branches did not reach the run
    assert same == {t: v for t, v in plain.items() if t <= STOP_S + 1e-9}
    assert max(same) == STOP_S
    before = {t: v for t, v in slowed.items() if t <= AT_S + 1e-9}
    assert before == {t: v for t, v in plain.items() if t <= AT_S + 1e-9}
    assert any(slowed[t] != plain[t] for t in slowed if t > AT_S)


@pytest.mark.requires_sumo
def test_a_branch_that_fails_or_never_finishes_is_an_error_in_the_run():
    def failing(sim, sections, _) -> None:
        if abs(sim.time_s - AT_S) < 1e-9 and branches.split():
            raise ValueError('the branch broke')

    with pytest.raises(BranchError, match='branch 1 failed(.|\n)*ValueError: the branch broke'):
        with Branches() as branches:
            _smoke_run(failing)

    def unfinished(sim, sections, _) -> None:
        if abs(sim.time_s - AT_S) < 1e-9:
            branches.split()                                # the branch runs to the end

    with pytest.raises(BranchError, match='without finish'):
        with Branches() as branches:
            _smoke_run(unfinished)


def test_only_a_branch_finishes_and_only_the_run_splits():
    branches = Branches()
    with pytest.raises(BranchError, match='for a branch'):
        branches.finish(1)
    branches.in_branch = True
    with pytest.raises(BranchError, match='cannot split'):
        branches.split()
