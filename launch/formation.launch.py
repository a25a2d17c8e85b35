"""
Launch the formation planner's nodes on a full ROS 2 Jazzy install.

    ros2 launch formation_planner_ros formation.launch.py
    ros2 launch formation_planner_ros formation.launch.py time_scale:=10.0 \
        scenario_file:=demo_popup.yaml

Starts ``replanner``, ``threat_publisher`` and ``mock_formation`` with the
package's ``config/formation.yaml`` (paper scenario 1). With ``time_scale``
other than 1, ``mock_formation`` publishes ``/clock`` and the other two run
with ``use_sim_time``. ``scenario_file`` (optional) makes the threat
publisher pop up the threats of a scenario YAML at their ``appear_s``; a
bare file name is looked up in the package's ``config/scenarios``.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'formation_planner_ros'


def _nodes(context):
    """Return the three nodes, configured from the launch arguments."""
    params_file = LaunchConfiguration('params_file').perform(context)
    time_scale = float(LaunchConfiguration('time_scale').perform(context))
    scenario_file = LaunchConfiguration('scenario_file').perform(context)
    if scenario_file and os.sep not in scenario_file:
        scenario_file = os.path.join(get_package_share_directory(PACKAGE), 'config',
                                     'scenarios', scenario_file)
    sim_time = time_scale != 1.0
    threat_params = [params_file, {'use_sim_time': sim_time}]
    if scenario_file:
        threat_params.append({'scenario_file': scenario_file})
    return [
        Node(package=PACKAGE, executable='replanner', name='replanner', output='screen',
             parameters=[params_file, {'use_sim_time': sim_time}]),
        Node(package=PACKAGE, executable='threat_publisher', name='threat_publisher',
             output='screen', parameters=threat_params),
        Node(package=PACKAGE, executable='mock_formation', name='mock_formation',
             output='screen', parameters=[params_file, {
                 'time_scale': time_scale,
                 # in simulated time, start the clock once the replanner listens
                 'wait_for_subscribers': 1 if sim_time else 0}]),
    ]


def generate_launch_description():
    """Return the launch description: arguments, then the three nodes."""
    default_params = os.path.join(get_package_share_directory(PACKAGE), 'config',
                                  'formation.yaml')
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='ROS 2 parameter file for all nodes'),
        DeclareLaunchArgument('time_scale', default_value='1.0',
                              description='simulated seconds per wall second'),
        DeclareLaunchArgument('scenario_file', default_value='',
                              description='scenario YAML of timed pop-up threats (optional)'),
        OpaqueFunction(function=_nodes),
    ])
