"""Typed reading of ``config/agent.yaml``: the Q-learning FTC agent's parameters as data.

:func:`load_agent_config` parses the file into a frozen :class:`AgentConfig`; a missing or
unknown key, a wrong type or an out-of-range value raises
:class:`ftc_contracts.config.ConfigError` whose message starts with ``<file>: <dotted.key>:``.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from ftc_contracts.config import ConfigError, Section, config_path, load_yaml
from ftc_ros.agent.mdp import (SPEED_LIMIT_MAX_KMH, SPEED_LIMIT_STEP_KMH, DiscretisationSpec,
                               bin_grid)
from ftc_ros.agent.upstream_vsl import ACTIVATIONS, UpstreamVslConfig

#: Values of ``agent.fallback`` (:attr:`AgentConfig.fallback`).
FALLBACKS = ('none', 'feedback', 'alinea')
#: Values of ``agent.fallback_scope`` (:attr:`AgentConfig.fallback_scope`).
FALLBACK_SCOPES = ('always', 'incident')

__all__ = ['AgentConfig', 'ConfigError', 'load_agent_config']


@dataclass(frozen=True)
class AgentConfig:
    """Parameters of the FTC agent and of its offline training.

    Attributes:
        gamma: Discount factor in [0, 1).
        free_flow_speed_kmh: Free-flow speed v_f, km/h.
        reference_queue_m: Reference on-ramp queue w_r of the reward, m.
        coordinated: Whether the state holds the arterial variables.
        capacity_no_incident_veh_h: Bottleneck capacity C_b without an incident, veh/h.
        capacity_incident_veh_h: Bottleneck capacity C_b while a lane is closed, veh/h.
        capacity_drop_factor: eps0 in (0, 1), unitless.
        tolerance: Convergence threshold on |delta Q|.
        window: Consecutive small updates for a pair to count as converged.
        scenario: Training scenario name in ``scenarios.yaml``.
        episodes: Default number of training episodes per call.
        batch_episodes: Episodes run on one frozen table before the learner applies them.
        workers: Default number of worker processes.
        seed: Default training seed.
        table_path: Default Q-table file; a relative path is taken relative to the ftc_ros
            package folder (so ``data/qtable.npz`` is the table shipped in the package).
        upstream_vsl: The most upstream VSL sign (v0, L0); on by default.
        state_bins: Bin values of the continuous state variables (its ``include_arterial``
            is ignored: :attr:`coordinated` decides); default the paper's.
        deploy_min_visits: Deployment (greedy, not learning) acts on evidence: only actions
            tried at least this many times in the state compete, and a state with none
            holds (action 0).  0 (the default): plain greedy over every available action.
        reward_clip_at_zero: The paper's R = max{0, ...} (True, the default); False leaves
            the clip out, so the reward still ranks the actions in a queue (a variant;
            docs/AGENT.md, "What the table holds in the queue").
        fallback: What deployment does in a section whose state has no action tried at
            least ``max(1, deploy_min_visits)`` times: 'none' (the default) takes the
            greedy choice above (hold where nothing was tried); 'feedback' takes the
            decentralized feedback law's command for that section and cycle
            (``config/feedback.yaml``; docs/AGENT.md, "Deployment on evidence");
            'alinea' takes only the law's ramp red (ALINEA with its queue override), and
            the section's limit and LC advice stay the table's choice.
        fallback_scope: When the fallback applies: 'always' (the default), or 'incident':
            over an incident episode only (from the closure until its queue has cleared,
            :func:`ftc_ros.agent.upstream_vsl.incident_persists`), and after it in each
            section until the law itself releases it (top limit, meter off).
        path: The file read ('' when built by hand).
    """

    gamma: float = 0.8
    free_flow_speed_kmh: float = 100.0
    reference_queue_m: float = 300.0
    coordinated: bool = True
    capacity_no_incident_veh_h: float = 9900.0
    capacity_incident_veh_h: float = 6350.0
    capacity_drop_factor: float = 0.05
    tolerance: float = 0.01
    window: int = 3
    scenario: str = 'training'
    episodes: int = 200
    batch_episodes: int = 4
    workers: int = 2
    seed: int = 1
    table_path: str = 'data/qtable.npz'
    upstream_vsl: UpstreamVslConfig = UpstreamVslConfig()
    state_bins: DiscretisationSpec = DiscretisationSpec()
    deploy_min_visits: int = 0
    fallback: str = 'none'
    fallback_scope: str = 'always'
    reward_clip_at_zero: bool = True
    path: str = ''

    def resolved_table_path(self) -> Path:
        """The default Q-table file, with a relative path resolved in the package."""
        p = Path(self.table_path)
        return p if p.is_absolute() else Path(__file__).resolve().parent.parent / p

    def spec(self) -> DiscretisationSpec:
        """The state discretisation (:attr:`state_bins`), with or without the arterial
        variables as :attr:`coordinated` says."""
        return replace(self.state_bins, include_arterial=self.coordinated)

    def bottleneck_capacity_veh_h(self, closed_lanes: int) -> float:
        """C_b for a section with ``closed_lanes`` closed lanes, veh/h."""
        return self.capacity_incident_veh_h if closed_lanes > 0 \
            else self.capacity_no_incident_veh_h


def _read(top: Section) -> dict:
    top.reject_unknown({'agent', 'convergence', 'training', 'upstream_vsl', 'state_bins'})
    agent = top.section('agent')
    agent.reject_unknown({'gamma', 'free_flow_speed_kmh', 'reference_queue_m', 'coordinated',
                          'bottleneck_capacity_veh_h', 'capacity_drop_factor',
                          'deploy_min_visits', 'fallback', 'fallback_scope',
                          'reward_clip_at_zero'})
    gamma = agent.number('gamma', min=0)
    if gamma >= 1:
        raise agent.error(f'{gamma!r} must be below 1', 'gamma')
    cap = agent.section('bottleneck_capacity_veh_h')
    cap.reject_unknown({'no_incident', 'incident'})
    eps0 = agent.number('capacity_drop_factor', min=0)
    if not 0 < eps0 < 1:
        raise agent.error(f'{eps0!r} must lie in (0, 1)', 'capacity_drop_factor')
    conv = top.section('convergence')
    conv.reject_unknown({'tolerance', 'window'})
    tolerance = conv.number('tolerance', min=0)
    if tolerance <= 0:
        raise conv.error('must be > 0', 'tolerance')
    train = top.section('training')
    train.reject_unknown({'scenario', 'episodes', 'batch_episodes', 'workers', 'seed',
                          'table_path'})
    values = dict(
        gamma=gamma,
        free_flow_speed_kmh=agent.number('free_flow_speed_kmh', min=1),
        reference_queue_m=agent.number('reference_queue_m', min=1),
        coordinated=agent.boolean('coordinated'),
        capacity_no_incident_veh_h=cap.number('no_incident', min=1),
        capacity_incident_veh_h=cap.number('incident', min=1),
        capacity_drop_factor=eps0,
        deploy_min_visits=agent.integer('deploy_min_visits', 0, min=0),
        fallback=agent.string('fallback', 'none', choices=FALLBACKS),
        fallback_scope=agent.string('fallback_scope', 'always', choices=FALLBACK_SCOPES),
        reward_clip_at_zero=agent.boolean('reward_clip_at_zero', True),
        tolerance=tolerance,
        window=conv.integer('window', min=1),
        scenario=train.string('scenario'),
        episodes=train.integer('episodes', min=1),
        batch_episodes=train.integer('batch_episodes', min=1),
        workers=train.integer('workers', min=1),
        seed=train.integer('seed', min=0),
        table_path=train.string('table_path'),
    )
    if 'upstream_vsl' in top:
        values['upstream_vsl'] = _upstream_vsl(top.section('upstream_vsl'))
    if not values['table_path']:
        raise train.error('must not be empty', 'table_path')
    if 'state_bins' in top:
        values['state_bins'] = _state_bins(top.section('state_bins'))
    return values


def _upstream_vsl(up: Section) -> UpstreamVslConfig:
    """The ``upstream_vsl`` section: the most upstream sign (v0, L0)."""
    up.reject_unknown({'enabled', 'backward_wave_speed_kmh', 'jam_density_veh_km_lane',
                       'critical_density_veh_km_lane', 'l0_margin', 'l0_min_m',
                       'speed_min_kmh', 'lane_drop_offset_m', 'activation',
                       'during_incident', 'merge_density_veh_km_lane', 'confirm_cycles',
                       'merge_reach_sections'})
    speed_min = up.number('speed_min_kmh', min=SPEED_LIMIT_STEP_KMH, max=SPEED_LIMIT_MAX_KMH)
    steps = speed_min / SPEED_LIMIT_STEP_KMH
    if abs(steps - round(steps)) > 1e-9:
        raise up.error(f'{speed_min!r} is not a multiple of {SPEED_LIMIT_STEP_KMH:g} km/h '
                       '(the VSL grid)', 'speed_min_kmh')
    return UpstreamVslConfig(
        enabled=up.boolean('enabled'),
        backward_wave_speed_kmh=up.number('backward_wave_speed_kmh', min=1),
        jam_density_veh_km_lane=up.number('jam_density_veh_km_lane', min=1),
        critical_density_veh_km_lane=up.number('critical_density_veh_km_lane', min=1),
        l0_margin=up.number('l0_margin', min=1), l0_min_m=up.number('l0_min_m', min=0),
        speed_min_kmh=speed_min, lane_drop_offset_m=up.number('lane_drop_offset_m', min=0),
        activation=up.string('activation', 'queue', choices=ACTIVATIONS),
        during_incident=up.boolean('during_incident', True),
        merge_density_veh_km_lane=(up.number('merge_density_veh_km_lane', min=1)
                                   if 'merge_density_veh_km_lane' in up else None),
        confirm_cycles=up.integer('confirm_cycles', 1, min=1),
        merge_reach_sections=(up.integer('merge_reach_sections', min=1)
                              if 'merge_reach_sections' in up else None))


# state_bins key -> DiscretisationSpec field; each value is [first, last, step].
_STATE_BIN_KEYS = {'density_veh_km': 'density_bins_veh_km',
                   'net_flow_veh_h': 'net_flow_bins_veh_h',
                   'demand_veh_h': 'demand_bins_veh_h',
                   'onramp_queue_m': 'onramp_queue_bins_m'}


def load_state_bin_presets(path: str | Path | None = None) -> dict[str, DiscretisationSpec]:
    """The named discretisations of ``config/state_bins.yaml`` (or ``path``).

    Raises:
        ConfigError: Unreadable or malformed file, or a bad preset (named with its key).
    """
    top = load_yaml(Path(path) if path is not None else config_path('state_bins.yaml'))
    top.reject_unknown({'presets'})
    presets = top.section('presets')
    out = {name: _state_bins(presets.section(name)) for name in presets.keys()}
    if not out:
        raise presets.error('no preset')
    return out


#: The most bin values a state variable may have (the paper's have 3 to 10).
MAX_BINS = 1000


def _state_bins(section: Section) -> DiscretisationSpec:
    """The optional ``state_bins`` section: ``key: [first, last, step]`` per variable; an
    absent key keeps the paper's bins."""
    section.reject_unknown(set(_STATE_BIN_KEYS))
    grids = {}
    for key, field in _STATE_BIN_KEYS.items():
        if key not in section:
            continue
        first, last, step = section.numbers(key, length=3, min=0)
        if step <= 0 or last <= first:
            raise section.error(f'[{first}, {last}, {step}] needs first < last and a step '
                                '> 0', key)
        count = (last - first) / step
        if count + 1 > MAX_BINS:
            raise section.error(f'[{first}, {last}, {step}] gives {count + 1:.3g} bins; at '
                                f'most {MAX_BINS} (a tabular state of that many values is '
                                'never learnt)', key)
        if abs(count - round(count)) > 1e-9:
            raise section.error(f'last - first = {last - first} is not a multiple of the '
                                f'step {step}', key)
        grids[field] = bin_grid(first, last, step)
    return DiscretisationSpec(**grids)


def load_agent_config(path: str | Path | None = None) -> AgentConfig:
    """Read ``config/agent.yaml`` (or ``path``) into an :class:`AgentConfig`.

    Raises:
        ConfigError: Unreadable or malformed file, missing/unknown key, bad value.
    """
    path = Path(path) if path is not None else config_path('agent.yaml')
    return AgentConfig(path=str(path), **_read(load_yaml(path)))
