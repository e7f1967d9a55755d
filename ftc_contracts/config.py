"""Typed reading of the project's YAML files, with errors that name the file and the key.

Every config file is parsed once into plain dataclasses; nothing downstream sees a raw dict.
A malformed file, a missing key, a wrong type or an out-of-range value raises
:class:`ConfigError`, whose message starts with ``<file>: <dotted.key>:``.
"""
from __future__ import annotations

from collections.abc import Iterator
import math
from pathlib import Path
import sys
from typing import Any

import yaml

#: Folder of the shipped configuration (``config/`` in a source checkout).
CONFIG_DIR = Path(__file__).resolve().parent.parent / 'config'


class ConfigError(ValueError):
    """A configuration file is malformed, incomplete or out of range."""


def config_path(name: str) -> Path:
    """Path of a shipped config file, e.g. ``config_path('scenarios.yaml')``.

    Looks in the source checkout first, then in an ament install's ``share/ftc_ros/config``
    (found through the ament index, as on a sourced colcon install), then in the
    environment's own ``share/ftc_ros/config`` (a plain ``pip install .``).
    """
    local = CONFIG_DIR / name
    if local.exists():
        return local
    try:  # installed with colcon: share/ftc_ros/config
        from ament_index_python.packages import get_package_share_directory
        shared = Path(get_package_share_directory('ftc_ros')) / 'config' / name
        if shared.exists():
            return shared
    except Exception:  # noqa: BLE001 - ament index absent or package not installed
        pass
    installed = Path(sys.prefix) / 'share' / 'ftc_ros' / 'config' / name
    return installed if installed.exists() else local


class Section:
    """A read-only view of one mapping in a YAML file that knows where it came from."""

    def __init__(self, data: Any, file: str | Path, key: str = ''):
        self.file = str(file)
        self.key = key
        if not isinstance(data, dict):
            raise self.error(f'expected a mapping, got {type(data).__name__}')
        self.data = data

    # -- errors -------------------------------------------------------------------------
    def _path(self, name: str | None = None) -> str:
        if name is None:
            return self.key or '<top level>'
        return f'{self.key}.{name}' if self.key else name

    def error(self, message: str, name: str | None = None) -> ConfigError:
        return ConfigError(f'{self.file}: {self._path(name)}: {message}')

    # -- access -------------------------------------------------------------------------
    def __contains__(self, name: str) -> bool:
        return name in self.data

    def keys(self) -> Iterator[str]:
        return iter(self.data.keys())

    def raw(self, name: str, default: Any = ...) -> Any:
        if name not in self.data:
            if default is ...:
                raise self.error('missing required key', name)
            return default
        return self.data[name]

    def section(self, name: str, default: Any = ...) -> Section:
        value = self.raw(name, default)
        return Section(value, self.file, self._path(name))

    def sections(self, name: str) -> list[Section]:
        value = self.raw(name)
        if not isinstance(value, list):
            raise self.error(f'expected a list, got {type(value).__name__}', name)
        return [Section(v, self.file, f'{self._path(name)}[{i}]') for i, v in enumerate(value)]

    def number(self, name: str, default: Any = ..., *, min: float | None = None,
               max: float | None = None, integer: bool = False) -> float:
        value = self.raw(name, default)
        return self.check_number(value, name, min=min, max=max, integer=integer)

    def check_number(self, value: Any, name: str, *, min: float | None = None,
                     max: float | None = None, integer: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            hint = ''
            if isinstance(value, str):
                try:
                    if not math.isfinite(float(value)):
                        raise ValueError(value)
                    hint = (' (YAML reads an exponent without a point and a sign as text: '
                            'write 1.0e+9, not 1e9)' if 'e' in value.lower()
                            else ' (a number in quotes is text)')
                except ValueError:
                    pass
            raise self.error(f'expected a number, got {value!r}{hint}', name)
        if not math.isfinite(value):
            raise self.error(f'expected a finite number, got {value!r}', name)
        if integer and int(value) != value:
            raise self.error(f'expected an integer, got {value!r}', name)
        if min is not None and value < min:
            raise self.error(f'{value!r} is below the minimum {min}', name)
        if max is not None and value > max:
            raise self.error(f'{value!r} is above the maximum {max}', name)
        return int(value) if integer else float(value)

    def integer(self, name: str, default: Any = ..., *, min: int | None = None,
                max: int | None = None) -> int:
        return int(self.number(name, default, min=min, max=max, integer=True))

    def numbers(self, name: str, *, length: int | None = None, min: float | None = None,
                max: float | None = None) -> list[float]:
        value = self.raw(name)
        if not isinstance(value, list):
            raise self.error(f'expected a list of numbers, got {value!r}', name)
        if length is not None and len(value) != length:
            raise self.error(f'expected {length} values, got {len(value)}', name)
        return [self.check_number(v, f'{name}[{i}]', min=min, max=max)
                for i, v in enumerate(value)]

    def string(self, name: str, default: Any = ..., *, choices: tuple[str, ...] | None = None
               ) -> str:
        value = self.raw(name, default)
        if not isinstance(value, str):
            raise self.error(f'expected a string, got {value!r}', name)
        if choices is not None and value not in choices:
            raise self.error(f'{value!r} is not one of {", ".join(choices)}', name)
        return value

    def boolean(self, name: str, default: Any = ...) -> bool:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            raise self.error(f'expected true or false, got {value!r}', name)
        return value

    def reject_unknown(self, allowed: set[str]) -> None:
        """Refuse keys this reader does not know, so a typo is not silently ignored."""
        unknown = sorted(set(self.data) - allowed, key=str)   # a key may be a number
        if unknown:
            raise self.error(f'unknown key(s) {", ".join(map(repr, unknown))}; '
                             f'expected some of {", ".join(sorted(allowed))}')


class _UniqueKeyLoader(getattr(yaml, 'CSafeLoader', yaml.SafeLoader)):
    """PyYAML's safe loader (on libyaml where PyYAML has it: a scenarios file reads about
    4 times faster) that refuses a mapping with a key given twice (YAML forbids it;
    PyYAML would keep the last value and hide the first).  A key may still override what a
    merge key (``<<: *anchor``) brings in."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == 'tag:yaml.org,2002:merge':   # '<<:' may be overridden
                continue
            key = self.construct_object(key_node, deep=deep)
            try:
                hash(key)
            except TypeError:   # refused by the base class, with its own message
                continue
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f'key {key!r} is given twice', key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def yaml_error_line(exc: Exception) -> str:
    """PyYAML's error on one line: what it met and where (line and column from 1), with
    what it was parsing, without the multi-line excerpt of the text."""
    problem, mark = getattr(exc, 'problem', None), getattr(exc, 'problem_mark', None)
    if problem is None or mark is None:
        return ' '.join(str(exc).split())
    context = getattr(exc, 'context', None)
    return (f'line {mark.line + 1}, column {mark.column + 1}: {problem}'
            + (f' ({context})' if context else ''))


def load_yaml(path: str | Path) -> Section:
    """Parse a YAML file into a :class:`Section`, naming the file on any failure."""
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as exc:
        raise ConfigError(f'{path}: cannot read: {exc.strerror or exc}') from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f'{path}: not UTF-8 text (byte {exc.start}: {exc.reason})') from exc
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as exc:
        raise ConfigError(f'{path}: malformed YAML: {yaml_error_line(exc)}') from exc
    if data is None:
        raise ConfigError(f'{path}: the file is empty')
    return Section(data, path)
