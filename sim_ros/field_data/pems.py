"""Caltrans PeMS "Station 5-Minute" text files, and the PeMS stations of a network.

A file holds one row per station and 5-minute interval, comma-separated, no header
(docs/FIELD_DATA.md has the column table): timestamp ``MM/DD/YYYY HH:MM:SS`` (the start
of the interval), station, district, freeway, direction (N/S/E/W), lane type (ML
mainline, OR on-ramp, FR off-ramp, ...), station length (mi), samples, % observed, total
flow (veh per 5 min, all lanes), average occupancy (fraction), average speed (mph), then
one group of 5 per lane: samples, flow (veh per 5 min), average occupancy, average speed
(mph), observed (1 or 0). Empty fields are allowed where PeMS leaves them empty (length,
flow, occupancy, speed, lane groups). Files may be gzip-compressed (``.gz``).

A :class:`StationMap` (a YAML file) names the station of the freeway entry and of every
on-ramp and off-ramp of a network's sections.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from datetime import datetime
import gzip
import math
from pathlib import Path
from typing import TextIO
import zlib

from ftc_contracts.config import Section, load_yaml

from ..network import NetworkSpec, load_network_spec
from .errors import FieldDataError, FieldFormatError

#: The station columns, in file order (1-based column = index + 1).
COLUMNS = ('timestamp', 'station', 'district', 'freeway', 'direction', 'lane_type',
           'station_length', 'samples', 'pct_observed', 'total_flow', 'avg_occupancy',
           'avg_speed')
#: The columns of each lane group, after :data:`COLUMNS`.
LANE_COLUMNS = ('samples', 'flow', 'avg_occupancy', 'avg_speed', 'observed')
TIMESTAMP_FORMAT = '%m/%d/%Y %H:%M:%S'
DIRECTIONS = ('N', 'S', 'E', 'W')
#: PeMS lane types: collector/distributor, conventional highway, freeway-freeway connector,
#: off-ramp, HOV, mainline, on-ramp.
LANE_TYPES = ('CD', 'CH', 'FF', 'FR', 'HV', 'ML', 'OR')
SAMPLE_S = 300  #: the length of one PeMS sample, s


@dataclass(frozen=True)
class LaneSample:
    """One lane of a 5-minute sample (None: the field was empty)."""

    samples: int | None
    flow_veh: float | None          #: vehicles in the 5 minutes
    occupancy: float | None         #: fraction of time occupied, 0-1
    speed_mph: float | None
    observed: bool | None           #: True: detector data, False: imputed


@dataclass(frozen=True)
class StationSample:
    """One row: a station's 5-minute sample (None: the field was empty)."""

    time: datetime                  #: start of the interval (local time)
    station: int
    district: int
    freeway: int
    direction: str
    lane_type: str
    length_mi: float | None
    samples: int
    observed_pct: float             #: % of the station's lane points observed (not imputed)
    flow_veh: float | None          #: vehicles in the 5 minutes, all lanes
    occupancy: float | None         #: mean over the lanes, fraction of time occupied, 0-1
    speed_mph: float | None
    lanes: tuple[LaneSample, ...] = ()


def _open(path: Path) -> TextIO:
    if path.suffix == '.gz':
        return gzip.open(path, 'rt', encoding='ascii', newline='')
    return path.open(encoding='ascii', newline='')


