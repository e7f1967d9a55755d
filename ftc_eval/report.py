"""The paper's tables from evaluation records: mean, 95 % CI, % change vs no control.

Per scenario and controller, over the seeds that ran successfully: the mean of each of
T_t (min), stops, E (g/veh/km), w_o (m), w_a (m) (and N_v, the mainline trips counted,
'waiting', the vehicles still waiting to be inserted at the end of the run, a queue no
metric sees, and w_o and w_a over the demand window alone where the records hold their
queue series), the half-width of its 95 %
confidence interval ``t_{0.975, n-1} s / sqrt(n)`` (Student t; NaN with one seed), and the
change of the mean against 'none' in %, negative = lower = better for every metric
(``100 (x - x_none) / x_none``; NaN when x_none is 0 or missing).  Since every controller
of a seed meets the same demand draw, each metric also gets its paired difference against
'none': the mean and 95 % half-width of ``x_seed - x_none,seed`` over the seeds both ran,
which is the sharper test of a change.  The paper's own numbers
(Yuan & Ioannou, Tables II-V: 10 VISSIM runs on the real I-710) are printed beside ours for
reference only: different simulator, network and demand.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
import csv
import io
import math

from ftc_contracts import files
from sim_ros.metrics import window_queues

#: (record key, column title, decimals)
METRICS = (('travel_time_min', 'T_t (min)', 2), ('stops', 'stops', 2),
           ('co2_g_per_veh_km', 'E (g/veh/km)', 1), ('onramp_queue_m', 'w_o (m)', 1),
           ('arterial_queue_m', 'w_a (m)', 1))
#: The corridor's totals over the complete cohort (every vehicle scheduled to enter in the
#: measurement window; not in the paper's tables): TTS and delay (veh-h), delay by vehicle
#: class, queue-style stops per mainline trip, completed and unfinished trips, teleports.
CLASS_LABELS = (('mainline', 'mainline'), ('entry_offramp', 'entry to off-ramp'),
                ('onramp', 'on-ramp origin'), ('arterial', 'arterial'))
TOTALS = ((('tts_veh_h', 'TTS (veh-h)', 1), ('delay_veh_h', 'delay (veh-h)', 1))
          + tuple((f'delay_{k}_veh_h', f'delay {label} (veh-h)', 1) for k, label in CLASS_LABELS)
          + (('queue_stops', 'queue stops', 2), ('completed', 'completed', 0),
             ('unfinished', 'unfinished', 0), ('teleports', 'teleports', 0)))
#: Extra column (not in the paper's tables): mainline trips counted.
COUNT = ('vehicles', 'N_v', 0)
#: Extra column: vehicles still waiting to be inserted at the end (the run record's
#: ``pending_at_end``; a backlog at an entrance that no metric counts).
WAITING = ('pending_at_end', 'waiting', 0)
EXTRA = (COUNT, WAITING)
#: w_o and w_a over the demand window alone: the control cycles that end after the warm-up
#: and by the demand's end, the cool-down left out (the period the paper's runs measure),
#: from the record's ``queue_series`` (:func:`sim_ros.metrics.window_queues`). A scenario
#: has them only where every one of its records holds its series (:func:`summarise`).
WINDOW = (('onramp_queue_demand_m', 'w_o demand (m)', 1),
          ('arterial_queue_demand_m', 'w_a demand (m)', 1))

#: The paper's Tables II-V (VISSIM, I-710): scenario -> controller -> (T_t, stops, E, w_o, w_a).
#: It has no ALINEA-only row.
PAPER = {
    'moderate': {'none': (10.2, 0.3, 200.5, 0, 11.2), 'feedback': (10.2, 0.2, 199.8, 0, 11.9),
                 'ql_uncoordinated': (10.2, 0.2, 199.4, 0, 12.5),
                 'ql_coordinated': (10.2, 0.2, 200.0, 0, 11.6)},
    'moderate_incident': {'none': (12.3, 0.7, 212.7, 0, 14.5),
                          'feedback': (11.4, 0.5, 209.0, 13.1, 11.7),
                          'ql_uncoordinated': (11.3, 0.5, 208.1, 15.9, 11.6),
                          'ql_coordinated': (10.8, 0.3, 203.2, 16.4, 11.7)},
    'high': {'none': (12.0, 2.1, 241.7, 25.3, 49.6), 'feedback': (11.7, 1.6, 233.7, 30.2, 49.3),
             'ql_uncoordinated': (11.6, 1.7, 232.5, 44.1, 47.8),
             'ql_coordinated': (11.3, 1.4, 225.5, 40.8, 45.6)},
    'high_incident': {'none': (14.1, 4.9, 262.4, 33.0, 56.7),
                      'feedback': (13.0, 2.9, 253.0, 35.9, 55.2),
                      'ql_uncoordinated': (13.3, 3.2, 254.2, 48.7, 51.0),
                      'ql_coordinated': (12.4, 2.4, 245.3, 47.0, 47.5)},
}
#: ``high_recurrent`` is the paper's high scenario where our merges break down
#: (config/scenarios.yaml), so it is set beside the paper's Table IV.
PAPER['high_recurrent'] = PAPER['high']
PAPER_TABLE = {'moderate': 'II', 'moderate_incident': 'III', 'high': 'IV',
               'high_recurrent': 'IV', 'high_incident': 'V'}
PAPER_NOTE = ('The paper\'s numbers (Yuan & Ioannou, Tables II-V) come from VISSIM on the '
              'real I-710 with field demand, averaged over 10 runs; ours come from SUMO 1.28 '
              'on a synthetic corridor of the same shape, with synthetic demand unless the '
              'scenario\'s demand_source names field data (docs/CORRIDOR.md, '
              'docs/FIELD_DATA.md). Only the direction and rough size of the changes compare, '
              'not the absolute values.')

# Student t quantiles t_{0.975, df}, df = 1..30.
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
         2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
         2.060, 2.056, 2.052, 2.048, 2.045, 2.042)


def t975(df: int) -> float:
    """Two-sided 95 % Student t quantile for ``df`` >= 1 degrees of freedom."""
    if df < 1:
        raise ValueError(f'df must be >= 1, got {df}')
    if df <= len(_T975):
        return _T975[df - 1]
    z = 1.959964  # Cornish-Fisher expansion, error < 1e-3 beyond df = 30
    return z + (z ** 3 + z) / (4 * df) + (5 * z ** 5 + 16 * z ** 3 + 3 * z) / (96 * df ** 2)


def mean_ci(values: Sequence[float]) -> tuple[float, float, int]:
    """(mean, 95 % CI half-width, n) over the finite values (NaN half-width for n < 2)."""
    xs = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    n = len(xs)
    if n == 0:
        return math.nan, math.nan, 0
    m = sum(xs) / n
    if n < 2:
        return m, math.nan, n
    s = math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1))
    return m, t975(n - 1) * s / math.sqrt(n), n


def pct_change(value: float, reference: float) -> float:
    """100 (value - reference) / reference, %; NaN when the reference is 0 or not finite."""
    if not (math.isfinite(value) and math.isfinite(reference)) or reference == 0:
        return math.nan
    return 100.0 * (value - reference) / reference


#: T_e (min): the mainline trips' mean time from their scheduled entry to their exit, the
#: mainline class's TTS over N_v. T_t starts where a vehicle leaves the insertion stretch
#: for the upstream zone (``sim_ros.metrics``), so a queue that reaches back past the zone's
#: start, and the wait to be inserted, fall outside it; T_e counts them. Derived from the
#: record, and defined only for a complete cohort (no unfinished trip), where the mainline
#: class and N_v are the same vehicles.
ENTRY_KEY = 'mainline_trip_min'


def metric_value(metrics: Mapping, key: str) -> float:
    """A metric of a run record, the per-class delays and :data:`ENTRY_KEY` included (NaN
    when absent)."""
    if key in metrics:
        return metrics[key]
    if key == ENTRY_KEY:
        tts = metrics.get('tts_by_class_veh_h', {}).get('mainline', math.nan)
        n = metrics.get('vehicles', 0)
        if not n or metrics.get('unfinished', 0):
            return math.nan
        return 60.0 * tts / n
    for cls, _ in CLASS_LABELS:
        if key == f'delay_{cls}_veh_h':
            return metrics.get('delay_by_class_veh_h', {}).get(cls, math.nan)
    return math.nan


def demand_queues(record: Mapping) -> tuple[float, float]:
    """A run record's (w_o, w_a) in m over its demand window (:data:`WINDOW`; NaN, NaN
    without its queue series)."""
    series = record.get('queue_series')
    if not series or 'warmup_s_used' not in record or 'duration_s_used' not in record:
        return math.nan, math.nan
    return window_queues(series, float(record['warmup_s_used']),
                         float(record['duration_s_used']))


def summarise(records: Sequence[dict]) -> dict[str, dict[str, dict]]:
    """scenario -> controller -> {metric: {mean, ci95, n, pct_vs_none, paired_vs_none},
    seeds: [...]}; ``paired_vs_none`` = {mean, ci95, n} of the per-seed differences against
    'none' over the seeds both ran (absent without a 'none' row); ``pct_vs_none`` compares
    the two means as the table shows them, each over its own seeds. The :data:`WINDOW`
    metrics are there only for a scenario whose records all hold their queue series.

    Only successful records count (a seed's last record, if one is given twice); scenarios
    and controllers keep the records' order.
    """
    out: dict[str, dict[str, dict]] = {}
    for r in records:
        if r.get('status') != 'ok':
            continue
        row = out.setdefault(r['scenario'], {}).setdefault(r['controller'], {'seeds': []})
        if r['seed'] not in row['seeds']:
            row['seeds'].append(r['seed'])
        values = row.setdefault('_values', {})
        for key, _, _ in METRICS + TOTALS + (COUNT,):
            values.setdefault(key, {})[r['seed']] = metric_value(r['metrics'], key)
        values.setdefault(WAITING[0], {})[r['seed']] = float(r.get(WAITING[0], math.nan))
        for (key, _, _), value in zip(WINDOW, demand_queues(r)):
            values.setdefault(key, {})[r['seed']] = value
    for scenario, rows in out.items():
        by_seed = {controller: row.pop('_values') for controller, row in rows.items()}
        for controller, row in rows.items():
            for key, _, _ in METRICS + TOTALS + EXTRA + WINDOW:
                m, ci, n = mean_ci(list(by_seed[controller][key].values()))
                row[key] = dict(mean=m, ci95=ci, n=n)
        if not all(row[key]['n'] == len(row['seeds']) for row in rows.values()
                   for key, _, _ in WINDOW):
            for row in rows.values():   # some records hold no series: the columns would mix
                for key, _, _ in WINDOW:
                    del row[key]
        base = rows.get('none')
        for controller, row in rows.items():
            for key, _, _ in METRICS + TOTALS + EXTRA + _window(rows):
                ref = base[key]['mean'] if base else math.nan
                row[key]['pct_vs_none'] = pct_change(row[key]['mean'], ref)
                if base is not None:
                    mine, ref_seeds = by_seed[controller][key], by_seed['none'][key]
                    m, ci, n = mean_ci([mine[s] - ref_seeds[s] for s in mine
                                        if s in ref_seeds])
                    row[key]['paired_vs_none'] = dict(mean=m, ci95=ci, n=n)
    return out


def _fmt(x: float, digits: int) -> str:
    return '-' if not math.isfinite(x) else f'{x:.{digits}f}'


def shown_pct(stat: dict, reference: dict | None, digits: int) -> float:
    """``stat``'s % vs none as the tables and plots show it: NaN when no control's mean
    shows as 0 at ``digits`` (a change against 0.004 m of queue says nothing)."""
    if reference is None or not abs(reference['mean']) >= 0.5 * 10 ** -digits:
        return math.nan
    return stat['pct_vs_none']


def _cell(stat: dict, digits: int, controller: str, reference: dict | None) -> str:
    """``mean ± ci (% vs none)``; the % is left out where :func:`shown_pct` gives none."""
    text = _fmt(stat['mean'], digits)
    if math.isfinite(stat['ci95']):
        text += f' ± {_fmt(stat["ci95"], digits)}'
    pct = shown_pct(stat, reference, digits)
    if controller != 'none' and math.isfinite(pct):
        text += f' ({pct:+.0f} %)'
    return text


def _paper_cell(value: float, base: float | None, controller: str) -> str:
    text = f'{value:g}'
    if controller != 'none' and base:
        text += f' ({100 * (value - base) / base:+.0f} %)'
    return text


def _paired_lines(rows: Mapping[str, dict], columns: tuple = METRICS) -> list[str]:
    """The paired-difference table of one scenario (controller - none, per seed)."""
    others = [(c, row) for c, row in rows.items()
              if c != 'none' and 'paired_vs_none' in row[METRICS[0][0]]]
    if not others:
        return []
    lines = ['', 'Paired by seed, controller - none (mean ± 95 % half-width of the per-seed '
             'differences, in the metric\'s unit; an interval that excludes 0 is a change '
             'beyond the noise):', '',
             '| controller | seeds | ' + ' | '.join(t for _, t, _ in columns) + ' |',
             '|---|---:|' + '---:|' * len(columns)]
    for controller, row in others:
        cells = []
        for key, _, d in columns:
            st = row[key]['paired_vs_none']
            text = f'{st["mean"]:+.{d}f}' if math.isfinite(st['mean']) else '-'
            if math.isfinite(st['ci95']):
                text += f' ± {_fmt(st["ci95"], d)}'
            cells.append(text)
        n = row[METRICS[0][0]]['paired_vs_none']['n']
        lines.append(f'| {controller} | {n} | ' + ' | '.join(cells) + ' |')
    return lines


def markdown(summary: Mapping[str, Mapping[str, dict]], *,
             descriptions: Mapping[str, str] | None = None, paper: bool = True) -> str:
    """One Markdown section per scenario: ours (mean ± 95 % CI (% vs none)), then the
    paper's where the scenario is one of the paper's (``paper`` False: never, e.g. on a
    corridor of one's own whose scenarios take the paper's names)."""
    parts = []
    for scenario, rows in summary.items():
        title = f'### {scenario}'
        if descriptions and scenario in descriptions:
            title += f': {descriptions[scenario]}'
        shown = METRICS + _window(rows)
        lines = [title, '',
                 '| controller | seeds | ' + ' | '.join(t for _, t, _ in shown + EXTRA)
                 + ' |',
                 '|---|---:|' + '---:|' * (len(shown) + len(EXTRA))]
        for controller, row in rows.items():
            base = rows.get('none')
            cells = [_cell(row[k], d, controller, base[k] if base else None)
                     for k, _, d in shown]
            cells += [_fmt(row[key]['mean'], 0) for key, _, _ in EXTRA]
            lines.append(f'| {controller} | {len(row["seeds"])} | ' + ' | '.join(cells) + ' |')
        lines += _paired_lines(rows, shown)
        unfinished = any(row['unfinished']['mean'] > 0 for row in rows.values())
        lines += ['', 'Every vehicle of the measurement window counted (the complete cohort; '
                  'TTS and delay in veh-h' + (
                      "; a vehicle unfinished when the run ended, in the network or waiting "
                      "to enter, counts until the run's end: a longer cooldown_max_s lets "
                      'each finish its trip' if unfinished else '') + '):', '',
                  '| controller | seeds | ' + ' | '.join(t for _, t, _ in TOTALS) + ' |',
                  '|---|---:|' + '---:|' * len(TOTALS)]
        for controller, row in rows.items():
            base = rows.get('none')
            cells = [_cell(row[k], d, controller, base[k] if base else None)
                     for k, _, d in TOTALS]
            lines.append(f'| {controller} | {len(row["seeds"])} | ' + ' | '.join(cells) + ' |')
        lines += _paired_lines(rows, TOTALS)
        rows_of_paper = PAPER.get(scenario) if paper else None
        if rows_of_paper:
            lines += ['', f'Paper, Table {PAPER_TABLE[scenario]} (VISSIM, I-710, 10 runs; '
                      '% computed from its printed means; for reference only):', '',
                      '| controller | ' + ' | '.join(t for _, t, _ in METRICS) + ' |',
                      '|---|' + '---:|' * len(METRICS)]
            base = rows_of_paper['none']
            for controller, vals in rows_of_paper.items():
                lines.append(f'| {controller} | ' + ' | '.join(
                    _paper_cell(v, b, controller) for v, b in zip(vals, base)) + ' |')
        parts.append('\n'.join(lines))
    window = any(_window(rows) for rows in summary.values())
    return ('Mean ± 95 % confidence half-width (Student t over the seeds) and, in brackets, '
            'the change of the mean against no control (negative = lower). N_v: the '
            'mainline trips counted; waiting: the vehicles still waiting to be inserted when '
            'the run ends, a queue at an entrance that no metric counts (means).'
            + (' w_o and w_a average the queues from the warm-up to the run\'s end, the '
               'cool-down included; w_o demand and w_a demand only up to the end of the '
               'demand, the period the paper\'s runs measure.' if window else '')
            + '\n\n'
            + (PAPER_NOTE + '\n\n' if paper and _beside_paper(summary) else '')
            + '\n\n'.join(parts) + '\n')


def _window(rows: Mapping[str, dict]) -> tuple:
    """:data:`WINDOW` where a scenario's rows hold it (every one of its records has its queue
    series, :func:`summarise`), else ()."""
    return WINDOW if all(key in row for row in rows.values() for key, _, _ in WINDOW) else ()


def _beside_paper(summary: Mapping) -> bool:
    """Whether a scenario of ``summary`` has the paper's rows beside it (the note on how
    they compare is then due; a corridor of one's own has none)."""
    return any(scenario in PAPER for scenario in summary)


