"""Output files and folders: folders made before a run, files written whole (a reader, or a
second run writing the same file, never sees half)."""
from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
import fcntl
import json
import math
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


def check_folder(folder: Path, what: str) -> None:
    """Check, without making anything, that ``folder`` is a folder or can be made: a run
    that writes into it only at its end then fails at its start, not after its work.

    Raises:
        ConfigError: ``'<what> cannot be made (<reason>)'``.
    """
    folder = Path(folder)
    if folder.is_symlink() and not folder.exists():
        raise ConfigError(f'{what} cannot be made (a link to {os.readlink(folder)}, which '
                          'does not exist)')
    if folder.exists():
        if not folder.is_dir():
            raise ConfigError(f'{what} cannot be made (it is a file)')
        if not os.access(folder, os.W_OK | os.X_OK):
            raise ConfigError(f'{what}: not writable')
        return
    parent = folder.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ConfigError(f'{what} cannot be made ({parent} is a file)')
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f'{what} cannot be made ({parent} is not writable)')


def real_path(path: Path) -> Path:
    """``path`` with its symlinks followed and ``.`` and ``..`` taken, absolute (a symlink
    loop, or a part that does not exist, is left as it stands: the write then fails
    naming it, as it would have)."""
    return Path(os.path.realpath(path))


def hold_file(path: Path, what: str, others: str = 'another run', *, folder: bool = False):
    """Hold the file ``path`` for this process while it writes it: an exclusive lock on
    ``<path>.lock`` beside it, or on ``.<name>.lock`` beside it for a ``folder`` (so that
    holding it makes no folder; the folder it lies in is made if need be).  The lock goes
    when the returned open file is closed, or the process ends (a killed one included).
    The lock is named after the path resolved (:func:`real_path`), so two spellings of one
    file or folder meet the same lock.

    Raises:
        ConfigError: ``'<what>: <path> cannot be written (...)'``, or ``'<what>: <path> is
            held by <others> on this machine ...'``: two writers would save over each
            other.
    """
    path = Path(path)
    real = real_path(path)
    if folder:
        lock_path = real.parent / f'.{real.name}.lock'
    else:
        lock_path = real.with_name(real.name + '.lock')
    try:
        lock_path.parent.mkdir(parents=True, exist_ok=True)
        held = open(lock_path, 'a')
    except OSError as exc:
        raise ConfigError(f'{what}: {path} cannot be written ({exc})') from None
    try:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        held.close()
        raise ConfigError(f'{what}: {path} is held by {others} on this machine; give each '
                          f'its own {what.split()[-1]}') from None
    return held


def _new_file_mode() -> int:
    """The permission bits of a new file here: 0o666 less the process's umask."""
    try:
        with open('/proc/self/status') as f:       # Linux: read without changing it
            umask = next(int(line.split()[1], 8) for line in f if line.startswith('Umask:'))
    except (OSError, StopIteration, ValueError):
        umask = os.umask(0o022)
        os.umask(umask)
    return 0o666 & ~umask


@contextmanager
def atomic_file(path: Path, mode: str = 'w', *, fsync: bool = False) -> Iterator:
    """An open temporary file of its own beside ``path`` (``mode`` ``'w'`` text or ``'wb'``
    binary), renamed over ``path`` once the block completes (``fsync``: flushed to the disk
    first); on an exception it is removed and ``path`` is left as it was.  The file gets
    ``path``'s permissions when it exists, else those of any new file (not ``mkstemp``'s
    0600).

    Two writers at once each write their own temporary file; the last rename wins, whole.
    A ``path`` that is a symlink is written through: its target is replaced, the link
    stays.
    """
    path = real_path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f'.{path.name}-', suffix='.tmp')
    try:
        with os.fdopen(fd, mode, **({} if 'b' in mode else {'encoding': 'utf-8'})) as f:
            yield f
            if fsync:
                f.flush()
                os.fsync(f.fileno())
        os.chmod(tmp, path.stat().st_mode & 0o777 if path.exists() else _new_file_mode())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def write_text_atomic(path: Path, text: str, *, fsync: bool = False) -> None:
    """Write ``text`` to ``path`` whole (:func:`atomic_file`)."""
    with atomic_file(path, 'w', fsync=fsync) as f:
        f.write(text)


def json_text(obj, indent: int | None = 1) -> str:
    """``obj`` as standard JSON: a NaN or infinite float (a metric with no value, e.g. T_t
    of a run in which no trip finished) is written ``null``, which every JSON reader takes
    (Python's ``NaN`` is not JSON)."""
    def clean(o):
        if isinstance(o, float):
            return o if math.isfinite(o) else None
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        return o
    return json.dumps(clean(obj), indent=indent, allow_nan=False)


@dataclass(frozen=True)
class FileKind:
    """What an existing output file must be for a run to replace it: a run's JSON replaces
    an earlier JSON, never the YAML file it was given as an input by mistake."""

    name: str                             #: as the refusal says it, e.g. 'a JSON file'
    test: Callable[[Path], bool]          #: whether the existing file is one


def _head(path: Path, n: int = 4096) -> bytes:
    with open(path, 'rb') as f:
        return f.read(n)


#: what :func:`json_of` gives for a file that is not JSON
NOT_JSON = object()


def json_of(path: Path):
    """The JSON value of the file at ``path``, or :data:`NOT_JSON` (OSError propagates)."""
    try:
        return json.loads(path.read_text(encoding='utf-8'))
    except (UnicodeDecodeError, ValueError):
        return NOT_JSON


JSON_FILE = FileKind('a JSON file', lambda p: json_of(p) is not NOT_JSON)
#: what matplotlib's savefig writes, by the file's extension: PNG, PDF, SVG, (E)PS
FIGURE_FILE = FileKind('a figure (PNG, PDF, SVG or PostScript)',
                       lambda p: _head(p, 8).startswith((b'\x89PNG\r\n\x1a\n', b'%PDF', b'<?xml',
                                                         b'<svg', b'%!PS')))


def written_by(command: str) -> FileKind:
    """A text file that says near its top that ``command`` wrote it."""
    return FileKind(f'a file written by {command}',
                    lambda p: f'Written by {command}'.encode() in _head(p, 1024))


def check_output_file(path: Path, what: str, replaces: FileKind | None = None) -> Path:
    """Make sure a run can write the file ``path`` at its end, before it starts: ``path`` is
    not a folder, and its folder exists (made if need be) and takes a new file; with
    ``replaces``, a file already there is replaced only if it is of that kind.

    Raises:
        ConfigError: ``'<what>: ...'``, ``what`` naming the option and the path.
    """
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f'{what}: is a folder, not a file')
    if replaces is not None and path.is_file():
        try:
            kept = not replaces.test(path)
        except OSError as exc:
            raise ConfigError(f'{what}: cannot be read ({exc})') from exc
        if kept:
            raise ConfigError(f'{what}: exists and is not {replaces.name} (it is kept: give '
                              'another file, or remove it first)')
    real = real_path(path)      # where the write goes (through a symlink: its target's)
    make_folder(real.parent, f'{what}: its folder')
    try:
        fd, tmp = tempfile.mkstemp(dir=real.parent, prefix=f'.{real.name}-', suffix='.tmp')
    except OSError as exc:
        raise ConfigError(f'{what}: cannot be written ({exc})') from exc
    os.close(fd)
    os.unlink(tmp)
    return path
