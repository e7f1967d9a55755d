"""The freeway's speed field: mean speed per mainline edge per minute, the data of a
time-space diagram (docs/CORRIDOR.md). Units: time s, position m, speed km/h.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math

from ..network import Layout

#: Width of a time bin of the speed field, s.
BIN_S = 60.0


@dataclass(frozen=True)
class SpeedField:
    """Vehicle-weighted mean speed per freeway mainline edge and time bin.

    Attributes:
        edges: The mainline edges, upstream first.
        start_m: Where each edge starts along the freeway (0 at the entry), m.
        length_m: Each edge's length, m.
        bin_s: Width of a time bin, s; bin b covers [b bin_s, (b + 1) bin_s).
        speed_kmh: ``speed_kmh[b][e]``, km/h; NaN where the edge was empty all bin long.
        marks: Positions along the freeway, m, by kind: 'offramp' (diverges), 'onramp'
            (merges), 'incident' (the incident stretch's start).
    """

    edges: tuple[str, ...]
    start_m: tuple[float, ...]
    length_m: tuple[float, ...]
    bin_s: float
    speed_kmh: tuple[tuple[float, ...], ...]
    marks: dict[str, tuple[float, ...]] = field(default_factory=dict)

    def as_dict(self) -> dict:
        """Plain JSON-ready values (NaN as None)."""
        return dict(edges=list(self.edges), start_m=list(self.start_m),
                    length_m=list(self.length_m), bin_s=self.bin_s,
                    speed_kmh=[[None if math.isnan(v) else round(v, 2) for v in row]
                               for row in self.speed_kmh],
                    marks={k: list(v) for k, v in self.marks.items()})

    @classmethod
    def from_dict(cls, d: dict) -> SpeedField:
        return cls(tuple(d['edges']), tuple(d['start_m']), tuple(d['length_m']),
                   float(d['bin_s']),
                   tuple(tuple(math.nan if v is None else float(v) for v in row)
                         for row in d['speed_kmh']),
                   {k: tuple(v) for k, v in d.get('marks', {}).items()})


class EdgeSpeeds:
    """Records the speed field, once a simulated second."""

    def __init__(self, layout: Layout, bin_s: float = BIN_S):
        self._layout = layout
        self.edges = tuple(layout.mainline_edges())
        self.bin_s = bin_s
        self._rows: list[tuple[float, ...]] = []
        self._sum = [0.0] * len(self.edges)
        self._n = [0] * len(self.edges)
        self._bin = 0

    def start(self, ls) -> None:
        lengths = [ls.lane.getLength(f'{e}_0') for e in self.edges]
        starts, x = [], 0.0
        for length in lengths:
            starts.append(x)
            x += length
        self._start_m, self._length_m = tuple(starts), tuple(lengths)
        at = dict(zip(self.edges, starts))
        lay = self._layout
        marks = {'offramp': tuple(at[s.edges[1]] for s in lay.sections
                                  if s.offramp and len(s.edges) > 1 and s.edges[1] in at),
                 'onramp': tuple(at[s.merge_edge] for s in lay.sections
                                 if s.merge_edge in at)}
        if lay.incident_section is not None:
            edge = lay.sections[lay.incident_section - 1].incident_edge
            if edge in at:
                marks['incident'] = (at[edge],)
        self._marks = marks

    def on_second(self, ls, now: float) -> None:
        b = int((now - 1e-9) // self.bin_s)
        while b > self._bin:
            self._close_bin()
        edge = ls.edge
        for j, e in enumerate(self.edges):
            n = edge.getLastStepVehicleNumber(e)
            if n:
                self._sum[j] += edge.getLastStepMeanSpeed(e) * n
                self._n[j] += n

    def _close_bin(self) -> None:
        self._rows.append(tuple(s / n * 3.6 if n else math.nan
                                for s, n in zip(self._sum, self._n)))
        self._sum = [0.0] * len(self.edges)
        self._n = [0] * len(self.edges)
        self._bin += 1

    def speed_field(self) -> SpeedField:
        """The speed field so far (the bin under way included)."""
        rows = list(self._rows)
        if any(self._n):
            rows.append(tuple(s / n * 3.6 if n else math.nan
                              for s, n in zip(self._sum, self._n)))
        return SpeedField(self.edges, self._start_m, self._length_m, self.bin_s,
                          tuple(rows), self._marks)
