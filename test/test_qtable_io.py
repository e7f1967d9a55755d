"""Unit tests of ftc_ros.agent.qtable_io: round trip, refusals, atomic save."""
import json
import os

import numpy as np
import pytest

from ftc_ros.agent import qtable_io
from ftc_ros.agent.mdp import N_ACTIONS, DiscretisationSpec, available_actions
from ftc_ros.agent.qlearning import QAgent, QTable
from ftc_ros.agent.qtable_io import FORMAT_VERSION, QTableError, load_qtable, save_qtable

ALL = tuple(range(N_ACTIONS))


def trained_agent(spec=DiscretisationSpec(), seed=5, steps=300):
    agent = QAgent(QTable(spec, gamma=0.8), rng=np.random.default_rng(seed))
    rng = np.random.default_rng(seed + 1000)
    length = spec.state_length
    states = [tuple(int(rng.integers(len(v))) for v in spec.state_values()) for _ in range(6)]
    assert all(len(s) == length for s in states)
    for step in range(steps):
        s, s2 = states[step % 6], states[(step + 1) % 6]
        avail = available_actions(True, 80)
        a = agent.act(s, avail)
        agent.update(s, a, float(rng.random()), s2, avail)
    return agent


def assert_same_table(a, b):
    assert a.spec == b.spec and a.gamma == b.gamma and a.tolerance == b.tolerance
    for x, y in zip(a.to_arrays(), b.to_arrays()):
        assert x.dtype == y.dtype
        np.testing.assert_array_equal(x, y)


def write_archive(path, header, **arrays):
    """Write an archive in the file layout by hand (to build bad files)."""
    raw = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    with open(path, 'wb') as handle:
        np.savez_compressed(handle, header=raw, **arrays)


def good_parts(agent):
    states, q, visits, streak = agent.table.to_arrays()
    header = dict(format='ftc_ros.qtable', format_version=FORMAT_VERSION,
                  spec=agent.table.spec.to_dict(), gamma=0.8, tolerance=0.01,
                  actions=qtable_io._actions_list(), metadata={})
    return header, dict(states=states, q=q, visits=visits, streak=streak)


def test_round_trip_values_counts_spec_metadata(tmp_path):
    agent = trained_agent()
    report = agent.convergence_report().as_dict()
    metadata = {'training_seed': 5, 'episodes': 12, 'convergence': report, 'note': 'héllo'}
    path = save_qtable(tmp_path / 'q.npz', agent, metadata)
    assert path == tmp_path / 'q.npz'
    loaded = load_qtable(path, expected_spec=DiscretisationSpec())
    assert loaded.format_version == FORMAT_VERSION
    assert loaded.metadata == metadata
    assert_same_table(loaded.table, agent.table)
    assert loaded.table.convergence_report() == agent.convergence_report()
    # the loaded table drives an identical policy
    again = QAgent(loaded.table, rng=np.random.default_rng(0))
    for s in agent.table.states():
        assert again.greedy(s, ALL) == agent.greedy(s, ALL)


def test_round_trip_of_table_uncoordinated_and_empty(tmp_path):
    spec = DiscretisationSpec(include_arterial=False)
    table = trained_agent(spec=spec).table
    save_qtable(tmp_path / 'u.npz', table)
    loaded = load_qtable(tmp_path / 'u.npz', expected_spec=spec)
    assert_same_table(loaded.table, table)
    assert loaded.metadata == {}
    empty = QTable(DiscretisationSpec(), gamma=0.9, tolerance=0.02)
    save_qtable(tmp_path / 'e.npz', empty)
    loaded = load_qtable(tmp_path / 'e.npz')
    assert len(loaded.table) == 0 and loaded.table.gamma == 0.9
    assert loaded.table.tolerance == 0.02


def test_refuses_mismatched_spec(tmp_path):
    path = tmp_path / 'q.npz'
    save_qtable(path, trained_agent())
    with pytest.raises(QTableError, match='include_arterial') as info:
        load_qtable(path, expected_spec=DiscretisationSpec(include_arterial=False))
    assert str(path) in str(info.value)
    other = DiscretisationSpec(density_bins_veh_km=tuple(range(20, 170, 10)))
    with pytest.raises(QTableError, match='density_bins_veh_km'):
        load_qtable(path, expected_spec=other)


