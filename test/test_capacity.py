"""measure_capacity: the test beds run in real SUMO, and the driver-model overrides."""
import argparse
import dataclasses

import pytest

from sim_ros.capacity import (BEDS, BedOptions, main, markdown, measure, ramp_bed_cycles,
                              vehicle_overrides)
from sim_ros.fundamental_diagram import main as fd_main
from sim_ros.scenario import QueueMemoryConfig, load_scenarios


def test_vehicle_overrides_are_typed_and_a_bad_one_names_itself():
    parser = argparse.ArgumentParser(prog='measure_capacity')
    assert vehicle_overrides(['accel=1.5', 'car_following=IDM'], parser) == \
        {'accel': 1.5, 'car_following': 'IDM'}
    for bad in ('speed=1', 'accel', 'accel=fast', 'tau=nan'):
        with pytest.raises(SystemExit):
            vehicle_overrides([bad], parser)


@pytest.mark.parametrize('option', [('--memory-jam-kmh', '0'), ('--memory-jam-kmh', 'nan'),
                                    ('--memory-hold-s', '-1')])
def test_queue_memory_options_refuse_a_bad_value_before_any_run(option, capsys):
    with pytest.raises(SystemExit) as exc:
        main(['--queue-memory', '1.2', *option])
    assert exc.value.code == 2
    assert '--memory-jam-kmh > 0' in capsys.readouterr().err


def test_a_memory_option_without_the_memory_is_refused(capsys):
    # it was ignored, and the run started without the memory asked of it
    with pytest.raises(SystemExit) as exc:
        main(['--memory-hold-s', '60'])
    assert exc.value.code == 2
    assert '--memory-hold-s: only with --queue-memory, which is not given' in \
        capsys.readouterr().err


def test_a_json_path_that_is_a_folder_is_refused_before_any_run(tmp_path, capsys):
    # the runs went through and the write at the end raised IsADirectoryError
    with pytest.raises(SystemExit) as exc:
        main(['--json', str(tmp_path)])
    assert exc.value.code == 2
    assert f'--json {tmp_path}: is a folder, not a file' in capsys.readouterr().err


@pytest.mark.parametrize('tool, args, says', [
    (main, ['--duration', '-5'], '--duration must be a number of seconds >= 60'),
    (main, ['--duration', 'nan'], '--duration must be a number of seconds >= 60'),
    (main, ['--seeds', '-1'], "--seeds must be in [0, 2**31)"),
    (main, ['--max-veh-h', 'nan'], '--max-veh-h must be a number > 0'),
    (main, ['--onramp-veh-h', '-1'], '--onramp-veh-h must be a number >= 0'),
    (main, ['--vehicle', 'accel=-1'], '--vehicle: vehicle.accel: -1.0 is below the minimum'),
    (main, ['--vehicle', 'sigma=2'], '--vehicle: vehicle.sigma: 2.0 is above the maximum'),
    (fd_main, ['--duration', '-5'], '--duration must be a number of seconds >= 480'),
    # 5 points after the 3 filling minutes: the best 5-min flow needs 8 (it failed after
    # the runs)
    (fd_main, ['--duration', '300'], '--duration must be a number of seconds >= 480'),
    (fd_main, ['--seeds', '2147483648'], "--seeds must be in [0, 2**31)"),
    # argparse took --scenario for an abbreviation of --scenarios-file
    (fd_main, ['--scenario', 'quick'], 'unrecognized arguments: --scenario quick'),
    (main, ['--scenario', 'quick'], 'unrecognized arguments: --scenario quick')])
def test_run_options_no_run_could_use_are_refused_by_name(tool, args, says, capsys):
    # they failed inside the run (an UnboundLocalError, SUMO's vType parser) or never ended
    with pytest.raises(SystemExit) as exc:
        tool(args)
    assert exc.value.code == 2 and says in capsys.readouterr().err


@pytest.mark.parametrize('extra', [['--bed', 'merge'], ['--blockage', 'closed_lane'],
                                   ['--lc-advice'], ['--rubbernecking-kmh', '60']])
def test_a_lane_drop_refuses_what_only_a_blockage_has(extra, capsys):
    with pytest.raises(SystemExit) as exc:
        main(['--bed', 'incident', '--lane-drop', 'zipper', *extra])
    assert exc.value.code == 2
    assert '--lane-drop takes --bed incident only' in capsys.readouterr().err


@pytest.mark.requires_sumo
def test_the_lane_drop_bed_runs_on_its_own_network_with_four_lanes_at_the_site():
    # 8 minutes of the ramp (5,000 veh/h rising to 5,700): the four lanes at the site pass
    # the demand minute by minute, with no blockage, no LC advice and no queue
    result = measure('incident', 1, BedOptions(duration_s=480.0, lane_drop='zipper'))
    assert len(result.flows_veh_h) == 8
    assert min(result.flows_veh_h[3:]) > 4000
    assert result.breakdown_min is None
    with pytest.raises(ValueError, match='replaces the incident'):
        measure('merge', 1, BedOptions(duration_s=60.0, lane_drop='zipper'))


@pytest.mark.requires_sumo
def test_the_merge_bed_lets_its_mainline_in_along_the_entry_edge(single_section_net):
    # The merge bed's demand must reach the merge; the incident bed's enters at the start.
    assert BEDS['merge'].depart_pos == 'free' and BEDS['incident'].depart_pos == 'base'
    settings = load_scenarios().settings
    densest = {}
    for pos in ('base', 'free'):
        cycles = ramp_bed_cycles(settings, 1, 240.0, start_veh_h=11000, max_veh_h=11000,
                                 onramp_veh_h=0.0, incident=False, ramp_veh_h_per_min=0.0,
                                 depart_pos=pos)
        try:
            for sim, reading in cycles:    # the last cycle's backlog and section inflow
                densest[pos] = (sim.pending_vehicles(), reading.inflow_veh_h)
        finally:
            cycles.close()
    # 11,000 veh/h is more than 5 lanes take from the edge's start: a backlog waits unseen
    # there; entering at free places of the 1.2 km edge, more of it gets onto the road.
    (pending_base, inflow_base), (pending_free, inflow_free) = densest['base'], densest['free']
    assert pending_base > 20
    assert pending_free < pending_base / 2
    assert inflow_free > inflow_base


