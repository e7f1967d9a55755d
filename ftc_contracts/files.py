"""Output files and folders: folders made before a run, files written whole (a reader, or a
second run writing the same file, never sees half)."""
from __future__ import annotations

import os
from pathlib import Path
import tempfile

from ftc_contracts.config import ConfigError


def make_folder(folder: Path, what: str) -> None:
    """Make ``folder`` (and its parents) before a run writes into it.

    Raises:
        ConfigError: It cannot be made: ``'<what> cannot be made (<reason>)'``, ``what``
            naming the option and the path.
    """
    try:
        Path(folder).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f'{what} cannot be made ({exc})') from exc


def write_text_atomic(path: Path, text: str, *, fsync: bool = False) -> None:
    """Write ``text`` to ``path`` through a temporary file of its own in the same folder,
    renamed over ``path`` once complete (``fsync``: flushed to the disk first).

    Two writers at once each write their own temporary file; the last rename wins, whole.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f'.{path.name}-', suffix='.tmp')
    try:
        with os.fdopen(fd, 'w', encoding='utf-8') as f:
            f.write(text)
            if fsync:
                f.flush()
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