#: The bar a controller must clear (docs/RESULTS.md): lower TTS and T_t than no control,
#: paired by seed with a 95 % interval below 0, in these scenarios ...
BAR_GAIN_SCENARIOS = ('moderate_incident', 'high', 'high_recurrent', 'high_incident')
#: ... no worse on average than these controllers there (paired mean difference <= 0) ...
BAR_RIVALS = ('feedback', 'ql_uncoordinated')
#: ... and within this many % of no control (paired mean change of TTS and T_t) here.
BAR_NEUTRAL = {'moderate': 1.0}
_BAR_METRICS = (('tts_veh_h', 'TTS'), ('travel_time_min', 'T_t'))


def _paired(records: Sequence[dict], scenario: str, controller: str, other: str,
            key: str) -> tuple[list[float], list[float]]:
    """Per-seed differences ``controller - other`` of ``key`` in ``scenario``, absolute and
    in % of ``other``, over the seeds both ran successfully."""
    by = {}
    for r in records:
        if r.get('status') == 'ok' and r['scenario'] == scenario:
            by.setdefault(r['controller'], {})[r['seed']] = metric_value(r['metrics'], key)
    mine, ref = by.get(controller, {}), by.get(other, {})
    seeds = sorted(set(mine) & set(ref))
    return ([mine[s] - ref[s] for s in seeds],
            [100 * (mine[s] - ref[s]) / ref[s] if ref[s] else math.nan for s in seeds])