@pytest.mark.slow
@pytest.mark.requires_sumo
def test_short_incident_bed_counts_every_minute_and_applies_a_vehicle_override():
    # The shipped driver model remembers the queue (config/scenarios.yaml vehicle.queue_memory).
    assert load_scenarios().settings.vehicle.queue_memory == QueueMemoryConfig(1.2, 60.0, 30.0)
    shipped = measure('incident', 1, BedOptions(duration_s=900.0))
    slow = measure('incident', 1, BedOptions(duration_s=900.0, vehicle={'accel': 0.8}))
    plain = measure('incident', 1, BedOptions(duration_s=900.0, vehicle={'queue_memory': None}))
    for r in (shipped, slow, plain):
        assert len(r.flows_veh_h) == len(r.speeds_kmh) == 15      # one per minute
        assert r.lanes_downstream == 5 and all(f >= 0 for f in r.flows_veh_h)
        # The ramp starts below the incident's capacity: traffic gets through from the
        # first minutes, and the pre-queue capacity is one of the measured 5-minute means.
        assert 0 < r.pre_queue_capacity_veh_h <= max(r.flows_veh_h)
    # Same seed and demand, other acceleration: the override reaches SUMO.
    assert slow.flows_veh_h != shipped.flows_veh_h
    # Drivers without the memory of the queue (--no-queue-memory) drive another run.
    assert plain.flows_veh_h != shipped.flows_veh_h
    # --queue-memory with the shipped factor and hold gives the shipped run.
    remembering = measure('incident', 1, BedOptions(duration_s=900.0, queue_memory=(1.2, 60.0)))
    assert remembering.flows_veh_h == shipped.flows_veh_h
    table = markdown([shipped], 'measure_capacity --bed incident --seeds 1')
    assert '| incident | 1 |' in table and '(4 lanes)' in table


@pytest.mark.requires_sumo
def test_queue_memory_refuses_a_factor_below_one_or_a_nan():
    cycles = ramp_bed_cycles(load_scenarios().settings, 1, 120.0, start_veh_h=2000,
                             max_veh_h=2000, onramp_veh_h=0, incident=False,
                             ramp_veh_h_per_min=0)
    sim, _ = next(cycles)
    try:
        for bad in ((0.9, 60.0, 30.0), (1.2, -1.0, 30.0), (float('nan'), 60.0, 30.0),
                    (1.2, 60.0, 0.0)):
            with pytest.raises(ValueError, match='queue memory needs'):
                sim.set_queue_memory(*bad)
        sim.set_queue_memory(1.2)
        sim.set_queue_memory(1.0)      # off again
        sim.advance()
    finally:
        cycles.close()


@pytest.mark.slow
@pytest.mark.requires_sumo
def test_queue_memory_gives_the_drivers_their_own_time_gap_back():
    import libsumo
    settings = load_scenarios().settings
    settings = dataclasses.replace(settings, vehicle=dataclasses.replace(
        settings.vehicle, queue_memory=QueueMemoryConfig(1.2, hold_s=0.0)))
    bed = BEDS['incident']
    cycles = ramp_bed_cycles(settings, 1, 1500.0, start_veh_h=bed.start_veh_h,
                             max_veh_h=bed.max_veh_h, onramp_veh_h=bed.onramp_veh_h,
                             incident=bed.incident, ramp_veh_h_per_min=100.0)
    try:
        for _ in range(45):        # 22.5 min: the blocked lane has queued for a while
            next(cycles)
        taus = {v: (libsumo.vehicle.getTau(v), libsumo.vehicle.getSpeed(v) * 3.6)
                for v in libsumo.vehicle.getIDList() if not v.startswith('incident_')}
    finally:
        cycles.close()
    # Never compounded, and given back within a second of leaving the queue (hold 0 s):
    # nobody can be above 60 km/h a second after driving below 30 km/h.
    assert all(abs(t - 1.0) < 1e-9 or abs(t - 1.2) < 1e-9 for t, _ in taus.values())
    assert any(abs(t - 1.2) < 1e-9 for t, _ in taus.values())
    assert all(abs(t - 1.0) < 1e-9 for t, v in taus.values() if v > 60)


def test_a_bed_that_never_broke_down_is_said_so_not_taken_for_the_critical_point(capsys):
    from sim_ros.fundamental_diagram import FdSeries, broke_down
    rising = [1000.0 + 50 * i for i in range(20)]          # the ramp still rising at the end
    dropped = rising[:12] + [1300.0] * 8                   # 1,450 at best, then a queue
    for flows, says in ((rising, False), (dropped, True), (rising[:12] + [1450.0] * 8, False)):
        s = FdSeries('merge', 1, 5, [10.0] * 20, flows, [0.0] * 20, flows)
        assert broke_down(s) is says
    # 8 minutes of a ramp that starts far below capacity: the first minutes of free flow
    assert fd_main(['--seeds', '1', '--duration', '480']) == 1
    captured = capsys.readouterr()
    assert 'merge seed 1: critical density' in captured.out
    assert captured.out.count('NOT MEASURED: no breakdown') == 2
    assert captured.err.startswith('measure_fd: error: the merge bed did not break down on '
                                   'seed(s) 1 ') and 'give a longer --duration' in captured.err
