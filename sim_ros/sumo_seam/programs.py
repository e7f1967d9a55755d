"""Pure tables of the seam: the 5-phase signal and ramp-meter programs, the incident scene,
and the SUMO additional file (detectors + default programs) of a run.

Units: time s, length m. The detectors and the phase plan: docs/CORRIDOR.md,
docs/INTERFACES.md.
"""
from __future__ import annotations

from pathlib import Path
import xml.etree.ElementTree as ET

from ..network import APPROACHES, Layout
from ..scenario import SimulationSettings

#: Phase contents of the 5-phase plan: (approach, movement) pairs served in each phase.
PHASE_MOVEMENTS: tuple[frozenset[tuple[str, str]], ...] = (
    frozenset({('S', 'l'), ('S', 't'), ('S', 'r')}),
    frozenset({('S', 't'), ('S', 'r'), ('N', 't'), ('N', 'r')}),
    frozenset({('N', 'l'), ('N', 't'), ('N', 'r')}),
    frozenset({('W', 't'), ('W', 'r'), ('E', 't'), ('E', 'r')}),
    frozenset({('W', 'l'), ('E', 'l')}),
)
INCIDENT_ROUTE = 'incident_route'
#: Vehicle ids of the stopped vehicles of the incident scene start with this.
BLOCKER_PREFIX = 'incident_'
VEH_SPACE_M = 7.5
ADDITIONAL_FILE = 'detectors_signals.add.xml'


def labelled_signal_phases(links: list[tuple[str, str]], greens_s: list[float],
                           yellow_s: float, all_red_s: float
                           ) -> list[tuple[float, str, int]]:
    """The (duration s, state, plan phase) phases of the 5-phase plan for a signal's link
    table; the plan phase is 1..5 for a green and 0 for a yellow or the all-red.

    Each phase j is followed by a yellow for the movements that stop at the end of it
    (movements that carry on into phase j+1 stay green); phase 5 is followed by an all-red.
    """
    if len(greens_s) != 5:
        raise ValueError(f'a 5-phase plan needs 5 greens, got {len(greens_s)}')
    phases = []
    for j, green in enumerate(greens_s):
        served = PHASE_MOVEMENTS[j]
        nxt = PHASE_MOVEMENTS[j + 1] if j < 4 else frozenset()
        phases.append((green, ''.join('G' if mv in served else 'r' for mv in links), j + 1))
        if yellow_s > 0:
            phases.append((yellow_s, ''.join(
                ('G' if mv in nxt else 'y') if mv in served else 'r' for mv in links), 0))
    if all_red_s > 0:
        phases.append((all_red_s, 'r' * len(links), 0))
    return [p for p in phases if p[0] > 0]


def signal_phases(links: list[tuple[str, str]], greens_s: list[float], yellow_s: float,
                  all_red_s: float) -> list[tuple[float, str]]:
    """The (duration s, state) phases of the 5-phase plan (:func:`labelled_signal_phases`)."""
    return [(d, s) for d, s, _ in labelled_signal_phases(links, greens_s, yellow_s, all_red_s)]


def meter_phases(red_s: float, green_s: float) -> list[tuple[float, str]]:
    """Ramp-meter program: a fixed green and a red of ``red_s`` (0 = meter off)."""
    if red_s <= 0:
        return [(3600.0, 'G')]
    return [(green_s, 'G'), (red_s, 'r')]


