"""Turning-movement counts: a CSV of 15-minute counts -> the arterial turning table.

The CSV has a header and one row per intersection, approach, movement and 15 minutes
(docs/FIELD_DATA.md)::

    intersection,approach,movement,interval_start,count
    1,S,L,2019-04-02 07:00,18

``intersection`` is the network's index (1..K, north to south); ``approach`` the direction
of travel (S southbound, N northbound, E eastbound, W westbound, as in
``config/demand.yaml``); ``movement`` L, T or R; ``interval_start`` ``YYYY-MM-DD HH:MM`` on
the 15-minute grid; ``count`` the vehicles counted in the 15 minutes. The table holds, for
every movement, the mean and sample sd of its counts as hourly flows (4 x count, veh/h)
over every interval of the window, all days together.
"""
from __future__ import annotations

from collections.abc import Iterable
import csv
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from ftc_contracts.signals import APPROACHES, MOVEMENTS

from ..demand import Normal
from .errors import FieldDataError, FieldFormatError, MissingDataError
from .profile import clock, mean_sd

COLUMNS = ('intersection', 'approach', 'movement', 'interval_start', 'count')
COUNT_INTERVAL_S = 900          #: the length of one count, s
START_FORMAT = '%Y-%m-%d %H:%M'


@dataclass(frozen=True)
class TurningCount:
    """One movement's count over 15 minutes."""

    intersection: int
    approach: str           #: direction of travel: one of APPROACHES
    movement: str           #: 'l', 't' or 'r'
    start: datetime         #: start of the 15 minutes
    count: int              #: vehicles


def _parse(fields: list[str], path: Path, line: int) -> TurningCount:
    def bad(col: int, message: str) -> FieldFormatError:
        return FieldFormatError(path, line, col + 1, COLUMNS[col],
                                f'{fields[col]!r}: {message}')

    try:
        k = int(fields[0])
    except ValueError:
        raise bad(0, 'not an integer') from None
    if k < 1:
        raise bad(0, 'intersections are numbered from 1')
    approach = fields[1].strip().upper()
    if approach not in APPROACHES:
        raise bad(1, f'expected one of {", ".join(APPROACHES)}')
    movement = fields[2].strip().lower()
    if movement not in MOVEMENTS:
        raise bad(2, 'expected one of L, T, R')
    try:
        start = datetime.strptime(fields[3].strip(), START_FORMAT)
    except ValueError:
        raise bad(3, 'expected YYYY-MM-DD HH:MM') from None
    if start.minute % 15:
        raise bad(3, 'not on the 15-minute grid')
    try:
        count = int(fields[4])
    except ValueError:
        raise bad(4, 'not an integer') from None
    if count < 0:
        raise bad(4, 'negative')
    return TurningCount(k, approach, movement, start, count)


def read_turning_counts(path: str | Path) -> list[TurningCount]:
    """The counts of a turning-count CSV; :class:`FieldFormatError` names the file, line and
    column of a malformed row, or of a second count of the same movement and interval."""
    path = Path(path)
    out: list[TurningCount] = []
    first: dict[tuple, int] = {}
    try:
        with path.open(encoding='utf-8', newline='') as f:
            rows = csv.reader(f)
            header = next(rows, None)
            if header is None or [h.strip().lower() for h in header] != list(COLUMNS):
                raise FieldDataError(f'{path}:1: the header must be {",".join(COLUMNS)}, got '
                                     f'{",".join(header or [])!r}')
            for fields in rows:
                line = rows.line_num
                if not any(x.strip() for x in fields):
                    continue
                if len(fields) != len(COLUMNS):
                    col = min(len(fields), len(COLUMNS) - 1)
                    raise FieldFormatError(path, line, col + 1, COLUMNS[col],
                                           f'{len(fields)} columns, a row has '
                                           f'{len(COLUMNS)}')
                c = _parse(fields, path, line)
                key = (c.intersection, c.approach, c.movement, c.start)
                if key in first:
                    raise FieldFormatError(path, line, 4, 'interval_start',
                                           f'a second count of this movement (the first on '
                                           f'line {first[key]})')
                first[key] = line
                out.append(c)
    except (OSError, UnicodeDecodeError) as exc:
        raise FieldDataError(f'{path}: cannot read: {exc}') from exc
    return out


def write_turning_counts(path: str | Path, counts: Iterable[TurningCount]) -> None:
    """Write ``counts`` as a turning-count CSV (:func:`read_turning_counts` reads it back)."""
    lines = [','.join(COLUMNS)]
    lines += [f'{c.intersection},{c.approach},{c.movement.upper()},'
              f'{c.start.strftime(START_FORMAT)},{c.count}' for c in counts]
    Path(path).write_text('\n'.join(lines) + '\n', encoding='utf-8')


def turning_table(counts: Iterable[TurningCount], n_intersections: int,
                  window_min: tuple[int, int] = (0, 24 * 60), source: str = ''
                  ) -> dict[int, dict[str, dict[str, Normal]]]:
    """Intersection -> approach -> movement -> (mean, sd) flow, veh/h, from the counts that
    start in the window (minutes after midnight).

    Every movement of intersections 1..``n_intersections`` needs a count in every interval
    that any count of the window has: :class:`MissingDataError` names those without."""
    start, end = window_min
    where = f'{source}: ' if source else ''
    by_key: dict[tuple[int, str, str], dict[datetime, int]] = {}
    for c in counts:
        if c.intersection > n_intersections:
            raise FieldDataError(f'{where}intersection {c.intersection}: the network has '
                                 f'{n_intersections}')
        if start <= c.start.hour * 60 + c.start.minute < end:
            by_key.setdefault((c.intersection, c.approach, c.movement), {})[c.start] = c.count
    starts = sorted({t for by_start in by_key.values() for t in by_start})
    if not starts:
        raise MissingDataError(f'{where}no counts between {clock(start)} and {clock(end)}')
    missing = []
    for k in range(1, n_intersections + 1):
        for d in APPROACHES:
            for m in MOVEMENTS:
                have = by_key.get((k, d, m), {})
                absent = [t.strftime(START_FORMAT) for t in starts if t not in have]
                if absent:
                    what = ('no counts' if not have else ', '.join(absent))
                    missing.append(f'intersection {k} {d} {m.upper()}: {what}')
    if missing:
        raise MissingDataError(f'{where}missing turning counts: {"; ".join(missing)}')
    per_hour = 3600 / COUNT_INTERVAL_S
    return {k: {d: {m: mean_sd([per_hour * v for v in by_key[(k, d, m)].values()])
                    for m in MOVEMENTS} for d in APPROACHES}
            for k in range(1, n_intersections + 1)}
