"""Demand from field data: PeMS station 5-minute files, station maps, turning counts, the
demand file, a scenario's demand source and the time-varying routes (docs/FIELD_DATA.md).

The field files are written here from known flows (no data can be downloaded)."""
from __future__ import annotations

import dataclasses
from datetime import datetime, timedelta
from pathlib import Path
import statistics
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from ftc_contracts.config import CONFIG_DIR, ConfigError
from ftc_contracts.control import NoControl
from sim_ros.demand import (MAINLINE_FLOW_ID, DemandProfile, DemandTable, build_routes,
                            draw_demand, draw_profile, expected_onramp_flows, fit_onramps,
                            load_demand_table, write_profile_routes)
from sim_ros.field_data import FieldDataError, FieldFormatError, MissingDataError
from sim_ros.field_data.cli import main as import_demand
from sim_ros.field_data.pems import (LaneSample, StationMap, StationSample, format_row,
                                     load_station_map, parse_row, read_pems, write_pems)
from sim_ros.field_data.profile import ImportOptions, pems_profile
from sim_ros.field_data.table import demand_yaml, field_demand, load_source
from sim_ros.field_data.turning_counts import (TurningCount, read_turning_counts,
                                               turning_table, write_turning_counts)
from sim_ros.network import load_network_spec
from sim_ros.runner import RunSetup, run
from sim_ros.scenario import Scenario, load_scenarios, realise

TEMPLATE = CONFIG_DIR / 'field_data' / 'corridor_stations.yaml'
DAY1, DAY2 = datetime(2019, 4, 2), datetime(2019, 4, 3)


def row(station: int, t: datetime, flow_veh: float | None, lane_type: str = 'ML', *,
        observed_pct: float = 100.0, lanes: int = 5) -> StationSample:
    """A 5-minute sample of ``flow_veh`` vehicles, split over ``lanes`` lanes."""
    split = [] if flow_veh is None else [flow_veh // lanes + (i < flow_veh % lanes)
                                         for i in range(lanes)]
    speed = None if lane_type != 'ML' else 62.5
    return StationSample(t, station, 7, 710, 'S', lane_type, 0.38 if lane_type == 'ML' else None,
                         10 * lanes, observed_pct, flow_veh, 0.0512, speed,
                         tuple(LaneSample(10, float(f), 0.0512, speed, True) for f in split))


def day_rows(station: int, day: datetime, veh_h: list[float], lane_type: str = 'ML',
             start: str = '07:00') -> list[StationSample]:
    """One row per 5 minutes from ``start``: the flows ``veh_h`` (veh/h) as 5-minute counts."""
    h, m = map(int, start.split(':'))
    t0 = day + timedelta(hours=h, minutes=m)
    return [row(station, t0 + timedelta(minutes=5 * i), q / 12, lane_type)
            for i, q in enumerate(veh_h)]


def single_map(onramp: int | None = 11, offramp: int | None = 12) -> StationMap:
    return StationMap('single_section', 10, {1: onramp}, {1: offramp}, 'map.yaml')


# -- PeMS files ------------------------------------------------------------------------------

@pytest.mark.parametrize('name', ['day.txt', 'day.txt.gz'])
def test_pems_rows_round_trip(tmp_path, name):
    rows = (day_rows(10, DAY1, [2400, 3600.0, 4812]) + day_rows(11, DAY1, [300, 360], 'OR')
            + [row(12, DAY1, None, 'FR', observed_pct=0.0, lanes=2)])
    path = tmp_path / name
    write_pems(path, rows)
    assert read_pems([path]) == rows
    assert read_pems([path], stations=[11]) == [r for r in rows if r.station == 11]
    assert rows[1].flow_veh == 300 and sum(lane.flow_veh for lane in rows[1].lanes) == 300


def test_a_pems_file_damaged_inside_its_compression_is_one_error_naming_it(tmp_path):
    # a flipped bit in the deflate stream raised zlib.error with a traceback
    path = tmp_path / 'day.txt.gz'
    write_pems(path, day_rows(10, DAY1, [2400.0] * 48))
    data = bytearray(path.read_bytes())
    for i in range(20, 60):
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(FieldDataError, match=f'{path}: cannot read'):
        read_pems([path])


