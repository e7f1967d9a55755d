"""What one calibration run measures: averages over its cohort (pure: no SUMO, no sim_ros).

* **Measured cohort.** The vehicles scheduled to depart in ``[warmup_s, duration_s)``.
  Arrivals stop at ``duration_s`` and the simulation goes on until every cohort vehicle has
  arrived (the cohort's travel times do not depend on vehicles behind it), at most
  ``drain_max_s`` more. Tt is measured from the *scheduled* departure, so time spent
  waiting to enter the network counts. A cohort vehicle still in the network at the cap
  counts with its time, fuel and CO2 so far; one that never entered counts with its waiting
  time and no fuel or CO2. Such censored vehicles are counted in the output.

Units: time s, fuel and CO2 mg per vehicle (SUMO's HBEFA4 outputs). See docs/SIGNALS.md.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from arterial_ros.calibration_math import CalibrationInputError


@dataclass(frozen=True)
class VehicleRecord:
    """What the seam saw of one cohort vehicle (times s, fuel and CO2 mg)."""

    depart_s: float            # actual insertion [s]
    arrive_s: float            # NaN while under way
    fuel_mg: float
    co2_mg: float


@dataclass(frozen=True)
class CohortMeasure:
    """Averages over the measured cohort of one run.

    Attributes:
        n_vehicles: cohort size (scheduled departures in [warm-up, duration)).
        n_in_network: cohort vehicles still driving when the run ended (censored).
        n_not_entered: cohort vehicles still waiting to enter when the run ended (censored).
        tt_s: mean travel time [s], from the scheduled departure.
        fuel_mg: mean fuel [mg/veh].
        co2_mg: mean CO2 [mg/veh].
        entry_delay_s: mean wait between scheduled and actual departure [s].
    """

    n_vehicles: int
    n_in_network: int
    n_not_entered: int
    tt_s: float
    fuel_mg: float
    co2_mg: float
    entry_delay_s: float


def cohort_measure(scheduled_s: Mapping[str, float], finished: Mapping[str, VehicleRecord],
                   under_way: Mapping[str, VehicleRecord], end_s: float) -> CohortMeasure:
    """Average travel time, fuel and CO2 over the cohort, censored vehicles included.

    * finished: ``arrive - scheduled``, and its fuel and CO2;
    * still in the network at ``end_s``: ``end_s - scheduled``, fuel and CO2 so far;
    * not yet entered: ``end_s - scheduled``, no fuel, no CO2 (it was not simulated).

    Args:
        scheduled_s: cohort vehicle id -> scheduled departure [s].
        finished: id -> record of vehicles that arrived (others are ignored).
        under_way: id -> record of vehicles still in the network.
        end_s: time the run ended [s].

    Raises:
        CalibrationInputError: the cohort is empty.
    """
    if not scheduled_s:
        raise CalibrationInputError('the measured cohort is empty (no departures between '
                                    'the warm-up and the end of the arrivals)')
    tt = fuel = co2 = delay = 0.0
    n_open = n_out = 0
    for vid, t0 in scheduled_s.items():
        rec = finished.get(vid)
        if rec is not None:
            tt += rec.arrive_s - t0
        else:
            rec = under_way.get(vid)
            tt += end_s - t0
            if rec is None:
                n_out += 1
                delay += end_s - t0
                continue
            n_open += 1
        fuel += rec.fuel_mg
        co2 += rec.co2_mg
        delay += max(0.0, rec.depart_s - t0)
    n = len(scheduled_s)
    return CohortMeasure(n, n_open, n_out, tt / n, fuel / n, co2 / n, delay / n)
