"""The errors of field data: a malformed row, and data that are missing.

Both are :class:`~ftc_contracts.config.ConfigError` (a ``ValueError``), so that the
commands that read config files report them the same way: one line, exit status 2.
"""
from __future__ import annotations

from pathlib import Path

from ftc_contracts.config import ConfigError


class FieldDataError(ConfigError):
    """Field data that cannot be used (malformed, inconsistent or incomplete)."""


class FieldFormatError(FieldDataError):
    """A malformed row: the message names the file, the line and the column (1-based)."""

    def __init__(self, file: str | Path, line: int, column: int, name: str, message: str):
        self.file, self.line, self.column = str(file), int(line), int(column)
        super().__init__(f'{file}:{line}: column {column} ({name}): {message}')


class MissingDataError(FieldDataError):
    """Stations, movements or intervals the demand needs are absent (named in the message)."""
