"""recover_bag on bags whose writer was killed: the recorder's own writer (rosbags, MCAP)
in a process that SIGKILLs itself before closing, then truncated or damaged on top."""
from __future__ import annotations

import hashlib
from pathlib import Path
import subprocess
import sys

import pytest

pytest.importorskip('rosbags')
pytest.importorskip('rclpy')

from ftc_ros.ros.bag_recovery import RecoveryError, main, recover_bag  # noqa: E402
from ftc_ros.ros.bags import BagError, read_bag  # noqa: E402
from ftc_contracts.ros import interfaces as itf  # noqa: E402

HERE = Path(__file__).parent
SECTIONS = tuple(range(1, 7))


def killed_bag(path: Path, cycles: int) -> Path:
    """A bag of the layout and ``cycles`` states of 6 sections, its writer killed before
    it closed the bag (no summary, no metadata.yaml)."""
    code = ('import sys; sys.path.insert(0, sys.argv[1]); from pathlib import Path; '
            'from test_bag_tools import write_bag; '
            'write_bag(Path(sys.argv[2]), (1, 2, 3, 4, 5, 6), (1, 2, 3, 4, 5, 6), '
            'int(sys.argv[3]), close=False)')
    proc = subprocess.run([sys.executable, '-c', code, str(HERE), str(path), str(cycles)])
    assert proc.returncode == -9                          # killed, as a recorder by SIGKILL
    assert not (path / 'metadata.yaml').exists()
    return path


@pytest.fixture(scope='module')
def killed(tmp_path_factory) -> Path:
    """Enough cycles for the writer to have flushed chunks (about 1 MiB each)."""
    return killed_bag(tmp_path_factory.mktemp('killed') / 'bag', 3000)


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_the_chunks_a_killed_writer_flushed_come_back_as_a_closed_bag(killed, tmp_path):
    with pytest.raises(BagError, match='recover_bag'):      # unreadable, and says what to do
        read_bag(killed)
    before = _digest(killed / 'bag.mcap')
    r = recover_bag(killed, tmp_path / 'new')
    assert _digest(killed / 'bag.mcap') == before            # the damaged bag is only read
    assert 'the writer was not closed' in r.stopped
    run = read_bag(tmp_path / 'new')                          # the project's own reader
    times = [c.time_s for c in run.cycles]
    assert r.topics == {'/ftc/layout': 1, '/ftc/sections/state': len(times)}
    # a prefix of the run, in order, each cycle whole: what the writer still held is lost
    assert times == [30.0 * c for c in range(1, len(times) + 1)]
    assert 0 < len(times) < 3000
    assert all([s.index for s in c.sections] == list(SECTIONS) for c in run.cycles)
    assert [s.index for s in run.sections] == list(SECTIONS) and not run.bad_messages


def test_a_file_cut_short_and_a_damaged_chunk_keep_what_came_before(killed, tmp_path):
    data = (killed / 'bag.mcap').read_bytes()
    whole = recover_bag(killed, tmp_path / 'whole')
    cut = tmp_path / 'cut'
    cut.mkdir()
    (cut / 'cut.mcap').write_bytes(data[:_chunks(data)[-1] + 5000])   # in the last chunk
    r = recover_bag(cut, tmp_path / 'cut_new')
    assert 'cut short' in r.stopped and 0 < r.messages < whole.messages
    # a chunk whose size field is garbage: skipped, and the chunks before and after it kept
    # (the scan stopped there, and lost three quarters of a closed bag to one bad chunk)
    bad = tmp_path / 'bad'
    bad.mkdir()
    damaged = bytearray(data)
    second = _chunks(data)[1]
    damaged[second + 9 + 16:second + 9 + 24] = (10**12).to_bytes(8, 'little')
    (bad / 'bad.mcap').write_bytes(bytes(damaged))
    for given in (bad, bad / 'bad.mcap'):            # the folder, or its file
        with pytest.raises(RecoveryError, match='inside the bag folder'):
            recover_bag(given, bad / 'new')
    r = recover_bag(bad, tmp_path / 'bad_new')
    assert r.stopped == whole.stopped and r.bytes_used == whole.bytes_used
    assert [why.split(' (')[0] for why in r.skipped] == [f'damaged chunk at byte {second}']
    first_chunk = recover_bag(_cut_at(tmp_path, data, second), tmp_path / 'first_new')
    assert first_chunk.messages < r.messages < whole.messages
    times = [c.time_s for c in read_bag(tmp_path / 'bad_new').cycles]
    assert times[-1] == [c.time_s for c in read_bag(tmp_path / 'whole').cycles][-1]
    # zeros where the data stopped (a power cut): no record, not empty ones
    zeros = tmp_path / 'zeros'
    zeros.mkdir()
    (zeros / 'zeros.mcap').write_bytes(data[:second] + bytes(4096))
    r = recover_bag(zeros, tmp_path / 'zeros_new')
    assert r.stopped == f'zeros at byte {second} (no record; the data stopped there)'
    assert r.bytes_used == second and 0 < r.messages < whole.messages