def _bar_rows(records: Sequence[dict], controller: str) -> list[tuple[str, str]]:
    """(scenario, reference) of the bar's rows: per scenario that ``controller`` ran, none,
    then in the gain scenarios each rival that ran."""
    scenarios = list(dict.fromkeys(r['scenario'] for r in records
                                   if r.get('controller') == controller))
    ran = {(r['scenario'], r['controller']) for r in records if r.get('status') == 'ok'}
    return [(scenario, other) for scenario in scenarios
            for other in ['none'] + [c for c in BAR_RIVALS if scenario in BAR_GAIN_SCENARIOS
                                     and (scenario, c) in ran]]


def _mean_cell(values: Sequence[float], decimals: int = 1) -> tuple[str, float, float, int]:
    """('mean ± half-width' of per-seed values, '-' when none; the mean, half-width, n)."""
    m, ci, n = mean_ci(values)
    if not n:
        return '-', m, ci, n
    return (f'{m:+.{decimals}f}' + ('' if math.isnan(ci) else f' ± {ci:.{decimals}f}'),
            m, ci, n)


def bar_lines(records: Sequence[dict], controller: str = 'ql_coordinated') -> list[str]:
    """The bar of docs/RESULTS.md for ``controller``, as a Markdown table: per scenario and
    rival that ran, the paired mean change of TTS and T_t (% of the rival's, ± 95 %
    half-width) and whether it passes. Empty when the records hold no run of
    ``controller``."""
    rows = _bar_rows(records, controller)
    if not rows:
        return []
    scenarios = list(dict.fromkeys(scenario for scenario, _ in rows))
    # The header names the gain scenarios that ran (all of them when none did).
    gains = [s for s in BAR_GAIN_SCENARIOS if s in scenarios] or list(BAR_GAIN_SCENARIOS)
    lines = [f'The bar for {controller}, paired by seed (% change against the row\'s '
             'reference, mean ± 95 % half-width; pass: against none the interval lies below 0 '
             f'in {", ".join(gains)} and the mean is within '
             '± ' + ', '.join(f'{v:g} % in {k}' for k, v in BAR_NEUTRAL.items())
             + f'; against {" and ".join(BAR_RIVALS)} the mean is not above 0):', '',
             '| scenario | against | seeds | TTS (%) | T_t (%) | pass |',
             '|---|---|---:|---:|---:|---|']
    for scenario, other in rows:
        cells, ok, n = [], True, 0
        for key, _ in _BAR_METRICS:
            _, pct = _paired(records, scenario, controller, other, key)
            cell, m, ci, n = _mean_cell(pct)
            cells.append(cell)
            if not n:
                ok = False
            elif other != 'none':
                ok = ok and m <= 0
            elif scenario in BAR_GAIN_SCENARIOS:
                ok = ok and math.isfinite(ci) and m + ci < 0
            elif scenario in BAR_NEUTRAL:
                ok = ok and abs(m) <= BAR_NEUTRAL[scenario]
        if other == 'none' and scenario not in BAR_GAIN_SCENARIOS \
                and scenario not in BAR_NEUTRAL:
            verdict = '(no bar)'
        elif other == 'none' and scenario in BAR_GAIN_SCENARIOS and n == 1:
            verdict = 'n/a (1 seed: no interval)'   # not a fail: nothing to judge it by
        else:
            verdict = 'yes' if ok else 'no'
        lines.append(f'| {scenario} | {other} | {n} | {cells[0]} | {cells[1]} | {verdict} |')
    return lines


