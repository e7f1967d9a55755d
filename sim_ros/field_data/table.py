"""Field data -> a demand table, the demand file that holds it, and a scenario's
``demand_source``.

:func:`field_demand` starts from a base table (``config/demand.yaml``) and replaces what
the field data give: the PeMS profile (:mod:`.profile`) becomes the table's ``profile``,
with its means over the window as the constant freeway input and off-ramp means (the
planner's s-bar); the turning counts (:mod:`.turning_counts`) replace the intersections'
turning table. The ramp terminals, and every element the field data do not count, keep the
base table's values. :func:`demand_yaml` writes the table in the format
:func:`sim_ros.demand.load_demand_table` reads.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from datetime import date
import math
from pathlib import Path

import yaml

from ftc_contracts.config import Section
from ftc_contracts.signals import APPROACHES, MOVEMENTS

from ..demand import DemandTable, Normal, check_table_covers, load_demand_table
from ..network import NetworkSpec, load_network_spec
from .errors import FieldDataError
from .pems import StationMap, load_station_map, read_pems
from .profile import Gap, ImportOptions, pems_profile
from .turning_counts import read_turning_counts, turning_table


@dataclass(frozen=True)
class FieldDemand:
    """A demand table made from field data, the days of its PeMS data and their gaps."""

    table: DemandTable
    days: tuple[date, ...] = ()
    gaps: tuple[Gap, ...] = ()


def _time_mean(series: Sequence[Normal]) -> Normal:
    """The mean flow of a profile series and the root-mean-square of its sds, veh/h."""
    return (math.fsum(m for m, _ in series) / len(series),
            math.sqrt(math.fsum(sd * sd for _, sd in series) / len(series)))


def field_demand(base: DemandTable, spec: NetworkSpec, *, pems: Sequence[str | Path] = (),
                 stations: StationMap | None = None, counts: str | Path | None = None,
                 options: ImportOptions = ImportOptions(), source: str = '') -> FieldDemand:
    """``base`` with what PeMS files (read for ``stations``) and a turning-count CSV give,
    for network ``spec``; the table is checked to cover the network."""
    if not pems and counts is None:
        raise FieldDataError('no field data: give PeMS files (with a station map) and/or a '
                             'turning-count CSV')
    if bool(pems) != (stations is not None):
        raise FieldDataError('PeMS files and a station map go together')
    if stations is not None and stations.network != spec.name:
        raise FieldDataError(f'{stations.source}: network {stations.network!r}, the demand '
                             f'is for {spec.name!r}')
    table, days, gaps = base, (), ()
    if pems:
        found = pems_profile(read_pems(pems, [st for st, _, _ in stations.named()]),
                             stations, options)
        prof = found.profile
        offramps = list(base.offramp_mean_veh_h)
        offramps += [0.0] * (len(spec.sections) - len(offramps))
        for k, series in prof.offramps.items():
            offramps[k - 1] = _time_mean(series)[0]
        table = replace(table, freeway_input=_time_mean(prof.freeway_input),
                        offramp_mean_veh_h=tuple(offramps), profile=prof)
        days, gaps = found.days, found.gaps
    if counts is not None:
        table = replace(table, intersections=turning_table(
            read_turning_counts(counts), spec.n_intersections, options.window_min,
            str(counts)))
    table = replace(table, source=source or table.source)
    check_table_covers(table, spec)
    return FieldDemand(table, days, gaps)


def _number(value: float) -> int | float:
    return int(value) if float(value).is_integer() else float(value)


def _pair(n: Normal) -> list[float]:
    return [round(float(n[0]), 3), round(float(n[1]), 3)]


def demand_yaml(table: DemandTable, header: Sequence[str] = ()) -> str:
    """``table`` as a demand file (flows rounded to 0.001 veh/h), after ``header`` as
    comment lines."""
    data: dict = {
        'freeway': {'input_veh_h': _pair(table.freeway_input),
                    'offramp_mean_veh_h': [round(v, 3) for v in table.offramp_mean_veh_h]},
        'ramp_terminal': [{'intersection': k, **{p: {o: _pair(v) for o, v in opts.items()}
                                                 for p, opts in points.items()}}
                          for k, points in sorted(table.terminals.items())],
        'intersections': [{'intersection': k, **{d: {m: _pair(row[d][m]) for m in MOVEMENTS}
                                                 for d in APPROACHES}}
                          for k, row in sorted(table.intersections.items())]}
    prof = table.profile
    if prof is not None:
        data['profile'] = {
            'interval_s': _number(prof.interval_s), 'start_time': prof.start_time,
            'freeway_input_veh_h': [_pair(n) for n in prof.freeway_input],
            **{kind: [{'section': k, 'veh_h': [_pair(n) for n in series]}
                      for k, series in sorted(ramps.items())]
               for kind, ramps in (('offramps', prof.offramps), ('onramps', prof.onramps))
               if ramps}}
    comments = ''.join(f'# {line}\n' if line else '#\n' for line in header)
    return comments + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=99)


# -- A scenario's demand source ----------------------------------------------------------------

@dataclass(frozen=True)
class DemandSource:
    """Where a scenario's demand comes from instead of ``config/demand.yaml``: a demand
    file, or field data imported when the run starts. Paths are absolute (resolved against
    the folder of the scenario file).

    Attributes:
        file: A demand file (``import_demand``'s output); excludes the others.
        pems: PeMS station 5-minute files (with ``mapping``).
        mapping: The station map of the PeMS files.
        counts: A turning-count CSV.
        base: The table the field data amend; None: the shipped ``demand.yaml``.
        options: The window, interval and gap threshold.
    """

    file: Path | None = None
    pems: tuple[Path, ...] = ()
    mapping: Path | None = None
    counts: Path | None = None
    base: Path | None = None
    options: ImportOptions = field(default_factory=ImportOptions)

    def paths(self) -> list[Path | None]:
        """Every file slot of the source, in a fixed order (None: not given): the demand
        file, the PeMS files, the station map, the counts, the base table."""
        return [self.file, *self.pems, self.mapping, self.counts, self.base]


_OPTION_KEYS = {'start_time', 'end_time', 'interval_s', 'min_observed_pct'}


def read_demand_source(s: Section, folder: Path) -> DemandSource:
    """A scenario's ``demand_source`` section; relative paths are taken from ``folder``."""
    s.reject_unknown({'file', 'pems', 'mapping', 'counts', 'base'} | _OPTION_KEYS)

    def path(name: str, given: str | None = None) -> Path | None:
        """The file of key ``name`` (``given``: one name of its list), which must exist."""
        if given is None and name not in s:
            return None
        found = folder / (s.string(name) if given is None else given)
        if not found.is_file():
            raise s.error(f'{found}: no such file', name)
        return found

    if 'file' in s:
        others = sorted(set(s.keys()) - {'file'})
        if others:
            raise s.error(f'a demand file excludes {", ".join(others)}', 'file')
        return DemandSource(file=path('file'))
    raw = s.raw('pems', [])
    names = [raw] if isinstance(raw, str) else raw
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise s.error(f'expected a file name or a list of them, got {raw!r}', 'pems')
    if bool(names) != ('mapping' in s):
        raise s.error('PeMS files and their station map go together', 'mapping')
    if not names and 'counts' not in s:
        raise s.error('names no demand: give file, pems + mapping, and/or counts')
    for name in ('start_time', 'end_time'):
        if name in s and not isinstance(s.raw(name), str):
            raise s.error(f"write the time of day in quotes, e.g. '07:00' (got "
                          f"{s.raw(name)!r})", name)
    kwargs = {n: s.raw(n) for n in _OPTION_KEYS if n in s}
    if 'interval_s' in kwargs:
        kwargs['interval_s'] = s.integer('interval_s', min=1)
    if 'min_observed_pct' in kwargs:
        kwargs['min_observed_pct'] = s.number('min_observed_pct', min=0, max=100)
    try:
        options = ImportOptions(**kwargs)
    except ValueError as exc:
        raise s.error(str(exc)) from None
    return DemandSource(pems=tuple(path('pems', n) for n in names), mapping=path('mapping'),
                        counts=path('counts'), base=path('base'), options=options)


def load_source(source: DemandSource, network: str,
                networks_file: Path | None = None) -> FieldDemand:
    """The demand table of ``source`` for network ``network`` of ``networks_file`` (None:
    the shipped ``networks.yaml``), read now."""
    if source.file is not None:
        return FieldDemand(load_demand_table(source.file))
    spec = load_network_spec(network, networks_file)
    stations = (load_station_map(source.mapping, spec) if source.mapping is not None
                else None)
    base = load_demand_table(source.base)
    parts = [str(p) for p in (*source.pems, source.counts) if p is not None]
    return field_demand(base, spec, pems=source.pems, stations=stations,
                        counts=source.counts, options=source.options,
                        source=' + '.join(parts))
