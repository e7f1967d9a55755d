"""The learning-curve command (ftc_eval.learning_curve) on a tiny budget, in real SUMO."""
import json

from helpers import paper_agent_yaml
import pytest

from ftc_contracts.config import ConfigError, config_path
from ftc_ros.agent.config import load_agent_config, load_state_bin_presets
from ftc_ros.agent.qtable_io import load_qtable
from ftc_eval.learning_curve import claim_folder, curve_inputs, main, paired, preset_config


def test_the_presets_hold_the_papers_bins_and_a_coarse_set():
    presets = load_state_bin_presets()
    paper, coarse = presets['paper'], presets['coarse']
    assert [len(v) for v in paper.state_values()] == [14, 41, 11, 2, 5, 41, 41, 41, 41]
    assert [len(v) for v in coarse.state_values()] == [10, 9, 5, 2, 5, 5, 5, 5, 5]
    with pytest.raises(ConfigError, match="unknown preset 'fine'"):
        preset_config('fine')


def test_paired_changes_are_per_seed_differences():
    none = {1: dict(tts_veh_h=100.0, travel_time_min=10.0),
            2: dict(tts_veh_h=200.0, travel_time_min=12.0)}
    mine = {1: dict(tts_veh_h=95.0, travel_time_min=9.5),
            2: dict(tts_veh_h=190.0, travel_time_min=11.0)}
    (tts, _), (tt, _) = paired(mine, none)
    assert tts == pytest.approx(-5.0)          # -5 % on both seeds
    assert tt == pytest.approx(-0.75)          # -0.5 and -1.0 min


def _inputs(**kw):
    args = dict(seed=1, pretrain_scenario='training', pretrain_episodes=20,
                train_scenario='corridor_training')
    args.update(kw)
    return curve_inputs(None, None, **args)


def test_a_curve_folder_is_refused_when_its_inputs_changed(tmp_path):
    claim_folder(tmp_path, _inputs())
    recorded = (tmp_path / 'inputs.json').read_text()
    # the shipped agent falls back on the feedback law, so the law's config is an input
    assert load_agent_config().fallback == 'feedback'
    assert json.loads(recorded)['files'].keys() == {
        'agent.yaml', 'demand.yaml', 'feedback.yaml', 'networks.yaml', 'scenarios.yaml',
        'state_bins.yaml'}
    paper = curve_inputs(paper_agent_yaml(tmp_path / 'paper.yaml'), None, seed=1,
                         pretrain_scenario='training', pretrain_episodes=20,
                         train_scenario='corridor_training')
    assert 'feedback.yaml' not in paper['files']
    (tmp_path / 'coarse').mkdir()
    (tmp_path / 'coarse' / 'table_0.npz').write_bytes(b'')   # the curve made a table
    claim_folder(tmp_path, _inputs())                      # same inputs: a resume
    with pytest.raises(ConfigError, match=r'inputs.json: .*changed: pretrain_episodes, seed'):
        claim_folder(tmp_path, _inputs(seed=2, pretrain_episodes=40))
    other = tmp_path / 'agent.yaml'
    other.write_text(config_path('agent.yaml').read_text() + '# a comment is a change\n')
    with pytest.raises(ConfigError, match=r'changed: files\.agent\.yaml\)'):
        claim_folder(tmp_path, curve_inputs(other, None, seed=1, pretrain_scenario='training',
                                            pretrain_episodes=20,
                                            train_scenario='corridor_training'))
    assert (tmp_path / 'inputs.json').read_text() == recorded   # nothing was changed


def test_a_curve_stopped_before_its_first_table_takes_new_inputs(tmp_path):
    # only its inputs.json: nothing made from the old inputs, so a corrected command runs
    claim_folder(tmp_path, _inputs(seed=2))
    claim_folder(tmp_path, _inputs())
    assert json.loads((tmp_path / 'inputs.json').read_text())['seed'] == 1


def test_a_curve_folder_without_its_inputs_is_refused(tmp_path):
    (tmp_path / 'paper').mkdir()
    (tmp_path / 'paper' / 'table_0.npz').write_bytes(b'')
    with pytest.raises(ConfigError, match='holds tables or runs but no inputs.json'):
        claim_folder(tmp_path, _inputs())
    assert not (tmp_path / 'inputs.json').exists()
    (tmp_path / 'inputs.json').write_text('{not json')
    with pytest.raises(ConfigError, match=r'inputs.json: unreadable'):
        claim_folder(tmp_path, _inputs())
    afile = tmp_path / 'afile'                  # --out naming a file: one line, no traceback
    afile.write_text('')
    with pytest.raises(ConfigError, match=f'--out {afile} cannot be made'):
        claim_folder(afile, _inputs())


