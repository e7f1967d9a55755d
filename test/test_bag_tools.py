"""The bag tools on bags written here with rosbags: damaged bags, mismatched records, and
outputs that cannot be written. No simulation: the bags hold a few hand-made cycles."""
from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

pytest.importorskip('rosbags')
pytest.importorskip('rclpy')

from ftc_contracts.ros import interfaces as itf  # noqa: E402
from ftc_ros.ros.bags import BagError, read_bag  # noqa: E402


def _rows(topic, **fixed):
    return {f: float(fixed.get(f, 0.0)) for f in topic.layout.fields}


def write_bag(path: Path, layout_sections=(1,), state_sections=(1,), cycles=3,
              close=True, scenario_seeds=(), intersection=0) -> Path:
    """A bag of one layout message (its sections beside ``intersection``, 0 none), a
    scenario message per seed of ``scenario_seeds`` and ``cycles`` section states (30 s
    apart); with ``close`` False the process kills itself (SIGKILL) before closing it, as a
    killed recorder."""
    from ftc_ros.ros.recorder_node import open_writer, typestore
    store = typestore()   # the message definitions the bag embeds
    writer = open_writer(path, 'mcap')
    msgtype = 'std_msgs/msg/Float64MultiArray'
    conns = {t.name: writer.add_connection('/' + t.name, msgtype, typestore=store)
             for t in (itf.LAYOUT, itf.SCENARIO, itf.SECTION_STATE)}

    def put(topic, rows, stamp_ns):   # the CDR bytes, as the recorder gets them from DDS
        from rclpy.serialization import serialize_message
        writer.write(conns[topic.name], stamp_ns,
                     serialize_message(topic.layout.to_msg(rows)))
    put(itf.LAYOUT, [_rows(itf.LAYOUT, section=i, length_m=1600, lanes=5,
                           intersection=intersection) for i in layout_sections], 0)
    for seed in scenario_seeds:
        put(itf.SCENARIO, [_rows(itf.SCENARIO, seed=seed, duration_s=600, warmup_s=60,
                                 control_period_s=30, demand_factor=1,
                                 freeway_speed_kmh=100)], 0)
    for c in range(1, cycles + 1):
        put(itf.SECTION_STATE, [_rows(itf.SECTION_STATE, section=i, time_s=30.0 * c,
                                      density_veh_km=20, speed_limit_kmh=100, length_m=1600)
                                for i in state_sections], int(30e9 * c))
    if not close:
        import os
        import signal
        os.kill(os.getpid(), signal.SIGKILL)
    writer.close()
    return path


def test_a_bag_written_here_is_read_back(tmp_path):
    run = read_bag(write_bag(tmp_path / 'bag'))
    assert [c.time_s for c in run.cycles] == [30.0, 60.0, 90.0]
    assert [s.index for s in run.sections] == [1] and not run.bad_messages


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_bag_folder_made_by_another_recorder_meanwhile_is_refused_not_a_traceback(
        tmp_path, storage):
    # two recorders given one bag_path: the second met the folder after its own check
    from ftc_contracts.config import ConfigError
    from ftc_ros.ros.recorder_node import open_writer

    class Meanwhile(type(Path())):
        def exists(self, **kw):       # the check ran before the other recorder made it
            return False
    first = open_writer(tmp_path / 'bag', storage)
    try:
        with pytest.raises(ConfigError, match="'bag_path': .* exists; a bag is never "
                                              'overwritten'):
            open_writer(Meanwhile(tmp_path / 'bag'), storage)
    finally:
        first.close()
    assert [p.name for p in (tmp_path / 'bag').iterdir()] != []   # the first bag stands


def test_a_bag_of_two_runs_is_refused_naming_them(tmp_path):
    # one recorder across two runs: the second run's cycles overwrote the first's
    bag = write_bag(tmp_path / 'bag', scenario_seeds=(1, 2))
    with pytest.raises(BagError, match=r'bag: holds 2 runs \(ftc/scenario: seeds 1, 2\), '
                                       'whose cycles have the same times; record one run'):
        read_bag(bag)
    assert read_bag(write_bag(tmp_path / 'one', scenario_seeds=(1, 1))).scenario.seed == 1


def test_what_a_bag_lacks_the_tools_say_and_assume(tmp_path, capsys):
    bare = read_bag(write_bag(tmp_path / 'bare', intersection=1))
    assert bare.assumed() == [
        f'{bare.path}: no ftc/scenario: the warm-up is taken as 0 and the gaps between '
        'cycles are not checked',
        f"{bare.path}: no ftc/intersections/state: n_p is the plans' dominant phase, and the "
        'arterial queues (w_a) are unknown']
    assert read_bag(write_bag(tmp_path / 'full', scenario_seeds=(1,))).assumed() == []
    from ftc_ros.ros.bag_tools import analyse_main
    analyse_main([str(bare.path), '--out', str(tmp_path / 'plots')])
    assert bare.assumed()[1] in capsys.readouterr().err


