"""The paper's performance criteria and the corridor's totals, as plain functions of plain
records (docs/CORRIDOR.md, "Every vehicle counted"; docs/RESULTS.md).

The cohort is the vehicles scheduled to enter in the measurement window [warm-up, end of
the demand); with a cool-down the run goes on until they have all left.

* ``travel_time_min`` T_t: mean (t_out - t_in) of the cohort's freeway mainline-only
  vehicles (entered at the freeway entry, left at its end), min; t_in is when the vehicle
  leaves the insertion stretch for the upstream zone (``Trip.enter_s``), so where on that
  stretch SUMO inserted it does not count;
* ``stops``: their mean number of stops (SUMO's waitingCount: speed below 0.1 m/s), and
  ``queue_stops``: their mean number of queue-style stops (below 5 km/h, re-armed above
  10 km/h);
* ``co2_g_per_veh_km`` E: sum of their CO2 (HBEFA4) / sum of their travelled distance;
* ``onramp_queue_m`` w_o: time-mean queue of each on-ramp from the warm-up to the end of
  the run (the cool-down included), averaged over the on-ramps;
* ``arterial_queue_m`` w_a: time-mean queue of each approach from the warm-up to the end of
  the run (the cool-down included), averaged over 4 approaches x K intersections;
* the same two over the demand window alone (:func:`window_queues`, from the record's
  ``queue_series``: the cycles that end after the warm-up and by the demand's end), the
  period the paper's runs measure, without the cool-down;
* the section density time series (veh/km per control cycle);
* ``tts_veh_h`` and ``delay_veh_h``: the cohort's total time spent (from its scheduled
  entry, so the insertion wait counts, to its exit or the run's end) and total delay (time
  spent minus its route at the speed limits of the run's start; for a vehicle still under
  way at the end, minus the part of its route driven, timed alike), veh-h, also by vehicle
  class;
  a vehicle still waiting to enter at the end counts its whole wait in both;
  ``completed`` and ``unfinished`` trips of the cohort (unfinished: in the network or
  waiting to enter at the end), and SUMO's ``teleports``.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
import math

from ftc_contracts.readings import IntersectionReading, SectionReading

from .sumo_seam import CLASSES, Passage, Trip, in_window


@dataclass(frozen=True)
class RunMetrics:
    travel_time_min: float
    stops: float
    co2_g_per_veh_km: float
    onramp_queue_m: float
    arterial_queue_m: float
    vehicles: int                     # N_v, the mainline trips counted
    #: section index -> [(time s, density veh/km)] per control cycle
    density_series: dict[int, list[tuple[float, float]]] = field(default_factory=dict)
    queue_stops: float = math.nan     # per mainline trip, below 5 km/h re-armed above 10
    tts_veh_h: float = math.nan       # the cohort's total time spent, veh-h
    delay_veh_h: float = math.nan     # the cohort's total delay, veh-h
    tts_by_class_veh_h: dict[str, float] = field(default_factory=dict)
    delay_by_class_veh_h: dict[str, float] = field(default_factory=dict)
    completed: int = 0                # cohort trips that ended
    unfinished: int = 0               # cohort vehicles in the network or waiting at the end
    teleports: int = 0                # SUMO teleports in the whole run

    def as_dict(self) -> dict:
        return asdict(self)


TABLE_COLUMNS = (('travel_time_min', 'T_t (min)', 2), ('stops', 'stops', 2),
                 ('co2_g_per_veh_km', 'E (g/veh/km)', 1), ('onramp_queue_m', 'w_o (m)', 1),
                 ('arterial_queue_m', 'w_a (m)', 1), ('vehicles', 'N_v', 0))


@dataclass(frozen=True)
class Cohort:
    """What the complete-cohort metrics need of a run.

    Attributes:
        window_s: The measurement window [start, end), s: the cohort is the vehicles
            scheduled to enter in it.
        passages: Every vehicle inserted in the run.
        end_s: When the run ended, s.
        waiting: The vehicles still waiting to be inserted at the end, as passages not
            begun (``Simulation.waiting_passages``): those of the window count in TTS and
            delay with their whole wait, and as unfinished.
        teleports: SUMO teleports in the run.
    """

    window_s: tuple[float, float]
    passages: list[Passage]
    end_s: float
    waiting: Sequence[Passage] = ()
    teleports: int = 0

    def includes(self, scheduled_s: float) -> bool:
        return in_window(scheduled_s, self.window_s)


def trip_metrics(trips: Iterable[Trip], window_s: tuple[float, float]
                 ) -> tuple[float, float, float, int, float]:
    """(T_t min, stops, E g/veh/km, N_v, queue-style stops) over the finished mainline trips
    scheduled to enter in ``window_s`` (s)."""
    chosen = [t for t in trips if in_window(t.scheduled_s, window_s)
              and math.isfinite(t.arrive_s) and math.isfinite(t.enter_s)]
    if not chosen:
        return math.nan, math.nan, math.nan, 0, math.nan
    n = len(chosen)
    tt = sum(t.arrive_s - t.enter_s for t in chosen) / n / 60.0
    stops = sum(t.stops for t in chosen) / n
    dist_km = sum(t.distance_m for t in chosen) / 1000.0
    co2 = (sum(t.co2_mg for t in chosen) / 1000.0) / dist_km if dist_km > 0 else math.nan
    return tt, stops, co2, n, sum(t.queue_stops for t in chosen) / n


def cohort_totals(cohort: Cohort) -> dict:
    """TTS and delay (veh-h, in total and by class), completed and unfinished trips."""
    tts = {k: 0.0 for k in CLASSES}
    delay = {k: 0.0 for k in CLASSES}
    completed = unfinished = 0
    for p in cohort.waiting:           # wanted to enter, never did: all of it is delay
        if cohort.includes(p.scheduled_s):
            unfinished += 1
            wait = cohort.end_s - p.scheduled_s
            tts[p.kind] = tts.get(p.kind, 0.0) + wait / 3600.0
            delay[p.kind] = delay.get(p.kind, 0.0) + wait / 3600.0
    for p in cohort.passages:
        if not cohort.includes(p.scheduled_s):
            continue
        if math.isfinite(p.arrive_s):
            completed += 1
            left = p.arrive_s
        else:
            unfinished += 1
            left = cohort.end_s
        spent = left - p.scheduled_s
        tts[p.kind] = tts.get(p.kind, 0.0) + spent / 3600.0
        # under way: its delay so far; finished: time spent - its route at the limits
        lost = p.loss_s if not math.isfinite(p.arrive_s) else spent - p.free_s
        if math.isfinite(lost):
            delay[p.kind] = delay.get(p.kind, 0.0) + lost / 3600.0
    return dict(tts_veh_h=sum(tts.values()), delay_veh_h=sum(delay.values()),
                tts_by_class_veh_h=tts, delay_by_class_veh_h=delay, completed=completed,
                unfinished=unfinished, teleports=cohort.teleports)


def onramp_queue_m(readings: Iterable[list[SectionReading]], warmup_s: float,
                   onramp_sections: set[int]) -> float:
    """w_o: mean over on-ramps of each ramp's time-mean queue after the warm-up, m."""
    if not onramp_sections:
        return 0.0
    sums = {i: [0.0, 0] for i in onramp_sections}
    for cycle in readings:
        for r in cycle:
            if r.index in sums and r.time_s > warmup_s:
                sums[r.index][0] += r.onramp_queue_m
                sums[r.index][1] += 1
    per_ramp = [s / n for s, n in sums.values() if n]
    return sum(per_ramp) / len(per_ramp) if per_ramp else math.nan