def test_pems_real_row_layout():
    text = ('04/02/2019 07:05:00,715898,7,710,S,ML,.38,90,67,257,.0248,67.6,'
            '9,64,.0275,66.7,1,9,63,.0249,,0,,,,,')
    s = parse_row(text)
    assert (s.time, s.station, s.district, s.freeway, s.direction, s.lane_type) == \
        (datetime(2019, 4, 2, 7, 5), 715898, 7, 710, 'S', 'ML')
    assert (s.length_mi, s.samples, s.observed_pct, s.flow_veh, s.occupancy, s.speed_mph) == \
        (0.38, 90, 67.0, 257.0, 0.0248, 67.6)
    assert s.lanes == (LaneSample(9, 64.0, 0.0275, 66.7, True),
                       LaneSample(9, 63.0, 0.0249, None, False))   # the empty lane: left out
    assert parse_row(format_row(s)) == s


GOOD = '04/02/2019 07:05:00,715898,7,710,S,ML,.38,90,67,257,.0248,67.6'


@pytest.mark.parametrize('text, column, name', [
    ('13/45/2019 07:05:00' + GOOD[19:], 1, 'timestamp'),
    (GOOD.replace(',257,', ',2x7,'), 10, 'total_flow'),
    (GOOD.replace(',257,', ',-3,'), 10, 'total_flow'),
    (GOOD.replace(',S,', ',X,'), 5, 'direction'),
    (GOOD.replace(',ML,', ',ZZ,'), 6, 'lane_type'),
    (GOOD.replace(',67,', ',150,'), 9, 'pct_observed'),
    (GOOD.replace(',90,', ',,'), 8, 'samples'),
    (GOOD.rsplit(',', 1)[0], 12, 'avg_speed'),
    (GOOD + ',9,64,.0275', 15, 'lane group'),
    (GOOD + ',9,64,.0275,66.7,2', 17, 'lane 1 observed'),
])
def test_a_malformed_row_names_file_line_and_column(tmp_path, text, column, name):
    path = tmp_path / 'bad.txt'
    path.write_text(GOOD + '\n' + text + '\n')
    with pytest.raises(FieldFormatError) as err:
        read_pems([path])
    e = err.value
    assert isinstance(e, ValueError)
    assert (e.file, e.line, e.column) == (str(path), 2, column)
    assert str(e).startswith(f'{path}:2: column {column} ({name}): ')
    assert '\n' not in str(e)


def test_a_bad_station_column_is_reported_even_when_filtering(tmp_path):
    path = tmp_path / 'bad.txt'
    path.write_text(GOOD + '\n' + GOOD.replace(',715898,', ',7158x8,') + '\n')
    with pytest.raises(FieldFormatError, match=r'bad.txt:2: column 2 \(station\)'):
        read_pems([path], stations=[1])


# -- Station maps -----------------------------------------------------------------------------

def test_the_template_station_map_fits_the_corridor():
    m = load_station_map(TEMPLATE)
    assert m.network == 'corridor' and m.mainline_entry == 900001
    assert sorted(m.onramps) == [1, 2, 3, 4, 5] and sorted(m.offramps) == [1, 2, 3, 4, 5, 6]
    assert len(m.named()) == 12


@pytest.mark.parametrize('change, message', [
    (('{section: 6, offramp: 900161}', '{section: 6, offramp: 900161, onramp: 5}'),
     'section 6 of network .corridor. has no onramp'),
    (('{section: 3, offramp: 900131, onramp: 900132}', '{section: 3, onramp: 900132}'),
     r'sections\[2\]: no offramp station'),
    (('  - {section: 5, offramp: 900151, onramp: 900152}\n', ''),
     r'no entry for section\(s\) 5'),
    (('onramp: 900142', 'onramp: 900141'), 'station.s. 900141 named for two elements'),
])
def test_a_station_map_that_does_not_fit_its_network_is_refused(tmp_path, change, message):
    path = tmp_path / 'map.yaml'
    path.write_text(TEMPLATE.read_text().replace(*change))
    with pytest.raises(ConfigError, match=message):
        load_station_map(path)