def test_a_truncated_metadata_file_is_one_line_naming_the_bag(tmp_path):
    bag = write_bag(tmp_path / 'bag')
    meta = bag / 'metadata.yaml'
    meta.write_text(meta.read_text()[:300])
    with pytest.raises(BagError) as err:
        read_bag(bag)
    assert str(err.value).startswith(f'{bag}: cannot read the bag')
    assert '\n' not in str(err.value)


def test_a_bag_its_recorder_never_closed_says_so(tmp_path):
    # a killed recorder leaves its storage file without metadata.yaml
    bag = write_bag(tmp_path / 'bag')
    (bag / 'metadata.yaml').unlink()
    with pytest.raises(BagError, match='no metadata.yaml: the recorder never closed this bag'
                                       f'.*; `recover_bag {bag}` writes what it holds'):
        read_bag(bag)
    # a sqlite3 bag: recover_bag does not read it, so the message does not send one there
    sq = tmp_path / 'sq'
    sq.mkdir()
    (sq / 'sq_0.db3').write_bytes(b'')
    with pytest.raises(BagError, match='its messages are in its .db3 file, which recover_bag '
                                       'cannot read'):
        read_bag(sq)


def test_a_closed_bag_whose_mcap_file_was_cut_short_points_to_recover_bag(tmp_path):
    bag = write_bag(tmp_path / 'bag')
    (mcap,) = bag.glob('*.mcap')
    mcap.write_bytes(mcap.read_bytes()[:-40])            # into the summary's end
    with pytest.raises(BagError) as err:
        read_bag(bag)
    assert str(err.value).startswith(f'{bag}: cannot read the bag')
    assert str(err.value).endswith(f'; `recover_bag {bag}` writes its complete records to a '
                                   'new bag')


def test_a_folder_of_bags_is_not_taken_for_a_killed_bag(tmp_path):
    # `analyse_bag runs` (the folder the bags are in) said the recorder had been killed
    write_bag(tmp_path / 'runs' / 'a')
    write_bag(tmp_path / 'runs' / 'b')
    with pytest.raises(BagError, match=r'runs: not a bag \(no metadata.yaml and no \.mcap '
                                       r'or \.db3 file\); the bags in it: .*runs/a, .*runs/b'):
        read_bag(tmp_path / 'runs')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match=r'empty: not a bag \(no metadata.yaml and no \.mcap '
                                       r'or \.db3 file\)$'):
        read_bag(tmp_path / 'empty')


def test_states_of_other_sections_than_the_layout_are_counted_not_used(tmp_path):
    # the layout names sections 1 and 2, the states hold section 1 only: they are not this
    # layout's run, and the tools say so instead of failing on a missing section
    bag = write_bag(tmp_path / 'bag', layout_sections=(1, 2), state_sections=(1,))
    with pytest.raises(BagError, match=r"no ftc/sections/state message of the layout's "
                                       r'sections \[1, 2\]'):
        read_bag(bag)
    from ftc_ros.ros.bag_tools import analyse_main
    assert analyse_main([str(bag), '--out', str(tmp_path / 'plots')]) == 2


def test_learn_from_bags_refuses_outputs_it_cannot_write_before_reading_a_bag(tmp_path,
                                                                             capsys):
    from ftc_ros.ros.bag_tools import learn_main
    bag = write_bag(tmp_path / 'bag')
    (tmp_path / 'afile').write_text('')
    (tmp_path / 'folder.npz').mkdir()
    for args, says in (
            (['--out', str(tmp_path / 'folder.npz')], 'is a folder, not a file'),
            (['--out', str(tmp_path / 'afile' / 'q.npz')], 'its folder cannot be made'),
            (['--out', str(tmp_path / 'q.npz'), '--json', str(tmp_path / 'afile' / 'r.json')],
             '--json'),
            (['--out', str(tmp_path / 'q.npz'), '--json', str(tmp_path)],
             f'--json {tmp_path}: is a folder')):
        assert learn_main([str(bag), *args]) == 2
        err = capsys.readouterr().err
        assert err.startswith('learn_from_bags: error: --') and says in err, err
    assert not (tmp_path / 'q.npz').exists()


def test_learn_from_bags_refuses_a_table_that_a_training_run_holds(tmp_path, capsys):
    # it saved over a table that train_agent or a learning agent was writing, or they
    # over its own
    from ftc_contracts.files import hold_file
    from ftc_ros.ros.bag_tools import learn_main
    bag = write_bag(tmp_path / 'bag')
    out = tmp_path / 'q.npz'
    with hold_file(out, '--out', 'another train_agent'):
        assert learn_main([str(bag), '--out', str(out)]) == 2
    assert f'--out: {out} is held by another run writing this table' in \
        capsys.readouterr().err
    assert not out.exists()


