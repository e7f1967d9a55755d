"""Calibration of the cycle length model: score, fit, and report (``calibrate_signals``).

Subsection "Cycle Length Model" of Yuan & Ioannou: :func:`calibrate` simulates every
cycle of {40, 50, ..., 180} s at each demand point of the design, scores each run by P
against the Tc = 60 s base of its point and repetition (:func:`score_points`), keeps each
point's best cycle and fits ``Tc = alpha1 ln(Tl / (1 - Y)) + alpha2``; then
:func:`write_cycle_model` writes ``config/cycle_model.yaml``, :func:`plot_result` the
figure and :func:`format_summary` the printed summary.

Units: demand veh/h, time s, fuel and CO2 mg per vehicle (SUMO's HBEFA4 outputs), P and Y
dimensionless.  See docs/SIGNALS.md for the choices and the results.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
import sys
import time

import numpy as np

from arterial_ros.calibration.design import (DEFAULT_WORKERS, EFFECTIVE_GREEN_EXTRA_S,
                                             INTERSECTION, LANE_SATURATION_VEH_H, NETWORK,
                                             CalibrationSettings, Design, DesignPoint, left_lane_x,
                                             movement_flows_veh_h, plan_greens_s, run_seeds,
                                             sample_design)
from arterial_ros.calibration.runs import TIME_TO_TELEPORT_S, RunResult, RunSpec, run_specs
from arterial_ros.calibration_math import (BASE_CYCLE_S, CYCLE_OPTIONS_S, PERFORMANCE_WEIGHTS,
                                             CycleFit, best_cycle, fit_cycle_model,
                                             performance_index)
from arterial_ros.cycle_models import CYCLE_MODEL_NAME
from arterial_ros.planner import APPROACHES, LOST_TIME_S, MOVEMENTS, PAPER_CYCLE_MODEL, CycleModel
from ftc_contracts.config import ConfigError
from ftc_contracts.files import write_text_atomic
from sim_ros.demand import load_demand_table, mean_turning_ratios
from sim_ros.network import load_network
from sim_ros.scenario import load_scenarios
from sim_ros.sumo_seam import sumo_version

REPO_ROOT = Path(__file__).resolve().parents[2]
"""The repository root (source checkout): paths below it are reported relative to it."""


# --------------------------------------------------------------------------------------
# Calibration: score and fit
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class PointResult:
    """Scores of one design point.

    Attributes:
        point: the design point.
        p_by_rep: per repetition, cycle [s] -> P [-] (against that rep's 60 s base).
        mean_p: cycle [s] -> P averaged over the repetitions [-].
        best_cycle_s: the cycle with the lowest mean P [s].
        in_fit: False when Y >= 1 (no regressor).
        censored_share: cycle [s] -> share of the cohort still in the network or not yet
            entered when the run ended, averaged over the repetitions [-].
    """

    point: DesignPoint
    p_by_rep: tuple[dict[int, float], ...]
    mean_p: dict[int, float]
    best_cycle_s: int
    in_fit: bool
    censored_share: dict[int, float]


@dataclass(frozen=True)
class CalibrationResult:
    """Everything a calibration produced."""

    settings: CalibrationSettings
    turning_ratios: dict[str, dict[str, float]]
    design: Design
    points: tuple[PointResult, ...]
    runs: dict[tuple[int, int, int], RunResult]
    fit: CycleFit
    lost_time_s: float
    wall_s: float
    workers: int = 1
    green_step_s: float = 0.5
    command: str = ''
    sumo_version: str = ''
    demand_source: str = ''

    @property
    def censored_vehicles(self) -> tuple[int, int, int]:
        """(cohort vehicles in all runs, still in the network at the end, never entered)."""
        ms = [r.measure for r in self.runs.values()]
        return (sum(m.n_vehicles for m in ms), sum(m.n_in_network for m in ms),
                sum(m.n_not_entered for m in ms))


def build_specs(settings: CalibrationSettings, design: Design,
                turning_ratios: Mapping[str, Mapping[str, float]],
                lost_time_s: float = LOST_TIME_S, green_step_s: float = 0.5
                ) -> list[RunSpec]:
    """Every run of the calibration, in (point, rep, cycle) order, greens of the planner."""
    specs = []
    for p in design.points:
        flows = movement_flows_veh_h(p.demands_veh_h, turning_ratios)
        for rep in range(settings.reps):
            arrival_seed, sumo_seed = run_seeds(settings.seed, p.index, rep)
            for cycle in settings.cycles_s:
                specs.append(RunSpec(
                    point=p.index, rep=rep, cycle_s=cycle, flows_veh_h=flows,
                    greens_s=plan_greens_s(cycle, p.phase_ratios, lost_time_s, green_step_s),
                    arrival_seed=arrival_seed, sumo_seed=sumo_seed,
                    duration_s=settings.duration_s, warmup_s=settings.warmup_s,
                    drain_max_s=settings.drain_max_s))
    return specs


def score_points(settings: CalibrationSettings, design: Design,
                 runs: Mapping[tuple[int, int, int], RunResult]) -> tuple[PointResult, ...]:
    """P of every run against the 60 s base of its (point, rep); best cycle per point."""
    out = []
    for p in design.points:
        by_rep = []
        for rep in range(settings.reps):
            base = runs[(p.index, rep, BASE_CYCLE_S)].measure
            by_rep.append({
                c: performance_index(m.tt_s, m.fuel_mg, m.co2_mg,
                                     base.tt_s, base.fuel_mg, base.co2_mg)
                for c in settings.cycles_s
                for m in (runs[(p.index, rep, c)].measure,)})
        mean_p = {c: float(np.mean([r[c] for r in by_rep])) for c in settings.cycles_s}
        censored = {c: float(np.mean([
            (m.n_in_network + m.n_not_entered) / m.n_vehicles
            for rep in range(settings.reps) for m in (runs[(p.index, rep, c)].measure,)]))
            for c in settings.cycles_s}
        out.append(PointResult(p, tuple(by_rep), mean_p, int(best_cycle(mean_p)),
                               in_fit=p.y_total < 1.0, censored_share=censored))
    return tuple(out)


def calibrate(settings: CalibrationSettings, *, workers: int = DEFAULT_WORKERS,
              demand_path: Path | None = None, progress: bool = False,
              command: str = '') -> CalibrationResult:
    """Sample the design, simulate every run, score, fit. See docs/SIGNALS.md.

    Args:
        settings: what to simulate.
        workers: SUMO processes at a time (1: in this process).
        demand_path: demand table for the turning ratios (default config/demand.yaml).
        progress: show a tqdm bar over the runs on stderr.
        command: the command line, recorded in the result.

    Raises:
        CalibrationInputError: the design cannot be drawn or fewer than 2 distinct Y < 1.
        ConfigError, NetworkBuildError, SimulationError: from the config and the seam.
    """
    t0 = time.perf_counter()
    table = load_demand_table(demand_path)
    if INTERSECTION not in table.intersections:
        raise ConfigError(f'{table.source}: intersections: no row for intersection '
                          f'{INTERSECTION}')
    ratios = mean_turning_ratios(table)[INTERSECTION]
    sim_settings = load_scenarios().settings
    lost_time_s = sim_settings.lost_time_s
    design = sample_design(settings.n_points, settings.seed, ratios, max_y=settings.max_y,
                           y_strata=settings.y_strata, levels_veh_h=settings.levels_veh_h,
                           left_phase=settings.left_phase)
    load_network(NETWORK)  # build (or check) the cache once, before the workers read it
    specs = build_specs(settings, design, ratios, lost_time_s, sim_settings.step_length_s)

    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(specs), unit='run', desc='calibrate_signals', file=sys.stderr,
                   dynamic_ncols=True)
    try:
        runs = run_specs(specs, workers, (lambda _res: bar.update(1)) if bar else None)
    finally:
        if bar is not None:
            bar.close()

    points = score_points(settings, design, runs)
    fitted = [r for r in points if r.in_fit]
    fit = fit_cycle_model([r.point.y_total for r in fitted],
                          [r.best_cycle_s for r in fitted], lost_time_s)
    return CalibrationResult(
        settings=settings, turning_ratios=ratios, design=design, points=points, runs=runs,
        fit=fit, lost_time_s=lost_time_s, wall_s=time.perf_counter() - t0,
        workers=max(1, workers), green_step_s=sim_settings.step_length_s, command=command,
        sumo_version=sumo_version(), demand_source=str(table.source))


# --------------------------------------------------------------------------------------
# Output: YAML, figure, summary
# --------------------------------------------------------------------------------------

def _r(value: float, digits: int = 4) -> float:
    return float(round(float(value), digits))


def result_document(result: CalibrationResult) -> dict:
    """The content of ``cycle_model.yaml`` (plain data, for yaml.safe_dump)."""
    s, d, fit = result.settings, result.design, result.fit
    n_veh, n_open, n_out = result.censored_vehicles
    return {
        'alpha1': fit.alpha1,
        'alpha2': fit.alpha2,
        'lost_time_s': fit.lost_time_s,
        'r_squared': fit.r_squared,
        'n_points': fit.n_points,
        'paper': {'alpha1': PAPER_CYCLE_MODEL.alpha1, 'alpha2': PAPER_CYCLE_MODEL.alpha2,
                  'lost_time_s': PAPER_CYCLE_MODEL.lost_time_s,
                  'source': 'Yuan & Ioannou, VISSIM 10'},
        'command': result.command,
        'design': {
            'kind': ('latin_hypercube_candidates_stratified_by_y' if s.y_strata
                     else 'latin_hypercube_candidates_with_rejection'),
            'network': NETWORK,
            'seed': s.seed,
            'n_points': s.n_points,
            'reps': s.reps,
            'demand_levels_veh_h': list(s.levels_veh_h),
            'left_phase_ratio': s.left_phase,
            'max_y': s.max_y,
            'y_strata_edges': list(d.y_edges),
            'candidates_drawn': d.n_candidates,
            'candidates_rejected_y_over_max': d.n_over_max_y,
            'candidates_rejected_y_over_1': d.n_over_1,
            'candidates_rejected_stratum_full': d.n_stratum_full,
            'points_y_over_1_excluded_from_fit': sum(not p.in_fit for p in result.points),
            'cycles_s': list(s.cycles_s),
            'base_cycle_s': BASE_CYCLE_S,
            'weights': list(PERFORMANCE_WEIGHTS),
            'duration_s': s.duration_s,
            'warmup_s': s.warmup_s,
            'drain_max_s': s.drain_max_s,
            'time_to_teleport_s': TIME_TO_TELEPORT_S,
            'best_cycle': 'lowest P averaged over the reps',
            'saturation_flow_veh_h': 7200.0,
            'sumo_version': result.sumo_version,
            'runs': len(result.runs),
            'cohort_vehicles': n_veh,
            'censored_in_network': n_open,
            'censored_not_entered': n_out,
            'wall_s': _r(result.wall_s, 1),
        },
        'turning_ratios': {
            'source': f'{_relative(result.demand_source)}: intersection {INTERSECTION}, '
                      'mean flows',
            **{a: {m: _r(result.turning_ratios[a][m]) for m in MOVEMENTS}
               for a in APPROACHES}},
        'points': [{
            'index': r.point.index,
            'demands_veh_h': dict(r.point.demands_veh_h),
            'y_total': _r(r.point.y_total),
            'best_cycle_s': r.best_cycle_s,
            'in_fit': r.in_fit,
            'censored_share_at_best': _r(r.censored_share[r.best_cycle_s]),
            'left_lane_x_at_best': _r(_left_x(result, r)),
            'mean_p': {c: _r(v) for c, v in r.mean_p.items()},
        } for r in result.points],
    }


_HEADER = """\
# Fitted cycle length model Tc = alpha1 ln(Tl / (1 - Y)) + alpha2 (Yuan & Ioannou,
# eq. modifiedwebstermodel), calibrated in SUMO on the isolated intersection.
# Written by calibrate_signals (arterial_ros.calibration); do not edit by hand: rerun
# the command below. Read by arterial_ros.cycle_models.load_cycle_model. See docs/SIGNALS.md.
"""


def write_cycle_model(path: Path, result: CalibrationResult) -> None:
    """Write ``result`` as YAML (see :func:`result_document`) to ``path``."""
    import yaml

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = yaml.safe_dump(result_document(result), sort_keys=False, width=95,
                          default_flow_style=None)
    write_text_atomic(path, _HEADER + text)


def model_cycles_s(model: CycleModel, y_values: Sequence[float],
                   lo_s: float = CYCLE_OPTIONS_S[0], hi_s: float = CYCLE_OPTIONS_S[-1]
                   ) -> list[float]:
    """Raw model cycles [s] at each Y, clamped to [lo_s, hi_s] (for the comparison table)."""
    return [min(hi_s, max(lo_s, model.raw_cycle_s(y))) for y in y_values]


def plot_result(result: CalibrationResult, path: Path) -> None:
    """Data points with the fitted and the paper's curves, vs Y and vs ln(Tl / (1 - Y))."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fitted = result.fit.cycle_model(CYCLE_MODEL_NAME)
    tl = result.lost_time_s
    pts = [r for r in result.points if r.in_fit]
    y = np.array([r.point.y_total for r in pts])
    c = np.array([r.best_cycle_s for r in pts])
    y_grid = np.linspace(0.2, 0.97, 300)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.3))
    for ax, use_x in zip(axes, (False, True)):
        xs = np.log(tl / (1 - y)) if use_x else y
        xg = np.log(tl / (1 - y_grid)) if use_x else y_grid
        # Repeated (Y, cycle) pairs are drawn larger so that no point hides another.
        pairs, counts = np.unique(np.stack([xs, c], axis=1), axis=0, return_counts=True)
        ax.scatter(pairs[:, 0], pairs[:, 1], s=25 * counts, color='k', zorder=3,
                   label=f'best cycle of a demand point ({len(pts)})')
        ax.plot(xg, [fitted.raw_cycle_s(v) for v in y_grid], color='C0',
                label=f'SUMO fit: {result.fit.alpha1:.1f} ln(Tl/(1-Y)) '
                      f'{result.fit.alpha2:+.1f}, R² = {result.fit.r_squared:.2f}')
        ax.plot(xg, [PAPER_CYCLE_MODEL.raw_cycle_s(v) for v in y_grid], color='C3', ls='--',
                label=f'paper (VISSIM): {PAPER_CYCLE_MODEL.alpha1:.1f} ln(Tl/(1-Y)) '
                      f'{PAPER_CYCLE_MODEL.alpha2:+.1f}')
        for lim in (CYCLE_OPTIONS_S[0], CYCLE_OPTIONS_S[-1]):
            ax.axhline(lim, color='0.6', lw=0.8, ls=':')
        ax.set_ylim(0, 220)
        ax.set_xlabel('ln(Tl / (1 - Y))' if use_x else 'flow ratio sum Y [-]')
        ax.set_ylabel('cycle Tc [s]')
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc='upper left')
    s = result.settings
    fig.suptitle(f'Cycle length model, isolated intersection (SUMO {result.sumo_version}): '
                 f'{s.n_points} points x {len(s.cycles_s)} cycles x {s.reps} reps, '
                 f'arrivals {s.duration_s / 60:g} min ({s.warmup_s / 60:g} min warm-up), '
                 f'Tl = {tl:g} s', fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


COMPARE_Y = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
"""Y values of the printed model comparison."""


def format_summary(result: CalibrationResult) -> str:
    """The printed report: design, per-point best cycles, fit, comparison with the paper."""
    s, d, fit = result.settings, result.design, result.fit
    n_veh, n_open, n_out = result.censored_vehicles
    ratios = ', '.join(f'{a} ' + '/'.join(f'{result.turning_ratios[a][m]:.3f}'
                                          for m in MOVEMENTS) for a in APPROACHES)
    strata = ', '.join(f'[{lo:g}, {hi:g})' for lo, hi in zip(d.y_edges, d.y_edges[1:]))
    lines = [
        f'Cycle model calibration on {NETWORK} (SUMO {result.sumo_version})',
        f'design: seed {s.seed}, {s.n_points} points from Latin hypercube blocks over '
        f'{s.levels_veh_h[0]}-{s.levels_veh_h[-1]} veh/h, Y strata {strata}, '
        f'phase 5 ratio {s.left_phase!r}',
        f'  {d.n_candidates} candidates drawn: {len(d.points)} accepted, {d.n_over_max_y} '
        f'rejected with Y >= {s.max_y:g} ({d.n_over_1} of them Y >= 1), '
        f'{d.n_stratum_full} rejected as their stratum was full',
        f'runs: {len(result.runs)} = {s.n_points} points x {len(s.cycles_s)} cycles '
        f'x {s.reps} reps; cohort = departures in [{s.warmup_s:g}, {s.duration_s:g}) s, '
        f'run-out <= {s.drain_max_s:g} s',
        f'turning ratios l/t/r ({_relative(result.demand_source)}, intersection '
        f'{INTERSECTION}): {ratios}',
        f'cohort vehicles over all runs {n_veh}; still under way at the end: {n_open} in '
        f'the network, {n_out} not entered',
        '',
        f'  pt     E     S     W     N      Y  best Tc  per rep  P(best)  '
        f'{f"P({s.cycles_s[0]:g})":>5s}  {f"P({s.cycles_s[-1]:g})":>6s}  cens(best)  left x',
    ]
    lo, hi = s.cycles_s[0], s.cycles_s[-1]
    for r in sorted(result.points, key=lambda r: (r.point.y_total, r.point.index)):
        dm = r.point.demands_veh_h
        flag = '' if r.in_fit else '  (Y >= 1: not fitted)'
        per_rep = '/'.join(str(best_cycle(p)) for p in r.p_by_rep)
        lines.append(
            f'  {r.point.index:2d}  {dm["E"]:4d}  {dm["S"]:4d}  {dm["W"]:4d}  {dm["N"]:4d}  '
            f'{r.point.y_total:5.3f}  {r.best_cycle_s:5d} s  {per_rep:>7s}  '
            f'{r.mean_p[r.best_cycle_s]:7.4f}'
            f'  {r.mean_p[lo]:5.3f}  {r.mean_p[hi]:6.3f}  '
            f'{100 * r.censored_share[r.best_cycle_s]:8.1f} %  '
            f'{_left_x(result, r):6.2f}{flag}')
    n_excl = sum(not r.in_fit for r in result.points)
    lines += [
        '  per rep: best cycle of each repetition; P(..): mean P at that cycle;',
        '  cens(best): share of the cohort still under way when its run ended (best cycle);',
        f'  left x: busier left-turn flow / ({LANE_SATURATION_VEH_H:g} veh/h x (phase-5 green '
        f'+ {EFFECTIVE_GREEN_EXTRA_S:g} s) / Tc)',
        '  at the best cycle, an estimate of that lane\'s degree of saturation',
        '',
        f'fit over {fit.n_points} points ({n_excl} with Y >= 1 excluded): '
        f'alpha1 = {fit.alpha1:.1f} s, alpha2 = {fit.alpha2:.1f} s, '
        f'R^2 = {fit.r_squared:.3f}',
        f'paper (VISSIM): alpha1 = {PAPER_CYCLE_MODEL.alpha1:.1f} s, '
        f'alpha2 = {PAPER_CYCLE_MODEL.alpha2:.1f} s',
        '',
        '  Y     ' + ''.join(f'{y:7.1f}' for y in COMPARE_Y),
        '  SUMO  ' + ''.join(f'{c:7.0f}' for c in model_cycles_s(
            fit.cycle_model(), COMPARE_Y)),
        '  paper ' + ''.join(f'{c:7.0f}' for c in model_cycles_s(
            PAPER_CYCLE_MODEL, COMPARE_Y)),
        '  (model cycle in s, clamped to 40-180 s, before snapping to the 10 s grid)',
        '',
        f'wall time {result.wall_s:.0f} s with {result.workers} worker(s)',
    ]
    return '\n'.join(lines)


def _left_x(result: CalibrationResult, r: PointResult) -> float:
    """:func:`left_lane_x` of point ``r`` at its best cycle."""
    greens = plan_greens_s(r.best_cycle_s, r.point.phase_ratios, result.lost_time_s,
                           result.green_step_s)
    return left_lane_x(r.point.demands_veh_h, result.turning_ratios, greens, r.best_cycle_s)


def _relative(path) -> str:
    """``path`` relative to the repository root when it lies below it."""
    try:
        return str(Path(path).resolve().relative_to(REPO_ROOT))
    except ValueError:
        return str(path)
