"""ROS 2 launch file: the simulator, the signal planner and the agent (and the recorder).

    ros2 launch ftc_ros ftc_bringup.launch.py scenario:=moderate seed:=3 record:=true \
        bag_path:=runs/moderate_s3
    ros2 launch ftc_ros ftc_bringup.launch.py learning:=true    # the agent learns online
    ros2 launch ftc_ros ftc_bringup.launch.py scenarios_file:=/path/mine/scenarios.yaml \
        scenario:=peak agent_config:=/path/mine/agent.yaml \
        feedback_config:=/path/mine/feedback.yaml controller:=feedback
    ros2 launch ftc_ros ftc_bringup.launch.py scenarios_file:=/path/fixed/scenarios.yaml \
        planner:=false     # a scenarios file with simulation.signal_control: fixed

Needs a ROS 2 Jazzy install with ``launch_ros`` (not available as PyPI wheels; without it
use the ``bringup`` console script, which starts the same nodes as processes).  Parameter
files come from ``share/ftc_ros/config``.  The launch ends when the simulator exits at the
end of the scenario.  ``--show-args`` lists the arguments.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


#: (name, default, description) of each launch argument (``--show-args``)
ARGUMENTS = (
    ('scenario', 'high_incident', 'scenario name in the scenarios file'),
    ('seed', '1', 'seed of the run (demand, SUMO, incident)'),
    ('record', 'false', 'true: record the run to a bag (bag_path)'),
    ('bag_path', '', 'the bag folder to record to (must not exist); empty: '
                     'ftc_bag_<date>_<time> in the working directory'),
    ('planner', 'true', 'false for fixed signal plans (simulation.signal_control: fixed), '
                        'which the planner refuses'),
    ('learning', 'false', 'true: the agent learns online and saves its table '
                          '(agent_node.yaml save_path)'),
    ('controller', 'ql_coordinated', 'none, feedback, alinea, ql_uncoordinated or '
                                     'ql_coordinated'),
    ('scenarios_file', '', 'a scenarios.yaml of your own; empty: the shipped one'),
    ('agent_config', '', 'an agent.yaml of your own; empty: the shipped one'),
    ('feedback_config', '', 'a feedback.yaml of your own; empty: the shipped one'),
)


def listeners(base: int, *optional):
    """``base`` subscribers, + 1 for each optional node that runs (the recorder when
    recording, the planner unless ``planner:=false``; wait_for_subscribers)."""
    terms = [str(base)]
    for flag in optional:   # as IfCondition reads it: true or 1, in any case
        terms += [' + ("', flag, '".lower() in ("true", "1"))']
    return ParameterValue(PythonExpression(terms), value_type=int)


def generate_launch_description():
    config = os.path.join(get_package_share_directory('ftc_ros'), 'config')
    scenario = LaunchConfiguration('scenario')
    seed = LaunchConfiguration('seed')
    record = LaunchConfiguration('record')
    planner = LaunchConfiguration('planner')
    # empty: the shipped files (a corridor of one's own: docs/CORRIDOR.md)
    common = {'scenario': scenario, 'seed': seed,
              'scenarios_file': LaunchConfiguration('scenarios_file')}
    # every node holds its first answers until the listeners of its topics have matched:
    # the section state has the agent and the planner (and the recorder), the plan the
    # simulator and the agent, the commands the simulator
    sim = Node(package='ftc_ros', executable='sim', name='ftc_sim', output='screen',
               parameters=[os.path.join(config, 'sim_node.yaml'), common,
                           {'wait_for_subscribers': listeners(1, planner, record)}])
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=text)
          for name, default, text in ARGUMENTS),
        Node(package='ftc_ros', executable='recorder', name='ftc_recorder', output='screen',
             parameters=[os.path.join(config, 'recorder_node.yaml'),
                         {'bag_path': LaunchConfiguration('bag_path')}],
             condition=IfCondition(record)),
        # the agent and the planner come back if they die; the simulator steps fail-safe
        # (at most 3 times each, as bringup: a node that cannot start fails the run)
        Node(package='ftc_ros', executable='signal_planner', name='ftc_signal_planner',
             output='screen', parameters=[os.path.join(config, 'planner_node.yaml'), common,
                                          {'wait_for_subscribers': listeners(2, record)}],
             respawn=True, respawn_delay=1.0, respawn_max_retries=3,
             condition=IfCondition(planner)),
        Node(package='ftc_ros', executable='agent', name='ftc_agent', output='screen',
             respawn=True, respawn_delay=1.0, respawn_max_retries=3,
             parameters=[os.path.join(config, 'agent_node.yaml'),
                         {'learning': LaunchConfiguration('learning'),
                          'controller': LaunchConfiguration('controller'),
                          'agent_config': LaunchConfiguration('agent_config'),
                          'feedback_config': LaunchConfiguration('feedback_config'),
                          'wait_for_subscribers': listeners(1, record)}]),
        sim,
        RegisterEventHandler(OnProcessExit(target_action=sim,
                                           on_exit=[EmitEvent(event=Shutdown())])),
    ])
