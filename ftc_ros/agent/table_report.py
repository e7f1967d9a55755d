"""What a Q-table has learnt: its evidence and its values, by density bin.

:func:`summarise` reads a :class:`ftc_ros.agent.qlearning.QTable` (no simulator, no ROS) into
a :class:`TableSummary`: how many states and state-action pairs it holds, how often the
pairs were tried, and per density bin of the state (the bin values of the table's spec,
veh/km over all lanes) the states, the tried pairs, their mean Q, the share of them whose Q
is exactly 0 and the share of states whose greedy choice is hold (action 0).
:func:`format_summary` prints it as Markdown; ``inspect_table`` is the command
(docs/AGENT.md, "Deployment on evidence").
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from .qlearning import QTable


@dataclass(frozen=True)
class DensityRow:
    """One density bin of :class:`TableSummary`.

    Attributes:
        density_veh_km: The bin's value (the state holds the nearest one), veh/km.
        states: Stored states in the bin.
        pairs: Their tried state-action pairs (at least one update).
        mean_q: Mean Q of those pairs (NaN without any).
        zero_q_share: Share of those pairs whose Q is exactly 0 (every reward 0).
        greedy_hold_share: Share of the states whose greedy choice over all actions is
            hold (action 0: limit held, meter off, no advice).
    """

    density_veh_km: float
    states: int
    pairs: int
    mean_q: float
    zero_q_share: float
    greedy_hold_share: float


@dataclass(frozen=True)
class TableSummary:
    """The evidence in a table (see the module docstring).

    Attributes:
        states: Stored states (at least one update).
        pairs: Tried state-action pairs.
        pairs_by_visits: Tried pairs by their update count n(x, a): {1: ..., 2: ...}.
        states_by_tried: States by how many actions were tried in them.
        by_density: One row per density bin that holds a state, in bin order.
    """

    states: int
    pairs: int
    pairs_by_visits: dict[int, int]
    states_by_tried: dict[int, int]
    by_density: tuple[DensityRow, ...]


def summarise(table: QTable) -> TableSummary:
    """The :class:`TableSummary` of ``table`` (read only)."""
    density_index = table.spec.state_fields.index('density_veh_km')
    bins = table.spec.state_values()[density_index]
    pairs_by_visits: Counter[int] = Counter()
    states_by_tried: Counter[int] = Counter()
    per_bin: dict[int, dict[str, list]] = {}
    for state in table.states():
        q, n = table.q_values(state), table.visits(state)
        tried = n > 0
        pairs_by_visits.update(int(v) for v in n[tried])
        states_by_tried[int(tried.sum())] += 1
        row = per_bin.setdefault(state[density_index], {'q': [], 'hold': []})
        row['q'].extend(float(v) for v in q[tried])
        row['hold'].append(int(np.argmax(q)) == 0)
    rows = []
    for index in sorted(per_bin):
        qs = np.asarray(per_bin[index]['q'])
        holds = per_bin[index]['hold']
        rows.append(DensityRow(
            density_veh_km=float(bins[index]), states=len(holds), pairs=int(qs.size),
            mean_q=float(qs.mean()) if qs.size else float('nan'),
            zero_q_share=float((qs == 0).mean()) if qs.size else float('nan'),
            greedy_hold_share=sum(holds) / len(holds)))
    return TableSummary(states=sum(states_by_tried.values()),
                        pairs=sum(pairs_by_visits.values()),
                        pairs_by_visits=dict(sorted(pairs_by_visits.items())),
                        states_by_tried=dict(sorted(states_by_tried.items())),
                        by_density=tuple(rows))


def format_summary(summary: TableSummary) -> str:
    """``summary`` as Markdown: the counts, then the table by density bin."""
    def counts(d: dict[int, int]) -> str:
        return ', '.join(f'{k}: {v}' for k, v in d.items()) or 'none'

    lines = [f'states: {summary.states}; tried pairs: {summary.pairs}',
             f'pairs by times tried: {counts(summary.pairs_by_visits)}',
             f'states by actions tried: {counts(summary.states_by_tried)}', '',
             '| density bin (veh/km) | states | tried pairs | mean Q | pairs with Q = 0 | '
             'greedy = hold |', '|---:|---:|---:|---:|---:|---:|']
    for r in summary.by_density:
        lines.append(f'| {r.density_veh_km:g} | {r.states} | {r.pairs} | {r.mean_q:.3f} | '
                     f'{100 * r.zero_q_share:.0f} % | {100 * r.greedy_hold_share:.0f} % |')
    return '\n'.join(lines)