def _finite(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError('not finite')
    return value


def _one_of(options: tuple[str, ...]) -> Callable[[str], str]:
    def parse(text: str) -> str:
        if text not in options:
            raise ValueError(f'expected one of {", ".join(options)}')
        return text
    return parse


def _flow(text: str) -> float:
    value = _finite(text)
    if value < 0:
        raise ValueError('negative')
    return value


def _flag(text: str) -> bool:
    if text not in ('0', '1'):
        raise ValueError('expected 0 or 1')
    return text == '1'


def _timestamp(text: str) -> datetime:
    return datetime.strptime(text, TIMESTAMP_FORMAT)


_STATION_PARSERS = (_timestamp, int, int, int, _one_of(DIRECTIONS), _one_of(LANE_TYPES),
                    _finite, int, _finite, _flow, _finite, _finite)
_LANE_PARSERS = (int, _flow, _finite, _finite, _flag)
#: The station columns that may be empty (every lane column may).
_OPTIONAL = {'station_length', 'total_flow', 'avg_occupancy', 'avg_speed'}


def parse_row(text: str, file: str | Path = '<text>', line: int = 0) -> StationSample:
    """One row of a station 5-minute file; :class:`FieldFormatError` names the file, the
    line and the column of the first bad field."""
    fields = text.rstrip('\r\n').split(',')

    def value(col: int, name: str, parse: Callable, optional: bool):
        raw = fields[col].strip()
        if raw == '':
            if optional:
                return None
            raise FieldFormatError(file, line, col + 1, name, 'empty')
        try:
            return parse(raw)
        except ValueError as exc:
            raise FieldFormatError(file, line, col + 1, name, f'{raw!r}: {exc}') from None

    if len(fields) < len(COLUMNS):
        raise FieldFormatError(file, line, len(fields) + 1, COLUMNS[len(fields)],
                               f'missing: {len(fields)} columns, a row has at least '
                               f'{len(COLUMNS)}')
    extra = len(fields) - len(COLUMNS)
    if extra % len(LANE_COLUMNS):
        raise FieldFormatError(file, line, len(fields), 'lane group',
                               f'{extra} lane columns, not a multiple of {len(LANE_COLUMNS)}')
    station = [value(i, n, p, n in _OPTIONAL)
               for i, (n, p) in enumerate(zip(COLUMNS, _STATION_PARSERS))]
    lanes = []
    for start in range(len(COLUMNS), len(fields), len(LANE_COLUMNS)):
        group = fields[start:start + len(LANE_COLUMNS)]
        if all(not g.strip() for g in group):
            continue  # a lane the station does not have
        lane = len(lanes) + 1
        lanes.append(LaneSample(*(value(start + j, f'lane {lane} {n}', p, True)
                                  for j, (n, p) in enumerate(zip(LANE_COLUMNS, _LANE_PARSERS)))))
    if not 0 <= station[8] <= 100:
        raise FieldFormatError(file, line, 9, 'pct_observed', f'{station[8]!r} is not 0-100')
    return StationSample(*station, lanes=tuple(lanes))


def read_pems(paths: Iterable[str | Path], stations: Iterable[int] | None = None
              ) -> list[StationSample]:
    """The rows of station 5-minute files (plain or ``.gz``), in file order.

    With ``stations``, only those stations' rows are read (a real district file has
    thousands of stations; the others' rows are checked for their station column only).
    Raises :class:`FieldFormatError` at the first malformed row."""
    wanted = None if stations is None else {int(s) for s in stations}
    out = []
    for path in map(Path, paths):
        try:
            with _open(path) as f:
                for line, text in enumerate(f, start=1):
                    if not text.strip():
                        continue
                    if wanted is not None:
                        head = text.split(',', 2)
                        if len(head) < 3:
                            raise FieldFormatError(path, line, len(head) + 1,
                                                   COLUMNS[len(head)], 'missing')
                        try:
                            if int(head[1]) not in wanted:
                                continue
                        except ValueError:
                            raise FieldFormatError(path, line, 2, 'station',
                                                   f'{head[1]!r}: not an integer') from None
                    out.append(parse_row(text, path, line))
        except (OSError, EOFError, UnicodeDecodeError, zlib.error) as exc:
            raise FieldDataError(f'{path}: cannot read: {exc}') from exc
    return out


def _text(value) -> str:
    if value is None:
        return ''
    if isinstance(value, bool):
        return '1' if value else '0'
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return repr(value) if isinstance(value, float) else str(value)


def format_row(s: StationSample) -> str:
    """``s`` as one row of a station 5-minute file (no newline); :func:`parse_row` reads it
    back equal."""
    values = [s.time.strftime(TIMESTAMP_FORMAT), s.station, s.district, s.freeway,
              s.direction, s.lane_type, s.length_mi, s.samples, s.observed_pct, s.flow_veh,
              s.occupancy, s.speed_mph]
    for lane in s.lanes:
        values += [lane.samples, lane.flow_veh, lane.occupancy, lane.speed_mph, lane.observed]
    return ','.join(map(_text, values))


def write_pems(path: str | Path, samples: Iterable[StationSample]) -> None:
    """Write ``samples`` as a station 5-minute file (gzip-compressed for ``.gz``)."""
    path = Path(path)
    text = ''.join(format_row(s) + '\n' for s in samples)
    if path.suffix == '.gz':
        with gzip.open(path, 'wt', encoding='ascii', newline='') as f:
            f.write(text)
    else:
        path.write_text(text, encoding='ascii')


# -- The stations of a network --------------------------------------------------------------

#: The lane type of the station that counts each kind of element.
ELEMENT_LANE_TYPE = {'mainline_entry': 'ML', 'onramp': 'OR', 'offramp': 'FR'}


@dataclass(frozen=True)
class StationMap:
    """The PeMS station that counts each freeway element of a network.

    Attributes:
        network: The network's name (``config/networks.yaml``).
        mainline_entry: The mainline (ML) station at the freeway entry.
        onramps: Section -> its on-ramp (OR) station; None: not counted (the demand
            table's value is kept).
        offramps: Section -> its off-ramp (FR) station; None: not counted.
        source: The file it was read from.
    """

    network: str
    mainline_entry: int
    onramps: dict[int, int | None] = field(default_factory=dict)
    offramps: dict[int, int | None] = field(default_factory=dict)
    source: str = ''

    def named(self) -> list[tuple[int, str, int]]:
        """(station, kind, section) of every counted element: kind as in
        :data:`ELEMENT_LANE_TYPE`, section 0 for the mainline entry."""
        out = [(self.mainline_entry, 'mainline_entry', 0)]
        for kind, ramps in (('onramp', self.onramps), ('offramp', self.offramps)):
            out += [(st, kind, k) for k, st in sorted(ramps.items()) if st is not None]
        return out


def element_name(kind: str, section: int) -> str:
    """'mainline entry', 'on-ramp 2', 'off-ramp 3'."""
    if kind == 'mainline_entry':
        return 'mainline entry'
    return f'{"on" if kind == "onramp" else "off"}-ramp {section}'


def load_station_map(path: str | Path, spec: NetworkSpec | None = None,
                     networks_file: str | Path | None = None) -> StationMap:
    """Read a station map and check it against its network (``spec``, default the one it
    names in ``networks_file``, or in the shipped ``config/networks.yaml``): every section
    listed once, each of its on-ramp and off-ramp named (a station id, or ``null``: not
    counted), none where the network has no such ramp, no station twice. Errors name the
    file and key."""
    top = load_yaml(path)
    top.reject_unknown({'network', 'description', 'mainline_entry', 'sections'})
    network = top.string('network')
    spec = spec if spec is not None else load_network_spec(network, networks_file)
    if not spec.sections:
        raise top.error(f'network {network!r} has no freeway', 'network')
    ramps: dict[str, dict[int, int | None]] = {'onramp': {}, 'offramp': {}}
    seen: set[int] = set()
    for row in top.sections('sections'):
        row.reject_unknown({'section', 'onramp', 'offramp'})
        k = row.integer('section', min=1, max=len(spec.sections))
        if k in seen:
            raise row.error(f'section {k} given twice', 'section')
        seen.add(k)
        for kind, named in ramps.items():
            if getattr(spec.sections[k - 1], kind):
                if kind not in row:
                    raise row.error(f'no {kind} station (section {k} of network '
                                    f'{network!r} has one; null: not counted)')
                named[k] = _station(row, kind)
            elif row.raw(kind, None) is not None:
                raise row.error(f'section {k} of network {network!r} has no {kind}', kind)
    missing = [i for i in range(1, len(spec.sections) + 1) if i not in seen]
    if missing:
        raise top.error(f'no entry for section(s) {", ".join(map(str, missing))} of network '
                        f'{network!r}', 'sections')
    out = StationMap(network, _station(top, 'mainline_entry', optional=False),
                     ramps['onramp'], ramps['offramp'], str(path))
    stations = [st for st, _, _ in out.named()]
    twice = sorted({st for st in stations if stations.count(st) > 1})
    if twice:
        raise top.error(f'station(s) {", ".join(map(str, twice))} named for two elements')
    return out


def _station(s: Section, name: str, optional: bool = True) -> int | None:
    if optional and s.raw(name, None) is None:
        return None
    return s.integer(name, min=1)
