"""Tests of ftc_ros.training.coordinated: batching and seeds (pure), short real SUMO trainings."""
import contextlib
import dataclasses
from pathlib import Path
import shutil

import numpy as np
import pytest

from ftc_ros.agent.config import AgentConfig, load_agent_config
from ftc_ros.agent.mdp import DiscretisationSpec
from ftc_ros.agent.qlearning import QTable
from ftc_ros.agent.qtable_io import load_qtable
from ftc_ros.training.cli import main
from ftc_ros.training.coordinated import train
from ftc_ros.training.loop import TrainingOptions
from ftc_ros.training.seeds import episode_seed
from sim_ros.scenario import IncidentSpec

CONFIG = dataclasses.replace(AgentConfig(), batch_episodes=2)


def short_training(book, duration_s=240.0, incident=(90.0, 210.0, 0.5)):
    """The training scenario, shortened (warm-up 60 s)."""
    return dataclasses.replace(book.get('training'), duration_s=duration_s, warmup_s=60.0,
                               incident=IncidentSpec(*incident) if incident else None)


def arrays(table):
    return table.to_arrays()


def assert_same_table(a, b):
    for x, y in zip(arrays(a), arrays(b)):
        np.testing.assert_array_equal(x, y)


# -- Pure -------------------------------------------------------------------------------

def test_episode_seeds_are_stable_distinct_and_31_bit():
    seeds = [episode_seed(1, e) for e in range(200)]
    assert len(set(seeds)) == 200 and all(0 <= s < 2 ** 31 for s in seeds)
    assert seeds == [episode_seed(1, e) for e in range(200)]
    assert episode_seed(2, 0) != episode_seed(1, 0)


@pytest.mark.requires_sumo
def test_batches_apply_in_episode_order_and_resume_on_batch_boundaries(book,
                                                                       single_section_net):
    # real episodes (the shortened training scenario): 6 in one call, or 4 and then 2 more
    # resumed from the first call's table, give the same table, bit for bit
    cfg = dataclasses.replace(CONFIG, coordinated=False)
    scenario = short_training(book, duration_s=180.0, incident=(90.0, 150.0, 0.5))
    opts = TrainingOptions(6, seed=5, scenario=scenario, book=book)
    full = train(cfg, opts)
    assert [r.episodes_done for r in full.reports] == [2, 4, 6]
    half = train(cfg, dataclasses.replace(opts, episodes=4))
    rest = train(cfg, dataclasses.replace(opts, episodes=2), table=half.table.copy(),
                 episodes_done=4)
    assert rest.episodes_done == 6 and len(full.table) > 0
    assert_same_table(full.table, rest.table)
    other = train(cfg, dataclasses.replace(opts, episodes=2, seed=6))
    first_two = train(cfg, dataclasses.replace(opts, episodes=2))
    assert not np.array_equal(arrays(other.table)[1], arrays(first_two.table)[1])
    with pytest.raises(ValueError, match='another gamma'):
        train(cfg, dataclasses.replace(opts, episodes=1), table=QTable(cfg.spec(), gamma=0.5))


@pytest.mark.requires_sumo
def test_save_every_saves_after_every_nth_batch_and_after_the_last(book, single_section_net,
                                                                   monkeypatch, tmp_path):
    import ftc_ros.training.coordinated as coordinated
    saved, budgets = [], []

    def save(path, table, meta):
        saved.append(meta['episodes'])
        budgets.append(meta['budget'])
    monkeypatch.setattr(coordinated, 'save_qtable', save)
    cfg = dataclasses.replace(CONFIG, coordinated=False)
    opts = TrainingOptions(10, seed=5, scenario=short_training(book, duration_s=120.0,
                                                               incident=None),
                           book=book, out=tmp_path / 'q.npz', save_every=2)
    every_second = train(cfg, opts)
    assert saved == [4, 8, 10]            # batches 2 and 4, and the last (5)
    # a table saved before the run's end (the one an interrupted run leaves) says how many
    # of the episodes asked for it has
    assert [(b['episodes_this_run'], b['episodes_asked']) for b in budgets] == \
        [(4, 10), (8, 10), (10, 10)]
    saved.clear()
    every = train(cfg, dataclasses.replace(opts, save_every=1))
    assert saved == [2, 4, 6, 8, 10]
    assert_same_table(every.table, every_second.table)
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match='save_every'):
            dataclasses.replace(opts, save_every=bad)


# -- Real SUMO runs ---------------------------------------------------------------------

