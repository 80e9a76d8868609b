# SPDX-License-Identifier: Apache-2.0
"""The MuJoCo free-flying robot and the dynamics node, for users with ROS 2 installed.

    ros2 launch ffm_dynamics sim_demo.launch.py [params_file:=...] [robot:=panda]
        [joint_states_topic:=...] [base_state_topic:=...] [use_sim_time:=false]
    ros2 topic echo /ffm_dynamics/conditioning

Both nodes read the same parameter file, and the dynamics node takes its model from the
``/robot_description`` that the simulator publishes (``robot_description_topic``), so that
simulator and node cannot disagree on the robot; the base overrides of the parameter file
apply to both. ``joint_states_topic`` and ``base_state_topic`` rename the topics between
them (the simulator's outputs and the node's inputs alike); ``use_sim_time:=true`` has the
simulator publish ``/clock`` and the node follow it. ``--show-args`` lists the arguments.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from ffm_dynamics.ros.launch_guards import guards
from ffm_dynamics.runtime.launch_arguments import ROBOT_CHOICES

# The arguments checked before any node starts, by kind (launch_arguments.KINDS).
CHECKED = {'params_file': 'file', 'use_sim_time': 'bool'}


def generate_launch_description():
    """The launch description ``ros2 launch`` runs (see the module docstring)."""
    default_params = PathJoinSubstitution(
        [FindPackageShare('ffm_dynamics'), 'config', 'ffm_dynamics.yaml'])
    params_file = LaunchConfiguration('params_file')
    robot = LaunchConfiguration('robot')
    use_sim_time = LaunchConfiguration('use_sim_time')
    remappings = [('joint_states', LaunchConfiguration('joint_states_topic')),
                  ('base_state', LaunchConfiguration('base_state_topic'))]
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='parameter file of both nodes'),
        DeclareLaunchArgument('robot', default_value='panda',
                              description=f'robot by name ({ROBOT_CHOICES})'),
        DeclareLaunchArgument('joint_states_topic', default_value='joint_states',
                              description='sensor_msgs/JointState topic between the nodes'),
        DeclareLaunchArgument('base_state_topic', default_value='base_state',
                              description='nav_msgs/Odometry topic between the nodes'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='simulator publishes /clock, node follows it '
                                          '(true or false)'),
        # Arguments checked before any node starts; then a node that ends ends the launch.
        *guards(CHECKED),
        # A name and a namespace: launch_ros then writes each node's parameter dicts under the
        # node's full name (else under /**), so that they win over the file's node section.
        Node(package='ffm_dynamics', executable='sim_node', name='sim_node', namespace='',
             output='screen', remappings=remappings,
             parameters=[params_file, {'robot': robot, 'publish_clock': use_sim_time}]),
        Node(package='ffm_dynamics', executable='dynamics_node', name='ffm_dynamics',
             namespace='', output='screen', remappings=remappings,
             parameters=[params_file, {'robot': robot, 'use_sim_time': use_sim_time,
                                       'robot_description_topic': '/robot_description'}]),
    ])
