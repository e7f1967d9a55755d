"""Figures of an evaluation (matplotlib, Agg backend, PNG).

* :func:`density_plot`: density of one section (default 4, the incident section) over time,
  mean over the seeds, one line per controller, and the rho* line of the agent's reward
  taken at capacity, ``0.95 C_b / v_f`` (veh/km): C_b the no-incident capacity, the
  incident capacity while the scenario's incident lasts (``config/agent.yaml``);
* :func:`improvement_bars`: % change of each metric's mean against no control, one group
  per metric, one bar per controller (negative = lower = better).
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
import math
from pathlib import Path

from ftc_ros.agent.config import load_agent_config
from sim_ros.sumo_seam import SpeedField
from sim_ros.time_space import plot_time_space

from .report import METRICS, shown_pct


def _plt():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def rho_star_line(times_s: Sequence[float], incident: Sequence[float] | None,
                  capacity_veh_h: float, incident_capacity_veh_h: float,
                  free_flow_speed_kmh: float) -> list[float]:
    """rho* = 0.95 C_b / v_f at each time (veh/km), C_b the incident one during it."""
    out = []
    for t in times_s:
        inside = incident is not None and incident[0] < t <= incident[1] + 30.0
        cap = incident_capacity_veh_h if inside else capacity_veh_h
        out.append(0.95 * cap / free_flow_speed_kmh)
    return out


def density_plot(records: Sequence[dict], scenario: str, path: Path, *, section: int = 4,
                 agent_config=None) -> Path | None:
    """Section ``section``'s density over time for every controller of ``scenario``; PNG.

    Returns the path, or None when no record has that section.
    """
    if agent_config is None:
        agent_config = load_agent_config()
    rows = [r for r in records if r.get('status') == 'ok' and r['scenario'] == scenario
            and str(section) in r.get('density_series', {})]
    if not rows:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    controllers = list(dict.fromkeys(r['controller'] for r in rows))
    times = None
    incident = None
    for c in controllers:
        series = [r['density_series'][str(section)] for r in rows if r['controller'] == c]
        n = min(len(s) for s in series)
        times = [series[0][j][0] for j in range(n)]
        mean = [sum(s[j][1] for s in series) / len(series) for j in range(n)]
        ax.plot([t / 60 for t in times], mean, label=f'{c} ({len(series)} seeds)', lw=1.3)
        incident = incident or next((r.get('incident') for r in rows if r.get('incident')),
                                    None)
    rho = rho_star_line(times, incident, agent_config.capacity_no_incident_veh_h,
                        agent_config.capacity_incident_veh_h, agent_config.free_flow_speed_kmh)
    ax.plot([t / 60 for t in times], rho, 'k--', lw=1.0, label='rho* = 0.95 C_b / v_f')
    warmup = rows[0].get('warmup_s_used')
    if warmup:
        ax.axvline(warmup / 60, color='grey', lw=0.8, ls=':', label='end of warm-up')
    if incident:
        ax.axvspan(incident[0] / 60, incident[1] / 60, color='red', alpha=0.07,
                   label='incident')
    ax.set_xlabel('time (min)')
    ax.set_ylabel(f'density of section {section} (veh/km, all lanes)')
    ax.set_title(f'{scenario}: section {section} density, mean over seeds (SUMO)')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc='upper left')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def improvement_bars(summary: Mapping[str, Mapping[str, dict]], path: Path) -> Path:
    """% change vs no control of every metric, per scenario (one panel each); PNG. A metric
    whose no-control mean shows as 0 in the tables gets no bar (:func:`shown_pct`)."""
    plt = _plt()
    scenarios = list(summary)
    fig, axes = plt.subplots(len(scenarios), 1, figsize=(9, 2.8 * len(scenarios)),
                             squeeze=False)
    for ax, scenario in zip(axes[:, 0], scenarios):
        base = summary[scenario].get('none')
        rows = {c: r for c, r in summary[scenario].items() if c != 'none'}
        width = 0.8 / max(1, len(rows))
        for j, (c, row) in enumerate(rows.items()):
            vals = [shown_pct(row[k], base and base[k], d) for k, _, d in METRICS]
            vals = [0.0 if not math.isfinite(v) else v for v in vals]
            xs = [i + (j - (len(rows) - 1) / 2) * width for i in range(len(METRICS))]
            ax.bar(xs, vals, width=width, label=c)
        ax.axhline(0, color='k', lw=0.8)
        ax.set_xticks(range(len(METRICS)))
        ax.set_xticklabels([t for _, t, _ in METRICS])
        ax.set_ylabel('% vs none')
        ax.set_title(f'{scenario} (negative = lower than no control)', fontsize=10)
        ax.grid(axis='y', alpha=0.3)
        if rows:
            ax.legend(fontsize=7, ncol=len(rows))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def time_space_plots(records: Sequence[dict], out_dir: Path) -> list[Path]:
    """One time-space diagram per scenario and controller, of its lowest seed that ran:
    ``time_space_<scenario>_<controller>.png`` in ``out_dir``."""
    chosen: dict = {}
    for r in records:
        if r.get('status') != 'ok' or not r.get('speed_field'):
            continue
        key = (r['scenario'], r['controller'])
        if key not in chosen or r['seed'] < chosen[key]['seed']:
            chosen[key] = r
    paths = []
    for (scenario, controller), r in chosen.items():
        inc = r.get('incident')
        paths.append(plot_time_space(
            SpeedField.from_dict(r['speed_field']),
            Path(out_dir) / f'time_space_{scenario}_{controller}.png',
            f'{scenario}, {controller}, seed {r["seed"]}',
            incident_min=(inc[0] / 60, inc[1] / 60) if inc else None,
            demand_end_min=r.get('duration_s_used', math.nan) / 60))
    return paths
