"""ament_python packaging for ftc_ros (one ROS package, three Python packages).

On a ROS 2 Jazzy install: ``colcon build`` then ``ros2 run ftc_ros <executable>``.
Without ROS tooling: ``pip install -r requirements.txt`` and ``pip install -e .`` put the
same executables on PATH (scripts/setup_env.sh does both; ``install_requires`` holds
setuptools only, as an ament_python package's does: the dependencies are package.xml's and
requirements.txt's).
"""
from glob import glob
from pathlib import Path
import xml.etree.ElementTree as ET

from setuptools import find_packages, setup

package_name = 'ftc_ros'
# The version is written once, in package.xml.
# Resolved: `colcon build --symlink-install` runs this file through a symlink in its build
# folder, where only the package's own files are linked.
HERE = Path(__file__).resolve().parent
version = ET.parse(HERE / 'package.xml').getroot().findtext('version')
# The optional Ray backend (pip install .[ray]): its requirements are written once, in
# requirements-ray.txt.
ray_requirements = [line.strip() for line in
                    (HERE / 'requirements-ray.txt').read_text().splitlines()
                    if line.strip() and not line.startswith('#')]

setup(
    name=package_name,
    version=version,
    packages=find_packages(exclude=['test', 'test.*', 'benchmarks']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/config/field_data', glob('config/field_data/*.yaml')),
        ('share/' + package_name + '/config/examples/own_corridor',
         glob('config/examples/own_corridor/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    package_data={'ftc_ros': ['data/*.npz']},
    install_requires=['setuptools'],
    extras_require={'ray': ray_requirements},
    zip_safe=True,
    maintainer='ftc_ros maintainers',
    maintainer_email='maintainers@ftc-ros.invalid',
    description='Integrated freeway traffic control by Q-learning with arterial state, on SUMO.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'run_scenario = sim_ros.cli:main',
            'build_networks = sim_ros.cli:build_networks_main',
            'measure_capacity = sim_ros.capacity:main',
            'measure_fd = sim_ros.fundamental_diagram:main',
            'import_demand = sim_ros.field_data.cli:main',
            'calibrate_signals = arterial_ros.calibration.cli:main',
            'measure_discharge = arterial_ros.calibration.discharge:main',
            'train_agent = ftc_ros.training.cli:main',
            'inspect_table = ftc_ros.training.cli:inspect_main',
            'sim = sim_ros.sim_node:main',
            'agent = ftc_ros.ros.agent_node:main',
            'signal_planner = arterial_ros.planner_node:main',
            'recorder = ftc_ros.ros.recorder_node:main',
            'bringup = ftc_ros.ros.bringup:main',
            'learn_from_bags = ftc_ros.ros.bag_tools:learn_main',
            'analyse_bag = ftc_ros.ros.bag_tools:analyse_main',
            'recover_bag = ftc_ros.ros.bag_recovery:main',
            'online_learning = ftc_ros.ros.online_learning:main',
            'evaluate = ftc_eval.cli:main',
            'learning_curve = ftc_eval.learning_curve:main',
            'compare_records = ftc_eval.compare_records:main',
        ],
    },
)