@pytest.mark.requires_sumo
def test_short_training_learns_saves_and_loads(book, single_section_net, tmp_path):
    scenario = short_training(book, duration_s=420.0, incident=(120.0, 360.0, 1.0))
    out = tmp_path / 'q.npz'
    result = train(CONFIG, TrainingOptions(2, 3, scenario=scenario, book=book, out=out))
    table = result.table
    _, q, visits, _ = arrays(table)
    assert len(table) > 0 and visits.sum() > 0 and np.any(q != 0)
    assert np.all(q >= 0) and np.all(q <= 1 / (1 - CONFIG.gamma) + 1e-9)
    report = result.reports[-1]
    assert report.transitions > 0 and 0 <= report.mean_reward <= 1
    # one wall time per episode of the batch, as the workers measured them
    assert len(report.episode_wall_s) == 2 and all(w > 0 for w in report.episode_wall_s)
    assert sum(report.episode_wall_s) <= result.wall_s
    assert report.convergence['pairs_visited'] == int(np.count_nonzero(visits))
    loaded = load_qtable(out, expected_spec=DiscretisationSpec())
    assert_same_table(loaded.table, table)
    meta = loaded.metadata
    assert meta['seed'] == 3 and meta['episodes'] == 2
    assert meta['budget'] == {'episodes_asked': 2, 'episodes_this_run': 2, 'batch_episodes': 2}
    assert meta['convergence'] == report.convergence and meta['wall_time_s'] > 0
    assert meta['scenario']['incident']['probability'] == 1.0


@pytest.mark.requires_sumo
def test_same_seed_same_table_on_one_or_two_workers(book, single_section_net):
    scenario = short_training(book)
    one = train(CONFIG, TrainingOptions(4, 11, 1, scenario=scenario, book=book))
    two = train(CONFIG, TrainingOptions(4, 11, 2, scenario=scenario, book=book,
                                         progress=True))
    assert len(one.reports) == 2 and len(one.table) > 0   # batch 2 explores a learnt table
    assert_same_table(one.table, two.table)
    assert [r.mean_reward for r in one.reports] == [r.mean_reward for r in two.reports]


@pytest.mark.parametrize('flag', ['--episodes', '--workers'])
def test_cli_refuses_a_count_of_0_rather_than_taking_the_default(tmp_path, capsys, flag):
    assert main([flag, '0', '--out', str(tmp_path / 't.npz'), '--no-progress']) == 2
    assert 'episodes and workers must be >= 1' in capsys.readouterr().err
    assert not (tmp_path / 't.npz').exists()


def test_cli_refuses_outputs_it_could_not_write_and_a_table_another_run_trains(tmp_path,
                                                                                capsys):
    from ftc_contracts.files import hold_file
    afile = tmp_path / 'afile'
    afile.write_text('')
    for argv, what in ((['--out', str(tmp_path)], f'--out {tmp_path}: is a folder'),
                       (['--uncoordinated', '--out', str(afile)], f'--out {afile} cannot '
                                                                  'be made'),
                       (['--seed', '-1'], '--seed must be in [0, 2**31)'),
                       (['--seed', str(2**31)], '--seed must be in [0, 2**31)')):
        with pytest.raises(SystemExit) if '--seed' in argv else contextlib.nullcontext():
            assert main(argv + ['--episodes', '1', '--no-progress']) == 2
        assert what in capsys.readouterr().err
    out = tmp_path / 'q.npz'
    with hold_file(out, '--out', 'another train_agent'):     # as a run training it would
        assert main(['--out', str(out), '--episodes', '1', '--no-progress']) == 2
        assert f'--out: {out} is held by another train_agent' in capsys.readouterr().err
        uncoordinated = tmp_path / 'u'
        with hold_file(uncoordinated / 'qtable_uncoordinated_rm.npz', '--out'):
            assert main(['--uncoordinated', '--out', str(uncoordinated), '--episodes', '1',
                         '--no-progress']) == 2
            assert 'is held by another train_agent' in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.requires_sumo
