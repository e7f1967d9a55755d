"""Small builders the tests share (importable: pytest puts test/ on sys.path)."""
from __future__ import annotations

from ftc_contracts.control import ControlLayout, ControlledSection


def control_layout(*sections: tuple, warmup_s: float = 0.0, seed: int = 0) -> ControlLayout:
    """A ControlLayout from ``(index, has_onramp[, lanes[, intersection]])`` tuples: 1600 m
    sections with an off-ramp, 5 lanes and intersection = index unless given."""
    out = []
    for index, onramp, *rest in sections:
        lanes = rest[0] if rest else 5
        beside = rest[1] if len(rest) > 1 else index
        out.append(ControlledSection(index, 1600.0, lanes, onramp, True, beside))
    return ControlLayout(tuple(out), warmup_s, seed)