def incident_blockers(layout: Layout, length_m: float
                      ) -> tuple[list[str], list[tuple[str, float]]]:
    """The incident scene: the blockers' route and their (vehicle id, position m) on the
    incident lane. Stopped vehicles fill the blocked stretch, as a crash scene does."""
    sec = layout.sections[layout.incident_section - 1]
    edge = sec.incident_edge
    route = [edge, sec.edges[sec.edges.index(edge) + 1]]
    n = max(1, int(length_m // VEH_SPACE_M))
    return route, [(f'{BLOCKER_PREFIX}{j}', length_m - 1.0 - j * VEH_SPACE_M)
                   for j in range(n)]


def lane_counts(net_file: Path) -> dict[str, int]:
    """Lanes of each (non-internal) edge of a SUMO network file."""
    return {e.get('id'): len(e.findall('lane'))
            for e in ET.parse(net_file).getroot().iter('edge')
            if e.get('function') != 'internal'}


#: How far before an approach lane's stop line its instant loop lies (``stop_line_log``), m.
STOP_LINE_LOOP_M = 0.5


def read_stop_line_crossings(path: Path) -> dict[tuple[int, str, int], list[float]]:
    """The stop-line crossings an instant-loop file of ``write_additional`` holds:
    (intersection, approach D, lane) -> the times, s, at which vehicles' rear bumpers left
    the loop (the HCM's crossing: the rear axle over the stop line), in order. Raises
    ``ValueError`` naming the file if it is not such a file."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise ValueError(f'{path}: not a stop-line log ({exc})') from exc
    out: dict[tuple[int, str, int], list[float]] = {}
    for ev in root.iter('instantOut'):
        if ev.get('state') != 'leave':
            continue
        det = ev.get('id', '')
        head, _, lane = det.partition('_')
        if not (head.startswith('sl') and len(head) >= 4 and lane.isdigit()):
            raise ValueError(f'{path}: detector {det!r} is not a stop-line loop sl<k><D>_<lane>')
        key = (int(head[2:-1]), head[-1], int(lane))
        out.setdefault(key, []).append(float(ev.get('time')))
    for times in out.values():
        times.sort()
    return out


#: Where ALINEA's detectors lie: this far into the edge after the acceleration lane, m.
MERGE_DETECTOR_M = 40.0


def after_merge(sec) -> str | None:
    """The mainline edge after section ``sec``'s acceleration lane (None: no on-ramp)."""
    if not sec.merge_edge or sec.merge_edge not in sec.edges:
        return None
    j = sec.edges.index(sec.merge_edge) + 1
    return sec.edges[j] if j < len(sec.edges) else None


def write_additional(layout: Layout, settings: SimulationSettings, lanes: dict[str, int],
                     run_dir: Path, stop_line_log: Path | None = None) -> list[Path]:
    """Detectors and the default signal programs, as SUMO additional files in ``run_dir``.

    With ``stop_line_log``, every intersection approach lane also gets an instant loop
    ``sl{k}{D}_{lane}`` :data:`STOP_LINE_LOOP_M` before its stop line, which writes each
    vehicle's passage (SUMO's interpolated times, s) to that file
    (:func:`read_stop_line_crossings`).
    """
    lay, s = layout, settings
    period = s.control_period_s
    lines = ['<additional>']
    for sec in lay.sections:
        first = sec.edges[0]
        for ln in range(lanes[first]):
            lines.append(f'  <inductionLoop id="in{sec.index}_{ln}" lane="{first}_{ln}" '
                         f'pos="1" period="{period}" file="NUL"/>')
        if sec.onramp:
            lines.append(f'  <inductionLoop id="on{sec.index}" '
                         f'lane="{sec.onramp_meter_edge}_0" pos="-1" period="{period}" '
                         f'file="NUL"/>')
            # (jamThreshold 2 m reads the same queue as SUMO's default 10 m: test_seam)
            lines.append(f'  <laneAreaDetector id="q{sec.index}" lanes="{sec.onramp}_0 '
                         f'{sec.onramp_meter_edge}_0" pos="0" endPos="-1" '
                         f'period="{period}" file="NUL" jamThreshold="2"/>')
            # the ramp's arrivals, where the cross street's ramp link starts: its demand
            lines.append(f'  <inductionLoop id="oa{sec.index}" lane="x{sec.index}_toramp_0" '
                         f'pos="1" period="{period}" file="NUL"/>')
            lines.append(f'  <laneAreaDetector id="qs{sec.index}" '
                         f'lane="x{sec.index}_toramp_0" pos="0" endPos="-1" '
                         f'period="{period}" file="NUL"/>')
        down = after_merge(sec)
        if down is not None:   # just downstream of the merge: ALINEA's detector
            for ln in range(lanes[down]):
                lines.append(f'  <inductionLoop id="dn{sec.index}_{ln}" lane="{down}_{ln}" '
                             f'pos="{MERGE_DETECTOR_M}" period="{period}" file="NUL"/>')
        if sec.offramp:   # off{i} on lane 0, off{i}_{ln} on any further lane
            for ln in range(lanes[sec.offramp]):
                lid = f'off{sec.index}' + (f'_{ln}' if ln else '')
                lines.append(f'  <inductionLoop id="{lid}" lane="{sec.offramp}_{ln}" '
                             f'pos="5" period="{period}" file="NUL"/>')
                lines.append(f'  <laneAreaDetector id="oq{sec.index}_{ln}" '
                             f'lane="{sec.offramp}_{ln}" pos="0" endPos="-0.1" '
                             f'period="{period}" file="NUL"/>')
    if lay.exit_edge:
        for ln in range(lanes[lay.exit_edge]):
            lines.append(f'  <inductionLoop id="exit_{ln}" lane="{lay.exit_edge}_{ln}" '
                         f'pos="1" period="{period}" file="NUL"/>')
    for inter in lay.intersections:
        for d in APPROACHES:
            link, app = inter.approaches[d]
            n_link = lanes[link]
            for ln in range(n_link):
                lines.append(f'  <inductionLoop id="c{inter.index}{d}_{ln}" '
                             f'lane="{link}_{ln}" pos="2" period="{period}" file="NUL"/>')
            for ln in range(4):
                # the link lane feeding approach lane ln (2 link lanes: 0 0 1 1; 3: 0 0 1 2)
                feeder = min(n_link - 1, (ln * n_link) // 4)
                lines.append(f'  <laneAreaDetector id="a{inter.index}{d}_{ln}" '
                             f'lanes="{link}_{feeder} {app}_{ln}" pos="0" endPos="-0.1" '
                             f'period="{period}" file="NUL"/>')
            if stop_line_log is not None:
                for ln in range(lanes[app]):
                    lines.append(f'  <instantInductionLoop id="sl{inter.index}{d}_{ln}" '
                                 f'lane="{app}_{ln}" pos="-{STOP_LINE_LOOP_M}" '
                                 f'file="{stop_line_log}"/>')
    plan = s.default_signal_plan
    for inter in lay.intersections:
        lines.append(f'  <tlLogic id="{inter.tls}" type="static" programID="plan" '
                     f'offset="0">')
        for dur, state in signal_phases(inter.links, list(plan.greens_s), s.yellow_s,
                                        s.all_red_s):
            lines.append(f'    <phase duration="{dur}" state="{state}"/>')
        lines.append('  </tlLogic>')
    for sec in lay.sections:
        if sec.meter_tls:
            lines.append(f'  <tlLogic id="{sec.meter_tls}" type="static" '
                         f'programID="meter" offset="0">')
            for dur, state in meter_phases(0.0, s.meter_green_s):
                lines.append(f'    <phase duration="{dur}" state="{state}"/>')
            lines.append('  </tlLogic>')
    lines.append('</additional>')
    path = run_dir / ADDITIONAL_FILE
    path.write_text('\n'.join(lines) + '\n')
    return [path]
