"""The simulator seam against real SUMO on the small networks (runs of 120-600 sim-s).

The first tests are pure (phase tables, the one-module-imports-libsumo rule); the rest start
libsumo, one simulation at a time, always closed by ``with sim:``.
"""
import dataclasses
import math
from pathlib import Path
import re
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from ftc_contracts.control import NoControl
from sim_ros.runner import RunSetup, run
from sim_ros.scenario import IncidentSpec, realise
from sim_ros.sumo_seam import (MAINLINE_PREFIX, PHASE_MOVEMENTS, Simulation, meter_phases,
                               signal_phases)

ROOT = Path(__file__).resolve().parent.parent
PROJECT_PACKAGES = ('ftc_contracts', 'ftc_ros', 'sim_ros', 'arterial_ros', 'ftc_eval')
LINKS = [(d, m) for d in ('S', 'W', 'N', 'E') for m in ('r', 't', 't', 'l')]


def sumo_options(monkeypatch, *options: str) -> None:
    """Run SUMO with ``options`` added to the seam's command (its own outputs, to check the
    seam's readings against)."""
    command = Simulation.command
    monkeypatch.setattr(Simulation, 'command', lambda self, binary='sumo': command(
        self, binary) + list(options))


# -- Pure ---------------------------------------------------------------------------------

def test_signal_phases_by_hand():
    phases = signal_phases(LINKS, [12, 26, 12, 16, 8], yellow_s=3, all_red_s=1)
    assert [d for d, _ in phases] == [12, 3, 26, 3, 12, 3, 16, 3, 8, 3, 1]
    assert sum(d for d, _ in phases) == 90
    states = [s for _, s in phases]
    #                  S: r t t l  W: r t t l  N: r t t l  E: r t t l
    assert states[0] == 'GGGG' 'rrrr' 'rrrr' 'rrrr'   # 1: southbound, all movements
    assert states[1] == 'GGGy' 'rrrr' 'rrrr' 'rrrr'   # S left stops, S t/r go on
    assert states[2] == 'GGGr' 'rrrr' 'GGGr' 'rrrr'   # 2: S and N through and right
    assert states[3] == 'yyyr' 'rrrr' 'GGGr' 'rrrr'
    assert states[4] == 'rrrr' 'rrrr' 'GGGG' 'rrrr'   # 3: northbound
    assert states[6] == 'rrrr' 'GGGr' 'rrrr' 'GGGr'   # 4: E and W through and right
    assert states[8] == 'rrrr' 'rrrG' 'rrrr' 'rrrG'   # 5: E and W left
    assert states[10] == 'r' * 16                      # all-red
    with pytest.raises(ValueError, match='5 greens'):
        signal_phases(LINKS, [10, 10, 10, 10], 3, 1)


def test_signal_phases_serve_each_movement_and_drop_empty_phases():
    served = set().union(*PHASE_MOVEMENTS)
    assert served == {(d, m) for d in 'ESWN' for m in 'ltr'}
    phases = signal_phases(LINKS, [10, 0, 10, 10, 10], yellow_s=0, all_red_s=0)
    assert [d for d, _ in phases] == [10, 10, 10, 10]


def test_meter_phases():
    assert meter_phases(6.0, 3.0) == [(3.0, 'G'), (6.0, 'r')]
    assert meter_phases(0.0, 3.0) == [(3600.0, 'G')]


def test_only_the_seam_imports_libsumo():
    pattern = re.compile(r'^\s*(import|from)\s+(libsumo|traci)\b', re.M)
    files = [p for pkg in PROJECT_PACKAGES for p in (ROOT / pkg).rglob('*.py')]
    assert len(files) > 20
    importers = sorted(p.relative_to(ROOT).as_posix() for p in files
                       if pattern.search(p.read_text()))
    assert importers == ['sim_ros/sumo_seam/simulation.py']


