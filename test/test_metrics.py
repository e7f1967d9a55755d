"""The paper's performance criteria on hand-built records, with hand-computed values."""
import math

import pytest

from ftc_contracts.readings import IntersectionReading, SectionReading
from sim_ros.metrics import (Cohort, RunMetrics, arterial_queue_m, cohort_totals, density_series,
                             format_table, onramp_queue_m, queue_series, run_metrics,
                             trip_metrics, window_queues)
from sim_ros.sumo_seam import Passage, Trip

INF = math.inf


def section(index, time_s, *, density=0.0, queue=0.0, q_in=0.0, q_out=0.0, r=0.0, s=0.0):
    return SectionReading(index=index, time_s=time_s, density_veh_km=density,
                          inflow_veh_h=q_in, outflow_veh_h=q_out, onramp_flow_veh_h=r,
                          offramp_flow_veh_h=s, onramp_queue_m=queue, closed_lanes=0,
                          travel_times_s=(), speed_limit_kmh=100.0, length_m=1600.0)


def inter(index, time_s, e, s, w, n):
    return IntersectionReading(index, time_s, {d: 0.0 for d in 'ESWN'},
                               {'E': e, 'S': s, 'W': w, 'N': n})


TRIPS = [
    # counted: 120 s and 180 s from the end of the insertion stretch (reached 40 s and 10 s
    # after insertion: SUMO put the second one further along it), 1 + 0 stops, 500 g +
    # 700 g over 2 km + 3 km
    Trip('mainline.1', depart_s=100.0, arrive_s=260.0, stops=1, co2_mg=500_000,
         distance_m=2000, enter_s=140.0, scheduled_s=100.0, queue_stops=2),
    # inserted 20 s late: the wait does not count in T_t (it counts in TTS)
    Trip('mainline.2', depart_s=150.0, arrive_s=340.0, stops=0, co2_mg=700_000,
         distance_m=3000, enter_s=160.0, scheduled_s=130.0, queue_stops=1),
    # scheduled before the window: excluded
    Trip('mainline.0', depart_s=100.5, arrive_s=150.0, stops=9, co2_mg=9e9, distance_m=1,
         enter_s=120.0, scheduled_s=99.5),
    # not arrived: excluded
    Trip('mainline.3', depart_s=200.0, stops=5, co2_mg=9e9, distance_m=10, enter_s=230.0,
         scheduled_s=200.0),
    # arrived without passing the end of the stretch (cannot happen in SUMO): excluded
    Trip('mainline.4', depart_s=200.0, arrive_s=300.0, co2_mg=9e9, distance_m=10,
         scheduled_s=200.0),
]


def test_trip_metrics_by_hand():
    tt, stops, co2, n, queue_stops = trip_metrics(TRIPS, (100.0, INF))
    assert n == 2
    assert tt == pytest.approx((120 + 180) / 2 / 60)      # 2.5 min
    assert stops == pytest.approx(0.5)
    assert queue_stops == pytest.approx(1.5)
    assert co2 == pytest.approx((500 + 700) / 5.0)        # 240 g/veh/km


def test_trip_metrics_window_boundaries_and_empty():
    assert trip_metrics(TRIPS, (0.0, INF))[3] == 3
    assert trip_metrics(TRIPS, (130.0, INF))[3] == 1     # scheduled == window start counts
    assert trip_metrics(TRIPS, (0.0, 130.0))[3] == 2     # == window end does not
    tt, stops, co2, n, _ = trip_metrics(TRIPS, (1000.0, INF))
    assert n == 0 and math.isnan(tt) and math.isnan(stops) and math.isnan(co2)
    zero_km = [Trip('mainline.9', 0.0, 60.0, co2_mg=1.0, distance_m=0.0, enter_s=0.0,
                    scheduled_s=0.0)]
    assert math.isnan(trip_metrics(zero_km, (0.0, INF))[2])


