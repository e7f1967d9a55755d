"""Files written whole (ftc_contracts.files)."""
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


def test_json_text_writes_a_metric_with_no_value_as_null_which_any_json_reader_takes():
    import json
    import math
    from ftc_contracts.files import json_text
    text = json_text({'T_t': math.nan, 'rows': [1.5, math.inf, {'w_o': -math.inf}], 'n': 0})
    assert 'NaN' not in text and 'Infinity' not in text
    assert json.loads(text) == {'T_t': None, 'rows': [1.5, None, {'w_o': None}], 'n': 0}
