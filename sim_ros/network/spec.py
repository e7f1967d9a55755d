"""The description of a network, read from ``config/networks.yaml``.

A :class:`NetworkSpec` is the arterial, the freeway beside it (none for the isolated
intersection), its sections and the incident site. Its :meth:`NetworkSpec.digest` names the
built network in the cache. Lengths are in m, speeds in km/h. See docs/CORRIDOR.md
("Networks") for the three networks and their dimensions.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
import hashlib
import json
from pathlib import Path

from ftc_contracts.config import Section, config_path, load_yaml


@dataclass(frozen=True)
class FreewaySpec:
    lanes: int
    speed_limit_kmh: float
    entry_m: float
    upstream_zone_m: float
    upstream_zone_edges: int
    exit_m: float
    length_factor: float
    deceleration_lane_m: float
    diverge_to_merge_m: float
    acceleration_lane_m: float
    offramp_m: float
    onramp_storage_m: float
    onramp_meter_to_merge_m: float
    ramp_speed_kmh: float
    #: off-ramp terminal design, one of :data:`OFFRAMP_TERMINALS`
    offramp_terminal: str = 'yield'
    #: how the acceleration lane ends, one of :data:`ONRAMP_MERGES`; None: ``forced``
    onramp_merge: str | None = None

    def __post_init__(self):
        if self.onramp_merge == 'forced':   # the shipped design: one spec, one digest
            object.__setattr__(self, 'onramp_merge', None)


#: ``yield``: a 1-lane off-ramp that yields at the ramp terminal to the cross street both
#: ways. ``free_right``: a 2-lane off-ramp whose right lane turns free (no yield) into its
#: own added lane of the westbound cross street (the third lane of ``j{k}_W_link``), its
#: left lane the left turn east (yields). docs/CORRIDOR.md.
OFFRAMP_TERMINALS = ('yield', 'free_right')

#: ``forced``: the acceleration lane ends with no continuation, so its drivers must change
#: lanes before its end (a ``priority`` node). ``zipper``: it continues into the right lane
#: at a SUMO ``zipper`` node, where its drivers merge in turn with that lane's.
ONRAMP_MERGES = ('forced', 'zipper')


@dataclass(frozen=True)
class ArterialSpec:
    speed_limit_kmh: float
    link_lanes: int
    approach_lanes: int
    approach_m: float
    cross_street_m: float
    ramp_terminal_m: float


@dataclass(frozen=True)
class SectionSpec:
    onramp: bool
    offramp: bool


#: The SUMO junction types at which an incident site's lane can end (``incident.lane_drop``).
LANE_DROPS = ('priority', 'zipper')


@dataclass(frozen=True)
class IncidentSite:
    section: int          # 1-based
    lane: int             # 0 = rightmost
    offset_after_diverge_m: float
    length_m: float
    #: None: the lane runs through the site, and the simulation closes it at the incident;
    #: a SUMO junction type ('priority' or 'zipper'): the lane ends at the site in the
    #: network itself (the site's edge has one lane fewer), at a node of that type.
    lane_drop: str | None = None


#: (part, key) of the optional keys added after the first networks: left out of the
#: digest when unset, so that a network without them keeps its digest (and cache folder).
_OPTIONAL_KEYS = (('incident', 'lane_drop'), ('freeway', 'onramp_merge'))


@dataclass(frozen=True)
class NetworkSpec:
    name: str
    arterial: ArterialSpec
    freeway: FreewaySpec | None
    spacing_m: tuple[float, ...]
    sections: tuple[SectionSpec, ...]
    incident: IncidentSite | None
    section_lengths_m: tuple[float, ...] | None = None

    @property
    def n_intersections(self) -> int:
        return len(self.spacing_m) + 1

    def section_length_m(self, i: int) -> float:
        """Length of freeway section ``i`` (1-based), m."""
        if self.section_lengths_m is not None:
            return self.section_lengths_m[i - 1]
        assert self.freeway is not None
        return self.spacing_m[i - 1] * self.freeway.length_factor

    def digest(self) -> str:
        fields = asdict(self)
        for part, key in _OPTIONAL_KEYS:     # unset, they leave the digests as they were
            if fields[part] is not None and fields[part][key] is None:
                del fields[part][key]
        text = json.dumps(fields, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------------------------------
# Reading the spec
# ---------------------------------------------------------------------------------------
_FREEWAY_KEYS = set(FreewaySpec.__dataclass_fields__)
_ARTERIAL_KEYS = set(ArterialSpec.__dataclass_fields__)


def _read_freeway(s: Section) -> FreewaySpec:
    s.reject_unknown(_FREEWAY_KEYS)
    return FreewaySpec(
        lanes=s.integer('lanes', min=1, max=8),
        speed_limit_kmh=s.number('speed_limit_kmh', min=20, max=200),
        entry_m=s.number('entry_m', min=100),
        upstream_zone_m=s.number('upstream_zone_m', min=100),
        upstream_zone_edges=s.integer('upstream_zone_edges', min=1, max=20),
        exit_m=s.number('exit_m', min=100),
        length_factor=s.number('length_factor', min=0.5, max=2.0),
        deceleration_lane_m=s.number('deceleration_lane_m', min=50),
        diverge_to_merge_m=s.number('diverge_to_merge_m', min=100),
        acceleration_lane_m=s.number('acceleration_lane_m', min=50),
        offramp_m=s.number('offramp_m', min=50),
        onramp_storage_m=s.number('onramp_storage_m', min=300),
        onramp_meter_to_merge_m=s.number('onramp_meter_to_merge_m', min=20),
        ramp_speed_kmh=s.number('ramp_speed_kmh', min=10, max=120),
        offramp_terminal=s.string('offramp_terminal', 'yield', choices=OFFRAMP_TERMINALS),
        onramp_merge=s.string('onramp_merge', choices=ONRAMP_MERGES) if 'onramp_merge' in s
        else None,
    )


def _read_arterial(s: Section) -> ArterialSpec:
    s.reject_unknown(_ARTERIAL_KEYS)
    spec = ArterialSpec(
        speed_limit_kmh=s.number('speed_limit_kmh', min=10, max=120),
        link_lanes=s.integer('link_lanes', min=2, max=2),
        approach_lanes=s.integer('approach_lanes', min=4, max=4),
        approach_m=s.number('approach_m', min=100),
        cross_street_m=s.number('cross_street_m', min=200),
        ramp_terminal_m=s.number('ramp_terminal_m', min=150),
    )
    if spec.ramp_terminal_m <= spec.approach_m + 20:
        raise s.error('must exceed approach_m by more than 20 m', 'ramp_terminal_m')
    return spec


def network_names(path: str | Path | None = None) -> list[str]:
    """The names of the networks in ``path`` (None: the shipped ``networks.yaml``)."""
    path = Path(path) if path is not None else config_path('networks.yaml')
    return list(load_yaml(path).section('networks').keys())


def load_network_spec(name: str, path: str | Path | None = None) -> NetworkSpec:
    """Read network ``name`` from ``networks.yaml`` (or ``path``); errors name the file and
    key."""
    path = Path(path) if path is not None else config_path('networks.yaml')
    top = load_yaml(path)
    nets = top.section('networks')
    if name not in nets:
        raise nets.error(f'unknown network {name!r}; known: {", ".join(nets.keys())}')
    s = nets.section(name)
    s.reject_unknown({'description', 'freeway', 'arterial', 'intersection_spacing_m',
                      'sections', 'incident', 'section_lengths_m'})
    arterial = _read_arterial(s.section('arterial'))
    section_items = s.sections('sections')
    for x in section_items:
        x.reject_unknown({'onramp', 'offramp'})
    sections = tuple(SectionSpec(onramp=x.boolean('onramp'), offramp=x.boolean('offramp'))
                     for x in section_items)
    freeway = _read_freeway(s.section('freeway')) if sections else None
    spacing = tuple(s.numbers('intersection_spacing_m', min=500))
    lengths = None
    if 'section_lengths_m' in s:
        lengths = tuple(s.numbers('section_lengths_m', length=len(sections), min=500))
    n_int = len(spacing) + 1
    if sections and len(sections) > n_int:
        raise s.error(f'{len(sections)} sections need at least {len(sections)} intersections '
                      f'(got {n_int})', 'sections')
    if sections and lengths is None and len(spacing) < len(sections):
        raise s.error('give section_lengths_m when the last section has no intersection '
                      'after it', 'intersection_spacing_m')
    incident = None
    if 'incident' in s:
        x = s.section('incident')
        x.reject_unknown(set(IncidentSite.__dataclass_fields__))
        incident = IncidentSite(
            section=x.integer('section', min=1, max=max(1, len(sections))),
            lane=x.integer('lane', min=0, max=(freeway.lanes - 1) if freeway else 0),
            offset_after_diverge_m=x.number('offset_after_diverge_m', min=10),
            length_m=x.number('length_m', min=10, max=500),
            lane_drop=x.string('lane_drop', choices=LANE_DROPS) if 'lane_drop' in x else None)
        if freeway and (incident.offset_after_diverge_m + incident.length_m
                        > freeway.diverge_to_merge_m - 20):
            raise x.error('the incident stretch must end 20 m before the on-ramp merge',
                          'offset_after_diverge_m')
    spec = NetworkSpec(name=name, arterial=arterial, freeway=freeway, spacing_m=spacing,
                       sections=sections, incident=incident, section_lengths_m=lengths)
    if freeway:
        for i in range(1, len(sections) + 1):
            need = (freeway.deceleration_lane_m + freeway.diverge_to_merge_m
                    + freeway.acceleration_lane_m + 100)
            if spec.section_length_m(i) < need:
                key = 'section_lengths_m' if lengths is not None else 'intersection_spacing_m'
                raise s.error(f'section {i} is {spec.section_length_m(i):.0f} m long, shorter '
                              f'than its interchange ({need:.0f} m)', key)
    return spec