def test_importing_the_package_does_not_start_or_import_sumo():
    code = ('import sys, sim_ros.runner, sim_ros.cli, sim_ros.sumo_seam; '
            'print(sorted(m for m in ("libsumo", "traci") if m in sys.modules))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == '[]'


# -- Metrics against SUMO's own tripinfo output -------------------------------------------

@pytest.fixture
def sumo_records(monkeypatch):
    """Runs with a tripinfo file also write SUMO's vehroute output with exit times, beside
    it (``<tripinfo>.vehroute.xml``): SUMO's own time of leaving each edge."""
    command = Simulation.command

    def with_vehroutes(self, binary='sumo'):
        cmd = command(self, binary)
        if self.tripinfo_file is not None:
            cmd += ['--vehroute-output', str(vehroute_file(self.tripinfo_file)),
                    '--vehroute-output.exit-times', 'true']
        return cmd
    monkeypatch.setattr(Simulation, 'command', with_vehroutes)


def vehroute_file(tripinfo: Path) -> Path:
    return tripinfo.with_suffix('.vehroute.xml')


def entry_exit_times(tripinfo: Path) -> dict[str, float]:
    """Vehicle -> the time SUMO says it left its first edge (the insertion stretch), s."""
    root = ET.parse(vehroute_file(tripinfo)).getroot()
    return {v.get('id'): float(v.find('route').get('exitTimes').split()[0])
            for v in root.iter('vehicle')}


def scheduled_s(tripinfo) -> float:
    """When a tripinfo's vehicle wanted to enter: its insertion less its insertion wait."""
    return float(tripinfo.get('depart')) - float(tripinfo.get('departDelay'))


def tripinfo_metrics(path: Path, warmup_s: float):
    """T_t, stops, E and N_v from SUMO's tripinfo and vehroute files alone: T_t is arrival
    less the time the vehicle left the insertion stretch, over the vehicles scheduled to
    enter after the warm-up."""
    chosen = [t for t in ET.parse(path).getroot().iter('tripinfo')
              if t.get('id').startswith(MAINLINE_PREFIX) and scheduled_s(t) >= warmup_s]
    n = len(chosen)
    left_entry = entry_exit_times(path)
    tt = sum(float(t.get('arrival')) - left_entry[t.get('id')] for t in chosen) / n / 60
    stops = sum(int(t.get('waitingCount')) for t in chosen) / n
    co2_g = sum(float(t.find('emissions').get('CO2_abs')) for t in chosen) / 1000
    km = sum(float(t.get('routeLength')) for t in chosen) / 1000
    return tt, stops, co2_g / km, n


@pytest.mark.requires_sumo
@pytest.mark.parametrize('incident', [False, True], ids=['smoke', 'smoke_with_incident'])
def test_metrics_agree_with_sumo_tripinfo(book, single_section_net, tmp_path, incident,
                                          sumo_records):
    scenario = book.get('smoke')
    if incident:   # blocked lane from the end of the warm-up on: some vehicles stop
        scenario = dataclasses.replace(scenario, incident=IncidentSpec(120, 600))
    plan = realise(scenario, 1)
    ti = tmp_path / 'ti.xml'
    result = run(RunSetup(plan, book, net=single_section_net, tripinfo_file=ti), NoControl())
    m = result.metrics
    tt, stops, co2, n = tripinfo_metrics(ti, scenario.warmup_s)
    assert n > 300
    assert m.vehicles == n
    assert m.travel_time_min == pytest.approx(tt, rel=0.005)
    assert m.stops == pytest.approx(stops, abs=0.05)
    assert m.co2_g_per_veh_km == pytest.approx(co2, rel=0.02)
    if incident:
        assert stops > 0.05
        assert [c[0].closed_lanes for c in result.section_log] == [0] * 4 + [1] * 16


@pytest.mark.requires_sumo
def test_the_cohort_is_complete_and_tts_is_sumos_own(book, single_section_net, tmp_path):
    # with a cool-down every vehicle scheduled in [warm-up, end of demand) has left when the
    # run ends, and TTS is the sum of SUMO's tripinfo durations plus the insertion waits
    scenario = dataclasses.replace(book.get('smoke'), cooldown_max_s=900.0,
                                   incident=IncidentSpec(120, 400))
    plan = realise(scenario, 2)
    ti = tmp_path / 'ti.xml'
    result = run(RunSetup(plan, book, net=single_section_net, tripinfo_file=ti), NoControl())
    m = result.metrics
    assert scenario.duration_s < result.end_s < scenario.duration_s + 900.0
    assert m.unfinished == 0 and result.pending_at_end == 0
    cohort = [t for t in ET.parse(ti).getroot().iter('tripinfo')
              if not t.get('id').startswith('incident_')
              and scenario.warmup_s <= scheduled_s(t) < scenario.duration_s]
    assert m.completed == len(cohort) > 500
    tts_s = sum(float(t.get('duration')) + float(t.get('departDelay')) for t in cohort)
    # (tripinfo prints its times to 2 decimals: the sums agree within a second)
    assert m.tts_veh_h == pytest.approx(tts_s / 3600, abs=1.0 / 3600)
    assert sum(m.tts_by_class_veh_h.values()) == pytest.approx(m.tts_veh_h)
    # delay: SUMO's timeLoss plus the insertion wait, within the speed factors' spread
    loss_h = sum(float(t.get('timeLoss')) + float(t.get('departDelay')) for t in cohort) / 3600
    assert m.delay_veh_h == pytest.approx(loss_h, rel=0.25, abs=1.0)
    assert m.teleports == 0
    # the incident's queue makes stops of both kinds (SUMO's counts every dip below
    # 0.1 m/s in a creeping queue, the queue-style one only after 10 km/h again)
    assert m.stops > 0.05 and m.queue_stops > 0.05


@pytest.mark.requires_sumo
def test_vehicles_still_waiting_to_enter_count_their_wait_in_tts_and_delay(
        book, single_section_net, tmp_path, monkeypatch):
    # no cool-down and more demand than the blocked section takes: at the end vehicles of
    # the window are still waiting to be inserted. TTS counts them (their wait), as SUMO's
    # tripinfo does for the undeparted (departDelay); they were left out before.
    ti = tmp_path / 'ti.xml'
    sumo_options(monkeypatch, '--tripinfo-output.write-unfinished', 'true',
                 '--tripinfo-output.write-undeparted', 'true')
    scenario = dataclasses.replace(book.get('smoke'), demand_factors=(1.8,),
                                   incident=IncidentSpec(120, 600))
    plan = realise(scenario, 1)
    result = run(RunSetup(plan, book, net=single_section_net, tripinfo_file=ti), NoControl())
    m, end = result.metrics, result.end_s
    records = [t for t in ET.parse(ti).getroot().iter('tripinfo')
               if not t.get('id').startswith('incident_')]
    undeparted = [t for t in records if float(t.get('depart')) < 0]
    inserted = [t for t in records if float(t.get('depart')) >= 0]

    def scheduled(t):
        return (end if float(t.get('depart')) < 0 else float(t.get('depart'))) - \
            float(t.get('departDelay'))
    window = [t for t in records if scenario.warmup_s <= scheduled(t) < scenario.duration_s]
    waiting = [t for t in undeparted if t in window]
    assert len(waiting) > 50 and result.pending_at_end >= len(waiting)
    tts_s = sum(float(t.get('departDelay')) + (float(t.get('duration')) if t in inserted
                                               else 0.0) for t in window)
    # (tripinfo prints its times to 2 decimals)
    assert m.tts_veh_h == pytest.approx(tts_s / 3600, abs=len(window) * 0.01 / 3600)
    assert m.unfinished + m.completed == len(window)
    wait_h = sum(float(t.get('departDelay')) for t in waiting) / 3600
    assert m.delay_veh_h > wait_h > 1.0


@pytest.mark.requires_sumo
def test_a_vehicle_under_way_has_a_lowered_limit_counted_as_delay_as_a_finished_one(
        book, single_section_net, tmp_path, monkeypatch):
    # a finished trip's delay is timed against the limits of the run's start; one still
    # under way took SUMO's time loss, against the limits in force, so a controller that
    # lowered them had less delay where the cohort was incomplete
    from sim_ros.runner import prepare_run
    sumo_options(monkeypatch, '--tripinfo-output.write-unfinished', 'true')
    plan = realise(dataclasses.replace(book.get('smoke'), duration_s=300.0, warmup_s=0.0), 1)
    gap = {}
    for limit in (None, 60.0):
        ti = tmp_path / f'ti_{limit}.xml'
        (tmp_path / str(limit)).mkdir()
        sim = prepare_run(RunSetup(plan, book, net=single_section_net, tripinfo_file=ti),
                          tmp_path / str(limit))
        with sim:
            if limit:
                sim.set_speed_limit(1, limit)
            while sim.time_s < 300:
                sim.advance()
            open_ = [p for p in sim.passages if math.isnan(p.arrive_s) and p.kind == 'mainline']
        sumo_loss = {t.get('id'): float(t.get('timeLoss'))      # SUMO's, at the end
                     for t in ET.parse(ti).getroot().iter('tripinfo')}
        assert len(open_) > 100
        gap[limit] = sum(p.loss_s - sumo_loss[p.vehicle] - (p.depart_s - p.scheduled_s)
                         for p in open_) / len(open_)
    # the same limits: SUMO's time loss but for the drivers' speed factors and the
    # junctions; 60 km/h on section 1: its lost time counts (about 19 s a vehicle here)
    assert abs(gap[None]) < 6.0 and gap[60.0] > 12.0


def fcd_queue_stops(path: Path) -> dict[str, int]:
    """Queue-style stops per vehicle from SUMO's own FCD output alone: the speed falls below
    5 km/h, and the next stop counts only after it has risen above 10 km/h again."""
    stops: dict[str, int] = {}
    armed: dict[str, bool] = {}
    for _, el in ET.iterparse(path):
        if el.tag == 'vehicle':
            vid, v_kmh = el.get('id'), float(el.get('speed')) * 3.6
            if armed.setdefault(vid, True):
                if v_kmh < 5.0:
                    stops[vid] = stops.get(vid, 0) + 1
                    armed[vid] = False
            elif v_kmh > 10.0:
                armed[vid] = True
        elif el.tag == 'timestep':
            el.clear()
    return stops


@pytest.mark.requires_sumo
def test_queue_stops_agree_with_an_fcd_count(make_sim, single_section_net, tmp_path,
                                             monkeypatch):
    # every vehicle's queue-style stops (at the signal, on the ramp, finished or not),
    # against a count from SUMO's FCD output
    fcd = tmp_path / 'fcd.xml'
    sumo_options(monkeypatch, '--fcd-output', str(fcd), '--fcd-output.attributes', 'speed')
    p = make_sim(single_section_net, duration_s=300, warmup_s=0, factor=1.4)
    sim = Simulation(p.net, p.settings, p.routes_file, seed=p.seed, run_dir=p.run_dir,
                     tripinfo_file=tmp_path / 'ti.xml', track='all')
    with sim:
        while sim.time_s < 300:
            sim.advance()
        trips = sim.trips + sim.open_trips()
    counted = fcd_queue_stops(fcd)
    assert len(trips) > 500
    assert sum(t.queue_stops for t in trips) > 100     # the signal and the ramp stop them
    assert {t.vehicle: t.queue_stops for t in trips} == {
        t.vehicle: counted.get(t.vehicle, 0) for t in trips}


@pytest.mark.requires_sumo
def test_section_density_is_the_vehicles_on_its_edges_per_km_from_fcd(
        make_sim, single_section_net, tmp_path, monkeypatch):
    # the agent's state and the feedback law's input: each cycle's density is the mean of
    # the 5 s samples of the vehicles on the section's edges over its length, here counted
    # independently from SUMO's FCD output
    fcd = tmp_path / 'fcd.xml'
    sumo_options(monkeypatch, '--fcd-output', str(fcd), '--fcd-output.attributes', 'lane')
    p = make_sim(single_section_net, duration_s=300, warmup_s=0, factor=1.4)
    section = single_section_net.layout.sections[0]
    readings = []
    with p:
        while p.time_s < 300:
            p.advance()
            readings.append(p.read_sections()[0])
    samples: dict[float, int] = {}
    for _, el in ET.iterparse(fcd):
        if el.tag == 'timestep':
            t = float(el.get('time'))
            samples[t] = sum(1 for v in el.iter('vehicle')
                             if v.get('lane').rsplit('_', 1)[0] in section.edges)
            el.clear()
    km = section.length_m / 1000.0
    cycles = [c for c in range(len(readings)) if 30.0 * c + 29.5 in samples]   # all
    # the seam samples after the step that ends at 5 s, 10 s, ...; SUMO's FCD writes a
    # step's state under the time the step began (0.5 s earlier)
    expected = [sum(samples[t - 0.5] for t in (30.0 * c + 5.0 * k for k in range(1, 7)))
                / 6 / km for c in cycles]
    assert len(cycles) == len(readings) == 10 and max(expected) > 30
    assert [readings[c].density_veh_km for c in cycles] == pytest.approx(expected, rel=1e-9)


@pytest.mark.requires_sumo
def test_teleports_are_counted(book, single_section_net):
    settings = dataclasses.replace(book.settings, time_to_teleport_s=20.0)
    scenario = dataclasses.replace(book.get('smoke'), incident=IncidentSpec(120, 600),
                                   demand_factors=(1.6,))
    result = run(RunSetup(realise(scenario, 1), dataclasses.replace(book, settings=settings),
                          net=single_section_net), NoControl())
    teleported = sum(p.teleports for p in result.passages)
    assert result.metrics.teleports == teleported > 0


@pytest.mark.requires_sumo
@pytest.mark.slow
def test_high_freeway_demand_enters_the_corridor_without_a_hidden_backlog(book, corridor_net,
                                                                          tmp_path):
    # high, seed 9: 9,399 veh/h at the freeway entry. Inserted only at the start of the
    # insertion stretch, 253 vehicles waited unseen after 10 minutes (1,165 at the end of
    # the run); entering at a free place of it, the demand gets in.
    from sim_ros.runner import prepare_run
    sc = dataclasses.replace(book.get('high'), duration_s=600.0, warmup_s=0.0)
    plan = realise(sc, 9)
    sim = prepare_run(RunSetup(plan, book, net=corridor_net), tmp_path)
    with sim:
        while sim.time_s < 600:
            sim.advance()
        backlog, inflow = sim.pending_vehicles(), sim.read_sections()[0].inflow_veh_h
    assert backlog <= 10
    assert inflow > 8000


@pytest.mark.requires_sumo
def test_each_trip_matches_its_tripinfo_record(make_sim, single_section_net, tmp_path,
                                               sumo_records):
    ti = tmp_path / 'ti.xml'
    sim = make_sim(single_section_net, tripinfo_file=ti, duration_s=300, warmup_s=60)
    with sim:
        while sim.time_s < 300:
            sim.advance()
        trips = {t.vehicle: t for t in sim.trips}
    records = {t.get('id'): t for t in ET.parse(ti).getroot().iter('tripinfo')}
    left_entry = entry_exit_times(ti)
    assert trips and set(trips) <= set(records)
    for vid, trip in trips.items():
        assert trip.depart_s == float(records[vid].get('depart'))
        assert trip.arrive_s == pytest.approx(float(records[vid].get('arrival')), abs=1e-6)
        assert trip.enter_s == pytest.approx(left_entry[vid], abs=1e-6)
        assert trip.depart_s < trip.enter_s < trip.arrive_s


# -- Signals -------------------------------------------------------------------------------

@pytest.mark.requires_sumo
def test_set_signal_plan_runs_the_5_phase_program(make_sim, isolated_net, book):
    settings = book.settings
    links = isolated_net.layout.intersections[0].links
    sim = make_sim(isolated_net, duration_s=120, warmup_s=0)
    with sim:
        default = sim.signal_program(1)
        assert [d for d, _ in default] == [12, 3, 26, 3, 12, 3, 16, 3, 8, 3, 1]
        greens = [20, 20, 20, 15, 9]
        sim.set_signal_plan(1, 100, greens)
        sim.advance()
        program = sim.signal_program(1)
        assert [d for d, _ in program] == [20, 3, 20, 3, 20, 3, 15, 3, 9, 3, 1]
        assert sum(d for d, _ in program) == 100 == sum(greens) + settings.lost_time_s
        assert [d for d, _ in program[1::2]] == [settings.yellow_s] * 5
        assert program[-1] == (settings.all_red_s, 'r' * 16)
        phase1 = program[0][1]
        assert len(phase1) == 16
        assert [i for i, c in enumerate(phase1) if c == 'G'] == \
            [i for i, (d, _) in enumerate(links) if d == 'S']
        assert all('y' in state for _, state in program[1::2])
        with pytest.raises(ValueError, match='greens sum to 85'):
            sim.set_signal_plan(1, 100, [20, 20, 20, 15, 10])
        with pytest.raises(ValueError, match='invalid'):
            sim.set_signal_plan(1, 100, [20, 20, 20, 24])
        with pytest.raises(ValueError, match='invalid'):
            sim.set_signal_plan(1, 100, [20, 20, 20, 30, -6])
        for k in (0, 2, 1.5):   # the isolated network has intersection 1 only
            with pytest.raises(ValueError, match=r'the network has intersections 1\.\.1'):
                sim.set_signal_plan(k, 100, greens)
        assert sim.signal_program(1) == program


@pytest.mark.requires_sumo
def test_a_new_signal_plan_waits_for_the_cycle_boundary(make_sim, isolated_net, book):
    """A plan set mid-cycle never cuts the running green: the default plan (90 s cycle)
    runs to its end, then the new plan starts with its own durations."""
    s = book.settings
    tls = isolated_net.layout.intersections[0].tls
    sim = make_sim(isolated_net, duration_s=240, warmup_s=0)
    with sim:
        sim.advance(20.0)                       # default plan: phase 2's green (15-41 s)
        tl = sim._sumo.trafficlight
        assert tl.getPhase(tls) == 2
        greens = [5, 33, 12, 16, 8]
        sim.set_signal_plan(1, 90, greens)
        # the next 30 s (20-50 s): the rest of phase 2 to 41 s, yellow, phase 3 from 44 s
        assert sim.read_intersections()[0].green_ahead_s == pytest.approx((0, 21, 6, 0, 0))
        seen = []
        while sim.time_s < 90.0 - 1e-9:
            sim.advance(0.5)
            seen.append(tl.getPhase(tls))
        # the default program ran through every phase to its all-red, in order
        assert seen == sorted(seen) and seen[-1] == 10
        sim.advance(0.5)         # t = 90.5: the new plan's phase 1 takes over the green
        assert tl.getPhase(tls) == 0
        assert tl.getNextSwitch(tls) == pytest.approx(90.5 + greens[0])
        assert [d for d, _ in sim.signal_program(1)][::2] == greens + [s.all_red_s]
        # from 90.5 s: phase 1 to 95.5 s, yellow, phase 2 from 98.5 s
        assert sim.read_intersections()[0].green_ahead_s == pytest.approx((5, 22, 0, 0, 0))


@pytest.mark.requires_sumo
def test_set_ramp_red_sets_the_meter_program(make_sim, single_section_net):
    sim = make_sim(single_section_net, duration_s=120, warmup_s=0)
    tl_of = lambda: sim._sumo.trafficlight  # noqa: E731
    with sim:
        def running():
            tl = tl_of()
            prog = tl.getProgram('M1')
            logic = next(x for x in tl.getAllProgramLogics('M1') if x.programID == prog)
            return [(p.duration, p.state) for p in logic.phases]
        assert running() == [(3600.0, 'G')]          # meter off at the start
        sim.set_ramp_red(1, 6.0)
        assert running() == [(3.0, 'G'), (6.0, 'r')]
        sim.advance()
        sim.set_ramp_red(1, 0)
        assert running() == [(3600.0, 'G')]
        with pytest.raises(ValueError, match='section 1: ramp red'):
            sim.set_ramp_red(1, -1)
        with pytest.raises(ValueError, match='section 1: ramp red'):
            sim.set_ramp_red(1, math.nan)
        with pytest.raises(ValueError, match='no freeway section 2'):
            sim.set_ramp_red(2, 6)


@pytest.mark.requires_sumo
def test_set_ramp_red_switches_the_meter_within_a_green(make_sim, single_section_net):
    sim = make_sim(single_section_net, duration_s=120, warmup_s=0)
    with sim:
        sim.advance(10)
        sim.set_ramp_red(1, 6.0)
        states = []
        for _ in range(18):   # two meter cycles
            sim.advance(0.5)
            states.append(sim._sumo.trafficlight.getRedYellowGreenState('M1'))
        assert states.count('r') == 12 and states.count('G') == 6


@pytest.mark.requires_sumo
@pytest.mark.parametrize('red_s', [0.5, 1.0, 2.0])
def test_short_meter_reds_run_at_their_rate(make_sim, single_section_net, red_s):
    # the agent's shortest reds: at the 0.5 s step each cycle is 3 s green then red_s red,
    # so the meter lets a green start every 3 + red_s s
    sim = make_sim(single_section_net, duration_s=120, warmup_s=0)
    with sim:
        sim.advance(10)
        sim.set_ramp_red(1, red_s)
        period = 3.0 + red_s
        states = []
        for _ in range(int(4 * period / 0.5)):   # four meter cycles
            sim.advance(0.5)
            states.append(sim._sumo.trafficlight.getRedYellowGreenState('M1'))
    assert states.count('r') == 4 * red_s / 0.5 and states.count('G') == 4 * 3.0 / 0.5
    greens = sum(1 for a, b in zip(states, states[1:]) if a == 'r' and b == 'G')
    assert greens in (3, 4)


@pytest.mark.requires_sumo
def test_ramp_queue_reading_does_not_hang_on_the_jam_threshold(make_sim, single_section_net):
    # the ramp queue detector's jamThreshold (2 m, below the 2.5 m standstill gap) reads the
    # same jam as SUMO's default 10 m on a standing queue behind a red meter (SUMO 1.28)
    sim = make_sim(single_section_net, duration_s=420, warmup_s=0, factor=1.6)
    q = next(line for line in sim.additional_files[0].read_text().splitlines()
             if 'id="q1"' in line)
    assert 'jamThreshold="2"' in q
    extra = sim.run_dir / 'jam10.add.xml'
    extra.write_text('<additional>' + q.replace('id="q1"', 'id="q1_10"').replace(
        'jamThreshold="2"', 'jamThreshold="10"') + '</additional>')
    sim.additional_files.append(extra)
    with sim:
        sim.set_ramp_red(1, 30.0)
        jams = []
        while sim.time_s < 420:
            sim.advance()
            area = sim._sumo.lanearea
            jams.append((area.getJamLengthMeters('q1'), area.getJamLengthMeters('q1_10')))
    assert max(j for j, _ in jams) > 200
    assert [a for a, _ in jams] == pytest.approx([b for _, b in jams])


@pytest.mark.requires_sumo
def test_metered_onramp_flow_is_bounded_by_the_meter(make_sim, single_section_net):
    sim = make_sim(single_section_net, duration_s=300, warmup_s=0, factor=1.6)
    flows = []
    with sim:
        sim.set_ramp_red(1, 6.0)
        while sim.time_s < 300:
            sim.advance()
            flows.append(sim.read_sections()[0].onramp_flow_veh_h)
    late = flows[4:]                 # from 150 s on, the ramp demand (~750 veh/h) arrives
    # at most 4 greens start in a 30 s window: 4 x 120 veh/h; on average one per 9 s
    assert max(late) <= 4 * 120
    assert sum(late) / len(late) <= 3600 / 9 * 1.1


# -- Speed limits --------------------------------------------------------------------------

def lane_max_speeds(ls, edge: str) -> list[float]:
    """The speed limit of each lane of ``edge`` in SUMO, m/s."""
    return [ls.lane.getMaxSpeed(f'{edge}_{ln}') for ln in range(ls.edge.getLaneNumber(edge))]


@pytest.mark.requires_sumo
def test_set_speed_limit_applies_to_the_section_edges(make_sim, single_section_net):
    lay = single_section_net.layout
    sim = make_sim(single_section_net, duration_s=120, warmup_s=0)
    with sim:
        def max_speeds(edge):
            return lane_max_speeds(sim._sumo, edge)
        sim.set_speed_limit(1, 70)
        for e in lay.sections[0].edges:
            assert max_speeds(e) == pytest.approx([70 / 3.6] * len(max_speeds(e))), e
        for e in ['fw_entry', 'fw_up1', 'fw_exit']:
            assert max_speeds(e) == pytest.approx([100 / 3.6] * 5, abs=0.01), e
        sim.advance()
        assert sim.read_sections()[0].speed_limit_kmh == 70
        for bad in (math.nan, -10.0, 0.0, math.inf):
            with pytest.raises(ValueError, match=r'section 1: speed limit'):
                sim.set_speed_limit(1, bad)
        with pytest.raises(ValueError, match='no freeway section 2'):
            sim.set_speed_limit(2, 80)
        sim.set_upstream_speed_limit(60)
        assert max_speeds('fw_up1') == pytest.approx([60 / 3.6] * 5)
        assert max_speeds('fw_entry') == pytest.approx([100 / 3.6] * 5, abs=0.01)


@pytest.mark.requires_sumo
def test_the_upstream_sign_covers_the_last_l0_metres_of_its_zone(make_sim, corridor_net):
    # v0 over the last L0 of the zone (docs/AGENT.md, "Upstream VSL sign"): the edges from
    # the zone's end back until they cover L0, the others at the freeway speed
    lay = corridor_net.layout
    sim = make_sim(corridor_net, duration_s=60, warmup_s=0)
    with sim:
        ls = sim._sumo
        zone = list(lay.upstream_edges)
        lengths = [ls.lane.getLength(f'{e}_0') for e in zone]
        assert len(zone) >= 3

        def limited():
            return [e for e in zone
                    if lane_max_speeds(ls, e) == pytest.approx([60 / 3.6] * 5)]
        l0 = lengths[-1] + 0.5 * lengths[-2]        # the last edge and part of the next
        sim.set_upstream_speed_limit(60, l0)
        assert limited() == zone[-2:]
        for e in zone[:-2]:
            assert ls.lane.getMaxSpeed(f'{e}_0') == pytest.approx(100 / 3.6, abs=0.01), e
        sim.set_upstream_speed_limit(60, 0.5 * lengths[-1])
        assert limited() == zone[-1:]
        sim.set_upstream_speed_limit(60)                # L0 unset: the whole zone
        assert limited() == zone


@pytest.mark.requires_sumo
def test_merge_lc_advice_informs_right_lane_drivers(book, make_plan, single_section_net,
                                                    tmp_path):
    """Past d_LC = 800 m before the merge the through drivers in
    the right lane are informed (the informed class, which the merge edge's right lane
    disallows) and fewer keep to that lane; drivers bound for the off-ramp are not informed
    and take their exit; nobody stops in the zone; everybody gets their class back once
    past the zone, and when the advice ends the lane allows every class again."""
    from sim_ros.runner import RunSetup, prepare_run
    from sim_ros.sumo_seam import LC_DEFAULT_CLASS, LC_INFORMED_CLASS, LC_ZONE_M
    plan = make_plan(1, duration_s=300, warmup_s=0, factor=1.2)
    section = single_section_net.layout.sections[0]
    merge, diverge = section.merge_edge, section.edges[0]

    def right_lane(on: bool):
        run_dir = tmp_path / f'inform-{on}'
        run_dir.mkdir()
        sim = prepare_run(RunSetup(plan, book, net=single_section_net), run_dir)
        with sim:
            ls = sim._sumo
            zone = sim._lc_advice.zones[1]
            assert zone.closed_lane == f'{merge}_1'          # the acceleration lane is 0
            lengths = [ls.lane.getLength(lane) for lane in zone.lanes]
            assert sum(lengths) - zone.starts[-1] == pytest.approx(LC_ZONE_M)  # cut at d_LC
            sim.advance(60)
            sim.set_lc_advice(1, on)
            ls.route.add('probe_exit', [diverge, section.offramp])
            probes = [f'probe_exit_{i}' for i in range(3)]
            for i, vid in enumerate(probes):
                ls.vehicle.add(vid, 'probe_exit', typeID='car', departLane='1',
                               departPos=str(5 + 40 * i), departSpeed='max')
            exited = set()
            count, stopped, classes = 0, 0, {True: set(), False: set()}
            for second in range(240):
                sim.advance(1)
                vids = [v for lane_id in zone.lanes
                        for v in ls.lane.getLastStepVehicleIDs(lane_id)]
                if second >= 60:
                    count += len(vids)
                stopped += sum(ls.vehicle.getSpeed(v) < 0.1 for v in vids)
                for v in vids:
                    classes[merge in ls.vehicle.getRoute(v)].add(ls.vehicle.getVehicleClass(v))
                exited |= set(ls.edge.getLastStepVehicleIDs(section.offramp)) & set(probes)
                downstream = ls.edge.getLastStepVehicleIDs(section.edges[-1])
                assert all(ls.vehicle.getVehicleClass(v) == LC_DEFAULT_CLASS
                           for v in downstream)                  # past the zone: released
            banned = set(ls.lane.getDisallowed(zone.closed_lane))
            sim.set_lc_advice(1, False)
            sim.advance(1)
            after = {ls.vehicle.getVehicleClass(v) for v in ls.vehicle.getIDList()}
            assert LC_INFORMED_CLASS not in ls.lane.getDisallowed(zone.closed_lane)
            assert after == {LC_DEFAULT_CLASS}
            return count, stopped, classes, exited == set(probes), banned
    off, off_stopped, off_classes, _, off_banned = right_lane(False)
    on, stopped, classes, probes_exited, banned = right_lane(True)
    assert off > 500 and off_stopped == 0 and off_classes[True] == {LC_DEFAULT_CLASS}
    assert LC_INFORMED_CLASS not in off_banned and LC_INFORMED_CLASS in banned
    assert on < 0.6 * off
    assert LC_INFORMED_CLASS in classes[True]               # through drivers: informed
    assert classes[False] == {LC_DEFAULT_CLASS}             # off-ramp drivers: not
    assert probes_exited
    assert stopped == 0


@pytest.mark.requires_sumo
def test_incident_lc_advice_informs_every_lane_and_ends_with_the_incident(
        make_sim, single_section_net):
    """Incident advice: the closed lane disallows the informed class; the
    drivers of every lane past d_LC who pass the incident are informed, none upstream of
    d_LC; their best lanes leave the closed lane; clearing the incident gives everybody
    their class back and the lane its permissions."""
    from sim_ros.sumo_seam import LC_DEFAULT_CLASS, LC_INFORMED_CLASS, LC_ZONE_M
    sim = make_sim(single_section_net, duration_s=300, warmup_s=0, factor=1.2)
    lay = single_section_net.layout
    edge = lay.sections[0].incident_edge
    with sim:
        ls = sim._sumo
        sim.advance(90)
        before = ls.lane.getDisallowed(f'{edge}_{lay.incident_lane}')
        sim.set_incident_lc_advice(True)
        sim.block_incident_lane()
        zone = sim._lc_advice.incident_zone
        assert zone.closed_lane == f'{edge}_{lay.incident_lane}' and zone.blocked
        upstream = sum(ls.lane.getLength(lane) for lane in zone.lanes[1:])
        assert upstream - zone.starts[-1] == pytest.approx(LC_ZONE_M)
        lanes_seen = set()
        for _ in range(60):
            sim.advance(1)
            assert LC_INFORMED_CLASS in ls.lane.getDisallowed(zone.closed_lane)
            for v in sim._lc_advice.informed['incident']:
                lanes_seen.add(ls.vehicle.getLaneIndex(v))
                assert ls.vehicle.getVehicleClass(v) == LC_INFORMED_CLASS
            far = [v for v in ls.lane.getLastStepVehicleIDs(zone.lanes[-1])
                   if ls.vehicle.getLanePosition(v) < zone.starts[-1] - 5]
            assert not set(far) & sim._lc_advice.informed['incident']     # not before d_LC
        on_edge = [v for v in ls.edge.getLastStepVehicleIDs(zone.lanes[1].rsplit('_', 1)[0])
                   if v in sim._lc_advice.informed['incident']]
        assert on_edge
        for v in on_edge:    # the closed lane ends for them at the incident edge
            best = {b[0]: b for b in ls.vehicle.getBestLanes(v)}
            assert best[zone.lanes[1]][1] < 400 and not best[zone.lanes[1]][4]
        assert len(lanes_seen) >= 3                              # every lane, not one
        sim.clear_incident()
        sim.advance(1)
        assert {ls.vehicle.getVehicleClass(v) for v in ls.vehicle.getIDList()} == \
            {LC_DEFAULT_CLASS}
        assert ls.lane.getDisallowed(zone.closed_lane) == before


# -- Readings ------------------------------------------------------------------------------

def finite_non_negative(*values) -> bool:
    return all(math.isfinite(v) and v >= 0 for v in values)


@pytest.mark.requires_sumo
def test_readings_are_well_formed(make_sim, single_section_net):
    sim = make_sim(single_section_net, duration_s=300, warmup_s=0)
    sections, inters = [], []
    with sim:
        while sim.time_s < 300:
            assert sim.advance() == pytest.approx(len(sections) * 30 + 30)
            sections.append(sim.read_sections())
            inters.append(sim.read_intersections())
        # at this demand every vehicle gets in: nothing waits to be inserted
        assert sim.pending_vehicles() == 0
    assert len(sections) == 10
    # the merge's downstream detectors see the traffic (occupancy in %)
    occupancy = [c[0].merge_occupancy_pct for c in sections[2:]]
    assert all(0 <= o < 100 for o in occupancy) and max(occupancy) > 0, occupancy
    crossed = []
    for cycle in sections:
        (r,) = cycle
        assert r.index == 1 and r.length_m == 1600 and r.speed_limit_kmh == 100
        assert finite_non_negative(r.density_veh_km, r.inflow_veh_h, r.outflow_veh_h,
                                   r.onramp_flow_veh_h, r.offramp_flow_veh_h,
                                   r.onramp_queue_m, r.offramp_queue_m)
        assert r.closed_lanes == 0
        assert all(t > 0 for t in r.travel_times_s)
        crossed += r.travel_times_s
    # free flow: 1600 m at 100 km/h is 57.6 s (drivers' speed factors scatter around 1)
    assert len(crossed) > 100
    assert all(0.6 * 57.6 < t < 3 * 57.6 for t in crossed)
    assert 0.85 * 57.6 < sum(crossed) / len(crossed) < 1.3 * 57.6
    late = sections[5:]    # the freeway is filled after ~2 min; input ~6600 veh/h
    assert 3000 < sum(c[0].inflow_veh_h for c in late) / len(late) < 9000
    assert 10 < sum(c[0].density_veh_km for c in late) / len(late) < 100
    assert sum(c[0].offramp_flow_veh_h for c in late) > 0
    for cycle in inters:
        (i,) = cycle
        assert i.index == 1
        assert set(i.counts_veh_h) == set(i.queue_m) == {'E', 'S', 'W', 'N'}
        assert finite_non_negative(*i.counts_veh_h.values(), *i.queue_m.values())
    assert sum(sum(c[0].counts_veh_h.values()) for c in inters) > 0


@pytest.mark.requires_sumo
def test_isolated_intersection_readings(make_sim, isolated_net):
    sim = make_sim(isolated_net, duration_s=120, warmup_s=0)
    with sim:
        for _ in range(4):
            sim.advance()
            assert sim.read_sections() == []
            (i,) = sim.read_intersections()
            assert set(i.queue_m) == {'E', 'S', 'W', 'N'}
            assert finite_non_negative(*i.counts_veh_h.values(), *i.queue_m.values())
        assert sim.trips == []
        with pytest.raises(ValueError, match='no incident site'):
            sim.block_incident_lane()


# -- The incident --------------------------------------------------------------------------

@pytest.mark.requires_sumo
def test_incident_blocks_a_lane_and_clears(make_sim, single_section_net):
    sim = make_sim(single_section_net, duration_s=300, warmup_s=0)
    edge = single_section_net.layout.sections[0].incident_edge
    with sim:
        ls = sim._sumo

        def passing_speeds_kmh(seconds):
            speeds = []
            for _ in range(int(seconds / 5)):
                sim.advance(5)
                speeds += [ls.vehicle.getSpeed(v) * 3.6
                           for v in ls.edge.getLastStepVehicleIDs(edge)
                           if not v.startswith('incident_')]
            return speeds
        sim.advance(90)
        sim.read_sections()
        before = passing_speeds_kmh(30)
        assert sim.read_sections()[0].closed_lanes == 0
        sim.block_incident_lane()
        during = passing_speeds_kmh(60)
        (r,) = sim.read_sections()
        assert r.closed_lanes == 1
        blockers = [v for v in ls.vehicle.getIDList() if v.startswith('incident_')]
        assert len(blockers) == 8           # a 60 m stretch, 7.5 m per vehicle
        assert {ls.vehicle.getLaneID(v) for v in blockers} == {f'{edge}_0'}
        assert all(ls.vehicle.getSpeed(v) == 0 for v in blockers)
        assert [ls.lane.getMaxSpeed(f'{edge}_{ln}') * 3.6 for ln in range(1, 5)] == \
            pytest.approx([40] * 4)          # rubbernecking on the open lanes
        assert before and during
        assert sum(before) / len(before) > 80
        assert sum(during) / len(during) < 50
        sim.clear_incident()
        assert not [v for v in ls.vehicle.getIDList() if v.startswith('incident_')]
        assert [ls.lane.getMaxSpeed(f'{edge}_{ln}') for ln in range(5)] == \
            pytest.approx([100 / 3.6] * 5)
        sim.advance()
        assert sim.read_sections()[0].closed_lanes == 0


# -- Determinism ---------------------------------------------------------------------------

@pytest.mark.requires_sumo
def test_same_seed_same_metrics_other_seed_other_metrics(book, single_section_net):
    short = dataclasses.replace(book.get('smoke'), duration_s=300, warmup_s=60)

    def go(seed):
        return run(RunSetup(realise(short, seed), book, net=single_section_net), NoControl())
    a, b, c = go(1), go(1), go(2)
    assert a.metrics.vehicles > 50
    assert a.metrics == b.metrics
    assert a.section_log == b.section_log and a.intersection_log == b.intersection_log
    assert a.metrics.travel_time_min != c.metrics.travel_time_min
    assert a.metrics.density_series != c.metrics.density_series


# -- Set-up --------------------------------------------------------------------------------

@pytest.mark.requires_sumo
def test_command_line_and_run_folder(book, single_section_net, tmp_path):
    routes = tmp_path / 'r.rou.xml'
    routes.write_text('<routes/>')
    plain = Simulation(single_section_net, book.settings, routes, seed=7)
    cmd = plain.command()
    assert cmd[cmd.index('--seed') + 1] == '7'
    assert cmd[cmd.index('--step-length') + 1] == '0.5'
    assert '--tripinfo-output' not in cmd
    add = ET.parse(plain.additional_files[0]).getroot()
    assert {t.get('id') for t in add.iter('tlLogic')} == {'J1', 'M1'}
    assert plain.run_dir.exists()
    plain.close()                     # never started: only removes its own folder
    assert not plain.run_dir.exists()
    ti = tmp_path / 'ti.xml'
    with_ti = Simulation(single_section_net, book.settings, routes, seed=7,
                         run_dir=tmp_path, tripinfo_file=ti)
    cmd = with_ti.command()
    assert cmd[cmd.index('--tripinfo-output') + 1] == str(ti)
    assert cmd[cmd.index('--device.emissions.probability') + 1] == '1'
