"""Versioned, pickle-free persistence of the FTC Q-table.

:func:`save_qtable` writes a :class:`~ftc_ros.agent.qlearning.QTable` (or a
:class:`~ftc_ros.agent.qlearning.QAgent`'s table) atomically as a NumPy ``.npz`` archive
(``format_version`` 1: a JSON header and the ``states``, ``q``, ``visits`` and ``streak``
arrays); :func:`load_qtable` reads it with ``allow_pickle=False`` and refuses, with a
:class:`QTableError`, a corrupt file, another format version or action list, or (given
``expected_spec``) another discretisation spec.

Units: Q-values dimensionless, visit counts and streaks in updates.  See docs/AGENT.md
("Files").
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
import json
import os
from pathlib import Path
from typing import Any
import zipfile
import zlib

import numpy as np

from ftc_contracts.files import FileKind, atomic_file
from ftc_ros.agent.mdp import ACTIONS, DiscretisationSpec
from ftc_ros.agent.qlearning import QAgent, QTable

FORMAT_NAME = 'ftc_ros.qtable'
FORMAT_VERSION = 1

_ARRAYS = ('header', 'states', 'q', 'visits', 'streak')


def _holds_table_arrays(path: Path) -> bool:
    try:
        with zipfile.ZipFile(path) as z:
            return {f'{a}.npy' for a in _ARRAYS} <= set(z.namelist())
    except zipfile.BadZipFile:
        return False


#: what an output table may replace: a Q-table file (an .npz of its arrays, perhaps of
#: another run), not any other .npz or zip given by mistake
QTABLE_FILE = FileKind('a Q-table file', _holds_table_arrays)


class QTableError(ValueError):
    """A Q-table file cannot be used; the message names the file and the reason."""

    def __init__(self, path: str | os.PathLike, reason: str):
        super().__init__(f'{os.fspath(path)}: {reason}')
        self.path = os.fspath(path)
        self.reason = reason


@dataclass(frozen=True)
class LoadedQTable:
    """Result of :func:`load_qtable`.

    Attributes:
        table: The Q-table (spec, gamma and tolerance from the file).
        metadata: The free-form metadata saved with it.
        format_version: Format version of the file.
    """

    table: QTable
    metadata: dict = field(default_factory=dict)
    format_version: int = FORMAT_VERSION


def _actions_list() -> list:
    return [dict(index=a.index, vsl_change_kmh=a.vsl_change_kmh, red_s=a.red_s,
                 lc_on=a.lc_on) for a in ACTIONS]


def save_qtable(path: str | os.PathLike, agent_or_table: QAgent | QTable,
                metadata: Mapping[str, Any] | None = None) -> Path:
    """Write the Q-table atomically to ``path`` (conventionally ``*.npz``); return the path.

    Args:
        path: Target file; its directory must exist.  An existing file is replaced only
            once the new one is complete on disk.
        agent_or_table: A :class:`QAgent` (its table is saved) or a :class:`QTable`.
        metadata: JSON-serialisable mapping (no NaN/inf) stored with the table.

    Raises:
        TypeError, ValueError: ``metadata`` is not JSON-serialisable.
        OSError: Writing failed; the previous file, if any, is unchanged and the temporary
            file is removed.
    """
    table = agent_or_table.table if isinstance(agent_or_table, QAgent) else agent_or_table
    if not isinstance(table, QTable):
        raise TypeError(f'expected a QAgent or QTable, got {type(agent_or_table).__name__}')
    header = dict(format=FORMAT_NAME, format_version=FORMAT_VERSION,
                  spec=table.spec.to_dict(), gamma=table.gamma, tolerance=table.tolerance,
                  actions=_actions_list(), metadata=dict(metadata or {}))
    header_bytes = json.dumps(header, allow_nan=False, sort_keys=True).encode('utf-8')
    states, q, visits, streak = table.to_arrays()

    target = Path(path)
    with atomic_file(target, 'wb', fsync=True) as handle:
        np.savez_compressed(handle, header=np.frombuffer(header_bytes, dtype=np.uint8),
                            states=states, q=q, visits=visits, streak=streak)
    _fsync_directory(target.parent)
    return target


def _fsync_directory(directory: Path) -> None:
    """Make the rename durable where the platform allows it (POSIX)."""
    try:
        dir_fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dir_fd)
    except OSError:
        pass
    finally:
        os.close(dir_fd)


def load_qtable(path: str | os.PathLike,
                expected_spec: DiscretisationSpec | None = None) -> LoadedQTable:
    """Read a Q-table written by :func:`save_qtable`.

    Args:
        path: The file.
        expected_spec: If given, the file's discretisation must equal it.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        QTableError: Corrupt or truncated file, unexpected arrays or shapes, bad header,
            unsupported format version, different action list, or spec mismatch.
    """
    path = Path(path)
    if path.is_dir():
        raise QTableError(path, 'is a folder, not a Q-table file')
    if not path.is_file():
        raise FileNotFoundError(f'{path}: no such Q-table file')
    with open(path, 'rb') as f:
        magic = f.read(4)
    if magic != b'PK\x03\x04':   # not even the start of a zip archive
        raise QTableError(path, 'not a Q-table file: a Q-table is an .npz (zip) archive '
                          'written by train_agent or learn_from_bags')
    try:
        with np.load(path, allow_pickle=False) as archive:
            names = set(archive.files)
            if names != set(_ARRAYS):
                raise QTableError(path, f'not a Q-table archive: arrays {sorted(names)}, '
                                  f'expected {sorted(_ARRAYS)}')
            arrays = {name: archive[name] for name in _ARRAYS}
    except QTableError:
        raise
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        raise QTableError(path, f'corrupt or truncated file ({type(exc).__name__}: {exc})') \
            from exc

    header = _read_header(path, arrays['header'])
    version = header.get('format_version')
    if header.get('format') != FORMAT_NAME:
        raise QTableError(path, f'header format is {header.get("format")!r}, '
                          f'expected {FORMAT_NAME!r}')
    if version != FORMAT_VERSION:
        raise QTableError(path, f'unsupported format_version {version!r} '
                          f'(this code reads {FORMAT_VERSION})')
    missing = {'spec', 'gamma', 'tolerance', 'actions', 'metadata'} - set(header)
    if missing:
        raise QTableError(path, f'header lacks {sorted(missing)}')
    if header['actions'] != _actions_list():
        raise QTableError(
            path, 'the action list in the file differs from ftc_ros.agent.mdp.ACTIONS')
    if not isinstance(header['metadata'], dict):
        raise QTableError(path, 'header metadata is not a JSON object')
    try:
        spec = DiscretisationSpec.from_dict(header['spec'])
    except (TypeError, ValueError) as exc:
        raise QTableError(path, f'bad discretisation spec: {exc}') from exc
    if expected_spec is not None and spec != expected_spec:
        raise QTableError(path, 'discretisation spec differs from the expected one: '
                          + _spec_difference(spec, expected_spec))
    try:
        table = QTable.from_arrays(spec, header['gamma'], header['tolerance'],
                                   arrays['states'], arrays['q'], arrays['visits'],
                                   arrays['streak'])
    except (TypeError, ValueError) as exc:
        raise QTableError(path, f'bad table arrays: {exc}') from exc
    return LoadedQTable(table=table, metadata=header['metadata'], format_version=version)


def _read_header(path: Path, raw: np.ndarray) -> dict:
    if raw.dtype != np.uint8 or raw.ndim != 1:
        raise QTableError(path, f'header array has dtype {raw.dtype} and shape {raw.shape}, '
                          'expected uint8 (n,)')
    try:
        header = json.loads(raw.tobytes().decode('utf-8'))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise QTableError(path, f'header is not valid UTF-8 JSON ({exc})') from exc
    if not isinstance(header, dict):
        raise QTableError(path, 'header is not a JSON object')
    return header


def _spec_difference(found: DiscretisationSpec, expected: DiscretisationSpec) -> str:
    found_d, expected_d = found.to_dict(), expected.to_dict()
    parts = [f'{key}: file {found_d[key]!r} != expected {expected_d[key]!r}'
             for key in found_d if found_d[key] != expected_d[key]]
    return '; '.join(parts)
