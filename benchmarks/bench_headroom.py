"""Benchmark: how much can a freeway controller win on this corridor? (not a test)

    .venv/bin/python benchmarks/bench_headroom.py [--scenario high_incident ...]
                                                  [--seeds 1 2 3 4] [--workers 2]
                                                  [--demand-factor F]

Runs, paired by seed, on the incident scenarios (every vehicle of the window counted):

* ``none``: no freeway control;
* ``informed_merge``: the incident's LC advice on from the start to the end of the
  incident (drivers in the closed lane told of it 800 m ahead, docs/CORRIDOR.md);
* ``alinea_downstream``: the ``alinea`` baseline (``AlineaController``: ALINEA at every
  metered on-ramp on the occupancy of the detectors just downstream of its merge,
  ``SectionReading.merge_occupancy_pct``, K_R 70 veh/h/%, with the queue override of
  config/feedback.yaml) with the set-point ``--alinea-setpoint`` % and the red time not
  snapped to the agents' set;
* ``mainstream_vsl``: mainstream metering by VSL on the section upstream of the incident
  while it lasts: an integral law on the incident section's density,
  v(k) = v(k-1) + K (rho_target - rho(k)), on the 10 km/h grid in [``--vsl-min``, 100];
* ``merge_advice``: the merge LC advice (the right lane's through drivers told to leave it
  800 m ahead of the merge, docs/CORRIDOR.md) at every on-ramp merge, the whole run;
* ``merge_advice_dense``: the same at a merge while the occupancy just downstream of it is
  at or above ``--alinea-setpoint`` % (default: ALINEA's, config/feedback.yaml);
* ``feedback``: the decentralized feedback law (the ``feedback`` baseline);
* ``feedback_sign_step``: the law, with the upstream sign at 90 km/h over its whole zone for
  the first control cycle after the warm-up (one perturbation of the law's run), or from
  minute ``--sign-step-min``; ``none_sign_step``: the same step with no other control.

``--baseline V`` pairs the variants against V instead of ``none`` (and runs V, not
``none``).

``--demand-factor F`` runs the scenarios at demand level F instead of their own (e.g.
``--scenario high --demand-factor 1.6 --variant alinea_downstream``: where the recurrent
bottleneck forms). It prints each variant's paired change against the baseline in TTS (veh-h) and complete-cohort
T_t (min), mean and 95 % half-width over the seeds. Results: docs/BENCHMARKS.md.
"""
from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
import dataclasses
import math
import multiprocessing
from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ftc_contracts.control import Commands, ControlLayout, NoControl, SectionCommand  # noqa
from ftc_eval.report import mean_ci  # noqa: E402
from ftc_ros.baselines.feedback import AlineaController, FeedbackController  # noqa: E402
from ftc_ros.baselines.feedback_config import load_feedback_config  # noqa: E402
from sim_ros.network import load_network  # noqa: E402
from sim_ros.runner import RunSetup, run  # noqa: E402
from sim_ros.scenario import load_scenarios, realise  # noqa: E402


class InformedMerge:
    """The incident's LC advice on while a lane is closed."""

    name = 'informed_merge'

    def reset(self, layout: ControlLayout) -> None:
        pass

    def act(self, time_s, sections, intersections, signals) -> Commands:
        return Commands(incident_lc_advice=any(r.closed_lanes > 0 for r in sections))


class MainstreamVsl:
    """Mainstream metering: VSL on the section upstream of the incident, an integral law on
    the incident section's density (veh/km over all lanes)."""

    name = 'mainstream_vsl'

    def __init__(self, target_veh_km: float, gain_kmh_per_veh_km: float, v_min_kmh: float):
        self.target, self.gain, self.v_min = target_veh_km, gain_kmh_per_veh_km, v_min_kmh

    def reset(self, layout: ControlLayout) -> None:
        self.v = 100.0
        self.section: int | None = None

    def act(self, time_s, sections, intersections, signals) -> Commands:
        closed = [r for r in sections if r.closed_lanes > 0]
        if closed:
            inc = closed[0]
            self.section = inc.index - 1
            wanted = self.v + self.gain * (self.target - inc.density_veh_km)
            self.v = min(100.0, max(self.v_min, 10.0 * round(wanted / 10.0)))
        elif self.section is not None:
            self.v = min(100.0, self.v + 10.0)   # back to the limit at 10 km/h a cycle
        if self.section is None or self.section < 1:
            return Commands()
        return Commands(sections={self.section: SectionCommand(speed_limit_kmh=self.v)})