def test_analyse_bag_refuses_a_plot_folder_it_cannot_make(tmp_path, capsys):
    from ftc_ros.ros.bag_tools import analyse_main
    bag = write_bag(tmp_path / 'bag')
    (tmp_path / 'afile').write_text('')
    assert analyse_main([str(bag), '--out', str(tmp_path / 'afile' / 'plots')]) == 2
    assert 'the folder cannot be made' in capsys.readouterr().err


def test_a_failed_learn_leaves_the_table_file_as_it_was(tmp_path):
    from ftc_ros.agent.config import load_agent_config
    from ftc_ros.ros.bag_tools import learn_main
    out = tmp_path / 'q.npz'
    out.write_bytes(load_agent_config().resolved_table_path().read_bytes())
    before = hashlib.sha256(out.read_bytes()).hexdigest()
    broken = tmp_path / 'broken'
    broken.mkdir()
    assert learn_main([str(broken), '--out', str(out)]) == 2     # nothing to learn
    assert hashlib.sha256(out.read_bytes()).hexdigest() == before


def test_a_bag_given_twice_is_reported_once_by_the_cli(tmp_path, capsys):
    # the hand-made bag has no usable transition (no plans, no flows); that a recorded bag
    # given twice gives the table of one is checked on a real bag, in test_ros_nodes.py
    # (test_bringup_runs_the_nodes_as_processes_records_and_the_bag_feeds_learning)
    from ftc_ros.ros.bag_tools import learn_main
    from ftc_ros.ros.bags import learn_from_bags
    bag = write_bag(tmp_path / 'bag')
    report = learn_from_bags([bag, tmp_path / '.' / 'bag'], tmp_path / 'q.npz')
    first, second = report['bags']
    assert 'error' not in first and 'given more than once' in second['error']
    assert report['used'] == first['used']
    learn_main([str(bag), str(bag), '--out', str(tmp_path / 'q.npz')])
    captured = capsys.readouterr()   # a bag's error on stderr, the report on stdout
    assert 'given more than once' in captured.err and 'ERROR' not in captured.out


def test_analyse_bag_puts_its_plots_beside_the_bag_folder_given_a_file_in_it(tmp_path):
    from ftc_ros.ros.bag_tools import default_plot_folder
    bag = write_bag(tmp_path / 'run')
    storage = next(p for p in bag.iterdir() if p.suffix in ('.mcap', '.db3'))
    assert default_plot_folder(bag) == tmp_path / 'run_plots'
    assert default_plot_folder(storage) == tmp_path / 'run_plots'
    alone = tmp_path / 'alone.mcap'
    alone.write_bytes(storage.read_bytes())           # a storage file with no bag folder
    assert default_plot_folder(alone) == tmp_path / 'alone.mcap_plots'


def test_a_bag_with_fewer_messages_than_its_metadata_lists_is_reported_damaged(tmp_path,
                                                                              capsys):
    # a damaged chunk can end rosbags' reading early without an error: the counts in
    # metadata.yaml are what the recorder wrote, and the tools compare them
    from ftc_ros.ros.bag_tools import analyse_main, learn_main
    bag = write_bag(tmp_path / 'bag', cycles=4)
    assert read_bag(bag).unread == {} and read_bag(bag).damage() == ''
    meta = bag / 'metadata.yaml'
    text = meta.read_text()
    assert text.count('message_count: 4\n') == 1   # the section state's, in its topic entry
    meta.write_text(text.replace('message_count: 4\n', 'message_count: 6\n'))
    run = read_bag(bag)
    assert [c.time_s for c in run.cycles] == [30.0, 60.0, 90.0, 120.0]   # what was read
    assert run.unread == {'/' + itf.SECTION_STATE.name: (4, 6)}
    assert run.damage() == (f'{bag}: damaged: fewer messages could be read than its '
                            f'metadata lists: /{itf.SECTION_STATE.name} 4 of 6')
    assert analyse_main([str(bag), '--out', str(tmp_path / 'plots')]) == 1
    assert f'analyse_bag: warning: {bag}: damaged: ' in capsys.readouterr().err
    assert (tmp_path / 'plots' / 'density.png').is_file()      # the analysis is still made
    assert learn_main([str(bag), '--out', str(tmp_path / 'q.npz')]) == 2   # none to learn
    err = capsys.readouterr().err
    assert f'{bag}: damaged: ' in err
    assert err.endswith('learn_from_bags: error: no transition to learn from in the bags '
                        'given; no table written\n')