def test_a_ramp_without_a_detector_may_be_null(tmp_path):
    path = tmp_path / 'map.yaml'
    path.write_text(TEMPLATE.read_text().replace('onramp: 900122', 'onramp: null'))
    m = load_station_map(path)
    assert m.onramps[2] is None and 900122 not in [st for st, _, _ in m.named()]


# -- PeMS -> profile ------------------------------------------------------------------------

def test_profile_means_and_sd_across_days():
    rows = (day_rows(10, DAY1, [2400, 3600, 4800]) + day_rows(10, DAY2, [3600, 3600, 6000])
            + day_rows(11, DAY1, [300, 360, 420], 'OR') + day_rows(11, DAY2, [300] * 3, 'OR')
            + day_rows(12, DAY1, [120] * 3, 'FR') + day_rows(12, DAY2, [240] * 3, 'FR'))
    found = pems_profile(rows, single_map(), ImportOptions('07:00', '07:15'))
    prof = found.profile
    assert found.days == (DAY1.date(), DAY2.date()) and found.gaps == ()
    assert prof.interval_s == 300 and prof.start_time == '07:00'
    assert prof.freeway_input == ((3000, statistics.stdev([2400, 3600])), (3600, 0.0),
                                  (5400, statistics.stdev([4800, 6000])))
    assert prof.onramps == {1: ((300, 0.0), (330, statistics.stdev([360, 300])),
                                (360, statistics.stdev([420, 300])))}
    assert prof.offramps[1] == ((180, statistics.stdev([120, 240])),) * 3
    # 15-minute intervals: the sum of three 5-minute counts, as veh/h
    (q15,) = pems_profile(rows, single_map(), ImportOptions('07:00', '07:15', 900)
                          ).profile.freeway_input
    assert q15 == pytest.approx((4000, statistics.stdev([3600, 4400])))


def test_samples_below_the_observed_threshold_are_flagged_not_used():
    rows = day_rows(10, DAY1, [2400, 2400]) + day_rows(10, DAY2, [3600, 3600])
    rows[0] = dataclasses.replace(rows[0], observed_pct=20.0)
    rows += day_rows(11, DAY1, [300] * 2, 'OR') + day_rows(11, DAY2, [300] * 2, 'OR')
    rows += day_rows(12, DAY1, [100] * 2, 'FR') + day_rows(12, DAY2, [100] * 2, 'FR')
    options = ImportOptions('07:00', '07:10')
    found = pems_profile(rows, single_map(), options)
    (gap,) = found.gaps
    assert (gap.station, gap.element, gap.time) == (10, 'mainline entry',
                                                    DAY1 + timedelta(hours=7))
    assert str(gap) == 'mainline entry (station 10) 2019-04-02 07:00: observed 20 % < 50 %'
    assert found.profile.freeway_input == ((3600, 0.0), (3000, statistics.stdev([2400, 3600])))
    # the threshold is an option
    lax = pems_profile(rows, single_map(), dataclasses.replace(options, min_observed_pct=10))
    assert lax.gaps == () and lax.profile.freeway_input[0][0] == 3000


def test_missing_rows_are_gaps_and_an_interval_no_day_covers_is_an_error():
    rows = (day_rows(10, DAY1, [2400] * 3) + day_rows(10, DAY2, [3600] * 3)
            + day_rows(11, DAY1, [300] * 3, 'OR') + day_rows(11, DAY2, [300] * 3, 'OR')
            + day_rows(12, DAY1, [100] * 3, 'FR') + day_rows(12, DAY2, [100] * 3, 'FR'))
    one_day = [r for r in rows if not (r.station == 11 and r.time == DAY2 + timedelta(
        hours=7, minutes=5))]
    found = pems_profile(one_day, single_map(), ImportOptions('07:00', '07:15'))
    assert [str(g) for g in found.gaps] == ['on-ramp 1 (station 11) 2019-04-03 07:05: no row']
    assert found.profile.onramps[1][1] == (300, 0.0)
    no_day = [r for r in one_day if not (r.station == 11 and r.time.minute == 5)]
    with pytest.raises(MissingDataError, match=r'on-ramp 1 \(station 11\) at 07:05'):
        pems_profile(no_day, single_map(), ImportOptions('07:00', '07:15'))
    with pytest.raises(MissingDataError, match=r'on-ramp 1 \(station 11\) at 07:15'):
        pems_profile(rows, single_map(), ImportOptions('07:00', '07:20'))
    # a window far past the data (--end left at 24:00): every station's slots as one range
    with pytest.raises(MissingDataError) as err:
        pems_profile(rows, single_map(), ImportOptions('07:00', '24:00'))
    assert 'on-ramp 1 (station 11) at 07:15-23:55' in str(err.value)
    assert str(err.value).endswith('(the window is --start to --end)')
    assert len(str(err.value)) < 600