class MergeAdvice:
    """The merge LC advice (the right lane's through drivers told to leave it 800 m ahead of
    the merge) at every on-ramp merge: always on, or (``dense``) while the occupancy just
    downstream of the merge is at or above ``setpoint_pct``."""

    name = 'merge_advice'

    def __init__(self, dense: bool, setpoint_pct: float):
        self.dense, self.setpoint = dense, setpoint_pct

    def reset(self, layout: ControlLayout) -> None:
        self.ramps = [s.index for s in layout.sections if s.has_onramp]

    def act(self, time_s, sections, intersections, signals) -> Commands:
        by = {r.index: r for r in sections}
        return Commands(sections={i: SectionCommand(lc_advice=(
            not self.dense or by[i].merge_occupancy_pct >= self.setpoint)) for i in self.ramps})


class SignStep:
    """A controller with one perturbation: the upstream sign at ``speed_kmh`` over its whole
    zone for one control cycle, the first that starts at or after ``start_s`` (s; default
    and earliest: the end of the warm-up), back at 100 km/h at the next."""

    def __init__(self, inner, speed_kmh: float = 90.0, start_s: float | None = None):
        self.inner, self.speed, self.start_s = inner, speed_kmh, start_s
        self.name = f'{inner.name}_sign_step'

    def reset(self, layout: ControlLayout) -> None:
        self.inner.reset(layout)
        self.from_s = max(layout.warmup_s, self.start_s or 0.0)
        self.cycle = 0

    def act(self, time_s, sections, intersections, signals) -> Commands:
        c = self.inner.act(time_s, sections, intersections, signals)
        if time_s + 1e-9 < self.from_s or self.cycle >= 2:
            return c
        self.cycle += 1
        return dataclasses.replace(c, upstream_speed_kmh=self.speed if self.cycle == 1
                                   else 100.0, upstream_length_m=None)


def _setpoint(args, config) -> float:
    """ALINEA's o_set, %: ``--alinea-setpoint``, else config/feedback.yaml's."""
    return (args.alinea_setpoint if args.alinea_setpoint is not None
            else config.occupancy_setpoint_percent)


def make(variant: str, args):
    if variant == 'none':
        return NoControl()
    if variant == 'informed_merge':
        return InformedMerge()
    if variant == 'alinea_downstream':
        config = load_feedback_config()
        config = dataclasses.replace(config, snap_red=False,
                                     occupancy_setpoint_percent=_setpoint(args, config))
        return AlineaController(config)
    if variant == 'mainstream_vsl':
        return MainstreamVsl(args.vsl_target, args.vsl_gain, args.vsl_min)
    if variant == 'feedback':
        return FeedbackController(load_feedback_config())
    step_s = None if args.sign_step_min is None else args.sign_step_min * 60.0
    if variant == 'feedback_sign_step':
        return SignStep(FeedbackController(load_feedback_config()), start_s=step_s)
    if variant == 'none_sign_step':
        return SignStep(NoControl(), start_s=step_s)
    if variant in ('merge_advice', 'merge_advice_dense'):
        return MergeAdvice(variant == 'merge_advice_dense',
                           _setpoint(args, load_feedback_config()))
    raise ValueError(variant)


def one(job) -> dict:
    scenario, seed, variant, args = job
    book = load_scenarios()
    sc = book.get(scenario)
    if args.demand_factor is not None:
        sc = dataclasses.replace(sc, demand_factors=(args.demand_factor,))
    plan = realise(sc, seed)
    result = run(RunSetup(plan, book, net=load_network(plan.scenario.network)),
                 make(variant, args))
    m = result.metrics
    return dict(scenario=scenario, seed=seed, variant=variant, tts=m.tts_veh_h,
                tt=m.travel_time_min, delay=m.delay_veh_h, unfinished=m.unfinished,
                teleports=m.teleports, end_min=result.end_s / 60,
                discharge=incident_discharge_veh_h(result))


def incident_discharge_veh_h(result, from_s: float = 900.0, to_s: float = 1800.0) -> float:
    """Mean flow past the incident in [from_s, to_s), veh/h: the incident section's outflow
    less its on-ramp's inflow (its off-ramp lies upstream of the incident)."""
    inc = result.plan.incident
    if inc is None:
        return math.nan
    k = next(i for i, r in enumerate(result.section_log[-1]) if r.index ==
             load_network(result.plan.scenario.network).layout.incident_section)
    cycles = [c[k] for c in result.section_log if from_s < c[k].time_s <= to_s]
    return sum(r.outflow_veh_h - r.onramp_flow_veh_h for r in cycles) / len(cycles)


