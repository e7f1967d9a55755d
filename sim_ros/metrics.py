"""The paper's performance criteria, as plain functions of plain records.

* ``travel_time_min`` T_t: mean (t_out - t_in) of freeway mainline-only vehicles (entered at
  the freeway entry, left at its end) that entered after the warm-up, min; t_in is when the
  vehicle leaves the insertion stretch for the upstream zone (``Trip.enter_s``), so where
  on that stretch SUMO inserted it does not count;
* ``stops``: their mean number of stops (speed falling below 0.1 m/s);
* ``co2_g_per_veh_km`` E: sum of their CO2 (HBEFA4) / sum of their travelled distance;
* ``onramp_queue_m`` w_o: time-mean queue of each on-ramp after the warm-up, averaged over
  the on-ramps;
* ``arterial_queue_m`` w_a: time-mean queue of each approach after the warm-up, averaged over
  4 approaches x K intersections;
* the section density time series (veh/km per control cycle).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
import math
from typing import Iterable

from ftc_contracts.readings import IntersectionReading, SectionReading

from .sumo_seam import Trip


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

    def as_dict(self) -> dict:
        return asdict(self)


TABLE_COLUMNS = (('travel_time_min', 'T_t (min)', 2), ('stops', 'stops', 2),
                 ('co2_g_per_veh_km', 'E (g/veh/km)', 1), ('onramp_queue_m', 'w_o (m)', 1),
                 ('arterial_queue_m', 'w_a (m)', 1), ('vehicles', 'N_v', 0))


def trip_metrics(trips: Iterable[Trip], warmup_s: float) -> tuple[float, float, float, int]:
    """(T_t min, stops, E g/veh/km, N_v) over the mainline trips that entered after warm-up."""
    chosen = [t for t in trips if t.depart_s >= warmup_s and math.isfinite(t.arrive_s)
              and math.isfinite(t.enter_s)]
    if not chosen:
        return math.nan, math.nan, math.nan, 0
    n = len(chosen)
    tt = sum(t.arrive_s - t.enter_s for t in chosen) / n / 60.0
    stops = sum(t.stops for t in chosen) / n
    dist_km = sum(t.distance_m for t in chosen) / 1000.0
    co2 = (sum(t.co2_mg for t in chosen) / 1000.0) / dist_km if dist_km > 0 else math.nan
    return tt, stops, co2, n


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


def run_metrics(trips: list[Trip], section_log: list[list[SectionReading]],
                intersection_log: list[list[IntersectionReading]], warmup_s: float,
                onramp_sections: set[int]) -> RunMetrics:
    tt, stops, co2, n = trip_metrics(trips, warmup_s)
    return RunMetrics(travel_time_min=tt, stops=stops, co2_g_per_veh_km=co2,
                      onramp_queue_m=onramp_queue_m(section_log, warmup_s, onramp_sections),
                      arterial_queue_m=arterial_queue_m(intersection_log, warmup_s),
                      vehicles=n, density_series=density_series(section_log))


def format_table(rows: list[tuple[str, RunMetrics]]) -> str:
    """A Markdown table of the five metrics (and N_v), one row per labelled run."""
    head = '| run | ' + ' | '.join(c[1] for c in TABLE_COLUMNS) + ' |'
    sep = '|---|' + '---:|' * len(TABLE_COLUMNS)
    lines = [head, sep]
    for label, m in rows:
        cells = []
        for key, _, digits in TABLE_COLUMNS:
            v = getattr(m, key)
            cells.append(f'{v:.{digits}f}' if isinstance(v, float) else str(v))
        lines.append(f'| {label} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)