def test_cohort_totals_by_hand():
    passages = [
        # finished: 300 s spent (60 s of it waiting to enter), 200 s at the limits
        Passage('mainline.1', 'mainline', scheduled_s=100.0, depart_s=160.0, free_s=200.0,
                arrive_s=400.0),
        # still in the network when the run ends at 1000 s: 700 s so far, 250 s of delay
        Passage('onramp_3.1', 'onramp', scheduled_s=300.0, depart_s=300.0, free_s=100.0,
                loss_s=250.0),
        Passage('arterial_7.1', 'arterial', scheduled_s=500.0, depart_s=510.0, free_s=40.0,
                arrive_s=600.0, teleports=1),
        # outside the window [100, 800): not counted
        Passage('arterial_7.0', 'arterial', scheduled_s=50.0, depart_s=50.0, free_s=40.0,
                arrive_s=90.0),
        Passage('arterial_7.9', 'arterial', scheduled_s=800.0, depart_s=800.0, free_s=40.0,
                arrive_s=900.0),
    ]
    nan = math.nan
    waiting = [   # still waiting to be inserted at 1000 s: its whole wait is time and delay
        Passage('mainline.7', 'mainline', scheduled_s=700.0, depart_s=nan, free_s=nan,
                loss_s=300.0),
        Passage('mainline.8', 'mainline', scheduled_s=850.0, depart_s=nan, free_s=nan,
                loss_s=150.0)]                  # scheduled after the window: not counted
    c = cohort_totals(Cohort((100.0, 800.0), passages, end_s=1000.0, waiting=waiting,
                             teleports=3))
    assert c['tts_veh_h'] == pytest.approx((300 + 700 + 100 + 300) / 3600)
    assert c['delay_veh_h'] == pytest.approx((100 + 250 + 60 + 300) / 3600)
    assert c['tts_by_class_veh_h'] == pytest.approx(
        {'mainline': (300 + 300) / 3600, 'entry_offramp': 0.0, 'onramp': 700 / 3600,
         'arterial': 100 / 3600})
    assert c['delay_by_class_veh_h']['onramp'] == pytest.approx(250 / 3600)
    assert c['completed'] == 2
    assert c['unfinished'] == 1 + 1          # in the network, and waiting to be inserted
    assert c['teleports'] == 3


def test_onramp_queue_by_hand():
    readings = [
        [section(1, 30, queue=10), section(2, 30, queue=999), section(3, 30, queue=100)],
        [section(1, 60, queue=20), section(2, 60, queue=999), section(3, 60, queue=50)],
        [section(1, 90, queue=40), section(2, 90, queue=999), section(3, 90, queue=70)],
    ]
    # warm-up 30 s: the reading at t = 30 covers the warm-up and is left out;
    # ramp 1: (20 + 40) / 2 = 30, ramp 3: (50 + 70) / 2 = 60; section 2 has no on-ramp
    assert onramp_queue_m(readings, 30.0, {1, 3}) == pytest.approx(45.0)
    assert onramp_queue_m(readings, 0.0, {1}) == pytest.approx(70 / 3)
    assert onramp_queue_m(readings, 30.0, set()) == 0.0
    assert math.isnan(onramp_queue_m(readings, 90.0, {1, 3}))


def test_arterial_queue_by_hand():
    readings = [
        [inter(1, 30, 100, 100, 100, 100), inter(2, 30, 100, 100, 100, 100)],
        [inter(1, 60, 10, 20, 30, 40), inter(2, 60, 0, 0, 0, 80)],
        [inter(1, 90, 30, 20, 10, 0), inter(2, 90, 0, 0, 40, 0)],
    ]
    # after the warm-up (t > 30): time means J1 E 20, S 20, W 20, N 20; J2 E 0, S 0, W 20,
    # N 40: sum 140 over 4 approaches x 2 intersections = 17.5 m
    assert arterial_queue_m(readings, 30.0) == pytest.approx(17.5)
    assert math.isnan(arterial_queue_m(readings, 90.0))
    assert math.isnan(arterial_queue_m([], 0.0))


def test_queue_series_holds_what_w_o_and_w_a_average():
    sections = [[section(1, 30, queue=10.25), section(2, 30, queue=999)],
                [section(1, 60, queue=20.0004), section(2, 60, queue=999)]]
    inters = [[inter(1, 30, 100, 0, 0, 5)], [inter(1, 60, 10, 20, 30, 40)]]
    series = queue_series(sections, inters, {1})
    # only the sections with an on-ramp; queues to the millimetre, times as they came
    assert series['onramp'] == {'1': [[30.0, 10.25], [60.0, 20.0]]}
    assert sorted(series['approach']) == ['1E', '1N', '1S', '1W']
    assert series['approach']['1N'] == [[30.0, 5.0], [60.0, 40.0]]
    # w_o and w_a over the cycles after t = 30, from the series alone
    assert onramp_queue_m(sections, 30.0, {1}) == pytest.approx(
        series['onramp']['1'][1][1], abs=1e-3)
    assert arterial_queue_m(inters, 30.0) == pytest.approx(
        sum(v[1][1] for v in series['approach'].values()) / 4)
    assert queue_series([], [], {1}) == dict(onramp={}, approach={})


