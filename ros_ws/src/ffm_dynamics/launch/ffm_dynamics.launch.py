# SPDX-License-Identifier: Apache-2.0
"""Start the reduced-dynamics node with a parameter file.

    ros2 launch ffm_dynamics ffm_dynamics.launch.py [params_file:=...] [namespace:=...]
        [robot:=panda] [joint_states_topic:=...] [base_state_topic:=...] [use_sim_time:=false]

The inputs are remapped by launch arguments, e.g. ``joint_states_topic:=/robot/joint_states
base_state_topic:=/robot/odom``; relative names (the defaults ``joint_states`` and
``base_state``) resolve in ``namespace``. ``ros2 launch`` takes no ``--ros-args``: remapping
and parameters go through these arguments (``params_file`` for every other parameter).
``ros2 launch ffm_dynamics ffm_dynamics.launch.py --show-args`` lists them.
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
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='parameter file of the dynamics node'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of the node and of its input topics'),
        DeclareLaunchArgument('robot', default_value='panda',
                              description=f'robot by name ({ROBOT_CHOICES})'),
        DeclareLaunchArgument('joint_states_topic', default_value='joint_states',
                              description='input sensor_msgs/JointState topic of the arm'),
        DeclareLaunchArgument('base_state_topic', default_value='base_state',
                              description='input nav_msgs/Odometry topic of the base (pose '
                                          'in the world, twist in the base frame)'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='take the time from /clock (true or false)'),
        # Arguments checked before any node starts; then a node that ends ends the launch.
        *guards(CHECKED),
        Node(
            package='ffm_dynamics', executable='dynamics_node', name='ffm_dynamics',
            namespace=LaunchConfiguration('namespace'), output='screen',
            parameters=[LaunchConfiguration('params_file'),
                        {'robot': LaunchConfiguration('robot'),
                         'use_sim_time': LaunchConfiguration('use_sim_time')}],
            remappings=[('joint_states', LaunchConfiguration('joint_states_topic')),
                        ('base_state', LaunchConfiguration('base_state_topic'))],
        ),
    ])
