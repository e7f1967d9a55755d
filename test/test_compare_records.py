"""compare_records: records made again against the committed ones (pure data)."""
import json
from pathlib import Path
import shutil

from ftc_eval.compare_records import compare, main

RESULTS = Path(__file__).resolve().parents[1] / 'docs' / 'results'


def _committed(tmp_path, n=3):
    """A record folder of n committed records of high (a copy: --update writes to it)."""
    committed = tmp_path / 'committed' / 'high'
    committed.mkdir(parents=True)
    for path in sorted((RESULTS / 'high').glob('*.json'))[:n]:
        shutil.copy(path, committed / path.name)
    return committed.parent, sorted(committed.glob('*.json'))


def test_a_record_made_again_reproduces_and_update_takes_its_new_fields(tmp_path, capsys):
    committed, paths = _committed(tmp_path)
    fresh = tmp_path / 'fresh'
    fresh.mkdir()
    records = [json.loads(p.read_text()) for p in paths]
    records[0]['wall_s'] += 10.0                          # the wall time may differ
    records[0]['queue_series'] = {'onramp': {'1': [[630.0, 4.2]]}, 'approach': {}}
    records[1]['metrics']['travel_time_min'] += 1e-9      # one digit of one metric
    records[1]['queue_series'] = {'onramp': {}, 'approach': {}}
    records[2]['density_series']['1'][5][1] += 0.5
    for r in records:
        (fresh / f'{r["key"]}.json').write_text(json.dumps(r))
    (fresh / f'{"f" * 24}.json').write_text('{')          # unreadable: named, not compared
    before = [p.read_text() for p in paths]
    same, differ, absent, replaced, damaged = compare(fresh, committed)
    assert same == [records[0]['key']] and absent == [] and replaced == 0
    assert [d.split(': ')[0] for d in damaged] == [str(fresh / f'{"f" * 24}.json')]
    assert differ == {records[1]['key']: ['metrics.travel_time_min'],
                      records[2]['key']: ['density_series']}
    assert [p.read_text() for p in paths] == before       # nothing written without update
    assert main([str(fresh), str(committed), '--update']) == 1
    out = capsys.readouterr().out
    assert '1 of 3 records reproduce (1 replaced)' in out
    assert f'damaged, not compared: {fresh / ("f" * 24 + ".json")}: cannot be read' in out
    assert f'{records[1]["key"]} (high {records[1]["controller"]} seed ' in out
    updated = json.loads(paths[0].read_text())
    assert updated['queue_series']['onramp'] == {'1': [[630.0, 4.2]]}
    assert updated['wall_s'] == json.loads(before[0])['wall_s']   # the committed one stays
    assert [p.read_text() for p in paths[1:]] == before[1:]   # those that differ: kept


def test_records_without_a_committed_one_and_bad_folders(tmp_path, capsys):
    committed, paths = _committed(tmp_path, n=1)
    fresh = tmp_path / 'fresh'
    fresh.mkdir()
    shutil.copy(paths[0], fresh / paths[0].name)
    other = next((RESULTS / 'moderate').glob('*.json'))
    shutil.copy(other, fresh / other.name)
    assert main([str(fresh), str(committed)]) == 0
    assert ('1 of 1 records reproduce; 1 new records have no committed record'
            in capsys.readouterr().out)
    assert main([str(tmp_path / 'nowhere'), str(committed)]) == 2
    assert f'fresh {tmp_path / "nowhere"} is not a folder' in capsys.readouterr().err


def test_a_damaged_committed_record_is_named_and_fails_the_comparison(tmp_path, capsys):
    # it was taken for a run without a committed record, and the command exited 0
    committed, paths = _committed(tmp_path, n=2)
    fresh = tmp_path / 'fresh'
    fresh.mkdir()
    for p in paths:
        shutil.copy(p, fresh / p.name)
    paths[1].write_text(paths[1].read_text()[:100])      # cut short
    assert main([str(fresh), str(committed)]) == 1
    out = capsys.readouterr().out
    assert '1 of 1 records reproduce; 1 new records have no committed record' in out
    assert f'damaged, not compared: {paths[1]}: cannot be read as JSON' in out


def test_the_committed_records_compare_with_their_folder_s_other_files_left_alone(
        tmp_path, capsys):
    # docs/results holds results.json beside the scenario folders: it was called damaged,
    # and the documented command exited 1 on every run
    fresh = tmp_path / 'fresh'
    fresh.mkdir()
    one = sorted((RESULTS / 'high').glob('*.json'))[0]
    shutil.copy(one, fresh / one.name)
    assert (RESULTS / 'results.json').is_file()
    assert main([str(fresh), str(RESULTS)]) == 0
    assert capsys.readouterr().out == '1 of 1 records reproduce\n'