def test_window_queues_average_only_the_cycles_that_end_inside_the_window():
    # ramp 1: 10 m (t 30), 20 m (60), 0 m (90, the cool-down); ramp 2: 40 m throughout
    sections = [[section(1, t, queue=q), section(2, t, queue=40.0)]
                for t, q in ((30, 10.0), (60, 20.0), (90, 0.0))]
    inters = [[inter(1, 30, 8, 8, 8, 8)], [inter(1, 60, 4, 4, 4, 4)], [inter(1, 90, 0, 0, 0, 0)]]
    series = queue_series(sections, inters, {1, 2})
    # (0, 60]: ramp 1 (10 + 20) / 2 = 15, ramp 2 40: w_o 27.5; approaches 6 each: w_a 6
    assert window_queues(series, 0.0, 60.0) == pytest.approx((27.5, 6.0))
    # to the run's end they are the run's own w_o and w_a
    assert window_queues(series, 0.0, INF) == pytest.approx(
        (onramp_queue_m(sections, 0.0, {1, 2}), arterial_queue_m(inters, 0.0)))
    assert window_queues(series, 30.0, 60.0) == pytest.approx((30.0, 4.0))  # t = 30 is out
    w_o, w_a = window_queues(series, 90.0, 120.0)                           # no cycle inside
    assert math.isnan(w_o) and math.isnan(w_a)
    w_o, w_a = window_queues(dict(onramp={}, approach={}), 0.0, 60.0)       # no on-ramps
    assert w_o == 0.0 and math.isnan(w_a)


def test_density_series_and_run_metrics():
    sections = [[section(1, 30, density=12.0, queue=5)], [section(1, 60, density=20.0,
                                                                  queue=15)]]
    inters = [[inter(1, 30, 4, 4, 4, 4)], [inter(1, 60, 8, 8, 8, 8)]]
    assert density_series(sections) == {1: [(30, 12.0), (60, 20.0)]}
    m = run_metrics(TRIPS, sections, inters, Cohort((30.0, INF), [], end_s=60.0),
                    onramp_sections={1})
    assert m.vehicles == 3                  # mainline.0 was scheduled at 99.5 > 30
    assert m.onramp_queue_m == 15.0 and m.arterial_queue_m == 8.0
    assert m.density_series == {1: [(30, 12.0), (60, 20.0)]}
    assert set(m.as_dict()) == {'travel_time_min', 'stops', 'co2_g_per_veh_km',
                                'onramp_queue_m', 'arterial_queue_m', 'vehicles',
                                'density_series', 'queue_stops', 'tts_veh_h', 'delay_veh_h',
                                'tts_by_class_veh_h', 'delay_by_class_veh_h', 'completed',
                                'unfinished', 'teleports'}


def test_net_flow_of_a_reading():
    r = section(1, 30, q_in=6000, q_out=5800, r=400, s=450)
    assert r.net_flow_veh_h == 6000 - 5800 + 400 - 450


def test_format_table():
    a = RunMetrics(2.5, 0.5, 240.0, 45.0, 17.5, 2)
    b = RunMetrics(math.nan, math.nan, math.nan, 0.0, 3.26, 0)
    text = format_table([('none / seed 1', a), ('none / seed 2', b)])
    lines = text.splitlines()
    assert len(lines) == 2 + 2
    assert lines[0] == ('| run | T_t (min) | stops | E (g/veh/km) | w_o (m) | w_a (m) | N_v |')
    assert lines[1] == '|---|' + '---:|' * 6
    assert lines[2] == '| none / seed 1 | 2.50 | 0.50 | 240.0 | 45.0 | 17.5 | 2 |'
    assert lines[3] == '| none / seed 2 | nan | nan | nan | 0.0 | 3.3 | 0 |'
    assert format_table([]).count('\n') == 1
