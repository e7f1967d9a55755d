"""PeMS samples -> the time-varying freeway demand profile, with the gaps flagged.

For each station of a :class:`~.pems.StationMap` and each interval of the time window, the
interval's flow on each day is the sum of its 5-minute counts (veh) x 3600 / the interval
in s, in veh/h; the profile
holds their mean and sample standard deviation across the days (sd 0 from one day). A
5-minute sample is a **gap** when its row is missing, its total flow is empty, or its %
observed is below ``min_observed_pct``: gaps are listed (:class:`Gap`) and not used, and a
day with a gap in an interval does not count for that interval. An interval that no day
covers is an error that names the station and the interval.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from datetime import date, datetime, time, timedelta
import math
import statistics

from ..demand import DemandProfile, Normal
from .errors import FieldDataError, MissingDataError
from .pems import ELEMENT_LANE_TYPE, SAMPLE_S, StationMap, StationSample, element_name

#: Minutes in a day.
DAY_MIN = 24 * 60


def minutes_of_day(text: str) -> int:
    """'HH:MM' (00:00-24:00) -> minutes after midnight; ValueError otherwise."""
    try:
        hours, minutes = (int(p) for p in text.split(':'))
    except (ValueError, AttributeError):
        raise ValueError(f'expected a time of day HH:MM, got {text!r}') from None
    value = hours * 60 + minutes
    if not (0 <= minutes < 60 and 0 <= value <= DAY_MIN):
        raise ValueError(f'expected a time of day 00:00-24:00, got {text!r}')
    return value


def clock(minutes: int) -> str:
    """Minutes after midnight -> 'HH:MM'."""
    return f'{minutes // 60:02d}:{minutes % 60:02d}'


@dataclass(frozen=True)
class ImportOptions:
    """How field data become a demand.

    Attributes:
        start_time: Time of day (HH:MM) of run time 0: the start of the window.
        end_time: End of the window (HH:MM, up to 24:00).
        interval_s: The profile's interval, s: a multiple of the 300 s PeMS sample that
            divides the window.
        min_observed_pct: A PeMS sample whose % observed is below this is a gap, %.
    """

    start_time: str = '00:00'
    end_time: str = '24:00'
    interval_s: int = 300
    min_observed_pct: float = 50.0

    def __post_init__(self):
        start, end = self.window_min
        if end <= start:
            raise ValueError(f'the window {self.start_time}-{self.end_time} is empty')
        if self.interval_s <= 0 or self.interval_s % SAMPLE_S:
            raise ValueError(f'interval_s must be a multiple of {SAMPLE_S} s, got '
                             f'{self.interval_s}')
        if ((end - start) * 60) % self.interval_s:
            raise ValueError(f'{self.interval_s} s intervals do not divide the window '
                             f'{self.start_time}-{self.end_time}')
        if not 0 <= self.min_observed_pct <= 100:
            raise ValueError(f'min_observed_pct must be 0-100, got {self.min_observed_pct}')

    @property
    def window_min(self) -> tuple[int, int]:
        """(start, end) of the window, minutes after midnight."""
        return minutes_of_day(self.start_time), minutes_of_day(self.end_time)


def mean_sd(values: Sequence[float]) -> Normal:
    """(mean, sample standard deviation) of ``values``; sd 0 for one value."""
    mean = math.fsum(values) / len(values)
    return (mean, statistics.stdev(values) if len(values) > 1 else 0.0)


@dataclass(frozen=True)
class Gap:
    """A 5-minute PeMS sample not used: its row is missing, its flow empty, or too little
    of it observed."""

    station: int
    element: str           #: 'mainline entry', 'on-ramp 2', ...
    time: datetime         #: start of the sample
    reason: str

    def __str__(self) -> str:
        return (f'{self.element} (station {self.station}) {self.time:%Y-%m-%d %H:%M}: '
                f'{self.reason}')


@dataclass(frozen=True)
class PemsProfile:
    """The profile of a station map's elements, the days it is made of, and its gaps."""

    profile: DemandProfile
    days: tuple[date, ...]
    gaps: tuple[Gap, ...]