def entry_lines(records: Sequence[dict], controller: str = 'ql_coordinated') -> list[str]:
    """The bar's rows again with T_e (:data:`ENTRY_KEY`) beside T_t, as a Markdown table:
    the paired mean change of each (% of the reference's, ± 95 % half-width) and the paired
    mean change of their difference, the time before the upstream zone (min). Empty when
    the records hold no run of ``controller``."""
    rows = _bar_rows(records, controller)
    if not rows:
        return []
    lines = ['The mainline trips from their scheduled entry (T_e: the mainline class\'s TTS '
             'over N_v, the complete cohort; T_t starts where a vehicle leaves the insertion '
             'stretch for the upstream zone, so the wait to be inserted and a queue that '
             f'reaches back past the zone fall outside it), {controller} paired by seed '
             'against the row\'s reference (% change, mean ± 95 % half-width; before the '
             'zone: the change of T_e - T_t, min):', '',
             '| scenario | against | seeds | T_t (%) | T_e (%) | before the zone (min) |',
             '|---|---|---:|---:|---:|---:|']
    for scenario, other in rows:
        abs_t, pct_t = _paired(records, scenario, controller, other, 'travel_time_min')
        abs_e, pct_e = _paired(records, scenario, controller, other, ENTRY_KEY)
        cell_e, _, _, n = _mean_cell(pct_e)
        before = _mean_cell([e - t for e, t in zip(abs_e, abs_t)], decimals=2)[0]
        lines.append(f'| {scenario} | {other} | {n} | {_mean_cell(pct_t)[0]} | {cell_e} | '
                     f'{before} |')
    return lines


