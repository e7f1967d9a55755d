"""Building networks with netconvert, and the cache of built networks.

Built networks are cached under a folder named by a hash of their description, of the
netconvert version and of :data:`_GENERATOR_VERSION`; each is built in a temporary folder and
moved into place only when complete, so a failed build leaves nothing half-written. The
cache is ``$FTC_CACHE_DIR`` or ``~/.cache/ftc_ros``. Lengths are in m, speeds in km/h (the
plain XML and the .net.xml in m/s). See docs/CORRIDOR.md ("Networks").
"""
from __future__ import annotations

from dataclasses import dataclass
import fcntl
import hashlib
import os
from pathlib import Path
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET

from .generate import _generate
from .layout import MOVEMENT_LANES, Layout
from .spec import NetworkSpec, load_network_spec


class NetworkBuildError(RuntimeError):
    """netconvert is missing or failed."""


def find_binary(name: str) -> str:
    """Locate a SUMO binary (``sumo``, ``netconvert``): SUMO_HOME/bin, the eclipse-sumo
    wheel, then PATH. Raises :class:`NetworkBuildError` naming what was searched."""
    searched = []
    home = os.environ.get('SUMO_HOME')
    if home:
        cand = Path(home) / 'bin' / name
        searched.append(str(cand))
        if cand.exists():
            return str(cand)
    try:
        import sumo  # the eclipse-sumo wheel (optional, so imported here)
        cand = Path(sumo.SUMO_HOME) / 'bin' / name
        searched.append(str(cand))
        if cand.exists():
            return str(cand)
    except Exception:  # noqa: BLE001 - wheel not installed
        searched.append('python package eclipse-sumo (not importable)')
    found = shutil.which(name)
    if found:
        return found
    searched.append('PATH')
    raise NetworkBuildError(f'SUMO binary {name!r} not found (searched {", ".join(searched)}). '
                            'Install eclipse-sumo (pip) or set SUMO_HOME.')


def _netconvert_version(binary: str) -> str:
    out = subprocess.run([binary, '--version'], capture_output=True, text=True, check=False)
    return out.stdout.splitlines()[0] if out.stdout else 'unknown'


def cache_dir() -> Path:
    """Where built networks are kept: ``$FTC_CACHE_DIR`` or ``~/.cache/ftc_ros``."""
    root = os.environ.get('FTC_CACHE_DIR')
    return Path(root) if root else Path.home() / '.cache' / 'ftc_ros'


@dataclass(frozen=True)
class BuiltNetwork:
    spec: NetworkSpec
    folder: Path
    layout: Layout

    @property
    def net_file(self) -> Path:
        return self.folder / 'net.net.xml'


#: Bump when the generator changes what it writes, so cached networks are rebuilt.
_GENERATOR_VERSION = 'gen-2'


def build_network(spec: NetworkSpec, *, cache: Path | None = None,
                  force: bool = False) -> BuiltNetwork:
    """Build (or reuse from the cache) the SUMO network for ``spec``.

    A cached network is a folder named by the digest of its inputs, moved into place whole
    once built. Processes that need the same network at once (the workers of an
    evaluation on a cold cache) take turns on a lock file in the cache's ``locks`` folder:
    the first builds it, the others find it built.
    """
    binary = find_binary('netconvert')
    key = hashlib.sha256((spec.digest() + _netconvert_version(binary) + _GENERATOR_VERSION)
                         .encode()).hexdigest()[:16]
    root = (cache or cache_dir()) / 'networks'
    folder = root / f'{spec.name}-{key}'
    if not force and (folder / 'layout.json').exists():
        return _cached(spec, folder)
    root.mkdir(parents=True, exist_ok=True)
    locks = root.parent / 'locks'   # kept: a lock file removed under a waiter is no lock
    locks.mkdir(exist_ok=True)
    with open(locks / f'network-{folder.name}.lock', 'a') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)   # released when the file closes
        if not force and (folder / 'layout.json').exists():
            return _cached(spec, folder)   # built by another process meanwhile
        return _build(spec, binary, root, folder)


def _cached(spec: NetworkSpec, folder: Path) -> BuiltNetwork:
    return BuiltNetwork(spec, folder, Layout.from_json((folder / 'layout.json').read_text()))


def _build(spec: NetworkSpec, binary: str, root: Path, folder: Path) -> BuiltNetwork:
    """Generate the network in a temporary folder of ``root`` and move it to ``folder``."""
    tmp = Path(tempfile.mkdtemp(prefix=f'.{spec.name}-', dir=root))
    try:
        xml, layout = _generate(spec, 'net.net.xml')
        nod, edg, con = xml.write(tmp)
        cmd = [binary, '--node-files', str(nod), '--edge-files', str(edg),
               '--connection-files', str(con), '--output-file', str(tmp / 'net.net.xml'),
               '--no-turnarounds', 'true', '--tls.default-type', 'static',
               '--junctions.corner-detail', '0', '--no-internal-links', 'false',
               '--offset.disable-normalization', 'true', '--tls.yellow.time', '3']
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise NetworkBuildError(f'netconvert failed for network {spec.name!r}:\n'
                                    f'{proc.stderr.strip()[-2000:]}')
        (tmp / 'netconvert.log').write_text(proc.stderr)
        _read_signal_links(tmp / 'net.net.xml', layout)
        (tmp / 'layout.json').write_text(layout.to_json())
        if folder.exists():
            shutil.rmtree(folder)
        os.replace(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return BuiltNetwork(spec, folder, layout)


def _read_signal_links(net_file: Path, layout: Layout) -> None:
    """Fill each intersection's link-index -> (approach, movement) table from the net."""
    root = ET.parse(net_file).getroot()
    by_tls: dict[str, dict[int, tuple[str, str]]] = {}
    for c in root.iter('connection'):
        tl = c.get('tl')
        if not tl or not tl.startswith('J'):
            continue
        frm = c.get('from')  # j{k}_{D}_app
        parts = frm.split('_')
        d = parts[1]
        lane = int(c.get('fromLane'))
        m = next(mv for mv, lanes in MOVEMENT_LANES.items() if lane in lanes)
        by_tls.setdefault(tl, {})[int(c.get('linkIndex'))] = (d, m)
    for inter in layout.intersections:
        table = by_tls.get(inter.tls, {})
        inter.links = [table[i] for i in range(len(table))]


def load_network(name: str, *, path: str | Path | None = None,
                 cache: Path | None = None) -> BuiltNetwork:
    """Read the spec of network ``name`` and build it (cached)."""
    return build_network(load_network_spec(name, path), cache=cache)
