"""Demand from field data: PeMS station 5-minute files and turning-movement counts.

* :mod:`.pems`: the PeMS "Station 5-Minute" text format (reading, writing) and the station
  map that names the PeMS station of each freeway element of a network;
* :mod:`.profile`: PeMS samples to the time-varying freeway profile (veh/h per interval,
  mean and sd across days), with the samples below the observed threshold flagged;
* :mod:`.turning_counts`: the turning-count CSV and the arterial turning table;
* :mod:`.table`: field data to a demand table (the file ``import_demand`` writes) and the
  ``demand_source`` a scenario names;
* :mod:`.cli`: ``import_demand``.

Formats and behaviour: docs/FIELD_DATA.md. Flows in veh/h unless a name says otherwise.
"""
from .errors import FieldDataError, FieldFormatError, MissingDataError

__all__ = ['FieldDataError', 'FieldFormatError', 'MissingDataError']
