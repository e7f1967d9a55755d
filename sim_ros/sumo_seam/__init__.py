"""The simulator seam: everything that talks to SUMO (through libsumo, imported only by
:mod:`.simulation`, lazily).

:class:`Simulation` runs one SUMO instance and delegates to its parts: :mod:`.trips` (the
trips for the metrics), :mod:`.sensors` (section and intersection readings),
:mod:`.lc_advice` (LC zones), :mod:`.queue_memory` (the drivers' queue memory),
:mod:`.ledger` (every vehicle's passage, the teleports), :mod:`.speeds` (the freeway's
speed field), :mod:`.signal_switch` (plans that take over at a cycle boundary);
:mod:`.programs` holds the pure signal, meter and detector tables.

Units: time s, speed km/h, length m, flow veh/h, density veh/km. See docs/INTERFACES.md
and docs/CORRIDOR.md.
"""
from .lc_advice import LC_DEFAULT_CLASS, LC_INFORMED_CLASS, LC_RELEASE_M, LC_ZONE_M, LcZone
from .ledger import CLASSES, Passage, in_window
from .programs import (INCIDENT_ROUTE, PHASE_MOVEMENTS, VEH_SPACE_M, incident_blockers,
                       labelled_signal_phases, meter_phases, read_stop_line_crossings,
                       signal_phases)
from .simulation import (PINNED_SUMO, SEED_LIMIT, seed_problem, Simulation, SimulationError,
                         SumoBusyError, running_simulation, sumo_available, sumo_version)
from .speeds import SpeedField
from .trips import MAINLINE_PREFIX, Trip

__all__ = ['CLASSES', 'Passage', 'in_window', 'SpeedField', 'INCIDENT_ROUTE', 'LC_DEFAULT_CLASS',
           'LC_INFORMED_CLASS', 'LC_RELEASE_M', 'LC_ZONE_M', 'MAINLINE_PREFIX', 'PHASE_MOVEMENTS',
           'SEED_LIMIT', 'seed_problem', 'VEH_SPACE_M', 'LcZone', 'Simulation',
           'SimulationError', 'SumoBusyError', 'Trip', 'running_simulation',
           'incident_blockers', 'labelled_signal_phases',
           'meter_phases', 'read_stop_line_crossings', 'signal_phases',
           'sumo_available', 'sumo_version', 'PINNED_SUMO']