def test_cli_trains_and_resumes(book, single_section_net, tmp_path, capsys):
    text = open(load_agent_config().path, encoding='utf-8').read()
    cfg = tmp_path / 'agent.yaml'
    cfg.write_text(text.replace('scenario: training', 'scenario: smoke')
                   .replace('batch_episodes: 4', 'batch_episodes: 1'))
    out = tmp_path / 'new' / 'q.npz'        # a folder that does not exist yet
    assert main(['--config', str(cfg), '--episodes', '1', '--workers', '1', '--seed', '4',
                 '--out', str(out), '--no-progress']) == 0
    first = load_qtable(out)
    assert first.metadata['episodes'] == 1 and len(first.table) > 0
    assert main(['--config', str(cfg), '--episodes', '1', '--workers', '1',
                 '--resume', str(out), '--no-progress']) == 0
    second = load_qtable(out)
    assert second.metadata['episodes'] == 2 and second.metadata['seed'] == 4
    assert second.metadata['wall_time_s'] > first.metadata['wall_time_s']
    assert len(second.metadata['mean_reward_per_batch']) == 2
    assert second.metadata['mean_reward_per_batch'][0] == \
        first.metadata['mean_reward_per_batch'][0]
    growth = second.metadata['table_per_batch']      # [episodes, states, pairs, converged]
    assert [row[0] for row in growth] == [1, 2]
    assert growth[0] == first.metadata['table_per_batch'][0]
    assert growth[1][1] == len(second.table) and growth[1][2] >= growth[0][2]
    assert arrays(second.table)[2].sum() > arrays(first.table)[2].sum()
    assert main(['--config', str(cfg), '--resume', str(tmp_path / 'none.npz')]) == 2
    assert 'no such Q-table file' in capsys.readouterr().err


@pytest.mark.requires_sumo
def test_a_training_run_sees_what_a_measured_run_sees(book, single_section_net):
    """Training episodes run without the metrics' records; the readings are the same."""
    from ftc_contracts.control import NoControl
    from sim_ros.runner import RunSetup, run
    from sim_ros.scenario import realise

    plan = realise(book.get('smoke'), 2)
    measured = run(RunSetup(plan, book, net=single_section_net), NoControl())
    light = run(RunSetup(plan, book, net=single_section_net, measure=False), NoControl())
    assert light.section_log == measured.section_log
    assert light.intersection_log == measured.intersection_log
    assert measured.metrics.completed > 0 and light.metrics.completed == 0



def test_train_agent_without_out_never_trains_over_the_shipped_tables(capsys):
    # the default output is the config's table_path, with the shipped config the shipped
    # table: a plain `train_agent` replaced it. Only an explicit --out does now.
    from ftc_ros.baselines.uncoordinated import DATA_DIR
    shipped = load_agent_config().resolved_table_path()
    before = shipped.read_bytes()
    # nor does a resume from the shipped table write over it
    for extra in ([], ['--uncoordinated'], ['--resume', str(shipped)]):
        assert main(['--episodes', '1', '--no-progress', *extra]) == 2
        err = capsys.readouterr().err
        assert '--out not given: the default is the shipped' in err and 'give --out PATH' in err
    assert shipped.read_bytes() == before and shipped.parent == DATA_DIR


def test_an_unknown_training_scenario_is_named_by_the_agent_config_key(tmp_path, capsys):
    # it blamed config/scenarios.yaml, which the user had not touched
    cfg = tmp_path / 'agent.yaml'
    cfg.write_text(open(load_agent_config().path, encoding='utf-8').read().replace(
        'scenario: training', 'scenario: no_such_scenario', 1))
    for out in (['--out', str(tmp_path / 'q.npz')],
                ['--uncoordinated', '--out', str(tmp_path / 'u')]):
        assert main(['--config', str(cfg), '--episodes', '1', '--no-progress', *out]) == 2
        assert (f"{cfg}: training.scenario: unknown scenario 'no_such_scenario'"
                in capsys.readouterr().err)
    assert not (tmp_path / 'u').exists()


