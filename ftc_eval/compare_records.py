"""``compare_records``: check that runs made again reproduce committed records, to the digit.

    evaluate --seeds 1-10 --workers 2 --cache-dir /tmp/again --out /tmp/again-eval
    compare_records /tmp/again docs/results            # which reproduce, which differ
    compare_records /tmp/again docs/results --update   # and take the new records' extra fields

A run is deterministic given its key (scenario, seed, settings and the files its controller
reads), so a record made again has the committed record's every value.  This command
compares each record of FRESH (an evaluation's ``--cache-dir``) with the record of the same
key in COMMITTED (a record folder and its ``<scenario>/`` folders, as ``evaluate --records``
reads them) on everything a run decides: its metrics, its density series, its speed field,
when it ended and what it left.  Only the wall time may differ.

``--update`` replaces each committed record that reproduces with the new one, which may hold
fields the committed one lacks (e.g. the per-cycle queue series), keeping the committed wall
time (the docs cite the records' medians); a record that differs is never replaced.
Exit status: 0 every compared record reproduces, 1 some differ or are damaged (named, not
compared), 2 bad input.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import json
from pathlib import Path
import sys

from ftc_contracts.console import error
from ftc_contracts.files import write_text_atomic
from ftc_contracts.processes import stops_on_ctrl_c

from .harness import damage, is_run_key, usable

#: What a run decides: the fields two runs of one key must share.
DECIDED = ('scenario', 'controller', 'seed', 'duration_s', 'warmup_s', 'metrics',
           'density_series', 'demand_factor', 'incident', 'warmup_s_used', 'duration_s_used',
           'end_s', 'peak_vehicles', 'pending_at_end', 'speed_field')


def _records(folder: Path, nested: bool
             ) -> tuple[dict[str, tuple[Path, dict]], list[str]]:
    """(key -> (path, record) of the usable records in ``folder`` (and one level down),
    ``'<path>: <what is wrong>'`` of each damaged one)."""
    paths = [p for p in (*folder.glob('*.json'), *(folder.glob('*/*.json') if nested else ()))
             if is_run_key(p.stem)]     # a record is named by its key (not results.json)
    out: dict[str, tuple[Path, dict]] = {}
    damaged = []
    for path in sorted(paths):
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            damaged.append(f'{path}: cannot be read as JSON ({type(exc).__name__}: {exc})')
            continue
        why = damage(record, path.stem)
        if why is not None:
            damaged.append(f'{path}: {why}')
        elif usable(record, path.stem):
            out[path.stem] = (path, record)
    return out, damaged


def differences(fresh: dict, committed: dict) -> list[str]:
    """The decided fields (metrics by name) in which two records of one key differ."""
    out = []
    for name in DECIDED:
        a, b = fresh.get(name), committed.get(name)
        if name == 'metrics' and isinstance(a, dict) and isinstance(b, dict):
            out += [f'metrics.{m}' for m in sorted(set(a) | set(b)) if a.get(m) != b.get(m)]
        elif a != b:
            out.append(name)
    return out


def compare(fresh_dir: Path, committed_dir: Path, update: bool = False
            ) -> tuple[list[str], dict[str, list[str]], list[str], int, list[str]]:
    """(keys that reproduce, key -> differing fields, fresh keys not committed, records
    replaced, damaged records of either folder, ``'<path>: <what>'``); with ``update`` the
    committed records that reproduce and differ in another field (the wall time, a new
    field) are replaced by the fresh ones."""
    fresh, damaged = _records(fresh_dir, nested=False)
    committed, damaged_committed = _records(committed_dir, nested=True)
    damaged += damaged_committed
    same, differ, absent, replaced = [], {}, [], 0
    for key, (_, record) in fresh.items():
        if key not in committed:
            absent.append(key)
            continue
        path, old = committed[key]
        diff = differences(record, old)
        if diff:
            differ[key] = diff
            continue
        same.append(key)
        # the committed wall time stays: docs cite the records' medians
        new = dict(record, wall_s=old['wall_s']) if 'wall_s' in old else record
        if update and new != old:
            write_text_atomic(path, json.dumps(new), fsync=True)
            replaced += 1
    return same, differ, absent, replaced, damaged


@stops_on_ctrl_c('compare_records')
def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog='compare_records', description=__doc__.splitlines()[0],
                                allow_abbrev=False)
    p.add_argument('fresh', type=Path, help="folder of the records made again (a --cache-dir)")
    p.add_argument('committed', type=Path,
                   help='folder of the committed records and its <scenario>/ folders')
    p.add_argument('--update', action='store_true',
                   help='replace each committed record that reproduces with the new one')
    args = p.parse_args(argv)
    for what, folder in (('fresh', args.fresh), ('committed', args.committed)):
        if not folder.is_dir():
            error('compare_records', f'{what} {folder} is not a folder')
            return 2
    try:
        same, differ, absent, replaced, damaged = compare(args.fresh, args.committed,
                                                          args.update)
    except OSError as exc:     # a folder that cannot be written; each record is whole
        error('compare_records', f'--update: {exc}')
        return 2
    for key, fields in sorted(differ.items()):
        # its run, as its fresh record names it (the key's fields: the same in both)
        r = json.loads((args.fresh / f'{key}.json').read_text())
        print(f'{key} ({r["scenario"]} {r["controller"]} seed {r["seed"]}) differs in '
              f'{", ".join(fields)}')
    print(f'{len(same)} of {len(same) + len(differ)} records reproduce'
          + (f' ({replaced} replaced)' if args.update else '')
          + (f'; {len(absent)} new records have no committed record' if absent else ''))
    for line in damaged:    # neither compared nor replaced
        print(f'damaged, not compared: {line}')
    return 1 if differ or damaged else 0


if __name__ == '__main__':
    sys.exit(main())