#: what runs without ``--variant`` (the headroom table of docs/BENCHMARKS.md)
DEFAULT_VARIANTS = ('none', 'informed_merge', 'alinea_downstream', 'mainstream_vsl')
VARIANTS = DEFAULT_VARIANTS + ('merge_advice', 'merge_advice_dense', 'feedback',
                               'feedback_sign_step', 'none_sign_step')


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scenario', action='append')
    p.add_argument('--seeds', type=int, nargs='+', default=[1, 2, 3, 4])
    p.add_argument('--variant', action='append', choices=VARIANTS)
    p.add_argument('--workers', type=int, default=2)
    p.add_argument('--alinea-setpoint', type=float, default=None,
                   help="ALINEA o_set, %% (default: config/feedback.yaml's, the measured "
                        'critical occupancy of the merge detectors)')
    p.add_argument('--vsl-target', type=float, default=100.0,
                   help='incident section density target, veh/km (default 100)')
    p.add_argument('--vsl-gain', type=float, default=1.0, help='km/h per veh/km (default 1)')
    p.add_argument('--vsl-min', type=float, default=30.0, help='km/h (default 30)')
    p.add_argument('--demand-factor', type=float, default=None,
                   help="demand level instead of each scenario's own (e.g. 1.6)")
    p.add_argument('--sign-step-min', type=float, default=None,
                   help='the *_sign_step variants: the step at the first cycle from this '
                        'minute (default and earliest: the end of the warm-up)')
    p.add_argument('--baseline', choices=VARIANTS, default='none',
                   help='the variant the others are paired against (default none)')
    args = p.parse_args(argv)
    scenarios = args.scenario or ['high_incident', 'moderate_incident']
    variants = args.variant or list(DEFAULT_VARIANTS)
    ref = args.baseline
    if ref not in variants:
        variants = [ref] + variants
    jobs = [(s, seed, v, args) for s in scenarios for seed in args.seeds for v in variants]
    rows = []
    with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context('spawn')) \
            as pool:
        for r in pool.map(one, jobs):   # one line per run as it ends (stderr), in job order
            rows.append(r)
            print(f"# {r['scenario']} {r['variant']} seed {r['seed']}: TTS {r['tts']:.1f} "
                  f"veh-h, T_t {r['tt']:.2f} min, ended at {r['end_min']:.1f} min",
                  file=sys.stderr, flush=True)
    print('| scenario | variant | seed | TTS (veh-h) | T_t (min) | delay (veh-h) | '
          'discharge past the incident, min 15-30 (veh/h) | unfinished | teleports | '
          'run ended (min) |')
    print('|---|---|---:|---:|---:|---:|---:|---:|---:|---:|')
    for r in rows:
        print(f"| {r['scenario']} | {r['variant']} | {r['seed']} | {r['tts']:.1f} | "
              f"{r['tt']:.2f} | {r['delay']:.1f} | {r['discharge']:.0f} | "
              f"{r['unfinished']} | {r['teleports']} | {r['end_min']:.1f} |")
    print()
    print(f'Paired by seed, variant - {ref} (mean ± 95 % half-width):')
    print()
    print('| scenario | variant | seeds | dTTS (veh-h) | dTTS (%) | dT_t (min) | '
          'd discharge (veh/h) |')
    print('|---|---|---:|---:|---:|---:|---:|')
    base = {(r['scenario'], r['seed']): r for r in rows if r['variant'] == ref}
    for s in scenarios:
        for v in variants:
            if v == ref:
                continue
            mine = [r for r in rows if r['scenario'] == s and r['variant'] == v]
            d_tts = [r['tts'] - base[(s, r['seed'])]['tts'] for r in mine]
            d_pct = [100 * (r['tts'] / base[(s, r['seed'])]['tts'] - 1) for r in mine]
            d_tt = [r['tt'] - base[(s, r['seed'])]['tt'] for r in mine]
            d_q = [r['discharge'] - base[(s, r['seed'])]['discharge'] for r in mine]
            (m1, c1, n), (m2, c2, _), (m3, c3, _), (m4, c4, _) = (
                mean_ci(d_tts), mean_ci(d_pct), mean_ci(d_tt), mean_ci(d_q))
            fmt = (lambda m, c, d: f'{m:+.{d}f} ± {c:.{d}f}' if math.isfinite(c)
                   else f'{m:+.{d}f}')
            print(f'| {s} | {v} | {n} | {fmt(m1, c1, 1)} | {fmt(m2, c2, 1)} | '
                  f'{fmt(m3, c3, 2)} | {fmt(m4, c4, 0)} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