def _cut_at(tmp_path: Path, data: bytes, at: int) -> Path:
    """A bag folder of ``data`` cut at byte ``at``."""
    folder = tmp_path / f'cut_at_{at}'
    folder.mkdir()
    (folder / 'cut.mcap').write_bytes(data[:at])
    return folder


def _chunks(data: bytes) -> list[int]:
    """The byte offsets of the file's chunk records (at least two)."""
    pos, out = 8, []
    while pos + 9 <= len(data):
        op, n = data[pos], int.from_bytes(data[pos + 1:pos + 9], 'little')
        if op == 0x06:
            out.append(pos)
        pos += 9 + n
    assert len(out) >= 2, 'the killed bag has one chunk: write more cycles'
    return out


def test_a_closed_bag_is_copied_whole(tmp_path):
    from test_bag_tools import write_bag
    bag = write_bag(tmp_path / 'bag', cycles=5)
    r = recover_bag(bag, tmp_path / 'copy')
    assert r.stopped == 'end of data' and r.messages == 6
    assert [c.time_s for c in read_bag(tmp_path / 'copy').cycles] == \
        [c.time_s for c in read_bag(bag).cycles]


def test_each_topic_keeps_its_offered_qos(tmp_path):
    # a latched topic of `ros2 bag record` must replay latched
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer
    from rosbags.rosbag2.metadata import parse_qos

    from ftc_ros.ros.recorder_node import typestore
    zero = {'sec': 0, 'nsec': 0}
    latched = parse_qos([{'history': 'keep_last', 'depth': 1, 'reliability': 'reliable',
                          'durability': 'transient_local', 'deadline': zero,
                          'lifespan': zero, 'liveliness': 'automatic',
                          'liveliness_lease_duration': zero,
                          'avoid_ros_namespace_conventions': False}])
    bag = tmp_path / 'bag'
    store = typestore()
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection('/ftc/layout', 'std_msgs/msg/String', typestore=store,
                                offered_qos_profiles=latched)
        msg = store.types['std_msgs/msg/String'](data='x')
        w.write(conn, 1, store.serialize_cdr(msg, 'std_msgs/msg/String'))
    recover_bag(bag, tmp_path / 'new')
    with Reader(tmp_path / 'new') as r:
        (c,) = r.connections
    assert c.ext.offered_qos_profiles == latched


def test_what_cannot_be_recovered_is_one_error_line(tmp_path, capsys):
    early = killed_bag(tmp_path / 'early', 3)          # killed before its first chunk
    with pytest.raises(RecoveryError, match='no complete message to recover'):
        recover_bag(early, tmp_path / 'x')
    (tmp_path / 'junk').mkdir()
    (tmp_path / 'junk' / 'junk.mcap').write_bytes(b'not a bag at all')
    sqlite = tmp_path / 'sq'
    sqlite.mkdir()
    (sqlite / 'sq_0.db3').write_bytes(b'')
    cases = [([str(tmp_path / 'none')], 'no such bag'),
             ([str(tmp_path / 'junk')], f"{tmp_path / 'junk' / 'junk.mcap'}: not an MCAP file"),
             ([str(sqlite)], 'a sqlite3 bag, which recover_bag cannot read'),
             ([str(early)], 'no complete message'),
             ([str(early), '--out', str(tmp_path / 'junk')], 'exists; a bag is never '
                                                            'overwritten')]
    for argv, what in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith('recover_bag: error: ') and what in err and err.count('\n') == 1, err


