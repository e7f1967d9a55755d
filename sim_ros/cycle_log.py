"""The control cycles of a run as a table: what the sections read and what the controller
commanded (``run_scenario --cycle-log DIR``).

One row per control cycle, written as CSV:

- ``t_s``: simulated time at the end of the cycle whose readings the controller saw, s;
- per section i (its index, 1-based in ``config/networks.yaml`` order):
  ``density_i_veh_km`` (mean over the cycle, every lane of the section's freeway edges,
  auxiliary lanes included), ``closed_lanes_i``, and
  the commands for the next cycle, ``speed_limit_i_kmh``, ``ramp_red_i_s`` and
  ``lc_advice_i`` (1/0);
- ``incident_lc_advice`` (1/0), ``upstream_speed_kmh`` (v0) and ``upstream_length_m`` (L0;
  blank: the whole zone).

A blank command cell means the controller left that command unchanged (None).
"""
from __future__ import annotations

import csv
from pathlib import Path
from typing import Sequence

from ftc_contracts.control import Commands


def _cell(value) -> str:
    if value is None:
        return ''
    if isinstance(value, bool):
        return '1' if value else '0'
    return f'{value:g}' if isinstance(value, float) else str(value)


class CycleLog:
    """Collects the rows; :meth:`record` is a ``RunHooks.on_commands`` hook."""

    def __init__(self) -> None:
        self.rows: list[dict[str, str]] = []

    def record(self, time_s: float, sections: Sequence, commands: Commands) -> None:
        """One cycle: its readings (``SectionReading``, in section order) and the commands
        the controller answered with."""
        row = {'t_s': _cell(float(time_s))}
        for r in sections:
            i = r.index
            c = commands.sections.get(r.index)
            row[f'density_{i}_veh_km'] = f'{r.density_veh_km:.1f}'
            row[f'closed_lanes_{i}'] = str(r.closed_lanes)
            row[f'speed_limit_{i}_kmh'] = _cell(c.speed_limit_kmh if c else None)
            row[f'ramp_red_{i}_s'] = _cell(c.ramp_red_s if c else None)
            row[f'lc_advice_{i}'] = _cell(c.lc_advice if c else None)
        row['incident_lc_advice'] = _cell(commands.incident_lc_advice)
        row['upstream_speed_kmh'] = _cell(commands.upstream_speed_kmh)
        row['upstream_length_m'] = _cell(commands.upstream_length_m)
        self.rows.append(row)

    def write_csv(self, path: Path) -> Path:
        """Write the rows to ``path`` (CSV with a header); returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fields = list(self.rows[0]) if self.rows else ['t_s']
        with path.open('w', newline='') as f:
            writer = csv.DictWriter(f, fieldnames=fields)
            writer.writeheader()
            writer.writerows(self.rows)
        return path