@pytest.mark.slow
@pytest.mark.requires_sumo
def test_a_curve_folder_that_another_curve_holds_is_refused(tmp_path, capsys):
    # two curves in one --out trained and evaluated over each other's tables
    from ftc_contracts.files import hold_file
    from ftc_eval.learning_curve import main
    out = tmp_path / 'curve'
    with hold_file(out, '--out', 'another learning_curve', folder=True):
        assert main(['--out', str(out), '--budgets', '0', '--no-progress']) == 2
    assert f'--out: {out} is held by another learning_curve' in capsys.readouterr().err
    assert not out.exists()


def test_a_tiny_curve_trains_evaluates_and_resumes(tmp_path, capsys):
    args = ['--out', str(tmp_path), '--preset', 'coarse', '--budgets', '0', '1',
            '--train-scenario', 'smoke', '--pretrain-scenario', 'smoke',
            '--eval-scenario', 'smoke', '--eval-seeds', '1', '--workers', '1',
            '--no-progress']
    assert main(args) == 0
    points = json.loads((tmp_path / 'curve.json').read_text())
    assert [(p['preset'], p['budget'], p['scenario']) for p in points] == \
        [('coarse', 0, 'smoke'), ('coarse', 1, 'smoke')]
    spec = preset_config('coarse').spec()
    assert len(load_qtable(tmp_path / 'coarse' / 'table_0.npz', expected_spec=spec).table) == 0
    trained = load_qtable(tmp_path / 'coarse' / 'table_1.npz', expected_spec=spec)
    assert trained.metadata['corridor_episodes'] == 1 and len(trained.table) > 0
    assert points[1]['states'] == len(trained.table)
    runs = sorted(p.name for p in (tmp_path / 'runs').iterdir())
    assert runs == ['coarse_b0_smoke_s1.json', 'coarse_b1_smoke_s1.json', 'none_smoke_s1.json']
    # an empty table commands nothing but the incident rule: the smoke run has no incident
    rec = {n: json.loads((tmp_path / 'runs' / n).read_text()) for n in runs}
    assert rec['coarse_b0_smoke_s1.json'] == rec['none_smoke_s1.json']
    assert (tmp_path / 'curve.png').stat().st_size > 0
    # resumed: nothing is trained or run again
    stamp = {p: p.stat().st_mtime_ns for p in tmp_path.rglob('*.json') if p.parent.name == 'runs'}
    capsys.readouterr()
    assert main(args) == 0
    assert {p: p.stat().st_mtime_ns for p in stamp} == stamp
    assert '# ' not in capsys.readouterr().err.replace('# figure', '')
    # another training seed is other inputs: refused, with nothing trained or run again
    assert main(args + ['--seed', '2']) == 2
    assert 'changed: seed' in capsys.readouterr().err
    assert {p: p.stat().st_mtime_ns for p in stamp} == stamp


def test_the_curves_inputs_hold_the_feedback_config_its_agent_falls_back_on(tmp_path):
    from ftc_contracts.config import config_path
    from ftc_eval.harness import file_digest
    args = dict(seed=1, pretrain_scenario='training', pretrain_episodes=0,
                train_scenario='corridor_training')
    mine = tmp_path / 'feedback.yaml'
    mine.write_text(config_path('feedback.yaml').read_text().replace(
        'occupancy_setpoint_percent: 14.3', 'occupancy_setpoint_percent: 12.9'))
    shipped = curve_inputs(None, None, **args)['files']
    given = curve_inputs(None, None, feedback_file=mine, **args)['files']
    assert shipped['feedback.yaml'] == file_digest(config_path('feedback.yaml'))
    assert given['feedback.yaml'] == file_digest(mine) != shipped['feedback.yaml']


def test_a_damaged_run_record_of_a_curve_is_named(tmp_path):
    from ftc_contracts.config import ConfigError
    from ftc_eval.learning_curve import evaluate_tables
    record = tmp_path / 'runs' / 'none_high_incident_s1.json'
    record.parent.mkdir()
    record.write_text('{"tts_veh_h": 1\x01')               # cut and garbled: not run again
    with pytest.raises(ConfigError, match=f'{record}: unreadable .*: remove it and the same '
                                          'command runs it again'):
        evaluate_tables({record: ('high_incident', 1, None, None, None, None)}, workers=1)
