"""measure_capacity: the test beds run in real SUMO, and the driver-model overrides."""
import argparse

import pytest

from sim_ros.capacity import markdown, measure, vehicle_overrides


def test_vehicle_overrides_are_typed_and_a_bad_one_names_itself():
    parser = argparse.ArgumentParser(prog='measure_capacity')
    assert vehicle_overrides(['accel=1.5', 'car_following=IDM'], parser) == \
        {'accel': 1.5, 'car_following': 'IDM'}
    for bad in ('speed=1', 'accel', 'accel=fast', 'tau=nan'):
        with pytest.raises(SystemExit):
            vehicle_overrides([bad], parser)


@pytest.mark.slow
def test_short_incident_bed_counts_every_minute_and_applies_a_vehicle_override():
    shipped = measure('incident', 1, duration_s=900.0)
    slow = measure('incident', 1, duration_s=900.0, vehicle={'accel': 0.8})
    for r in (shipped, slow):
        assert len(r.flows_veh_h) == len(r.speeds_kmh) == 15      # one per minute
        assert r.lanes_downstream == 5 and all(f >= 0 for f in r.flows_veh_h)
        # The ramp starts below the incident's capacity: traffic gets through from the
        # first minutes, and the pre-queue capacity is one of the measured 5-minute means.
        assert 0 < r.pre_queue_capacity_veh_h <= max(r.flows_veh_h)
    # Same seed and demand, other acceleration: the override reaches SUMO.
    assert slow.flows_veh_h != shipped.flows_veh_h
    table = markdown([shipped], 'measure_capacity --bed incident --seeds 1')
    assert '| incident | 1 |' in table and '(4 lanes)' in table
