"""``import_demand``: PeMS station 5-minute files and turning counts -> a demand file.

    import_demand --pems d07_text_station_5min_2019_04_0[2-4].txt.gz \\
        --mapping config/field_data/corridor_stations.yaml --counts counts.csv \\
        --start 07:00 --end 09:00 --out config/field_data/demand_i710_am.yaml

The demand file is ``config/demand.yaml``'s format with a ``profile`` (docs/FIELD_DATA.md);
a scenario names it with ``demand_source: {file: ...}``. The gaps (samples not used) are
listed on stderr and in the file's header. Exit status 2 on bad input, with a one-line
message.
"""
from __future__ import annotations

import argparse
from pathlib import Path
import sys

from ftc_contracts.config import ConfigError
from ftc_contracts.console import error
from ftc_contracts.files import check_output_file, write_text_atomic
from ftc_contracts.processes import stops_on_ctrl_c

from ..demand import load_demand_table
from ..network import load_network_spec
from .pems import load_station_map
from .profile import ImportOptions
from .table import demand_yaml, field_demand


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='import_demand', description='Convert PeMS station 5-minute files and '
        'turning-movement counts into a demand file (docs/FIELD_DATA.md).')
    p.add_argument('--pems', nargs='+', type=Path, default=[], metavar='FILE',
                   help='PeMS station 5-minute text files (.txt or .txt.gz), one or more days')
    p.add_argument('--mapping', type=Path, help='station map (YAML) of the PeMS files')
    p.add_argument('--counts', type=Path, help='turning-count CSV')
    p.add_argument('--network', help='network (default: the station map\'s, else corridor)')
    p.add_argument('--networks-file', type=Path, default=None, metavar='FILE',
                   help='the networks file of --network (default: the shipped '
                        'config/networks.yaml; a corridor of your own: docs/CORRIDOR.md)')
    p.add_argument('--base', type=Path, default=None,
                   help='table for what the field data do not give (default: the shipped '
                        'demand.yaml; required with --networks-file)')
    d = ImportOptions()
    p.add_argument('--start', default=d.start_time, help='window start, HH:MM (run time 0)')
    p.add_argument('--end', default=d.end_time, help='window end, HH:MM')
    p.add_argument('--interval', type=int, default=d.interval_s,
                   help='profile interval, s (a multiple of 300)')
    p.add_argument('--min-observed', type=float, default=d.min_observed_pct,
                   help='PeMS samples below this %% observed are gaps, not used')
    p.add_argument('--out', type=Path, required=True, help='demand file to write (YAML)')
    return p


#: the first line of every demand file import_demand writes (after '# ')
WRITTEN_BY = 'Demand written by import_demand from field data (docs/FIELD_DATA.md).'


def _check_out(args) -> None:
    """``--out`` is none of the inputs, and no file but one this command wrote before (a
    re-import): a scenarios file, a base table or a hand-made demand file stays."""
    out = args.out.resolve()
    inputs = [*args.pems, args.mapping, args.counts, args.networks_file, args.base]
    for given in filter(None, inputs):
        if given.resolve() == out:
            raise ConfigError(f'--out {args.out}: is one of the inputs ({given})')
    if out.is_file():
        try:
            first = out.open(encoding='utf-8', errors='replace').readline()
        except OSError as exc:
            raise ConfigError(f'--out {args.out}: cannot be read ({exc})') from exc
        if first.strip() != f'# {WRITTEN_BY}':
            raise ConfigError(f'--out {args.out}: exists and was not written by import_demand '
                              '(it is kept: give another file, or remove it first)')


@stops_on_ctrl_c('import_demand')
def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.networks_file is not None and args.base is None:
            raise ConfigError('--networks-file: give --base, the demand file of your own '
                              "corridor (the shipped demand.yaml is the shipped corridor's, "
                              'and would fill what the field data do not give)')
        try:
            options = ImportOptions(args.start, args.end, args.interval, args.min_observed)
        except ValueError as exc:   # named by the options that gave them
            raise ConfigError(str(exc).replace('interval_s', '--interval').replace(
                'min_observed_pct', '--min-observed')) from None
        _check_out(args)
        check_output_file(args.out, f'--out {args.out}')
        stations = (load_station_map(args.mapping, networks_file=args.networks_file)
                    if args.mapping is not None else None)
        network = args.network or (stations.network if stations else 'corridor')
        found = field_demand(load_demand_table(args.base),
                             load_network_spec(network, args.networks_file),
                             pems=args.pems, stations=stations, counts=args.counts,
                             options=options,
                             source=' + '.join(map(str, [*args.pems, args.counts] if args.counts
                                                   else args.pems)))
    except (ConfigError, ValueError) as exc:
        error('import_demand', str(exc))
        return 2
    table = found.table
    header = [WRITTEN_BY,
              f'network: {network}; base tables: {args.base or "the shipped demand.yaml"}']
    if args.pems:
        header += [f'PeMS: {", ".join(map(str, args.pems))}', f'stations: {args.mapping}',
                   f'days: {", ".join(map(str, found.days))}',
                   f'window {options.start_time}-{options.end_time}, {options.interval_s} s '
                   f'intervals; samples below {options.min_observed_pct:g} % observed are '
                   f'gaps', f'{len(found.gaps)} gap(s), not used:']
        header += [f'  {g}' for g in found.gaps]
    if args.counts is not None:
        header.append(f'turning counts: {args.counts}')
    write_text_atomic(args.out, demand_yaml(table, header))
    for g in found.gaps:
        print(f'gap (not used): {g}', file=sys.stderr)
    prof = table.profile
    what = (f'{prof.n_intervals} intervals of {prof.interval_s:g} s from {len(found.days)} '
            f'day(s), {len(found.gaps)} gap(s)' if prof else 'turning counts')
    print(f'wrote {args.out}: {what}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