def test_train_agent_never_writes_its_table_over_its_config_and_says_what_it_replaces(
        tmp_path, capsys):
    from ftc_ros.agent.qtable_io import save_qtable
    from ftc_ros.training.cli import _warn_replaced
    config = tmp_path / 'agent.yaml'
    config.write_bytes((Path(__file__).resolve().parents[1] / 'config' / 'agent.yaml')
                       .read_bytes())
    before = config.read_bytes()
    assert main(['--episodes', '1', '--no-progress', '--config', str(config),
                 '--out', str(config)]) == 2
    assert f'--out {config}: exists and is not a Q-table file' in capsys.readouterr().err
    assert config.read_bytes() == before
    # nor over an .npz that is not a Q-table (it took any zip), and the uncoordinated
    # tables likewise; options that fail leave no --out folder behind
    other = tmp_path / 'weights.npz'
    np.savez(other, w=np.zeros(3))
    kept = other.read_bytes()
    assert main(['--episodes', '1', '--no-progress', '--out', str(other)]) == 2
    assert f'--out {other}: exists and is not a Q-table file' in capsys.readouterr().err
    unc = tmp_path / 'unc'
    unc.mkdir()
    shutil.copy(other, unc / 'qtable_uncoordinated_vsl.npz')
    assert main(['--uncoordinated', '--episodes', '1', '--no-progress', '--out',
                 str(unc)]) == 2
    assert 'qtable_uncoordinated_vsl.npz: exists and is not a Q-table file' in \
        capsys.readouterr().err
    assert other.read_bytes() == kept
    assert main(['--uncoordinated', '--episodes', '0', '--no-progress', '--out',
                 str(tmp_path / 'none')]) == 2
    assert not (tmp_path / 'none').exists()
    table = tmp_path / 'q.npz'
    save_qtable(table, QTable(load_agent_config().spec()), metadata=dict(episodes=40))
    _warn_replaced(table, None)
    assert (f'--out {table}: the run replaces its table of 40 episodes with its first save '
            f'(--resume {table} goes on training it instead)') in capsys.readouterr().err
    _warn_replaced(table, table)                        # resumed in place: nothing to say
    _warn_replaced(tmp_path / 'new.npz', None)
    assert capsys.readouterr().err == ''


def _training_in_its_episodes(tmp_path):
    """A 2-worker train_agent in its first batch, started as from a terminal (SIGINT at
    its default, its own process group); (process, its worker pids)."""
    import signal
    import subprocess
    import sys
    import time

    from test_evaluation import _children
    exe = Path(sys.executable).parent / 'train_agent'
    proc = subprocess.Popen(
        [str(exe), '--scenario', 'smoke', '--episodes', '8', '--workers', '2', '--seed', '3',
         '--out', str(tmp_path / 'q.npz'), '--no-progress'],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline, workers = time.monotonic() + 60, set()
    while len(workers) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
        workers = _children(proc.pid, b'spawn_main')
    assert len(workers) == 2, 'the workers never started'
    time.sleep(3.0)                    # the workers in their episodes
    return proc, workers


@pytest.mark.requires_sumo
@pytest.mark.skipif(not Path('/proc/self/stat').exists(), reason='needs Linux /proc')
def test_ctrl_c_and_a_dead_worker_end_a_training_with_one_line(tmp_path):
    # multiprocessing.Pool lost the episode of a worker that died and waited for it without
    # end: Ctrl-C (which ends the workers too) or a killed worker hung train_agent
    import os
    import signal
    proc, _ = _training_in_its_episodes(tmp_path / 'a')
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and err.strip().splitlines()[-1] == 'train_agent: interrupted'
    proc, workers = _training_in_its_episodes(tmp_path / 'b')
    os.kill(min(workers), signal.SIGKILL)
    _, err = proc.communicate(timeout=60)
    out = tmp_path / 'b' / 'q.npz'
    last = err.strip().splitlines()[-1]
    assert proc.returncode == 1 and last.startswith(
        'train_agent: error: a training worker process died (killed, or a SUMO crash): the batch '
        'is lost; ')
    # a resume is offered where this run saved a table (a batch done before the kill)
    assert last.endswith(f'`--resume {out}` goes on from the table saved last'
                         if out.exists() else f'nothing was saved to {out}'), last


def test_a_table_resumed_under_another_reward_is_warned_of_and_keeps_its_history(tmp_path):
    from ftc_ros.training.coordinated import agent_block, changed_reward
    shipped = load_agent_config()
    before = agent_block(shipped)
    assert changed_reward(before, shipped) == []
    other = tmp_path / 'agent.yaml'
    other.write_text((Path(__file__).resolve().parents[1] / 'config' / 'agent.yaml').read_text()
                     .replace('reference_queue_m: 300', 'reference_queue_m: 400'))
    changed = changed_reward(before, load_agent_config(other))
    assert changed == ['reference_queue_m: 300.0 -> 400.0'], changed
    # another file of other content, the reward the same (the sign over the incident, say)
    sign = tmp_path / 'sign.yaml'
    sign.write_text(other.read_text().replace('reference_queue_m: 400', 'reference_queue_m: 300')
                    + '\n# another deployment\n')
    assert changed_reward(before, load_agent_config(sign)) == [
        f"the agent config {before['config_file']} -> {sign}, another content"]
    assert changed_reward({}, shipped) == [] and changed_reward(None, shipped) == []
