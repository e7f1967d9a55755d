"""``calibrate_signals``: the modified Webster cycle model, calibrated in SUMO.

Fits ``Tc = alpha1 ln(Tl / (1 - Y)) + alpha2`` on the isolated intersection. Modules:
:mod:`~arterial_ros.calibration.design` (settings, demand points, seeds; pure),
:mod:`~arterial_ros.calibration.cohort` (what a run measures; pure),
:mod:`~arterial_ros.calibration.runs` (the SUMO runs, through the seam),
:mod:`~arterial_ros.calibration.report` (score, fit, YAML, figure, summary) and
:mod:`~arterial_ros.calibration.cli` (the command line). Units: demand veh/h, time s, fuel
and CO2 mg per vehicle. See docs/SIGNALS.md.

The command line is not imported here, so that ``python -m arterial_ros.calibration.cli``
runs it once: ``calibrate_signals`` is :func:`arterial_ros.calibration.cli.main`, and
``python -m arterial_ros.calibration`` runs it too.
"""
from arterial_ros.calibration.cohort import CohortMeasure, VehicleRecord, cohort_measure
from arterial_ros.calibration.design import (CalibrationSettings, Design, DesignPoint,
                                             draw_departures, left_lane_x, movement_flows_veh_h,
                                             plan_greens_s, run_seeds, sample_design, strata_edges,
                                             stratum_quotas)
from arterial_ros.calibration.report import (CalibrationResult, PointResult, build_specs,
                                             calibrate, format_summary, plot_result,
                                             result_document, score_points, write_cycle_model)
from arterial_ros.calibration.runs import RunResult, RunSpec, run_specs, simulate

__all__ = [
    'CalibrationResult', 'CalibrationSettings', 'CohortMeasure', 'Design', 'DesignPoint',
    'PointResult', 'RunResult', 'RunSpec', 'VehicleRecord', 'build_specs', 'calibrate',
    'cohort_measure', 'draw_departures', 'format_summary', 'left_lane_x',
    'movement_flows_veh_h', 'plan_greens_s', 'plot_result', 'result_document', 'run_seeds',
    'run_specs', 'sample_design', 'score_points', 'simulate', 'strata_edges', 'stratum_quotas',
    'write_cycle_model',
]