def arterial_queue_m(readings: Iterable[list[IntersectionReading]], warmup_s: float) -> float:
    """w_a: sum over k of (w_N + w_S + w_E + w_W) / 4K, each a time-mean after warm-up, m."""
    sums: dict[tuple[int, str], list[float]] = {}
    for cycle in readings:
        for r in cycle:
            if r.time_s <= warmup_s:
                continue
            for d, q in r.queue_m.items():
                acc = sums.setdefault((r.index, d), [0.0, 0])
                acc[0] += q
                acc[1] += 1
    if not sums:
        return math.nan
    return sum(s / n for s, n in sums.values()) / len(sums)


def density_series(readings: Iterable[list[SectionReading]]
                   ) -> dict[int, list[tuple[float, float]]]:
    out: dict[int, list[tuple[float, float]]] = {}
    for cycle in readings:
        for r in cycle:
            out.setdefault(r.index, []).append((r.time_s, r.density_veh_km))
    return out


def queue_series(section_log: Iterable[list[SectionReading]],
                 intersection_log: Iterable[list[IntersectionReading]],
                 onramp_sections: set[int]) -> dict:
    """The queues w_o and w_a average, per control cycle, for a record: ``onramp`` maps each
    on-ramp's section index (str) to [(cycle end s, mean queue over the cycle m)];
    ``approach`` maps ``'<k><d>'`` (intersection k, approach d of N/S/E/W) to the same.
    Any window's w_o and w_a can be taken from it without running again."""
    onramp: dict[str, list[list[float]]] = {}
    approach: dict[str, list[list[float]]] = {}
    for cycle in section_log:
        for r in cycle:
            if r.index in onramp_sections:
                onramp.setdefault(str(r.index), []).append(
                    [float(r.time_s), round(float(r.onramp_queue_m), 3)])
    for cycle in intersection_log:
        for r in cycle:
            for d, q in r.queue_m.items():
                approach.setdefault(f'{r.index}{d}', []).append(
                    [float(r.time_s), round(float(q), 3)])
    return dict(onramp=onramp, approach=approach)


