"""Small builders the tests share (importable: pytest puts test/ on sys.path)."""
from __future__ import annotations

import os
from pathlib import Path

from ftc_contracts.config import config_path
from ftc_contracts.control import ControlLayout, ControlledSection, NoControl


def control_layout(*sections: tuple, warmup_s: float = 0.0, seed: int = 0) -> ControlLayout:
    """A ControlLayout from ``(index, has_onramp[, lanes[, intersection]])`` tuples: 1600 m
    sections with an off-ramp, 5 lanes and intersection = index unless given."""
    out = []
    for index, onramp, *rest in sections:
        lanes = rest[0] if rest else 5
        beside = rest[1] if len(rest) > 1 else index
        out.append(ControlledSection(index, 1600.0, lanes, onramp, True, beside))
    return ControlLayout(tuple(out), warmup_s, seed)


class Crashy(NoControl):
    """Fails in seed 2 (a Python error) and kills its worker process on every attempt in
    seed 3 (like a SUMO crash): for the evaluation's fault tests on either backend."""

    name = 'crashy'

    def reset(self, layout):
        if layout.seed == 2:
            raise RuntimeError('boom in seed 2')
        if layout.seed == 3:
            os._exit(3)
        super().reset(layout)


#: The paper's deployment of the agent: greedy on the table wherever it has a value, no
#: fallback law, the upstream sign over the incident too (the code defaults; the shipped
#: ``config/agent.yaml`` deploys on evidence and falls back on the law for the incident).
PAPER_DEPLOYMENT = dict(agent=dict(deploy_min_visits=0, fallback='none',
                                   fallback_scope='always'),
                        upstream_vsl=dict(during_incident='true'))


def agent_yaml(path, **sections) -> Path:
    """Write the shipped ``config/agent.yaml`` to ``path`` with keys of its sections set, as
    ``section=dict(key=value)`` (values written as YAML text): a key's line is replaced
    where the section has it, and added under the section's header where not."""
    lines = config_path('agent.yaml').read_text(encoding='utf-8').splitlines()
    for section, keys in sections.items():
        header = lines.index(f'{section}:')
        end = next((j for j in range(header + 1, len(lines))
                    if lines[j] and not lines[j].startswith((' ', '#'))), len(lines))
        for key, value in keys.items():
            line = f'  {key}: {value}'
            at = next((j for j in range(header + 1, end)
                       if lines[j].startswith(f'  {key}:')), None)
            if at is None:
                lines.insert(header + 1, line)
                end += 1
            else:
                lines[at] = line
    path = Path(path)
    path.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    return path


def paper_agent_yaml(path, **sections) -> Path:
    """:func:`agent_yaml` from :data:`PAPER_DEPLOYMENT`, then ``sections`` over it."""
    merged = {k: dict(v) for k, v in PAPER_DEPLOYMENT.items()}
    for section, keys in sections.items():
        merged.setdefault(section, {}).update(keys)
    return agent_yaml(path, **merged)