def _slot_ranges(slots: list[int], start_min: int, interval_s: int) -> str:
    """The intervals ``slots`` (indices from ``start_min``, of ``interval_s``) as clock
    ranges: ``'07:00-07:55, 09:00'`` (each range from its first to its last slot's start)."""
    runs: list[list[int]] = []
    for i in slots:
        if runs and i == runs[-1][-1] + 1:
            runs[-1].append(i)
        else:
            runs.append([i])

    def at(i: int) -> str:
        return clock(start_min + i * interval_s // 60)
    return ', '.join(at(r[0]) if len(r) == 1 else f'{at(r[0])}-{at(r[-1])}' for r in runs)


def _where(stations: StationMap) -> str:
    return f'{stations.source}: ' if stations.source else ''


def _rows_by_station(samples: Iterable[StationSample], stations: StationMap,
                     window_min: tuple[int, int]) -> dict[int, dict[datetime, StationSample]]:
    rows: dict[int, dict[datetime, StationSample]] = {st: {} for st, _, _ in stations.named()}
    start, end = window_min
    for s in samples:
        if s.station not in rows or not start <= s.time.hour * 60 + s.time.minute < end:
            continue
        if s.time.second or s.time.minute % 5:
            raise FieldDataError(f'station {s.station}: {s.time}: not on the 5-minute grid')
        if s.time in rows[s.station]:
            raise FieldDataError(f'station {s.station}: two rows for {s.time}')
        rows[s.station][s.time] = s
    absent = [f'{element_name(kind, k)} (station {st})' for st, kind, k in stations.named()
              if not rows[st]]
    if absent:
        raise MissingDataError(f'{_where(stations)}no PeMS rows between {clock(start)} and '
                               f'{clock(end)} for: {", ".join(absent)}')
    for st, kind, k in stations.named():
        types = sorted({s.lane_type for s in rows[st].values()})
        if types != [ELEMENT_LANE_TYPE[kind]]:
            raise FieldDataError(f'{_where(stations)}{element_name(kind, k)} (station {st}) '
                                 f'has lane type {"/".join(types)} in the PeMS rows, expected '
                                 f'{ELEMENT_LANE_TYPE[kind]}')
    return rows


def pems_profile(samples: Iterable[StationSample], stations: StationMap,
                 options: ImportOptions = ImportOptions()) -> PemsProfile:
    """The time-varying freeway demand of ``stations`` from PeMS ``samples`` over the
    window of ``options``: per interval, the mean and sd across the days, veh/h.

    Raises :class:`MissingDataError` for a station with no rows in the window or an
    interval no day covers without a gap, :class:`FieldDataError` for a station whose lane
    type does not fit its element (ML entry, OR on-ramp, FR off-ramp)."""
    start, end = options.window_min
    rows = _rows_by_station(samples, stations, (start, end))
    days = sorted({t.date() for by_time in rows.values() for t in by_time})
    per = options.interval_s // SAMPLE_S
    n = (end - start) * 60 // options.interval_s
    gaps: list[Gap] = []
    uncovered: list[str] = []
    series: dict[int, tuple[Normal, ...]] = {}
    for st, kind, k in stations.named():
        name = element_name(kind, k)
        values, empty = [], []
        for i in range(n):
            flows = []
            for day in days:
                day_veh = []
                midnight = datetime.combine(day, time())
                for j in range(per):
                    t = midnight + timedelta(minutes=start + 5 * (i * per + j))
                    row = rows[st].get(t)
                    if row is None:
                        reason = 'no row'
                    elif row.flow_veh is None:
                        reason = 'no total flow'
                    elif row.observed_pct < options.min_observed_pct:
                        reason = (f'observed {row.observed_pct:g} % < '
                                  f'{options.min_observed_pct:g} %')
                    else:
                        day_veh.append(row.flow_veh)
                        continue
                    gaps.append(Gap(st, name, t, reason))
                if len(day_veh) == per:
                    flows.append(math.fsum(day_veh) * 3600.0 / options.interval_s)
            if flows:
                values.append(mean_sd(flows))
            else:
                empty.append(i)
        if empty:
            uncovered.append(f'{name} (station {st}) at '
                             f'{_slot_ranges(empty, start, options.interval_s)}')
        series[st] = tuple(values)
    if uncovered:
        raise MissingDataError(f'{_where(stations)}no day without a gap for: '
                               f'{"; ".join(uncovered)} (the window is --start to --end)')
    ramps: dict[str, dict[int, tuple[Normal, ...]]] = {'onramp': {}, 'offramp': {}}
    for st, kind, k in stations.named():
        if kind in ramps:
            ramps[kind][k] = series[st]
    profile = DemandProfile(interval_s=options.interval_s,
                            freeway_input=series[stations.mainline_entry],
                            offramps=ramps['offramp'], onramps=ramps['onramp'],
                            start_time=options.start_time)
    return PemsProfile(profile, tuple(days), tuple(gaps))