def test_refuses_truncated_file(tmp_path):
    path = tmp_path / 'q.npz'
    save_qtable(path, trained_agent())
    data = path.read_bytes()
    for cut in (len(data) // 2, len(data) - 10, 30):
        path.write_bytes(data[:cut])
        with pytest.raises(QTableError, match='corrupt') as info:
            load_qtable(path)
        assert str(path) in str(info.value)


def test_refuses_a_file_that_is_not_an_archive(tmp_path):
    # saying what the file is not, not numpy's advice to load pickles
    path = tmp_path / 'q.npz'
    path.write_text('{"format_version": 1}')
    with pytest.raises(QTableError, match='not a Q-table file') as info:
        load_qtable(path)
    assert 'pickle' not in str(info.value)


def test_refuses_wrong_version(tmp_path):
    header, arrays = good_parts(trained_agent())
    path = tmp_path / 'v2.npz'
    write_archive(path, dict(header, format_version=2), **arrays)
    with pytest.raises(QTableError, match='unsupported format_version 2') as info:
        load_qtable(path)
    assert str(path) in str(info.value)
    write_archive(path, dict(header, format='something.else'), **arrays)
    with pytest.raises(QTableError, match='format'):
        load_qtable(path)


def test_refuses_bad_header_json(tmp_path):
    _, arrays = good_parts(trained_agent())
    path = tmp_path / 'bad.npz'
    np.savez_compressed(path, header=np.frombuffer(b'{not json', dtype=np.uint8), **arrays)
    with pytest.raises(QTableError, match='JSON'):
        load_qtable(path)


def test_refuses_wrong_shapes_and_arrays(tmp_path):
    agent = trained_agent()
    header, arrays = good_parts(agent)
    path = tmp_path / 'bad.npz'
    write_archive(path, header, **dict(arrays, q=arrays['q'][:, :47]))
    with pytest.raises(QTableError, match='shape'):
        load_qtable(path)
    write_archive(path, header, **dict(arrays, states=arrays['states'][:, :4]))
    with pytest.raises(QTableError, match='shape'):
        load_qtable(path)
    bad_states = arrays['states'].copy()
    bad_states[0, 0] = 99
    write_archive(path, header, **dict(arrays, states=bad_states))
    with pytest.raises(QTableError, match='density_veh_km'):
        load_qtable(path)
    doubled = {k: np.concatenate([v, v[:1]]) for k, v in arrays.items()}
    write_archive(path, header, **doubled)
    with pytest.raises(QTableError, match='stored twice'):
        load_qtable(path)
    write_archive(path, header, **dict(arrays, streak=arrays['visits'] + 1))
    with pytest.raises(QTableError, match='streak'):
        load_qtable(path)
    write_archive(path, header, **{k: v for k, v in arrays.items() if k != 'streak'})
    with pytest.raises(QTableError, match='not a Q-table archive'):
        load_qtable(path)
    write_archive(path, dict(header, actions=header['actions'][::-1]), **arrays)
    with pytest.raises(QTableError, match='action list'):
        load_qtable(path)


def test_refuses_pickled_objects(tmp_path):
    header, arrays = good_parts(trained_agent())
    path = tmp_path / 'pickle.npz'
    objects = np.empty(1, dtype=object)
    objects[0] = {'evil': True}
    write_archive(path, header, **dict(arrays, q=objects))
    with pytest.raises(QTableError, match='corrupt'):
        load_qtable(path)


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_qtable(tmp_path / 'nope.npz')
    with pytest.raises(QTableError, match='is a folder, not a Q-table file'):
        load_qtable(tmp_path)


def test_a_saved_table_keeps_the_mode_of_the_file_it_replaces(tmp_path):
    path = tmp_path / 'q.npz'
    save_qtable(path, trained_agent(seed=1))
    umask = os.umask(0o022)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask      # a new file: the usual mode
    path.chmod(0o640)
    save_qtable(path, trained_agent(seed=2))
    assert path.stat().st_mode & 0o777 == 0o640


def test_metadata_must_be_json(tmp_path):
    path = tmp_path / 'q.npz'
    with pytest.raises(TypeError):
        save_qtable(path, trained_agent(), {'x': object()})
    with pytest.raises(ValueError):
        save_qtable(path, trained_agent(), {'x': float('nan')})
    assert list(tmp_path.iterdir()) == []


def test_atomic_save_keeps_old_file_when_replace_fails(tmp_path, monkeypatch):
    path = tmp_path / 'q.npz'
    old = trained_agent(seed=1)
    save_qtable(path, old, {'version': 'old'})
    before = path.read_bytes()

    def failing_replace(src, dst):
        raise OSError('simulated failure during replace')

    monkeypatch.setattr(os, 'replace', failing_replace)
    with pytest.raises(OSError, match='simulated'):
        save_qtable(path, trained_agent(seed=2), {'version': 'new'})
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ['q.npz']
    loaded = load_qtable(path)
    assert loaded.metadata == {'version': 'old'}
    assert_same_table(loaded.table, old.table)


def test_atomic_save_keeps_old_file_when_writing_fails(tmp_path, monkeypatch):
    path = tmp_path / 'q.npz'
    save_qtable(path, trained_agent(seed=1), {'version': 'old'})
    before = path.read_bytes()

    def half_write(handle, **arrays):
        handle.write(b'PK\x03\x04 partial')
        raise OSError('simulated disk full')

    monkeypatch.setattr(np, 'savez_compressed', half_write)
    with pytest.raises(OSError, match='disk full'):
        save_qtable(path, trained_agent(seed=2), {'version': 'new'})
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ['q.npz']


def test_save_replaces_existing_file(tmp_path):
    path = tmp_path / 'q.npz'
    save_qtable(path, trained_agent(seed=1), {'version': 'old'})
    new = trained_agent(seed=2)
    save_qtable(path, new, {'version': 'new'})
    loaded = load_qtable(path)
    assert loaded.metadata == {'version': 'new'}
    assert_same_table(loaded.table, new.table)
    assert sorted(p.name for p in tmp_path.iterdir()) == ['q.npz']
