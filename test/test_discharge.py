"""Queue discharge at a green (arterial_ros.calibration.discharge) and the seam's stop-line
loops: the HCM arithmetic against hand values, the loop file, and a real SUMO run."""
from __future__ import annotations

import numpy as np
import pytest

from arterial_ros.calibration.design import NETWORK
from arterial_ros.calibration.discharge import (DischargeInputError, DischargeRun, Green,
                                                discharge_measure, main, measure_discharge,
                                                phase_greens)
from sim_ros.network import load_network
from sim_ros.scenario import load_scenarios
from sim_ros.sumo_seam import Simulation, labelled_signal_phases, read_stop_line_crossings


def _saturated_lane(start_s: float, end_s: float) -> list[float]:
    """Crossings of a queue that never clears: headways 2.0, 2.5, 2.2, 2.1, then 1.8 s,
    and one vehicle in the yellow."""
    t = [start_s + 2.0, start_s + 4.5, start_s + 6.7, start_s + 8.8]
    while t[-1] + 1.8 < end_s:
        t.append(t[-1] + 1.8)
    return t + [end_s + 0.4]


def test_discharge_measure_against_hand_values():
    green = Green(100.0, 130.0, 133.0)
    lanes = {'saturated': _saturated_lane(100.0, 130.0),
             'ran out': [101.0, 103.0, 105.0]}      # its queue cleared 25 s before the end
    m = discharge_measure(lanes, [green])
    assert (m.lane_greens, m.lane_greens_skipped) == (1, 1)
    assert m.headways_s[:5] == pytest.approx((2.0, 2.5, 2.2, 2.1, 1.8))
    assert m.saturation_headway_s == pytest.approx(1.8)
    assert m.saturation_flow_veh_h == pytest.approx(2000.0)
    assert m.startup_lost_s == pytest.approx(0.2 + 0.7 + 0.4 + 0.3)
    assert m.yellow_used_s == pytest.approx(1.8)        # one vehicle x h_s
    assert m.clearance_lost_s == pytest.approx(1.2)
    assert m.effective_green_extra_s == pytest.approx(1.8 - 1.6)


def test_discharge_measure_refuses_what_it_cannot_measure():
    with pytest.raises(DischargeInputError, match='no green'):
        discharge_measure({'a': [1.0]}, [])
    with pytest.raises(DischargeInputError, match='saturated to its end'):
        discharge_measure({'a': [101.0, 103.0]}, [Green(100.0, 130.0, 133.0)])
    with pytest.raises(DischargeInputError, match='only 3 vehicles'):
        discharge_measure({'a': [102.0, 104.0, 108.0]}, [Green(100.0, 110.0, 113.0)])


def test_phase_greens_of_a_repeating_plan():
    phases = [(10, 'a', 1), (3, 'y', 0), (20, 'b', 2), (3, 'y', 0), (12, 'c', 3), (3, 'y', 0),
              (30, 'd', 4), (3, 'y', 0), (8, 'e', 5), (3, 'y', 0), (1, 'r', 0)]  # 96 s cycle
    assert phase_greens(phases, 4, 100.0, 300.0) == [Green(147.0, 177.0, 180.0),
                                                     Green(243.0, 273.0, 276.0)]
    with pytest.raises(DischargeInputError, match='no phase 6'):
        phase_greens(phases, 6, 0.0, 100.0)


def test_stop_line_log_is_read_by_rear_bumper_and_bad_files_are_named(tmp_path):
    log = tmp_path / 'sl.xml'
    log.write_text(
        '<instantE1>\n'
        '  <instantOut id="sl1W_1" time="10.2" state="enter" vehID="a"/>\n'
        '  <instantOut id="sl1W_1" time="10.5" state="stay" vehID="a"/>\n'
        '  <instantOut id="sl1W_1" time="11.9" state="leave" vehID="a"/>\n'
        '  <instantOut id="sl1E_2" time="14.0" state="leave" vehID="c"/>\n'
        '  <instantOut id="sl1W_1" time="13.6" state="leave" vehID="b"/>\n'
        '</instantE1>\n')
    assert read_stop_line_crossings(log) == {(1, 'W', 1): [11.9, 13.6], (1, 'E', 2): [14.0]}
    bad = tmp_path / 'bad.xml'
    bad.write_text('<instantE1><instantOut')
    with pytest.raises(ValueError, match='bad.xml: not a stop-line log'):
        read_stop_line_crossings(bad)
    other = tmp_path / 'other.xml'
    other.write_text('<instantE1><instantOut id="in1_0" time="1" state="leave"/></instantE1>')
    with pytest.raises(ValueError, match="detector 'in1_0' is not a stop-line loop"):
        read_stop_line_crossings(other)