def test_missing_stations_are_named():
    rows = day_rows(10, DAY1, [2400]) + day_rows(12, DAY1, [120], 'FR')
    with pytest.raises(MissingDataError, match=r'for: on-ramp 1 \(station 11\)$'):
        pems_profile(rows, single_map(), ImportOptions('07:00', '07:05'))
    # a ramp mapped to null is not needed
    prof = pems_profile(rows, single_map(onramp=None), ImportOptions('07:00', '07:05')).profile
    assert prof.onramps == {} and prof.offramps == {1: ((120, 0.0),)}


def test_a_station_of_the_wrong_lane_type_is_refused():
    rows = day_rows(10, DAY1, [2400]) + day_rows(11, DAY1, [300], 'ML') \
        + day_rows(12, DAY1, [100], 'FR')
    with pytest.raises(FieldDataError, match=r'on-ramp 1 \(station 11\) has lane type ML'):
        pems_profile(rows, single_map(), ImportOptions('07:00', '07:05'))


@pytest.mark.parametrize('kwargs, message', [
    (dict(start_time='07:00', end_time='07:00'), 'empty'),
    (dict(interval_s=450), 'multiple of 300'),
    (dict(start_time='07:00', end_time='07:10', interval_s=900), 'do not divide'),
    (dict(start_time='7h'), 'HH:MM'), (dict(end_time='24:30'), '00:00-24:00'),
    (dict(min_observed_pct=120), '0-100')])
