"""Typed reading of ``config/feedback.yaml``: the feedback baselines' parameters as data.

:func:`load_feedback_config` parses the file into a frozen
:class:`ftc_ros.baselines.feedback.FeedbackConfig`; a missing or unknown key, a wrong type or an
out-of-range value raises :class:`ftc_contracts.config.ConfigError` whose message starts with
``<file>: <dotted.key>:``.  Zhang and Ioannou's VSL constants are written in their own
units (mi/h, veh/mi over the lanes of their example) and converted here (1 mi = 1.609344 km,
per lane).  The bottleneck capacities, the capacity drop, the free-flow speed and the
triangular fundamental diagram are not repeated in the file: they are read from
``config/agent.yaml`` through :func:`ftc_ros.agent.config.load_agent_config`, the agent's
own reader.
"""
from __future__ import annotations

from pathlib import Path

from ftc_contracts.config import ConfigError, Section, config_path, load_yaml
from ftc_ros.agent.config import AgentConfig, load_agent_config
from ftc_ros.baselines.feedback import (KM_PER_MILE, AlineaController, FeedbackConfig,
                                       FeedbackController)

__all__ = ['ConfigError', 'law_constants', 'load_fallback', 'load_feedback_config']


def _read(top: Section) -> dict:
    top.reject_unknown({'feedback'})
    fb = top.section('feedback')
    fb.reject_unknown({'critical_density_veh_km_lane', 'alinea', 'queue_override', 'vsl'})
    al = fb.section('alinea')
    al.reject_unknown({'gain_veh_h_per_percent', 'occupancy_setpoint_percent',
                       'rate_min_veh_h', 'rate_max_veh_h', 'snap_red'})
    qo = fb.section('queue_override')
    qo.reject_unknown({'enabled', 'queue_max_m', 'jam_spacing_m'})
    vsl = fb.section('vsl')
    vsl.reject_unknown({'lambda_mi_h', 'delta1_veh_mi', 'delta2_veh_mi', 'example_lanes'})
    setpoint = al.number('occupancy_setpoint_percent', min=0, max=100)
    if not 0 < setpoint < 100:
        raise al.error('must lie in (0, 100)', 'occupancy_setpoint_percent')
    critical = fb.number('critical_density_veh_km_lane', min=0)
    if critical <= 0:
        raise fb.error('must be > 0', 'critical_density_veh_km_lane')
    lanes = vsl.integer('example_lanes', min=1)

    def positive(section, key: str) -> float:   # named by its key, not the law's field
        value = section.number(key, min=0)
        if value <= 0:
            raise section.error('must be > 0', key)
        return value
    values = dict(
        critical_density_veh_km_lane=critical,
        occupancy_setpoint_percent=setpoint,
        alinea_gain_veh_h_per_percent=positive(al, 'gain_veh_h_per_percent'),
        rate_min_veh_h=al.number('rate_min_veh_h', min=1),
        rate_max_veh_h=al.number('rate_max_veh_h', min=1),
        snap_red=al.boolean('snap_red'),
        queue_override=qo.boolean('enabled'),
        queue_max_m=qo.number('queue_max_m', min=1),
        jam_spacing_m=qo.number('jam_spacing_m', min=1),
        vsl_gain_kmh=positive(vsl, 'lambda_mi_h') * KM_PER_MILE,
        vsl_delta1_veh_km_lane=positive(vsl, 'delta1_veh_mi') / KM_PER_MILE / lanes,
        vsl_delta2_veh_km_lane=vsl.number('delta2_veh_mi', min=0) / KM_PER_MILE / lanes,
    )
    if values['rate_min_veh_h'] >= values['rate_max_veh_h']:
        raise al.error('rate_min_veh_h must be below rate_max_veh_h', 'rate_min_veh_h')
    if values['vsl_delta2_veh_km_lane'] >= values['vsl_delta1_veh_km_lane']:
        raise vsl.error('delta2_veh_mi must be below delta1_veh_mi', 'delta2_veh_mi')
    return values


def law_constants(agent: AgentConfig) -> dict:
    """The bottleneck and fundamental-diagram parameters of ``config/agent.yaml``."""
    return dict(capacity_no_incident_veh_h=agent.capacity_no_incident_veh_h,
                capacity_incident_veh_h=agent.capacity_incident_veh_h,
                capacity_drop_factor=agent.capacity_drop_factor,
                free_flow_speed_kmh=agent.free_flow_speed_kmh,
                backward_wave_speed_kmh=agent.upstream_vsl.backward_wave_speed_kmh,
                jam_density_veh_km_lane=agent.upstream_vsl.jam_density_veh_km_lane)


def load_feedback_config(path: str | Path | None = None, *,
                         agent_path: str | Path | None = None) -> FeedbackConfig:
    """Read ``config/feedback.yaml`` (or ``path``) into a :class:`FeedbackConfig`, with
    C_b, eps0, v_f, w and rho_j from ``config/agent.yaml`` (or ``agent_path``).

    Raises:
        ConfigError: Unreadable or malformed file, missing/unknown key, bad value.
    """
    path = Path(path) if path is not None else config_path('feedback.yaml')
    values = _read(load_yaml(path))
    agent = load_agent_config(agent_path)
    try:
        return FeedbackConfig(**values, **law_constants(agent))
    except ValueError as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f'{path} (with {agent.path}): {exc}') from exc


def load_fallback(agent: AgentConfig, path: str | Path | None = None
                  ) -> AlineaController | None:
    """The law an agent falls back on where its table has no evidence (``agent.fallback``),
    on ``config/feedback.yaml`` (or ``path``) with the agent's own ``agent.yaml``: a
    :class:`FeedbackController` for ``feedback``, an :class:`AlineaController` (the meters
    alone) for ``alinea``, None for ``none``.

    Raises:
        ConfigError: As :func:`load_feedback_config`.
    """
    if agent.fallback == 'none':
        return None
    law = FeedbackController if agent.fallback == 'feedback' else AlineaController
    return law(load_feedback_config(path, agent_path=agent.path or None))