def window_queues(series: dict, start_s: float, end_s: float) -> tuple[float, float]:
    """(w_o, w_a) in m over the control cycles that end in (``start_s``, ``end_s``] s, from a
    record's :func:`queue_series`: each on-ramp's and each approach's time-mean there,
    averaged as :func:`onramp_queue_m` and :func:`arterial_queue_m` average theirs (w_o 0
    without on-ramps; NaN where no cycle ends in the window). With ``end_s`` the run's end
    they are the record's own w_o and w_a, to the series' millimetre."""
    def means(by_name: dict) -> list[float]:
        out = []
        for points in by_name.values():
            inside = [q for t, q in points if start_s < t <= end_s]
            if inside:
                out.append(sum(inside) / len(inside))
        return out

    ramps, approaches = means(series['onramp']), means(series['approach'])
    w_o = (sum(ramps) / len(ramps) if ramps else math.nan) if series['onramp'] else 0.0
    w_a = sum(approaches) / len(approaches) if approaches else math.nan
    return w_o, w_a


def run_metrics(trips: list[Trip], section_log: list[list[SectionReading]],
                intersection_log: list[list[IntersectionReading]], cohort: Cohort,
                onramp_sections: set[int]) -> RunMetrics:
    """Every metric of a run; w_o and w_a average the cycles after the window's start."""
    warmup_s = cohort.window_s[0]
    tt, stops, co2, n, queue_stops = trip_metrics(trips, cohort.window_s)
    return RunMetrics(travel_time_min=tt, stops=stops, co2_g_per_veh_km=co2,
                      onramp_queue_m=onramp_queue_m(section_log, warmup_s, onramp_sections),
                      arterial_queue_m=arterial_queue_m(intersection_log, warmup_s),
                      vehicles=n, density_series=density_series(section_log),
                      queue_stops=queue_stops, **cohort_totals(cohort))


#: The corridor's totals over the complete cohort (not in the paper's tables).
TOTAL_COLUMNS = (('tts_veh_h', 'TTS (veh-h)', 1), ('delay_veh_h', 'delay (veh-h)', 1),
                 ('queue_stops', 'queue stops', 2), ('completed', 'completed', 0),
                 ('unfinished', 'unfinished', 0), ('teleports', 'teleports', 0))


def format_table(rows: list[tuple[str, RunMetrics]],
                 columns: tuple = TABLE_COLUMNS) -> str:
    """A Markdown table of ``columns`` (default: the paper's five metrics and N_v), one row
    per labelled run."""
    head = '| run | ' + ' | '.join(c[1] for c in columns) + ' |'
    sep = '|---|' + '---:|' * len(columns)
    lines = [head, sep]
    for label, m in rows:
        cells = []
        for key, _, digits in columns:
            v = getattr(m, key)
            cells.append(f'{v:.{digits}f}' if isinstance(v, float) else str(v))
        lines.append(f'| {label} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)