def test_bad_import_options(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ImportOptions(**kwargs)


# -- Turning counts -------------------------------------------------------------------------

def counts_for(n_intersections: int, starts: list[datetime]) -> list[TurningCount]:
    """Every movement counted at every start: 10 + k + index of the start (+ 20 for T)."""
    return [TurningCount(k, d, m, t, 10 + k + i + (20 if m == 't' else 0))
            for k in range(1, n_intersections + 1) for d in 'ESWN' for m in 'ltr'
            for i, t in enumerate(starts)]


STARTS = [DAY1 + timedelta(hours=7, minutes=15 * i) for i in range(4)]


def test_turning_counts_round_trip_and_become_the_turning_table(tmp_path):
    counts = counts_for(2, STARTS)
    path = tmp_path / 'counts.csv'
    write_turning_counts(path, counts)
    assert path.read_text().splitlines()[:2] == [
        'intersection,approach,movement,interval_start,count', '1,E,L,2019-04-02 07:00,11']
    assert read_turning_counts(path) == counts
    table = turning_table(counts, 2)
    assert sorted(table) == [1, 2] and set(table[1]) == set('ESWN')
    hourly = [4 * c for c in (32, 33, 34, 35)]          # intersection 2, through
    assert table[2]['W']['t'] == (statistics.mean(hourly), statistics.stdev(hourly))
    assert table[1]['S']['l'] == (4 * 12.5, statistics.stdev([44, 48, 52, 56]))
    # the window keeps the counts that start in it
    assert turning_table(counts, 2, (7 * 60, 7 * 60 + 30))[1]['S']['l'] == \
        (4 * 11.5, statistics.stdev([44, 48]))


@pytest.mark.parametrize('bad, column, message', [
    ('1,X,L,2019-04-02 07:00,5', 2, 'approach'), ('1,E,U,2019-04-02 07:00,5', 3, 'movement'),
    ('1,E,L,2019-04-02 07:05,5', 4, '15-minute grid'), ('1,E,L,07:00,5', 4, 'YYYY-MM-DD'),
    ('1,E,L,2019-04-02 07:00,-5', 5, 'negative'), ('x,E,L,2019-04-02 07:00,5', 1, 'integer'),
    ('1,E,L,2019-04-02 07:00', 5, '4 columns'),
    ('1,E,L,2019-04-02 07:15,5', 4, 'a second count of this movement .the first on line 2.'),
])
def test_a_malformed_count_row_names_file_line_and_column(tmp_path, bad, column, message):
    path = tmp_path / 'counts.csv'
    path.write_text('intersection,approach,movement,interval_start,count\n'
                    '1,E,L,2019-04-02 07:15,4\n' + bad + '\n')
    with pytest.raises(FieldFormatError, match=message) as err:
        read_turning_counts(path)
    assert (err.value.line, err.value.column) == (3, column)
    assert str(err.value).startswith(f'{path}:3: column {column} ')


def test_missing_turning_counts_are_named(tmp_path):
    counts = [c for c in counts_for(2, STARTS)
              if not (c.intersection == 2 and c.approach == 'W' and c.movement == 'l'
                      and c.start == STARTS[1])]
    with pytest.raises(MissingDataError, match='intersection 2 W L: 2019-04-02 07:15$'):
        turning_table(counts, 2)
    with pytest.raises(MissingDataError, match='intersection 3 E L: no counts'):
        turning_table(counts_for(2, STARTS), 3)
    with pytest.raises(FieldDataError, match='intersection 2: the network has 1'):
        turning_table(counts_for(2, STARTS), 1)
    path = tmp_path / 'c.csv'
    path.write_text('intersection,approach,movement,start,count\n')
    with pytest.raises(FieldDataError, match='c.csv:1: the header must be'):
        read_turning_counts(path)


# -- The demand file ------------------------------------------------------------------------

def corridor_day(folder: Path, entry_veh_h: list[float], ramp_veh_h: float = 300.0,
                 start: str = '07:00') -> tuple[Path, Path]:
    """A PeMS day for the template station map of the corridor: the entry's flows per
    5 minutes, every ramp at ``ramp_veh_h``; returns (PeMS file, station map)."""
    m = load_station_map(TEMPLATE)
    rows = day_rows(m.mainline_entry, DAY1, entry_veh_h, start=start)
    for st, kind, _ in m.named()[1:]:
        rows += day_rows(st, DAY1, [ramp_veh_h] * len(entry_veh_h),
                         'OR' if kind == 'onramp' else 'FR', start=start)
    path = folder / 'd07_text_station_5min_2019_04_02.txt.gz'
    write_pems(path, rows)
    return path, TEMPLATE


def test_field_data_become_a_demand_file_that_reads_back(tmp_path):
    entry = [2400, 7200, 4800] * 4
    pems, mapping = corridor_day(tmp_path, entry)
    counts = tmp_path / 'counts.csv'
    write_turning_counts(counts, counts_for(7, STARTS))
    base = load_demand_table()
    spec = load_network_spec('corridor')
    found = field_demand(base, spec, pems=[pems], stations=load_station_map(mapping),
                         counts=counts, options=ImportOptions('07:00', '08:00'))
    table = found.table
    assert table.profile.freeway_input == tuple((q, 0.0) for q in entry)
    assert table.freeway_input == (4800, 0.0)          # the profile's mean
    assert table.offramp_mean_veh_h == (300,) * 6       # the planner's s-bar
    assert table.terminals == base.terminals            # not counted: the base table's
    assert table.intersections[7]['N']['t'] == (4 * 38.5, statistics.stdev([148, 152, 156, 160]))
    path = tmp_path / 'demand.yaml'
    path.write_text(demand_yaml(table, ['made by a test']))
    assert path.read_text().startswith('# made by a test\n')
    back = load_demand_table(path)
    assert back.profile == table.profile
    assert dataclasses.replace(back, source='', intersections={}) == \
        dataclasses.replace(table, source='', intersections={})
    assert demand_yaml(back) == demand_yaml(table)     # equal up to the 0.001 veh/h rounding
    assert back.intersections[7]['N']['t'][0] == 154.0


def test_the_command_writes_a_demand_file_and_reports_bad_input(tmp_path, capsys):
    with pytest.raises(SystemExit) as done:
        import_demand(['--help'])
    assert done.value.code == 0 and 'import_demand' in capsys.readouterr().out
    pems, mapping = corridor_day(tmp_path, [2400, 7200])
    out = tmp_path / 'demand.yaml'
    assert import_demand(['--pems', str(pems), '--mapping', str(mapping), '--start', '07:00',
                          '--end', '07:10', '--out', str(out)]) == 0
    assert 'wrote' in capsys.readouterr().err
    assert load_demand_table(out).profile.freeway_input == ((2400, 0), (7200, 0))
    assert import_demand(['--pems', str(pems), '--mapping', str(mapping), '--start', '07:00',
                          '--end', '07:10', '--out', str(tmp_path)]) == 2   # a folder
    assert capsys.readouterr().err == (f'import_demand: error: --out {tmp_path}: is a folder, '
                                       'not a file\n')
    # a gap: reported on stderr and in the file's header
    rows = read_pems([pems])
    rows[0] = dataclasses.replace(rows[0], observed_pct=0.0)
    write_pems(pems, rows)
    assert import_demand(['--pems', str(pems), '--mapping', str(mapping), '--start', '07:00',
                          '--end', '07:10', '--out', str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('import_demand: error: ') and '\n' not in err
    assert 'mainline entry (station 900001) at 07:00' in err
    assert import_demand(['--pems', str(pems), '--mapping', str(mapping), '--start', '07:00',
                          '--end', '07:10', '--min-observed', '0', '--out', str(out)]) == 0
    assert import_demand(['--pems', str(pems), '--mapping', str(mapping), '--start', '07:00',
                          '--end', '07:10', '--interval', '450', '--out', str(out)]) == 2
    assert 'import_demand: error: --interval must be a multiple of 300' in capsys.readouterr().err
    bad = tmp_path / 'bad.txt'
    bad.write_text(GOOD.replace(',715898,', ',900001,').replace(',257,', ',2x7,') + '\n')
    assert import_demand(['--pems', str(bad), '--mapping', str(mapping), '--out', str(out)]) \
        == 2
    assert capsys.readouterr().err.strip().startswith(f'import_demand: error: {bad}:1: column 10')


# -- The time-varying routes ---------------------------------------------------------------

def profile_table(**profile) -> DemandTable:
    return dataclasses.replace(load_demand_table(), profile=DemandProfile(**profile))


@pytest.mark.requires_sumo
def test_on_ramp_flows_are_fitted_to_their_targets(corridor_net):
    lay, spec = corridor_net.layout, corridor_net.spec
    drawn = draw_demand(load_demand_table(), 1.0, None)
    before = expected_onramp_flows(lay, spec, drawn)
    targets = {1: 800.0, 2: 50.0, 3: 0.0, 5: 2500.0}
    fitted = fit_onramps(lay, spec, drawn, targets)
    after = expected_onramp_flows(lay, spec, fitted)
    for k, flow in {**before, **targets}.items():
        assert after.get(k, 0.0) == pytest.approx(flow, abs=1e-6), k
    assert fitted.intersections == drawn.intersections
    assert fitted.terminals[4] == drawn.terminals[4]


@pytest.mark.requires_sumo
def test_the_written_flows_carry_each_intervals_rates(single_section_net, tmp_path):
    lay, spec = single_section_net.layout, single_section_net.spec
    fw, off, on = [3000.0, 6000.0, 4000.0], [400.0, 200.0, 300.0], [500.0, 900.0, 100.0]
    table = profile_table(interval_s=300, freeway_input=tuple((q, 0.0) for q in fw),
                          offramps={1: tuple((q, 0.0) for q in off)},
                          onramps={1: tuple((q, 0.0) for q in on)})
    rng = np.random.default_rng(1)
    intervals = draw_profile(table, 1.0, rng, lay, spec, 900)
    assert [(b, e) for b, e, _ in intervals] == [(0, 300), (300, 600), (600, 900)]
    path = tmp_path / 'r.rou.xml'
    write_profile_routes(path, [(b, e, build_routes(lay, spec, d)) for b, e, d in intervals],
                         '  <vType id="car"/>')
    root = ET.parse(path).getroot()
    routes = {r.get('id'): r.get('edges').split() for r in root.findall('route')}
    flows = root.findall('flow')
    assert [float(f.get('begin')) for f in flows] == sorted(float(f.get('begin')) for f in flows)
    for i in range(3):
        mine = [f for f in flows if f.get('id').endswith(f'.{i}')]
        assert {(f.get('begin'), f.get('end')) for f in mine} == {(str(300 * i),
                                                                   str(300 * (i + 1)))}

        def rate(edge: str) -> float:
            return sum(float(f.get('period')[4:-1]) * 3600 for f in mine
                       if edge in routes[f.get('route')])
        assert rate('fw_entry') == pytest.approx(fw[i], abs=0.05)
        assert rate('off1') == pytest.approx(off[i], abs=0.05)
        assert rate('on1') == pytest.approx(on[i], abs=0.05)
        (main,) = [f for f in mine if f.get('route') == 'r_mainline']
        assert main.get('id') == f'{MAINLINE_FLOW_ID}.{i}'   # vehicles 'mainline.<i>.<n>'
        assert main.find('param').get('key') == 'has.tripinfo.device'
    with pytest.raises(ConfigError, match='cover 900 s, the run needs 1000 s'):
        draw_profile(table, 1.0, rng, lay, spec, 1000)


# -- A scenario's demand source -------------------------------------------------------------

def scenario_file(folder: Path, source: str, name: str = 'field_day') -> Path:
    """The shipped scenarios.yaml plus one corridor scenario with ``source`` (YAML lines)."""
    extra = (f'  {name}:\n    description: Field data.\n    network: corridor\n'
             '    demand_factor: 1.0\n    duration_s: 2400\n    warmup_s: 60\n'
             '    demand_source:\n' + ''.join(f'      {line}\n' for line in source.splitlines()))
    path = folder / 'scenarios.yaml'
    path.write_text((CONFIG_DIR / 'scenarios.yaml').read_text().rstrip('\n') + '\n' + extra)
    return path


def test_the_shipped_scenarios_name_no_demand_source():
    book = load_scenarios()
    assert book.demand_sources == {}
    # The evaluation hashes every Scenario field: the source is kept apart from them.
    assert 'demand_source' not in Scenario.__dataclass_fields__


def test_a_scenario_names_field_data_or_a_demand_file(tmp_path):
    pems, mapping = corridor_day(tmp_path, [2400, 7200])
    path = scenario_file(tmp_path, f"pems: [{pems.name}]\nmapping: {mapping}\n"
                                   "start_time: '07:00'\nend_time: '07:10'")
    book = load_scenarios(path)
    src = book.demand_sources['field_day']
    assert src.pems == (pems,) and src.mapping == mapping
    assert src.options == ImportOptions('07:00', '07:10')
    table = load_source(src, 'corridor').table
    assert table.profile.freeway_input == ((2400, 0), (7200, 0))
    setup = RunSetup(realise(book.get('field_day'), 1), book)
    assert setup.demand_table() == table
    (tmp_path / 'demand.yaml').write_text(demand_yaml(table))
    book = load_scenarios(scenario_file(tmp_path, 'file: demand.yaml'))
    assert load_source(book.demand_sources['field_day'], 'corridor').table.profile == \
        table.profile


def test_the_evaluation_key_follows_the_demand_source_files(tmp_path):
    from ftc_eval.harness import RunSpec, run_key

    pems, mapping = corridor_day(tmp_path, [2400, 7200])
    path = scenario_file(tmp_path, f"pems: [{pems.name}]\nmapping: {mapping}\n"
                                   "start_time: '07:00'\nend_time: '07:10'")
    spec = RunSpec('field_day', 'none', 1)
    key = run_key(spec, load_scenarios(path), {}, {})
    assert run_key(spec, load_scenarios(path), {}, {}) == key
    corridor_day(tmp_path, [2400, 6000])               # the same files, other flows
    assert run_key(spec, load_scenarios(path), {}, {}) != key


@pytest.mark.parametrize('source, message', [
    ('file: d.yaml\ncounts: c.csv', 'a demand file excludes counts'),
    ('pems: [a.txt]', 'go together'),
    ("counts: c.csv\nstart_time: 7:00", "in quotes"),
    ("counts: c.csv\ninterval_s: 450", 'multiple of 300'),
    ('start_time: "07:00"', 'names no demand'),
    ('pemss: [a.txt]', "unknown key.s. 'pemss'"),
])
def test_a_bad_demand_source_is_refused(tmp_path, source, message):
    with pytest.raises(ConfigError, match=message):
        load_scenarios(scenario_file(tmp_path, source))


@pytest.mark.slow
@pytest.mark.requires_sumo
def test_a_corridor_run_follows_a_pems_day(tmp_path, corridor_net):
    """10 minutes of the corridor driven by a PeMS day: 2,400 veh/h at the entry in the
    first 5 minutes, 7,200 in the next; the entry's vehicles are inserted accordingly."""
    pems, mapping = corridor_day(tmp_path, [2400, 7200, 2400, 2400])
    book = load_scenarios(scenario_file(
        tmp_path, f"pems: [{pems.name}]\nmapping: {mapping}\nstart_time: '07:00'\n"
                  "end_time: '07:20'"))
    # the scenario runs 40 min; the profile covers 20: the run is cut to 10 (an override)
    scenario = dataclasses.replace(book.get('field_day'), duration_s=600.0, warmup_s=60.0)
    result = run(RunSetup(realise(scenario, 1), book, net=corridor_net), NoControl())
    entered = [p.scheduled_s for p in result.passages if p.kind in ('mainline', 'entry_offramp')]
    first = sum(1 for t in entered if t < 300)
    second = sum(1 for t in entered if 300 <= t < 600)
    assert 150 <= first <= 250          # 200 expected (Poisson sd 14)
    assert 520 <= second <= 680         # 600 expected (sd 24)
    assert not any(t >= 600 for t in entered)
    mainline = [p for p in result.passages if p.kind == 'mainline']
    assert mainline and all(p.vehicle.startswith('mainline.') for p in mainline)


def test_the_command_writes_over_no_input_and_no_file_it_did_not_write(tmp_path, capsys):
    pems, mapping = corridor_day(tmp_path, [2400, 7200])
    base = tmp_path / 'base.yaml'
    base.write_text((CONFIG_DIR / 'demand.yaml').read_text())
    args = ['--pems', str(pems), '--mapping', str(mapping), '--start', '07:00',
            '--end', '07:10']
    for given in (base, mapping, pems):
        kept = given.read_bytes()
        assert import_demand(args + ['--base', str(base), '--out', str(given)]) == 2
        assert capsys.readouterr().err == \
            f'import_demand: error: --out {given}: is one of the inputs ({given})\n'
        assert given.read_bytes() == kept
    mine = tmp_path / 'scenarios.yaml'
    mine.write_text('scenarios: {}\n')
    assert import_demand(args + ['--out', str(mine)]) == 2
    assert 'exists and was not written by import_demand' in capsys.readouterr().err
    assert mine.read_text() == 'scenarios: {}\n'
    out = tmp_path / 'demand.yaml'   # a re-import writes over its own earlier file
    assert import_demand(args + ['--out', str(out)]) == 0
    assert import_demand(args + ['--end', '07:05', '--out', str(out)]) == 0
    assert load_demand_table(out).profile.freeway_input == ((2400, 0),)


def test_a_freeway_flow_beyond_its_lanes_is_refused_at_import_naming_the_interval(tmp_path,
                                                                                 capsys):
    # hourly rates written where PeMS has counts per 5 minutes: 12 times the flow, which
    # import_demand wrote and a run then queued at the entry without end
    pems, mapping = corridor_day(tmp_path, [6000, 7200 * 12])
    out = tmp_path / 'demand.yaml'
    assert import_demand(['--pems', str(pems), '--mapping', str(mapping), '--start', '07:00',
                          '--end', '07:10', '--out', str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f'import_demand: error: {pems}: profile.freeway_input[1]: 86400 veh/h '
                          "is 17,280 veh/h per lane of the 5 freeway lanes of network 'corridor', "
                          'above 3,000: a flow in the wrong unit?')
    assert 'per 5-minute sample' in err
    assert not out.exists()
    from sim_ros.demand import check_table_covers
    table = dataclasses.replace(load_demand_table(), freeway_input=(15_001.0, 0.0))
    with pytest.raises(ConfigError, match=r'freeway.input_veh_h: 15001 veh/h is 3,000 veh/h'):
        check_table_covers(table, load_network_spec('corridor'))