def test_startup_delay_enters_the_vtype_only_when_set():
    import dataclasses
    vehicle = load_scenarios().settings.vehicle
    assert vehicle.startup_delay_s is None
    assert 'startupDelay' not in vehicle.vtype_xml()
    assert 'startupDelay="1.0"' in dataclasses.replace(vehicle, startup_delay_s=1.0).vtype_xml()


@pytest.mark.requires_sumo
def test_stop_line_loops_only_when_asked(tmp_path):
    net = load_network(NETWORK)
    settings = load_scenarios().settings
    routes = tmp_path / 'empty.rou.xml'
    routes.write_text('<routes/>\n')
    plain = Simulation(net, settings, routes, seed=1, run_dir=tmp_path, track='none')
    assert 'instantInductionLoop' not in plain.additional_files[0].read_text()
    (tmp_path / 'b').mkdir()
    logged = Simulation(net, settings, routes, seed=1, run_dir=tmp_path / 'b', track='none',
                        stop_line_log=tmp_path / 'sl.xml')
    text = logged.additional_files[0].read_text()
    assert text.count('<instantInductionLoop') == 16   # 4 approaches x 4 lanes
    assert text.replace('\n', '').count('sl1W_3') == 1


@pytest.mark.requires_sumo
def test_discharge_measured_in_sumo():
    run = DischargeRun(duration_s=600.0, warmup_s=200.0, seed=2)
    m = measure_discharge(run)
    s = load_scenarios().settings
    greens = phase_greens(labelled_signal_phases(
        load_network(NETWORK).layout.intersections[0].links, run.greens_s(), s.yellow_s,
        s.all_red_s), 4, 200.0, 600.0)
    # every green of the window on the 4 through lanes (2 west, 2 east) was saturated
    assert m.lane_greens + m.lane_greens_skipped == 4 * len(greens)
    assert m.lane_greens >= 3 * len(greens)
    # a queued driver's headway: near 2 s, the first ones longer (they start from a stop)
    assert 1.5 < m.saturation_headway_s < 2.3
    assert np.all(np.asarray(m.headways_s) > 0.5)
    assert m.startup_lost_s > 0.0
    assert 0.0 < m.yellow_used_s <= m.yellow_s


def test_cli_names_a_bad_option(capsys):
    assert main(['--through-green', '0']) == 2
    assert 'greens and demand must be positive' in capsys.readouterr().err
    for argv, says in ((['--seeds', '-1'], "--seeds must be in [0, 2**31) (SUMO's seeds)"),
                       (['--scenario', 'x'], 'unrecognized arguments: --scenario x')):
        with pytest.raises(SystemExit) as exc:   # not taken for --scenarios-file
            main(argv)
        assert exc.value.code == 2 and says in capsys.readouterr().err


@pytest.mark.parametrize('option', [['--duration', 'inf'], ['--demand', 'nan']])
def test_an_infinite_or_nan_option_is_refused_before_sumo(option, capsys):
    # --duration inf raised an OverflowError; --demand nan started SUMO for nothing
    assert main(option) == 2
    assert 'must be finite numbers' in capsys.readouterr().err


def test_a_json_file_that_is_not_json_is_kept_and_named_before_any_run(tmp_path, capsys):
    notes = tmp_path / 'notes.json'
    notes.write_text('my notes, not JSON')
    assert main(['--json', str(notes)]) == 2
    assert f'--json {notes}: exists and is not a JSON file' in capsys.readouterr().err
    assert notes.read_text() == 'my notes, not JSON'


def test_cycle_lost_time_and_webster():
    from arterial_ros.calibration.discharge import (DischargeMeasure, cycle_lost_time_s,
                                                    webster_cycle_s)
    m = DischargeMeasure(lane_greens=1, lane_greens_skipped=0, headways_s=(2.0,) * 5,
                         saturation_headway_s=1.8, saturation_flow_veh_h=2000.0,
                         startup_lost_s=1.5, yellow_used_s=1.6, yellow_s=3.0)
    assert cycle_lost_time_s(m, all_red_s=1.0) == pytest.approx(5 * (1.5 + 1.4) + 1.0)
    assert webster_cycle_s(16.0, 0.5) == pytest.approx((1.5 * 16 + 5) / 0.5)
    with pytest.raises(DischargeInputError, match='Y must lie'):
        webster_cycle_s(16.0, 1.0)
