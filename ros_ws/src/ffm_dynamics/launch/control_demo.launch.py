# SPDX-License-Identifier: Apache-2.0
"""The closed loop: the simulator in torque mode, the dynamics node and the controller.

    ros2 launch ffm_dynamics control_demo.launch.py [params_file:=...] [robot:=panda]
        [circle_radius:=0.05] [circle_period:=4.0] [feed_forward:=true] [use_sim_time:=false]
    ros2 topic echo /coordinated_controller/state

All three read the same parameter file (the same robot); the simulator starts at rest at
its home pose and only the controller's torques move it. The EE follows a circle relative
to the system CoM while the base attitude is held. ``use_sim_time:=true`` has the simulator
publish ``/clock`` and the other two follow it.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

from ffm_dynamics.ros.launch_guards import guards
from ffm_dynamics.runtime.launch_arguments import ROBOT_CHOICES

# The arguments checked before any node starts, by kind (launch_arguments.KINDS).
CHECKED = {'params_file': 'file', 'circle_radius': 'number',
           'circle_period': 'number', 'feed_forward': 'bool', 'use_sim_time': 'bool'}


def generate_launch_description():
    """The launch description ``ros2 launch`` runs (see the module docstring)."""
    default_params = PathJoinSubstitution(
        [FindPackageShare('ffm_dynamics'), 'config', 'ffm_dynamics.yaml'])
    use_sim_time = LaunchConfiguration('use_sim_time')
    params = [LaunchConfiguration('params_file'), {'robot': LaunchConfiguration('robot')}]

    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='parameter file of the three nodes'),
        DeclareLaunchArgument('robot', default_value='panda',
                              description=f'robot by name ({ROBOT_CHOICES})'),
        DeclareLaunchArgument('circle_radius', default_value='0.05',
                              description='EE circle relative to the CoM [m]; 0 = hold'),
        DeclareLaunchArgument('circle_period', default_value='4.0',
                              description='period of the circle [s]'),
        DeclareLaunchArgument('feed_forward', default_value='true',
                              description='the law with feed-forward (false: PD alone)'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='simulator publishes /clock, the others follow it '
                                          '(true or false)'),
        # Arguments checked before any node starts; then a node that ends ends the launch.
        *guards(CHECKED),
        # A name and a namespace: launch_ros then writes each node's parameter dicts under the
        # node's full name (else under /**), so that they win over the file's node section.
        Node(package='ffm_dynamics', executable='sim_node', name='sim_node', namespace='',
             output='screen',
             parameters=[*params, {'control_mode': 'torque', 'publish_clock': use_sim_time}]),
        Node(package='ffm_dynamics', executable='dynamics_node', name='ffm_dynamics',
             namespace='', output='screen',
             parameters=[*params, {'use_sim_time': use_sim_time}]),
        Node(package='ffm_dynamics', executable='coordinated_controller',
             name='coordinated_controller', namespace='', output='screen',
             parameters=[*params, {
                 'use_sim_time': use_sim_time,
                 'circle_radius': ParameterValue(LaunchConfiguration('circle_radius'),
                                                 value_type=float),
                 'circle_period': ParameterValue(LaunchConfiguration('circle_period'),
                                                 value_type=float),
                 'feed_forward': ParameterValue(LaunchConfiguration('feed_forward'),
                                                value_type=bool)}]),
    ])