def test_the_command_writes_beside_the_bag_by_default(killed, tmp_path, capsys, monkeypatch):
    import shutil
    bag = tmp_path / 'run1'
    shutil.copytree(killed, bag)
    assert main([str(bag)]) == 0
    out = capsys.readouterr().out
    assert f'wrote {tmp_path / "run1_recovered"}' in out and '/ftc/sections/state:' in out
    assert read_bag(tmp_path / 'run1_recovered').cycles
    assert main([str(bag)]) == 2                               # never over a bag
    shutil.rmtree(tmp_path / 'run1_recovered')
    assert main([str(bag / 'bag.mcap')]) == 0                  # the file: beside its folder
    assert read_bag(tmp_path / 'run1_recovered').cycles
    shutil.rmtree(tmp_path / 'run1_recovered')
    monkeypatch.chdir(bag)
    assert main(['.']) == 0                                    # '.': beside it too
    assert read_bag(tmp_path / 'run1_recovered').cycles


RECORDER_KILLED = '''
import os, signal, sys, time
import rclpy
from rclpy.parameter import Parameter
from ftc_contracts.ros import interfaces as itf
from ftc_ros.ros.recorder_node import RecorderNode
rclpy.init()
rec = RecorderNode(parameter_overrides=[Parameter('bag_path', value=sys.argv[1]),
                                        Parameter('flush_period_s', value=0.2),
                                        Parameter('use_sim_time', value=False)])
pub_node = rclpy.create_node('fake_sim')
pub = pub_node.create_publisher(itf.message_class(itf.SECTION_STATE), itf.SECTION_STATE.name,
                                itf.qos_profile(itf.SECTION_STATE))
ex = rclpy.executors.SingleThreadedExecutor()
ex.add_node(rec); ex.add_node(pub_node)
row = dict.fromkeys(itf.SECTION_STATE.layout.fields, 0.0)
end = time.monotonic() + 10.0
while rec.counts[itf.SECTION_STATE.name] < 5 and time.monotonic() < end:
    pub.publish(itf.SECTION_STATE.layout.to_msg([dict(row, section=1.0)]))
    ex.spin_once(timeout_sec=0.05)
stop = time.monotonic() + 1.0          # five flush periods, then killed as by SIGKILL
while time.monotonic() < stop:
    ex.spin_once(timeout_sec=0.05)
print(rec.counts[itf.SECTION_STATE.name], flush=True)
os.kill(os.getpid(), signal.SIGKILL)
'''


def test_a_recorder_killed_mid_run_loses_at_most_its_flush_period(tmp_path):
    # the bag of a whole run is smaller than rosbags' 1 MiB chunk: without the recorder's
    # periodic flush a SIGKILL left a file of 0 bytes
    bag = tmp_path / 'bag'
    proc = subprocess.run([sys.executable, '-c', RECORDER_KILLED, str(bag)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == -9, proc.stderr
    recorded = int(proc.stdout.split()[-1])
    assert recorded >= 5 and not (bag / 'metadata.yaml').exists()
    r = recover_bag(bag, tmp_path / 'new')
    # every message the recorder had taken more than a flush period before the kill
    assert r.topics == {'/ftc/sections/state': recorded}
    from rosbags.rosbag2 import Reader
    with Reader(tmp_path / 'new') as reader:    # each topic with the QoS it is offered at
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert len(qos) == len(itf.TOPICS)
    assert [(q.depth, q.durability.name, q.reliability.name)
            for q in qos['/ftc/sections/state']] == [(10, 'VOLATILE', 'RELIABLE')]
    assert [(q.depth, q.durability.name) for q in qos['/ftc/layout']] == [(1, 'TRANSIENT_LOCAL')]
    assert [q.reliability.name for q in qos['/clock']] == ['BEST_EFFORT']