def csv_text(summary: Mapping[str, Mapping[str, dict]], *, paper: bool = True) -> str:
    """Long CSV: scenario, controller, metric, mean, ci95, n, pct_vs_none, paired_diff and
    paired_ci95 (against none, per seed; empty for none), paper, paper_pct (empty with
    ``paper`` False, as on a corridor of one's own)."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(['scenario', 'controller', 'metric', 'mean', 'ci95', 'n', 'pct_vs_none',
                'paired_diff_vs_none', 'paired_ci95', 'paper', 'paper_pct_vs_none'])
    for scenario, rows in summary.items():
        theirs = PAPER.get(scenario, {}) if paper else {}
        for controller, row in rows.items():
            for j, (key, _, _) in enumerate(METRICS + EXTRA + TOTALS + _window(rows)):
                st = row[key]
                pv = theirs.get(controller)
                pval = pv[j] if pv and j < len(METRICS) else ''
                ppct = ''
                if pv and j < len(METRICS) and theirs['none'][j]:
                    ppct = f'{100 * (pv[j] - theirs["none"][j]) / theirs["none"][j]:.2f}'
                pair = st.get('paired_vs_none') if controller != 'none' else None
                w.writerow([scenario, controller, key, _num(st['mean']), _num(st['ci95']),
                            st['n'], _num(st['pct_vs_none']),
                            _num(pair['mean']) if pair else '',
                            _num(pair['ci95']) if pair else '', pval, ppct])
    return buf.getvalue()


def _num(x: float) -> str:
    return '' if not math.isfinite(x) else f'{x:.6g}'


def json_text(summary: Mapping[str, Mapping[str, dict]], meta: Mapping, *,
              paper: bool = True) -> str:
    """JSON: {meta, note, results (NaN as null), paper}: the note and the paper's tables
    where a scenario shown is one of the paper's ('' and {} with ``paper`` False, or none
    of them the paper's)."""
    beside = paper and _beside_paper(summary)
    tables = {s: {c: dict(zip([k for k, _, _ in METRICS], v)) for c, v in rows.items()}
              for s, rows in PAPER.items()} if beside else {}
    return files.json_text(dict(meta=dict(meta), note=PAPER_NOTE if beside else '',
                                results=summary, paper=tables))


def failures_markdown(failed: Sequence[dict]) -> str:
    """A list of the failed runs with their seeds and errors ('' when none failed)."""
    if not failed:
        return ''
    lines = ['### Failed runs', '']
    for r in failed:
        lines.append(f'- {r["scenario"]} / {r["controller"]} / seed {r["seed"]}: '
                     f'{r.get("error")}')
    return '\n'.join(lines) + '\n'
