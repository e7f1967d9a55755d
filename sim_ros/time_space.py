"""The time-space diagram of the freeway: mean speed per mainline edge per minute, with the
ramps and the incident marked (docs/CORRIDOR.md). Units: km, min, km/h.
"""
from __future__ import annotations

import math
from pathlib import Path

from .sumo_seam import SpeedField


def plot_time_space(field: SpeedField, path: Path, title: str, *,
                    incident_min: tuple[float, float] | None = None,
                    demand_end_min: float | None = None,
                    speed_limit_kmh: float = 100.0) -> Path:
    """Draw ``field`` to the PNG ``path``: time (min) across, distance (km) up, speed in
    colour (red slow, green free); off-ramps and on-ramps as dashed and dotted lines, the
    incident as a box over its duration, the end of the demand as a vertical line."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib.colors import ListedColormap
    import matplotlib.pyplot as plt
    import numpy as np

    speeds = np.array([[math.nan if v is None else v for v in row]
                       for row in field.speed_kmh], dtype=float)
    if speeds.size == 0:
        raise ValueError('the speed field is empty')
    t_edges = np.arange(speeds.shape[0] + 1) * field.bin_s / 60.0
    x_edges = np.array(list(field.start_m) + [field.start_m[-1] + field.length_m[-1]]) / 1000
    fig, ax = plt.subplots(figsize=(10, 5.5))
    cmap = ListedColormap(plt.get_cmap('RdYlGn')(np.linspace(0, 1, 256))).with_extremes(
        bad='#dddddd')
    mesh = ax.pcolormesh(t_edges, x_edges, np.ma.masked_invalid(speeds.T), cmap=cmap,
                         vmin=0, vmax=speed_limit_kmh * 1.1, shading='flat')
    fig.colorbar(mesh, ax=ax, label='mean speed (km/h)')
    for x in field.marks.get('offramp', ()):
        ax.axhline(x / 1000, color='k', ls='--', lw=0.6)
    for x in field.marks.get('onramp', ()):
        ax.axhline(x / 1000, color='b', ls=':', lw=0.8)
    if incident_min is not None:
        for x in field.marks.get('incident', ()):
            ax.add_patch(plt.Rectangle((incident_min[0], x / 1000 - 0.05),
                                       incident_min[1] - incident_min[0], 0.1, fill=False,
                                       ec='m', lw=1.5))
    if demand_end_min is not None:
        ax.axvline(demand_end_min, color='k', lw=0.8)
    legend = [text for text, drawn in (
        ('dashed: off-ramps', field.marks.get('offramp')),
        ('dotted: on-ramps', field.marks.get('onramp')),
        ('box: incident', incident_min is not None and field.marks.get('incident')),
        ('line: end of demand', demand_end_min is not None)) if drawn]
    ax.set_xlabel('time (min)' + ('; ' + ', '.join(legend) if legend else ''))
    ax.set_ylabel('distance along the freeway (km)')
    ax.set_title(title)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
