"""The launch file against the nodes it starts, read as source (there are no ``launch`` /
``launch_ros`` wheels here, so it cannot be run): every node it names is a console script,
every parameter it passes and every key of the parameter files it loads is one that node
declares, each file's node key is the node's name, and every launch argument it reads is
declared."""
import ast
import importlib
import re
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / 'launch' / 'ftc_bringup.launch.py'


def _console_scripts() -> dict[str, str]:
    """console script -> module, from setup.py."""
    text = (ROOT / 'setup.py').read_text()
    return dict(re.findall(r"'(\w+) = ([\w.]+):\w+'", text))


def _kw(call: ast.Call, name: str):
    return next((k.value for k in call.keywords if k.arg == name), None)


def _dict_keys(node: ast.AST, names: dict[str, ast.AST]) -> set[str]:
    if isinstance(node, ast.Name):
        node = names[node.id]
    assert isinstance(node, ast.Dict), ast.dump(node)
    return {k.value for k in node.keys}


def _launch_nodes():
    """(executable, node name, parameter names passed, parameter files) per Node(...)."""
    tree = ast.parse(LAUNCH.read_text())
    names = {t.id: a.value for a in ast.walk(tree) if isinstance(a, ast.Assign)
             for t in a.targets if isinstance(t, ast.Name)}
    nodes = []
    for call in ast.walk(tree):
        if not (isinstance(call, ast.Call) and getattr(call.func, 'id', None) == 'Node'):
            continue
        passed, files = set(), []
        for item in _kw(call, 'parameters').elts:
            if isinstance(item, ast.Call):          # os.path.join(config, 'x.yaml')
                files.append(item.args[-1].value)
            else:
                passed |= _dict_keys(item, names)
        nodes.append((_kw(call, 'executable').value, _kw(call, 'name').value, passed, files))
    return tree, nodes


def test_the_launch_file_starts_the_four_nodes():
    _, nodes = _launch_nodes()
    assert sorted(n[0] for n in nodes) == ['agent', 'recorder', 'signal_planner', 'sim']


@pytest.mark.parametrize('executable', ['agent', 'recorder', 'signal_planner', 'sim'])
def test_every_parameter_it_gives_a_node_is_one_the_node_declares(executable):
    _, nodes = _launch_nodes()
    _, name, passed, files = next(n for n in nodes if n[0] == executable)
    module = importlib.import_module(_console_scripts()[executable])
    declared = {p[0] for p in module.PARAMETERS} | {'use_sim_time'}
    assert passed <= declared, sorted(passed - declared)
    assert files, 'the node gets its shipped parameter file'
    for file in files:
        path = ROOT / 'config' / file
        data = yaml.safe_load(path.read_text())
        assert list(data) == [name], f'{file}: its node key is the launch name {name!r}'
        keys = set(data[name]['ros__parameters'])
        assert keys <= declared, f'{file}: {sorted(keys - declared)}'


def test_every_launch_argument_it_reads_is_declared():
    tree, _ = _launch_nodes()
    calls = [c for c in ast.walk(tree) if isinstance(c, ast.Call)]
    read = {c.args[0].value for c in calls if getattr(c.func, 'id', None) == 'LaunchConfiguration'}
    arguments = next(ast.literal_eval(a.value) for a in ast.walk(tree)
                     if isinstance(a, ast.Assign)
                     and getattr(a.targets[0], 'id', '') == 'ARGUMENTS')
    assert any(getattr(c.func, 'id', None) == 'DeclareLaunchArgument' for c in calls)
    declared = {name for name, _, _ in arguments}
    assert read == declared, (sorted(read - declared), sorted(declared - read))
    # the defaults the launch file gives match the nodes' own
    defaults = {name: default for name, default, _ in arguments}
    from ftc_ros.ros.agent_node import PARAMETERS as AGENT
    from sim_ros.sim_node import PARAMETERS as SIM
    node_defaults = {p[0]: p[1] for p in SIM + AGENT}
    # each says what it is (`ros2 launch ... --show-args` showed none)
    assert all(text for _, _, text in arguments)
    from ftc_ros.ros.recorder_node import PARAMETERS as RECORDER
    node_defaults.update((p[0], p[1]) for p in RECORDER)
    for arg in ('scenario', 'seed', 'scenarios_file', 'agent_config', 'feedback_config',
                'controller', 'learning', 'bag_path'):
        default = node_defaults[arg]
        shown = str(default).lower() if isinstance(default, bool) else str(default)
        assert defaults[arg] == shown, (arg, defaults[arg], default)


def test_setup_installs_the_launch_file_and_the_parameter_files():
    text = (ROOT / 'setup.py').read_text()
    assert "glob('launch/*.launch.py')" in text and "glob('config/*.yaml')" in text
    _, nodes = _launch_nodes()
    assert all((ROOT / 'config' / f).is_file() for n in nodes for f in n[3])


def test_the_ros_install_s_requirements_are_the_checkout_s_pins_less_ros():
    # requirements-ros.txt (pip beside a ROS install) must not drift from requirements.txt
    def pins(name):
        return {line.split('=')[0].split('<')[0].split('>')[0]: line
                for line in (ROOT / name).read_text().splitlines()
                if line.strip() and not line.startswith('#')}
    checkout, ros = pins('requirements.txt'), pins('requirements-ros.txt')
    assert all(checkout[name] == line for name, line in ros.items())
    left = set(checkout) - set(ros)        # what a ROS install and rosdep give
    assert left == {'ros-jazzy-rclpy', 'ros-jazzy-common-interfaces',
                    'ros-jazzy-rmw-fastrtps-cpp', 'numpy', 'PyYAML', 'matplotlib', 'tqdm',
                    'pytest'}, left
    # package.xml names rosdep keys that rosdep installs on Jazzy ('sumo' is none: rosdep
    # stopped there; a -pip key needs pip, which Ubuntu 24.04 refuses to rosdep)
    import xml.etree.ElementTree as ET
    keys = {e.text for e in ET.parse(ROOT / 'package.xml').getroot().iter('exec_depend')}
    assert 'sumo' not in keys and not any(k.endswith('-pip') for k in keys)


def test_the_pinned_sumo_is_the_requirements_and_the_installed_one():
    # evaluate warns where another SUMO runs: the run keys do not hold its version
    from ftc_eval.cli import other_sumo
    from sim_ros.sumo_seam import PINNED_SUMO, sumo_version
    for name in ('requirements.txt', 'requirements-ros.txt'):
        text = (ROOT / name).read_text()
        for wheel in ('libsumo', 'sumolib', 'eclipse-sumo'):
            assert f'{wheel}=={PINNED_SUMO}\n' in text, (name, wheel)
    assert sumo_version() == PINNED_SUMO            # what scripts/setup_env.sh installed
    assert other_sumo(PINNED_SUMO, no_cache=False) == ''
    warning = other_sumo('1.29.0', no_cache=False)
    assert 'SUMO 1.29.0 is installed, not the 1.28.0' in warning and '--no-cache' in warning
    assert other_sumo('1.29.0', no_cache=True) == ''
