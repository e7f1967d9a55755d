"""Files written whole (ftc_contracts.files)."""
import os

import pytest

from ftc_contracts.files import write_text_atomic


def test_an_atomic_write_replaces_the_file_whole_and_leaves_no_temporary(tmp_path):
    path = tmp_path / 'results.md'
    path.write_text('old')
    write_text_atomic(path, 'new text\n', fsync=True)
    assert path.read_text() == 'new text\n'
    assert [p.name for p in tmp_path.iterdir()] == ['results.md']


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    path = tmp_path / 'results.md'
    path.write_text('old')
    with pytest.raises(TypeError):
        write_text_atomic(path, 42)   # not text: the write fails half-way
    assert path.read_text() == 'old'
    assert [p.name for p in tmp_path.iterdir()] == ['results.md']


def test_an_atomic_write_through_a_symlink_replaces_its_target_and_keeps_the_link(tmp_path):
    # the link was replaced by a file, and the file it pointed to kept the old text
    target = tmp_path / 'kept' / 'results.md'
    target.parent.mkdir()
    target.write_text('old')
    link = tmp_path / 'results.md'
    link.symlink_to(target)
    write_text_atomic(link, 'new\n')
    assert link.is_symlink() and target.read_text() == 'new\n'
    assert sorted(p.name for p in target.parent.iterdir()) == ['results.md']
    # the check before a run looks where the write goes: the target's folder
    from ftc_contracts.config import ConfigError
    from ftc_contracts.files import check_output_file
    target.parent.chmod(0o500)
    try:
        if not os.access(target.parent, os.W_OK):        # not as root, which writes anyway
            with pytest.raises(ConfigError, match='cannot be written'):
                check_output_file(link, f'--json {link}')
    finally:
        target.parent.chmod(0o700)
    # a symlink loop is replaced as a file would be, not a traceback at the end of a run
    (tmp_path / 'a').symlink_to(tmp_path / 'b')
    (tmp_path / 'b').symlink_to(tmp_path / 'a')
    check_output_file(tmp_path / 'a', '--json a')
    write_text_atomic(tmp_path / 'a', 'x\n')
    assert (tmp_path / 'a').read_text() == 'x\n'


def test_json_text_writes_a_metric_with_no_value_as_null_which_any_json_reader_takes():
    import json
    import math
    from ftc_contracts.files import json_text
    text = json_text({'T_t': math.nan, 'rows': [1.5, math.inf, {'w_o': -math.inf}], 'n': 0})
    assert 'NaN' not in text and 'Infinity' not in text
    assert json.loads(text) == {'T_t': None, 'rows': [1.5, None, {'w_o': None}], 'n': 0}


def test_an_output_replaces_only_a_file_of_its_kind(tmp_path):
    from ftc_contracts.config import ConfigError
    from ftc_contracts.files import FIGURE_FILE, JSON_FILE, check_output_file, written_by
    from ftc_ros.agent.qtable_io import QTABLE_FILE
    yaml_file = tmp_path / 'demand.yaml'
    yaml_file.write_text('freeway:\n  input_veh_h: [6000]\n')
    for kind in (JSON_FILE, FIGURE_FILE, QTABLE_FILE, written_by('calibrate_signals')):
        with pytest.raises(ConfigError) as refused:
            check_output_file(yaml_file, f'--x {yaml_file}', kind)
        assert str(refused.value).startswith(f'--x {yaml_file}: exists and is not {kind.name} '
                                             '(it is kept')
    assert yaml_file.read_text() == 'freeway:\n  input_veh_h: [6000]\n'
    (tmp_path / 'm.json').write_text('[{"seed": 1}]')
    (tmp_path / 'p.png').write_bytes(b'\x89PNG\r\n\x1a\n rest')
    (tmp_path / 'fd.svg').write_text('<?xml version="1.0"?>\n<svg/>')   # savefig by suffix
    (tmp_path / 'c.yaml').write_text('# model\n# Written by calibrate_signals (x)\nalpha1: 1\n')
    for name, kind in (('m.json', JSON_FILE), ('p.png', FIGURE_FILE), ('fd.svg', FIGURE_FILE),
                       ('new.json', JSON_FILE),
                       ('c.yaml', written_by('calibrate_signals'))):
        assert check_output_file(tmp_path / name, name, kind) == tmp_path / name
    assert check_output_file(yaml_file, 'no kind') == yaml_file   # without one: as before


def _sleep(seconds):
    import time
    time.sleep(seconds)
    return seconds


def _fail(_):
    raise RuntimeError('a run failed')


def test_a_pool_left_on_an_error_does_not_wait_for_the_tasks_under_way():
    # the caller stops at the first failure; the pool's other worker was simulating on,
    # and the interpreter's exit waited for it (a calibration said error, then hung)
    import time

    from ftc_contracts.processes import spawn_pool
    started = time.monotonic()
    with pytest.raises(RuntimeError, match='a run failed'):
        with spawn_pool(2) as pool:
            pool.submit(_sleep, 60)
            pool.submit(_fail, 0).result()
    assert time.monotonic() - started < 30
    import multiprocessing
    deadline = time.monotonic() + 10
    while multiprocessing.active_children() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not multiprocessing.active_children()          # the sleeping worker is gone


@pytest.mark.parametrize('folder', [False, True])
def test_a_held_file_or_folder_is_held_under_every_spelling_of_its_path(tmp_path, folder,
                                                                        monkeypatch):
    # two evaluations into one folder, one through a symlink, took two locks and mixed
    from ftc_contracts.config import ConfigError
    from ftc_contracts.files import hold_file
    target = tmp_path / 'out'
    (tmp_path / 'link').symlink_to(target)
    (tmp_path / 'sub').mkdir()
    monkeypatch.chdir(tmp_path / 'sub')
    with hold_file(target, '--out', 'another evaluate', folder=folder):
        for spelling in (tmp_path / 'link', tmp_path / 'sub' / '..' / 'out', '../out'):
            with pytest.raises(ConfigError, match='is held by another evaluate'):
                hold_file(spelling, '--out', 'another evaluate', folder=folder)
    with hold_file(tmp_path / 'link', '--out', folder=folder):      # released: free again
        pass
    assert not target.exists()                          # holding made neither file nor folder
